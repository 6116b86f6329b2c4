//! Single-UAV scenarios of chapters 3 and 5: pose tracking of the AR.Drone 2.0 and the DJI M100
//! (thesis §5.3), the yaw wrap of the angle representation against the direction vector
//! (§3.5), and target position control of a moving target (§5.4).
//!
//! Every plant is the prediction model itself, stepped with explicit Euler at the controller
//! rate (the thesis's V-REP set-up, §5.3.1), direction vectors renormalised after every step
//! (3.45). Choices where the thesis is silent (details at each item):
//! - pose tracking: one run with all sixteen pose steps of TC1-TC4 as timed `x_des` events,
//!   a 1 m square, holds of 12 s (15 s for the pi steps of TC3), |u| <= 1 by the relaxed
//!   barrier (weight 1e-3);
//! - yaw-wrap: two runs side by side, the target yaw 3pi/4 -> -3pi/4 (10 s) -> pi (20 s), a
//!   yaw drift of 0.02 rad/s in both plants (the disturbance that makes the thesis's drone
//!   overshoot pi), Q = 1 on position and attitude, R = I, barrier limits;
//! - target position control: four runs (ramp and 1.5 m square, without and with the outer
//!   loop), 60 s each, barrier limits. The thesis's "error -> 0 with TPC" holds only
//!   asymptotically with ki = 0.001 (time constant (1 + kp) / ki = 3000 s); see
//!   [`check_tpc`].

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI, TAU};

use denmpc::closed_loop::{ClosedLoop, Record};
use denmpc::compose::Composition;

use super::common::{
    Options, Tuning, add_agent_from, add_constraint, check_input_limits, closed_loop, derived_plot,
    direction_plant, distance_to, failed_updates, heading, plant, ran_until, schedule_param,
    series, settling_time, standard_plots, state, step_at, tracked_array, unwrap_angles,
    wrap_angle,
};
use super::{Check, Prepared, Run, Scenario, ScenarioError, number};
use crate::models::{Hmdv, Rhmdv, Rhmy};
use crate::terms::InputLimitsBarrier;

pub(super) fn scenarios() -> Vec<Scenario> {
    vec![
        Scenario {
            id: "pose-tracking-ardrone",
            section: "5.3.1",
            title: "AR.Drone 2.0 HMDV (3.49): pose steps of test cases TC1-TC4",
            thesis_time: "mean 0.37 ms",
            duration: POSE_DURATION,
            build: build_ardrone,
        },
        Scenario {
            id: "pose-tracking-dji",
            section: "5.3.2",
            title: "DJI M100 HMDV (3.55): pose steps of test cases TC1-TC4",
            thesis_time: "mean 0.43 ms",
            duration: POSE_DURATION,
            build: build_dji,
        },
        Scenario {
            id: "yaw-wrap",
            section: "3.5",
            title: "RHMY with yaw-angle error vs RHMDV with direction vector, target yaw past +-pi",
            thesis_time: "-",
            duration: YAW_DURATION,
            build: build_yaw_wrap,
        },
        Scenario {
            id: "target-position-control",
            section: "5.4",
            title: "RHMY (5.32) tracking a moving target without and with the TPC outer loop (5.43)",
            thesis_time: "~1 ms max",
            duration: TPC_DURATION,
            build: build_tpc,
        },
    ]
}

/// The pose-tracking parametrisation (5.20)-(5.21), also used by yaw-wrap.
const POSE_TUNING: Tuning = Tuning {
    zeta: 1.0,
    alpha: 1.0,
    dt: 0.01,
    horizon: 1.0,
    stages: 10,
    h: 1e-3,
    rtol: 1e-8,
    kmax: 10,
};

// ---- pose tracking (§5.3) ---------------------------------------------------------------------

/// A test case of §5.3.1: name, how long each of its poses is held in seconds (the thesis
/// does not say) and four pose steps `(x, y, z, yaw)`.
type TestCase = (&'static str, f64, [[f64; 4]; 4]);

/// The four test cases of §5.3.1 from the hover at `(0, 0, 1.5)` with yaw 0. The thesis gives
/// no square size: a 1 m square with corners (0,0), (1,0), (1,1), (0,1) (the 1 m steps of
/// Figure 5.2a).
/// - TC1: the square at yaw 0, z 1.5;
/// - TC2: the square facing its centre (0.5, 0.5): yaw 3pi/4, -3pi/4, -pi/4, pi/4;
/// - TC3: yaw steps of pi at (0, 0, 1.5), from TC2's final pi/4. A step of exactly pi starts
///   on the saddle of the attitude penalty (3.38) (o = -o_des, zero gradient, §3.5); the
///   noise-free plant leaves it only as the small residual of the previous step grows
///   (3-6 s), hence the longer hold;
/// - TC4: z steps 1.5 -> 2.0 -> 1.5 at yaw 0.
const TEST_CASES: [TestCase; 4] = [
    (
        "TC1",
        12.0,
        [
            [1.0, 0.0, 1.5, 0.0],
            [1.0, 1.0, 1.5, 0.0],
            [0.0, 1.0, 1.5, 0.0],
            [0.0, 0.0, 1.5, 0.0],
        ],
    ),
    (
        "TC2",
        12.0,
        [
            [1.0, 0.0, 1.5, 3.0 * FRAC_PI_4],
            [1.0, 1.0, 1.5, -3.0 * FRAC_PI_4],
            [0.0, 1.0, 1.5, -FRAC_PI_4],
            [0.0, 0.0, 1.5, FRAC_PI_4],
        ],
    ),
    (
        "TC3",
        15.0,
        [
            [0.0, 0.0, 1.5, FRAC_PI_4 - PI],
            [0.0, 0.0, 1.5, FRAC_PI_4],
            [0.0, 0.0, 1.5, FRAC_PI_4 - PI],
            [0.0, 0.0, 1.5, FRAC_PI_4],
        ],
    ),
    (
        "TC4",
        12.0,
        [
            [0.0, 0.0, 2.0, 0.0],
            [0.0, 0.0, 1.5, 0.0],
            [0.0, 0.0, 2.0, 0.0],
            [0.0, 0.0, 1.5, 0.0],
        ],
    ),
];

/// Every step of every test case, one after the other from t = 0.
const POSE_DURATION: f64 =
    4.0 * (TEST_CASES[0].1 + TEST_CASES[1].1 + TEST_CASES[2].1 + TEST_CASES[3].1);

/// The pose steps: `(test case, start time, hold, pose)`.
fn pose_steps() -> Vec<(usize, f64, f64, [f64; 4])> {
    let mut t = 0.0;
    let mut out = Vec::new();
    for (case, (_, hold, poses)) in TEST_CASES.iter().enumerate() {
        for pose in poses {
            out.push((case, t, *hold, *pose));
            t += hold;
        }
    }
    out
}

/// A pose step converged once the position error is below this (m) ...
const POSE_TOL_P: f64 = 0.05;
/// ... and the yaw error below this (rad).
const POSE_TOL_YAW: f64 = 0.05;

/// `x_des` of the HMDV for a pose `(x, y, z, yaw)`: position and direction vector (3.31).
fn hmdv_target(p: [f64; 4]) -> [f64; 9] {
    [p[0], p[1], p[2], p[3].cos(), p[3].sin(), 0.0, 0.0, 0.0, 0.0]
}

/// pose-tracking-ardrone (§5.3.1): HMDV with the AR.Drone 2.0 parameters (3.49), Q (5.24),
/// R (5.25).
fn build_ardrone(options: &Options) -> Result<Prepared, ScenarioError> {
    pose_tracking(&Hmdv::DEFAULT_PARAMS, [1.0; 4], options)
}

/// pose-tracking-dji (§5.3.2): HMDV with the DJI M100 parameters (3.55), Q (5.28), R (5.29).
fn build_dji(options: &Options) -> Result<Prepared, ScenarioError> {
    pose_tracking(&Hmdv::PARAMS_DJI_M100, [10.0, 10.0, 10.0, 1.0], options)
}

/// The OCP (5.16)-(5.19): quadratic pose tracking with Q = diag(1,1,1,1,1,0,0,0,0), the input
/// limits (5.18) |u| <= 1 by the relaxed barrier (weight 1e-3, our choice: it adds no
/// variables), all sixteen steps of TC1-TC4 in one run as timed `x_des` events.
fn pose_tracking(
    model: &[f64],
    weight_u: [f64; 4],
    options: &Options,
) -> Result<Prepared, ScenarioError> {
    let x0 = hmdv_target([0.0, 0.0, 1.5, 0.0]);
    let mut c = Composition::new();
    let q = [1.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0];
    let a = add_agent_from(
        &mut c,
        Hmdv,
        "uav",
        model,
        &[("weight_x", &q), ("weight_u", &weight_u), ("x_des", &x0)],
    )?;
    add_constraint(&mut c, InputLimitsBarrier, a, &[])?;
    let p = direction_plant(&c, a, Hmdv, &x0)?;
    let mut cl = closed_loop(c, &POSE_TUNING, options, vec![(a, p)])?;
    cl.track_param("uav", "x_des")?;
    let steps: Vec<(f64, Vec<f64>)> = pose_steps()
        .iter()
        .map(|&(_, t, _, pose)| (t, hmdv_target(pose).to_vec()))
        .collect();
    schedule_param(&mut cl, "uav", "x_des", &steps)?;
    let mut plots = standard_plots(0, "pose", &cl);
    plots.push(derived_plot(
        "pose tracking errors",
        "e_p [m], e_yaw [rad]",
        &["e_p", "e_yaw"],
    ));
    plots.push(derived_plot("pose yaw", "yaw [rad]", &["yaw", "yaw_des"]));
    Ok(Prepared {
        runs: vec![Run {
            label: "pose",
            closed_loop: cl,
        }],
        duration: options.duration_or(POSE_DURATION),
        check: Box::new(|records: &[&Record]| check_pose(records[0])),
        derived: Box::new(|records: &[&Record]| {
            let e = PoseErrors::of(records[0]);
            vec![
                series("e_p", e.position),
                series("e_yaw", e.yaw),
                series("yaw", heading(records[0], "uav")),
                series("yaw_des", e.yaw_des),
            ]
        }),
        plots,
    })
}

/// Position (5.22) and orientation (5.23) tracking errors of the agent `uav` against its
/// tracked `x_des`.
struct PoseErrors {
    position: Vec<f64>,
    yaw: Vec<f64>,
    yaw_des: Vec<f64>,
}

impl PoseErrors {
    fn of(r: &Record) -> Self {
        let des: [Vec<f64>; 5] = tracked_array(r, "uav.x_des");
        let position = distance_to(r, "uav", [&des[0], &des[1], &des[2]]);
        let yaw_des: Vec<f64> = des[4]
            .iter()
            .zip(&des[3])
            .map(|(s, c)| s.atan2(*c))
            .collect();
        let yaw = heading(r, "uav")
            .iter()
            .zip(&yaw_des)
            .map(|(y, d)| wrap_angle(d - y).abs())
            .collect();
        Self {
            position,
            yaw,
            yaw_des,
        }
    }
}

/// Every step converges: per test case, the longest time until the errors stay below
/// ([`POSE_TOL_P`], [`POSE_TOL_YAW`]) must leave two seconds of the hold, and the largest
/// error at the end of a step must be below half of them (still converging).
fn check_pose(r: &Record) -> Check {
    let mut c = Check::default();
    if !ran_until(&mut c, &[r], POSE_DURATION) {
        return c;
    }
    let e = PoseErrors::of(r);
    let joint: Vec<f64> = e
        .position
        .iter()
        .zip(&e.yaw)
        .map(|(p, y)| (p / POSE_TOL_P).max(y / POSE_TOL_YAW))
        .collect();
    let steps = pose_steps();
    for (case, (name, hold, _)) in TEST_CASES.iter().enumerate() {
        let (mut settle, mut end_p, mut end_yaw) = (0.0f64, 0.0f64, 0.0f64);
        for &(_, t0, _, _) in steps.iter().filter(|s| s.0 == case) {
            let (from, to) = (step_at(r, t0), step_at(r, t0 + hold));
            settle = settle.max(settling_time(r.time(), &joint, from, to, 1.0));
            end_p = end_p.max(e.position[to - 1]);
            end_yaw = end_yaw.max(e.yaw[to - 1]);
        }
        c.at_most(
            format!(
                "{name}: longest settling time of its steps to {POSE_TOL_P} m and {POSE_TOL_YAW} rad [s]"
            ),
            settle,
            hold - 2.0,
        );
        c.at_most(
            format!("{name}: largest position error at the end of a step [m]"),
            end_p,
            POSE_TOL_P / 2.0,
        );
        c.at_most(
            format!("{name}: largest yaw error at the end of a step [rad]"),
            end_yaw,
            POSE_TOL_YAW / 2.0,
        );
    }
    check_input_limits(&mut c, r, &["uav"]);
    c.at_most(
        "refused or recovered updates",
        failed_updates(r) as f64,
        0.0,
    );
    c
}

// ---- yaw wrap (§3.5) --------------------------------------------------------------------------

/// Target yaw: 3pi/4 from the start (yaw 0), -3pi/4 at t = 10 s (+pi/2 across the wrap),
/// pi at t = 20 s (on the wrap) held to the end.
const YAW_STEPS: [(f64, f64); 3] = [(0.0, 3.0 * FRAC_PI_4), (10.0, -3.0 * FRAC_PI_4), (20.0, PI)];
const YAW_DURATION: f64 = 45.0;
/// A constant yaw-rate disturbance (rad/s) in both plants (airflow, asymmetric rotors: the
/// thesis's real drone overshoots pi through disturbance, §3.5).
const YAW_DRIFT: f64 = 0.02;

/// yaw-wrap (§3.5, Figures 3.4 and 3.6): the RHMY (3.27) with the usual quadratic yaw-angle
/// error e = yaw_des - yaw against the RHMDV (3.37) with the direction-vector penalty (3.38),
/// both with parameter set (3.29), the pose-tracking settings (5.20)-(5.21), Q = 1 on
/// position and attitude (yaw, resp. ox and oy), R = I, barrier input limits (1e-3). The
/// RHMY plant measures its yaw in (-pi, pi] as a real attitude estimate does; both plants
/// turn with the yaw drift [`YAW_DRIFT`] the controller does not model.
fn build_yaw_wrap(options: &Options) -> Result<Prepared, ScenarioError> {
    let dt = POSE_TUNING.dt;
    let yaw0 = YAW_STEPS[0].1;

    let mut c = Composition::new();
    let x0 = [0.0, 0.0, 1.5, 0.0, 0.0, 0.0];
    let des = [0.0, 0.0, 1.5, yaw0, 0.0, 0.0];
    let q = [1.0, 1.0, 1.0, 1.0, 0.0, 0.0];
    let a = add_agent_from(
        &mut c,
        Rhmy,
        "uav",
        &Rhmy::DEFAULT_PARAMS,
        &[("weight_x", &q), ("x_des", &des)],
    )?;
    add_constraint(&mut c, InputLimitsBarrier, a, &[])?;
    let p = plant(&c, a, Rhmy, &x0)?.with_hook(Box::new(move |x: &mut [f64]| {
        x[Rhmy::STATE_YAW] = wrap_angle(x[Rhmy::STATE_YAW] + YAW_DRIFT * dt);
    }));
    let mut angle = closed_loop(c, &POSE_TUNING, options, vec![(a, p)])?;
    let steps: Vec<(f64, Vec<f64>)> = YAW_STEPS[1..]
        .iter()
        .map(|&(t, yaw)| (t, vec![0.0, 0.0, 1.5, yaw, 0.0, 0.0]))
        .collect();
    schedule_param(&mut angle, "uav", "x_des", &steps)?;

    let mut c = Composition::new();
    let x0 = [0.0, 0.0, 1.5, 1.0, 0.0, 0.0, 0.0];
    let dv = |yaw: f64| vec![0.0, 0.0, 1.5, yaw.cos(), yaw.sin(), 0.0, 0.0];
    let q = [1.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0];
    let a = add_agent_from(
        &mut c,
        Rhmdv,
        "uav",
        &Rhmdv::DEFAULT_PARAMS,
        &[("weight_x", &q), ("x_des", &dv(yaw0))],
    )?;
    add_constraint(&mut c, InputLimitsBarrier, a, &[])?;
    let (sin, cos) = (YAW_DRIFT * dt).sin_cos();
    let p = direction_plant(&c, a, Rhmdv, &x0)?.with_hook(Box::new(move |x: &mut [f64]| {
        let (ox, oy) = (x[Rhmdv::STATE_OX], x[Rhmdv::STATE_OY]);
        x[Rhmdv::STATE_OX] = cos * ox - sin * oy;
        x[Rhmdv::STATE_OY] = sin * ox + cos * oy;
    }));
    let mut direction = closed_loop(c, &POSE_TUNING, options, vec![(a, p)])?;
    let steps: Vec<(f64, Vec<f64>)> = YAW_STEPS[1..].iter().map(|&(t, y)| (t, dv(y))).collect();
    schedule_param(&mut direction, "uav", "x_des", &steps)?;

    let mut plots = standard_plots(0, "angle", &angle);
    plots.extend(standard_plots(1, "direction-vector", &direction));
    plots.push(derived_plot(
        "yaw: angle error vs direction vector",
        "yaw [rad]",
        &["yaw_des", "angle yaw", "direction-vector yaw"],
    ));
    Ok(Prepared {
        runs: vec![
            Run {
                label: "angle",
                closed_loop: angle,
            },
            Run {
                label: "direction-vector",
                closed_loop: direction,
            },
        ],
        duration: options.duration_or(YAW_DURATION),
        check: Box::new(|records: &[&Record]| check_yaw_wrap(records[0], records[1])),
        derived: Box::new(|records: &[&Record]| {
            let (a, d) = (YawSeries::angle(records[0]), YawSeries::dv(records[1]));
            vec![
                series("yaw_des", a.target),
                series("angle yaw", a.yaw),
                series("angle yaw error", a.error),
                series("direction-vector yaw", d.yaw),
                series("direction-vector yaw error", d.error),
            ]
        }),
        plots,
    })
}

/// Measured yaw in (-pi, pi], its target and the wrapped absolute error.
struct YawSeries {
    yaw: Vec<f64>,
    target: Vec<f64>,
    error: Vec<f64>,
}

impl YawSeries {
    fn angle(r: &Record) -> Self {
        Self::new(r, state(r, "uav", "yaw"))
    }

    fn dv(r: &Record) -> Self {
        Self::new(r, heading(r, "uav"))
    }

    fn new(r: &Record, yaw: Vec<f64>) -> Self {
        let target: Vec<f64> = r
            .time()
            .iter()
            .map(|&t| {
                let k = YAW_STEPS.iter().rposition(|s| s.0 <= t + 1e-9).unwrap_or(0);
                YAW_STEPS[k].1
            })
            .collect();
        let error = yaw
            .iter()
            .zip(&target)
            .map(|(y, d)| wrap_angle(d - y).abs())
            .collect();
        Self { yaw, target, error }
    }
}

/// The angle form turns the long way and cannot hold yaw = pi; the direction vector turns
/// the short way and converges.
fn check_yaw_wrap(angle: &Record, dv: &Record) -> Check {
    let mut c = Check::default();
    if !ran_until(&mut c, &[angle, dv], YAW_DURATION) {
        return c;
    }
    let (a, d) = (YawSeries::angle(angle), YawSeries::dv(dv));
    let at = |r: &Record, t: f64| step_at(r, t).min(r.len().saturating_sub(1));
    let (a_unwrapped, d_unwrapped) = (unwrap_angles(&a.yaw), unwrap_angles(&d.yaw));
    let (t1, t2) = (YAW_STEPS[1].0, YAW_STEPS[2].0);
    // Phase 1: both reach 3pi/4 (no wrap involved).
    let k = at(angle, t1) - 1;
    c.at_most("angle form: yaw error at t = 10 s [rad]", a.error[k], 0.05);
    let k = at(dv, t1) - 1;
    c.at_most(
        "direction vector: yaw error at t = 10 s [rad]",
        d.error[k],
        0.05,
    );
    // Phase 2: 3pi/4 -> -3pi/4, +pi/2 the short way.
    let turn = |u: &[f64], r: &Record| u[at(r, t2) - 1] - u[at(r, t1)];
    c.at_most(
        "angle form: rotation 3pi/4 -> -3pi/4 (short way +pi/2), long way is <= -pi [rad]",
        turn(&a_unwrapped, angle),
        -PI,
    );
    let dv_turn = turn(&d_unwrapped, dv);
    c.at_most(
        "direction vector: |rotation 3pi/4 -> -3pi/4 - pi/2| [rad]",
        (dv_turn - FRAC_PI_2).abs(),
        0.1,
    );
    // Phase 3: target pi, from 10 s after the step to the end.
    let (from, end) = (at(angle, t2 + 10.0), angle.len().saturating_sub(1));
    let revolutions = (a_unwrapped[end] - a_unwrapped[from]).abs() / TAU;
    c.at_least(
        "angle form: full revolutions while holding yaw_des = pi (t >= 30 s)",
        revolutions,
        1.0,
    );
    c.at_least(
        "angle form: largest yaw error while holding pi (t >= 30 s) [rad]",
        a.error[from..].iter().copied().fold(0.0, f64::max),
        FRAC_PI_2,
    );
    let from = at(dv, t2 + 10.0);
    c.at_most(
        "direction vector: largest yaw error while holding pi (t >= 30 s) [rad]",
        d.error[from..].iter().copied().fold(0.0, f64::max),
        0.05,
    );
    c
}

// ---- target position control (§5.4) -----------------------------------------------------------

/// The §5.4 parametrisation (5.36)-(5.37).
const TPC_TUNING: Tuning = Tuning {
    zeta: 10.0,
    alpha: 1.0,
    dt: 0.1,
    horizon: 1.0,
    stages: 10,
    h: 1e-3,
    rtol: 1e-8,
    kmax: 10,
};
const TPC_DURATION: f64 = 60.0;
/// Target speed v0 in m/s (5.38).
const V0: f64 = 0.2;
/// Side of the square of the experiment (m).
const SQUARE: f64 = 1.5;
/// Target altitude (m).
const Z_DES: f64 = 1.5;
/// TPC gains (kp, ki) of the x and y channels (§5.4, experimental validation).
const TPC_GAINS: [(f64, f64); 2] = [(2.0, 0.001), (3.0, 0.001)];

/// The moving target w(t) in the xy plane.
type Reference = fn(f64) -> [f64; 2];

/// The ramp (5.38): 0.2 m/s along x.
fn ramp(t: f64) -> [f64; 2] {
    [V0 * t, 0.0]
}

/// The square of side 1.5 m, anticlockwise from the origin at 0.2 m/s.
fn square(t: f64) -> [f64; 2] {
    let s = (V0 * t).rem_euclid(4.0 * SQUARE);
    let (edge, f) = ((s / SQUARE).floor(), s % SQUARE);
    match edge as u8 {
        0 => [f, 0.0],
        1 => [SQUARE, f],
        2 => [SQUARE - f, SQUARE],
        _ => [0.0, SQUARE - f],
    }
}

/// One §5.4 closed loop: RHMY (5.32), x(0) = 0 (5.34), Q and R (5.35) (velocity target 0,
/// which the thesis chose to exacerbate the lag), input limits (5.33) by the relaxed barrier
/// (the thesis names no method), and the target w(t) in the step hook. With `tpc`, the hook
/// is the outer PI loop (5.43) per channel, x_des = w + kp e + ki int e, e = w - x, the
/// integral by the rectangle rule over the control interval; without it x_des = w.
/// Allocation-free: the hook writes `x_des` through a resolved [`denmpc::ParamIndex`].
fn tpc_loop(
    reference: Reference,
    tpc: bool,
    options: &Options,
) -> Result<ClosedLoop, ScenarioError> {
    let mut c = Composition::new();
    let a = add_agent_from(
        &mut c,
        Rhmy,
        "uav",
        &Rhmy::PARAMS_SET_5_32,
        &[
            ("weight_x", &[1.0, 1.0, 8.0, 3.0, 1.5, 1.5]),
            ("weight_u", &[1.5, 1.5, 3.0, 3.1]),
            ("x_des", &[0.0, 0.0, Z_DES, 0.0, 0.0, 0.0]),
        ],
    )?;
    add_constraint(&mut c, InputLimitsBarrier, a, &[])?;
    let p = plant(&c, a, Rhmy, &[0.0; 6])?;
    let mut cl = closed_loop(c, &TPC_TUNING, options, vec![(a, p)])?;
    cl.track_param("uav", "x_des")?;
    let target = cl.param_index("uav", "x_des")?;
    let ix = [
        cl.composition().state_index(a, "x")?,
        cl.composition().state_index(a, "y")?,
    ];
    let gains = if tpc { TPC_GAINS } else { [(0.0, 0.0); 2] };
    let dt = TPC_TUNING.dt;
    let mut integral = [0.0; 2];
    let mut x_des = [0.0, 0.0, Z_DES, 0.0, 0.0, 0.0];
    cl.set_hook(move |ctx| {
        let w = reference(ctx.t);
        for ch in 0..2 {
            let e = w[ch] - ctx.x[ix[ch]];
            let (kp, ki) = gains[ch];
            x_des[ch] = w[ch] + kp * e + ki * integral[ch];
            integral[ch] += e * dt;
        }
        // Cannot fail: the index is live and the values finite while the measurement is.
        let _ = ctx.set_param(target, &x_des);
    });
    Ok(cl)
}

/// target-position-control (§5.4, Figures 5.11, 5.16-5.19): four runs, the ramp (5.38) and
/// the 1.5 m square at 0.2 m/s, each without and with TPC. The thesis's ramp simulation uses
/// only the x channel (kp 2, ki 0.001); its square experiment adds the y channel (kp 3,
/// ki 0.001); both runs with TPC use both channels.
fn build_tpc(options: &Options) -> Result<Prepared, ScenarioError> {
    let runs = vec![
        Run {
            label: "ramp",
            closed_loop: tpc_loop(ramp, false, options)?,
        },
        Run {
            label: "ramp-tpc",
            closed_loop: tpc_loop(ramp, true, options)?,
        },
        Run {
            label: "square",
            closed_loop: tpc_loop(square, false, options)?,
        },
        Run {
            label: "square-tpc",
            closed_loop: tpc_loop(square, true, options)?,
        },
    ];
    let mut plots = Vec::new();
    for (k, run) in runs.iter().enumerate() {
        plots.extend(standard_plots(k, run.label, &run.closed_loop));
    }
    plots.push(derived_plot(
        "tracking error without and with TPC",
        "e_p [m]",
        &["ramp e_p", "ramp-tpc e_p", "square e_p", "square-tpc e_p"],
    ));
    Ok(Prepared {
        runs,
        duration: options.duration_or(TPC_DURATION),
        check: Box::new(check_tpc),
        derived: Box::new(|records: &[&Record]| {
            let mut out = Vec::new();
            for (r, (label, reference)) in records.iter().zip(TPC_RUNS) {
                let w: Vec<[f64; 2]> = r.time().iter().map(|&t| reference(t)).collect();
                for (k, axis) in ["x", "y"].iter().enumerate() {
                    let values = w.iter().map(|v| v[k]).collect();
                    out.push(series(&format!("{label} w_{axis}"), values));
                }
                out.push(series(&format!("{label} e_p"), tpc_error(r, reference)));
            }
            out
        }),
        plots,
    })
}

/// Labels and references of the four runs, in order.
const TPC_RUNS: [(&str, Reference); 4] = [
    ("ramp", ramp),
    ("ramp-tpc", ramp),
    ("square", square),
    ("square-tpc", square),
];

/// The position tracking error (5.22) against the true target (w(t), 1.5).
fn tpc_error(r: &Record, reference: Reference) -> Vec<f64> {
    let w: Vec<[f64; 2]> = r.time().iter().map(|&t| reference(t)).collect();
    let (wx, wy): (Vec<f64>, Vec<f64>) = w.iter().map(|v| (v[0], v[1])).unzip();
    let wz = vec![Z_DES; r.len()];
    distance_to(r, "uav", [&wx, &wy, &wz])
}

/// Without TPC the lag to the ramp is constant (5.30); with TPC the P part divides it by
/// 1 + kp and the I part makes it decay at the rate ki / (1 + kp) of (5.47); on the square the
/// TPC's error is much lower (Figures 5.18, 5.19).
///
/// In steady tracking of the ramp the MPC keeps the same offset x_des - x = lag whatever
/// x_des is, so (5.43) gives (1 + kp) e + ki int e = lag exactly, and
/// e(t) ~ lag / (1 + kp) exp(-ki t / (1 + kp)). With the thesis's ki = 0.001 that decay takes
/// thousands of seconds: "error -> 0" (Figure 5.16) holds only asymptotically; what the
/// simulation shows, and the check asserts, is the division by 1 + kp and the predicted rate.
fn check_tpc(records: &[&Record]) -> Check {
    let mut c = Check::default();
    if !ran_until(&mut c, records, TPC_DURATION) {
        return c;
    }
    // The x-channel error w_x - x of the two ramp runs.
    let lag_x = |r: &Record| -> Vec<f64> {
        let x = state(r, "uav", "x");
        r.time()
            .iter()
            .zip(&x)
            .map(|(&t, x)| ramp(t)[0] - x)
            .collect()
    };
    let r = records[0];
    let (e, e_tpc) = (lag_x(r), lag_x(records[1]));
    let last = r.len() - 1;
    let mid = step_at(r, r.time()[last] / 2.0);
    let (t_mid, t_end) = (r.time()[mid], r.time()[last]);
    let lag = e[last];
    c.at_least("ramp without TPC: lag w_x - x at the end [m]", lag, 0.1);
    c.at_most(
        format!(
            "ramp without TPC: |lag(t = {}) / lag(t = {}) - 1| (constant)",
            number(t_end),
            number(t_mid)
        ),
        (lag / e[mid] - 1.0).abs(),
        1e-3,
    );
    let (kp, ki) = TPC_GAINS[0];
    // The hook's rectangle rule: the integral before the last step.
    let integral: f64 = e_tpc[..last].iter().sum::<f64>() * TPC_TUNING.dt;
    c.at_most(
        "ramp with TPC: |((1 + kp) e + ki int e) / lag without TPC - 1| at the end (P and I part)",
        (((1.0 + kp) * e_tpc[last] + ki * integral) / lag - 1.0).abs(),
        0.01,
    );
    let rate = (e_tpc[mid] / e_tpc[last]).ln() / (t_end - t_mid);
    let predicted = ki / (1.0 + kp);
    c.at_most(
        format!(
            "ramp with TPC: decay rate of the lag (I part) vs ki/(1+kp) = {} 1/s: |rate/predicted - 1|",
            number(predicted)
        ),
        (rate / predicted - 1.0).abs(),
        0.05,
    );
    let e: Vec<Vec<f64>> = records
        .iter()
        .zip(TPC_RUNS)
        .map(|(r, (_, reference))| tpc_error(r, reference))
        .collect();
    // Second lap of the square (the first one contains the take-off to z = 1.5).
    let lap = 4.0 * SQUARE / V0;
    let r = records[2];
    let from = step_at(r, lap).min(last);
    let mean = |v: &[f64]| v[from..].iter().sum::<f64>() / (v.len() - from).max(1) as f64;
    let (sq, sq_tpc) = (mean(&e[2]), mean(&e[3]));
    c.at_most(
        format!(
            "square: mean error of the second lap, with TPC ({} m) / without ({} m)",
            number(sq_tpc),
            number(sq)
        ),
        sq_tpc / sq,
        0.5,
    );
    for (r, (label, _)) in records.iter().zip(TPC_RUNS) {
        c.at_most(
            format!("{label}: refused or recovered updates"),
            failed_updates(r) as f64,
            0.0,
        );
    }
    c
}
