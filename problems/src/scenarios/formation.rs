//! Multi-agent scenarios of chapter 7: the modularisation benchmark, a formation of two RHMY
//! agents whose modular and monolithic compositions fly the same trajectories (thesis
//! §7.5.1), and the runtime formation change, a third agent added to and removed from a
//! formation at run time (§7.5.3).
//!
//! Choices where the thesis is silent: formation-modular runs 50 s; the monolithic run is
//! repeated inside the check with the same solver and plant steps. runtime-formation starts
//! UAV 1 and 2 1.2 m apart, adds UAV 3 at (2.4, 1, 2), limits the inputs by the relaxed
//! barrier with weight 1e-3 and runs 70 s. Its formations are checked against the analytic
//! optimum of tracking plus CA (1.770 m for two, 1.843 m for three agents), not the d_min =
//! 1.5 m the text suggests.

use denmpc::closed_loop::{LoopEvent, Record};
use denmpc::compose::{AddOptions, Composition};
use denmpc::event::Event;
use denmpc::sim::Plant;
use denmpc::{Ocp, Settings, Solver};

use super::common::{
    Options, Tuning, add_constraint, argmin, check_input_limits, closed_loop, derived_plot,
    distance, failed_updates, params, plant, positions, ran_until, row, schedule_param, series,
    standard_plots, step_at,
};
use super::{Check, Prepared, Run, Scenario, ScenarioError};
use crate::fixed::FormationFixed;
use crate::models::Rhmy;
use crate::terms::{CollisionAvoidancePair, InputLimitsAuxiliary, InputLimitsBarrier};

pub(super) fn scenarios() -> Vec<Scenario> {
    vec![
        Scenario {
            id: "formation-modular",
            section: "7.5.1",
            title: "2 RHMY (7.20) keeping 1 m (7.18) while UAV 1 tracks a step; modular = monolithic",
            thesis_time: "modular 3.551 ms vs explicit 3.057 ms (+16 %)",
            duration: MODULAR_DURATION,
            build: build_modular,
        },
        Scenario {
            id: "runtime-formation",
            section: "7.5.3",
            title: "2 RHMY (3.29) with pairwise CA; a third added at 8 s and removed at 44 s",
            thesis_time: "1.5 ms (2 agents), 4 ms (3)",
            duration: RUNTIME_DURATION,
            build: build_runtime,
        },
    ]
}

// ---- formation-modular (§7.5.1) ---------------------------------------------------------------

/// The §7.5.1 parametrisation (7.27)-(7.28).
const MODULAR_TUNING: Tuning = Tuning {
    zeta: 1.0,
    alpha: 1.0,
    dt: 0.1,
    horizon: 1.0,
    stages: 10,
    h: 1e-3,
    rtol: 1e-8,
    kmax: 30,
};
/// formation-modular's solver settings (multiple shooting): zeta 1, alpha 1, dt 0.1 s, T 1 s,
/// N 10, h 1e-3, GMRES rtol 1e-8 and at most 30 iterations.
pub fn formation_modular_settings() -> Settings {
    MODULAR_TUNING.settings(&Options::default())
}
/// The thesis does not say; the second agent, which tracks no xy position, follows slowly
/// (R = 10 I): 40 s after the step.
const MODULAR_DURATION: f64 = 50.0;
/// Time of the step of x_des,1 (7.29).
const STEP_TIME: f64 = 10.0;
const STEP_TARGET: [f64; 6] = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
/// Initial states (7.22).
const X0_A: [f64; 6] = [0.0; 6];
const X0_B: [f64; 6] = [0.0, 1.0, 0.0, 0.0, 0.0, 0.0];

/// The fixed composition of §7.5.1 with the thesis's parameters: both agents RHMY set (7.20),
/// Q1 = diag(1,1,2,1,0,0), Q2 = diag(0,0,2,1,0,0), R = 10 I (7.23)-(7.24), the formation
/// coupling q_d 10, d_des 1 (7.25) as the text intends
/// ([`FormationDistance`](crate::terms::FormationDistance)), input limits (7.21) by auxiliary
/// variables with r_nu = 1e-4 (7.26). The initial multipliers
/// and slacks (7.25)-(7.26) (1e-4, 0.9) are not used: the solver starts them in closed form
/// (the closed-form start: nu = sqrt(-c) = 1, lambda = r / (2 nu) at u = 0).
fn formation_fixed() -> FormationFixed {
    let mut f = FormationFixed::default();
    let set = |f: &mut FormationFixed, base: usize, range: std::ops::Range<usize>, v: &[f64]| {
        f.params[base + range.start..base + range.end].copy_from_slice(v);
    };
    for base in [FormationFixed::P_A, FormationFixed::P_B] {
        set(&mut f, base, 0..Rhmy::NP, &Rhmy::PARAMS_SET_7_20);
        set(&mut f, base, Rhmy::P_WEIGHT_U, &[10.0; 4]);
    }
    set(
        &mut f,
        FormationFixed::P_A,
        Rhmy::P_WEIGHT_X,
        &[1.0, 1.0, 2.0, 1.0, 0.0, 0.0],
    );
    set(
        &mut f,
        FormationFixed::P_B,
        Rhmy::P_WEIGHT_X,
        &[0.0, 0.0, 2.0, 1.0, 0.0, 0.0],
    );
    for base in [
        FormationFixed::P_INPUT_LIMITS_AUXILIARY_ON_A,
        FormationFixed::P_INPUT_LIMITS_AUXILIARY_ON_B,
    ] {
        set(&mut f, base, InputLimitsAuxiliary::P_LIMITS_REWARD, &[1e-4]);
    }
    f
}

/// formation-modular: the modular composition ([`FormationFixed::modular`], the same
/// components in the same order) in the closed loop, plant = the prediction models (explicit
/// Euler at the controller rate), x_des,1 stepping to (1, 0, ..) at t = 10 s. The check runs
/// the fixed (monolithic, `ocp!`) composition through the same solver and plant steps and
/// compares the trajectories.
fn build_modular(options: &Options) -> Result<Prepared, ScenarioError> {
    let fixed = formation_fixed();
    let c = fixed.modular()?;
    let (a, b) = (c.handle("a")?, c.handle("b")?);
    let plants = vec![
        (a, plant(&c, a, Rhmy, &X0_A)?),
        (b, plant(&c, b, Rhmy, &X0_B)?),
    ];
    let mut cl = closed_loop(c, &MODULAR_TUNING, options, plants)?;
    schedule_param(&mut cl, "a", "x_des", &[(STEP_TIME, STEP_TARGET.to_vec())])?;
    let mut plots = standard_plots(0, "modular", &cl);
    plots.push(derived_plot(
        "formation distance",
        "distance [m]",
        &["distance"],
    ));
    let options = *options;
    Ok(Prepared {
        runs: vec![Run {
            label: "modular",
            closed_loop: cl,
        }],
        duration: options.duration_or(MODULAR_DURATION),
        check: Box::new(move |records: &[&Record]| check_modular(records[0], &options)),
        derived: Box::new(|records: &[&Record]| {
            vec![series("distance", distance(records[0], "a", "b"))]
        }),
        plots,
    })
}

/// Per step: the measured global state and the applied control.
type Trajectory = Vec<(Vec<f64>, Vec<f64>)>;

/// The steps of [`ClosedLoop::step`](denmpc::ClosedLoop::step) (measure, events, update,
/// apply u_0 of U on entry, integrate) with the fixed composition; returns per step the
/// measured state and the applied control, as the [`Record`] has them.
fn run_fixed(steps: usize, options: &Options) -> Result<Trajectory, String> {
    let mut ocp = formation_fixed();
    let settings = MODULAR_TUNING.settings(options);
    let dims = ocp.dims();
    let mut solver = Solver::new(dims, settings).map_err(|e| e.to_string())?;
    let agent = |p: usize, x0: &[f64]| -> Result<Plant, String> {
        Plant::new(Box::new(Rhmy), x0)
            .and_then(|pl| pl.with_params(&ocp.params[p..p + Rhmy::NP]))
            .map_err(|e| e.to_string())
    };
    let mut plants = [
        (
            FormationFixed::X_A,
            FormationFixed::U_A,
            agent(FormationFixed::P_A, &X0_A)?,
        ),
        (
            FormationFixed::X_B,
            FormationFixed::U_B,
            agent(FormationFixed::P_B, &X0_B)?,
        ),
    ];
    let mut x = [X0_A, X0_B].concat();
    solver
        .initialize(&mut ocp, 0.0, &x)
        .map_err(|e| e.to_string())?;
    let mut u = solver.control().to_vec();
    let mut stepped = false;
    let mut out = Vec::with_capacity(steps);
    for k in 0..steps {
        let t = k as f64 * settings.dt;
        if !stepped && t >= STEP_TIME - 1e-6 * settings.dt {
            // As the loop does for any event: the pre-event residual, then the change.
            let _ = solver.prepare_events(&mut ocp, t, &x);
            let p = FormationFixed::P_A;
            ocp.params[p + Rhmy::P_X_DES.start..p + Rhmy::P_X_DES.end]
                .copy_from_slice(&STEP_TARGET);
            stepped = true;
        }
        if solver.update(&mut ocp, t, &x).is_ok() {
            u.copy_from_slice(solver.control());
        }
        out.push((x.clone(), u.clone()));
        for (xi, ui, p) in &mut plants {
            p.step(t, &u[*ui..*ui + Rhmy::NU], settings.dt)
                .map_err(|e| e.to_string())?;
            x[*xi..*xi + Rhmy::NX].copy_from_slice(p.state());
        }
    }
    Ok(out)
}

/// Distance -> 1 after the step, UAV 1 at its target, and the fixed composition gives the
/// same trajectories (relative difference <= 1e-12, thesis §7.5.1).
fn check_modular(r: &Record, options: &Options) -> Check {
    let mut c = Check::default();
    if !ran_until(&mut c, &[r], MODULAR_DURATION) {
        return c;
    }
    let last = r.len().saturating_sub(1);
    let d = distance(r, "a", "b");
    c.at_most(
        "|distance - d_des| at the end [m]",
        (d.get(last).copied().unwrap_or(f64::NAN) - 1.0).abs(),
        0.01,
    );
    let pa = positions(r, "a");
    let end = row(&pa, last);
    let miss = ((end[0] - STEP_TARGET[0]).powi(2) + end[1].powi(2) + end[2].powi(2)).sqrt();
    c.at_most("UAV 1: distance to its target at the end [m]", miss, 0.02);
    let before = step_at(r, STEP_TIME).saturating_sub(1).min(last);
    c.at_most(
        "|distance - d_des| just before the step [m]",
        (d.get(before).copied().unwrap_or(f64::NAN) - 1.0).abs(),
        0.01,
    );
    match run_fixed(r.len(), options) {
        Ok(fixed) => {
            let mut worst = 0.0f64;
            for (k, (x, u)) in fixed.iter().enumerate() {
                let (Some(xm), Some(um)) = (r.x_at(k), r.u_at(k)) else {
                    worst = f64::INFINITY;
                    break;
                };
                for (p, q) in x.iter().chain(u).zip(xm.iter().chain(um)) {
                    // Relative, with a floor for entries that pass through zero.
                    worst = worst.max((p - q).abs() / p.abs().max(q.abs()).max(1e-3));
                }
            }
            c.holds(
                "modular and monolithic trajectories identical: largest relative difference of states and controls",
                format!("{worst:.3e}"),
                "<= 1e-12",
                worst <= 1e-12,
            );
        }
        Err(e) => c.holds("monolithic run", e, "runs", false),
    }
    check_input_limits(&mut c, r, &["a", "b"]);
    c.at_most(
        "refused or recovered updates",
        failed_updates(r) as f64,
        0.0,
    );
    c
}

// ---- runtime-formation (§7.5.3) ---------------------------------------------------------------

/// The §7.5.3 parametrisation (7.51)-(7.52).
const RUNTIME_TUNING: Tuning = Tuning {
    zeta: 10.0,
    alpha: 2.0,
    dt: 0.01,
    horizon: 3.0,
    stages: 10,
    h: 1e-3,
    rtol: 0.1,
    kmax: 6,
};
/// runtime-formation's solver settings (multiple shooting), also those of the scaling swarm:
/// zeta 10, alpha 2, dt 10 ms, T 3 s, N 10, h 1e-3, GMRES rtol 0.1 and at most 6 iterations.
pub fn runtime_formation_settings() -> Settings {
    RUNTIME_TUNING.settings(&Options::default())
}
/// UAV 3 and its couplings join at t1 and leave at t2 (§7.5.3).
const T_ADD: f64 = 8.0;
const T_REMOVE: f64 = 44.0;
/// 26 s after the removal for the line to re-form.
const RUNTIME_DURATION: f64 = 70.0;
/// The common target (0, 0, 2).
const TARGET: [f64; 6] = [0.0, 0.0, 2.0, 0.0, 0.0, 0.0];
/// Position weight on x and y of Q (7.48).
const Q_XY: f64 = 2.0;
/// Pairwise CA (7.45), (7.50).
const D_MIN: f64 = 1.5;
const KAPPA_H: f64 = 4.0;
const KAPPA_A: f64 = 2.0;
/// Start positions (not given in the thesis): UAV 1 and 2 1.2 m apart on the y axis (there
/// is a local minimum at distance 0), UAV 3 where it is 2.4 m and 3.1 m from them at t1, as
/// in Figure 7.13b (~2.5 m and ~3.0 m).
const START: [[f64; 6]; 3] = [
    [0.0, -0.6, 2.0, 0.0, 0.0, 0.0],
    [0.0, 0.6, 2.0, 0.0, 0.0, 0.0],
    [2.4, 1.0, 2.0, 0.0, 0.0, 0.0],
];
const NAMES: [&str; 3] = ["uav1", "uav2", "uav3"];

/// The agent parameters of §7.5.3: RHMY set (3.29), Q (7.48), R (7.49), x_des (0,0,2,0,0,0),
/// u_des = 0.
fn runtime_agent() -> Result<Vec<f64>, ScenarioError> {
    params(
        &Rhmy,
        &[
            ("weight_x", &[Q_XY, Q_XY, 8.0, 3.0, 10.5, 10.5]),
            ("weight_u", &[5.5, 5.5, 3.0, 3.1]),
            ("x_des", &TARGET),
        ],
    )
}

/// The CA coupling (7.45) with (7.50).
fn ca_params() -> Result<Vec<f64>, ScenarioError> {
    params(
        &CollisionAvoidancePair,
        &[
            ("d_min", &[D_MIN]),
            ("kappa_h", &[KAPPA_H]),
            ("kappa_a", &[KAPPA_A]),
        ],
    )
}

/// runtime-formation: UAV 1 and 2 with their CA coupling; at t1 a [`LoopEvent::AddAgent`]
/// brings UAV 3 with its plant, then its input limits and its couplings to UAV 1 and UAV 2;
/// at t2 removing UAV 3 removes its constraint and couplings too. Input limits by the relaxed
/// barrier with weight 1e-3 (the thesis gives none). The solver carries its solution over
/// every event (warm start).
fn build_runtime(options: &Options) -> Result<Prepared, ScenarioError> {
    let agent = runtime_agent()?;
    let mut c = Composition::new();
    let mut handles = Vec::new();
    for name in &NAMES[..2] {
        let h = c.add_agent(
            Box::new(Rhmy),
            AddOptions::named(*name).with_params(agent.clone()),
        )?;
        add_constraint(&mut c, InputLimitsBarrier, h, &[])?;
        handles.push(h);
    }
    let ca = ca_params()?;
    c.add_coupling(
        Box::new(CollisionAvoidancePair),
        handles[0],
        handles[1],
        AddOptions::default().with_params(ca.clone()),
    )?;
    let plants = handles
        .iter()
        .zip(&START)
        .map(|(&h, x0)| Ok((h, plant(&c, h, Rhmy, x0)?)))
        .collect::<Result<Vec<_>, ScenarioError>>()?;
    let mut cl = closed_loop(c, &RUNTIME_TUNING, options, plants)?;
    let third = Plant::new(Box::new(Rhmy), &START[2])?.with_params(&agent)?;
    cl.schedule(
        T_ADD,
        LoopEvent::AddAgent {
            component: Box::new(Rhmy),
            options: AddOptions::named(NAMES[2]).with_params(agent),
            plant: third,
        },
    )?;
    cl.schedule(
        T_ADD,
        Event::AddConstraint {
            component: Box::new(InputLimitsBarrier),
            agent: NAMES[2].into(),
            options: AddOptions::default(),
        },
    )?;
    for other in &NAMES[..2] {
        cl.schedule(
            T_ADD,
            Event::AddCoupling {
                component: Box::new(CollisionAvoidancePair),
                i: (*other).into(),
                j: NAMES[2].into(),
                options: AddOptions::default().with_params(ca.clone()),
            },
        )?;
    }
    cl.schedule(
        T_REMOVE,
        Event::Remove {
            target: NAMES[2].into(),
        },
    )?;
    // The report follows the record's segments: UAV 3 is in it from its arrival on.
    let mut plots = standard_plots(0, "formation", &cl);
    plots.push(derived_plot(
        "distances between the UAVs",
        "distance [m]",
        &["d12", "d13", "d23"],
    ));
    plots.push(derived_plot(
        "distances to the target",
        "distance [m]",
        &["uav1 target", "uav2 target", "uav3 target"],
    ));
    Ok(Prepared {
        runs: vec![Run {
            label: "formation",
            closed_loop: cl,
        }],
        duration: options.duration_or(RUNTIME_DURATION),
        check: Box::new(|records: &[&Record]| check_runtime(records[0])),
        derived: Box::new(|records: &[&Record]| {
            let r = records[0];
            let mut out = vec![
                series("d12", distance(r, "uav1", "uav2")),
                series("d13", distance(r, "uav1", "uav3")),
                series("d23", distance(r, "uav2", "uav3")),
            ];
            for name in NAMES {
                out.push(series(&format!("{name} target"), target_distance(r, name)));
            }
            out
        }),
        plots,
    })
}

/// An agent's distance to the common target over time (NaN while it is absent).
fn target_distance(r: &Record, agent: &str) -> Vec<f64> {
    let p = positions(r, agent);
    (0..r.len())
        .map(|k| {
            let q = row(&p, k);
            q.iter()
                .zip(&TARGET)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .collect()
}

/// Side of the optimal regular formation of `n` agents around the common target: n agents
/// on a circle of radius d / (2 sin(pi / n)) pay n Q_XY rho^2 for tracking and, for n = 2 one
/// pair, for n = 3 three pairs at distance d, kappa_H sig(kappa_A (d_min^2 - d^2)) each.
fn formation_side(n: usize) -> f64 {
    let pairs = (n * (n - 1) / 2) as f64;
    let rho = |d: f64| d / (2.0 * (std::f64::consts::PI / n as f64).sin());
    let cost = |d: f64| {
        n as f64 * Q_XY * rho(d).powi(2)
            + pairs * KAPPA_H / (1.0 + (-KAPPA_A * (D_MIN * D_MIN - d * d)).exp())
    };
    argmin(cost, 1.0, 3.0)
}

/// Line of 2 -> equilateral triangle of 3 -> line again, at the analytic optimum of tracking
/// plus CA (about 1.77 m for two, 1.84 m for three; not the 1.5 m of d_min).
fn check_runtime(r: &Record) -> Check {
    let mut c = Check::default();
    if !ran_until(&mut c, &[r], RUNTIME_DURATION) {
        return c;
    }
    let (two, three) = (formation_side(2), formation_side(3));
    let d = [
        distance(r, "uav1", "uav2"),
        distance(r, "uav1", "uav3"),
        distance(r, "uav2", "uav3"),
    ];
    let at = |t: f64| step_at(r, t).saturating_sub(1);
    let last = r.len().saturating_sub(1);
    let line = |c: &mut Check, what: &str, k: usize| {
        c.at_most(
            format!("{what}: |d12 - {two:.3}| (optimal line of 2) [m]"),
            (d[0].get(k).copied().unwrap_or(f64::NAN) - two).abs(),
            0.01,
        );
        let centre: f64 = (0..3)
            .map(|i| {
                let m = |a: &str| positions(r, a)[i].get(k).copied().unwrap_or(f64::NAN);
                ((m("uav1") + m("uav2")) / 2.0 - TARGET[i]).powi(2)
            })
            .sum::<f64>()
            .sqrt();
        c.at_most(
            format!("{what}: distance of the pair's midpoint to the target [m]"),
            centre,
            0.02,
        );
    };
    line(&mut c, "before UAV 3 joins (t = 8 s)", at(T_ADD));
    let k = at(T_REMOVE);
    let sides: Vec<f64> = d
        .iter()
        .map(|v| v.get(k).copied().unwrap_or(f64::NAN))
        .collect();
    let worst = sides
        .iter()
        .map(|s| (s - three).abs())
        .fold(0.0f64, |m, v| if v.is_nan() { f64::NAN } else { m.max(v) });
    c.at_most(
        format!("with UAV 3 (t = 44 s): largest |side - {three:.3}| (optimal triangle) [m]"),
        worst,
        0.01,
    );
    c.at_most(
        "with UAV 3: largest distance of a UAV to the target minus the circumradius [m]",
        NAMES
            .iter()
            .map(|n| (target_distance(r, n)[k] - three / 3f64.sqrt()).abs())
            .fold(0.0f64, f64::max),
        0.02,
    );
    let joined = d[1][step_at(r, T_ADD)..at(T_REMOVE)]
        .iter()
        .all(|v| v.is_finite());
    let gone = d[1][step_at(r, T_REMOVE).min(last)..]
        .iter()
        .all(|v| v.is_nan());
    c.holds(
        "UAV 3 present exactly from 8 s to 44 s",
        format!("present {joined}, absent after {gone}"),
        "both",
        joined && gone && step_at(r, T_REMOVE) < r.len(),
    );
    line(&mut c, "after UAV 3 left (end)", last);
    let formed = step_at(r, 5.0);
    c.at_least(
        "smallest distance between two UAVs once the line has formed (t >= 5 s) [m]",
        d.iter()
            .flat_map(|v| v.iter().skip(formed).copied())
            .filter(|v| v.is_finite())
            .fold(f64::INFINITY, f64::min),
        D_MIN,
    );
    check_input_limits(&mut c, r, &NAMES);
    c.at_most(
        "refused or recovered updates",
        failed_updates(r) as f64,
        0.0,
    );
    c
}
