//! The distributed closed loop with every agent on a thread of its own, each with its own
//! solver and its own zenoh session (a client of a router session in the same process, on
//! loopback): what crosses between the agents are real zenoh payloads, through the same
//! [`Exchange`] as the `denmpc-agent` processes use.
//!
//! Simulated time, not wall time, so that the run is comparable with the central one and with
//! [`crate::compare::distributed`] (the same Jacobi exchange with direct copies): at interval
//! `k` every agent waits (outside its update, up to a deadline) until it holds every
//! neighbour's prediction of interval `k - 1`, then all update, step their plants and publish.
//! Two barriers per interval keep a fast agent from publishing interval `k` before a slow one
//! has taken `k - 1`. A prediction that misses the deadline is counted and the agent goes on
//! with the one it has (as a real agent would).

use std::sync::Barrier;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use denmpc::Settings;
use denmpc::alloc_counter::allocations;
use denmpc::sim::Plant;

use crate::agent::Agent;
use crate::compare::{ParamStep, Run, applies_at};
use crate::problem::Problem;
use crate::transport::{Endpoints, Exchange, Membership, open};

/// The error of an agent that stopped because another one failed.
const OTHER_FAILED: &str = "stopped: another agent failed";

/// How the threaded run connects and waits.
#[derive(Clone, Debug)]
pub struct Options {
    /// zenoh group name (unique per run, so that concurrent runs do not see each other).
    pub group: String,
    /// TCP port of the router session on 127.0.0.1.
    pub port: u16,
    /// How long an agent waits for a neighbour's prediction of the last interval.
    pub deadline: Duration,
    /// How long the agents may take to see each other's first predictions.
    pub setup_deadline: Duration,
}

impl Options {
    /// A fresh group name and a free loopback port, a 2 s deadline per interval, 30 s to set
    /// up (debug builds on a loaded machine).
    pub fn loopback() -> Result<Self, String> {
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .map_err(|e| format!("no free loopback port: {e}"))?
            .port();
        Ok(Self {
            group: format!("cmp{}-{port}", std::process::id()),
            port,
            deadline: Duration::from_secs(2),
            setup_deadline: Duration::from_secs(30),
        })
    }
}

/// A threaded run over zenoh.
#[derive(Clone, Debug, Default)]
pub struct ZenohRun {
    /// States, controls (central layout), update times (per agent and interval), allocations
    /// (all agents, intervals after the first, without parameter changes).
    pub run: Run,
    /// Per agent: mean update time \[µs\].
    pub agent_mean_us: Vec<f64>,
    /// Per agent: allocations inside its intervals (wait, take, update, publish).
    pub agent_allocations: Vec<u64>,
    /// Waits for a neighbour's prediction that hit the deadline (all agents).
    pub missed: u64,
    /// Payloads rejected (all agents).
    pub rejected: u64,
    /// Membership events seen (joins, leaves; none expected: the couplings are fixed).
    pub membership_events: u64,
    /// Predictions sent and accepted (all agents).
    pub sent: u64,
    /// Accepted payloads (all agents).
    pub accepted: u64,
    /// Bytes of one agent's prediction payload (the first agent's last one).
    pub bytes_per_message: u64,
    /// Wall time until every agent held every neighbour's first prediction.
    pub setup: Duration,
    /// Wall time of the intervals.
    pub wall: Duration,
}

struct AgentOut {
    x: Vec<Vec<f64>>,
    u: Vec<Vec<f64>>,
    update: Vec<Duration>,
    allocations: u64,
    missed: u64,
    rejected: u64,
    membership_events: u64,
    sent: u64,
    accepted: u64,
    bytes: u64,
}

/// Whether agent `agent` holds every neighbour's prediction stamped `t` (or later).
fn has_all(agent: &mut Agent, neighbours: usize, t: f64, dt: f64) -> bool {
    (0..neighbours).all(|m| {
        agent
            .local_mut()
            .prediction_at_mut(m)
            .is_some_and(|p| p.received() > 0 && p.stamp() >= t - 0.5 * dt)
    })
}

/// Every agent of `problem` on a thread with its own solver, plant and zenoh session for
/// `duration` seconds of simulated time (module documentation).
pub fn over_zenoh(
    problem: &Problem,
    settings: Settings,
    duration: f64,
    schedule: &[ParamStep],
    options: &Options,
) -> Result<ZenohRun, String> {
    let n = problem.agents.len();
    let endpoint = format!("tcp/127.0.0.1:{}", options.port);
    let router = open(&Endpoints {
        mode: "router".into(),
        listen: vec![endpoint.clone()],
        ..Endpoints::default()
    })?;
    let client = Endpoints {
        mode: "client".into(),
        connect: vec![endpoint],
        ..Endpoints::default()
    };
    let steps = (duration / settings.dt).round() as usize;
    let dt = settings.dt;
    let ready = AtomicUsize::new(0);
    let failed = AtomicUsize::new(0);
    let before = Barrier::new(n);
    let after = Barrier::new(n);
    let setup_start = Instant::now();
    let setup_done = std::sync::OnceLock::new();

    let outs: Vec<Result<AgentOut, String>> = std::thread::scope(|scope| {
        let handles: Vec<_> = problem
            .agents
            .iter()
            .map(|spec| {
                let (client, ready, failed, before, after, setup_done) =
                    (&client, &ready, &failed, &before, &after, &setup_done);
                std::thread::Builder::new()
                    .name(format!("denmpc-agent-{}", spec.name))
                    .spawn_scoped(scope, move || {
                        agent_thread(
                            problem,
                            &spec.name,
                            settings,
                            steps,
                            schedule,
                            options,
                            client,
                            (ready, failed, before, after),
                            || {
                                let _ = setup_done.set(setup_start.elapsed());
                            },
                        )
                    })
                    .map_err(|e| e.to_string())
            })
            .collect();
        handles
            .into_iter()
            .map(|h| match h {
                Ok(h) => h
                    .join()
                    .unwrap_or_else(|_| Err("an agent thread panicked".to_owned())),
                Err(e) => Err(e),
            })
            .collect()
    });
    drop(router);
    let setup = setup_done.get().copied().unwrap_or_default();
    let wall = setup_start.elapsed().saturating_sub(setup);
    // The first agent's own error, not the others' stopping because of it.
    if let Some(e) = outs
        .iter()
        .filter_map(|o| o.as_ref().err())
        .find(|e| *e != OTHER_FAILED)
        .or_else(|| outs.iter().find_map(|o| o.as_ref().err()))
    {
        return Err(e.clone());
    }
    let outs: Vec<AgentOut> = outs.into_iter().filter_map(Result::ok).collect();

    let mut z = ZenohRun {
        setup,
        wall,
        ..ZenohRun::default()
    };
    for k in 0..steps {
        z.run.t.push(k as f64 * dt);
        z.run
            .x
            .push(outs.iter().flat_map(|o| o.x[k].clone()).collect());
        z.run
            .u
            .push(outs.iter().flat_map(|o| o.u[k].clone()).collect());
        for o in &outs {
            z.run.update.push(o.update[k]);
        }
    }
    for o in &outs {
        z.agent_mean_us.push(crate::compare::mean_us(&o.update));
        z.agent_allocations.push(o.allocations);
        z.run.allocations += o.allocations;
        z.missed += o.missed;
        z.rejected += o.rejected;
        z.membership_events += o.membership_events;
        z.sent += o.sent;
        z.accepted += o.accepted;
    }
    z.bytes_per_message = outs.first().map_or(0, |o| o.bytes);
    Ok(z)
}

/// Shared by the agent threads: agents ready, agents failed, the two barriers.
type Shared<'a> = (&'a AtomicUsize, &'a AtomicUsize, &'a Barrier, &'a Barrier);

/// One agent: set up its controller, plant and exchange, wait until it holds every
/// neighbour's first prediction (re-publishing its own), then the intervals.
fn agent_thread(
    problem: &Problem,
    name: &str,
    settings: Settings,
    steps: usize,
    schedule: &[ParamStep],
    options: &Options,
    client: &Endpoints,
    (ready, failed, before, after): Shared<'_>,
    on_setup: impl Fn(),
) -> Result<AgentOut, String> {
    let n = problem.agents.len();
    // A failing agent must not leave the others waiting at a barrier: it still passes them
    // (stepping nothing) and the run reports its error.
    let mut result = setup_agent(problem, name, settings, options, client);
    let deadline = Instant::now() + options.setup_deadline;
    if let Ok((agent, exchange, _, _)) = &mut result {
        let k = agent.local().neighbours().count();
        let mut mine = false;
        loop {
            exchange.publish(agent.publication());
            std::thread::sleep(Duration::from_millis(20));
            while exchange.poll().is_some() {}
            exchange.take(agent.local_mut());
            if !mine && has_all(agent, k, 0.0, settings.dt) {
                mine = true;
                ready.fetch_add(1, Ordering::SeqCst);
            }
            if ready.load(Ordering::SeqCst) >= n || failed.load(Ordering::SeqCst) > 0 {
                break;
            }
            if Instant::now() > deadline {
                result = Err(format!(
                    "{name}: the agents did not see each other's first predictions within {:?}",
                    options.setup_deadline
                ));
                break;
            }
        }
    }
    if result.is_err() {
        // Out of the set-up loop for the others too.
        failed.fetch_add(1, Ordering::SeqCst);
    }
    before.wait();
    on_setup();
    if failed.load(Ordering::SeqCst) > 0 {
        return result.and(Err(OTHER_FAILED.to_owned()));
    }
    let (mut agent, mut exchange, mut plant, mut x) = result?;
    let neighbours = agent.local().neighbours().count();
    let mut out = AgentOut {
        x: Vec::with_capacity(steps),
        u: Vec::with_capacity(steps),
        update: Vec::with_capacity(steps),
        allocations: 0,
        missed: 0,
        rejected: 0,
        membership_events: 0,
        sent: 0,
        accepted: 0,
        bytes: 0,
    };
    let nx = x.len();
    let nu = agent.control().len();
    // Preallocated records: the interval itself must not allocate.
    let mut xs = vec![0.0; steps * nx];
    let mut us = vec![0.0; steps * nu];
    let mut error = None;
    let mut failing = false;
    for k in 0..steps {
        let t = k as f64 * settings.dt;
        let mut event = false;
        // Another agent failed: its predictions will not come; stop waiting for them.
        if error.is_none() && failed.load(Ordering::SeqCst) > 0 {
            error = Some(OTHER_FAILED.to_owned());
        }
        if error.is_none() {
            for step in schedule
                .iter()
                .filter(|s| s.agent == name && applies_at(s, t, settings.dt))
            {
                if let Err(e) = agent.local_mut().set_param(name, step.param, &step.values) {
                    error = Some(format!("{name}: parameter change: {e}"));
                }
                event = true;
            }
        }
        let a0 = allocations();
        let mut elapsed = Duration::ZERO;
        if error.is_none() {
            // The neighbours' predictions of the last interval (stamped t).
            let wait = Instant::now() + options.deadline;
            loop {
                while let Some(m) = exchange.poll() {
                    match m {
                        Membership::Rejected { .. } => out.rejected += 1,
                        Membership::Join { .. } | Membership::Leave { .. } => {
                            out.membership_events += 1
                        }
                    }
                }
                exchange.take(agent.local_mut());
                if has_all(&mut agent, neighbours, t, settings.dt) {
                    break;
                }
                if Instant::now() > wait {
                    out.missed += 1;
                    break;
                }
                std::thread::yield_now();
            }
        }
        before.wait();
        if error.is_none() {
            agent.refresh(t);
            match agent.step(t, &x) {
                Ok(info) => {
                    elapsed = info.elapsed;
                    if let Err(e) = plant.step(t, agent.control(), settings.dt) {
                        error = Some(format!("{name}: plant: {e}"));
                    }
                    x.copy_from_slice(plant.state());
                    exchange.publish(agent.publication());
                }
                Err(e) => error = Some(format!("{name}: update at t = {t}: {e}")),
            }
            xs[k * nx..(k + 1) * nx].copy_from_slice(&x);
            us[k * nu..(k + 1) * nu].copy_from_slice(agent.control());
        }
        if k > 0 && !event {
            out.allocations += allocations() - a0;
        }
        out.update.push(elapsed);
        if error.is_some() && !failing {
            failing = true;
            failed.fetch_add(1, Ordering::SeqCst);
        }
        after.wait();
    }
    if let Some(e) = error {
        return Err(e);
    }
    for k in 0..steps {
        out.x.push(xs[k * nx..(k + 1) * nx].to_vec());
        out.u.push(us[k * nu..(k + 1) * nu].to_vec());
    }
    let c = exchange.counters();
    out.sent = c.sent.load(Ordering::Relaxed);
    out.accepted = c.accepted.load(Ordering::Relaxed);
    out.bytes = c.last_bytes.load(Ordering::Relaxed);
    Ok(out)
}

type Set = (Agent, Exchange, Plant, Vec<f64>);

fn setup_agent(
    problem: &Problem,
    name: &str,
    settings: Settings,
    options: &Options,
    client: &Endpoints,
) -> Result<Set, String> {
    let spec = problem
        .agent(name)
        .ok_or_else(|| format!("no agent {name}"))?;
    let local = problem
        .local(name, settings.stages)
        .map_err(|e| e.to_string())?;
    let mut agent = Agent::new(local, settings)?;
    agent
        .initialize(0.0, &spec.x0)
        .map_err(|e| format!("{name}: {e}"))?;
    let agent_type = (spec.make)().info().name;
    let session = open(client)?;
    let mut exchange = Exchange::new(
        session,
        &options.group,
        name,
        agent_type,
        agent.publication(),
    )?;
    {
        let local = agent.local();
        let list: Vec<(&str, &denmpc::local::Prediction, &str)> = local
            .neighbours()
            .filter_map(|m| {
                Some((
                    m,
                    local.prediction(m)?,
                    local.neighbour_type(m).map(|i| i.name)?,
                ))
            })
            .collect();
        let publication = agent.publication().clone();
        exchange.reshape(list.into_iter(), &publication);
    }
    let plant = Plant::new((spec.make)(), &spec.x0)
        .and_then(|p| p.with_params(&spec.params))
        .map_err(|e| e.to_string())?;
    Ok((agent, exchange, plant, spec.x0.clone()))
}
