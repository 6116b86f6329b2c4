//! Closed loops of one problem run central and distributed side by side, in one process
//! (the closed-loop comparison and the scale figures): the same plants (each agent's own model, explicit
//! Euler at the control rate), the same solver settings; the distributed agents step in
//! lock step, each reading its neighbours' latest predictions (optionally delayed by whole
//! intervals, or stamped by a clock that runs ahead), a Jacobi exchange with a lag of one
//! interval as on separate computers.

use std::time::Duration;

use denmpc::alloc_counter::allocations;
use denmpc::local::Prediction;
use denmpc::sim::Plant;
use denmpc::{Ocp, Settings, Solver};

use crate::agent::Agent;
use crate::membership::CouplingRule;
use crate::problem::Problem;

/// A closed-loop run: measured central states and applied controls per interval.
#[derive(Clone, Debug, Default)]
pub struct Run {
    /// Time of each interval.
    pub t: Vec<f64>,
    /// Measured states (central layout).
    pub x: Vec<Vec<f64>>,
    /// Applied controls (central layout).
    pub u: Vec<Vec<f64>>,
    /// Update wall times: central, one per interval; distributed, one per agent and interval.
    pub update: Vec<Duration>,
    /// GMRES iterations of each update, in the order of `update`.
    pub gmres_iterations: Vec<usize>,
    /// Allocations inside the intervals (after the first) without an event (a parameter
    /// change, a coupling added or removed by a radius rule).
    pub allocations: u64,
    /// Distributed with radius rules: coupling changes by the rules (events) over the run.
    pub radius_events: usize,
    /// Distributed: per agent at the end, couplings and neighbours with a placeholder in
    /// its local problem (not parked).
    pub structure: Vec<(usize, usize)>,
    /// Distributed: per interval, the neighbours with a placeholder summed over the agents'
    /// local problems (after the interval's radius rules).
    pub placed: Vec<usize>,
}

fn plants(problem: &Problem) -> Result<Vec<Plant>, String> {
    problem
        .agents
        .iter()
        .map(|a| {
            Plant::new((a.make)(), &a.x0)
                .and_then(|p| p.with_params(&a.params))
                .map_err(|e| e.to_string())
        })
        .collect()
}

/// A parameter change of one agent's own component at a time (a target step), applied
/// before the update of the first interval at or after `t`, in the central and in the
/// distributed runs alike.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamStep {
    /// Time \[s\].
    pub t: f64,
    /// The agent (its component's name).
    pub agent: String,
    /// The parameter.
    pub param: &'static str,
    /// Its new values.
    pub values: Vec<f64>,
}

/// Whether `step` applies at the interval `[t, t + dt)` (first interval at or after its time).
pub fn applies_at(step: &ParamStep, t: f64, dt: f64) -> bool {
    step.t <= t + 1e-9 && step.t > t - dt + 1e-9
}

/// The central controller of `problem` for `duration` seconds.
pub fn central(problem: &Problem, settings: Settings, duration: f64) -> Result<Run, String> {
    central_with(problem, settings, duration, &[])
}

/// [`central`] with parameter changes (intervals with a change are not counted in
/// [`Run::allocations`]: an event, like a membership change).
pub fn central_with(
    problem: &Problem,
    settings: Settings,
    duration: f64,
    schedule: &[ParamStep],
) -> Result<Run, String> {
    let mut c = problem.central().map_err(|e| e.to_string())?;
    let d = c.dims();
    let mut solver = Solver::new(d, settings).map_err(|e| e.to_string())?;
    let mut x = problem.x0();
    solver
        .initialize(&mut c, 0.0, &x)
        .map_err(|e| e.to_string())?;
    let mut plants = plants(problem)?;
    let steps = (duration / settings.dt).round() as usize;
    let mut run = Run::default();
    run.update.reserve(steps);
    run.gmres_iterations.reserve(steps);
    let mut u = vec![0.0; d.nu];
    for k in 0..steps {
        let t = k as f64 * settings.dt;
        let mut event = false;
        for step in schedule.iter().filter(|s| applies_at(s, t, settings.dt)) {
            let h = c.handle(&step.agent).map_err(|e| e.to_string())?;
            c.set_param(h, step.param, &step.values)
                .map_err(|e| e.to_string())?;
            event = true;
        }
        let a0 = allocations();
        let info = solver.update(&mut c, t, &x).map_err(|e| e.to_string())?;
        u.copy_from_slice(solver.control());
        let mut at = 0;
        let mut ut = 0;
        for (a, p) in problem.agents.iter().zip(&mut plants) {
            let nx = a.x0.len();
            let nu = (a.make)().info().sides[0].controls.len();
            p.step(t, &u[ut..ut + nu], settings.dt)
                .map_err(|e| e.to_string())?;
            x[at..at + nx].copy_from_slice(p.state());
            at += nx;
            ut += nu;
        }
        if k > 0 && !event {
            run.allocations += allocations() - a0;
        }
        run.update.push(info.elapsed);
        run.gmres_iterations.push(info.gmres_iterations);
        run.t.push(t);
        run.x.push(x.clone());
        run.u.push(u.clone());
    }
    Ok(run)
}

/// How the distributed agents exchange.
#[derive(Clone, Debug, Default)]
pub struct Exchange {
    /// Every prediction reaches the others this many intervals after it was made (0: at the
    /// next interval, the lag of a Jacobi exchange).
    pub delay: usize,
    /// Per agent: how far its clock runs ahead \[s\] (its stamps are late by this).
    pub clock_offset: Vec<f64>,
    /// Couplings from rules within a radius instead of the problem's all pairs (then the
    /// agents start alone and join each other by the rules).
    pub rules: Option<Vec<CouplingRule>>,
    /// Parameter changes of the agents' own components.
    pub schedule: Vec<ParamStep>,
    /// With `rules`: keep every neighbour in the local problems, also those no coupling
    /// binds (without it they are parked, [`Agent::set_park_uncoupled`]).
    pub keep_uncoupled: bool,
}

/// Every agent of `problem` on its own local problem and solver for `duration` seconds.
pub fn distributed(
    problem: &Problem,
    settings: Settings,
    duration: f64,
    exchange: &Exchange,
) -> Result<Run, String> {
    let n = problem.agents.len();
    let mut agents = Vec::with_capacity(n);
    for a in &problem.agents {
        let local = match &exchange.rules {
            None => problem.local(&a.name, settings.stages),
            Some(_) => {
                let alone = Problem {
                    agents: vec![a.clone()],
                    couplings: Vec::new(),
                };
                alone.local(&a.name, settings.stages)
            }
        }
        .map_err(|e| e.to_string())?;
        let mut agent = Agent::new(local, settings)?;
        agent.initialize(0.0, &a.x0).map_err(|e| e.to_string())?;
        if let Some(rules) = &exchange.rules {
            agent.set_rules(rules.clone()).map_err(|e| e.to_string())?;
            agent.set_park_uncoupled(!exchange.keep_uncoupled);
        }
        agents.push(agent);
    }
    if exchange.rules.is_some() {
        for i in 0..n {
            for (j, b) in problem.agents.iter().enumerate() {
                if i != j {
                    let info = (b.make)().info();
                    let xi = problem.agents[i].x0.clone();
                    agents[i].join(0.0, &xi, &b.name, info, settings.stages, &b.x0)?;
                }
            }
        }
    }
    let names: Vec<String> = problem.agents.iter().map(|a| a.name.clone()).collect();
    // Neighbour k of agent i is agent index[i][k].
    let index: Vec<Vec<usize>> = agents
        .iter()
        .map(|a| {
            a.local()
                .neighbours()
                .map(|m| names.iter().position(|x| x == m).unwrap_or(usize::MAX))
                .collect()
        })
        .collect();
    // A ring of past publications per agent for the delay: at interval k slot k % depth
    // holds the publication of interval k - depth, the one delivered now.
    let depth = exchange.delay + 1;
    let mut ring: Vec<Vec<Prediction>> = agents
        .iter()
        .map(|a| vec![a.publication().clone(); depth])
        .collect();
    let mut plants = plants(problem)?;
    let mut x: Vec<Vec<f64>> = problem.agents.iter().map(|a| a.x0.clone()).collect();
    let steps = (duration / settings.dt).round() as usize;
    let mut run = Run::default();
    run.update.reserve(steps * n);
    run.gmres_iterations.reserve(steps * n);
    let offset = |i: usize| exchange.clock_offset.get(i).copied().unwrap_or(0.0);
    for k in 0..steps {
        let t = k as f64 * settings.dt;
        let a0 = allocations();
        let slot = k % depth;
        for i in 0..n {
            for (m, &j) in index[i].iter().enumerate() {
                let Some(from) = ring.get(j).map(|r| &r[slot]) else {
                    continue;
                };
                if let Some(p) = agents[i].local_mut().prediction_at_mut(m)
                    && p.receive(from).is_ok()
                    && offset(j) != 0.0
                {
                    let (s, d) = (p.stamp(), p.dtau());
                    p.commit(s + offset(j), d);
                }
            }
            agents[i].refresh(t);
        }
        let mut event = false;
        for step in exchange
            .schedule
            .iter()
            .filter(|s| applies_at(s, t, settings.dt))
        {
            let i = names
                .iter()
                .position(|m| *m == step.agent)
                .ok_or_else(|| format!("no agent {} for a parameter change", step.agent))?;
            agents[i]
                .local_mut()
                .set_param(&step.agent, step.param, &step.values)
                .map_err(|e| e.to_string())?;
            event = true;
        }
        for i in 0..n {
            let ti = t;
            if exchange.rules.is_some() {
                let changed = agents[i].apply_radius(ti, &x[i])?;
                run.radius_events += changed;
                event |= changed > 0;
            }
            let info = agents[i].step(ti, &x[i]).map_err(|e| e.to_string())?;
            run.update.push(info.elapsed);
            run.gmres_iterations.push(info.gmres_iterations);
            plants[i]
                .step(t, agents[i].control(), settings.dt)
                .map_err(|e| e.to_string())?;
            x[i].copy_from_slice(plants[i].state());
        }
        for i in 0..n {
            let p = agents[i].publication();
            let r = &mut ring[i][slot];
            // Same shape: a copy without allocation; after a membership change a new one.
            if r.receive(p).is_err() {
                *r = p.clone();
            }
        }
        if k > 0 && !event {
            run.allocations += allocations() - a0;
        }
        run.t.push(t);
        run.x.push(x.concat());
        run.u
            .push(agents.iter().flat_map(|a| a.control().to_vec()).collect());
        run.placed
            .push(agents.iter().map(|a| a.local().placed_neighbours()).sum());
    }
    run.structure = agents
        .iter()
        .map(|a| (a.local().couplings().count(), a.local().placed_neighbours()))
        .collect();
    Ok(run)
}

/// Closed-loop cost: the sum over intervals of `dt` times the problem's stage cost (agents'
/// tracking costs, constraint penalties, coupling costs) at the measured states and the
/// applied controls, evaluated with the central composition for both runs.
pub fn cost(problem: &Problem, run: &Run, dt: f64) -> Result<f64, String> {
    let mut c = problem.central().map_err(|e| e.to_string())?;
    let d = c.dims();
    let mut w = vec![0.0; d.nw()];
    let lam = vec![0.0; d.nx];
    let mut j = 0.0;
    for (x, u) in run.x.iter().zip(&run.u) {
        w[..d.nu].copy_from_slice(u);
        w[d.nu..].fill(0.0);
        c.init_aux(0.0, x, &mut w);
        j += dt * c.hamiltonian(0.0, x, &w, &lam);
    }
    Ok(j)
}

/// Smallest distance between any two agents' positions (`x, y, z`, the first three states)
/// over the run.
pub fn min_distance(problem: &Problem, run: &Run) -> f64 {
    let mut starts = Vec::new();
    let mut at = 0;
    for a in &problem.agents {
        starts.push(at);
        at += a.x0.len();
    }
    let mut m = f64::INFINITY;
    for x in &run.x {
        for (k, &i) in starts.iter().enumerate() {
            for &j in &starts[k + 1..] {
                let d = (0..3)
                    .map(|q| (x[i + q] - x[j + q]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                m = m.min(d);
            }
        }
    }
    m
}

/// Largest difference of any agent's final position between two runs \[m\].
pub fn final_gap(problem: &Problem, a: &Run, b: &Run) -> f64 {
    let (Some(xa), Some(xb)) = (a.x.last(), b.x.last()) else {
        return f64::INFINITY;
    };
    let mut at = 0;
    let mut g = 0.0f64;
    for s in &problem.agents {
        let d = (0..3)
            .map(|q| (xa[at + q] - xb[at + q]).powi(2))
            .sum::<f64>()
            .sqrt();
        g = g.max(d);
        at += s.x0.len();
    }
    g
}

/// Mean of durations in µs.
pub fn mean_us(v: &[Duration]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.iter().map(|d| d.as_secs_f64()).sum::<f64>() / v.len() as f64 * 1e6
}
