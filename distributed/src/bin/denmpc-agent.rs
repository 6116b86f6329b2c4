//! `denmpc-agent`: one agent of a distributed DENMPC group in its own process, with its
//! simulated robot in the same process, exchanging predictions over zenoh; or a zenoh router
//! (`denmpc-agent router`) to join agents across networks.
//!
//! ```text
//! denmpc-agent router --listen tcp/0.0.0.0:7447
//! denmpc-agent run --group demo --agent uav1 --scenario runtime-formation \
//!     --mode client --connect tcp/127.0.0.1:7447 --duration 20
//! ```
//!
//! Every second it prints a status line; at the end a `summary` line with the final state,
//! the closest distance to any neighbour seen (from their predictions), the membership
//! events and the rejected payloads. Exit status 0 when the run completed.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::{Parser, Subcommand};
use denmpc::ComponentInfo;
use denmpc::sim::Plant;
use denmpc_distributed::agent::Agent;
use denmpc_distributed::membership::{CouplingRule, Staleness};
use denmpc_distributed::node::Node;
use denmpc_distributed::problem::Problem;
use denmpc_distributed::scenarios::{runtime_formation, swarm};
use denmpc_distributed::transport::{Endpoints, Exchange, group_time, open};

#[derive(Parser)]
#[command(
    name = "denmpc-agent",
    about = "One agent of a distributed DENMPC group over zenoh"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(clap::Args, Clone)]
struct Net {
    /// zenoh mode: peer, client (through a router) or router.
    #[arg(long, default_value = "peer")]
    mode: String,
    /// Endpoints to connect to (repeatable), e.g. tcp/127.0.0.1:7447.
    #[arg(long)]
    connect: Vec<String>,
    /// Endpoints to listen on (repeatable).
    #[arg(long)]
    listen: Vec<String>,
    /// Multicast scouting (peers finding each other on a LAN without endpoints).
    #[arg(long)]
    multicast: bool,
    /// zenoh link lease [ms]: a killed peer's token disappears after about this long.
    #[arg(long)]
    lease_ms: Option<u64>,
}

impl Net {
    fn endpoints(&self) -> Endpoints {
        Endpoints {
            mode: self.mode.clone(),
            connect: self.connect.clone(),
            listen: self.listen.clone(),
            multicast: self.multicast,
            lease_ms: self.lease_ms,
        }
    }
}

#[derive(Subcommand)]
enum Command {
    /// Run one agent.
    Run {
        /// Group name (agents of one group see each other).
        #[arg(long)]
        group: String,
        /// This agent's name in the scenario (uav1, uav2, ...).
        #[arg(long)]
        agent: String,
        /// runtime-formation (uav1..uav3) or swarm:N (uav1..uavN).
        #[arg(long, default_value = "runtime-formation")]
        scenario: String,
        /// Start position x,y,z instead of the scenario's.
        #[arg(long, value_delimiter = ',')]
        start: Option<Vec<f64>>,
        /// Run time [s].
        #[arg(long, default_value_t = 20.0)]
        duration: f64,
        /// A neighbour is stale after this age of its prediction [s].
        #[arg(long, default_value_t = 0.1)]
        stale_after: f64,
        /// A neighbour is held where it was last predicted after this age [s].
        #[arg(long, default_value_t = 0.5)]
        hold: f64,
        /// Hold the robot where it is until these agents (comma-separated or repeated) have
        /// joined with a prediction; only then does it move and --duration start. Agents
        /// that start inside each other's collision distance need this: one that moves before
        /// it knows its neighbour can push the group into another formation.
        #[arg(long, value_delimiter = ',')]
        wait_for: Vec<String>,
        /// Give up (exit status 1, the robot never moved) when --wait-for is not met within
        /// this time [s].
        #[arg(long, default_value_t = 10.0)]
        wait_timeout: f64,
        #[command(flatten)]
        net: Net,
    },
    /// Run a zenoh router until killed (or for --duration seconds).
    Router {
        /// Run time [s] (0: until killed).
        #[arg(long, default_value_t = 0.0)]
        duration: f64,
        #[command(flatten)]
        net: Net,
    },
}

/// runtime-formation's solver settings (also the swarm's).
use denmpc_distributed::scenarios::formation_settings as settings;

fn scenario(name: &str) -> Result<Problem, String> {
    if name == "runtime-formation" {
        return Ok(runtime_formation());
    }
    if let Some(n) = name.strip_prefix("swarm:") {
        let n: usize = n
            .parse()
            .map_err(|_| format!("bad agent count in {name}"))?;
        return Ok(swarm(n));
    }
    Err(format!(
        "unknown scenario {name} (runtime-formation, swarm:N)"
    ))
}

/// When the robot may move: once every agent in `names` has joined with a prediction.
struct StartGate {
    names: Vec<String>,
    timeout: f64,
}

impl StartGate {
    /// The agents of `names` this node does not yet know with a prediction.
    fn missing<'a>(&'a self, node: &'a Node) -> impl Iterator<Item = &'a str> + 'a {
        let local = node.agent.local();
        self.names
            .iter()
            .map(String::as_str)
            .filter(move |n| local.prediction(n).is_none())
    }
}

#[allow(clippy::too_many_arguments)]
fn run(
    group: &str,
    name: &str,
    scenario_name: &str,
    start: Option<Vec<f64>>,
    duration: f64,
    staleness: Staleness,
    gate: StartGate,
    net: &Net,
) -> Result<(), String> {
    if let Some(n) = gate.names.iter().find(|n| n.as_str() == name) {
        return Err(format!("--wait-for names this agent itself ({n})"));
    }
    let problem = scenario(scenario_name)?;
    if let Some(n) = gate.names.iter().find(|n| problem.agent(n).is_none()) {
        return Err(format!("--wait-for {n}: no agent {n} in {scenario_name}"));
    }
    let spec = problem
        .agent(name)
        .ok_or_else(|| format!("no agent {name} in {scenario_name}"))?
        .clone();
    let mut x = spec.x0.clone();
    if let Some(s) = start {
        for (k, v) in s.iter().enumerate().take(3) {
            x[k] = *v;
        }
    }
    // Alone at first: neighbours join when their tokens and predictions arrive, with the
    // scenario's couplings as rules.
    let mut local =
        denmpc::local::LocalProblem::new((spec.make)(), name, Some(spec.params.clone()))
            .map_err(|e| e.to_string())?;
    for (make, p) in &spec.constraints {
        local
            .add_constraint(make(), None, Some(p.clone()))
            .map_err(|e| e.to_string())?;
    }
    let info: &'static ComponentInfo = local
        .composition()
        .info(local.own())
        .map_err(|e| e.to_string())?;
    let s = settings();
    let mut agent = Agent::new(local, s)?;
    let rules: Vec<CouplingRule> = problem
        .couplings
        .first()
        .map(|c| CouplingRule {
            coupling: c.make,
            params: c.params.clone(),
            types: None,
            radius: None,
            position: CouplingRule::XYZ,
            acting_on_i_only: c.acting_on_i_only,
        })
        .into_iter()
        .collect();
    agent.set_rules(rules).map_err(|e| e.to_string())?;
    agent.set_staleness(staleness);
    let t0 = group_time();
    agent.initialize(t0, &x).map_err(|e| e.to_string())?;
    let session = open(&net.endpoints())?;
    let exchange = Exchange::new(session, group, name, info.name, agent.publication())?;
    let mut node = Node::new(agent, exchange, vec![info]);
    let mut plant = Plant::new((spec.make)(), &x)
        .and_then(|p| p.with_params(&spec.params))
        .map_err(|e| e.to_string())?;

    let dt = s.dt;
    let mut wall = Instant::now();
    let mut next = wall;
    // Until the gate opens the robot holds still (the plant is not stepped) while the node
    // publishes, receives and lets neighbours join; the run's duration starts at the opening.
    let mut waiting = !gate.names.is_empty();
    let mut t_prev = t0;
    let mut last_status = 0.0;
    let (mut min_d, mut overruns, mut intervals, mut events) = (f64::INFINITY, 0u64, 0u64, 0usize);
    let mut update_sum = 0.0;
    let mut nb = vec![0.0; x.len()];
    while waiting || wall.elapsed().as_secs_f64() < duration {
        let t = group_time().max(t_prev + 1e-6);
        let i = node.interval(t, &x)?;
        intervals += 1;
        events += i.events;
        update_sum += i.update_s;
        if waiting {
            let missing: Vec<&str> = gate.missing(&node).collect();
            if missing.is_empty() {
                waiting = false;
                println!(
                    "start agent={name} waited={:.2} for={}",
                    wall.elapsed().as_secs_f64(),
                    gate.names.join(",")
                );
                wall = Instant::now();
                last_status = 0.0;
            } else if wall.elapsed().as_secs_f64() > gate.timeout {
                return Err(format!(
                    "{} did not join within --wait-timeout {} s; the robot did not move",
                    missing.join(","),
                    gate.timeout
                ));
            }
        } else {
            // The plant over the real interval until the next tick.
            plant
                .step(t, node.agent.control(), dt)
                .map_err(|e| e.to_string())?;
            x.copy_from_slice(plant.state());
        }
        t_prev = t;
        for n in node.agent.local().neighbours() {
            if let Some(p) = node.agent.local().prediction(n) {
                p.sample_states(t, &mut nb);
                let d = ((x[0] - nb[0]).powi(2) + (x[1] - nb[1]).powi(2) + (x[2] - nb[2]).powi(2))
                    .sqrt();
                min_d = min_d.min(d);
            }
        }
        let el = wall.elapsed().as_secs_f64();
        if el - last_status >= 1.0 {
            last_status = el;
            let neighbours: Vec<&str> = node.agent.local().neighbours().collect();
            println!(
                "status agent={name} t={el:.1} x={:.3} y={:.3} z={:.3} neighbours={} stale={} held={} rejected={} f={:.2e} update_us={:.0}",
                x[0],
                x[1],
                x[2],
                neighbours.join(","),
                i.freshness.stale,
                i.freshness.held,
                node.rejected,
                i.f_norm,
                i.update_s * 1e6
            );
        }
        next += Duration::from_secs_f64(dt);
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        } else {
            overruns += 1;
            next = now;
        }
    }
    for l in &node.log {
        println!("event agent={name} {l}");
    }
    if let Some((from, e)) = &node.last_rejected {
        println!("rejected agent={name} last from {from}: {e}");
    }
    let c = node.exchange.counters();
    let ld = std::sync::atomic::Ordering::Relaxed;
    println!(
        "summary agent={name} x={:.4} y={:.4} z={:.4} min_distance={:.4} neighbours={} events={events} rejected={} sent={} received={} bytes={} intervals={intervals} overruns={overruns} mean_update_us={:.1}",
        x[0],
        x[1],
        x[2],
        min_d,
        node.agent
            .local()
            .neighbours()
            .collect::<Vec<_>>()
            .join(","),
        node.rejected,
        c.sent.load(ld),
        c.accepted.load(ld),
        c.last_bytes.load(ld),
        update_sum / intervals.max(1) as f64 * 1e6
    );
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match cli.command {
        Command::Run {
            group,
            agent,
            scenario,
            start,
            duration,
            stale_after,
            hold,
            wait_for,
            wait_timeout,
            net,
        } => run(
            &group,
            &agent,
            &scenario,
            start,
            duration,
            Staleness { stale_after, hold },
            StartGate {
                names: wait_for,
                timeout: wait_timeout,
            },
            &net,
        ),
        Command::Router { duration, net } => {
            let mut e = net.endpoints();
            e.mode = "router".into();
            open(&e).map(|s| {
                println!("router listening on {:?}", e.listen);
                if duration > 0.0 {
                    std::thread::sleep(Duration::from_secs_f64(duration));
                } else {
                    loop {
                        std::thread::sleep(Duration::from_secs(3600));
                    }
                }
                drop(s);
            })
        }
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("denmpc-agent: {e}");
            ExitCode::FAILURE
        }
    }
}
