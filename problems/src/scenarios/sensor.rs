//! Task-based sensor control with potential functions (thesis §5.6.7) and its multi-agent
//! extension, unidirectional sensor-constrained tracking of one UAV by another (§7.5.2).
//!
//! Both keep an object in the downward-inclined sensor cone (5.71)-(5.74) of an RHMDV (3.37)
//! with the parameters (3.29), bounded by the minimum-distance (5.80) and cohesion (5.86)
//! potentials. The thesis writes every potential as `kappa_H,k L_k(.., kappa_H,k, ..)` with
//! two values per `kappa_H` ((5.90)-(5.93), (7.36)-(7.38)): the first is the outer weight (it
//! is the cone's only `kappa_H`), the second the potential's own height. The outer weights of
//! the distance potentials are applied here by scaling their `kappa_h` and `kappa_g`, which is
//! the same function. The check is the tracking angle (5.96)/(7.43), computed as a derived
//! series with [`sensor_frame`], and the distances.
//!
//! Plants: the prediction model, explicit Euler at the controller rate, `(ox, oy)`
//! renormalised after every step (3.45).

use denmpc::closed_loop::{ClosedLoop, Record};
use denmpc::compose::{Composition, Handle};

use super::common::{
    Options, Series, Tuning, add_agent, add_constraint, add_coupling, add_named_constraint,
    check_input_limits, closed_loop, derived_plot, direction_plant, distance, distance_to,
    failed_updates, max_from, min_from, positions, ran_until, row, series, standard_plots, state,
    step_at, tracked_array, unwrap_angles,
};
use super::{Check, Prepared, Run, Scenario, ScenarioError};
use crate::models::Rhmdv;
use crate::terms::{
    InputLimitsBarrier, MaxDistance, MaxDistancePair, MinDistance, MinDistancePair, SensorCone,
    SensorConePair, sensor_frame, tracking_angle,
};

pub(super) fn scenarios() -> Vec<Scenario> {
    vec![
        Scenario {
            id: "task-based-sensor",
            section: "5.6.7",
            title: "RHMDV keeps a target in its sensor cone at 0.7-2 m, evading a pursuing obstacle",
            thesis_time: "-",
            duration: TBS_DURATION,
            build: build_task_based,
        },
        Scenario {
            id: "sensor-tracking-pair",
            section: "7.5.2",
            title: "UAV1 keeps UAV2 (flying a circle) in its camera cone at 1-2 m, acting on UAV1",
            thesis_time: "mean 1.34 ms",
            duration: PAIR_DURATION,
            build: build_pair,
        },
    ]
}

/// The settings (5.94)-(5.95) and (7.39)-(7.40) (`h` is not given in §7.5.2: the same 1e-3).
const TUNING: Tuning = Tuning {
    zeta: 10.0,
    alpha: 2.0,
    dt: 0.01,
    horizon: 1.0,
    stages: 20,
    h: 1e-3,
    rtol: 1e-8,
    kmax: 30,
};

/// Sensor cone (5.90)/(7.36): offset, beam width, inclination (the [`SensorCone`] defaults, so
/// that the tracking angle is computed with the controller's geometry).
const DS: f64 = 0.17;
const ALPHA_FOV: f64 = 0.5;
const BETA_FOV: f64 = 0.5;
const CONE: [(&str, &[f64]); 6] = [
    ("ds", &[DS]),
    ("alpha_fov", &[ALPHA_FOV]),
    ("beta_fov", &[BETA_FOV]),
    ("kappa_h", &[0.4]),
    ("kappa_g", &[0.01]),
    ("kappa_a", &[2.0]),
];

/// `kappa_h` and `kappa_g` of a distance potential with its outer weight applied.
fn weighted(outer: f64, kappa_h: f64, kappa_g: f64) -> [f64; 2] {
    [outer * kappa_h, outer * kappa_g]
}

/// Tracking angle (5.96) of the object at `p_o` seen from a UAV at `p` with heading `o`.
fn angle(p: [f64; 3], o: [f64; 2], p_o: [f64; 3]) -> f64 {
    tracking_angle(sensor_frame(p, o, p_o, DS, BETA_FOV))
}

/// The tracking angle of `targets` (one position per step) seen by `agent`.
fn angle_series(r: &Record, agent: &str, targets: impl Fn(usize) -> [f64; 3]) -> Vec<f64> {
    let p = positions(r, agent);
    let o = [state(r, agent, "ox"), state(r, agent, "oy")];
    (0..r.len())
        .map(|k| angle(row(&p, k), row(&o, k), targets(k)))
        .collect()
}

// ---- task-based sensor control (§5.6.7) -------------------------------------------------------

/// Simulated duration [s] (the thesis's runs last about a minute; 30 s hold the convergence, a
/// 16 s pursuit and the settling after it).
const TBS_DURATION: f64 = 30.0;
/// The fixed target (not given: on a low stand at the origin, so that the UAV, whose sensor
/// looks down by `beta_fov`, settles at a lab height of about 1.3 m).
const TARGET: [f64; 3] = [0.0, 0.0, 0.5];
/// Start (not given): level with the target 1.6 m away, heading 0.4 rad left of it, so the
/// tracking angle is 0.91 rad (the thesis: "low initial altitude and an incompliant
/// orientation"). Facing far away from the target converges only very slowly: outside the
/// cone (5.71) is flat (about `kappa_h` everywhere) except for its `kappa_G = 0.01` slope; a
/// start turned 90° away had not turned after 30 s.
const TBS_X0: [f64; 7] = [-1.5, 0.5, 0.5, 0.921, 0.389, 0.0, 0.0];
/// The obstacle, moved by hand in the thesis, here a pursuer: parked at `OBSTACLE_START`, it
/// flies straight at the UAV's measured position at `OBSTACLE_SPEED` from `PURSUIT[0]` to
/// `PURSUIT[1]`, then stops where it is. Chasing the UAV around the target reproduces the
/// circular evasion pattern of Figure 5.32.
const OBSTACLE_START: [f64; 3] = [-3.5, -2.5, 1.3];
const OBSTACLE_SPEED: f64 = 0.4;
const PURSUIT: [f64; 2] = [8.0, 24.0];
/// End of the initial convergence phase, after which Table 5.1's bounds are checked.
const TBS_INITIAL: f64 = 6.0;

/// task-based-sensor (§5.6.7): the OCP (5.87)-(5.95) on an RHMDV (3.29), R0 = diag(1,1,10,1),
/// no state tracking; cone (5.90), target min distance 0.7 m (5.91), cohesion 2 m (5.92), the
/// pursuing obstacle's min distance 1 m (5.93); `|u| <= 1` (5.88) by the relaxed barrier with
/// weight 1e-4 (not given for §5.6.7; the value of §7.5.2). The obstacle's position is a
/// parameter the step hook moves (constant over the horizon, as the thesis's OCP assumes).
fn build_task_based(options: &Options) -> Result<Prepared, ScenarioError> {
    let mut c = Composition::new();
    // (5.87): no state tracking, only the input penalty R0 (5.89) and the potentials.
    let a = add_agent(
        &mut c,
        Rhmdv,
        "uav",
        &[
            ("weight_x", &[0.0; 7]),
            ("weight_u", &[1.0, 1.0, 10.0, 1.0]),
        ],
    )?;
    // (5.88): |u| <= 1; the handling method is not given for §5.6.7: the primal barrier with
    // the weight of its extension §7.5.2 (7.35).
    add_constraint(&mut c, InputLimitsBarrier, a, &[("limits.weight", &[1e-4])])?;
    let mut cone = CONE.to_vec();
    cone.push(("p_o", &TARGET));
    add_constraint(&mut c, SensorCone, a, &cone)?;
    // (5.91): d_min 0.7, outer 0.4, kappa_H 4.5, kappa_G 1e-4, kappa_A 3.
    let [kh, kg] = weighted(0.4, 4.5, 1e-4);
    add_constraint(
        &mut c,
        MinDistance,
        a,
        &[
            ("p_o", &TARGET),
            ("d_min", &[0.7]),
            ("kappa_h", &[kh]),
            ("kappa_g", &[kg]),
            ("kappa_a", &[3.0]),
        ],
    )?;
    // (5.92): d_max 2, outer 0.4, kappa_H 1.5, kappa_G 1e-4, kappa_A 3.
    let [kh, kg] = weighted(0.4, 1.5, 1e-4);
    add_constraint(
        &mut c,
        MaxDistance,
        a,
        &[
            ("p_o", &TARGET),
            ("d_max", &[2.0]),
            ("kappa_h", &[kh]),
            ("kappa_g", &[kg]),
            ("kappa_a", &[3.0]),
        ],
    )?;
    // (5.93): the obstacle, d_c,min 1, outer 0.6, kappa_H 1.5, kappa_G 1e-3, kappa_A 3.
    let [kh, kg] = weighted(0.6, 1.5, 1e-3);
    add_named_constraint(
        &mut c,
        MinDistance,
        a,
        "obstacle",
        &[
            ("p_o", &OBSTACLE_START),
            ("d_min", &[1.0]),
            ("kappa_h", &[kh]),
            ("kappa_g", &[kg]),
            ("kappa_a", &[3.0]),
        ],
    )?;
    let p = direction_plant(&c, a, Rhmdv, &TBS_X0)?;
    let mut cl = closed_loop(c, &TUNING, options, vec![(a, p)])?;
    cl.track_param("obstacle", "p_o")?;
    pursue(&mut cl, a)?;
    let mut plots = standard_plots(0, "task-based-sensor", &cl);
    plots.push(derived_plot(
        "task-based-sensor tracking angle",
        "angle [rad]",
        &["tracking angle"],
    ));
    plots.push(derived_plot(
        "task-based-sensor distances",
        "distance [m]",
        &["target distance", "obstacle distance"],
    ));
    Ok(Prepared {
        runs: vec![Run {
            label: "main",
            closed_loop: cl,
        }],
        duration: options.duration_or(TBS_DURATION),
        check: Box::new(|records| check_task_based(records[0])),
        derived: Box::new(|records| derived_task_based(records[0])),
        plots,
    })
}

/// The step hook moving the obstacle (allocation-free: indices resolved here).
fn pursue(cl: &mut ClosedLoop, uav: Handle) -> Result<(), ScenarioError> {
    let obstacle = cl.param_index("obstacle", "p_o")?;
    let c = cl.composition();
    let ix = [
        c.state_index(uav, "x")?,
        c.state_index(uav, "y")?,
        c.state_index(uav, "z")?,
    ];
    let dt = cl.solver().settings().dt;
    let mut p_o = OBSTACLE_START;
    cl.set_hook(move |ctx| {
        if !(PURSUIT[0]..PURSUIT[1]).contains(&ctx.t) {
            return;
        }
        let d: [f64; 3] = std::array::from_fn(|k| ctx.x[ix[k]] - p_o[k]);
        let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if n > 1e-9 {
            for k in 0..3 {
                p_o[k] += OBSTACLE_SPEED * dt * d[k] / n;
            }
        }
        // The parameter exists and has length 3 (resolved above).
        let _ = ctx.set_param(obstacle, &p_o);
    });
    Ok(())
}

/// Tracking angle, target distance and obstacle distance over time.
fn task_based_series(r: &Record) -> [Vec<f64>; 3] {
    let alpha = angle_series(r, "uav", |_| TARGET);
    let target = TARGET.map(|v| vec![v; r.len()]);
    let d_target = distance_to(r, "uav", [&target[0], &target[1], &target[2]]);
    let o: [Vec<f64>; 3] = tracked_array(r, "obstacle.p_o");
    let d_obstacle = distance_to(r, "uav", [&o[0], &o[1], &o[2]]);
    [alpha, d_target, d_obstacle]
}

fn derived_task_based(r: &Record) -> Vec<Series> {
    let [alpha, d_target, d_obstacle] = task_based_series(r);
    let bearing = bearing_swept(r);
    vec![
        series("tracking angle", alpha),
        series("target distance", d_target),
        series("obstacle distance", d_obstacle),
        series("bearing around target", bearing),
    ]
}

/// The UAV's bearing around the target, unwrapped [rad].
fn bearing_swept(r: &Record) -> Vec<f64> {
    let p = positions(r, "uav");
    let bearing: Vec<f64> = (0..r.len())
        .map(|k| {
            let x = row(&p, k);
            (x[1] - TARGET[1]).atan2(x[0] - TARGET[0])
        })
        .collect();
    unwrap_angles(&bearing)
}

/// Table 5.1 after the initial phase: tracking angle <= 0.5 rad, 0.7 m <= target distance <=
/// 2 m, obstacle distance >= 0.6 m (the worst run's 0.601 m). That the obstacle provoked an
/// evasion is checked too: it came within 1.2 m and the UAV moved around the target.
fn check_task_based(r: &Record) -> Check {
    let [alpha, d_target, d_obstacle] = task_based_series(r);
    let from = step_at(r, TBS_INITIAL);
    let mut c = Check::default();
    // Without an early return: the lines below stay informative after a shorter run.
    ran_until(&mut c, &[r], TBS_DURATION);
    c.at_most(
        format!("max tracking angle for t >= {TBS_INITIAL} s [rad]"),
        max_from(&alpha, from),
        0.5,
    );
    c.at_least("min target distance [m]", min_from(&d_target, from), 0.7);
    c.at_most("max target distance [m]", max_from(&d_target, from), 2.0);
    let d_obs = min_from(&d_obstacle, from);
    c.at_least("min obstacle distance [m]", d_obs, 0.6);
    c.at_most(
        "the obstacle came close: min obstacle distance [m]",
        d_obs,
        1.2,
    );
    let bearing = bearing_swept(r);
    let swept = max_from(&bearing, from) - min_from(&bearing, from);
    c.at_least("evasion around the target: bearing swept [rad]", swept, 1.0);
    check_input_limits(&mut c, r, &["uav"]);
    c.at_most(
        "refused or recovered updates",
        failed_updates(r) as f64,
        0.0,
    );
    c
}

// ---- unidirectional sensor-constrained tracking (§7.5.2) --------------------------------------

/// Simulated duration [s] (the thesis: 90 s; 30 s hold more than one circle of UAV2, period
/// 2 pi / 0.3 = 21 s, after the 10 s the check leaves for convergence).
const PAIR_DURATION: f64 = 30.0;
/// The check holds from this time on (§7.5.2: "For t >= 10 s").
const PAIR_INITIAL: f64 = 10.0;
/// Starts (not given for the simulation): UAV2 on its circle at `x_des,2(0)`, UAV1 1 m behind
/// it, both facing +x at the circle's height; UAV1 starts at `d_min` and below the cone, so
/// the distance first grows as in the thesis's initial phase.
const UAV1_X0: [f64; 7] = [-0.5, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0];
const UAV2_X0: [f64; 7] = [0.5, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0];

/// `x_des,2` (7.42): the circle of radius 0.5 m at 1 m altitude, 0.3 rad/s. Its direction
/// vector entries are 0 as printed: with a unit `(ox, oy)` that term is constant except for
/// the growth of `|o|` under the Euler prediction, a slight yaw-rate penalty.
fn circle(t: f64) -> [f64; 7] {
    let w = 0.3 * t;
    [0.5 * w.cos(), 0.5 * w.sin(), 1.0, 0.0, 0.0, 0.0, 0.0]
}

/// sensor-tracking-pair (§7.5.2): the OCP (7.32) on two RHMDVs (3.29) with (7.33)-(7.40); the
/// cone, cohesion and minimum-distance couplings act on UAV1 only; barrier input limits
/// q = 1e-4 on both; UAV2's target `x_des,2(t)` (7.42) is set by the step hook before every
/// update.
fn build_pair(options: &Options) -> Result<Prepared, ScenarioError> {
    let mut c = Composition::new();
    // (7.33): UAV1 only damps its velocities (x_des,1 = 0, (7.41)).
    let u1 = add_agent(
        &mut c,
        Rhmdv,
        "uav1",
        &[
            ("weight_x", &[0.0, 0.0, 0.0, 0.0, 0.0, 0.7, 0.7]),
            ("weight_u", &[1.0; 4]),
            ("x_des", &[0.0; 7]),
        ],
    )?;
    // (7.34): UAV2 tracks its circle.
    let u2 = add_agent(
        &mut c,
        Rhmdv,
        "uav2",
        &[
            ("weight_x", &[1.5, 1.5, 1.6, 1.0, 1.0, 0.0, 0.0]),
            ("weight_u", &[1.0; 4]),
            ("x_des", &circle(0.0)),
        ],
    )?;
    // (7.35): barrier input limits, q = 1e-4, on both.
    for a in [u1, u2] {
        add_constraint(&mut c, InputLimitsBarrier, a, &[("limits.weight", &[1e-4])])?;
    }
    // (7.32): cone, cohesion and CA act on UAV1 only (the couplings are `acts_on(i)`).
    add_coupling(&mut c, SensorConePair, u1, u2, &CONE)?;
    // (7.37): d_min 1, outer 0.4, kappa_H 4.5, kappa_G 1e-3, kappa_A 3.
    let [kh, kg] = weighted(0.4, 4.5, 1e-3);
    add_coupling(
        &mut c,
        MinDistancePair,
        u1,
        u2,
        &[
            ("d_min", &[1.0]),
            ("kappa_h", &[kh]),
            ("kappa_g", &[kg]),
            ("kappa_a", &[3.0]),
        ],
    )?;
    // (7.38): d_max 2, outer 0.4, kappa_H 1.5, kappa_G 1e-3, kappa_A 3.
    let [kh, kg] = weighted(0.4, 1.5, 1e-3);
    add_coupling(
        &mut c,
        MaxDistancePair,
        u1,
        u2,
        &[
            ("d_max", &[2.0]),
            ("kappa_h", &[kh]),
            ("kappa_g", &[kg]),
            ("kappa_a", &[3.0]),
        ],
    )?;
    let p1 = direction_plant(&c, u1, Rhmdv, &UAV1_X0)?;
    let p2 = direction_plant(&c, u2, Rhmdv, &UAV2_X0)?;
    let mut cl = closed_loop(c, &TUNING, options, vec![(u1, p1), (u2, p2)])?;
    cl.track_param("uav2", "x_des")?;
    // The moving target: x_des,2(t) set before every update (constant over the horizon).
    let target = cl.param_index("uav2", "x_des")?;
    cl.set_hook(move |ctx| {
        let _ = ctx.set_param(target, &circle(ctx.t));
    });
    let mut plots = standard_plots(0, "sensor-tracking-pair", &cl);
    plots.push(derived_plot(
        "sensor-tracking-pair tracking angle",
        "angle [rad]",
        &["tracking angle"],
    ));
    plots.push(derived_plot(
        "sensor-tracking-pair distance",
        "distance [m]",
        &["distance", "uav2 tracking error"],
    ));
    Ok(Prepared {
        runs: vec![Run {
            label: "main",
            closed_loop: cl,
        }],
        duration: options.duration_or(PAIR_DURATION),
        check: Box::new(|records| check_pair(records[0])),
        derived: Box::new(|records| derived_pair(records[0])),
        plots,
    })
}

/// Tracking angle (7.43) of UAV2 seen by UAV1, their distance, UAV2's error to its circle.
fn pair_series(r: &Record) -> [Vec<f64>; 3] {
    let p2 = positions(r, "uav2");
    let alpha = angle_series(r, "uav1", |k| row(&p2, k));
    let d = distance(r, "uav1", "uav2");
    let w: Vec<[f64; 7]> = r.time().iter().map(|&t| circle(t)).collect();
    let w: [Vec<f64>; 3] = std::array::from_fn(|k| w.iter().map(|x| x[k]).collect());
    let error = distance_to(r, "uav2", [&w[0], &w[1], &w[2]]);
    [alpha, d, error]
}

fn derived_pair(r: &Record) -> Vec<Series> {
    let [alpha, d, error] = pair_series(r);
    vec![
        series("tracking angle", alpha),
        series("distance", d),
        series("uav2 tracking error", error),
    ]
}

/// §7.5.2: for t >= 10 s, tracking angle <= 0.5 rad and 1 m <= distance <= 2 m.
fn check_pair(r: &Record) -> Check {
    let [alpha, d, _] = pair_series(r);
    let from = step_at(r, PAIR_INITIAL);
    let mut c = Check::default();
    ran_until(&mut c, &[r], PAIR_DURATION);
    c.at_most(
        format!("max tracking angle for t >= {PAIR_INITIAL} s [rad]"),
        max_from(&alpha, from),
        0.5,
    );
    c.at_least("min distance [m]", min_from(&d, from), 1.0);
    c.at_most("max distance [m]", max_from(&d, from), 2.0);
    check_input_limits(&mut c, r, &["uav1", "uav2"]);
    c.at_most(
        "refused or recovered updates",
        failed_updates(r) as f64,
        0.0,
    );
    c
}
