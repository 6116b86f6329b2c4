//! The control loop: a composed OCP of a [`RobotScenario`] solved against the measurements
//! that the I/O threads hand over in [`Shared`], commands and status handed back the same
//! way. It never touches the network.
//!
//! Per control update [`Controller::tick`]:
//!
//! 1. **events**: if the event queue ([`denmpc::event::channel`]) holds any, the event phase
//!    (the only part that may allocate): [`Solver::prepare_events`] in the old layout, every
//!    queued event applied in order (an added agent brings its scenario constraints and its
//!    couplings to every active agent; each event may be refused alone, and is reported), the
//!    agents re-bound to their slots, the layout map kept for the solver;
//! 2. **measure**: every active agent's latest measurement from its seqlock into the global
//!    `x`; its age (since arrival) flags it *stale* past [`ControllerConfig::stale_after`],
//!    *timed out* past [`ControllerConfig::timeout`], *missing* if none ever came;
//! 3. **targets**: a new target pose of an agent becomes its `x_des` (position and attitude,
//!    zero velocities; for yaw models the target yaw nearest the measured one) by
//!    [`Composition::set_param_at`], allocation-free; an agent without any target holds its
//!    first measured pose;
//! 4. **update**: if an active agent is missing, nothing is solved and every active agent gets
//!    the zero command (waiting). Otherwise a pending layout is adopted
//!    ([`Solver::adopt_layout`], warm start), the solver is initialised if it is not (or
//!    re-initialised when a timed-out agent's data returns: its state jumped), and
//!    [`Solver::update`] runs at the controller time `t` (monotonic seconds since start);
//! 5. **commands**: `u_0` per agent; the **safe command** — zero velocity, which the hover
//!    models' velocity-reference inputs read as "hover in place" — for a timed-out agent and
//!    for everyone after a refused update; then the status, and the publisher thread is woken.
//!
//! A stale agent is still controlled from its last measurement (and flagged in the status);
//! the others are controlled normally while one is timed out, its last state held in `x`.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, mpsc};
use std::time::{Duration, Instant};

use denmpc::Ocp;
use denmpc::compose::{Composition, Handle, LayoutMap, ParamIndex};
use denmpc::event::{Event, EventReceiver};
use denmpc::solver::{Settings, Solver, Status as SolverStatus};

use crate::command::Path;
use crate::estimator::{STATE_NAMES, wrap_angle};
use crate::scenario::{CONTROL_NAMES, RobotScenario};
use crate::shared::{CommandMode, Outcome, Shared, Status};

/// Timeouts of the measurements.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerConfig {
    /// Age [s] past which a measurement is flagged stale (still used).
    pub stale_after: f64,
    /// Age [s] past which the agent gets the safe command (zero velocity).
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
    /// Events handled (applied or refused) in its event phase.
    pub events: usize,
    /// A pending layout was adopted (may allocate, like the event phase).
    pub adopted: bool,
    /// Outcome of the update.
    pub outcome: Outcome,
}

/// An active agent's place in the composition.
#[derive(Clone, Debug)]
struct Bound {
    handle: Handle,
    /// `(index in the global x, index in the measured state)` per model state.
    x: Vec<(usize, usize)>,
    /// Indices in the global `u` of `ux, uy, uz, uw`.
    u: [usize; 4],
    /// The agent's `x_des`, if it has one of its state dimension.
    x_des: Option<ParamIndex>,
    /// The model has a `yaw` state (measured unwrapped; targets chosen near it).
    yaw: Option<usize>,
}

const YAW: usize = 3;

/// The control loop of one scenario.
pub struct Controller {
    scenario: Arc<RobotScenario>,
    shared: Arc<Shared>,
    config: ControllerConfig,
    settings: Settings,
    composition: Composition,
    solver: Solver,
    events: EventReceiver,
    log: Option<mpsc::Sender<String>>,
    bound: Vec<Option<Bound>>,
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
            .field("scenario", &self.scenario.id)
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

impl Controller {
    /// A controller of `scenario`'s initially active agents, reading and writing `shared`
    /// (slots in the scenario's agent order), taking events from `events`, reporting applied
    /// and refused events to `log` (and nothing else: the loop itself never formats text).
    pub fn new(
        scenario: Arc<RobotScenario>,
        shared: Arc<Shared>,
        config: ControllerConfig,
        events: EventReceiver,
        log: Option<mpsc::Sender<String>>,
    ) -> Result<Self, String> {
        if shared.len() != scenario.agents.len() {
            return Err("one slot per scenario agent".into());
        }
        if !(config.stale_after > 0.0 && config.timeout >= config.stale_after) {
            return Err(format!(
                "need 0 < stale_after <= timeout, got {} and {}",
                config.stale_after, config.timeout
            ));
        }
        let settings = scenario.settings;
        let composition = Composition::new();
        let solver = Solver::new(composition.dims(), settings).map_err(|e| e.to_string())?;
        let n = scenario.agents.len();
        let mut c = Self {
            scenario: Arc::clone(&scenario),
            shared,
            config,
            settings,
            composition,
            solver,
            events,
            log,
            bound: vec![None; n],
            x: Vec::new(),
            pending: None,
            timed_out: 0,
            target_version: vec![0; n],
            target_set: 0,
            status: Status::default(),
        };
        let mut map = None;
        for (k, a) in scenario.agents.iter().enumerate() {
            if a.active {
                c.apply(Path::Agent(k).add_event(&scenario), &mut map);
            }
        }
        if c.status.events_refused > 0 {
            return Err("the scenario's initial problem was refused (see the log)".into());
        }
        c.status.events_applied = 0;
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

    /// The scenario.
    pub fn scenario(&self) -> &RobotScenario {
        &self.scenario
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
        if let Some(first) = self.events.try_next() {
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
            self.post_all([0.0; 4], CommandMode::Waiting);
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

    fn post_all(&self, u: [f64; 4], mode: CommandMode) {
        for (k, b) in self.bound.iter().enumerate() {
            if b.is_some() {
                self.shared.agent(k).post_command(u, mode);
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
                self.x[gi] = m.state[ci];
            }
            let age = now_ns.saturating_sub(m.received_ns);
            if age > timeout_ns {
                timed_out |= bit(k);
            } else if age > stale_ns {
                stale |= bit(k);
            }
        }
        (stale, timed_out, missing)
    }

    /// New targets into `x_des`; an agent without one holds its first measured pose.
    fn targets(&mut self, missing: u64) {
        for (k, b) in self.bound.iter().enumerate() {
            let Some(b) = b else { continue };
            let Some(index) = b.x_des else { continue };
            let (target, version) = self.shared.agent(k).target().unwrap_or(([0.0; 4], 0));
            let measured = missing & bit(k) == 0;
            let pose = if version != 0 && version != self.target_version[k] {
                self.target_version[k] = version;
                target
            } else if self.target_set & bit(k) == 0 && measured {
                let at = |c: usize| b.x.iter().find(|(_, ci)| *ci == c).map(|(g, _)| self.x[*g]);
                let yaw = at(YAW).unwrap_or_else(|| {
                    let (ox, oy) = (at(4).unwrap_or(1.0), at(5).unwrap_or(0.0));
                    oy.atan2(ox)
                });
                [
                    at(0).unwrap_or(0.0),
                    at(1).unwrap_or(0.0),
                    at(2).unwrap_or(0.0),
                    yaw,
                ]
            } else {
                continue;
            };
            // The target yaw nearest the measured (unwrapped) yaw: no full turn for a yaw
            // model whose measurement has wound up past +-pi.
            let mut yaw = pose[3];
            if let Some(g) = b.yaw
                && measured
            {
                yaw = self.x[g] + wrap_angle(pose[3] - self.x[g]);
            }
            let (s, c) = yaw.sin_cos();
            let mut values = [0.0; STATE_NAMES.len()];
            for (v, &(_, ci)) in values.iter_mut().zip(&b.x) {
                *v = match ci {
                    0..=2 => pose[ci],
                    YAW => yaw,
                    4 => c,
                    5 => s,
                    _ => 0.0,
                };
            }
            if self
                .composition
                .set_param_at(index, &values[..b.x.len()])
                .is_ok()
            {
                self.target_set |= bit(k);
            }
        }
    }

    fn update(&mut self, t: f64, ready: bool) -> Outcome {
        let result = if ready {
            self.solver.update(&mut self.composition, t, &self.x)
        } else {
            Err(denmpc::UpdateError::NotInitialized)
        };
        match result {
            Ok(info) => {
                let u = self.solver.control();
                for (k, b) in self.bound.iter().enumerate() {
                    let Some(b) = b else { continue };
                    let slots = self.shared.agent(k);
                    if self.timed_out & bit(k) != 0 {
                        slots.post_command([0.0; 4], CommandMode::Safe);
                    } else {
                        slots.post_command(b.u.map(|i| u[i]), CommandMode::Control);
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
                self.post_all([0.0; 4], CommandMode::Safe);
                Outcome::Refused
            }
        }
    }

    fn log(&self, line: String) {
        if let Some(l) = &self.log {
            let _ = l.send(line);
        }
    }

    /// Applies every queued event (see the module documentation); returns how many.
    fn event_phase(&mut self, first: Event, now_ns: u64, t: f64) -> usize {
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
        while let Some(e) = next.take().or_else(|| self.events.try_next()) {
            n += 1;
            self.apply(e, &mut map);
        }
        if let Some(m) = map {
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

    /// Applies one event; an added agent brings its constraints and couplings.
    fn apply(&mut self, e: Event, map: &mut Option<LayoutMap>) {
        let what = describe(&e);
        let added = match &e {
            Event::AddAgent { options, .. } => options.name.clone(),
            _ => None,
        };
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
                let scenario = Arc::clone(&self.scenario);
                let Some(k) = added.and_then(|n| scenario.agent_index(&n)) else {
                    return;
                };
                for c in 0..scenario.agents[k].constraints.len() {
                    self.apply(Path::Constraint(k, c).add_event(&scenario), map);
                }
                for c in 0..scenario.couplings.len() {
                    for (j, other) in scenario.agents.iter().enumerate() {
                        if j != k && self.composition.handle(other.name()).is_ok() {
                            let path = Path::Coupling(c, k.min(j), k.max(j));
                            self.apply(path.add_event(&scenario), map);
                        }
                    }
                }
            }
            Err(err) => {
                self.status.events_refused += 1;
                self.log(format!("event refused: {what}: {err}"));
            }
        }
    }

    /// Binds the scenario's agents to the current layout.
    fn relayout(&mut self) {
        let d = self.composition.dims();
        self.x.clear();
        self.x.resize(d.nx, f64::NAN);
        for k in 0..self.bound.len() {
            let name = self.scenario.agents[k].name();
            let now = self
                .composition
                .handle(name)
                .ok()
                .and_then(|h| self.bind(h));
            let was = self.bound[k].as_ref().map(|b| b.handle);
            if now.as_ref().map(|b| b.handle) != was {
                // Joined or left: hold (or the latest target) again on joining.
                self.target_set &= !bit(k);
                self.target_version[k] = 0;
                self.timed_out &= !bit(k);
                if now.is_none() {
                    self.shared
                        .agent(k)
                        .post_command([0.0; 4], CommandMode::Inactive);
                }
            }
            self.bound[k] = now;
        }
    }

    fn bind(&self, h: Handle) -> Option<Bound> {
        let c = &self.composition;
        let layout = c.layout(h).ok()?;
        let states = c.info(h).ok()?.sides[0].states;
        let x = states
            .iter()
            .enumerate()
            .map(|(i, s)| Some((layout.x.start + i, STATE_NAMES.iter().position(|n| n == s)?)))
            .collect::<Option<Vec<_>>>()?;
        let mut u = [0; 4];
        for (dst, name) in u.iter_mut().zip(CONTROL_NAMES) {
            *dst = c.control_index(h, name).ok()?;
        }
        Some(Bound {
            handle: h,
            yaw: x.iter().find(|(_, ci)| *ci == YAW).map(|(g, _)| *g),
            x_des: c
                .param_index(h, "x_des")
                .ok()
                .filter(|p| p.len() == states.len()),
            x,
            u,
        })
    }

    fn rebuild_solver(&mut self) {
        match Solver::new(self.composition.dims(), self.settings) {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimator::VehicleState;
    use crate::scenario::build;
    use crate::stamp::Stamp;

    fn setup(id: &str) -> (Controller, Arc<Shared>, denmpc::event::EventSender) {
        let s = Arc::new(build(id, None, None).unwrap());
        let shared = Arc::new(Shared::new(s.agents.len()));
        let (tx, rx) = denmpc::event::channel();
        let c = Controller::new(
            s,
            Arc::clone(&shared),
            ControllerConfig::default(),
            rx,
            None,
        )
        .unwrap();
        (c, shared, tx)
    }

    fn post(shared: &Shared, k: usize, p: [f64; 3], yaw: f64, now_ns: u64) {
        let st = VehicleState {
            stamp: Stamp::from_nanos(1_000_000_000 + now_ns as i64),
            position: p,
            yaw,
            ..VehicleState::default()
        };
        shared.agent(k).post_measurement(&st, now_ns);
    }

    const MS: u64 = 1_000_000;

    #[test]
    fn waits_for_measurements_then_controls_towards_the_target() {
        let (mut c, shared, _tx) = setup("pose-ardrone");
        let t = c.tick(10 * MS);
        assert_eq!(t.outcome, Outcome::Waiting);
        assert_eq!(
            shared.agent(0).command(),
            Some(([0.0; 4], CommandMode::Waiting))
        );
        assert_eq!(c.status().missing, 1);
        post(&shared, 0, [0.0, 0.0, 1.5], 0.0, 15 * MS);
        shared.agent(0).post_target([1.0, 0.0, 1.5], 0.0);
        let t = c.tick(20 * MS);
        assert!(matches!(
            t.outcome,
            Outcome::Converged | Outcome::MaxIterations
        ));
        // The horizon grows from zero (alpha = 1): after 1.5 s it is 0.78 s long.
        for k in 3..150 {
            post(&shared, 0, [0.0, 0.0, 1.5], 0.0, k * 10 * MS);
            c.tick(k * 10 * MS + MS);
        }
        let (u, mode) = shared.agent(0).command().unwrap();
        assert_eq!(mode, CommandMode::Control);
        assert!(u[0] > 0.1, "forward towards x = 1: {u:?}");
        assert_eq!(c.status().initializations, 1);
    }

    #[test]
    fn stale_then_timed_out_gives_the_safe_command_and_control_resumes() {
        let (mut c, shared, _tx) = setup("pose-ardrone");
        shared.agent(0).post_target([1.0, 0.0, 1.5], 0.0);
        post(&shared, 0, [0.0, 0.0, 1.5], 0.0, 0);
        c.tick(10 * MS);
        assert_eq!(c.status().stale, 0);
        c.tick(150 * MS);
        assert_eq!((c.status().stale, c.status().timed_out), (1, 0));
        assert_eq!(shared.agent(0).command().unwrap().1, CommandMode::Control);
        c.tick(600 * MS);
        assert_eq!(c.status().timed_out, 1);
        assert_eq!(
            shared.agent(0).command(),
            Some(([0.0; 4], CommandMode::Safe))
        );
        post(&shared, 0, [0.0, 0.0, 1.5], 0.0, 700 * MS);
        c.tick(710 * MS);
        assert_eq!(c.status().timed_out, 0);
        assert_eq!(
            c.status().initializations,
            2,
            "re-initialised on resumption"
        );
        assert_eq!(shared.agent(0).command().unwrap().1, CommandMode::Control);
        assert!(c.status().f_norm.is_finite());
    }

    #[test]
    fn agents_join_and_leave_by_events_with_their_couplings() {
        let (mut c, shared, tx) = setup("formation");
        let s = c.scenario().clone();
        for k in 0..3 {
            let p = s.agents[k].start;
            post(&shared, k, [p[0], p[1], p[2]], p[3], 0);
        }
        c.tick(10 * MS);
        assert_eq!(c.composition().len(), 2 + 2 + 1);
        tx.send(Path::Agent(2).add_event(&s)).unwrap();
        let t = c.tick(20 * MS);
        assert_eq!((t.events, t.adopted), (1, true));
        // uav3, its input limits, its CA couplings to uav1 and uav2.
        assert_eq!(c.composition().len(), 5 + 4);
        assert_eq!(c.status().active, 0b111);
        assert_eq!(shared.agent(2).command().unwrap().1, CommandMode::Control);
        tx.send(Path::Agent(2).remove_event(&s)).unwrap();
        tx.send(Path::Agent(2).remove_event(&s)).unwrap();
        let t = c.tick(30 * MS);
        assert_eq!(t.events, 2);
        assert_eq!(c.composition().len(), 5);
        assert_eq!(
            (c.status().events_applied, c.status().events_refused),
            (5, 1)
        );
        assert_eq!(
            shared.agent(2).command(),
            Some(([0.0; 4], CommandMode::Inactive))
        );
        assert!(matches!(
            c.tick(40 * MS).outcome,
            Outcome::Converged | Outcome::MaxIterations
        ));
    }
}
