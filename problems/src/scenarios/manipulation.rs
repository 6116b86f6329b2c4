//! Aerial manipulation (thesis chapter 6) and cooperative aerial manipulation (§7.5.4): the DJI
//! M100 HMDV (3.55) with the two-joint arm, its end effector tracked through the forward
//! kinematics (6.8) in the cost (6.10)/(7.53), the joint angles set by the pitch IK (6.15).
//!
//! Common choices:
//! - The HMDV has no pitch state; the UAV pitch fed to the FK and the IK is 0 (hover, the
//!   `pitch` parameter of [`EndEffectorTracking`]), so the IK gives `theta1 = theta2 =
//!   (pi/2 - pitch_E,des) / 2`.
//! - `|u| <= 1` (6.12)/(7.57) by the relaxed primal barrier (4.119) with weight 1e-3: cheap (no
//!   extra variables) and inactive near the hover where the tasks settle.
//! - Plants: the prediction model, explicit Euler at the controller rate, `(ox, oy)`
//!   renormalised after every step (3.45).
//! - End-effector positions for checks and plots come from [`end_effector_position`], the
//!   same chain as the DSL term (checked against it in `problems/tests/terms.rs`).

use std::cell::RefCell;
use std::f64::consts::FRAC_PI_6;
use std::rc::Rc;

use denmpc::closed_loop::{ClosedLoop, Record, StepContext};
use denmpc::compose::{Composition, Handle, ParamIndex};

use super::common::{
    Options, Series, Tuning, add_agent_from, add_constraint, add_coupling, add_named_constraint,
    check_input_limits, closed_loop, derived_plot, direction_plant, distance_to, failed_updates,
    positions, ran_until, row, schedule_param, series, standard_plots, state, step_at,
    tracked_array,
};
use super::{Check, Plot, Prepared, Run, Scenario, ScenarioError, number};
use crate::models::Hmdv;
use crate::terms::{
    ArmGeometry, CameraFacing, EndEffectorTracking, HeadingToObject, InputLimitsBarrier,
    end_effector_position, pitch_ik,
};

pub(super) fn scenarios() -> Vec<Scenario> {
    vec![
        Scenario {
            id: "muav-pose-tracking",
            section: "6.4.1",
            title: "DJI M100 MUAV: end effector to the corners of a square, pitch_E -30/0/30 deg",
            thesis_time: "mean 1.97 ms",
            duration: POSE_DURATION,
            build: build_pose,
        },
        Scenario {
            id: "muav-grasping",
            section: "6.4.2",
            title: "DJI M100 MUAV bottle grasping: home -> approach -> close gripper (2 s) -> home",
            thesis_time: "-",
            duration: GRASP_DURATION,
            build: build_grasping,
        },
        Scenario {
            id: "cooperative-manipulation",
            section: "7.5.4",
            title: "DJI M100 MUAV end-effector poses with an AR.Drone 2.0 facing it at 1.5 m",
            thesis_time: "mean 1.1 ms",
            duration: COOP_DURATION,
            build: build_cooperative,
        },
    ]
}

/// The pose-tracking settings of §5.3 ((5.20)-(5.21)), used by §6.4.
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

/// The joint angle for an end-effector pitch `pitch_e` [rad] at UAV pitch 0 (6.15).
fn joints(pitch_e: f64) -> f64 {
    pitch_ik(pitch_e, 0.0)
}

/// Adds the DJI M100 HMDV (3.55) named `name` with overrides.
fn add_dji(
    c: &mut Composition,
    name: &str,
    overrides: &[(&str, &[f64])],
) -> Result<Handle, ScenarioError> {
    add_agent_from(c, Hmdv, name, &Hmdv::PARAMS_DJI_M100, overrides)
}

/// The end-effector position of `agent` over time, with the joint angles tracked as
/// `"<ee>.theta1"` and `"<ee>.theta2"`.
fn end_effector(r: &Record, agent: &str, ee: &str) -> [Vec<f64>; 3] {
    let p = positions(r, agent);
    let o = [state(r, agent, "ox"), state(r, agent, "oy")];
    let [t1]: [Vec<f64>; 1] = tracked_array(r, &format!("{ee}.theta1"));
    let [t2]: [Vec<f64>; 1] = tracked_array(r, &format!("{ee}.theta2"));
    let g = ArmGeometry::default();
    let mut out: [Vec<f64>; 3] = Default::default();
    for k in 0..r.len() {
        let pe = end_effector_position(row(&p, k), row(&o, k), 0.0, t1[k], t2[k], &g);
        for d in 0..3 {
            out[d].push(pe[d]);
        }
    }
    out
}

/// Euclidean distance between two position series, step by step.
fn gap(a: &[Vec<f64>; 3], b: &[Vec<f64>; 3]) -> Vec<f64> {
    (0..a[0].len())
        .map(|k| {
            let (x, y) = (row(a, k), row(b, k));
            ((x[0] - y[0]).powi(2) + (x[1] - y[1]).powi(2) + (x[2] - y[2]).powi(2)).sqrt()
        })
        .collect()
}

/// `|o - o_des|` of an agent's direction vector against a tracked 2-vector series.
fn heading_error(r: &Record, agent: &str, o_des: &[Vec<f64>; 2]) -> Vec<f64> {
    let o = [state(r, agent, "ox"), state(r, agent, "oy")];
    (0..r.len())
        .map(|k| {
            let (a, b) = (row(&o, k), row(o_des, k));
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
        })
        .collect()
}

/// The end effector of agent `"muav"` (constraint `"ee"`) against a target over time.
struct EndEffector {
    position: [Vec<f64>; 3],
    target: [Vec<f64>; 3],
    /// `|p_E - target|`.
    error: Vec<f64>,
}

impl EndEffector {
    fn of(r: &Record, target: [Vec<f64>; 3]) -> Self {
        let position = end_effector(r, "muav", "ee");
        let error = gap(&position, &target);
        Self {
            position,
            target,
            error,
        }
    }

    /// Position and target series (`ee x`, .., `ee z des`).
    fn series(self) -> Vec<Series> {
        let [x, y, z] = self.position;
        let [xd, yd, zd] = self.target;
        vec![
            series("ee x", x),
            series("ee y", y),
            series("ee z", z),
            series("ee x des", xd),
            series("ee y des", yd),
            series("ee z des", zd),
        ]
    }
}

/// Plots of the end effector: position against its target, and the errors.
fn end_effector_plots(scenario: &str, errors: &[&str]) -> Vec<Plot> {
    let mut v = vec![derived_plot(
        &format!("{scenario} end effector"),
        "position [m]",
        &["ee x", "ee y", "ee z", "ee x des", "ee y des", "ee z des"],
    )];
    v.push(derived_plot(&format!("{scenario} errors"), "error", errors));
    v
}

// ---- end-effector pose tracking (§6.4.1) ------------------------------------------------------

/// How long each end-effector target is held [s] (not given; the steps of Figure 6.6 settle in
/// a few seconds).
const POSE_DWELL: f64 = 7.0;
/// End-effector height [m] (the thesis omits z steps, Figure 6.6).
const POSE_Z: f64 = 1.0;
/// The square (not given): 1 m side centred at the origin, flown counter-clockwise once per
/// pitch of the set {-30°, 0°, 30°}, as the three UAV heights of Figure 6.5 show.
const CORNERS: [[f64; 2]; 4] = [[0.5, 0.5], [-0.5, 0.5], [-0.5, -0.5], [0.5, -0.5]];
const PITCHES: [f64; 3] = [-FRAC_PI_6, 0.0, FRAC_PI_6];
const POSE_DURATION: f64 = POSE_DWELL * 12.0;
/// Start: hovering at the centre, 0.3 m above the end-effector plane, facing +x.
const POSE_X0: [f64; 9] = [0.0, 0.0, 1.3, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0];

/// Segment `k`: end-effector target, direction vector (pointing away from the centre:
/// "opposite to the direction of the centre") and end-effector pitch.
fn pose_segment(k: usize) -> ([f64; 3], [f64; 2], f64) {
    let [x, y] = CORNERS[k % 4];
    let n = (x * x + y * y).sqrt();
    ([x, y, POSE_Z], [x / n, y / n], PITCHES[(k / 4) % 3])
}

/// The HMDV target of segment `k`: only its direction vector is weighted (Table 6.2).
fn pose_x_des(o: [f64; 2]) -> Vec<f64> {
    vec![0.0, 0.0, 0.0, o[0], o[1], 0.0, 0.0, 0.0, 0.0]
}

/// muav-pose-tracking (§6.4.1): the OCP (6.10)-(6.13) with Table 6.2 (Q on the direction
/// vector and, lightly, the velocities; Q_ee = I3; R = diag(10,10,5,1); q_psi = 0) and the
/// pose-tracking settings. Twelve segments of 7 s: the four corners, once per end-effector
/// pitch; the targets, joint angles and direction-vector target change by timed `SetParam`
/// events.
fn build_pose(options: &Options) -> Result<Prepared, ScenarioError> {
    let (p0, o0, pitch0) = pose_segment(0);
    let mut c = Composition::new();
    // Table 6.2.
    let a = add_dji(
        &mut c,
        "muav",
        &[
            (
                "weight_x",
                &[0.0, 0.0, 0.0, 1.0, 1.0, 0.01, 0.01, 0.01, 0.0],
            ),
            ("weight_u", &[10.0, 10.0, 5.0, 1.0]),
            ("x_des", &pose_x_des(o0)),
        ],
    )?;
    add_named_constraint(
        &mut c,
        EndEffectorTracking,
        a,
        "ee",
        &[
            ("p_des", &p0),
            ("q_ee", &[1.0; 3]),
            ("theta1", &[joints(pitch0)]),
            ("theta2", &[joints(pitch0)]),
        ],
    )?;
    // q_psi = 0 (Table 6.2): the heading-to-object term is left out.
    add_constraint(&mut c, InputLimitsBarrier, a, &[])?;
    let p = direction_plant(&c, a, Hmdv, &POSE_X0)?;
    let mut cl = closed_loop(c, &POSE_TUNING, options, vec![(a, p)])?;
    for (target, name) in [
        ("ee", "p_des"),
        ("ee", "theta1"),
        ("ee", "theta2"),
        ("muav", "x_des"),
    ] {
        cl.track_param(target, name)?;
    }
    let (mut p_des, mut x_des, mut theta) = (Vec::new(), Vec::new(), Vec::new());
    for k in 1..12 {
        let t = k as f64 * POSE_DWELL;
        let (p, o, pitch) = pose_segment(k);
        p_des.push((t, p.to_vec()));
        x_des.push((t, pose_x_des(o)));
        theta.push((t, vec![joints(pitch)]));
    }
    schedule_param(&mut cl, "ee", "p_des", &p_des)?;
    schedule_param(&mut cl, "muav", "x_des", &x_des)?;
    schedule_param(&mut cl, "ee", "theta1", &theta)?;
    schedule_param(&mut cl, "ee", "theta2", &theta)?;
    let mut plots = standard_plots(0, "muav-pose-tracking", &cl);
    plots.extend(end_effector_plots(
        "muav-pose-tracking",
        &["ee error", "heading error"],
    ));
    Ok(Prepared {
        runs: vec![Run {
            label: "main",
            closed_loop: cl,
        }],
        duration: options.duration_or(POSE_DURATION),
        check: Box::new(|records| check_pose(records[0])),
        derived: Box::new(|records| derived_pose(records[0])),
        plots,
    })
}

/// End effector against its target and the heading error over time.
fn pose_series(r: &Record) -> (EndEffector, Vec<f64>) {
    let ee = EndEffector::of(r, tracked_array(r, "ee.p_des"));
    let x_des: [Vec<f64>; 5] = tracked_array(r, "muav.x_des");
    let [_, _, _, ox, oy] = x_des;
    (ee, heading_error(r, "muav", &[ox, oy]))
}

fn derived_pose(r: &Record) -> Vec<Series> {
    let (ee, heading) = pose_series(r);
    let error = ee.error.clone();
    let mut v = ee.series();
    v.push(series("ee error", error));
    v.push(series("heading error", heading));
    v
}

/// The end effector converges to each target: at the end of every segment its position error
/// is at most 1 cm and the direction-vector error at most 0.02 (about 1.1°).
fn check_pose(r: &Record) -> Check {
    let (ee, heading) = pose_series(r);
    let err = ee.error;
    let mut c = Check::default();
    // Without an early return: the lines below stay informative after a shorter run.
    ran_until(&mut c, &[r], POSE_DURATION);
    let ends = segment_ends(r, POSE_DWELL, 12);
    let worst = |v: &[f64]| ends.iter().map(|&k| v[k]).fold(f64::NAN, f64::max);
    c.at_most(
        "worst end-effector error at a segment end [m]",
        worst(&err),
        0.01,
    );
    c.at_most(
        "worst direction-vector error at a segment end",
        worst(&heading),
        0.02,
    );
    check_input_limits(&mut c, r, &["muav"]);
    c.at_most(
        "refused or recovered updates",
        failed_updates(r) as f64,
        0.0,
    );
    c
}

/// The last recorded step of each of the first `n` segments of length `dwell`.
fn segment_ends(r: &Record, dwell: f64, n: usize) -> Vec<usize> {
    (1..=n)
        .map(|k| step_at(r, k as f64 * dwell))
        .filter(|&k| k >= 1 && k <= r.len())
        .map(|k| k - 1)
        .collect()
}

// ---- bottle grasping (§6.4.2) -----------------------------------------------------------------

/// Simulated duration [s] (the thesis's chain takes about 50 s, Figure 6.10).
const GRASP_DURATION: f64 = 30.0;
/// Home (§6.4.2): position, direction vector, end-effector pitch -30°.
const HOME: [f64; 9] = [-1.0, 0.0, 1.4, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
const HOME_PITCH: f64 = -FRAC_PI_6;
/// The bottle neck p_P (not given): ahead and to the left of home, 0.4 m lower; grasped with a
/// level end effector, `pitch_E,des = pitch_P = 0` (an upright bottle).
const BOTTLE: [f64; 3] = [0.5, 0.8, 1.0];
const BOTTLE_PITCH: f64 = 0.0;
/// The "Start" command [s].
const START: f64 = 2.0;
/// Grasp condition |p_P - p_E| <= 6 mm and the gripper timer t_close.
const GRASP_TOLERANCE: f64 = 0.006;
const CLOSE_TIME: f64 = 2.0;

/// Table 6.3: Q, R, Q_ee, q_psi and the IK target of step 1 (home) and steps 2-3 (approach and
/// close).
struct Task {
    weight_x: [f64; 9],
    weight_u: [f64; 4],
    q_ee: [f64; 3],
    q_psi: f64,
    theta: f64,
}

fn task(phase: Phase) -> Task {
    match phase {
        Phase::Home => Task {
            weight_x: [1.0, 1.0, 1.0, 1.0, 1.0, 0.5, 0.5, 0.5, 0.0],
            weight_u: [10.0, 10.0, 10.0, 1.0],
            q_ee: [0.0; 3],
            q_psi: 0.0,
            theta: joints(HOME_PITCH),
        },
        Phase::Approach | Phase::Close => Task {
            weight_x: [0.0, 0.0, 0.0, 0.0, 0.0, 0.01, 0.01, 0.01, 0.0],
            weight_u: [10.0, 10.0, 5.0, 10.0],
            q_ee: [1.0; 3],
            q_psi: 1.0,
            theta: joints(BOTTLE_PITCH),
        },
    }
}

/// The steps of the chain (Figure 6.8).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Phase {
    /// Step 1: stabilise at home.
    Home,
    /// Step 2: track the bottle neck with the end effector.
    Approach,
    /// Step 3: close the gripper (a timer), still tracking.
    Close,
}

impl Phase {
    fn number(self) -> f64 {
        match self {
            Self::Home => 1.0,
            Self::Approach => 2.0,
            Self::Close => 3.0,
        }
    }
}

/// The resolved parameters the chain switches.
#[derive(Clone, Copy)]
struct TaskParams {
    weight_x: ParamIndex,
    weight_u: ParamIndex,
    q_ee: ParamIndex,
    q_psi: ParamIndex,
    theta1: ParamIndex,
    theta2: ParamIndex,
}

impl TaskParams {
    fn resolve(cl: &ClosedLoop) -> Result<Self, ScenarioError> {
        Ok(Self {
            weight_x: cl.param_index("muav", "weight_x")?,
            weight_u: cl.param_index("muav", "weight_u")?,
            q_ee: cl.param_index("ee", "q_ee")?,
            q_psi: cl.param_index("heading", "q_psi")?,
            theta1: cl.param_index("ee", "theta1")?,
            theta2: cl.param_index("ee", "theta2")?,
        })
    }

    /// Sets the task of `phase` (allocation-free).
    fn apply(&self, ctx: &mut StepContext<'_>, phase: Phase) {
        let t = task(phase);
        // Indices and lengths were resolved from these very parameters: no error possible.
        let _ = ctx.set_param(self.weight_x, &t.weight_x);
        let _ = ctx.set_param(self.weight_u, &t.weight_u);
        let _ = ctx.set_param(self.q_ee, &t.q_ee);
        let _ = ctx.set_param(self.q_psi, &[t.q_psi]);
        let _ = ctx.set_param(self.theta1, &[t.theta]);
        let _ = ctx.set_param(self.theta2, &[t.theta]);
    }
}

/// muav-grasping (§6.4.2): the step chain of Figure 6.8 with the parameters of Table 6.3, run
/// by the step hook ([`step_chain`]): home until the start command at 2 s, then the end
/// effector tracks the bottle neck with the heading term (6.9), q_psi = 1; at
/// `|p_P - p_E| <= 6 mm` the 2 s gripper timer runs (still tracking); then home again.
fn build_grasping(options: &Options) -> Result<Prepared, ScenarioError> {
    let home = task(Phase::Home);
    let mut c = Composition::new();
    let a = add_dji(
        &mut c,
        "muav",
        &[
            ("weight_x", &home.weight_x),
            ("weight_u", &home.weight_u),
            ("x_des", &HOME),
        ],
    )?;
    add_named_constraint(
        &mut c,
        EndEffectorTracking,
        a,
        "ee",
        &[
            ("p_des", &BOTTLE),
            ("q_ee", &home.q_ee),
            ("theta1", &[home.theta]),
            ("theta2", &[home.theta]),
        ],
    )?;
    add_named_constraint(
        &mut c,
        HeadingToObject,
        a,
        "heading",
        &[("p_obj", &BOTTLE[..2]), ("q_psi", &[home.q_psi])],
    )?;
    add_constraint(&mut c, InputLimitsBarrier, a, &[])?;
    let p = direction_plant(&c, a, Hmdv, &HOME)?;
    let mut cl = closed_loop(c, &POSE_TUNING, options, vec![(a, p)])?;
    for (target, name) in [("ee", "theta1"), ("ee", "theta2"), ("heading", "q_psi")] {
        cl.track_param(target, name)?;
    }
    let duration = options.duration_or(GRASP_DURATION);
    let phases = Rc::new(RefCell::new(Vec::with_capacity(
        (duration / POSE_TUNING.dt).ceil() as usize + 2,
    )));
    step_chain(&mut cl, a, Rc::clone(&phases))?;
    let mut plots = standard_plots(0, "muav-grasping", &cl);
    plots.extend(end_effector_plots(
        "muav-grasping",
        &["bottle distance", "home distance"],
    ));
    plots.push(derived_plot("muav-grasping phase", "step", &["phase"]));
    let log = Rc::clone(&phases);
    Ok(Prepared {
        runs: vec![Run {
            label: "main",
            closed_loop: cl,
        }],
        duration,
        check: Box::new(move |records| check_grasping(records[0], &phases.borrow())),
        derived: Box::new(move |records| derived_grasping(records[0], &log.borrow())),
        plots,
    })
}

/// The step chain of Figure 6.8 in the step hook: the task switches by allocation-free
/// parameter changes; the phase of every step is logged (`phases[step]`).
fn step_chain(
    cl: &mut ClosedLoop,
    agent: Handle,
    phases: Rc<RefCell<Vec<f64>>>,
) -> Result<(), ScenarioError> {
    let params = TaskParams::resolve(cl)?;
    let c = cl.composition();
    let ix = [
        c.state_index(agent, "x")?,
        c.state_index(agent, "y")?,
        c.state_index(agent, "z")?,
        c.state_index(agent, "ox")?,
        c.state_index(agent, "oy")?,
    ];
    let geometry = ArmGeometry::default();
    let mut phase = Phase::Home;
    let mut started = false;
    let mut closing_since = 0.0;
    cl.set_hook(move |ctx| {
        let x = |k: usize| ctx.x[ix[k]];
        let next = match phase {
            Phase::Home if !started && ctx.t >= START => {
                started = true;
                Some(Phase::Approach)
            }
            Phase::Approach => {
                let theta = task(Phase::Approach).theta;
                let pe = end_effector_position(
                    [x(0), x(1), x(2)],
                    [x(3), x(4)],
                    0.0,
                    theta,
                    theta,
                    &geometry,
                );
                let d = ((pe[0] - BOTTLE[0]).powi(2)
                    + (pe[1] - BOTTLE[1]).powi(2)
                    + (pe[2] - BOTTLE[2]).powi(2))
                .sqrt();
                (d <= GRASP_TOLERANCE).then_some(Phase::Close)
            }
            Phase::Close if ctx.t - closing_since >= CLOSE_TIME - 1e-9 => Some(Phase::Home),
            _ => None,
        };
        if let Some(p) = next {
            if p == Phase::Close {
                closing_since = ctx.t;
            }
            // Approach and Close share the task; only entering or leaving home changes it.
            if (p == Phase::Home) != (phase == Phase::Home) {
                params.apply(ctx, p);
            }
            phase = p;
        }
        phases.borrow_mut().push(phase.number());
    });
    Ok(())
}

/// End effector against the bottle neck and the UAV's distance to home over time.
fn grasping_series(r: &Record) -> (EndEffector, Vec<f64>) {
    let ee = EndEffector::of(r, BOTTLE.map(|v| vec![v; r.len()]));
    let home = [HOME[0], HOME[1], HOME[2]].map(|v| vec![v; r.len()]);
    (ee, distance_to(r, "muav", [&home[0], &home[1], &home[2]]))
}

fn derived_grasping(r: &Record, phases: &[f64]) -> Vec<Series> {
    let (ee, d_home) = grasping_series(r);
    let d_bottle = ee.error.clone();
    let mut v = ee.series();
    v.push(series("bottle distance", d_bottle));
    v.push(series("home distance", d_home));
    let mut phase = phases.to_vec();
    phase.resize(r.len(), f64::NAN);
    v.push(series("phase", phase));
    v
}

/// The chain completes (home -> approach -> close for 2 s -> home, in that order), the 6 mm
/// grasp condition is reached, the end effector stays within 1 cm of the neck while the
/// gripper closes, and the MUAV is back within 2 cm of home at the end.
fn check_grasping(r: &Record, phases: &[f64]) -> Check {
    let (ee, d_home) = grasping_series(r);
    let d_bottle = ee.error;
    let t = r.time();
    let n = phases.len().min(r.len());
    // Phase sequence with the step each phase started at.
    let mut sequence: Vec<(f64, usize)> = Vec::new();
    for (k, &p) in phases[..n].iter().enumerate() {
        if sequence.last().is_none_or(|(q, _)| *q != p) {
            sequence.push((p, k));
        }
    }
    let order: Vec<f64> = sequence.iter().map(|(p, _)| *p).collect();
    let text = sequence
        .iter()
        .map(|(p, k)| format!("{p} at {:.2} s", t[*k]))
        .collect::<Vec<_>>()
        .join(", ");
    let mut c = Check::default();
    ran_until(&mut c, &[r], GRASP_DURATION);
    c.holds(
        "step chain",
        text,
        "1, 2, 3, 1",
        order == [1.0, 2.0, 3.0, 1.0],
    );
    let in_phase = |p: f64| (0..n).filter(move |&k| phases[k] == p);
    let closest = in_phase(2.0)
        .chain(in_phase(3.0))
        .map(|k| d_bottle[k])
        .fold(f64::NAN, f64::min);
    c.at_most(
        "closest end effector to the bottle neck [m]",
        closest,
        0.006,
    );
    let while_closing = in_phase(3.0).map(|k| d_bottle[k]).fold(f64::NAN, f64::max);
    c.at_most(
        "end effector to the neck while the gripper closes, max [m]",
        while_closing,
        0.01,
    );
    let closing_time = in_phase(3.0).count() as f64 * POSE_TUNING.dt;
    c.holds(
        "gripper timer",
        format!("{} s", number(closing_time)),
        format!("{CLOSE_TIME} s"),
        (closing_time - CLOSE_TIME).abs() <= 1.5 * POSE_TUNING.dt,
    );
    let end = d_home.last().copied().unwrap_or(f64::NAN);
    c.at_most("distance to home at the end [m]", end, 0.02);
    check_input_limits(&mut c, r, &["muav"]);
    c.at_most(
        "refused or recovered updates",
        failed_updates(r) as f64,
        0.0,
    );
    c
}

// ---- cooperative aerial manipulation (§7.5.4) -------------------------------------------------

/// The settings (7.61)-(7.62) (the table's dt = 0.1 s; the text's 10 ms is the thesis's real
/// update interval).
const COOP_TUNING: Tuning = Tuning {
    zeta: 1.0,
    alpha: 1.0,
    dt: 0.1,
    horizon: 1.0,
    stages: 10,
    h: 1e-3,
    rtol: 1e-8,
    kmax: 10,
};
/// How long each end-effector pose is held [s] (the thesis changes it every 30 s or so).
const COOP_DWELL: f64 = 25.0;
/// (7.58), except for the AR.Drone's yaw, perturbed by `ARDRONE_YAW0`: with `o2 = o1` exactly,
/// `|o2 + o1|^2` is at its maximum and has no yaw gradient, so the AR.Drone would never turn
/// round to face the MUAV (the real drones' disturbances break this symmetry).
const MUAV_X0: [f64; 9] = [1.0, 1.0, 1.5, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
const ARDRONE_YAW0: f64 = 0.05;
fn ardrone_x0() -> [f64; 9] {
    let (s, c) = ARDRONE_YAW0.sin_cos();
    [1.0, 1.0, 2.0, c, s, 0.0, 0.0, 0.0, 0.0]
}
/// The end-effector poses (not given): position, direction vector, end-effector pitch. Segment
/// 3 changes only the joint angles (the UAV centre moves, the AR.Drone follows it).
const COOP_POSES: [([f64; 3], [f64; 2], f64); 6] = [
    ([1.5, 1.0, 1.2], [1.0, 0.0], 0.0),
    ([1.5, 2.0, 1.2], [0.0, 1.0], 0.0),
    ([0.5, 2.0, 1.4], [-1.0, 0.0], 0.0),
    ([0.5, 2.0, 1.4], [-1.0, 0.0], FRAC_PI_6),
    ([0.5, 1.0, 1.2], [0.0, -1.0], -FRAC_PI_6),
    ([1.5, 1.0, 1.2], [1.0, 0.0], 0.0),
];
const COOP_DURATION: f64 = COOP_DWELL * COOP_POSES.len() as f64;
/// Facing distance (7.54).
const FACING_DISTANCE: f64 = 1.5;
/// The last seconds of each segment over which the AR.Drone's placement is checked.
const SETTLED: f64 = 3.0;

/// cooperative-manipulation (§7.5.4): the OCP (7.55)-(7.62): the DJI M100 MUAV tracks end-effector
/// poses by (7.53), the AR.Drone 2.0 (HMDV (3.49)) faces it at 1.5 m by the coupling (7.54),
/// no state tracking, R1 = 10 I, R2 = I, both input-limited. Six poses of 25 s (timed
/// `SetParam` events of the end-effector target, its direction vector and the joint angles).
fn build_cooperative(options: &Options) -> Result<Prepared, ScenarioError> {
    let (p0, o0, pitch0) = COOP_POSES[0];
    let mut c = Composition::new();
    // (7.55): no state tracking; R1 = 10 I (7.59), R2 = I (7.60).
    let muav = add_dji(
        &mut c,
        "muav",
        &[("weight_x", &[0.0; 9]), ("weight_u", &[10.0; 4])],
    )?;
    let ardrone = add_agent_from(
        &mut c,
        Hmdv,
        "ardrone",
        &Hmdv::DEFAULT_PARAMS,
        &[("weight_x", &[0.0; 9]), ("weight_u", &[1.0; 4])],
    )?;
    // (7.53) with Q_ee,p = I3, Q_ee,o = 10 I2 (7.59).
    add_named_constraint(
        &mut c,
        EndEffectorTracking,
        muav,
        "ee",
        &[
            ("p_des", &p0),
            ("q_ee", &[1.0; 3]),
            ("q_o", &[10.0; 2]),
            ("o_des", &o0),
            ("theta1", &[joints(pitch0)]),
            ("theta2", &[joints(pitch0)]),
        ],
    )?;
    // (7.54), q_o = q_d = 1 (7.60), acting on both.
    add_coupling(
        &mut c,
        CameraFacing,
        muav,
        ardrone,
        &[
            ("q_o", &[1.0]),
            ("q_d", &[1.0]),
            ("d_des", &[FACING_DISTANCE]),
        ],
    )?;
    for a in [muav, ardrone] {
        add_constraint(&mut c, InputLimitsBarrier, a, &[])?;
    }
    let p1 = direction_plant(&c, muav, Hmdv, &MUAV_X0)?;
    let p2 = direction_plant(&c, ardrone, Hmdv, &ardrone_x0())?;
    let mut cl = closed_loop(c, &COOP_TUNING, options, vec![(muav, p1), (ardrone, p2)])?;
    for name in ["p_des", "o_des", "theta1", "theta2"] {
        cl.track_param("ee", name)?;
    }
    let (mut p_des, mut o_des, mut theta) = (Vec::new(), Vec::new(), Vec::new());
    for (k, (p, o, pitch)) in COOP_POSES.iter().enumerate().skip(1) {
        let t = k as f64 * COOP_DWELL;
        p_des.push((t, p.to_vec()));
        o_des.push((t, o.to_vec()));
        theta.push((t, vec![joints(*pitch)]));
    }
    schedule_param(&mut cl, "ee", "p_des", &p_des)?;
    schedule_param(&mut cl, "ee", "o_des", &o_des)?;
    schedule_param(&mut cl, "ee", "theta1", &theta)?;
    schedule_param(&mut cl, "ee", "theta2", &theta)?;
    let mut plots = standard_plots(0, "cooperative-manipulation", &cl);
    plots.extend(end_effector_plots(
        "cooperative-manipulation",
        &[
            "ee error",
            "heading error",
            "placement error",
            "facing error",
        ],
    ));
    plots.push(derived_plot(
        "cooperative-manipulation distance",
        "distance [m]",
        &["distance"],
    ));
    Ok(Prepared {
        runs: vec![Run {
            label: "main",
            closed_loop: cl,
        }],
        duration: options.duration_or(COOP_DURATION),
        check: Box::new(|records| check_cooperative(records[0])),
        derived: Box::new(|records| derived_cooperative(records[0])),
        plots,
    })
}

/// The cooperative series.
struct CoopSeries {
    ee: EndEffector,
    /// `|o_1 - o_des|`.
    heading_error: Vec<f64>,
    /// `|p_2 - p_1 - d_des [o_1x, o_1y, 0]|` (7.54).
    placement_error: Vec<f64>,
    /// `|o_2 + o_1|` (7.54).
    facing_error: Vec<f64>,
    /// `|p_2 - p_1|`.
    distance: Vec<f64>,
}

fn cooperative_series(r: &Record) -> CoopSeries {
    let ee = EndEffector::of(r, tracked_array(r, "ee.p_des"));
    let o_des: [Vec<f64>; 2] = tracked_array(r, "ee.o_des");
    let heading_error = heading_error(r, "muav", &o_des);
    let (p1, p2) = (positions(r, "muav"), positions(r, "ardrone"));
    let o1 = [state(r, "muav", "ox"), state(r, "muav", "oy")];
    let o2 = [state(r, "ardrone", "ox"), state(r, "ardrone", "oy")];
    let (mut placement_error, mut facing_error) = (Vec::new(), Vec::new());
    for k in 0..r.len() {
        let (a, b, oa, ob) = (row(&p1, k), row(&p2, k), row(&o1, k), row(&o2, k));
        let e = [
            b[0] - a[0] - FACING_DISTANCE * oa[0],
            b[1] - a[1] - FACING_DISTANCE * oa[1],
            b[2] - a[2],
        ];
        placement_error.push((e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt());
        facing_error.push(((ob[0] + oa[0]).powi(2) + (ob[1] + oa[1]).powi(2)).sqrt());
    }
    let distance = gap(&p1, &p2);
    CoopSeries {
        ee,
        heading_error,
        placement_error,
        facing_error,
        distance,
    }
}

fn derived_cooperative(r: &Record) -> Vec<Series> {
    let s = cooperative_series(r);
    let error = s.ee.error.clone();
    let mut v = s.ee.series();
    v.push(series("ee error", error));
    v.push(series("heading error", s.heading_error));
    v.push(series("placement error", s.placement_error));
    v.push(series("facing error", s.facing_error));
    v.push(series("distance", s.distance));
    v
}

/// The end effector reaches each target (error <= 1 cm, direction-vector error <= 0.02 at
/// every segment end) and the AR.Drone stays about 1.5 m in front of the MUAV, facing it: over
/// the last 3 s of every segment, `|p_2 - p_1|` within 1.5 +- 0.05 m, placement error
/// <= 0.05 m and facing error `|o_2 + o_1|` <= 0.05.
fn check_cooperative(r: &Record) -> Check {
    let s = cooperative_series(r);
    let n = COOP_POSES.len();
    let ends = segment_ends(r, COOP_DWELL, n);
    let mut c = Check::default();
    ran_until(&mut c, &[r], COOP_DURATION);
    let worst_end = |v: &[f64]| ends.iter().map(|&k| v[k]).fold(f64::NAN, f64::max);
    c.at_most(
        "worst end-effector error at a segment end [m]",
        worst_end(&s.ee.error),
        0.01,
    );
    c.at_most(
        "worst MUAV direction-vector error at a segment end",
        worst_end(&s.heading_error),
        0.02,
    );
    // Steps in the settled window of every segment.
    let settled: Vec<usize> = (0..n)
        .flat_map(|k| {
            let end = (k + 1) as f64 * COOP_DWELL;
            step_at(r, end - SETTLED)..step_at(r, end)
        })
        .collect();
    let worst = |v: &[f64]| settled.iter().map(|&k| v[k]).fold(f64::NAN, f64::max);
    let distance_dev = settled
        .iter()
        .map(|&k| (s.distance[k] - FACING_DISTANCE).abs())
        .fold(f64::NAN, f64::max);
    c.at_most(
        "AR.Drone distance: worst |d - 1.5| when settled [m]",
        distance_dev,
        0.05,
    );
    c.at_most(
        "AR.Drone placement error when settled, max [m]",
        worst(&s.placement_error),
        0.05,
    );
    c.at_most(
        "AR.Drone facing error |o2 + o1| when settled, max",
        worst(&s.facing_error),
        0.05,
    );
    check_input_limits(&mut c, r, &["muav", "ardrone"]);
    c.at_most(
        "refused or recovered updates",
        failed_updates(r) as f64,
        0.0,
    );
    c
}
