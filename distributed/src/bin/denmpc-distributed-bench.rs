//! `denmpc-distributed-bench`: the figures of distributed DENMPC, measured in one process
//! (build with `--release`):
//!
//! - `scale`: per-agent update time of the distributed swarm (all pairs; couplings within a
//!   radius with every neighbour in the local problems, and with the uncoupled ones parked)
//!   beside the central update time of the same swarm, n = 4 .. 64; payload bytes and
//!   messages per second; closed-loop cost and minimum distance;
//! - `allpairs`: central and all-pairs only, with GMRES iterations per update (and the
//!   closed-loop states written to a file, to compare builds);
//! - `effects`: runtime-formation distributed with predictions delayed by one interval
//!   (10 ms) and with one agent's clock 5 ms ahead, against the central run;
//! - `reshape [events] [n,n,..]` (feature `zenoh`): the cost of a radius event in agent 1's
//!   node of the swarm (radius 2.5 m, uncoupled neighbours parked, every other agent a
//!   neighbour with an inbox): the agent's part (couplings, warm start) and the exchange's
//!   reshape, keeping the inboxes that still fit against rebuilding every one (as before
//!   session 8), alternating in one run;
//! - `equivalence [formation,n,..] [memory,..] [damping,..] [restart]`: rounds of the
//!   fixed-time exchange to 1e-6 of the central solution, plain, relaxed and
//!   Anderson-accelerated (per agent and global, every memory given; default 3); with a third
//!   list, plain and Gauss-Seidel damped by each weight given instead (e.g.
//!   `equivalence 32 - 0.5,0.3`); a fourth argument sets Anderson's restart factor (default 1:
//!   restart when the residual grows; `never`), e.g. `equivalence 8,32 5,20,40 - never`;
//! - `running [formation,n,nj,..] [seconds,..]`: the same rounds from the real-time central
//!   closed loop after each number of seconds (plain and Gauss-Seidel), the start a running
//!   exchange has;
//! - `round-map [formation,n,nj,..] [seconds]`: the plain exchange's round map at the
//!   running reference, its Jacobian measured column by column (one round per entry of `U`),
//!   and its spectral radius beside `curvature`'s prediction;
//! - `curvature [formation,n,..]`: the eigenvalues of the central problem's reduced Hessian
//!   at the solutions the equivalence compares with (a saddle point of the cost cannot
//!   attract an exchange of best responses).
//!
//! The per-agent time is measured with the agents stepping one after another in one thread
//! (the cost of an agent on a core of its own); messages are counted, not sent.

use denmpc::alloc_counter::CountingAllocator;
use denmpc::local::Relaxation;
use denmpc_distributed::compare::{
    Exchange, central, cost, distributed, final_gap, mean_us, min_distance,
};
use denmpc_distributed::curvature::Curvature;
use denmpc_distributed::fixed_time::Grid;
use denmpc_distributed::jacobi::{
    Anderson, Central, Exchange as Rounds, Jacobi, Reference, Start, advanced, equivalence,
    equivalence_to, running,
};
use denmpc_distributed::payload::encode;
use denmpc_distributed::problem::Problem;
use denmpc_distributed::scenarios::{
    collision_avoidance_rule, jittered_swarm, runtime_formation, swarm,
};

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

/// runtime-formation's solver settings (also the swarm's).
use denmpc_distributed::scenarios::formation_settings as settings;

fn p99(v: &[std::time::Duration]) -> f64 {
    let mut s: Vec<f64> = v.iter().map(|d| d.as_secs_f64() * 1e6).collect();
    s.sort_by(f64::total_cmp);
    s.get(((s.len() as f64) * 0.99) as usize)
        .copied()
        .unwrap_or(f64::NAN)
}

fn scale(sizes: &[usize], duration: f64, radius: f64) -> Result<(), String> {
    let s = settings();
    println!(
        "| n | couplings | central mean µs | agent mean µs (all pairs) | agent p99 µs (all pairs) | central / agent (all pairs) | agent mean µs (radius {radius} m, every neighbour placed) | agent mean µs (radius {radius} m, uncoupled parked) | agent p99 µs (parked) | central / agent (parked) | couplings per agent (parked, end) | placed neighbours per agent (parked, end) | radius events (parked) | max state gap parked vs placed | bytes per message | messages/s received per agent | cost central | cost all pairs | cost parked | min distance central | min distance all pairs | min distance parked | allocations (central / all pairs / placed / parked) |"
    );
    println!(
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for &n in sizes {
        let p = swarm(n);
        let c = central(&p, s, duration)?;
        let d = distributed(&p, s, duration, &Exchange::default())?;
        let rules = vec![collision_avoidance_rule(Some(radius))];
        let radius_run = |keep_uncoupled: bool| {
            distributed(
                &p,
                s,
                duration,
                &Exchange {
                    rules: Some(rules.clone()),
                    keep_uncoupled,
                    ..Exchange::default()
                },
            )
        };
        let placed = radius_run(true)?;
        let r = radius_run(false)?;
        // One agent's payload: every agent publishes one per interval to n - 1 receivers.
        let lp = p
            .local(&p.agents[0].name, s.stages)
            .map_err(|e| e.to_string())?;
        let mut bytes = Vec::new();
        encode(
            &p.agents[0].name,
            "Rhmy",
            1,
            1,
            &lp.new_publication(s.stages),
            &mut bytes,
        );
        let (cm, am, rm) = (mean_us(&c.update), mean_us(&d.update), mean_us(&r.update));
        let per_agent = |f: fn(&(usize, usize)) -> usize| {
            r.structure.iter().map(f).sum::<usize>() as f64 / n as f64
        };
        // Parking leaves out only what no coupling reads: the closed loops should agree.
        let gap =
            r.x.iter()
                .zip(&placed.x)
                .flat_map(|(a, b)| a.iter().zip(b).map(|(p, q)| (p - q).abs()))
                .fold(0.0f64, f64::max);
        println!(
            "| {n} | {} | {cm:.1} | {am:.1} | {:.1} | {:.2} | {:.1} | {rm:.1} | {:.1} | {:.2} | {:.1} | {:.1} | {} | {gap:.1e} | {} | {} | {:.2} | {:.2} | {:.2} | {:.3} | {:.3} | {:.3} | {} / {} / {} / {} |",
            n * (n - 1) / 2,
            p99(&d.update),
            cm / am,
            mean_us(&placed.update),
            p99(&r.update),
            cm / rm,
            per_agent(|s| s.0),
            per_agent(|s| s.1),
            r.radius_events,
            bytes.len(),
            (n - 1) * 100,
            cost(&p, &c, s.dt)?,
            cost(&p, &d, s.dt)?,
            cost(&p, &r, s.dt)?,
            min_distance(&p, &c),
            min_distance(&p, &d),
            min_distance(&p, &r),
            c.allocations,
            d.allocations,
            placed.allocations,
            r.allocations,
        );
    }
    Ok(())
}

/// Central and all-pairs distributed only (the `scale` table's first columns, quicker to
/// profile and to compare builds): update times, GMRES iterations per update, and with
/// `states` the all-pairs closed-loop states, one interval a line at full precision, written to
/// `<states>-<n>.txt` (to compare two builds' closed loops).
fn all_pairs(sizes: &[usize], duration: f64, states: Option<&str>) -> Result<(), String> {
    let s = settings();
    println!(
        "| n | central mean µs | agent mean µs (all pairs) | central / agent | GMRES iterations per update (central / agent) | cost central | cost all pairs | allocations (central / all pairs) |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let mean = |v: &[usize]| v.iter().sum::<usize>() as f64 / v.len().max(1) as f64;
    for &n in sizes {
        let p = swarm(n);
        let c = central(&p, s, duration)?;
        let d = distributed(&p, s, duration, &Exchange::default())?;
        let (cm, am) = (mean_us(&c.update), mean_us(&d.update));
        println!(
            "| {n} | {cm:.1} | {am:.1} | {:.2} | {:.2} / {:.2} | {:.4} | {:.4} | {} / {} |",
            cm / am,
            mean(&c.gmres_iterations),
            mean(&d.gmres_iterations),
            cost(&p, &c, s.dt)?,
            cost(&p, &d, s.dt)?,
            c.allocations,
            d.allocations,
        );
        if let Some(stem) = states {
            let text: String =
                d.x.iter()
                    .map(|x| {
                        let line: Vec<String> = x.iter().map(|v| format!("{v:e}")).collect();
                        line.join(" ") + "\n"
                    })
                    .collect();
            std::fs::write(format!("{stem}-{n}.txt"), text).map_err(|e| e.to_string())?;
        }
    }
    Ok(())
}

fn effects(duration: f64) -> Result<(), String> {
    let s = settings();
    let p = runtime_formation();
    let c = central(&p, s, duration)?;
    let jc = cost(&p, &c, s.dt)?;
    println!(
        "| runtime-formation, {duration} s | final positions vs central [m] | cost | cost vs central | min distance [m] |"
    );
    println!("|---|---|---|---|---|");
    println!(
        "| central | 0 | {jc:.3} | - | {:.4} |",
        min_distance(&p, &c)
    );
    for (label, ex) in [
        (
            "distributed, next interval (lag 10 ms)",
            Exchange::default(),
        ),
        (
            "distributed, delayed one more interval (+10 ms)",
            Exchange {
                delay: 1,
                ..Exchange::default()
            },
        ),
        (
            "distributed, uav1's clock 5 ms ahead",
            Exchange {
                clock_offset: vec![0.005, 0.0, 0.0],
                ..Exchange::default()
            },
        ),
    ] {
        let d = distributed(&p, s, duration, &ex)?;
        let jd = cost(&p, &d, s.dt)?;
        println!(
            "| {label} | {:.2e} | {jd:.3} | {:+.3} % | {:.4} |",
            final_gap(&p, &c, &d),
            100.0 * (jd - jc) / jc,
            min_distance(&p, &d)
        );
    }
    Ok(())
}

/// The equivalence bench's problems by name: `formation` (runtime-formation) or a swarm size.
fn equivalence_problem(name: &str) -> Result<(String, Problem), String> {
    match name {
        "formation" => Ok(("runtime-formation (3)".into(), runtime_formation())),
        n if n.ends_with('j') => n[..n.len() - 1]
            .parse()
            .map(|n: usize| (format!("swarm {n}, jittered"), jittered_swarm(n, 0.3)))
            .map_err(|_| format!("unknown problem {n}: formation, a swarm size, or one with j")),
        n => n
            .parse()
            .map(|n: usize| (format!("swarm {n}"), swarm(n)))
            .map_err(|_| format!("unknown problem {n}: formation, a swarm size, or one with j")),
    }
}

/// Rounds to 1e-6 of every problem in `names`, cold and from the previous interval, under
/// plain Jacobi, state relaxation 0.9, Gauss-Seidel (plain and relaxed), and Anderson per agent and global of every memory in
/// `memories`; then, for the problems where an exchange ended elsewhere, the central `||F||`
/// there and the rounds to the central solution found from there.
///
/// `damping` (the states' and multipliers' weight of the received values) replaces the
/// fixed list by plain and Gauss-Seidel exchanges damped by every weight given.
///
/// `restart` is the Anderson exchanges' restart factor ([`Anderson::restart`]; infinite: never).
fn equivalences(
    names: &[&str],
    memories: &[usize],
    damping: &[f64],
    restart: f64,
) -> Result<(), String> {
    let grid = Grid {
        t: 0.0,
        dtau: 0.3,
        stages: 10,
    };
    const ROUNDS: usize = 40;
    let mut exchanges = if damping.is_empty() {
        vec![
            Rounds::from(Relaxation::NONE),
            Rounds::from(Relaxation {
                states: 0.9,
                multipliers: 1.0,
            }),
            Rounds::Sequential(Relaxation::NONE),
            Rounds::Sequential(Relaxation {
                states: 0.9,
                multipliers: 1.0,
            }),
        ]
    } else {
        let weight = |w: f64| Relaxation {
            states: w,
            multipliers: w,
        };
        let plain = damping.iter().map(|&w| Rounds::from(weight(w)));
        let sequential = damping.iter().map(|&w| Rounds::Sequential(weight(w)));
        plain.chain(sequential).collect()
    };
    let restarted = |a: Anderson| Rounds::Anderson(Anderson { restart, ..a });
    for &m in memories {
        exchanges.push(restarted(Anderson::per_agent(m)));
    }
    for &m in memories {
        exchanges.push(restarted(Anderson::global(m)));
    }
    println!(
        "| problem | start | exchange | rounds to 1e-6 | last dU | last dX | central ||F|| at the last round |"
    );
    println!("|---|---|---|---|---|---|---|");
    let mut elsewhere = Vec::new();
    for name in names {
        let (label, p) = equivalence_problem(name)?;
        for start in [Start::Cold, Start::Previous { dt: 0.1 }] {
            for &ex in &exchanges {
                let e = equivalence(&p, grid, start, ex, 1e-6, ROUNDS, 400)?;
                let last = e
                    .rounds
                    .last()
                    .copied()
                    .unwrap_or((f64::NAN, f64::NAN, f64::NAN));
                println!(
                    "| {label} | {start:?} | {ex} | {} | {:.1e} | {:.1e} | {:.1e} |",
                    e.rounds_needed
                        .map_or(format!("> {ROUNDS}"), |r| r.to_string()),
                    last.0,
                    last.1,
                    e.central_f_last
                );
                if e.rounds_needed.is_none() {
                    elsewhere.push((label.clone(), p.clone(), start, ex));
                }
            }
        }
    }
    // Is the central solution an attracting fixed point of the plain exchange? Started from
    // it with the plants moved by a small dt, the exchange should stay within about that
    // perturbation.
    let mut perturbed = Vec::new();
    for name in names {
        let (label, p) = equivalence_problem(name)?;
        for dt in [1e-3, 1e-2] {
            let e = equivalence(
                &p,
                grid,
                Start::Previous { dt },
                Relaxation::NONE,
                1e-6,
                ROUNDS,
                400,
            )?;
            perturbed.push((label.clone(), dt, e));
        }
    }
    println!();
    println!("The plain exchange from the central solution moved by dt (round: rel. dU):");
    println!();
    println!(
        "| problem | dt | round 1 | round 5 | round 10 | round 20 | round 40 | rounds to 1e-6 |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for (label, dt, e) in perturbed {
        let at = |r: usize| {
            e.rounds
                .get(r - 1)
                .map_or("-".to_owned(), |x| format!("{:.1e}", x.0))
        };
        println!(
            "| {label} | {dt} | {} | {} | {} | {} | {} | {} |",
            at(1),
            at(5),
            at(10),
            at(20),
            at(40),
            e.rounds_needed
                .map_or(format!("> {ROUNDS}"), |r| r.to_string())
        );
    }
    if elsewhere.is_empty() {
        return Ok(());
    }
    println!();
    println!(
        "Against the central solution Newton finds from the exchange's point after {ROUNDS} rounds:"
    );
    println!();
    println!(
        "| problem | start | exchange | that solution vs the start's (rel. dU) | rounds to 1e-6 of it | last dU | last dX |"
    );
    println!("|---|---|---|---|---|---|---|");
    for (label, p, start, ex) in elsewhere {
        let r = equivalence_to(&p, grid, start, ex, 1e-6, ROUNDS, 400, Reference::Limit);
        match r {
            Ok(e) => {
                let last = e
                    .rounds
                    .get(e.rounds_needed.unwrap_or(ROUNDS).saturating_sub(1))
                    .copied()
                    .unwrap_or((f64::NAN, f64::NAN, f64::NAN));
                println!(
                    "| {label} | {start:?} | {ex} | {:.1e} | {} | {:.1e} | {:.1e} |",
                    e.reference_gap,
                    e.rounds_needed
                        .map_or(format!("> {ROUNDS}"), |r| r.to_string()),
                    last.0,
                    last.1
                );
            }
            Err(err) => println!("| {label} | {start:?} | {ex} | {err} | | | |"),
        }
    }
    Ok(())
}

/// `reshape`: per swarm size, `events` radius events each way (module documentation).
#[cfg(feature = "zenoh")]
fn reshape(sizes: &[usize], events: usize) -> Result<(), String> {
    use denmpc::alloc_counter::allocations;
    use denmpc::local::LocalProblem;
    use denmpc_distributed::agent::Agent;
    use denmpc_distributed::node::Node;
    use denmpc_distributed::transport::{Endpoints, Exchange, open};
    use std::time::Instant;

    let s = settings();
    println!(
        "| n | inboxes | agent part µs (median) | agent part allocations | reshape µs, kept (median) | reshape µs, every inbox rebuilt (median) | rebuilt / kept | reshape allocations, kept | reshape allocations, every inbox rebuilt |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for &n in sizes {
        let p = swarm(n);
        let me = &p.agents[0];
        let mut local = LocalProblem::new((me.make)(), &me.name, Some(me.params.clone()))
            .map_err(|e| e.to_string())?;
        for (make, q) in &me.constraints {
            local
                .add_constraint(make(), None, Some(q.clone()))
                .map_err(|e| e.to_string())?;
        }
        let info = local
            .composition()
            .info(local.own())
            .map_err(|e| e.to_string())?;
        let mut agent = Agent::new(local, s)?;
        agent
            .set_rules(vec![collision_avoidance_rule(Some(2.5))])
            .map_err(|e| e.to_string())?;
        agent.initialize(0.0, &me.x0).map_err(|e| e.to_string())?;
        let session = open(&Endpoints::default())?;
        let group = format!("reshape{}-{n}", std::process::id());
        let exchange = Exchange::new(session, &group, &me.name, info.name, agent.publication())?;
        let mut node = Node::new(agent, exchange, vec![info]);
        for b in &p.agents[1..] {
            node.agent
                .join(0.0, &me.x0, &b.name, info, s.stages, &b.x0)?;
        }
        node.reshape();
        // The mover: agent 2, 1.5 m from agent 1, coupled; moved 100 m away and back.
        let mover = &p.agents[1];
        let far: Vec<f64> = mover
            .x0
            .iter()
            .enumerate()
            .map(|(k, v)| if k == 0 { v + 100.0 } else { *v })
            .collect();
        let zero_u = vec![
            0.0;
            node.agent
                .local()
                .prediction(&mover.name)
                .map_or(0, |q| q.nu())
        ];
        let (mut agent_us, mut agent_alloc) = (Vec::with_capacity(4 * events), 0u64);
        let mut reshape_us = [
            Vec::with_capacity(2 * events),
            Vec::with_capacity(2 * events),
        ];
        let mut reshape_alloc = [0u64; 2];
        let mut t = 0.0;
        for e in 0..4 * events {
            // Events in pairs (out, back) per mode, the modes alternating.
            let rebuild = (e / 2) % 2 == 1;
            let pos = if e % 2 == 0 { &far } else { &mover.x0 };
            t += s.dt;
            node.agent
                .local_mut()
                .prediction_mut(&mover.name)
                .ok_or("no mover")?
                .stationary(t, pos, &zero_u)
                .map_err(|e| e.to_string())?;
            let (a0, t0) = (allocations(), Instant::now());
            let changed = node.agent.apply_radius(t, &me.x0)?;
            agent_us.push(t0.elapsed().as_secs_f64() * 1e6);
            agent_alloc += allocations() - a0;
            if changed != 1 {
                return Err(format!("n = {n}: event {e} changed {changed} couplings"));
            }
            let (a0, t0) = (allocations(), Instant::now());
            let r = if rebuild {
                node.reshape_rebuilding_every_inbox()
            } else {
                node.reshape()
            };
            let m = usize::from(rebuild);
            reshape_us[m].push(t0.elapsed().as_secs_f64() * 1e6);
            reshape_alloc[m] += allocations() - a0;
            if !rebuild && r.built + r.dropped > 0 {
                return Err(format!("n = {n}: a radius event rebuilt inboxes: {r:?}"));
            }
        }
        let per = |v: f64, k: usize| v / k as f64;
        // Medians: the machine is shared, a preempted event would dominate a mean.
        let median = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
        };
        let [kept, rebuilt] = reshape_us.each_mut().map(median);
        println!(
            "| {n} | {} | {:.1} | {:.1} | {kept:.1} | {rebuilt:.1} | {:.1} | {:.1} | {:.1} |",
            n - 1,
            median(&mut agent_us),
            per(agent_alloc as f64, 4 * events),
            rebuilt / kept,
            per(reshape_alloc[0] as f64, 2 * events),
            per(reshape_alloc[1] as f64, 2 * events),
        );
    }
    Ok(())
}

/// Curvature of the central problem at the solutions the equivalence compares with: the
/// eigenvalues of the symmetrised `dF/dU` ([`jacobian`], the reduced Hessian of the cost: the
/// swarm's couplings are costs) at the central solution cold, one interval later (the
/// reference of [`Start::Previous`]), and at the central solution Newton finds from the point
/// 40 Gauss-Seidel rounds reach, cold. A negative eigenvalue says that solution is a saddle
/// point of the cost, not a minimum: a best-response exchange (every agent minimising its
/// local problem) is pushed away from it along that direction.
fn curvature(names: &[&str]) -> Result<(), String> {
    let grid = Grid {
        t: 0.0,
        dtau: 0.3,
        stages: 10,
    };
    const KMAX: usize = 400;
    println!(
        "| problem | central solution | `\\|F\\|` | asymmetry | smallest eigenvalues | negative | largest | agents whose own block has one, its smallest | rate, plain | rate, Gauss-Seidel |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for name in names {
        let (label, p) = equivalence_problem(name)?;
        let cold = Central::solve(&p, grid, KMAX)?;
        let (later, earlier) = advanced(&p, grid, KMAX, 0.1)?;
        let previous = Central::solve_from(&later, grid, KMAX, earlier.u.clone())?;
        let mut exchange = Jacobi::new(&p, grid, &cold.composition, KMAX)?;
        for _ in 0..40 {
            exchange.round(Rounds::Sequential(Relaxation::NONE))?;
        }
        let (u, _, _) = exchange.assemble(&cold.composition);
        let limit = Central::solve_from(&p, grid, KMAX, u)?;
        for (what, problem, mut c) in [
            ("cold", &p, cold),
            ("one interval later (0.1 s)", &later, previous),
            ("from 40 Gauss-Seidel rounds, cold", &p, limit),
        ] {
            let k = Curvature::of(&mut c, grid, &problem.x0(), &exchange);
            let smallest: Vec<String> = k
                .eigenvalues
                .iter()
                .take(3)
                .map(|v| format!("{v:.3e}"))
                .collect();
            println!(
                "| {label} | {what} | {:.1e}{} | {:.1e} | {} | {} of {} | {:.3e} | {} of {}, {:.3e} | {:.3} | {:.3} |",
                c.info.f_norm,
                if c.info.converged {
                    ""
                } else {
                    " (not converged)"
                },
                k.asymmetry,
                smallest.join(", "),
                k.negative,
                k.eigenvalues.len(),
                k.eigenvalues.last().copied().unwrap_or(f64::NAN),
                k.indefinite_agents,
                exchange.names().len(),
                k.smallest_in_a_block,
                k.rate_plain,
                k.rate_sequential,
            );
        }
    }
    Ok(())
}

/// Rounds to 1e-6 from the real-time central closed loop after each of `seconds` (the
/// exchange's start a running loop gives: time, states and horizon frozen there, the central
/// Newton solve and every agent from the solver's `U` and `X`, [`Start::Running`]), plain and
/// Gauss-Seidel, for every problem in `names`. The grid start of the swarm puts agents
/// head-on (a saddle, see `curvature`); a running loop has had time to break that symmetry.
fn running_equivalences(names: &[&str], seconds: &[f64]) -> Result<(), String> {
    const ROUNDS: usize = 40;
    let s = settings();
    let grid = Grid {
        t: 0.0,
        dtau: s.horizon / s.stages as f64,
        stages: s.stages,
    };
    println!(
        "| problem | loop run before freezing [s] | negative eigenvalues of H at the reference, smallest | linearised rate plain / Gauss-Seidel | exchange | rounds to 1e-6 | last dU | last dX | central Newton iterations | central ||F|| at the last round |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for name in names {
        let (label, p) = equivalence_problem(name)?;
        for &seconds in seconds {
            // The reference's curvature (as `curvature` does for the cold and previous ones).
            let (frozen, g, _, earlier) = running(&p, seconds, s)?;
            let reference = Central::solve_from(&frozen, g, 400, earlier.u.clone())?;
            let shape = if reference.info.converged {
                let mut reference = reference;
                let exchange = Jacobi::new(&frozen, g, &reference.composition, 400)?;
                let k = Curvature::of(&mut reference, g, &frozen.x0(), &exchange);
                format!(
                    "{} of {}, {:.3e} | {:.3} / {:.3}",
                    k.negative,
                    k.eigenvalues.len(),
                    k.eigenvalues.first().copied().unwrap_or(f64::NAN),
                    k.rate_plain,
                    k.rate_sequential
                )
            } else {
                "no central solution | -".to_owned()
            };
            for ex in [
                Rounds::from(Relaxation::NONE),
                Rounds::Sequential(Relaxation::NONE),
            ] {
                let start = Start::Running {
                    seconds,
                    settings: s,
                };
                let row = match equivalence(&p, grid, start, ex, 1e-6, ROUNDS, 400) {
                    Ok(e) => {
                        let last =
                            e.rounds
                                .last()
                                .copied()
                                .unwrap_or((f64::NAN, f64::NAN, f64::NAN));
                        format!(
                            "{} | {:.1e} | {:.1e} | {} | {:.1e}",
                            e.rounds_needed
                                .map_or(format!("> {ROUNDS}"), |r| r.to_string()),
                            last.0,
                            last.1,
                            e.central.iterations,
                            e.central_f_last
                        )
                    }
                    Err(e) => format!("- | - | - | {e} | -"),
                };
                println!("| {label} | {seconds} | {shape} | {ex} | {row} |");
            }
        }
    }
    Ok(())
}

/// The plain exchange's round map measured, not predicted: at the central solution of the
/// running loop frozen after `seconds` (as `running`), every agent is warm-started from that
/// solution with one entry of `U` moved by `eps` (the states condensed from the moved `U`),
/// one round is run, and the column of the map's Jacobian is the assembled `U`'s change over
/// `eps`. Its spectral radius is the exchange's rate at that fixed point; beside it the
/// `curvature` target's prediction `rho(-D^{-1} O)` from the central Hessian.
fn round_map(names: &[&str], seconds: f64) -> Result<(), String> {
    let s = settings();
    println!(
        "| problem | frozen after [s] | entries of U | measured rate (spectral radius of the round's Jacobian) | predicted rho(-D^-1 O) | negative eigenvalues of H |"
    );
    println!("|---|---|---|---|---|---|");
    for name in names {
        let (label, p) = equivalence_problem(name)?;
        let (frozen, g, x0, earlier) = running(&p, seconds, s)?;
        let mut reference = Central::solve_from(&frozen, g, 400, earlier.u.clone())?;
        if !reference.info.converged {
            println!("| {label} | {seconds} | - | no central solution | - | - |");
            continue;
        }
        let exchange = Jacobi::new(&frozen, g, &reference.composition, 400)?;
        let k = Curvature::of(&mut reference, g, &x0, &exchange);
        let n = reference.u.len();
        let after_one_round = |u: &[f64], c: &mut Central| -> Result<Vec<f64>, String> {
            let states = denmpc_distributed::fixed_time::states(&mut c.composition, g, &x0, u);
            let mut j = Jacobi::new(&frozen, g, &c.composition, 400)?;
            j.warm_start(&c.composition, &x0, u, &states)?;
            j.round(Relaxation::NONE)?;
            Ok(j.assemble(&c.composition).0)
        };
        let base = after_one_round(&reference.u.clone(), &mut reference)?;
        let eps = 1e-6;
        let mut m = nalgebra::DMatrix::<f64>::zeros(n, n);
        for col in 0..n {
            let mut u = reference.u.clone();
            u[col] += eps;
            let moved = after_one_round(&u, &mut reference)?;
            for row in 0..n {
                m[(row, col)] = (moved[row] - base[row]) / eps;
            }
        }
        let measured = nalgebra::linalg::Schur::try_new(m, f64::EPSILON, 100 * n.max(10)).map_or(
            f64::NAN,
            |sch| {
                sch.complex_eigenvalues()
                    .iter()
                    .map(|z| z.norm())
                    .fold(0.0, f64::max)
            },
        );
        println!(
            "| {label} | {seconds} | {n} | {measured:.3} | {:.3} | {} of {} |",
            k.rate_plain,
            k.negative,
            k.eigenvalues.len()
        );
    }
    Ok(())
}

fn main() -> std::process::ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let what = args.first().map_or("all", String::as_str);
    let duration: f64 = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(2.0);
    // `scale [seconds] [n,n,..]`: the swarm sizes (default 4, 8, 16, 32, 64), read only by
    // the targets that take them (equivalence has lists of its own at the same position).
    let sizes = || -> Result<Vec<usize>, String> {
        match args.get(2) {
            Some(list) => list
                .split(',')
                .map(str::parse)
                .collect::<Result<_, _>>()
                .map_err(|_| format!("sizes must be a comma-separated list, got {list}")),
            None => Ok(vec![4, 8, 16, 32, 64]),
        }
    };
    let r = match what {
        "scale" => sizes().and_then(|n| scale(&n, duration, 2.5)),
        "allpairs" => {
            sizes().and_then(|n| all_pairs(&n, duration, args.get(3).map(String::as_str)))
        }
        "effects" => effects(30.0),
        #[cfg(feature = "zenoh")]
        "reshape" => sizes()
            .and_then(|n| reshape(&n, args.get(1).and_then(|a| a.parse().ok()).unwrap_or(50))),
        "equivalence" => {
            let names: Vec<&str> = args
                .get(1)
                .map_or("formation,4,8,32", String::as_str)
                .split(',')
                .collect();
            let list = |i: usize, default: &str| -> Vec<String> {
                let given = args.get(i).map_or(default, String::as_str);
                given
                    .split(',')
                    .filter(|m| !m.is_empty() && *m != "-")
                    .map(str::to_owned)
                    .collect()
            };
            let memories: Result<Vec<usize>, _> = list(2, "3").iter().map(|m| m.parse()).collect();
            let damping: Result<Vec<f64>, _> = list(3, "").iter().map(|w| w.parse()).collect();
            let restart = match args.get(4).map(String::as_str) {
                None => Ok(1.0),
                Some("never") => Ok(f64::INFINITY),
                Some(r) => r.parse::<f64>(),
            };
            match (memories, damping, restart) {
                (Ok(memories), Ok(damping), Ok(restart)) => {
                    equivalences(&names, &memories, &damping, restart)
                }
                (Err(_), _, _) => Err("memories must be a comma-separated list of integers".into()),
                (_, Err(_), _) => {
                    Err("damping weights must be a comma-separated list of numbers".into())
                }
                (_, _, Err(_)) => Err("the restart factor must be a number or `never`".into()),
            }
        }
        "running" => {
            let names: Vec<&str> = args
                .get(1)
                .map_or("formation,4,8,8j,32,32j", String::as_str)
                .split(',')
                .collect();
            let seconds: Result<Vec<f64>, _> = args
                .get(2)
                .map_or("0.5,2", String::as_str)
                .split(',')
                .map(str::parse)
                .collect();
            seconds
                .map_err(|_| "seconds must be a comma-separated list of numbers".to_owned())
                .and_then(|s| running_equivalences(&names, &s))
        }
        "round-map" => round_map(
            &args
                .get(1)
                .map_or("formation,4,8", String::as_str)
                .split(',')
                .collect::<Vec<_>>(),
            args.get(2).and_then(|a| a.parse().ok()).unwrap_or(0.5),
        ),
        "curvature" => curvature(
            &args
                .get(1)
                .map_or("formation,4,8,32", String::as_str)
                .split(',')
                .collect::<Vec<_>>(),
        ),
        "all" => scale(&[4, 8, 16, 32, 64], duration, 2.5)
            .and_then(|()| effects(30.0))
            .and_then(|()| equivalences(&["formation", "4", "8", "32"], &[3], &[], 1.0)),
        other => Err(format!(
            "unknown target {other}: scale [seconds] [n,n,..], allpairs [seconds] [n,n,..] [states file stem], effects, reshape [events] [n,n,..] (feature zenoh), equivalence [formation,n,..] [memory,..|-] [damping,..|-] [restart|never], running [formation,n,nj,..] [seconds,..], round-map [formation,n,nj,..] [seconds], curvature [formation,n,..], all"
        )),
    };
    match r {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("denmpc-distributed-bench: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
