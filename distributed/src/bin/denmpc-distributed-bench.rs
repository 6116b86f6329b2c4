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
//! - `equivalence`: rounds of the fixed-time exchange to 1e-6 of the central solution.
//!
//! The per-agent time is measured with the agents stepping one after another in one thread
//! (the cost of an agent on a core of its own); messages are counted, not sent.

use denmpc::alloc_counter::CountingAllocator;
use denmpc::local::Relaxation;
use denmpc_distributed::compare::{
    Exchange, central, cost, distributed, final_gap, mean_us, min_distance,
};
use denmpc_distributed::fixed_time::Grid;
use denmpc_distributed::jacobi::{Start, equivalence};
use denmpc_distributed::payload::encode;
use denmpc_distributed::scenarios::{collision_avoidance_rule, runtime_formation, swarm};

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

fn equivalences() -> Result<(), String> {
    let grid = Grid {
        t: 0.0,
        dtau: 0.3,
        stages: 10,
    };
    println!(
        "| problem | start | relaxation (states, multipliers) | rounds to 1e-6 | last dU | last dX |"
    );
    println!("|---|---|---|---|---|---|");
    let cases: Vec<(&str, denmpc_distributed::problem::Problem)> = vec![
        ("runtime-formation (3)", runtime_formation()),
        ("swarm 4", swarm(4)),
        ("swarm 8", swarm(8)),
        ("swarm 32", swarm(32)),
    ];
    for (name, p) in &cases {
        for start in [Start::Cold, Start::Previous { dt: 0.1 }] {
            for th in [
                Relaxation::NONE,
                Relaxation {
                    states: 0.5,
                    multipliers: 1.0,
                },
            ] {
                let e = equivalence(p, grid, start, th, 1e-6, 40, 400)?;
                let last = e
                    .rounds
                    .last()
                    .copied()
                    .unwrap_or((f64::NAN, f64::NAN, f64::NAN));
                println!(
                    "| {name} | {start:?} | {}, {} | {} | {:.1e} | {:.1e} |",
                    th.states,
                    th.multipliers,
                    e.rounds_needed.map_or("> 40".to_owned(), |r| r.to_string()),
                    last.0,
                    last.1
                );
            }
        }
    }
    Ok(())
}

fn main() -> std::process::ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let what = args.first().map_or("all", String::as_str);
    let duration: f64 = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(2.0);
    // `scale [seconds] [n,n,..]`: the swarm sizes (default 4, 8, 16, 32, 64).
    let sizes: Vec<usize> = match args.get(2) {
        Some(list) => match list.split(',').map(str::parse).collect() {
            Ok(v) => v,
            Err(_) => {
                eprintln!(
                    "denmpc-distributed-bench: sizes must be a comma-separated list, got {list}"
                );
                return std::process::ExitCode::FAILURE;
            }
        },
        None => vec![4, 8, 16, 32, 64],
    };
    let r = match what {
        "scale" => scale(&sizes, duration, 2.5),
        "allpairs" => all_pairs(&sizes, duration, args.get(3).map(String::as_str)),
        "effects" => effects(30.0),
        "equivalence" => equivalences(),
        "all" => scale(&[4, 8, 16, 32, 64], duration, 2.5)
            .and_then(|()| effects(30.0))
            .and_then(|()| equivalences()),
        other => Err(format!(
            "unknown target {other}: scale [seconds] [n,n,..], allpairs [seconds] [n,n,..] [states file stem], effects, equivalence, all"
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
