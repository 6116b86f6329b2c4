//! collision-avoidance (thesis §5.5, Figures 5.21-5.23): an RHMY (5.57) flies between two
//! targets on opposite sides of a static obstacle and has to go around it, kept away by the
//! sigmoid potential (5.55).
//!
//! Choices where the thesis is silent: three sections of 25 s ((0,-1,1), (0,1,1), (0,-1,1)),
//! a light wind in the plant that breaks the mirror symmetry ([`WIND_X`]). The targets lie on
//! the keep-out sphere, so the drone comes to rest 0.31 m beyond each of them, at the optimum
//! of tracking plus CA; the check compares with that point. The thesis's real drone dipped
//! slightly below 1 m; the noise-free simulation stays above 1.15 m after the start.

use denmpc::closed_loop::Record;
use denmpc::compose::Composition;
use denmpc::sim::Disturbance;

use super::common::{
    Options, Tuning, add_agent_from, add_constraint, argmin, check_input_limits, closed_loop,
    derived_plot, failed_updates, plant, positions, ran_until, row, schedule_param, series,
    standard_plots, step_at,
};
use super::{Check, Obstacle, Plot, Prepared, Run, Scenario, ScenarioError};
use crate::models::Rhmy;
use crate::terms::{InputLimitsAuxiliary, ObstacleAvoidance};

pub(super) fn scenarios() -> Vec<Scenario> {
    vec![Scenario {
        id: "collision-avoidance",
        section: "5.5",
        title: "RHMY (5.57) between (0,-1,1) and (0,1,1) around an obstacle at (0,0,1), sigmoid CA",
        thesis_time: "mean 0.77 ms, max 1.6 ms",
        duration: DURATION,
        build,
    }]
}

/// The obstacle (5.55) and its keep-out radius d_des.
const OBSTACLE: [f64; 3] = [0.0, 0.0, 1.0];
const D_DES: f64 = 1.0;
/// CA weights (§5.5): kappa_H, kappa_A.
const KAPPA_H: f64 = 3.0;
const KAPPA_A: f64 = 6.0;
/// Position weight of the tracking cost on x, y, z (Q (5.60)).
const Q_POS: f64 = 1.0;
/// The targets, alternating: `(start time, position)`. The thesis shows three sections and
/// gives no times: 25 s each, as the altitude converges slowly (R_z = 3 keeps the evasion in
/// the xy plane, §5.5).
const TARGETS: [(f64, [f64; 3]); 3] = [
    (0.0, [0.0, -1.0, 1.0]),
    (25.0, [0.0, 1.0, 1.0]),
    (50.0, [0.0, -1.0, 1.0]),
];
const DURATION: f64 = 75.0;
/// A light constant wind along x (m/s) in the plant (not in the model; it costs a steady
/// offset of about 3 cm in x). The set-up is mirror symmetric about the plane x = 0: without a
/// disturbance x stays exactly 0, the drone stalls in front of the obstacle for some 15 s (a
/// saddle of the cost) and finally passes under it (z down to -0.2 m, measured), where the
/// real drone of the thesis is pushed sideways by its disturbances and goes around in the xy
/// plane (Figure 5.21).
const WIND_X: f64 = 0.01;

/// collision-avoidance: RHMY with set (5.57), Q = diag(1,1,1,10,0,0), R = diag(1.3,1.3,3,1.1)
/// (5.60), input limits (5.58) by auxiliary variables with r_nu = 0.001 (5.61), the sigmoid
/// CA (5.55) with kappa_A 6, kappa_H 3, d_des 1, the settings (5.62)-(5.63), x(0) = 0 (5.59).
fn build(options: &Options) -> Result<Prepared, ScenarioError> {
    let tuning = Tuning {
        zeta: 1.0,
        alpha: 2.0,
        dt: 0.01,
        horizon: 1.0,
        stages: 10,
        h: 1e-3,
        rtol: 1e-8,
        kmax: 10,
    };
    let target = |p: [f64; 3]| vec![p[0], p[1], p[2], 0.0, 0.0, 0.0];
    let mut c = Composition::new();
    let a = add_agent_from(
        &mut c,
        Rhmy,
        "uav",
        &Rhmy::PARAMS_SET_5_57,
        &[
            ("weight_x", &[Q_POS, Q_POS, Q_POS, 10.0, 0.0, 0.0]),
            ("weight_u", &[1.3, 1.3, 3.0, 1.1]),
            ("x_des", &target(TARGETS[0].1)),
        ],
    )?;
    add_constraint(
        &mut c,
        InputLimitsAuxiliary,
        a,
        &[("limits.reward", &[1e-3])],
    )?;
    add_constraint(
        &mut c,
        ObstacleAvoidance,
        a,
        &[
            ("p_o", &OBSTACLE),
            ("d_des", &[D_DES]),
            ("kappa_h", &[KAPPA_H]),
            ("kappa_a", &[KAPPA_A]),
        ],
    )?;
    let p =
        plant(&c, a, Rhmy, &[0.0; 6])?.with_disturbance(&Disturbance::new(0).bias("x", WIND_X))?;
    let mut cl = closed_loop(c, &tuning, options, vec![(a, p)])?;
    let changes: Vec<(f64, Vec<f64>)> = TARGETS[1..].iter().map(|&(t, p)| (t, target(p))).collect();
    schedule_param(&mut cl, "uav", "x_des", &changes)?;
    let mut plots = standard_plots(0, "ca", &cl);
    if let Some(Plot::Run { obstacles, .. }) = plots.first_mut() {
        // The keep-out sphere's section in the flight plane z = 1.
        obstacles.push(Obstacle {
            center: [OBSTACLE[0], OBSTACLE[1]],
            radius: D_DES,
            name: "obstacle (d_des)".into(),
        });
    }
    plots.push(derived_plot(
        "distance to the obstacle",
        "distance [m]",
        &["obstacle distance", "target distance"],
    ));
    Ok(Prepared {
        runs: vec![Run {
            label: "ca",
            closed_loop: cl,
        }],
        duration: options.duration_or(DURATION),
        check: Box::new(|records: &[&Record]| check(records[0])),
        derived: Box::new(|records: &[&Record]| {
            let (obstacle, target) = distances(records[0]);
            vec![
                series("obstacle distance", obstacle),
                series("target distance", target),
            ]
        }),
        plots,
    })
}

/// The target of the section containing `t`.
fn target_at(t: f64) -> [f64; 3] {
    let k = TARGETS.iter().rposition(|s| s.0 <= t + 1e-9).unwrap_or(0);
    TARGETS[k].1
}

/// Distances to the obstacle and to the current target over time.
fn distances(r: &Record) -> (Vec<f64>, Vec<f64>) {
    let p = positions(r, "uav");
    let dist = |a: [f64; 3], b: [f64; 3]| {
        a.iter()
            .zip(&b)
            .map(|(x, y)| (x - y).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    (0..r.len())
        .map(|k| {
            let q = row(&p, k);
            (dist(q, OBSTACLE), dist(q, target_at(r.time()[k])))
        })
        .unzip()
}

/// Where the drone comes to rest near a target that lies on the keep-out sphere: along the
/// ray from the obstacle through the target, at the distance `d` that minimises tracking plus
/// CA cost, Q_POS (d - d_des)^2 + kappa_H sig(kappa_A (d_des^2 - d^2)).
fn rest_distance() -> f64 {
    let cost = |d: f64| {
        Q_POS * (d - D_DES).powi(2) + KAPPA_H / (1.0 + (-KAPPA_A * (D_DES.powi(2) - d * d)).exp())
    };
    argmin(cost, D_DES, D_DES + 1.0)
}

/// The drone goes around the obstacle, reaches each target (rests at the optimum of tracking
/// plus CA, which lies beyond the target since the targets sit on the keep-out sphere) and
/// the obstacle distance dips at most slightly below d_des.
fn check(r: &Record) -> Check {
    let mut c = Check::default();
    if !ran_until(&mut c, &[r], DURATION) {
        return c;
    }
    let (obstacle, _) = distances(r);
    let p = positions(r, "uav");
    let rest = rest_distance();
    for (k, &(t0, target)) in TARGETS.iter().enumerate() {
        let t1 = TARGETS.get(k + 1).map_or(DURATION, |s| s.0);
        let (from, to) = (step_at(r, t0), step_at(r, t1));
        let end = row(&p, to - 1);
        // Offset from the rest point on the ray obstacle -> target.
        let dir: Vec<f64> = target.iter().zip(&OBSTACLE).map(|(t, o)| t - o).collect();
        let rest_point: Vec<f64> = OBSTACLE
            .iter()
            .zip(&dir)
            .map(|(o, d)| o + d * rest / D_DES)
            .collect();
        let miss = end
            .iter()
            .zip(&rest_point)
            .map(|(x, y)| (x - y).powi(2))
            .sum::<f64>()
            .sqrt();
        c.at_most(
            format!(
                "section {k}: distance at t = {t1} s to the rest point {:.3} m beyond the target ({target:?}) [m]",
                rest - D_DES
            ),
            miss,
            0.05,
        );
        if k > 0 {
            // Around, not over or under: the path leaves the line between the targets
            // sideways in the xy plane.
            let side = p[0][from..to].iter().fold(0.0f64, |m, x| m.max(x.abs()));
            c.at_least(
                format!("section {k}: largest sideways |x| on the way [m]"),
                side,
                0.5,
            );
            let dz = p[2][from..to]
                .iter()
                .fold(0.0f64, |m, z| m.max((z - OBSTACLE[2]).abs()));
            c.at_most(
                format!("section {k}: largest |z - 1| on the way [m]"),
                dz,
                0.2,
            );
        }
    }
    let after_start = step_at(r, 1.0);
    c.at_least(
        "smallest obstacle distance (after the first second; x(0) lies on the sphere) [m]",
        obstacle[after_start.min(obstacle.len())..]
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min),
        0.9,
    );
    check_input_limits(&mut c, r, &["uav"]);
    c.at_most(
        "refused or recovered updates",
        failed_updates(r) as f64,
        0.0,
    );
    c
}
