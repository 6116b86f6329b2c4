//! The control loop: a [`RobotProblem`] solved against the measurements that the I/O threads
//! hand over in [`Shared`], commands and status handed back the same way. It never touches
//! the network.
//!
//! Per control update [`Controller::tick`]:
//!
//! 1. **events**: if the request queue ([`crate::command::requests`]) holds any, the event
//!    phase (the only part that may allocate): [`Solver::prepare_events`] in the old layout,
//!    every queued request applied in order (a join applies its [`Joinable`]'s events; each
//!    event may be refused alone, and is reported), the robots re-bound to the new layout,
//!    the layout map kept for the solver;
//! 2. **measure**: every active robot's latest measurement from its seqlock into the global
//!    `x`; its age (since arrival) flags it *stale* past [`ControllerConfig::stale_after`],
//!    *timed out* past [`ControllerConfig::timeout`], *missing* if none ever came;
//! 3. **targets**: a new target pose of a robot becomes its target parameter (by the mapping's
//!    [`Measure::target`]) through [`Composition::set_param_at`], allocation-free; a robot
//!    without any target holds its first measured pose ([`Measure::hold`]);
//! 4. **update**: if an active robot is missing, nothing is solved and every active robot gets
//!    the zero command (waiting). Otherwise a pending layout is adopted
//!    ([`Solver::adopt_layout`], warm start), the solver is initialised if it is not (or
//!    re-initialised when a timed-out robot's data returns: its state jumped), and
//!    [`Solver::update`] runs at the controller time `t` (monotonic seconds since start);
//! 5. **commands**: `u_0` per robot into its twist fields; the **safe command**, a zero
//!    twist (stop; "hover in place" for the hover models' velocity references), for a
//!    timed-out robot and for everyone after a refused update; then the status, and the
//!    publisher thread is woken.
//!
//! A stale robot is still controlled from its last measurement (and flagged in the status);
//! the others are controlled normally while one is timed out, its last state held in `x`.
//!
//! Every agent of the composition must be a robot (its state comes from measurements): an
//! event that adds an agent no robot is named after, or one its robot cannot control (a state
//! its mapping does not give, a control or target parameter it lacks), is refused.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, mpsc};
use std::time::{Duration, Instant};

use denmpc::Ocp;
use denmpc::component::{ComponentInfo, Kind};
use denmpc::compose::{Composition, Handle, LayoutMap, ParamIndex};
use denmpc::event::Event;
use denmpc::inequality::AdaptiveReward;
use denmpc::inequality::adapter::{Blocks, RewardAdapter};
use denmpc::solver::{Settings, Solver, Status as SolverStatus};

use crate::command::{Request, RequestReceiver};
use crate::measure::{MAX_VALUES, Measure, TargetPose};
use crate::robot::{Joinable, ProblemError, RobotProblem, Roster, TWIST_FIELDS, Target, TwistMap};
use crate::shared::{CommandMode, Outcome, Shared, Status};

/// Timeouts of the measurements.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerConfig {
    /// Age (s) past which a measurement is flagged stale (still used).
    pub stale_after: f64,
    /// Age (s) past which the robot gets the safe command (zero twist).
    pub timeout: f64,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            stale_after: 0.1,
            timeout: 0.5,
        }
    }
}

/// What one [`Controller::tick`] did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tick {
    /// Requests handled (applied or refused) in its event phase.
    pub events: usize,
    /// A pending layout was adopted (may allocate, like the event phase).
    pub adopted: bool,
    /// Outcome of the update.
    pub outcome: Outcome,
}

/// A robot as the loop keeps it: its mapping's copy for targets, value names, command and
/// target specification.
struct RobotSpec {
    name: String,
    measure: Box<dyn Measure>,
    names: Vec<String>,
    command: TwistMap,
    target: Option<Target>,
}

/// Where a robot's target goes.
#[derive(Clone, Debug)]
struct TargetBinding {
    index: ParamIndex,
    /// Per parameter entry the mapping's value index.
    entries: Vec<usize>,
    /// The entries to write (preallocated).
    values: Vec<f64>,
}

/// An active robot's place in the composition.
#[derive(Clone, Debug)]
struct Bound {
    handle: Handle,
    /// `(index in the global x, index in the measured values)` per agent state.
    x: Vec<(usize, usize)>,
    /// Per twist field the index in the global `u`.
    u: [Option<usize>; 6],
    target: Option<TargetBinding>,
}

/// The control loop of one [`RobotProblem`].
pub struct Controller {
    roster: Arc<Roster>,
    robots: Vec<RobotSpec>,
    joinable: Vec<Joinable>,
    shared: Arc<Shared>,
    config: ControllerConfig,
    settings: Settings,
    composition: Composition,
    solver: Solver,
    /// The auxiliary rewards left to the default, adapted like the closed loop's
    /// (`denmpc::closed_loop::ClosedLoop::new`).
    rewards: RewardAdapter,
    requests: RequestReceiver,
    log: Option<mpsc::Sender<String>>,
    bound: Vec<Option<Bound>>,
    /// Per robot its latest measured values.
    last: Vec<[f64; MAX_VALUES]>,
    x: Vec<f64>,
    pending: Option<LayoutMap>,
    timed_out: u64,
    target_version: Vec<u64>,
    target_set: u64,
    status: Status,
}

impl core::fmt::Debug for Controller {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Controller")
            .field("robots", &self.roster.robots)
            .field("status", &self.status)
            .finish_non_exhaustive()
    }
}

fn bit(k: usize) -> u64 {
    1u64 << k
}

fn describe(e: &Event) -> String {
    let name = |o: &denmpc::AddOptions| o.name.clone().unwrap_or_else(|| "(unnamed)".into());
    match e {
        Event::AddAgent { component, options } => {
            format!("add agent {} ({})", name(options), component.info().name)
        }
        Event::AddConstraint { options, .. } => format!("add constraint {}", name(options)),
        Event::AddCoupling { options, .. } => format!("add coupling {}", name(options)),
        Event::Remove { target } => format!("remove {target:?}"),
        Event::SetParam {
            target,
            name,
            values,
        } => format!("set {target:?} {name} {values:?}"),
    }
}

/// What of an agent model a robot binds, from the model alone (checked before an agent
/// joins, so that a join that could not be controlled is refused).
struct Fit<'a> {
    /// `(state index in the agent, value index in the mapping)` per state.
    x: Vec<(usize, usize)>,
    /// Per twist field the control's name.
    controls: [Option<&'a str>; 6],
    /// The target parameter and, per entry, the mapping's value index.
    target: Option<(&'a str, Vec<usize>)>,
}

/// Whether robot `r` can control an agent of model `info`; the error names what does not fit.
fn fit<'a>(r: &'a RobotSpec, info: &ComponentInfo) -> Result<Fit<'a>, String> {
    let fail = |why: String| format!("robot `{}`: {why}", r.name);
    if info.kind != Kind::Agent {
        return Err(fail(format!("{} is not an agent", info.name)));
    }
    let states = info.sides[0].states;
    let value = |n: &str| r.names.iter().position(|m| m == n);
    let x = states
        .iter()
        .enumerate()
        .map(|(i, s)| {
            value(s).map(|v| (i, v)).ok_or_else(|| {
                fail(format!(
                    "state `{s}` of {} is not among the values of its measurement mapping \
                     ({}); rename one to it",
                    info.name,
                    r.names.join(", ")
                ))
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let mut controls = [None; 6];
    for (dst, (field, control)) in controls
        .iter_mut()
        .zip(TWIST_FIELDS.iter().zip(&r.command.fields))
    {
        if let Some(control) = control {
            if !info.sides[0].controls.contains(&control.as_str()) {
                return Err(fail(format!(
                    "{field}: {} has no control `{control}` (controls: {})",
                    info.name,
                    info.sides[0].controls.join(", ")
                )));
            }
            *dst = Some(control.as_str());
        }
    }
    let target = match &r.target {
        None => None,
        Some(t) => {
            let p = info.param(&t.param).ok_or_else(|| {
                fail(format!(
                    "{} has no parameter `{}` for the target (use Robot::with_target)",
                    info.name, t.param
                ))
            })?;
            let names: Vec<&str> = match &t.entries {
                None => states.to_vec(),
                Some(e) => e.iter().map(String::as_str).collect(),
            };
            if names.len() != p.len {
                return Err(fail(format!(
                    "target parameter `{}` has {} entries, the target gives {}",
                    t.param,
                    p.len,
                    names.len()
                )));
            }
            let entries = names
                .iter()
                .map(|n| {
                    value(n).ok_or_else(|| {
                        fail(format!("target entry `{n}` is not a value of its mapping"))
                    })
                })
                .collect::<Result<Vec<_>, _>>()?;
            Some((t.param.as_str(), entries))
        }
    };
    Ok(Fit {
        x,
        controls,
        target,
    })
}

impl Controller {
    /// A controller of `problem`, reading and writing `shared` (one slot per robot, in the
    /// problem's order), taking requests from `requests`, reporting applied and refused
    /// events to `log` (and nothing else: the loop itself never formats text). Fails if the
    /// problem is invalid or a robot present at the start cannot be bound to its agent.
    pub fn new(
        problem: RobotProblem,
        shared: Arc<Shared>,
        config: ControllerConfig,
        requests: RequestReceiver,
        log: Option<mpsc::Sender<String>>,
    ) -> Result<Self, ProblemError> {
        let err = |m: String| Err(ProblemError(m));
        problem.validate()?;
        if shared.len() != problem.robots.len() {
            return err("one slot per robot".into());
        }
        if !(config.stale_after > 0.0 && config.timeout >= config.stale_after) {
            return err(format!(
                "need 0 < stale_after <= timeout, got {} and {}",
                config.stale_after, config.timeout
            ));
        }
        let roster = problem.roster();
        let RobotProblem {
            mut composition,
            settings,
            robots,
            joinable,
        } = problem;
        let mut rewards = RewardAdapter::default();
        rewards
            .adapt(
                &mut composition,
                Blocks::Unwritten,
                AdaptiveReward::rule_for(&settings),
            )
            .map_err(|e| ProblemError(e.to_string()))?;
        let solver =
            Solver::for_ocp(&composition, settings).map_err(|e| ProblemError(e.to_string()))?;
        let n = robots.len();
        let robots: Vec<RobotSpec> = robots
            .into_iter()
            .map(|r| RobotSpec {
                names: r.measure.names(),
                name: r.name,
                measure: r.measure,
                command: r.command,
                target: r.target,
            })
            .collect();
        let mut c = Self {
            roster,
            robots,
            joinable,
            shared,
            config,
            settings,
            composition,
            solver,
            rewards,
            requests,
            log,
            bound: vec![None; n],
            last: vec![[0.0; MAX_VALUES]; n],
            x: Vec::new(),
            pending: None,
            timed_out: 0,
            target_version: vec![0; n],
            target_set: 0,
            status: Status::default(),
        };
        for h in c.composition.agents().collect::<Vec<_>>() {
            let name = c.composition.name(h).ok().flatten().unwrap_or("");
            if c.roster.robot(name).is_none() {
                return err(format!(
                    "agent `{name}` has no robot (every agent's state comes from a robot's \
                     measurements; robots: {})",
                    c.roster.robots.join(", ")
                ));
            }
        }
        for k in 0..n {
            if let Ok(h) = c.composition.handle(&c.robots[k].name) {
                c.bind(k, h).map_err(ProblemError)?;
            }
        }
        c.relayout();
        c.rebuild_solver();
        Ok(c)
    }

    /// The composed problem.
    pub fn composition(&self) -> &Composition {
        &self.composition
    }

    /// The status of the last update (with the running counters).
    pub fn status(&self) -> &Status {
        &self.status
    }

    /// The solver (read only: its plan, residuals and horizon, for diagnosis).
    pub fn solver(&self) -> &Solver {
        &self.solver
    }

    /// The robots' names and the joinable paths.
    pub fn roster(&self) -> &Arc<Roster> {
        &self.roster
    }

    /// One control update at `now_ns` on the [`Shared::now_ns`] clock (see the
    /// [module documentation](self)). Allocation-free unless it handles events or adopts a
    /// layout ([`Tick`] says so); never blocks.
    pub fn tick(&mut self, now_ns: u64) -> Tick {
        let t = now_ns as f64 * 1e-9;
        let mut tick = Tick {
            events: 0,
            adopted: false,
            outcome: Outcome::Idle,
        };
        if let Some(first) = self.requests.try_next() {
            tick.events = self.event_phase(first, now_ns, t);
        }
        let (stale, timed_out, missing) = self.measure(now_ns);
        self.targets(missing);
        let active = self.active_mask();
        let resumed = self.timed_out & !timed_out & active;
        self.timed_out = timed_out;
        let s = &mut self.status;
        s.update += 1;
        s.t = t;
        s.active = active;
        s.stale = stale;
        s.timed_out = timed_out;
        s.missing = missing;
        s.f_norm = f64::NAN;
        s.g_norm = f64::NAN;
        s.gmres_iterations = 0;
        s.update_time = 0.0;

        tick.outcome = if active == 0 {
            Outcome::Idle
        } else if missing != 0 {
            self.post_all(CommandMode::Waiting);
            Outcome::Waiting
        } else {
            if let Some(map) = self.pending.take() {
                tick.adopted = true;
                self.adopt(&map, t);
            }
            let mut ready = self.solver.is_initialized();
            if !ready || resumed != 0 {
                ready = self
                    .solver
                    .initialize(&mut self.composition, t, &self.x)
                    .is_ok();
                self.status.initializations += u64::from(ready);
            }
            self.update(t, ready)
        };
        self.status.outcome = Some(tick.outcome);
        self.shared.post_status(&self.status);
        tick
    }

    /// Runs [`Controller::tick`] every [`Settings::dt`] until `stop` is set or `duration` has
    /// passed. An update that overruns its interval is counted and the schedule restarts from
    /// now (no burst of catch-up updates).
    pub fn run(&mut self, stop: &AtomicBool, duration: Option<Duration>) {
        let dt = Duration::from_secs_f64(self.settings.dt);
        let start = Instant::now();
        let mut next = start;
        while !stop.load(Ordering::Relaxed) && duration.is_none_or(|d| start.elapsed() < d) {
            let now = Instant::now();
            self.tick(self.shared.ns_at(now));
            next += dt;
            let after = Instant::now();
            if after > next {
                self.status.overruns += 1;
                next = after;
            } else {
                std::thread::sleep(next - after);
            }
        }
    }

    fn active_mask(&self) -> u64 {
        self.bound
            .iter()
            .enumerate()
            .filter(|(_, b)| b.is_some())
            .fold(0, |m, (k, _)| m | bit(k))
    }

    fn post_all(&self, mode: CommandMode) {
        for (k, b) in self.bound.iter().enumerate() {
            if b.is_some() {
                self.shared.agent(k).post_command([0.0; 6], mode);
            }
        }
    }

    /// The latest measurements into `x`; returns the stale, timed-out and missing masks.
    fn measure(&mut self, now_ns: u64) -> (u64, u64, u64) {
        let (mut stale, mut timed_out, mut missing) = (0, 0, 0);
        let stale_ns = (self.config.stale_after * 1e9) as u64;
        let timeout_ns = (self.config.timeout * 1e9) as u64;
        for (k, b) in self.bound.iter().enumerate() {
            let Some(b) = b else { continue };
            let slots = self.shared.agent(k);
            let Some(m) = slots.measurement() else {
                let held = b.x.first().is_some_and(|&(g, _)| self.x[g].is_finite());
                if slots.measurement_version() == 0 || !held {
                    missing |= bit(k);
                } else {
                    // Busy for every attempt: keep last update's values.
                    self.status.busy_reads += 1;
                }
                continue;
            };
            for &(gi, ci) in &b.x {
                self.x[gi] = m.values[ci];
            }
            self.last[k] = m.values;
            let age = now_ns.saturating_sub(m.received_ns);
            if age > timeout_ns {
                timed_out |= bit(k);
            } else if age > stale_ns {
                stale |= bit(k);
            }
        }
        (stale, timed_out, missing)
    }

    /// New targets into the target parameters; a robot without one holds its first measured
    /// pose.
    fn targets(&mut self, missing: u64) {
        for k in 0..self.bound.len() {
            let Some(Some(tb)) = self.bound[k].as_mut().map(|b| b.target.as_mut()) else {
                continue;
            };
            let spec = &self.robots[k];
            let n = spec.names.len();
            let measured = missing & bit(k) == 0;
            let (target, version) = self.shared.agent(k).target().unwrap_or(([0.0; 4], 0));
            let pose = if version != 0 && version != self.target_version[k] {
                self.target_version[k] = version;
                TargetPose {
                    position: [target[0], target[1], target[2]],
                    yaw: target[3],
                }
            } else if self.target_set & bit(k) == 0 && measured {
                match spec.measure.hold(&self.last[k][..n]) {
                    Some(p) => p,
                    None => continue,
                }
            } else {
                continue;
            };
            let mut values = [0.0; MAX_VALUES];
            let now = measured.then_some(&self.last[k][..n]);
            spec.measure.target(&pose, now, &mut values[..n]);
            for (v, e) in tb.values.iter_mut().zip(&tb.entries) {
                *v = values[*e];
            }
            if self.composition.set_param_at(tb.index, &tb.values).is_ok() {
                self.target_set |= bit(k);
            }
        }
    }

    fn update(&mut self, t: f64, ready: bool) -> Outcome {
        let result = if ready {
            self.rewards.write(&mut self.composition);
            self.solver.update(&mut self.composition, t, &self.x)
        } else {
            Err(denmpc::UpdateError::NotInitialized)
        };
        if ready {
            self.rewards
                .advance(result.as_ref().map_or(f64::NAN, |info| info.f_norm));
        }
        match result {
            Ok(info) => {
                let u = self.solver.control();
                for (k, b) in self.bound.iter().enumerate() {
                    let Some(b) = b else { continue };
                    let slots = self.shared.agent(k);
                    if self.timed_out & bit(k) != 0 {
                        slots.post_command([0.0; 6], CommandMode::Safe);
                    } else {
                        let twist = b.u.map(|i| i.map_or(0.0, |i| u[i]));
                        slots.post_command(twist, CommandMode::Control);
                    }
                }
                let s = &mut self.status;
                s.f_norm = info.f_norm;
                s.g_norm = info.g_norm;
                s.gmres_iterations = info.gmres_iterations as u64;
                s.update_time = info.elapsed.as_secs_f64();
                match info.status {
                    SolverStatus::Converged => Outcome::Converged,
                    SolverStatus::MaxIterations => Outcome::MaxIterations,
                    SolverStatus::Breakdown => Outcome::Breakdown,
                    SolverStatus::Recovered { .. } => Outcome::Recovered,
                }
            }
            Err(_) => {
                self.post_all(CommandMode::Safe);
                Outcome::Refused
            }
        }
    }

    fn log(&self, line: String) {
        if let Some(l) = &self.log {
            let _ = l.send(line);
        }
    }

    /// Applies every queued request (see the module documentation); returns how many.
    fn event_phase(&mut self, first: Request, now_ns: u64, t: f64) -> usize {
        // The pre-event residual needs the measurement in the old layout.
        let (_, _, missing) = self.measure(now_ns);
        if missing == 0
            && self.pending.is_none()
            && self.solver.is_initialized()
            && self.solver.dims() == self.composition.dims()
        {
            let _ = self
                .solver
                .prepare_events(&mut self.composition, t, &self.x);
        }
        let mut map = None;
        let mut n = 0;
        let mut next = Some(first);
        while let Some(r) = next.take().or_else(|| self.requests.try_next()) {
            n += 1;
            match r {
                Request::Event(e) => {
                    self.apply(e, &mut map);
                }
                Request::Join(j) => self.join(j, &mut map),
            }
        }
        if let Some(m) = map {
            // Rewards left to the default in the components just added start adapting now,
            // before the solver adopts their rows.
            let rule = AdaptiveReward::rule_for(&self.settings);
            let _ = self.rewards.adapt_added(&mut self.composition, rule);
            self.relayout();
            if self.solver.is_initialized() && self.solver.dims().nx > 0 {
                self.pending = Some(match self.pending.take() {
                    None => m,
                    Some(p) => p.then(&m),
                });
            } else {
                self.pending = None;
                self.rebuild_solver();
            }
        }
        n
    }

    /// The events of joinable `j`, in order; the rest are skipped if the first is refused.
    fn join(&mut self, j: usize, map: &mut Option<LayoutMap>) {
        let Some(entry) = self.joinable.get(j) else {
            self.log(format!("event refused: no joinable #{j}"));
            return;
        };
        let path = entry.path.clone();
        let events = (entry.events)(&self.composition);
        let total = events.len();
        for (i, e) in events.into_iter().enumerate() {
            if !self.apply(e, map) && i == 0 {
                if total > 1 {
                    self.log(format!(
                        "add {path}: its other {} events skipped",
                        total - 1
                    ));
                }
                return;
            }
        }
    }

    /// Applies one event; returns whether it was applied.
    fn apply(&mut self, e: Event, map: &mut Option<LayoutMap>) -> bool {
        let what = describe(&e);
        if let Event::AddAgent { component, options } = &e {
            let name = options.name.as_deref().unwrap_or("");
            let why = match self.roster.robot(name) {
                None => Some(format!(
                    "no robot is named `{name}` (robots: {})",
                    self.roster.robots.join(", ")
                )),
                Some(k) => fit(&self.robots[k], component.info()).err(),
            };
            if let Some(why) = why {
                self.status.events_refused += 1;
                self.log(format!("event refused: {what}: {why}"));
                return false;
            }
        }
        match self.composition.apply(e) {
            Ok(applied) => {
                self.status.events_applied += 1;
                self.log(format!("event applied: {what}"));
                if let Some(m) = applied.layout_map {
                    *map = Some(match map.take() {
                        None => m,
                        Some(p) => p.then(&m),
                    });
                }
                true
            }
            Err(err) => {
                self.status.events_refused += 1;
                self.log(format!("event refused: {what}: {err}"));
                false
            }
        }
    }

    /// Binds the robots to the current layout (a joining agent was checked to fit its robot
    /// before it was added; should a binding still fail, it is reported and the robot stays
    /// unbound, its agent unmeasured, so that updates are refused and all get the safe
    /// command).
    fn relayout(&mut self) {
        let d = self.composition.dims();
        self.x.clear();
        self.x.resize(d.nx, f64::NAN);
        for k in 0..self.bound.len() {
            let now = match self.composition.handle(&self.robots[k].name) {
                Err(_) => None,
                Ok(h) => match self.bind(k, h) {
                    Ok(b) => Some(b),
                    Err(e) => {
                        self.log(e);
                        None
                    }
                },
            };
            let was = self.bound[k].as_ref().map(|b| b.handle);
            if now.as_ref().map(|b| b.handle) != was {
                // Joined or left: hold (or the latest target) again on joining.
                self.target_set &= !bit(k);
                self.target_version[k] = 0;
                self.timed_out &= !bit(k);
                if now.is_none() {
                    self.shared
                        .agent(k)
                        .post_command([0.0; 6], CommandMode::Inactive);
                }
            }
            self.bound[k] = now;
        }
    }

    /// Robot `k`'s binding to agent `h`, or why there is none.
    fn bind(&self, k: usize, h: Handle) -> Result<Bound, String> {
        let c = &self.composition;
        let r = &self.robots[k];
        let info = c.info(h).map_err(|e| format!("robot `{}`: {e}", r.name))?;
        let f = fit(r, info)?;
        let layout = c
            .layout(h)
            .map_err(|e| format!("robot `{}`: {e}", r.name))?;
        let mut u = [None; 6];
        for (dst, control) in u.iter_mut().zip(&f.controls) {
            if let Some(control) = control {
                *dst = Some(
                    c.control_index(h, control)
                        .map_err(|e| format!("robot `{}`: {e}", r.name))?,
                );
            }
        }
        let target = match f.target {
            None => None,
            Some((param, entries)) => Some(TargetBinding {
                index: c
                    .param_index(h, param)
                    .map_err(|e| format!("robot `{}`: {e}", r.name))?,
                values: vec![0.0; entries.len()],
                entries,
            }),
        };
        Ok(Bound {
            handle: h,
            x: f.x.iter().map(|&(i, v)| (layout.x.start + i, v)).collect(),
            u,
            target,
        })
    }

    fn rebuild_solver(&mut self) {
        match Solver::for_ocp(&self.composition, self.settings) {
            Ok(s) => self.solver = s,
            Err(e) => self.log(format!("solver settings refused: {e}")),
        }
    }

    fn adopt(&mut self, map: &LayoutMap, t: f64) {
        let result = self
            .solver
            .adopt_layout(&mut self.composition, map, t, &self.x);
        if let Err(e) = result {
            self.log(format!(
                "warm start after the event refused ({e:?}): solver rebuilt and initialised"
            ));
            self.rebuild_solver();
        }
    }
}
