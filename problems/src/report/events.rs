//! `denmpc bench event-strategies`: what a user sees in the closed loop after an event, per
//! event kind and solver strategy, from the same state.
//!
//! Two problems: runtime-formation's (RHMY agents with barrier input limits and pairwise
//! collision avoidance, its settings; events at 8 s) and the 32-agent scaling swarm (the same
//! agents on a 1.5 m grid, all-pairs collision avoidance; events in transit at
//! [`SWARM_TRANSIT_AT`] and settled at [`SWARM_SETTLED_AT`]). Per
//! problem four event kinds ([`EventKind`]), per kind every [`STRATEGIES`] entry: one closed
//! loop each, deterministic up to the event, so that every strategy meets the event in the
//! same state (checked: the pre-event `||F||` and states agree bitwise).
//!
//! Measured over the [`WINDOW`] after the event: the closed-loop cost (the stage cost of the
//! final composition integrated along the closed loop, [`denmpc_report::cost`]), the largest
//! constraint violation, the smallest inter-agent distance, `||F||` at the event and its
//! maximum over the next second, the time until `||F||` is back at its pre-event level, and
//! the event phase's wall time and allocations ([`ClosedLoop::phase_log`]).

use std::time::Duration;

use denmpc::Settings;
use denmpc::closed_loop::{ClosedLoop, LoopEvent};
use denmpc::compose::AddOptions;
use denmpc::event::Event;
use denmpc::sim::Plant;
use denmpc::solver::{EventPolish, EventRestart, EventStart};
use denmpc_report::constraints;
use denmpc_report::cost::closed_loop_cost;

use super::bench::{
    BenchReport, BenchRow, PAIR_STARTS, THIRD_START, Value, event_loop, progress, rhmy_overrides,
    round3, swarm, swarm_of,
};
use super::stats::Timing;
use crate::models::Rhmy;
use crate::scenarios::common::{distance, params};
use crate::terms::{CollisionAvoidancePair, FormationDistance, InputLimitsBarrier};

/// The window after the event over which the closed loop is measured (s).
pub const WINDOW: f64 = 5.0;
/// The window of the largest `||F||` after the event (s).
const F_WINDOW: f64 = 1.0;
/// Event time in the runtime-formation problem (s): its t1.
const FORMATION_EVENT_AT: f64 = super::bench::EVENT_AT;
/// Event times in the 32-agent swarm (s): in transit (the agents still converging on the
/// common target, `||F||` about 10 with its kmax 6) and settled (`||F||` about 0.03).
pub const SWARM_TRANSIT_AT: f64 = 4.0;
/// See [`SWARM_TRANSIT_AT`].
pub const SWARM_SETTLED_AT: f64 = 12.0;
/// Agents of the swarm problem.
pub const SWARM_AGENTS: usize = 32;

/// What happens at the event.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EventKind {
    /// An agent joins with its input limits and its collision-avoidance couplings to every
    /// running agent.
    AddAgent,
    /// A formation-distance coupling (`d_des` 2.5 m) between two running agents.
    AddCoupling,
    /// An agent leaves with its constraint and couplings.
    RemoveAgent,
    /// The target of one agent steps by 1 m in x.
    TargetStep,
    /// A parameter event that sets an agent's target to the value it has: nothing changes,
    /// so the warm strategies keep running as they were and only the cold restarts act. The
    /// control experiment: what a restart alone does to the closed loop.
    NoChange,
}

/// Every event kind, in table order.
pub const KINDS: [EventKind; 5] = [
    EventKind::AddAgent,
    EventKind::AddCoupling,
    EventKind::RemoveAgent,
    EventKind::TargetStep,
    EventKind::NoChange,
];

impl EventKind {
    /// Short label.
    pub fn label(self) -> &'static str {
        match self {
            Self::AddAgent => "add-agent",
            Self::AddCoupling => "add-coupling",
            Self::RemoveAgent => "remove-agent",
            Self::TargetStep => "target-step",
            Self::NoChange => "no-change",
        }
    }
}

/// A solver strategy at events: a change of the settings.
#[derive(Clone, Copy, Debug)]
pub struct Strategy {
    /// Short label.
    pub label: &'static str,
    /// What it does.
    pub what: &'static str,
    apply: fn(Settings) -> Settings,
}

impl Strategy {
    /// `base` with this strategy.
    pub fn settings(&self, base: Settings) -> Settings {
        (self.apply)(base)
    }
}

/// The strategies compared.
pub const STRATEGIES: [Strategy; 9] = [
    Strategy {
        label: "warm-copy",
        what: "warm start, new entries' zero-horizon solution copied to every stage (the thesis's rule)",
        apply: |s| Settings {
            event_start: EventStart::ZeroHorizon,
            event_polish: NO_POLISH,
            event_refine_iterations: 0,
            event_restart: EventRestart::Never,
            ..s
        },
    },
    Strategy {
        label: "warm-copy-refine5",
        what: "warm-copy, then 5 Newton iterations on the new entries of the whole F (event_refine_iterations)",
        apply: |s| Settings {
            event_start: EventStart::ZeroHorizon,
            event_polish: NO_POLISH,
            event_refine_iterations: 5,
            event_restart: EventRestart::Never,
            ..s
        },
    },
    Strategy {
        label: "warm-horizon",
        what: "warm start, the new agents' local problem over the horizon (EventStart::Horizon, 2 iterations), no polish",
        apply: |s| Settings {
            event_start: EventStart::HORIZON,
            event_polish: NO_POLISH,
            event_refine_iterations: 0,
            event_restart: EventRestart::Never,
            ..s
        },
    },
    Strategy {
        label: "warm-polish1",
        what: "horizon start, then one polish iteration (6 GMRES, EventPolish::ONE) on the whole solution, within the event budget dt/4 (the defaults but for the polish, which is off by default)",
        apply: |s| Settings {
            event_start: EventStart::HORIZON,
            event_polish: EventPolish::ONE,
            event_budget: None,
            event_refine_iterations: 0,
            event_restart: EventRestart::Never,
            ..s
        },
    },
    Strategy {
        label: "default",
        what: "the defaults of Settings: as warm-polish1, then a cold restart (Regrow) if the warm ||F|| (structural events: adopted; parameter events: under the new parameters) is above 10 (EventRestart::FALLBACK)",
        apply: |s| {
            let d = Settings::default();
            Settings {
                event_start: d.event_start,
                event_polish: d.event_polish,
                event_budget: d.event_budget,
                event_refine_iterations: d.event_refine_iterations,
                event_restart: d.event_restart,
                ..s
            }
        },
    },
    Strategy {
        label: "warm-fallback1",
        what: "as default with the threshold 1",
        apply: |s| Settings {
            event_start: EventStart::HORIZON,
            event_polish: EventPolish::ONE,
            event_budget: None,
            event_refine_iterations: 0,
            event_restart: EventRestart::Fallback { max_residual: 1.0 },
            ..s
        },
    },
    Strategy {
        label: "warm-polish2-unbounded",
        what: "horizon start, then two polish iterations (10 GMRES each) without time budget",
        apply: |s| Settings {
            event_start: EventStart::HORIZON,
            event_polish: EventPolish {
                iterations: 2,
                kmax: 10,
            },
            event_budget: Some(f64::INFINITY),
            event_refine_iterations: 0,
            event_restart: EventRestart::Never,
            ..s
        },
    },
    Strategy {
        label: "cold-regrow",
        what: "cold restart, horizon regrowing from zero (EventRestart::Regrow, DENMPC's)",
        apply: |s| Settings {
            event_restart: EventRestart::Regrow,
            ..s
        },
    },
    Strategy {
        label: "cold-keep",
        what: "cold restart keeping the horizon: zero-horizon solution over T(t) (EventRestart::KeepHorizon)",
        apply: |s| Settings {
            event_restart: EventRestart::KeepHorizon,
            ..s
        },
    },
];

const NO_POLISH: EventPolish = EventPolish {
    iterations: 0,
    kmax: 0,
};

/// A problem with its events.
#[derive(Clone, Copy, Debug)]
pub struct Problem {
    /// Label.
    pub label: &'static str,
    /// Event time (s).
    pub event_at: f64,
    /// Agents before the add (the largest count is one more).
    pub agents: usize,
    build: fn(EventKind, Settings) -> Result<ClosedLoop, String>,
}

impl Problem {
    /// The closed loop with event `kind` scheduled at [`Problem::event_at`].
    pub fn build(&self, kind: EventKind, settings: Settings) -> Result<ClosedLoop, String> {
        (self.build)(kind, settings)
    }
}

/// runtime-formation and the 32-agent swarm, in transit and settled.
pub const PROBLEMS: [Problem; 3] = [
    Problem {
        label: "runtime-formation",
        event_at: FORMATION_EVENT_AT,
        agents: 2,
        build: formation,
    },
    Problem {
        label: "swarm-32-transit",
        event_at: SWARM_TRANSIT_AT,
        agents: SWARM_AGENTS,
        build: |k, s| swarm_problem(k, s, SWARM_TRANSIT_AT),
    },
    Problem {
        label: "swarm-32-settled",
        event_at: SWARM_SETTLED_AT,
        agents: SWARM_AGENTS,
        build: |k, s| swarm_problem(k, s, SWARM_SETTLED_AT),
    },
];

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

/// A formation-distance coupling of `i` and `j` with `d_des` 2.5 m.
fn formation_coupling(i: &str, j: &str) -> Result<LoopEvent, String> {
    let p = params(&FormationDistance, &[("d_des", &[2.5])]).map_err(err)?;
    Ok(Event::AddCoupling {
        component: Box::new(FormationDistance),
        i: i.into(),
        j: j.into(),
        options: AddOptions::default().with_params(p),
    }
    .into())
}

/// `agent`'s target set to `(x, 0, 2)` (it is `(0, 0, 2)`).
fn target_at(agent: &str, x: f64) -> LoopEvent {
    Event::SetParam {
        target: agent.into(),
        name: "x_des".into(),
        values: vec![x, 0.0, 2.0, 0.0, 0.0, 0.0],
    }
    .into()
}

/// The events adding agent `name` at `x0` with barrier limits and CA couplings to `others`.
fn add_agent_events(
    name: &str,
    x0: &[f64; 6],
    others: &[String],
) -> Result<Vec<LoopEvent>, String> {
    let p = params(&Rhmy, &rhmy_overrides()).map_err(err)?;
    let plant = Plant::new(Box::new(Rhmy), x0)
        .and_then(|pl| pl.with_params(&p))
        .map_err(err)?;
    let mut events = vec![
        LoopEvent::AddAgent {
            component: Box::new(Rhmy),
            options: AddOptions::named(name).with_params(p),
            plant,
        },
        Event::AddConstraint {
            component: Box::new(InputLimitsBarrier),
            agent: name.into(),
            options: AddOptions::default(),
        }
        .into(),
    ];
    for o in others {
        events.push(
            Event::AddCoupling {
                component: Box::new(CollisionAvoidancePair),
                i: o.as_str().into(),
                j: name.into(),
                options: AddOptions::default(),
            }
            .into(),
        );
    }
    Ok(events)
}

/// runtime-formation's problem with the event `kind` at 8 s: UAV 1 and 2 (UAV 1 to 3 for the
/// removal) at its start positions; UAV 3 joins at (2.4, 1, 2) as in runtime-formation.
fn formation(kind: EventKind, settings: Settings) -> Result<ClosedLoop, String> {
    let at = FORMATION_EVENT_AT;
    let mut cl = match kind {
        EventKind::AddAgent => return event_loop(settings),
        EventKind::RemoveAgent => {
            swarm_of(&[PAIR_STARTS[0], PAIR_STARTS[1], THIRD_START], settings).map_err(err)?
        }
        _ => swarm_of(&PAIR_STARTS, settings).map_err(err)?,
    };
    let event = match kind {
        EventKind::AddAgent => unreachable!("returned above"),
        EventKind::AddCoupling => formation_coupling("uav1", "uav2")?,
        EventKind::RemoveAgent => Event::Remove {
            target: "uav3".into(),
        }
        .into(),
        EventKind::TargetStep => target_at("uav1", 1.0),
        EventKind::NoChange => target_at("uav1", 0.0),
    };
    cl.schedule(at, event).map_err(err)?;
    Ok(cl)
}

/// Where the 33rd agent joins the swarm: (7, 0, 2), 2.25 m beyond the start grid's +x edge,
/// 3-4 m outside the swarm at the event times (it has contracted towards the target).
const SWARM_NEWCOMER: [f64; 6] = [7.0, 0.0, 2.0, 0.0, 0.0, 0.0];

/// The 32-agent swarm with the event `kind` at `at`.
fn swarm_problem(kind: EventKind, settings: Settings, at: f64) -> Result<ClosedLoop, String> {
    let n = SWARM_AGENTS;
    let mut cl = swarm(n, settings).map_err(err)?;
    let names: Vec<String> = (1..=n).map(|k| format!("uav{k}")).collect();
    let events = match kind {
        EventKind::AddAgent => add_agent_events(&format!("uav{}", n + 1), &SWARM_NEWCOMER, &names)?,
        EventKind::AddCoupling => vec![formation_coupling("uav1", "uav2")?],
        EventKind::RemoveAgent => vec![
            Event::Remove {
                target: "uav16".into(),
            }
            .into(),
        ],
        EventKind::TargetStep => vec![target_at("uav1", 1.0)],
        EventKind::NoChange => vec![target_at("uav1", 0.0)],
    };
    for e in events {
        cl.schedule(at, e).map_err(err)?;
    }
    Ok(cl)
}

/// What one closed loop measured after its event.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    /// Event phase wall time (µs).
    pub phase_us: f64,
    /// Event phase allocations.
    pub allocations: u64,
    /// `||F||` of the update before the event step.
    pub f_before: f64,
    /// `||F||` at the event step's update (the adopted or restarted solution).
    pub f_event: f64,
    /// `||G||` there (a parameter event shows in the costates' continuity, not in `F`).
    pub g_event: f64,
    /// Largest `||F||` over `F_WINDOW` from the event on.
    pub f_max_1s: f64,
    /// Time from the event until `||F||` is back at or below `f_before` (NaN: not within the
    /// window).
    pub reconverge_s: f64,
    /// Closed-loop cost over [`WINDOW`] from the event.
    pub cost: f64,
    /// Largest inequality value over the window (positive: violated).
    pub max_violation: f64,
    /// Smallest distance between two agents over the window (m).
    pub min_distance: f64,
    /// `||F||` at the end of the window.
    pub f_end: f64,
    /// The solver restarted cold.
    pub cold: bool,
    /// `||F||` of the adopted solution over the new rows and the staying rows (NaN without an
    /// adoption).
    pub f_new_rows: f64,
    /// See `f_new_rows`.
    pub f_staying_rows: f64,
    /// Newton and GMRES iterations of the horizon start (0 if it did not run).
    pub horizon_iterations: (usize, usize),
    /// The state at the event step and the pre-event record, to check that every strategy met
    /// the event in the same state.
    fingerprint: Vec<u64>,
}

/// One closed loop of `problem` with event `kind` under `settings`, run to the end of the
/// window.
pub fn run_one(problem: &Problem, kind: EventKind, settings: Settings) -> Result<Outcome, String> {
    let mut cl = (problem.build)(kind, settings)?;
    cl.run(problem.event_at + WINDOW).map_err(err)?;
    let failed: Vec<String> = cl
        .event_log()
        .iter()
        .filter_map(|e| e.result.as_ref().err().map(|r| format!("{}: {r}", e.what)))
        .collect();
    if !failed.is_empty() {
        return Err(format!("events refused: {failed:?}"));
    }
    let phase = *cl
        .phase_log()
        .iter()
        .find(|p| p.events > 0)
        .ok_or("no event phase")?;
    let (r, dt) = (cl.record(), settings.dt);
    let k = phase.step;
    let expected = (problem.event_at / dt).round() as usize;
    if k != expected || k == 0 {
        return Err(format!("event handled at step {k}, expected {expected}"));
    }
    let f = r.f_norm();
    let end = f.len();
    let steps = |s: f64| (s / dt).round() as usize;
    let window = k..(k + steps(WINDOW)).min(end);
    let f_before = f[k - 1];
    let f_max_1s = f[k..(k + steps(F_WINDOW)).min(end)]
        .iter()
        .copied()
        .fold(f64::NAN, f64::max);
    let reconverge_s = window
        .clone()
        .find(|&j| f[j] <= f_before)
        .map_or(f64::NAN, |j| (j - k) as f64 * dt);
    let cost = closed_loop_cost(&cl, window.start, window.end);
    let max_violation = constraints::values(&cl)
        .iter()
        .filter(|b| b.inequality)
        .flat_map(|b| {
            b.rows
                .iter()
                .flat_map(|row| row[window.clone()].iter().copied())
        })
        .filter(|v| v.is_finite())
        .fold(f64::NEG_INFINITY, f64::max);
    let names: Vec<String> = r
        .segments()
        .last()
        .map(|s| s.agents.iter().map(|a| a.name.clone()).collect())
        .unwrap_or_default();
    let mut min_distance = f64::INFINITY;
    for (i, a) in names.iter().enumerate() {
        for b in &names[i + 1..] {
            let d = distance(r, a, b);
            for v in &d[window.clone()] {
                if v.is_finite() {
                    min_distance = min_distance.min(*v);
                }
            }
        }
    }
    let adopt = cl.adopt_log().iter().find(|a| a.step == k);
    let info = adopt.and_then(|a| a.result.as_ref().ok());
    let cold = phase.restarted
        || adopt.is_some_and(|a| a.rebuilt.is_some())
        || info.is_some_and(|i| i.cold);
    let mut fingerprint: Vec<u64> = f[..k].iter().map(|v| v.to_bits()).collect();
    fingerprint.extend(r.x_at(k).unwrap_or_default().iter().map(|v| v.to_bits()));
    Ok(Outcome {
        phase_us: phase.elapsed.as_secs_f64() * 1e6,
        allocations: phase.allocations,
        f_before,
        f_event: f[k],
        g_event: r.g_norm()[k],
        f_max_1s,
        reconverge_s,
        cost,
        max_violation,
        min_distance,
        f_end: f[window.end - 1],
        cold,
        f_new_rows: info.map_or(f64::NAN, |i| i.f_norm_new_rows),
        f_staying_rows: info.map_or(f64::NAN, |i| i.f_norm_staying_rows),
        horizon_iterations: info
            .and_then(|i| i.horizon)
            .map_or((0, 0), |h| (h.iterations, h.gmres_iterations)),
        fingerprint,
    })
}

/// Every problem, kind and strategy: `repeat` runs each for runtime-formation (the event
/// phase time is their median; the closed loops are identical), one for the swarm (its runs
/// take seconds each). `only` restricts to one problem label.
pub fn event_strategies(repeat: usize, only: Option<&str>) -> Result<BenchReport, String> {
    let base = crate::scenarios::runtime_formation_settings();
    let mut report = BenchReport::default();
    for problem in PROBLEMS
        .iter()
        .filter(|p| only.is_none_or(|o| o == p.label))
    {
        let reps = if problem.agents > 2 { 1 } else { repeat.max(1) };
        for kind in KINDS {
            let mut outcomes: Vec<(Strategy, Outcome)> = Vec::new();
            for strategy in STRATEGIES {
                progress(&format!(
                    "event-strategies {} {} {}",
                    problem.label,
                    kind.label(),
                    strategy.label
                ));
                let settings = strategy.settings(base);
                let mut times = Vec::new();
                let mut first: Option<Outcome> = None;
                let mut spread = 0.0f64;
                for _ in 0..reps {
                    let o = run_one(problem, kind, settings).map_err(|e| {
                        format!("{} {} {}: {e}", problem.label, kind.label(), strategy.label)
                    })?;
                    times.push(Duration::from_secs_f64(o.phase_us * 1e-6));
                    if let Some(f) = &first {
                        if f.fingerprint != o.fingerprint {
                            return Err(format!(
                                "{} {} {}: repetitions reach the event in different states (the loop is not deterministic)",
                                problem.label,
                                kind.label(),
                                strategy.label
                            ));
                        }
                        if f.cost.to_bits() != o.cost.to_bits() {
                            // The event budget is wall time: a solve it stops in one run and
                            // not in another changes what follows.
                            let delta = (o.cost - f.cost) / f.cost;
                            spread = spread.max(delta.abs());
                        }
                    } else {
                        first = Some(o);
                    }
                }
                let mut o = first.ok_or("no run")?;
                if spread > 0.0 {
                    report.notes.push(format!(
                        "{} {} {}: the closed loop after the event differs between repetitions (the event budget is wall time), cost up to {:.2e} relative; the first run is reported",
                        problem.label,
                        kind.label(),
                        strategy.label,
                        spread
                    ));
                }
                let timing = Timing::of(&times);
                o.phase_us = timing.p50_us;
                if let Some((s0, o0)) = outcomes.first()
                    && o0.fingerprint != o.fingerprint
                {
                    return Err(format!(
                        "{} {}: {} and {} reach the event in different states",
                        problem.label,
                        kind.label(),
                        s0.label,
                        strategy.label
                    ));
                }
                report
                    .rows
                    .push(row(problem, kind, &strategy, &o, timing, &base));
                outcomes.push((strategy, o));
            }
            notes(&mut report, problem, kind, &outcomes);
        }
    }
    report.notes.push(format!(
        "event-strategies: closed-loop cost = integral of the final composition's stage cost over {WINDOW} s from the event; reconverge = time until ||F|| is back at its pre-event level (- if not within {WINDOW} s); phase = the event step's whole event phase (composition, plants, record, solver), median of {repeat} runs for runtime-formation, one run for swarm-32"
    ));
    Ok(report)
}

fn row(
    problem: &Problem,
    kind: EventKind,
    strategy: &Strategy,
    o: &Outcome,
    timing: Timing,
    base: &Settings,
) -> BenchRow {
    let agents = problem.agents
        + usize::from(
            matches!(kind, EventKind::AddAgent)
                || (problem.agents == 2 && kind == EventKind::RemoveAgent),
        );
    BenchRow {
        scenario: format!("event-strategies/{}", problem.label),
        run: format!("{}/{}", kind.label(), strategy.label),
        solver: "cmscgmres",
        composition: "modular",
        agents,
        stages: base.stages,
        kmax: base.kmax,
        updates: timing.count,
        timing,
        allocs_per_update: o.allocations as f64,
        thesis: "-".to_owned(),
        extra: vec![
            ("per", Value::Str("event".to_owned())),
            ("cost_5s", Value::Num(o.cost)),
            ("max_violation", Value::Num(o.max_violation)),
            ("min_distance", Value::Num(round3(o.min_distance))),
            ("f_norm_before", Value::Num(o.f_before)),
            ("f_norm_event", Value::Num(o.f_event)),
            ("g_norm_event", Value::Num(o.g_event)),
            ("f_norm_max_1s", Value::Num(o.f_max_1s)),
            ("f_norm_end", Value::Num(o.f_end)),
            ("reconverge_s", Value::Num(o.reconverge_s)),
            ("f_norm_new_rows", Value::Num(o.f_new_rows)),
            ("f_norm_staying_rows", Value::Num(o.f_staying_rows)),
            ("horizon_newton", Value::Int(o.horizon_iterations.0 as u64)),
            ("horizon_gmres", Value::Int(o.horizon_iterations.1 as u64)),
            ("cold", Value::Str(o.cold.to_string())),
        ],
    }
}

fn notes(
    report: &mut BenchReport,
    problem: &Problem,
    kind: EventKind,
    outcomes: &[(Strategy, Outcome)],
) {
    report.notes.push(format!(
        "{} {}: | strategy | cost {WINDOW} s | rel. to cold-regrow | max violation | min distance m | ||F|| before | at event | max 1 s | ||G|| at event | reconverge s | phase µs | allocs | new rows | staying rows |",
        problem.label,
        kind.label()
    ));
    let reference = outcomes
        .iter()
        .find(|(s, _)| s.label == "cold-regrow")
        .map_or(f64::NAN, |(_, o)| o.cost);
    for (s, o) in outcomes {
        let rec = if o.reconverge_s.is_nan() {
            "-".to_owned()
        } else {
            format!("{:.2}", o.reconverge_s)
        };
        report.notes.push(format!(
            "{} {}: | {} | {:.4} | {:+.2} % | {:.2e} | {:.3} | {:.2e} | {:.3e} | {:.3e} | {:.2e} | {rec} | {:.0} | {} | {:.2e} | {:.2e} |",
            problem.label,
            kind.label(),
            s.label,
            o.cost,
            100.0 * (o.cost / reference - 1.0),
            o.max_violation,
            o.min_distance,
            o.f_before,
            o.f_event,
            o.f_max_1s,
            o.g_event,
            o.phase_us,
            o.allocations,
            o.f_new_rows,
            o.f_staying_rows,
        ));
    }
}
