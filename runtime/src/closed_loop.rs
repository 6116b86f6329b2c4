//! Closed-loop simulation: a [`Composition`] controlled by a [`Solver`], one [`Plant`] per
//! agent, events from a timed list and a thread-safe queue, everything recorded.
//!
//! Per control interval `[t, t + dt]` (`dt` = [`Settings::dt`], `t = t_0 + k dt`),
//! [`ClosedLoop::step`] does
//!
//! 1. **measure**: the plants' states into the global `x_0` (composition layout);
//! 2. **events**: the due timed events and the queued ones: [`Solver::prepare_events`] in the
//!    old layout, the events in order (each may fail alone, see [`ClosedLoop::event_log`]),
//!    plants added and removed with their agents, then one [`Solver::adopt_layout`] for the
//!    combined layout map (on failure the solver is rebuilt and cold-initialised). With a
//!    non-finite measurement the events are still applied (so that e.g. removing a faulty
//!    agent is never blocked), but the adoption waits for the first finite measurement
//!    (without the carried continuity residual, `G_kept = 0`);
//! 3. **hook**: an optional user function ([`ClosedLoop::set_hook`]) that may change
//!    parameters allocation-free ([`StepContext::set_param`], e.g. the target position control
//!    PI loop (5.43)) or the measurement (fault injection, measurement noise);
//! 4. **update**: [`Solver::update`] at `(t, x_0)`;
//! 5. **apply**: the solver's control, `u_0` of `U` on entry (the continuation's explicit step, thesis §4.3), to every plant
//!    (its slice of the global `u`); if the update was refused (e.g. a NaN measurement), the
//!    [`Fallback`] control instead;
//! 6. **integrate** every plant over `[t, t + dt]`.
//!
//! Everything is recorded in a [`Record`]: time, plant states (global `x`), applied controls,
//! tracked parameters (e.g. targets), `||F||`, `||G||`, GMRES iterations, status, update wall
//! time, and the allocations of each step with the event phase excluded (meaningful with the
//! [`crate::alloc_counter::CountingAllocator`] installed, zero otherwise).
//!
//! Allocation: [`ClosedLoop::run`] (or [`ClosedLoop::reserve`]) reserves the record for the
//! planned number of steps; a step without events then does not allocate. Steps beyond the
//! reservation grow the buffers (amortised doubling). The event phase allocates (it may), and
//! re-reserves the record for the remaining planned steps in the new dimensions.
//!
//! Robustness: `step` never panics. A refused update (non-finite measurement, a solver that
//! could not be initialised) applies the fallback and is recorded as
//! [`StepStatus::Refused`]; recoveries inside the solver are recorded with their
//! [`Status::Recovered`].

use core::fmt;
use std::collections::VecDeque;
use std::fmt::Write as _;
use std::ops::Range;
use std::time::{Duration, Instant};

use crate::alloc_counter::allocations;
use crate::component::Component;
use crate::compose::{
    AddOptions, ComposeError, Composition, Handle, LayoutMap, ParamIndex, Retired, Who,
};
use crate::event::{ComponentRef, Event, EventReceiver, TimedEvents};
use crate::inequality::AdaptiveReward;
use crate::inequality::adapter::{Blocks, RewardAdapter};
use crate::num::Num;
use crate::ocp::Ocp;
use crate::sim::{Plant, SimError};
use crate::solver::{
    AdoptError, AdoptInfo, EventFallback, EventRestart, InitError, InitInfo, InitialGuess,
    Settings, SettingsError, Solver, Status, UpdateError,
};

/// An event of the closed loop: a composition event, or one that also concerns plants.
// Events are rare and moved a few times; boxing the plant would only burden the API.
#[allow(clippy::large_enum_variant)]
pub enum LoopEvent {
    /// A composition event. Removing an agent removes its plant. An
    /// [`Event::AddAgent`] needs a plant staged under the agent's name
    /// ([`ClosedLoop::stage_plant`]); otherwise it is refused.
    Ocp(Event),
    /// Adds an agent to the controller and its plant, whose state is the agent's initial
    /// state.
    AddAgent {
        /// The agent.
        component: Box<dyn Component>,
        /// Name and parameters in the composition.
        options: AddOptions,
        /// The agent's plant (same state and control names).
        plant: Plant,
    },
    /// Sets a parameter of an agent's plant (e.g. a changing model mismatch).
    SetPlantParam {
        /// The agent.
        agent: ComponentRef,
        /// Parameter name.
        name: String,
        /// New values.
        values: Vec<f64>,
    },
}

impl From<Event> for LoopEvent {
    fn from(e: Event) -> Self {
        Self::Ocp(e)
    }
}

impl fmt::Debug for LoopEvent {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Ocp(e) => e.fmt(f),
            Self::AddAgent {
                component,
                options,
                plant,
            } => f
                .debug_struct("AddAgent")
                .field("component", &component.info().name)
                .field("name", &options.name)
                // The values are in the composition; formatting them (a few dozen floats)
                // was a tenth of runtime-formation's event phase, for the event log alone.
                .field("params", &options.params.as_ref().map(Vec::len))
                .field("plant", plant)
                .finish(),
            Self::SetPlantParam {
                agent,
                name,
                values,
            } => f
                .debug_struct("SetPlantParam")
                .field("agent", agent)
                .field("name", name)
                .field("values", values)
                .finish(),
        }
    }
}

/// The control applied when an update is refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Fallback {
    /// Keep applying the last applied control (default): safe for short outages of the
    /// measurement, and what a real vehicle's command hold does.
    #[default]
    KeepLast,
    /// Apply zero: for velocity-reference models (the hover models) this commands hover.
    Zero,
}

/// A refused closed-loop operation or event.
#[derive(Clone, Debug, PartialEq)]
pub enum LoopError {
    /// Invalid solver settings.
    Settings(SettingsError),
    /// A composition operation was refused (the composition is unchanged).
    Compose(ComposeError),
    /// A plant operation was refused.
    Sim(SimError),
    /// The agent has no plant.
    MissingPlant(Who),
    /// An agent added by [`LoopEvent::Ocp`] without a staged plant of its name.
    NoPlantFor(Option<String>),
    /// The component is not an agent.
    NotAnAgent(Who),
    /// The agent already has a plant.
    DuplicatePlant(Who),
    /// The plant does not fit its agent.
    PlantMismatch {
        /// The agent.
        agent: Who,
        /// What differs.
        reason: &'static str,
    },
    /// The solver could not be initialised.
    Init(InitError),
    /// Only possible before [`ClosedLoop::start`].
    AlreadyStarted,
    /// A duration or time that is NaN, infinite or negative.
    InvalidTime(f64),
    /// A start time at which `f64` cannot resolve the update interval (`t0 + dt == t0`, say).
    TimeResolution(f64),
}

impl fmt::Display for LoopError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Settings(e) => write!(f, "solver settings: {e}"),
            Self::Compose(e) => write!(f, "composition: {e}"),
            Self::Sim(e) => write!(f, "plant: {e}"),
            Self::MissingPlant(a) => write!(
                f,
                "agent {a} has no plant (attach one with `ClosedLoop::add_plant`)"
            ),
            Self::NoPlantFor(Some(n)) => write!(
                f,
                "no plant staged for the added agent `{n}` (`ClosedLoop::stage_plant`)"
            ),
            Self::NoPlantFor(None) => {
                f.write_str("an agent added by an event needs a name under which a plant is staged")
            }
            Self::NotAnAgent(c) => write!(f, "component {c} is not an agent"),
            Self::DuplicatePlant(a) => write!(f, "agent {a} already has a plant"),
            Self::PlantMismatch { agent, reason } => {
                write!(f, "plant does not fit agent {agent}: {reason}")
            }
            Self::Init(e) => write!(f, "solver initialisation: {e}"),
            Self::AlreadyStarted => f.write_str("the loop has already started"),
            Self::InvalidTime(t) => write!(f, "invalid time {}", Num(*t)),
            Self::TimeResolution(t) => write!(
                f,
                "start time {} is too large for f64 to resolve the update interval: use a recent origin",
                Num(*t)
            ),
        }
    }
}

impl std::error::Error for LoopError {}

impl From<ComposeError> for LoopError {
    fn from(e: ComposeError) -> Self {
        Self::Compose(e)
    }
}

impl From<SimError> for LoopError {
    fn from(e: SimError) -> Self {
        Self::Sim(e)
    }
}

/// Outcome of one step's update.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StepStatus {
    /// The solver ran (possibly recovering, see [`Status::Recovered`]).
    Solved(Status),
    /// The update was refused; the [`Fallback`] control was applied.
    Refused(UpdateError),
}

/// What one [`ClosedLoop::step`] did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepReport {
    /// Time of the step (start of the control interval).
    pub t: f64,
    /// Outcome of the update.
    pub status: StepStatus,
    /// `||F||` of the update (NaN if refused).
    pub f_norm: f64,
    /// Events handled in this step (applied or refused).
    pub events: usize,
}

/// One handled event, in [`ClosedLoop::event_log`].
#[derive(Clone, Debug, PartialEq)]
pub struct EventRecord {
    /// Time of the step that handled it.
    pub t: f64,
    /// Step index.
    pub step: usize,
    /// The event (`Debug` form).
    pub what: String,
    /// Applied, or refused (then nothing changed).
    pub result: Result<(), LoopError>,
}

/// The solver's adoption of a new layout, in [`ClosedLoop::adopt_log`].
#[derive(Clone, Debug, PartialEq)]
pub struct AdoptRecord {
    /// Time of the step.
    pub t: f64,
    /// Step index.
    pub step: usize,
    /// The warm start, or why it was refused.
    pub result: Result<AdoptInfo, AdoptError>,
    /// After a refused warm start: whether the rebuilt solver was cold-initialised.
    pub rebuilt: Option<bool>,
    /// Wall time of the whole event phase of the step: composition changes, plants, record,
    /// [`Solver::prepare_events`] and [`Solver::adopt_layout`].
    pub elapsed: Duration,
}

/// The event phase of one step, in [`ClosedLoop::phase_log`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhaseRecord {
    /// Time of the step.
    pub t: f64,
    /// Step index.
    pub step: usize,
    /// Events handled (applied or refused).
    pub events: usize,
    /// Wall time of the whole event phase: composition changes, plants, record,
    /// [`Solver::prepare_events`], [`Solver::adopt_layout`] or [`Solver::restart`].
    pub elapsed: Duration,
    /// Heap allocations of the event phase (needs the counting allocator).
    pub allocations: u64,
    /// The solver was restarted cold after parameter events
    /// ([`crate::Settings::event_restart`]; structural events report it in
    /// [`ClosedLoop::adopt_log`]).
    pub restarted: bool,
    /// [`EventRestart::Fallback`] restarted the solver cold in this phase (structural or
    /// parameter events): the warm `||F||` and the threshold. [`ClosedLoop::fallback_lines`]
    /// says it in words.
    pub fallback: Option<EventFallback>,
}

/// Context of the per-step hook ([`ClosedLoop::set_hook`]).
pub struct StepContext<'a> {
    /// Time of the step.
    pub t: f64,
    /// Step index.
    pub step: usize,
    /// The measured global state the solver will receive (may be modified: measurement noise,
    /// fault injection).
    pub x: &'a mut [f64],
    composition: &'a mut Composition,
}

impl StepContext<'_> {
    /// The composition (read only; change parameters with [`StepContext::set_param`]).
    pub fn composition(&self) -> &Composition {
        self.composition
    }

    /// A resolved parameter's values.
    pub fn param(&self, i: ParamIndex) -> Result<&[f64], ComposeError> {
        self.composition.param_at(i)
    }

    /// Sets a resolved parameter without allocating ([`Composition::set_param_at`]).
    pub fn set_param(&mut self, i: ParamIndex, values: &[f64]) -> Result<(), ComposeError> {
        self.composition.set_param_at(i, values)
    }

    /// The measured value of an agent's state (`None` for an unknown agent or name; that
    /// error path allocates, resolve indices once with [`Composition::state_index`] instead
    /// if it can happen).
    pub fn state(&self, agent: Handle, name: &str) -> Option<f64> {
        let k = self.composition.state_index(agent, name).ok()?;
        self.x.get(k).copied()
    }
}

/// The per-step hook.
pub type StepHook = Box<dyn FnMut(&mut StepContext<'_>)>;

/// A rule of [`ClosedLoop::track_params_by`]: the names of the parameters of component `h`
/// to track.
pub type TrackRule = Box<dyn FnMut(&Composition, Handle) -> Vec<&'static str>>;

/// An agent's place in the global vectors during a [`Segment`].
#[derive(Clone, Debug, PartialEq)]
pub struct AgentLayout {
    /// The agent.
    pub handle: Handle,
    /// Its user-chosen name, or the handle (`#i.g`).
    pub name: String,
    /// Its states in the global `x`.
    pub x: Range<usize>,
    /// Its controls in the global `u`.
    pub u: Range<usize>,
    /// State names.
    pub states: &'static [&'static str],
    /// Control names.
    pub controls: &'static [&'static str],
    /// State units ([`crate::component::Side::state_units`]: one per state, or empty).
    pub state_units: &'static [&'static str],
    /// Control units (one per control, or empty).
    pub control_units: &'static [&'static str],
}

/// A run of steps with one layout (a new one starts at every structural event).
#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    /// First step of the segment.
    pub first_step: usize,
    /// Global state dimension.
    pub nx: usize,
    /// Global control dimension.
    pub nu: usize,
    /// The agents.
    pub agents: Vec<AgentLayout>,
    /// Every component of the layout (agents, constraints, couplings), in composition order:
    /// a component exists during the segments that list it.
    pub components: Vec<Handle>,
    /// Number of tracked parameters recorded in this segment: the first ones in
    /// [`Record::tracked`] order (a rule of [`ClosedLoop::track_params_by`] tracks the
    /// parameters of a component added by an event from its first segment on).
    pub tracked: usize,
}

struct Tracked {
    index: ParamIndex,
    label: String,
}

/// Everything a [`ClosedLoop`] recorded, step by step.
#[derive(Default)]
pub struct Record {
    t: Vec<f64>,
    /// Plant states and applied controls, one buffer per segment (a new layout starts new
    /// buffers instead of growing, and so copying, the whole history).
    x: Vec<Vec<f64>>,
    u: Vec<Vec<f64>>,
    /// Tracked parameters, one buffer per segment, rows of `param_widths` entries.
    params: Vec<Vec<f64>>,
    param_widths: Vec<usize>,
    f_norm: Vec<f64>,
    g_norm: Vec<f64>,
    gmres_iterations: Vec<u32>,
    status: Vec<StepStatus>,
    update_time: Vec<Duration>,
    allocations: Vec<u64>,
    update_allocations: Vec<u64>,
    events: Vec<u32>,
    segments: Vec<Segment>,
    tracked: Vec<Tracked>,
    /// Components that events removed, with their objects (their history stays evaluable).
    retired: Vec<Retired>,
}

impl fmt::Debug for Record {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Record")
            .field("steps", &self.t.len())
            .field("segments", &self.segments.len())
            .finish_non_exhaustive()
    }
}

impl Record {
    /// Number of recorded steps.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Nothing recorded.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Reserves room for `steps` more steps at the current dimensions.
    fn reserve(&mut self, steps: usize) {
        let (nx, nu) = self.segments.last().map_or((0, 0), |s| (s.nx, s.nu));
        self.t.reserve(steps);
        if let (Some(x), Some(u)) = (self.x.last_mut(), self.u.last_mut()) {
            x.reserve(steps * nx);
            u.reserve(steps * nu);
        }
        if let (Some(p), Some(w)) = (self.params.last_mut(), self.param_widths.last()) {
            p.reserve(steps * w);
        }
        self.f_norm.reserve(steps);
        self.g_norm.reserve(steps);
        self.gmres_iterations.reserve(steps);
        self.status.reserve(steps);
        self.update_time.reserve(steps);
        self.allocations.reserve(steps);
        self.update_allocations.reserve(steps);
        self.events.reserve(steps);
    }

    /// Time of every step (start of its control interval).
    pub fn time(&self) -> &[f64] {
        &self.t
    }
    /// `||F||` of every update (NaN if refused).
    pub fn f_norm(&self) -> &[f64] {
        &self.f_norm
    }
    /// `||G||` of every update (NaN if refused).
    pub fn g_norm(&self) -> &[f64] {
        &self.g_norm
    }
    /// GMRES iterations of every update.
    pub fn gmres_iterations(&self) -> &[u32] {
        &self.gmres_iterations
    }
    /// Outcome of every update.
    pub fn status(&self) -> &[StepStatus] {
        &self.status
    }
    /// Wall time of every [`Solver::update`] call.
    pub fn update_time(&self) -> &[Duration] {
        &self.update_time
    }
    /// Allocations of every step without its event phase (needs the counting allocator).
    pub fn allocations(&self) -> &[u64] {
        &self.allocations
    }
    /// Allocations inside every [`Solver::update`] call.
    pub fn update_allocations(&self) -> &[u64] {
        &self.update_allocations
    }
    /// Number of events handled in every step.
    pub fn events(&self) -> &[u32] {
        &self.events
    }
    /// The layouts, in time order.
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }
    /// Labels (`"agent.param"`) and lengths of the tracked parameters, in order (a label
    /// appears twice if a component of that name was removed and another added).
    pub fn tracked(&self) -> impl Iterator<Item = (&str, usize)> + '_ {
        self.tracked
            .iter()
            .map(|t| (t.label.as_str(), t.index.len()))
    }

    /// The segment of `step` (its index) and the step's row within it.
    fn offsets(&self, step: usize) -> Option<(usize, &Segment, usize)> {
        let i = self
            .segments
            .partition_point(|s| s.first_step <= step)
            .checked_sub(1)?;
        let s = &self.segments[i];
        Some((i, s, step - s.first_step))
    }

    /// The global plant state recorded at `step`.
    pub fn x_at(&self, step: usize) -> Option<&[f64]> {
        let (i, s, k) = self.offsets(step)?;
        self.x.get(i)?.get(k * s.nx..(k + 1) * s.nx)
    }

    /// The global control applied over `step`'s interval.
    pub fn u_at(&self, step: usize) -> Option<&[f64]> {
        let (i, s, k) = self.offsets(step)?;
        self.u.get(i)?.get(k * s.nu..(k + 1) * s.nu)
    }

    /// The tracked parameters at `step`, in [`Record::tracked`] order, flattened: the
    /// [`Segment::tracked`] first ones (those tracked by then); NaN for those of removed
    /// components.
    pub fn params_at(&self, step: usize) -> Option<&[f64]> {
        let (i, _, k) = self.offsets(step)?;
        let w = *self.param_widths.get(i)?;
        self.params.get(i)?.get(k * w..(k + 1) * w)
    }

    /// The components that events removed, in removal order, with their objects and last
    /// parameter values: the segments that list a handle are the steps it existed.
    pub fn retired(&self) -> &[Retired] {
        &self.retired
    }

    /// Names of every agent that appeared, in order of appearance.
    pub fn agent_names(&self) -> Vec<String> {
        let mut names: Vec<String> = Vec::new();
        for a in self.segments.iter().flat_map(|s| &s.agents) {
            if !names.contains(&a.name) {
                names.push(a.name.clone());
            }
        }
        names
    }

    fn series(&self, agent: &str, name: &str, control: bool) -> Option<Vec<f64>> {
        let mut found = false;
        let mut out = vec![f64::NAN; self.len()];
        for (k, s) in self.segments.iter().enumerate() {
            let end = self
                .segments
                .get(k + 1)
                .map_or(self.len(), |n| n.first_step)
                .min(self.len());
            let Some(a) = s.agents.iter().find(|a| a.name == agent) else {
                continue;
            };
            let (names, range, width, flat) = if control {
                (a.controls, &a.u, s.nu, self.u.get(k))
            } else {
                (a.states, &a.x, s.nx, self.x.get(k))
            };
            let (Some(i), Some(flat)) = (names.iter().position(|&n| n == name), flat) else {
                continue;
            };
            found = true;
            for step in s.first_step..end {
                let row = (step - s.first_step) * width;
                if let Some(v) = flat.get(row + range.start + i) {
                    out[step] = *v;
                }
            }
        }
        found.then_some(out)
    }

    /// An agent's state over time (aligned with [`Record::time`]; NaN where the agent did
    /// not exist). `None` if no recorded agent of that name has that state.
    pub fn state(&self, agent: &str, state: &str) -> Option<Vec<f64>> {
        self.series(agent, state, false)
    }

    /// An agent's applied control over time, as [`Record::state`].
    pub fn control(&self, agent: &str, control: &str) -> Option<Vec<f64>> {
        self.series(agent, control, true)
    }

    /// Entry `k` of a tracked parameter (label `"agent.param"`) over time; NaN while its
    /// component did not exist (before it was added, after it was removed). Components of
    /// the same name one after the other are one series.
    pub fn param(&self, label: &str, k: usize) -> Option<Vec<f64>> {
        let mut found = false;
        let mut out = vec![f64::NAN; self.len()];
        let mut off = 0;
        for (j, tr) in self.tracked.iter().enumerate() {
            if tr.label == label && k < tr.index.len() {
                found = true;
                for (i, s) in self.segments.iter().enumerate() {
                    let (Some(flat), Some(&w)) = (self.params.get(i), self.param_widths.get(i))
                    else {
                        continue;
                    };
                    if j >= s.tracked || w == 0 {
                        continue;
                    }
                    for (row, v) in flat.chunks_exact(w).enumerate() {
                        let at = &mut out[s.first_step + row];
                        if at.is_nan() {
                            *at = v[off + k];
                        }
                    }
                }
            }
            off += tr.index.len();
        }
        found.then_some(out)
    }

    /// The whole record as CSV: `t`, every agent's states and controls (`agent.name`),
    /// tracked parameters (`agent.param[k]`), `f_norm`, `g_norm`, `gmres_iterations`,
    /// `update_us`, `allocations`, `events`, `status`.
    pub fn to_csv(&self) -> String {
        let mut cols: Vec<(String, Vec<f64>)> = Vec::new();
        for agent in self.agent_names() {
            let mut seen: Vec<&str> = Vec::new();
            for a in self.segments.iter().flat_map(|s| &s.agents) {
                if a.name != agent {
                    continue;
                }
                for (names, control) in [(a.states, false), (a.controls, true)] {
                    for &n in names {
                        if !seen.contains(&n) {
                            seen.push(n);
                            let v = self.series(&agent, n, control).unwrap_or_default();
                            cols.push((format!("{agent}.{n}"), v));
                        }
                    }
                }
            }
        }
        let mut labels: Vec<&str> = Vec::new();
        for tr in &self.tracked {
            if labels.contains(&tr.label.as_str()) {
                continue;
            }
            labels.push(&tr.label);
            for k in 0..tr.index.len() {
                let v = self.param(&tr.label, k).unwrap_or_default();
                cols.push((format!("{}[{k}]", tr.label), v));
            }
        }
        let mut s = String::from("t");
        for (name, _) in &cols {
            let _ = write!(s, ",{name}");
        }
        s.push_str(",f_norm,g_norm,gmres_iterations,update_us,allocations,events,status\n");
        for k in 0..self.len() {
            let _ = write!(s, "{}", self.t[k]);
            for (_, v) in &cols {
                let _ = write!(s, ",{}", v[k]);
            }
            let status = match self.status[k] {
                StepStatus::Solved(st) => format!("{st:?}"),
                StepStatus::Refused(e) => format!("refused: {e}"),
            };
            let _ = writeln!(
                s,
                ",{},{},{},{:.3},{},{},\"{}\"",
                self.f_norm[k],
                self.g_norm[k],
                self.gmres_iterations[k],
                self.update_time[k].as_secs_f64() * 1e6,
                self.allocations[k],
                self.events[k],
                status
            );
        }
        s
    }
}

/// Statistics of a run ([`ClosedLoop::summary`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Summary {
    /// Steps recorded.
    pub steps: usize,
    /// Updates the solver ran.
    pub updates: usize,
    /// Updates refused (fallback applied).
    pub refused: usize,
    /// Updates in which the solver rolled back ([`Status::Recovered`]).
    pub recoveries: usize,
    /// Updates whose GMRES met its tolerance ([`Status::Converged`] or a happy
    /// [`Status::Breakdown`]).
    pub converged: usize,
    /// Updates whose GMRES stopped at `kmax` without meeting `rtol` ([`Status::MaxIterations`]).
    pub max_iterations: usize,
    /// Events applied.
    pub events_applied: usize,
    /// Events refused.
    pub events_failed: usize,
    /// Mean wall time of the updates the solver ran.
    pub update_mean: Duration,
    /// Median.
    pub update_p50: Duration,
    /// 99th percentile.
    pub update_p99: Duration,
    /// Maximum.
    pub update_max: Duration,
    /// Largest allocation count of one [`Solver::update`] call.
    pub max_update_allocations: u64,
    /// Steps with any allocation outside their event phase.
    pub steps_with_allocations: usize,
    /// Largest `||F||` of the updates the solver ran.
    pub max_f_norm: f64,
    /// `||F||` of the last update the solver ran.
    pub final_f_norm: f64,
}

impl fmt::Display for Summary {
    /// A few lines for people: updates by outcome, update times, allocations, `||F||`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let us = |d: Duration| d.as_secs_f64() * 1e6;
        writeln!(
            f,
            "{} steps, {} updates: {} converged, {} at kmax (MaxIterations), {} recovered, {} refused",
            self.steps,
            self.updates,
            self.converged,
            self.max_iterations,
            self.recoveries,
            self.refused
        )?;
        writeln!(
            f,
            "update time [µs]: mean {:.1}, p50 {:.1}, p99 {:.1}, max {:.1}",
            us(self.update_mean),
            us(self.update_p50),
            us(self.update_p99),
            us(self.update_max)
        )?;
        writeln!(
            f,
            "events: {} applied, {} refused; allocations: largest in one update {}, steps that allocated {}",
            self.events_applied,
            self.events_failed,
            self.max_update_allocations,
            self.steps_with_allocations
        )?;
        write!(
            f,
            "||F||: final {:.3e}, max {:.3e}",
            self.final_f_norm, self.max_f_norm
        )
    }
}

/// A plant bound to an agent.
struct Slot {
    agent: Handle,
    plant: Plant,
    x: Range<usize>,
    u: Range<usize>,
}

/// The closed loop (see the [module documentation](self)).
pub struct ClosedLoop {
    composition: Composition,
    solver: Solver,
    settings: Settings,
    fallback: Fallback,
    t0: f64,
    started: bool,
    plants: Vec<Slot>,
    staged: Vec<(String, Plant)>,
    timed: TimedEvents<LoopEvent>,
    receiver: Option<EventReceiver>,
    backlog: VecDeque<LoopEvent>,
    /// A layout change the solver has not adopted yet (waiting for a finite measurement).
    pending: Option<LayoutMap>,
    hook: Option<StepHook>,
    /// Rewards adapted by the loop (left to the default, or [`ClosedLoop::adapt_rewards`]).
    rewards: RewardAdapter,
    /// Applied to every component added by an event (in the event phase).
    track_rules: Vec<TrackRule>,
    /// Measured plant states, global layout.
    x_plant: Vec<f64>,
    /// What the solver receives (after the hook).
    x_meas: Vec<f64>,
    /// Applied control, global layout.
    u: Vec<f64>,
    record: Record,
    planned: usize,
    event_log: Vec<EventRecord>,
    adopt_log: Vec<AdoptRecord>,
    phase_log: Vec<PhaseRecord>,
}

impl fmt::Debug for ClosedLoop {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("ClosedLoop")
            .field("composition", &self.composition)
            .field("t", &self.time())
            .field("record", &self.record)
            .finish_non_exhaustive()
    }
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|e| e.is_finite())
}

impl ClosedLoop {
    /// A loop controlling `composition` with a solver of `settings`; the control interval is
    /// [`Settings::dt`], the start time 0, the fallback [`Fallback::KeepLast`]. Attach a plant
    /// to every agent ([`ClosedLoop::add_plant`]) before starting.
    ///
    /// Every auxiliary-variable block whose reward was left to the default (`auxiliary()`
    /// without `reward`) gets the adaptive reward ([`AdaptiveReward::rule`], its default as
    /// the floor); a written reward stays as written. [`ClosedLoop::fix_rewards`] keeps every
    /// reward fixed instead, [`ClosedLoop::adapt_rewards`] adapts the written ones too.
    pub fn new(mut composition: Composition, settings: Settings) -> Result<Self, LoopError> {
        let solver = Solver::for_ocp(&composition, settings).map_err(LoopError::Settings)?;
        let mut rewards = RewardAdapter::default();
        rewards.adapt(
            &mut composition,
            Blocks::Unwritten,
            AdaptiveReward::rule_for(&settings),
        )?;
        Ok(Self {
            composition,
            solver,
            settings,
            fallback: Fallback::default(),
            t0: 0.0,
            started: false,
            plants: Vec::new(),
            staged: Vec::new(),
            timed: TimedEvents::new(),
            receiver: None,
            backlog: VecDeque::new(),
            pending: None,
            hook: None,
            rewards,
            track_rules: Vec::new(),
            x_plant: Vec::new(),
            x_meas: Vec::new(),
            u: Vec::new(),
            record: Record::default(),
            planned: 0,
            event_log: Vec::new(),
            adopt_log: Vec::new(),
            phase_log: Vec::new(),
        })
    }

    /// Sets the start time `t_0` (before starting).
    pub fn set_start_time(&mut self, t0: f64) -> Result<(), LoopError> {
        if self.started {
            return Err(LoopError::AlreadyStarted);
        }
        if !t0.is_finite() {
            return Err(LoopError::InvalidTime(t0));
        }
        let dt = self.settings.dt;
        if ((t0 + dt) - t0 - dt).abs() > 1e-6 * dt {
            return Err(LoopError::TimeResolution(t0));
        }
        self.t0 = t0;
        Ok(())
    }

    /// Sets the control applied when an update is refused.
    pub fn set_fallback(&mut self, fallback: Fallback) {
        self.fallback = fallback;
    }

    /// Binds `plant` to `agent` (same state and control names).
    pub fn add_plant(&mut self, agent: Handle, plant: Plant) -> Result<(), LoopError> {
        let info = self.composition.info(agent)?;
        if info.kind != crate::Kind::Agent {
            return Err(LoopError::NotAnAgent(self.composition.who(agent)));
        }
        if self.plants.iter().any(|s| s.agent == agent) {
            return Err(LoopError::DuplicatePlant(self.composition.who(agent)));
        }
        check_plant(info, &plant, || self.composition.who(agent))?;
        self.plants.push(Slot {
            agent,
            plant,
            x: 0..0,
            u: 0..0,
        });
        Ok(())
    }

    /// Keeps `plant` for a later [`Event::AddAgent`] of an agent named `name` (e.g. one sent
    /// through the event queue, which cannot carry a plant).
    pub fn stage_plant(&mut self, name: impl Into<String>, plant: Plant) {
        self.staged.push((name.into(), plant));
    }

    /// Schedules `event` at time `t` (handled by the first step with time `>= t`, up to the
    /// rounding of `t_0 + k dt`).
    pub fn schedule(&mut self, t: f64, event: impl Into<LoopEvent>) -> Result<(), LoopError> {
        self.timed
            .push(t, event.into())
            .map_err(|_| LoopError::InvalidTime(t))
    }

    /// Polls `receiver` at every step for events from other threads.
    pub fn set_receiver(&mut self, receiver: EventReceiver) {
        self.receiver = Some(receiver);
    }

    /// Runs `hook` at every step after the events, before the update. It must not allocate if
    /// the loop is to stay allocation-free.
    pub fn set_hook(&mut self, hook: impl FnMut(&mut StepContext<'_>) + 'static) {
        self.hook = Some(Box::new(hook));
    }

    /// Adapts the reward of every auxiliary-variable inequality block of the composition's
    /// components at the time of the call ([`AdaptiveReward::rule`]): the block's current
    /// reward becomes the floor, the reward starts [`AdaptiveReward::START_RATIO`] times
    /// higher (set now, so that the initialisation solves at it) and falls while the
    /// continuation tracks. The loop sets each reward before every update (after the events,
    /// before the hook) and computes the next one from the update's `||F||`,
    /// allocation-free. Of the components added later by events, only the rewards left to
    /// the default are adapted (from their addition on).
    ///
    /// **The user's value wins**: once the user sets an adapted reward while the loop runs
    /// (an [`Event::SetParam`], scheduled or through the receiver, or the hook's
    /// [`StepContext::set_param`]), that block is no longer adapted and keeps the user's
    /// value from the update of that step on (an event) or from the next step (the hook,
    /// whose value already applies to its own step); the other blocks keep adapting.
    ///
    /// Returns the number of blocks adapted; before starting.
    pub fn adapt_rewards(&mut self) -> Result<usize, LoopError> {
        self.adapt_rewards_by(AdaptiveReward::rule_for(&self.settings))
    }

    /// [`ClosedLoop::adapt_rewards`] with the rule `rule(reward)` for a block whose current
    /// reward is `reward` (a rule that fails [`AdaptiveReward::validate`] leaves that block's
    /// reward fixed). A block the loop adapts by default takes this rule, with its default
    /// as the floor.
    pub fn adapt_rewards_by(
        &mut self,
        rule: impl Fn(f64) -> AdaptiveReward,
    ) -> Result<usize, LoopError> {
        if self.started {
            return Err(LoopError::AlreadyStarted);
        }
        Ok(self
            .rewards
            .adapt(&mut self.composition, Blocks::All, rule)?)
    }

    /// Keeps every auxiliary-variable reward fixed: ends the adaptation of the blocks whose
    /// reward was left to the default (they run at the default, `1e-3`) and of those
    /// [`ClosedLoop::adapt_rewards`] adapted (back to their written value). Returns how many
    /// were adapted; before starting.
    pub fn fix_rewards(&mut self) -> Result<usize, LoopError> {
        if self.started {
            return Err(LoopError::AlreadyStarted);
        }
        Ok(self.rewards.fix(&mut self.composition))
    }

    /// The adapted reward (its place in `rewards`) a parameter event sets, if any (event
    /// phase: resolving the name may allocate).
    fn adapted_reward_set_by(&self, e: &LoopEvent) -> Option<ParamIndex> {
        let LoopEvent::Ocp(Event::SetParam { target, name, .. }) = e else {
            return None;
        };
        if self.rewards.is_empty() {
            return None;
        }
        let h = self.composition.resolve(target).ok()?;
        let index = self.composition.param_index(h, name).ok()?;
        self.rewards.adapts(index).then_some(index)
    }

    /// Records a parameter of a component (e.g. an agent's target `x_des`) at every step,
    /// labelled `"agent.param"` in the [`Record`] (before starting). Tracking the same
    /// parameter again does nothing.
    pub fn track_param(
        &mut self,
        component: impl Into<ComponentRef>,
        name: &str,
    ) -> Result<(), LoopError> {
        if self.started {
            return Err(LoopError::AlreadyStarted);
        }
        let h = self.composition.resolve(&component.into())?;
        let index = self.composition.param_index(h, name)?;
        self.track_index(index);
        Ok(())
    }

    /// Tracks the parameters `rule` names, of every component now (as
    /// [`ClosedLoop::track_param`]) and of every component an event adds later, from the
    /// step it is added (before starting). Unknown names are skipped. Returns how many
    /// parameters it tracked now.
    ///
    /// The rule runs in the event phase (it may allocate), never in a control update.
    pub fn track_params_by(
        &mut self,
        rule: impl FnMut(&Composition, Handle) -> Vec<&'static str> + 'static,
    ) -> Result<usize, LoopError> {
        if self.started {
            return Err(LoopError::AlreadyStarted);
        }
        let mut rule: TrackRule = Box::new(rule);
        let before = self.record.tracked.len();
        let handles = self.composition.handles().to_vec();
        self.apply_rule(&mut rule, &handles);
        self.track_rules.push(rule);
        Ok(self.record.tracked.len() - before)
    }

    /// Tracks the parameters `rule` names of each of `handles`.
    fn apply_rule(&mut self, rule: &mut TrackRule, handles: &[Handle]) {
        for &h in handles {
            for name in rule(&self.composition, h) {
                if let Ok(index) = self.composition.param_index(h, name) {
                    self.track_index(index);
                }
            }
        }
    }

    /// Tracks a resolved parameter, once.
    fn track_index(&mut self, index: ParamIndex) {
        if self.record.tracked.iter().any(|t| t.index == index) {
            return;
        }
        let label = format!("{}.{}", self.label(index.handle()), index.name());
        self.record.tracked.push(Tracked { index, label });
    }

    /// Resolves a parameter for [`StepContext::set_param`].
    pub fn param_index(
        &self,
        component: impl Into<ComponentRef>,
        name: &str,
    ) -> Result<ParamIndex, LoopError> {
        let h = self.composition.resolve(&component.into())?;
        Ok(self.composition.param_index(h, name)?)
    }

    fn label(&self, h: Handle) -> String {
        match self.composition.name(h) {
            Ok(Some(n)) => n.to_owned(),
            _ => h.to_string(),
        }
    }

    /// Reserves the record for `steps` more steps (done by [`ClosedLoop::run`]).
    pub fn reserve(&mut self, steps: usize) {
        self.planned = self.record.len() + steps;
        self.record.reserve(steps);
    }

    /// Measures the plants and initialises the solver at `t_0` (done by the first step if
    /// not called). Errors: an agent without a plant, an initialisation failure.
    pub fn start(&mut self) -> Result<InitInfo, LoopError> {
        self.start_with(InitialGuess::Ocp)
    }

    /// [`ClosedLoop::start`] with the solver initialised from `guess`
    /// ([`Solver::initialize_with`]).
    pub fn start_with(&mut self, guess: InitialGuess<'_>) -> Result<InitInfo, LoopError> {
        if self.started {
            return Err(LoopError::AlreadyStarted);
        }
        if let Some(h) = self
            .composition
            .agents()
            .find(|h| !self.plants.iter().any(|s| s.agent == *h))
        {
            return Err(LoopError::MissingPlant(self.composition.who(h)));
        }
        self.relayout(self.record.len());
        // A reservation made before the dimensions were known.
        self.record
            .reserve(self.planned.saturating_sub(self.record.len()));
        self.measure();
        self.x_meas.copy_from_slice(&self.x_plant);
        let info = self
            .solver
            .initialize_with(&mut self.composition, self.t0, &self.x_meas, guess)
            .map_err(LoopError::Init)?;
        self.u.copy_from_slice(self.solver.control());
        self.started = true;
        Ok(info)
    }

    /// Runs `duration / dt` steps (rounded up) after reserving the record for them; starts the
    /// loop first if needed. Returns the summary of the whole record.
    pub fn run(&mut self, duration: f64) -> Result<Summary, LoopError> {
        if !(duration.is_finite() && duration >= 0.0) {
            return Err(LoopError::InvalidTime(duration));
        }
        let steps = (duration / self.settings.dt - 1e-9).ceil().max(0.0) as usize;
        if !self.started {
            self.start()?;
        }
        self.reserve(steps);
        for _ in 0..steps {
            self.step();
        }
        Ok(self.summary())
    }

    /// Time of the next step.
    pub fn time(&self) -> f64 {
        self.t0 + self.record.len() as f64 * self.settings.dt
    }

    /// One control interval (see the [module documentation](self)). Never panics; starts the
    /// loop if needed (a failed start leaves the solver uninitialised: the step applies the
    /// fallback and the next step tries again).
    pub fn step(&mut self) -> StepReport {
        if !self.started && self.start().is_err() {
            // Plants and layout are set even if the initialisation failed.
            self.started = self.x_plant.len() == self.composition.dims().nx;
        }
        let step = self.record.len();
        let t = self.time();
        let a_start = allocations();

        self.measure();
        let mut n_events = 0;
        // The event phase (collecting included: a first queued event allocates) is excluded
        // from the step's allocation count.
        let a0 = allocations();
        self.collect_events(t);
        let phased = !self.backlog.is_empty() || self.pending.is_some();
        if phased {
            let start = Instant::now();
            let (restarted, fallback);
            (n_events, restarted, fallback) = self.handle_events(t, step, start);
            self.phase_log.push(PhaseRecord {
                t,
                step,
                events: n_events,
                elapsed: start.elapsed(),
                allocations: 0,
                restarted,
                fallback,
            });
        }
        let a_events = allocations() - a0;
        if phased && let Some(p) = self.phase_log.last_mut() {
            p.allocations = a_events;
        }

        self.x_meas.copy_from_slice(&self.x_plant);
        self.rewards.write(&mut self.composition);
        if let Some(hook) = &mut self.hook {
            hook(&mut StepContext {
                t,
                step,
                x: &mut self.x_meas,
                composition: &mut self.composition,
            });
        }

        if self.pending.is_none()
            && (!self.solver.is_initialized() || self.solver.dims() != self.composition.dims())
        {
            // Only after a failed start or a failed re-initialisation (rare; may allocate).
            self.resync(t);
        }
        let a0 = allocations();
        let start = Instant::now();
        let result = self.solver.update(&mut self.composition, t, &self.x_meas);
        let elapsed = start.elapsed();
        let a_update = allocations() - a0;
        let (status, f_norm, g_norm, iterations) = match result {
            Ok(info) => {
                self.u.copy_from_slice(self.solver.control());
                (
                    StepStatus::Solved(info.status),
                    info.f_norm,
                    info.g_norm,
                    info.gmres_iterations,
                )
            }
            Err(e) => {
                if self.fallback == Fallback::Zero {
                    self.u.fill(0.0);
                }
                (StepStatus::Refused(e), f64::NAN, f64::NAN, 0)
            }
        };

        self.rewards.advance(f_norm);

        let r = &mut self.record;
        r.t.push(t);
        if let (Some(x), Some(u)) = (r.x.last_mut(), r.u.last_mut()) {
            x.extend_from_slice(&self.x_plant);
            u.extend_from_slice(&self.u);
        }
        if let Some(params) = r.params.last_mut() {
            for tr in &r.tracked {
                match self.composition.param_at(tr.index) {
                    Ok(v) => params.extend_from_slice(v),
                    Err(_) => params.extend(core::iter::repeat_n(f64::NAN, tr.index.len())),
                }
            }
        }
        r.f_norm.push(f_norm);
        r.g_norm.push(g_norm);
        r.gmres_iterations
            .push(u32::try_from(iterations).unwrap_or(u32::MAX));
        r.status.push(status);
        r.update_time.push(elapsed);
        r.update_allocations.push(a_update);
        r.events.push(u32::try_from(n_events).unwrap_or(u32::MAX));

        let dt = self.settings.dt;
        for s in &mut self.plants {
            // Lengths match by construction; a refused step leaves the plant as it was.
            let _ = s.plant.step(t, &self.u[s.u.clone()], dt);
        }
        let total = allocations() - a_start - a_events;
        r.allocations.push(total);
        StepReport {
            t,
            status,
            f_norm,
            events: n_events,
        }
    }

    /// Plant states into the global `x`.
    fn measure(&mut self) {
        for s in &self.plants {
            if let Some(dst) = self.x_plant.get_mut(s.x.clone()) {
                dst.copy_from_slice(s.plant.state());
            }
        }
    }

    /// Moves due timed and queued events into the backlog (no allocation when there are none).
    fn collect_events(&mut self, t: f64) {
        // Step times are t0 + k dt: a tolerance keeps an event at exactly k dt from slipping to
        // the next step through rounding.
        let due = t + 1e-6 * self.settings.dt;
        while let Some(e) = self.timed.pop_due(due) {
            self.backlog.push_back(e);
        }
        if let Some(rx) = &self.receiver {
            while let Some(e) = rx.try_next() {
                self.backlog.push_back(LoopEvent::Ocp(e));
            }
        }
    }

    /// The event phase of a step: applies the backlog, then adopts the layout in the solver
    /// if the measurement is finite (else at the first step with one); returns the number of
    /// events handled, whether parameter events restarted the solver and the fallback's
    /// reason if [`EventRestart::Fallback`] restarted it.
    // Out of line: the event phase is one function for profilers (callgrind's
    // `--toggle-collect`); it runs only in steps with events.
    #[inline(never)]
    fn handle_events(
        &mut self,
        t: f64,
        step: usize,
        start: Instant,
    ) -> (usize, bool, Option<EventFallback>) {
        let mut map: Option<LayoutMap> = None;
        let mut n = 0;
        let mut params_changed = false;
        if !self.backlog.is_empty() {
            if self.pending.is_none()
                && self.solver.is_initialized()
                && self.solver.dims() == self.composition.dims()
            {
                // Fails on a non-finite measurement: then G_kept is zero.
                let _ = self
                    .solver
                    .prepare_events(&mut self.composition, t, &self.x_plant);
            }
            while let Some(e) = self.backlog.pop_front() {
                let what = format!("{e:?}");
                let param = matches!(e, LoopEvent::Ocp(Event::SetParam { .. }));
                let reward = self.adapted_reward_set_by(&e);
                let result = self.apply_one(e, &mut map);
                params_changed |= param && result.is_ok();
                if let (Some(index), Ok(())) = (reward, &result) {
                    self.rewards.hold(index);
                }
                self.event_log.push(EventRecord {
                    t,
                    step,
                    what,
                    result,
                });
                n += 1;
            }
        }
        let structural = map.is_some();
        if let Some(map) = map {
            // Rewards left to the default in the components just added start adapting now,
            // before the solver adopts their rows.
            let rule = AdaptiveReward::rule_for(&self.settings);
            let _ = self.rewards.adapt_added(&mut self.composition, rule);
            // Carry the applied control (for the KeepLast fallback); new agents start at 0.
            let old_u = std::mem::take(&mut self.u);
            self.u = map.w[..map.new.nu]
                .iter()
                .map(|k| k.and_then(|k| old_u.get(k).copied()).unwrap_or(0.0))
                .collect();
            self.relayout(step);
            self.measure();
            self.record.reserve(self.planned.saturating_sub(step));
            self.pending = Some(match self.pending.take() {
                None => map,
                Some(prev) => prev.then(&map),
            });
        }
        let mut fallback = None;
        if self.pending.is_some() && finite(&self.x_plant) {
            self.adopt_pending(t, step, start);
            fallback = self
                .adopt_log
                .last()
                .and_then(|a| a.result.as_ref().ok())
                .and_then(|info| info.fallback);
        }
        let restart = self.settings.event_restart;
        let mut restarted = false;
        if params_changed
            && !structural
            && self.pending.is_none()
            && restart != EventRestart::Never
            && self.solver.is_initialized()
            && self.solver.dims() == self.composition.dims()
            && finite(&self.x_plant)
        {
            let cold = match restart {
                // The held solution's residual under the new parameters (one sweep).
                EventRestart::Fallback { max_residual } => {
                    fallback = self
                        .solver
                        .prepare_events(&mut self.composition, t, &self.x_plant)
                        .ok()
                        .filter(|pre| pre.f_norm.is_nan() || pre.f_norm > max_residual)
                        .map(|pre| EventFallback {
                            f_norm: pre.f_norm,
                            max_residual,
                        });
                    fallback.is_some()
                }
                _ => true,
            };
            if cold {
                let keep = restart == EventRestart::KeepHorizon;
                restarted = self
                    .solver
                    .restart(&mut self.composition, t, &self.x_plant, keep)
                    .is_ok();
            }
        }
        (n, restarted, fallback)
    }

    /// [`Solver::adopt_layout`] of the pending map (or a rebuilt, cold-initialised solver).
    fn adopt_pending(&mut self, t: f64, step: usize, start: Instant) {
        let Some(map) = self.pending.take() else {
            return;
        };
        let (result, rebuilt) = if self.solver.is_initialized() {
            match self
                .solver
                .adopt_layout(&mut self.composition, &map, t, &self.x_plant)
            {
                Ok(info) => (Ok(info), None),
                Err(e) => (Err(e), Some(self.rebuild(t))),
            }
        } else {
            (Err(AdoptError::NotInitialized), Some(self.rebuild(t)))
        };
        if self.solver.is_initialized() {
            // The new agents' first control: the adopted u_0.
            for (k, o) in map.w[..map.new.nu].iter().enumerate() {
                if o.is_none() {
                    self.u[k] = self.solver.control()[k];
                }
            }
        }
        self.adopt_log.push(AdoptRecord {
            t,
            step,
            result,
            rebuilt,
            elapsed: start.elapsed(),
        });
    }

    fn apply_one(&mut self, e: LoopEvent, map: &mut Option<LayoutMap>) -> Result<(), LoopError> {
        match e {
            LoopEvent::AddAgent {
                component,
                options,
                plant,
            } => self
                .add_agent(component, options, plant, map)
                .map_err(|(e, _)| e),
            LoopEvent::Ocp(Event::AddAgent { component, options }) => {
                let k = self
                    .staged
                    .iter()
                    .position(|(n, _)| Some(n) == options.name.as_ref())
                    .ok_or_else(|| LoopError::NoPlantFor(options.name.clone()))?;
                let (name, plant) = self.staged.swap_remove(k);
                // A refused add keeps the staged plant for a corrected retry.
                self.add_agent(component, options, plant, map)
                    .map_err(|(e, plant)| {
                        self.staged.push((name, plant));
                        e
                    })
            }
            LoopEvent::Ocp(e) => {
                let (applied, retired) = self.composition.apply_retiring(e)?;
                self.record.retired.extend(retired);
                self.absorb(applied, map);
                Ok(())
            }
            LoopEvent::SetPlantParam {
                agent,
                name,
                values,
            } => {
                let h = self.composition.resolve(&agent)?;
                let Some(slot) = self.plants.iter_mut().find(|s| s.agent == h) else {
                    return Err(LoopError::MissingPlant(self.composition.who(h)));
                };
                Ok(slot.plant.set_param(&name, &values)?)
            }
        }
    }

    /// Adds the agent and binds its plant; on refusal the plant is handed back.
    // Event path only: the size of the error is irrelevant.
    #[allow(clippy::result_large_err)]
    fn add_agent(
        &mut self,
        component: Box<dyn Component>,
        options: AddOptions,
        plant: Plant,
        map: &mut Option<LayoutMap>,
    ) -> Result<(), (LoopError, Plant)> {
        if let Err(e) = check_component_plant(component.as_ref(), options.name.as_deref(), &plant) {
            return Err((e, plant));
        }
        let applied = match self
            .composition
            .apply(Event::AddAgent { component, options })
        {
            Ok(a) => a,
            Err(e) => return Err((e.into(), plant)),
        };
        if let Some(agent) = applied.added {
            self.plants.push(Slot {
                agent,
                plant,
                x: 0..0,
                u: 0..0,
            });
        }
        self.absorb(applied, map);
        Ok(())
    }

    fn absorb(&mut self, applied: crate::event::Applied, map: &mut Option<LayoutMap>) {
        if let Some(m) = applied.layout_map {
            *map = Some(match map.take() {
                None => m,
                Some(prev) => prev.then(&m),
            });
        }
        self.plants.retain(|s| !applied.removed.contains(&s.agent));
    }

    /// Plant ranges and buffers for the current layout, and a new record segment from `step`.
    fn relayout(&mut self, step: usize) {
        let d = self.composition.dims();
        let mut agents = Vec::with_capacity(self.plants.len());
        for s in &mut self.plants {
            if let Ok(l) = self.composition.layout(s.agent) {
                s.x = l.x;
                s.u = l.u;
            }
        }
        for h in self.composition.agents() {
            let (Ok(l), Ok(info)) = (self.composition.layout(h), self.composition.info(h)) else {
                continue;
            };
            agents.push(AgentLayout {
                handle: h,
                name: self.label(h),
                x: l.x,
                u: l.u,
                states: info.sides[0].states,
                controls: info.sides[0].controls,
                state_units: info.sides[0].state_units,
                control_units: info.sides[0].control_units,
            });
        }
        self.x_plant.resize(d.nx, 0.0);
        self.x_meas.resize(d.nx, 0.0);
        self.u.resize(d.nu, 0.0);
        // A segment replaced within the same step (several structural phases) is dropped.
        if self
            .record
            .segments
            .last()
            .is_some_and(|s| s.first_step == step)
        {
            let r = &mut self.record;
            r.segments.pop();
            r.x.pop();
            r.u.pop();
            r.params.pop();
            r.param_widths.pop();
        }
        // The tracking rules on the components added since the last segment.
        let components = self.composition.handles().to_vec();
        let added: Vec<Handle> = match self.record.segments.last() {
            Some(last) => {
                // Sorted for the look-ups: a linear search per component is quadratic.
                let mut before = last.components.clone();
                before.sort_unstable();
                components
                    .iter()
                    .copied()
                    .filter(|h| before.binary_search(h).is_err())
                    .collect()
            }
            None => Vec::new(),
        };
        if !added.is_empty() {
            let mut rules = std::mem::take(&mut self.track_rules);
            for rule in &mut rules {
                self.apply_rule(rule, &added);
            }
            self.track_rules = rules;
        }
        let r = &mut self.record;
        r.segments.push(Segment {
            first_step: step,
            nx: d.nx,
            nu: d.nu,
            agents,
            components,
            tracked: r.tracked.len(),
        });
        r.x.push(Vec::new());
        r.u.push(Vec::new());
        r.params.push(Vec::new());
        r.param_widths
            .push(r.tracked.iter().map(|t| t.index.len()).sum());
    }

    /// A fresh solver for the current layout, cold-initialised at `t` if the measurement
    /// allows; returns whether it is initialised.
    fn rebuild(&mut self, t: f64) -> bool {
        if let Ok(s) = Solver::for_ocp(&self.composition, self.settings) {
            self.solver = s;
        }
        self.solver
            .initialize(&mut self.composition, t, &self.x_plant)
            .is_ok()
    }

    /// Brings the solver back in line with the composition (after a failed start or
    /// adoption) from the current measurement.
    fn resync(&mut self, t: f64) {
        if self.solver.dims() != self.composition.dims()
            && let Ok(s) = Solver::for_ocp(&self.composition, self.settings)
        {
            self.solver = s;
        }
        if finite(&self.x_meas) {
            let _ = self
                .solver
                .initialize(&mut self.composition, t, &self.x_meas);
        }
    }

    // ---- accessors ----------------------------------------------------------------------

    /// The composition.
    pub fn composition(&self) -> &Composition {
        &self.composition
    }

    /// The solver.
    pub fn solver(&self) -> &Solver {
        &self.solver
    }

    /// The state the solver received in the last step (the plant state after the hook).
    pub fn measured(&self) -> &[f64] {
        &self.x_meas
    }

    /// The composition and the solver, taking the loop apart (benchmarks replay updates on
    /// them).
    pub fn into_parts(self) -> (Composition, Solver) {
        (self.composition, self.solver)
    }

    /// The plant of an agent.
    pub fn plant(&self, agent: Handle) -> Option<&Plant> {
        self.plants
            .iter()
            .find(|s| s.agent == agent)
            .map(|s| &s.plant)
    }

    /// The plant of an agent, mutable (e.g. to disturb its state between steps).
    pub fn plant_mut(&mut self, agent: Handle) -> Option<&mut Plant> {
        self.plants
            .iter_mut()
            .find(|s| s.agent == agent)
            .map(|s| &mut s.plant)
    }

    /// The record.
    pub fn record(&self) -> &Record {
        &self.record
    }

    /// Every handled event with its outcome.
    pub fn event_log(&self) -> &[EventRecord] {
        &self.event_log
    }

    /// Every layout adoption of the solver.
    pub fn adopt_log(&self) -> &[AdoptRecord] {
        &self.adopt_log
    }

    /// Every step's event phase (steps with events or a pending adoption).
    pub fn phase_log(&self) -> &[PhaseRecord] {
        &self.phase_log
    }

    /// One line per event phase in which [`EventRestart::Fallback`] restarted the solver
    /// cold: the time, the kinds of the phase's events, the warm `||F||` and the threshold
    /// (allocates; for reports, e.g. the diagnosis of `denmpc run`).
    pub fn fallback_lines(&self) -> Vec<String> {
        self.phase_log
            .iter()
            .filter_map(|p| {
                let fb = p.fallback?;
                let events: Vec<&str> = self
                    .event_log
                    .iter()
                    .filter(|e| e.step == p.step)
                    // The event's kind (its debug text up to the first field).
                    .map(|e| {
                        e.what
                            .split(|c: char| !(c.is_alphanumeric() || c == '_'))
                            .next()
                            .unwrap_or_default()
                    })
                    .collect();
                Some(format!(
                    "t = {:.3} s (step {}), {}: {fb}",
                    p.t,
                    p.step,
                    if events.is_empty() {
                        "pending adoption".to_string()
                    } else {
                        events.join("; ")
                    }
                ))
            })
            .collect()
    }

    /// Statistics of the record (allocates: sorts the update times).
    pub fn summary(&self) -> Summary {
        let r = &self.record;
        let mut times = Vec::new();
        let (mut refused, mut recoveries, mut converged, mut max_iterations) = (0, 0, 0, 0);
        let (mut max_f, mut final_f) = (0.0f64, f64::NAN);
        for (k, st) in r.status.iter().enumerate() {
            match st {
                StepStatus::Solved(s) => {
                    times.push(r.update_time[k]);
                    match s {
                        Status::Recovered { .. } => recoveries += 1,
                        Status::Converged | Status::Breakdown => converged += 1,
                        Status::MaxIterations => max_iterations += 1,
                    }
                    max_f = max_f.max(r.f_norm[k]);
                    final_f = r.f_norm[k];
                }
                StepStatus::Refused(_) => refused += 1,
            }
        }
        times.sort_unstable();
        let pick = |q: f64| -> Duration {
            if times.is_empty() {
                return Duration::ZERO;
            }
            let k = ((times.len() - 1) as f64 * q).round() as usize;
            times[k]
        };
        let total: Duration = times.iter().sum();
        let failed = self.event_log.iter().filter(|e| e.result.is_err()).count();
        Summary {
            steps: r.len(),
            updates: times.len(),
            refused,
            recoveries,
            converged,
            max_iterations,
            events_applied: self.event_log.len() - failed,
            events_failed: failed,
            update_mean: if times.is_empty() {
                Duration::ZERO
            } else {
                total / times.len() as u32
            },
            update_p50: pick(0.5),
            update_p99: pick(0.99),
            update_max: times.last().copied().unwrap_or_default(),
            max_update_allocations: r.update_allocations.iter().copied().max().unwrap_or(0),
            steps_with_allocations: r.allocations.iter().filter(|&&a| a > 0).count(),
            max_f_norm: max_f,
            final_f_norm: final_f,
        }
    }
}

/// A plant fits an agent when both name the same states and controls in the same order.
fn check_plant(
    info: &crate::ComponentInfo,
    plant: &Plant,
    who: impl FnOnce() -> Who,
) -> Result<(), LoopError> {
    let (a, p) = (&info.sides[0], &plant.info().sides[0]);
    let reason = if a.states != p.states {
        "state names differ"
    } else if a.controls != p.controls {
        "control names differ"
    } else if !finite(plant.state()) {
        "the plant state is not finite"
    } else {
        return Ok(());
    };
    Err(LoopError::PlantMismatch {
        agent: who(),
        reason,
    })
}

fn check_component_plant(
    component: &dyn Component,
    name: Option<&str>,
    plant: &Plant,
) -> Result<(), LoopError> {
    let info = component.info();
    let who = || Who::of_type(info.name, name);
    if info.kind != crate::Kind::Agent || info.sides.is_empty() {
        return Err(LoopError::PlantMismatch {
            agent: who(),
            reason: "the component is not an agent",
        });
    }
    check_plant(info, plant, who)
}
