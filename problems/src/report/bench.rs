//! Benchmarks of `denmpc bench`: the update time of every scenario, and the targets of
//! their own ([`EXTRA_TARGETS`]):
//!
//! - `formation-fixed-vs-modular`: thesis §7.5.1's problem as the fixed `ocp!` composition
//!   [`FormationFixed`] and as its runtime [`Composition`] ([`FormationFixed::modular`]),
//!   under the same generic solver loop with an explicit-Euler plant of the problem's own
//!   dynamics, repetitions interleaved (ABBA) so that drifts of a shared machine hit both;
//! - `cooperative-fixed-vs-modular`: the same for §7.5.4's cooperative manipulation, whose
//!   end-effector kinematics make the kernels heavier;
//! - `scaling`: n = 1, 2, 4, 8, 16, 32 RHMY agents with all-pairs collision avoidance and the
//!   runtime-formation settings, then again with rtol 0 (every update runs all kmax GMRES
//!   iterations); the growth exponent of the update time in the number of couplings;
//! - `glue` ([`super::glue`]): kernel calls per update and the share of an update spent
//!   outside the generated kernels, per scenario run;
//! - `fd-accuracy` ([`super::fd_accuracy`]): digits of the forward-difference directional
//!   derivatives GMRES iterates on, per scenario run;
//! - `event-cost`: "add an agent with its input limits and two couplings" to a running 2-agent
//!   loop (warm start, with and without the event refinement) against a cold restart;
//! - `event-strategies` (and `event-strategies-formation`): the closed loop after four kinds of
//!   event under five strategies ([`super::events`]).
//!
//! Results are [`BenchRow`]s with at least the keys of the issue (scenario, solver,
//! composition, agents, N, kmax, updates, mean/p50/p99/max µs, allocations per update), shown
//! as a table or as JSON lines, plus notes for people.

use std::time::{Duration, Instant};

use denmpc::alloc_counter::allocations;
use denmpc::closed_loop::{ClosedLoop, LoopEvent};
use denmpc::compose::{AddOptions, Composition};
use denmpc::event::Event;
use denmpc::sim::Plant;
use denmpc::{Ocp, Settings, Solver};

use super::stats::{Timing, loglog_slope, median};
use super::summary::{RunStats, human_us, trim_float};
use crate::fixed::{CooperativeFixed, FormationFixed};
use crate::models::Rhmy;
use crate::scenarios::common::{Options, add_agent, add_constraint, add_coupling, plant};
use crate::scenarios::{Scenario, ScenarioError};
use crate::scenarios::{formation_modular_settings, runtime_formation_settings};
use crate::terms::{CollisionAvoidancePair, InputLimitsAuxiliary, InputLimitsBarrier};

/// The benchmark targets that are not scenarios: `(name, what it measures)`.
pub const EXTRA_TARGETS: [(&str, &str); 8] = [
    (
        "formation-fixed-vs-modular",
        "§7.5.1 formation as the fixed ocp! composition and as the runtime composition, side by side; ratio modular/fixed",
    ),
    (
        "cooperative-fixed-vs-modular",
        "§7.5.4 cooperative manipulation (end-effector kinematics) fixed vs modular, side by side: the cost of modularity with heavier kernels",
    ),
    (
        "scaling",
        "n = 1..32 RHMY agents, all-pairs collision avoidance, runtime-formation settings (and with rtol 0: always kmax GMRES iterations); growth exponent in the couplings",
    ),
    (
        "glue",
        "every scenario run and the 32-agent swarm: Ocp and kernel calls per update, one real update replayed against its calls through the composed functions and through the kernels alone; glue share = update / kernel time",
    ),
    (
        "fd-accuracy",
        "every scenario run: digits of the GMRES operator's forward-difference directional derivative at the scenario's step h and at 1e-6, against central differences",
    ),
    (
        "event-cost",
        "adding an agent with its input limits and two couplings to a running 2-agent loop: time and ||F|| jump, warm start vs cold restart",
    ),
    (
        "event-strategies",
        "closed loop after an event (add agent, add coupling, remove agent, target step) in runtime-formation and the 32-agent swarm, per strategy (warm starts, cold restarts): cost, violation, distance, ||F||, event phase",
    ),
    (
        "event-strategies-formation",
        "event-strategies for runtime-formation only (seconds instead of minutes)",
    ),
];

/// A JSON value of an extra key.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// A number (non-finite ones are written as `null`).
    Num(f64),
    /// An integer.
    Int(u64),
    /// A string.
    Str(String),
}

impl Value {
    /// As a JSON value (non-finite numbers become `null`, which JSON has instead of NaN).
    fn json(&self) -> serde_json::Value {
        match self {
            Self::Num(v) => {
                serde_json::Number::from_f64(*v).map_or(serde_json::Value::Null, Into::into)
            }
            Self::Int(v) => (*v).into(),
            Self::Str(s) => s.as_str().into(),
        }
    }
}

/// A JSON object of `fields`, in their order, on one line. Keys and values are written by
/// serde_json (escaping of quotes, backslashes, control characters), the object's braces and
/// separators here so that the keys keep the order given (serde_json's map is sorted).
pub fn json_object(fields: &[(&str, serde_json::Value)]) -> String {
    let mut s = String::from("{");
    for (k, (key, value)) in fields.iter().enumerate() {
        if k > 0 {
            s.push(',');
        }
        s.push_str(&serde_json::Value::from(*key).to_string());
        s.push(':');
        s.push_str(&value.to_string());
    }
    s.push('}');
    s
}

/// One measured configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct BenchRow {
    /// Scenario or benchmark target.
    pub scenario: String,
    /// Run label within it.
    pub run: String,
    /// `cmscgmres` or `cgmres`.
    pub solver: &'static str,
    /// `modular` or `fixed`.
    pub composition: &'static str,
    /// Agents (largest number at any time).
    pub agents: usize,
    /// Horizon stages N.
    pub stages: usize,
    /// GMRES iteration cap.
    pub kmax: usize,
    /// Samples behind the times: updates (events for `event-cost`).
    pub updates: usize,
    /// Wall time per update (per event for `event-cost`).
    pub timing: Timing,
    /// Allocations per update (per event for `event-cost`).
    pub allocs_per_update: f64,
    /// The thesis's computation time for comparison (`-` if none).
    pub thesis: String,
    /// Further keys of the JSON line.
    pub extra: Vec<(&'static str, Value)>,
}

impl BenchRow {
    /// The row as one JSON object (keys of the issue first, then `run`, `thesis_tc` and the
    /// extra keys).
    pub fn to_json(&self) -> String {
        let t = &self.timing;
        let num = |v: f64| Value::Num(round3(v)).json();
        let mut fields: Vec<(&str, serde_json::Value)> = vec![
            ("scenario", self.scenario.as_str().into()),
            ("solver", self.solver.into()),
            ("composition", self.composition.into()),
            ("agents", self.agents.into()),
            ("N", self.stages.into()),
            ("kmax", self.kmax.into()),
            ("updates", self.updates.into()),
            ("mean_us", num(t.mean_us)),
            ("p50_us", num(t.p50_us)),
            ("p99_us", num(t.p99_us)),
            ("max_us", num(t.max_us)),
            ("allocs_per_update", num(self.allocs_per_update)),
            ("run", self.run.as_str().into()),
            ("thesis_tc", self.thesis.as_str().into()),
        ];
        fields.extend(self.extra.iter().map(|(k, v)| (*k, v.json())));
        json_object(&fields)
    }

    fn of_stats(scenario: &Scenario, r: &RunStats) -> Self {
        Self {
            scenario: scenario.id.to_owned(),
            run: r.label.clone(),
            solver: r.solver,
            composition: r.composition,
            agents: r.agents,
            stages: r.stages,
            kmax: r.kmax,
            updates: r.updates,
            timing: Timing {
                count: r.updates,
                mean_us: r.mean_us,
                p50_us: r.p50_us,
                p99_us: r.p99_us,
                max_us: r.max_us,
            },
            allocs_per_update: r.allocs_per_update,
            thesis: scenario.thesis_time.to_owned(),
            extra: vec![
                ("recoveries", Value::Int(r.recoveries as u64)),
                (
                    "max_update_allocations",
                    Value::Int(r.max_update_allocations),
                ),
                (
                    "gmres_iterations_mean",
                    Value::Num(round3(r.gmres_iterations)),
                ),
            ],
        }
    }
}

pub(super) fn round3(v: f64) -> f64 {
    (v * 1e3).round() / 1e3
}

/// The rows of one target and notes for people (ratios, fits, jumps).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BenchReport {
    /// Measured rows.
    pub rows: Vec<BenchRow>,
    /// Lines printed under the table (not in the JSON output).
    pub notes: Vec<String>,
}

/// The header of the table of [`table_line`]s.
pub fn table_header() -> String {
    format!(
        "{:<26} {:<14} {:<9} {:<7} {:>3} {:>3} {:>4} {:>7} {:>10} {:>10} {:>10} {:>10} {:>7}  thesis t_c",
        "scenario",
        "run",
        "solver",
        "comp",
        "ag",
        "N",
        "kmax",
        "updates",
        "mean_us",
        "p50_us",
        "p99_us",
        "max_us",
        "alloc/u"
    )
}

/// One table line of a row.
pub fn table_line(r: &BenchRow) -> String {
    let t = &r.timing;
    format!(
        "{:<26} {:<14} {:<9} {:<7} {:>3} {:>3} {:>4} {:>7} {:>10.2} {:>10.2} {:>10.2} {:>10.2} {:>7}  {}",
        r.scenario,
        r.run,
        r.solver,
        r.composition,
        r.agents,
        r.stages,
        r.kmax,
        r.updates,
        t.mean_us,
        t.p50_us,
        t.p99_us,
        t.max_us,
        trim_float(r.allocs_per_update),
        r.thesis
    )
}

/// A progress line on stderr (benchmarks print their results to stdout only).
pub(super) fn progress(msg: &str) {
    eprintln!("[bench] {msg}");
}

// ---- scenarios ------------------------------------------------------------------------------

/// Runs `scenario` `repeat` times with default options; one row per run with the field-wise
/// median over the repetitions.
pub fn scenario(scenario: &Scenario, repeat: usize) -> Result<BenchReport, ScenarioError> {
    scenario_with(scenario, repeat, &Options::default())
}

/// [`scenario`] with the user's options (e.g. another GMRES operator).
pub fn scenario_with(
    scenario: &Scenario,
    repeat: usize,
    options: &Options,
) -> Result<BenchReport, ScenarioError> {
    let mut reps: Vec<Vec<RunStats>> = Vec::new();
    for k in 0..repeat.max(1) {
        progress(&format!(
            "{} (repetition {}/{})",
            scenario.id,
            k + 1,
            repeat.max(1)
        ));
        let mut p = (scenario.build)(options)?;
        p.run()?;
        reps.push(super::summary::stats_of(&p));
    }
    let runs = reps.first().map_or(0, Vec::len);
    let mut report = BenchReport::default();
    for k in 0..runs {
        let of_run: Vec<RunStats> = reps.iter().filter_map(|r| r.get(k).cloned()).collect();
        if let Some(m) = RunStats::median_of(&of_run) {
            report.rows.push(BenchRow::of_stats(scenario, &m));
        }
    }
    if repeat > 1 {
        report
            .notes
            .push(format!("{}: medians of {repeat} repetitions", scenario.id));
    }
    Ok(report)
}

// ---- formation: fixed vs modular --------------------------------------------------------------

/// The §7.5.1 problem: 2 × RHMY (7.20), Q1 = diag(1,1,2,1,0,0), Q2 = diag(0,0,2,1,0,0),
/// R = 10 I, auxiliary-variable input limits with reward r = 1e-4, formation coupling q_d 10,
/// d_des 1 (the defaults of [`crate::terms::FormationDistance`]).
fn formation_fixed() -> FormationFixed {
    let mut f = FormationFixed::default();
    let set = |p: &mut [f64], base: usize, range: std::ops::Range<usize>, v: &[f64]| {
        p[base + range.start..base + range.end].copy_from_slice(v);
    };
    for base in [FormationFixed::P_A, FormationFixed::P_B] {
        set(&mut f.params, base, 0..Rhmy::NP, &Rhmy::PARAMS_SET_7_20);
        set(&mut f.params, base, Rhmy::P_WEIGHT_U, &[10.0; 4]);
    }
    set(
        &mut f.params,
        FormationFixed::P_A,
        Rhmy::P_WEIGHT_X,
        &[1.0, 1.0, 2.0, 1.0, 0.0, 0.0],
    );
    set(
        &mut f.params,
        FormationFixed::P_B,
        Rhmy::P_WEIGHT_X,
        &[0.0, 0.0, 2.0, 1.0, 0.0, 0.0],
    );
    for base in [
        FormationFixed::P_INPUT_LIMITS_AUXILIARY_ON_A,
        FormationFixed::P_INPUT_LIMITS_AUXILIARY_ON_B,
    ] {
        set(
            &mut f.params,
            base,
            InputLimitsAuxiliary::P_LIMITS_REWARD,
            &[1e-4],
        );
    }
    f
}

/// Simulated time of one formation run (s): the target of agent a steps at 10 s.
const FORMATION_DURATION: f64 = 20.0;
const FORMATION_STEP_AT: f64 = 10.0;
const TARGET_ZERO: [f64; 6] = [0.0; 6];
const TARGET_STEP: [f64; 6] = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0];

fn set_target_fixed(f: &mut FormationFixed, v: &[f64]) {
    let r = Rhmy::P_X_DES;
    f.params[FormationFixed::P_A + r.start..FormationFixed::P_A + r.end].copy_from_slice(v);
}

fn set_target_modular(c: &mut Composition, v: &[f64]) {
    // Agent `a` exists by construction (FormationFixed::modular names it).
    if let Ok(h) = c.handle("a") {
        let _ = c.set_param(h, "x_des", v);
    }
}

/// A parameter change at time `at`, for the fixed and for the modular composition.
struct Step<F> {
    at: f64,
    fixed: fn(&mut F),
    modular: fn(&mut Composition),
}

/// A parameter change of one composition: time and what to do.
type ParamStep<O> = (f64, fn(&mut O));

/// A problem measured as a fixed and as a modular composition under the same loop.
struct Comparison<F> {
    /// Bench target name.
    name: &'static str,
    settings: Settings,
    /// Start state (global layout).
    x0: Vec<f64>,
    duration: f64,
    /// A parameter step during the run: time and how to apply it to each composition.
    step: Option<Step<F>>,
    agents: usize,
    thesis: [&'static str; 2],
}

/// One closed-loop run of `ocp` under `Solver` with an explicit-Euler plant of its own dynamics
/// at the controller rate; appends the update times, returns the allocations inside the updates
/// and the trajectory (states and controls of every step).
fn comparison_run<O: Ocp>(
    ocp: &mut O,
    case: (&Settings, &[f64], f64),
    step: Option<ParamStep<O>>,
    times: &mut Vec<Duration>,
) -> Result<(u64, Vec<f64>), String> {
    let (settings, x0, duration) = case;
    let d = ocp.dims();
    let mut solver = Solver::for_ocp(&*ocp, *settings).map_err(|e| e.to_string())?;
    let mut x = x0.to_vec();
    solver
        .initialize(ocp, 0.0, &x)
        .map_err(|e| format!("initialisation: {e}"))?;
    let steps = (duration / settings.dt).round() as usize;
    let mut dx = vec![0.0; d.nx];
    let mut w = vec![0.0; d.nw()];
    let mut trajectory = Vec::with_capacity(steps * (d.nx + d.nu));
    times.reserve(steps);
    let mut allocs = 0;
    for k in 0..steps {
        let t = k as f64 * settings.dt;
        if let Some((at, apply)) = step
            && (t - at).abs() < 1e-9
        {
            apply(ocp);
        }
        let a0 = allocations();
        let start = Instant::now();
        let r = solver.update(ocp, t, &x);
        let elapsed = start.elapsed();
        allocs += allocations() - a0;
        r.map_err(|e| format!("update at t = {t}: {e}"))?;
        times.push(elapsed);
        w[..d.nu].copy_from_slice(solver.control());
        ocp.dynamics(t, &x, &w, &mut dx);
        for (xi, di) in x.iter_mut().zip(&dx) {
            *xi += settings.dt * di;
        }
        trajectory.extend_from_slice(&x);
        trajectory.extend_from_slice(solver.control());
    }
    Ok((allocs, trajectory))
}

/// Runs `case` with the fixed composition `fixed` and its modular twin side by side:
/// `repeat` interleaved repetitions (ABBA) after one warm-up run each.
fn compare<F: Ocp>(
    case: &Comparison<F>,
    make_fixed: &dyn Fn() -> F,
    make_modular: &dyn Fn(&F) -> Result<Composition, String>,
    repeat: usize,
) -> Result<BenchReport, String> {
    let repeat = repeat.max(1);
    // Each run starts from the initial parameters (the step changes them).
    let fresh = || -> Result<(F, Composition), String> {
        let f = make_fixed();
        let m = make_modular(&f)?;
        Ok((f, m))
    };
    let args = (&case.settings, case.x0.as_slice(), case.duration);
    let run_f = |times: &mut Vec<Duration>| {
        let (mut f, _) = fresh()?;
        comparison_run(
            &mut f,
            args,
            case.step.as_ref().map(|s| (s.at, s.fixed)),
            times,
        )
    };
    let run_m = |times: &mut Vec<Duration>| {
        let (_, mut m) = fresh()?;
        comparison_run(
            &mut m,
            args,
            case.step.as_ref().map(|s| (s.at, s.modular)),
            times,
        )
    };
    let mut scratch = Vec::new();
    // Warm-up (caches, branch predictors, page faults of the first allocation).
    run_f(&mut scratch)?;
    let (_, traj_m) = run_m(&mut scratch)?;
    let (_, traj_f) = run_f(&mut scratch)?;
    let max_rel = traj_f
        .iter()
        .zip(&traj_m)
        .map(|(a, b)| (a - b).abs() / a.abs().max(b.abs()).max(1e-3))
        .fold(0.0, f64::max);

    let (mut tf, mut tm) = (Vec::new(), Vec::new());
    let (mut af, mut am) = (0u64, 0u64);
    let mut ratios = Vec::with_capacity(repeat);
    for k in 0..repeat {
        let (mut rf, mut rm) = (Vec::new(), Vec::new());
        // ABBA order: a slow phase of the machine falls on both compositions alike.
        if k % 2 == 0 {
            af += run_f(&mut rf)?.0;
            am += run_m(&mut rm)?.0;
        } else {
            am += run_m(&mut rm)?.0;
            af += run_f(&mut rf)?.0;
        }
        ratios.push(Timing::of(&rm).mean_us / Timing::of(&rf).mean_us);
        tf.extend(rf);
        tm.extend(rm);
    }
    let (sf, sm) = (Timing::of(&tf), Timing::of(&tm));
    let ratio_mean = sm.mean_us / sf.mean_us;
    let ratio_p50 = sm.p50_us / sf.p50_us;
    let ratio_median_rep = median(&ratios);
    let row = |composition: &'static str, t: Timing, allocs: u64, thesis: &str, extra| BenchRow {
        scenario: case.name.to_owned(),
        run: composition.to_owned(),
        solver: "cmscgmres",
        composition,
        agents: case.agents,
        stages: case.settings.stages,
        kmax: case.settings.kmax,
        updates: t.count,
        timing: t,
        allocs_per_update: allocs as f64 / t.count.max(1) as f64,
        thesis: thesis.to_owned(),
        extra,
    };
    let mut report = BenchReport::default();
    report
        .rows
        .push(row("fixed", sf, af, case.thesis[0], vec![]));
    report.rows.push(row(
        "modular",
        sm,
        am,
        case.thesis[1],
        vec![
            ("ratio_mean", Value::Num(round3(ratio_mean))),
            ("ratio_p50", Value::Num(round3(ratio_p50))),
            (
                "ratio_median_of_repetitions",
                Value::Num(round3(ratio_median_rep)),
            ),
            ("max_rel_trajectory_difference", Value::Num(max_rel)),
        ],
    ));
    let (lo, hi) = ratios
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &r| {
            (l.min(r), h.max(r))
        });
    report.notes.push(format!(
        "{} modular/fixed: ratio of means {ratio_mean:.3}, of medians {ratio_p50:.3}, median of {repeat} interleaved repetitions {ratio_median_rep:.3} (range {lo:.3}..{hi:.3})",
        case.name
    ));
    report.notes.push(format!(
        "{} modular vs fixed trajectories: largest relative difference {max_rel:.1e}",
        case.name
    ));
    Ok(report)
}

/// The §7.5.1 formation as the fixed and the modular composition side by side (`repeat`
/// interleaved repetitions of a 20 s run, after one warm-up run each). Target <= 1.05; the
/// thesis measured 1.16.
pub fn fixed_vs_modular(repeat: usize) -> Result<BenchReport, String> {
    let mut x0 = vec![0.0; FormationFixed::NX];
    x0[FormationFixed::X_B + 1] = 1.0; // agent b starts at y = 1
    let case = Comparison {
        name: "formation-fixed-vs-modular",
        settings: formation_modular_settings(),
        x0,
        duration: FORMATION_DURATION,
        step: Some(Step {
            at: FORMATION_STEP_AT,
            fixed: |f: &mut FormationFixed| set_target_fixed(f, &TARGET_STEP),
            modular: |c: &mut Composition| set_target_modular(c, &TARGET_STEP),
        }),
        agents: 2,
        thesis: ["explicit 3.057 ms", "modular 3.551 ms (+16 %)"],
    };
    let mut report = compare(
        &case,
        &|| {
            let mut f = formation_fixed();
            set_target_fixed(&mut f, &TARGET_ZERO);
            f
        },
        &|f| f.modular().map_err(|e| format!("composition: {e}")),
        repeat,
    )?;
    report
        .notes
        .push("formation target: modular/fixed <= 1.05; thesis 1.16".to_owned());
    Ok(report)
}

/// The §7.5.4 cooperative manipulation (heavier kernels: the end-effector kinematics) as the
/// fixed and the modular composition side by side, to show how the cost of modularity
/// shrinks as the components' kernels grow.
pub fn cooperative_fixed_vs_modular(repeat: usize) -> Result<BenchReport, String> {
    let mut x0 = vec![0.0; CooperativeFixed::NX];
    let muav = CooperativeFixed::X_MUAV;
    let ardrone = CooperativeFixed::X_ARDRONE;
    x0[muav..muav + 5].copy_from_slice(&[1.0, 1.0, 1.5, 1.0, 0.0]);
    // The AR.Drone starts turned slightly away (facing exactly the MUAV's heading is a
    // stationary point of the facing cost).
    x0[ardrone..ardrone + 5].copy_from_slice(&[1.0, 1.0, 2.0, 0.05f64.cos(), 0.05f64.sin()]);
    let case = Comparison {
        name: "cooperative-fixed-vs-modular",
        settings: Settings {
            zeta: 1.0,
            alpha: 1.0,
            dt: 0.1,
            horizon: 1.0,
            stages: 10,
            fd_step: 1e-3,
            rtol: 1e-8,
            kmax: 10,
            ..Settings::default()
        },
        x0,
        duration: 20.0,
        step: None,
        agents: 2,
        thesis: ["-", "mean 1.1 ms"],
    };
    compare(
        &case,
        &CooperativeFixed::default,
        &|f| f.modular().map_err(|e| format!("composition: {e}")),
        repeat,
    )
}

// ---- scaling -------------------------------------------------------------------------------

/// Runtime-formation weights: Q = diag(2,2,8,3,10.5,10.5), R = diag(5.5,5.5,3,3.1), target
/// (0, 0, 2).
const SWARM_Q: [f64; 6] = [2.0, 2.0, 8.0, 3.0, 10.5, 10.5];
const SWARM_R: [f64; 4] = [5.5, 5.5, 3.0, 3.1];
const SWARM_TARGET: [f64; 6] = [0.0, 0.0, 2.0, 0.0, 0.0, 0.0];
/// Grid spacing of the start positions (m, at least 1.2 m apart).
const GRID_SPACING: f64 = 1.5;

pub(super) fn rhmy_overrides() -> [(&'static str, &'static [f64]); 3] {
    [
        ("weight_x", &SWARM_Q),
        ("weight_u", &SWARM_R),
        ("x_des", &SWARM_TARGET),
    ]
}

/// Start state of agent `k` of `n`: a square grid at the target altitude z = 2 (as
/// runtime-formation starts), centred 1 m beside the target so that a single agent has
/// something to do.
fn grid_start(k: usize, n: usize) -> [f64; 6] {
    let side = (n as f64).sqrt().ceil() as usize;
    let c = (side as f64 - 1.0) / 2.0;
    let (i, j) = ((k % side) as f64, (k / side) as f64);
    [
        (i - c) * GRID_SPACING + 1.0,
        (j - c) * GRID_SPACING,
        2.0,
        0.0,
        0.0,
        0.0,
    ]
}

/// `n` RHMY agents (set (3.29)) with barrier input limits (weight 1e-3) and all-pairs
/// collision avoidance (d_min 1.5, kH 4, kA 2), on a grid 1.5 m apart tracking (0, 0, 2),
/// each with an explicit-Euler plant.
pub fn swarm(n: usize, settings: Settings) -> Result<ClosedLoop, ScenarioError> {
    let starts: Vec<[f64; 6]> = (0..n).map(|k| grid_start(k, n)).collect();
    swarm_of(&starts, settings)
}

/// Mean time (µs) and number of the updates of `cl` that ran `kmax` GMRES iterations (NaN
/// and 0 if none did): the cost of a full update, which the mean over a run with early
/// GMRES exits hides.
fn full_updates(cl: &ClosedLoop, kmax: usize) -> (f64, usize) {
    let r = cl.record();
    let times: Vec<Duration> = r
        .gmres_iterations()
        .iter()
        .zip(r.update_time())
        .filter(|(k, _)| **k as usize >= kmax)
        .map(|(_, t)| *t)
        .collect();
    let t = Timing::of(&times);
    (if t.count == 0 { f64::NAN } else { t.mean_us }, t.count)
}

/// The solver settings of the scaling benchmark (runtime-formation's).
pub fn scaling_settings() -> Settings {
    runtime_formation_settings()
}

/// The agent counts of the scaling benchmark.
pub const SCALING_SIZES: [usize; 6] = [1, 2, 4, 8, 16, 32];

/// Per-update time of [`swarm`] for each size, `repeat` runs of `duration` seconds each
/// (medians), and the growth exponent in the number of couplings over n >= 4; twice: with the
/// runtime-formation settings (GMRES stops early at rtol 0.1, mostly after 0 or 1
/// iterations up to 16 agents), and with rtol 0, so that every update runs all kmax
/// iterations and the sizes are compared at equal work per coupling (runs of at most 2 s).
pub fn scaling(sizes: &[usize], repeat: usize, duration: f64) -> Result<BenchReport, String> {
    let base = runtime_formation_settings();
    let full = Settings { rtol: 0.0, ..base };
    let mut report = BenchReport::default();
    for (suffix, settings, duration) in [("", base, duration), (",rtol=0", full, duration.min(2.0))]
    {
        let variant = scaling_variant(sizes, repeat, duration, settings, suffix)?;
        report.rows.extend(variant.rows);
        report.notes.extend(variant.notes);
    }
    Ok(report)
}

fn scaling_variant(
    sizes: &[usize],
    repeat: usize,
    duration: f64,
    settings: Settings,
    suffix: &str,
) -> Result<BenchReport, String> {
    let mut report = BenchReport::default();
    let mut fit = Vec::new();
    for &n in sizes {
        let mut reps = Vec::new();
        let mut full = Vec::new();
        for k in 0..repeat.max(1) {
            progress(&format!(
                "scaling{suffix} n = {n} (repetition {}/{})",
                k + 1,
                repeat.max(1)
            ));
            let mut cl = swarm(n, settings).map_err(|e| format!("n = {n}: {e}"))?;
            cl.run(duration).map_err(|e| format!("n = {n}: {e}"))?;
            reps.push(RunStats::of("swarm", &cl));
            full.push(full_updates(&cl, settings.kmax));
        }
        let m = RunStats::median_of(&reps).ok_or("no repetitions")?;
        let full_mean = median(&full.iter().map(|f| f.0).collect::<Vec<_>>());
        let full_count = median(&full.iter().map(|f| f.1 as f64).collect::<Vec<_>>());
        let couplings = n * n.saturating_sub(1) / 2;
        if n >= 4 {
            fit.push((couplings as f64, m.mean_us));
        }
        report.rows.push(BenchRow {
            scenario: "scaling".to_owned(),
            run: format!("n={n}{suffix}"),
            solver: m.solver,
            composition: "modular",
            agents: n,
            stages: m.stages,
            kmax: m.kmax,
            updates: m.updates,
            timing: Timing {
                count: m.updates,
                mean_us: m.mean_us,
                p50_us: m.p50_us,
                p99_us: m.p99_us,
                max_us: m.max_us,
            },
            allocs_per_update: m.allocs_per_update,
            thesis: if n == 32 {
                "target <= 5 ms".to_owned()
            } else {
                "-".to_owned()
            },
            extra: vec![
                ("couplings", Value::Int(couplings as u64)),
                ("rtol", Value::Num(settings.rtol)),
                ("recoveries", Value::Int(m.recoveries as u64)),
                (
                    "gmres_iterations_mean",
                    Value::Num(round3(m.gmres_iterations)),
                ),
                ("kmax_updates", Value::Num(full_count)),
                ("mean_us_kmax_updates", Value::Num(round3(full_mean))),
            ],
        });
    }
    let exponent = loglog_slope(&fit);
    let per_n: Vec<String> = report
        .rows
        .iter()
        .map(|r| {
            let it = match r.extra.iter().find(|e| e.0 == "gmres_iterations_mean") {
                Some((_, Value::Num(v))) => format!("{v:.2}"),
                _ => "-".to_owned(),
            };
            let full = match r.extra.iter().find(|e| e.0 == "mean_us_kmax_updates") {
                Some((_, Value::Num(v))) if v.is_finite() => human_us(*v),
                _ => "-".to_owned(),
            };
            format!("{}: {it} it., {full}", r.run)
        })
        .collect();
    let what = if suffix.is_empty() {
        "runtime-formation settings"
    } else {
        "rtol 0, every update runs kmax iterations"
    };
    report.notes.push(format!(
        "scaling ({what}): GMRES iterations per update and mean time of the updates that ran all kmax = {}: {}",
        settings.kmax,
        per_n.join("; ")
    ));
    for r in &mut report.rows {
        r.extra
            .push(("growth_exponent", Value::Num(round3(exponent))));
    }
    report.notes.push(format!(
        "scaling ({what}): update time ~ couplings^{exponent:.3} (least squares of log mean time over log couplings, n >= 4); medians of {} runs of {duration} s",
        repeat.max(1)
    ));
    if let Some(r) = report.rows.iter().find(|r| r.agents == 32) {
        report.notes.push(format!(
            "scaling ({what}): 32 agents (496 couplings): mean {} per update (target <= 5 ms)",
            human_us(r.timing.mean_us)
        ));
    }
    Ok(report)
}

// ---- event cost ----------------------------------------------------------------------------

/// Time of the event in the event-cost loop (s, as runtime-formation's t1), and how long it
/// runs afterwards.
pub(super) const EVENT_AT: f64 = 8.0;
const AFTER_EVENT: f64 = 1.0;

/// Start positions of runtime-formation (problems/src/scenarios/formation.rs): UAV 1 and 2
/// 1.2 m apart at z = 2, UAV 3 added at (2.4, 1, 2).
pub(super) const PAIR_STARTS: [[f64; 6]; 2] = [
    [0.0, -0.6, 2.0, 0.0, 0.0, 0.0],
    [0.0, 0.6, 2.0, 0.0, 0.0, 0.0],
];
pub(super) const THIRD_START: [f64; 6] = [2.4, 1.0, 2.0, 0.0, 0.0, 0.0];

/// What one event-cost repetition measured.
#[derive(Clone, Copy, Debug, Default)]
struct EventSample {
    /// Whole event phase of the step (composition, plants, record, prepare, adopt); for the
    /// cold restart: building the loop and initialising it.
    phase: Duration,
    /// `Solver::adopt_layout` alone.
    adopt: Duration,
    allocations: u64,
    /// `||F||` of the held solution before the event (warm only).
    f_before: f64,
    /// `||F||` right after the adoption (or the cold initialisation).
    f_adopted: f64,
    /// `||F||` after one update from there.
    f_one_update: f64,
    /// Largest `||F||` over [`AFTER_EVENT`] from the event on.
    f_max_after: f64,
    /// `||F||` at the end, [`AFTER_EVENT`] after the event.
    f_end: f64,
    /// The warm start fell back to a cold initialisation.
    cold: bool,
}

/// The 2-agent loop with the third agent, its input limits and its two couplings scheduled at
/// [`EVENT_AT`].
pub(super) fn event_loop(settings: Settings) -> Result<ClosedLoop, String> {
    let mut cl = swarm_of(&PAIR_STARTS, settings).map_err(|e| e.to_string())?;
    let p3 =
        crate::scenarios::common::params(&Rhmy, &rhmy_overrides()).map_err(|e| e.to_string())?;
    let plant3 = Plant::new(Box::new(Rhmy), &THIRD_START)
        .and_then(|p| p.with_params(&p3))
        .map_err(|e| e.to_string())?;
    let events: Vec<LoopEvent> = vec![
        LoopEvent::AddAgent {
            component: Box::new(Rhmy),
            options: AddOptions::named("uav3").with_params(p3),
            plant: plant3,
        },
        Event::AddConstraint {
            component: Box::new(InputLimitsBarrier),
            agent: "uav3".into(),
            options: AddOptions::default(),
        }
        .into(),
        Event::AddCoupling {
            component: Box::new(CollisionAvoidancePair),
            i: "uav1".into(),
            j: "uav3".into(),
            options: AddOptions::default(),
        }
        .into(),
        Event::AddCoupling {
            component: Box::new(CollisionAvoidancePair),
            i: "uav2".into(),
            j: "uav3".into(),
            options: AddOptions::default(),
        }
        .into(),
    ];
    for e in events {
        cl.schedule(EVENT_AT, e).map_err(|e| e.to_string())?;
    }
    Ok(cl)
}

/// A loop of RHMY agents at `starts` with barrier limits and all-pairs collision avoidance.
pub(super) fn swarm_of(
    starts: &[[f64; 6]],
    settings: Settings,
) -> Result<ClosedLoop, ScenarioError> {
    let mut c = Composition::new();
    let mut agents = Vec::new();
    for k in 0..starts.len() {
        let h = add_agent(&mut c, Rhmy, &format!("uav{}", k + 1), &rhmy_overrides())?;
        add_constraint(&mut c, InputLimitsBarrier, h, &[])?;
        agents.push(h);
    }
    for i in 0..agents.len() {
        for j in i + 1..agents.len() {
            add_coupling(&mut c, CollisionAvoidancePair, agents[i], agents[j], &[])?;
        }
    }
    let mut plants = Vec::new();
    for (&h, x0) in agents.iter().zip(starts) {
        plants.push(plant(&c, h, Rhmy, x0)?);
    }
    let mut cl = ClosedLoop::new(c, settings)?;
    for (h, p) in agents.into_iter().zip(plants) {
        cl.add_plant(h, p)?;
    }
    Ok(cl)
}

/// One warm-start repetition: runs to the event, through it, and [`AFTER_EVENT`] beyond;
/// also returns the global state at the event step (new layout) for the cold restart.
fn warm_sample(settings: Settings) -> Result<(EventSample, Vec<[f64; 6]>), String> {
    let mut cl = event_loop(settings)?;
    cl.start().map_err(|e| e.to_string())?;
    let dt = settings.dt;
    let steps = ((EVENT_AT + AFTER_EVENT) / dt).round() as usize;
    let event_step = (EVENT_AT / dt).round() as usize;
    cl.reserve(steps);
    let mut sample = EventSample::default();
    for k in 0..steps {
        let a0 = allocations();
        cl.step();
        if k == event_step {
            // The step's own count excludes its event phase: the difference is the event's.
            let total = allocations() - a0;
            sample.allocations = total.saturating_sub(cl.record().allocations()[k]);
        }
    }
    let rec = cl.record();
    let adopt = cl.adopt_log().first().ok_or("the event was not adopted")?;
    if adopt.step != event_step {
        return Err(format!(
            "event adopted at step {}, expected {event_step}",
            adopt.step
        ));
    }
    let failed: Vec<&str> = cl
        .event_log()
        .iter()
        .filter(|e| e.result.is_err())
        .map(|e| e.what.as_str())
        .collect();
    if !failed.is_empty() {
        return Err(format!("events refused: {failed:?}"));
    }
    let info = adopt
        .result
        .as_ref()
        .map_err(|e| format!("warm start refused: {e}"))?;
    sample.phase = adopt.elapsed;
    sample.adopt = info.elapsed;
    sample.f_before = info.f_norm_before;
    sample.f_adopted = info.f_norm;
    sample.cold = info.cold;
    // Record entries are the residuals on entry of each update.
    let f = &rec.f_norm()[event_step..];
    sample.f_one_update = f.get(1).copied().unwrap_or(f64::NAN);
    sample.f_max_after = f.iter().copied().fold(f64::NAN, f64::max);
    sample.f_end = f.last().copied().unwrap_or(f64::NAN);
    let x = rec.x_at(event_step).ok_or("no state at the event")?;
    let seg = rec.segments().last().ok_or("no layout")?;
    let mut starts = Vec::new();
    for a in &seg.agents {
        let mut s = [0.0; 6];
        s.copy_from_slice(&x[a.x.clone()]);
        starts.push(s);
    }
    Ok((sample, starts))
}

/// The cold restart at the same state: a new 3-agent loop started at the event time (solver
/// built and initialised, horizon regrowing from zero), run for [`AFTER_EVENT`].
fn cold_sample(settings: Settings, starts: &[[f64; 6]]) -> Result<EventSample, String> {
    let a0 = allocations();
    let t0 = Instant::now();
    let mut cl = swarm_of(starts, settings).map_err(|e| e.to_string())?;
    cl.set_start_time(EVENT_AT).map_err(|e| e.to_string())?;
    cl.start().map_err(|e| e.to_string())?;
    let phase = t0.elapsed();
    let allocs = allocations() - a0;
    let f_init = cl.solver().f_norm();
    cl.run(AFTER_EVENT).map_err(|e| e.to_string())?;
    let f = cl.record().f_norm();
    Ok(EventSample {
        phase,
        adopt: phase,
        allocations: allocs,
        f_before: f64::NAN,
        f_adopted: f_init,
        f_one_update: f.get(1).copied().unwrap_or(f64::NAN),
        f_max_after: f.iter().copied().fold(f64::NAN, f64::max),
        f_end: f.last().copied().unwrap_or(f64::NAN),
        cold: false,
    })
}

/// Refinement iterations of the second warm variant ([`Settings::event_refine_iterations`]).
const REFINE: usize = 5;

/// The event cost: `repeat` repetitions of the warm start (without and with refinement) and
/// of the cold restart.
pub fn event_cost(repeat: usize) -> Result<BenchReport, String> {
    let repeat = repeat.max(1);
    let base = runtime_formation_settings();
    let refined = Settings {
        event_refine_iterations: REFINE,
        ..base
    };
    let (mut warm, mut warm_r, mut cold) = (Vec::new(), Vec::new(), Vec::new());
    // One untimed warm-up of each variant.
    for k in 0..=repeat {
        if k == 0 || k % 10 == 0 {
            progress(&format!("event-cost (repetition {k}/{repeat})"));
        }
        let (w, starts) = warm_sample(base)?;
        let (wr, _) = warm_sample(refined)?;
        let c = cold_sample(base, &starts)?;
        if k > 0 {
            warm.push(w);
            warm_r.push(wr);
            cold.push(c);
        }
    }
    let mut report = BenchReport::default();
    let variants: [(&str, &[EventSample], &str); 3] = [
        ("warm", &warm, "warm start, no refinement"),
        (
            "warm-refine5",
            &warm_r,
            "warm start with 5 refinement iterations",
        ),
        (
            "cold-restart",
            &cold,
            "new solver, zero-horizon initialisation",
        ),
    ];
    for (label, samples, what) in variants {
        let timing = Timing::of(&samples.iter().map(|s| s.phase).collect::<Vec<_>>());
        let adopt = Timing::of(&samples.iter().map(|s| s.adopt).collect::<Vec<_>>());
        let m = |g: fn(&EventSample) -> f64| median(&samples.iter().map(g).collect::<Vec<_>>());
        let allocs = m(|s| s.allocations as f64);
        let (fb, fa, f1, fmax, fend) = (
            m(|s| s.f_before),
            m(|s| s.f_adopted),
            m(|s| s.f_one_update),
            m(|s| s.f_max_after),
            m(|s| s.f_end),
        );
        let colds = samples.iter().filter(|s| s.cold).count();
        report.rows.push(BenchRow {
            scenario: "event-cost".to_owned(),
            run: label.to_owned(),
            solver: "cmscgmres",
            composition: "modular",
            agents: 3,
            stages: base.stages,
            kmax: base.kmax,
            updates: samples.len(),
            timing,
            allocs_per_update: allocs,
            thesis: "target <= 0.3 ms".to_owned(),
            extra: vec![
                ("per", Value::Str("event".to_owned())),
                ("adopt_p50_us", Value::Num(round3(adopt.p50_us))),
                ("f_norm_before", Value::Num(fb)),
                ("f_norm_adopted", Value::Num(fa)),
                ("f_norm_one_update", Value::Num(f1)),
                ("f_norm_max_1s", Value::Num(fmax)),
                ("f_norm_end_1s", Value::Num(fend)),
                ("cold_fallbacks", Value::Int(colds as u64)),
            ],
        });
        let (cost, start) = if label == "cold-restart" {
            (
                format!(
                    "median {} (p99 {})",
                    human_us(timing.p50_us),
                    human_us(timing.p99_us)
                ),
                format!("||F|| {fa:.3e} after the zero-horizon initialisation"),
            )
        } else {
            (
                format!(
                    "median {} (p99 {}; adopt_layout alone {})",
                    human_us(timing.p50_us),
                    human_us(timing.p99_us),
                    human_us(adopt.p50_us)
                ),
                format!("||F|| {fb:.3e} before -> {fa:.3e} adopted"),
            )
        };
        report.notes.push(format!(
            "event-cost {label} ({what}): {cost}; {start}, {f1:.3e} after one update, max {fmax:.3e} and {fend:.3e} at the end of the next {AFTER_EVENT} s"
        ));
    }
    report.notes.push(format!(
        "event-cost: {repeat} repetitions; times are per event (the row's updates column counts events); the warm event phase includes the composition changes, the new plant, the record's new segment, prepare_events and adopt_layout; the cold restart includes building the 3-agent loop and its zero-horizon initialisation"
    ));
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(scenario: &str) -> BenchRow {
        BenchRow {
            scenario: scenario.to_owned(),
            run: "main".into(),
            solver: "cmscgmres",
            composition: "modular",
            agents: 2,
            stages: 10,
            kmax: 5,
            updates: 100,
            timing: Timing {
                count: 100,
                mean_us: 12.3456,
                p50_us: 10.0,
                p99_us: f64::NAN,
                max_us: 40.0,
            },
            allocs_per_update: 0.0,
            thesis: "mean 0.77 ms".into(),
            extra: vec![
                ("note", Value::Str("tab\there".into())),
                ("ratio", Value::Num(f64::INFINITY)),
                ("count", Value::Int(7)),
            ],
        }
    }

    #[test]
    fn json_lines_parse_back_with_every_character() {
        // Quotes, backslashes, control characters and non-ASCII text survive the escaping.
        let name = "a \"quoted\" back\\slash, new\nline, bell \u{7}, é, 🚁";
        let line = row(name).to_json();
        assert!(!line.contains('\n'), "one line: {line}");
        let v: serde_json::Value = serde_json::from_str(&line).expect("valid JSON");
        assert_eq!(v["scenario"], name);
        assert_eq!(v["note"], "tab\there");
        assert_eq!(v["mean_us"], 12.346);
        assert!(v["p99_us"].is_null(), "NaN is null");
        assert!(v["ratio"].is_null(), "infinity is null");
        assert_eq!(v["count"], 7);
        assert_eq!(v["N"], 10);
        // The keys of the issue first, in order.
        assert!(line.starts_with("{\"scenario\":"), "{line}");
        let keys: Vec<&str> = ["scenario", "solver", "composition", "agents", "N", "kmax"]
            .into_iter()
            .collect();
        let pos: Vec<usize> = keys
            .iter()
            .map(|k| line.find(&format!("\"{k}\":")).unwrap())
            .collect();
        assert!(pos.windows(2).all(|w| w[0] < w[1]), "{line}");
    }
}
