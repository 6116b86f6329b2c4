//! `denmpc distributed`: a multi-agent problem central and distributed side by side. With the
//! `zenoh` feature the distributed run has every agent on a thread of its own with its own
//! solver and zenoh session (`denmpc_distributed::threaded`), checked against the same
//! exchange by direct copies; without it, the run by direct copies is the distributed run. The
//! central run solves the same problem on one solver with the same plants. Prints the fixed-time equivalence (rounds of the exchange at a
//! frozen time), the closed-loop checks and the update times; writes the difference of the
//! trajectories as CSV and SVG.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Duration;

use denmpc::Settings;
use denmpc::local::Relaxation;
use denmpc_distributed::compare::{
    Exchange, ParamStep, Run, central_with, cost, distributed, mean_us, min_distance,
};
use denmpc_distributed::fixed_time::Grid;
use denmpc_distributed::jacobi::{Equivalence, Start, equivalence};
use denmpc_distributed::problem::Problem;
use denmpc_distributed::scenarios::{
    formation_modular, formation_modular_settings, formation_settings, runtime_formation, swarm,
};
#[cfg(feature = "zenoh")]
use denmpc_distributed::threaded::{Options, ZenohRun, over_zenoh};
use denmpc_problems::scenarios::Check;
use denmpc_report::figure::{Figure, Line, Panel, render_svg};

/// The problems `denmpc distributed` runs: id, what.
pub const SCENARIOS: [(&str, &str); 3] = [
    (
        "runtime-formation",
        "3 RHMY with pairwise collision avoidance, as they fly after UAV 3 joined (§7.5.3)",
    ),
    (
        "formation-modular",
        "2 RHMY keeping 1 m, input limits by auxiliary variables, UAV a's target steps at 10 s (§7.5.1)",
    ),
    (
        "scaling",
        "n RHMY on a 1.5 m grid, all-pairs collision avoidance (the `scaling` benchmark's swarm)",
    ),
];

/// Closed-loop tolerances of the comparison: formation, cost, minimum distance.
const FORMATION_TOL: f64 = 1e-3;
const COST_TOL: f64 = 0.03;
const DISTANCE_MARGIN: f64 = 0.05;
/// Fixed-time equivalence: tolerance and rounds allowed.
const EQUIVALENCE_TOL: f64 = 1e-6;
const EQUIVALENCE_ROUNDS: usize = 20;
/// The zenoh run and the in-process exchange (direct copies) agree to this [m].
#[cfg(feature = "zenoh")]
const TRANSPORT_TOL: f64 = 1e-9;

/// One comparison set up.
pub struct Setup {
    /// The scenario id.
    pub id: &'static str,
    /// The problem.
    pub problem: Problem,
    /// The solver settings of every solver.
    pub settings: Settings,
    /// Parameter changes during the run.
    pub schedule: Vec<ParamStep>,
    /// Default simulated duration [s].
    pub duration: f64,
}

/// The comparison of `id` (`agents`: the swarm's size).
pub fn setup(id: &str, agents: usize) -> Option<Setup> {
    Some(match id {
        "runtime-formation" => Setup {
            id: "runtime-formation",
            problem: runtime_formation(),
            settings: formation_settings(),
            schedule: Vec::new(),
            // The central formation then moves less than 1e-4 m/s.
            duration: 30.0,
        },
        "formation-modular" => {
            let (problem, schedule) = formation_modular();
            Setup {
                id: "formation-modular",
                problem,
                settings: formation_modular_settings(),
                schedule,
                duration: 50.0,
            }
        }
        "scaling" => Setup {
            id: "scaling",
            problem: swarm(agents),
            settings: formation_settings(),
            schedule: Vec::new(),
            duration: 5.0,
        },
        _ => return None,
    })
}

fn p99_us(v: &[Duration]) -> f64 {
    let mut s: Vec<f64> = v.iter().map(|d| d.as_secs_f64() * 1e6).collect();
    s.sort_by(f64::total_cmp);
    s.get(((s.len() as f64) * 0.99) as usize)
        .copied()
        .unwrap_or(f64::NAN)
}

/// First index of every agent's states in the central layout.
fn starts(p: &Problem) -> Vec<usize> {
    let mut out = Vec::new();
    let mut at = 0;
    for a in &p.agents {
        out.push(at);
        at += a.x0.len();
    }
    out
}

fn position(x: &[f64], at: usize) -> [f64; 3] {
    [x[at], x[at + 1], x[at + 2]]
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|q| (a[q] - b[q]).powi(2)).sum::<f64>().sqrt()
}

/// The formation at the end of a run: every pairwise distance and every agent's distance to
/// its target position (its `x_des` at the end of the schedule).
fn shape(p: &Problem, schedule: &[ParamStep], r: &Run) -> Vec<f64> {
    let Some(x) = r.x.last() else {
        return Vec::new();
    };
    let s = starts(p);
    let mut out = Vec::new();
    for (k, &i) in s.iter().enumerate() {
        for &j in &s[k + 1..] {
            out.push(dist(position(x, i), position(x, j)));
        }
    }
    for (a, &i) in p.agents.iter().zip(&s) {
        let info = (a.make)().info();
        let mut target = info
            .param("x_des")
            .map(|pi| a.params[pi.offset..pi.offset + 3].to_vec())
            .unwrap_or_else(|| vec![0.0; 3]);
        for st in schedule.iter().filter(|st| st.agent == a.name) {
            if st.param == "x_des" {
                target = st.values[..3].to_vec();
            }
        }
        out.push(dist(position(x, i), [target[0], target[1], target[2]]));
    }
    out
}

/// Largest state difference between two runs over the whole run.
#[cfg(feature = "zenoh")]
fn max_difference(a: &Run, b: &Run) -> f64 {
    a.x.iter()
        .zip(&b.x)
        .flat_map(|(p, q)| p.iter().zip(q).map(|(u, v)| (u - v).abs()))
        .fold(0.0, f64::max)
}

/// The fixed-time equivalence for the problem at its start (for formation-modular
/// right after its target step): time, measurements and horizon frozen; the exchange from
/// the central solution one interval of 0.1 s earlier (`Previous`), and for the swarm, whose
/// plain exchange does not converge at 8 agents and more, also started at the central solution
/// (one round must return it: the central solution is a fixed point).
struct FixedTime {
    label: String,
    result: Equivalence,
    rounds_allowed: usize,
    tol: f64,
}

fn fixed_time(s: &Setup) -> Result<Vec<FixedTime>, String> {
    let grid = Grid {
        t: 0.0,
        dtau: s.settings.horizon / s.settings.stages as f64,
        stages: s.settings.stages,
    };
    // The problem as it stands after every scheduled change (formation-modular: the step).
    let mut problem = s.problem.clone();
    for st in &s.schedule {
        if let Some(a) = problem.agents.iter_mut().find(|a| a.name == st.agent) {
            let info = (a.make)().info();
            if let Some(pi) = info.param(st.param) {
                a.params[pi.offset..pi.offset + pi.len].copy_from_slice(&st.values);
            }
        }
    }
    let mut out = Vec::new();
    if s.id == "scaling" {
        let e = equivalence(
            &problem,
            grid,
            Start::Previous { dt: 0.0 },
            Relaxation::NONE,
            1e-8,
            1,
            400,
        )?;
        out.push(FixedTime {
            label: "from the central solution (fixed point)".into(),
            result: e,
            rounds_allowed: 1,
            tol: 1e-8,
        });
    }
    let e = equivalence(
        &problem,
        grid,
        Start::Previous { dt: 0.1 },
        Relaxation::NONE,
        EQUIVALENCE_TOL,
        if s.id == "scaling" {
            40
        } else {
            EQUIVALENCE_ROUNDS
        },
        400,
    )?;
    out.push(FixedTime {
        label: "from the central solution 0.1 s earlier".into(),
        result: e,
        rounds_allowed: EQUIVALENCE_ROUNDS,
        tol: EQUIVALENCE_TOL,
    });
    Ok(out)
}

/// Everything measured.
pub struct Outcome {
    /// The printed report (without the file list).
    pub text: String,
    /// The checks.
    pub check: Check,
    /// Files written.
    pub files: Vec<PathBuf>,
}

/// Runs the comparison for `duration` seconds and writes its files to `dir`.
pub fn compare(s: &Setup, duration: f64, dir: &Path) -> Result<Outcome, String> {
    let p = &s.problem;
    let n = p.agents.len();
    let mut text = String::new();
    let mut check = Check::default();
    let w = &mut text;
    let _ = writeln!(
        w,
        "{}: {} agents, {} couplings, {duration} s simulated, dt {} s, N {}, T {} s",
        s.id,
        n,
        p.couplings.len(),
        s.settings.dt,
        s.settings.stages,
        s.settings.horizon
    );

    // Fixed time.
    let _ = writeln!(
        w,
        "fixed-time equivalence (time and measurements frozen, R rounds of the exchange):"
    );
    let fixed = fixed_time(s)?;
    for f in &fixed {
        let last = f
            .result
            .rounds
            .last()
            .copied()
            .unwrap_or((f64::NAN, f64::NAN, f64::NAN));
        let needed = f
            .result
            .rounds_needed
            .map_or_else(|| format!("> {}", f.result.rounds.len()), |r| r.to_string());
        let _ = writeln!(
            w,
            "  {}: rounds to {:.0e} in U and X: {needed} (last round dU {:.2e}, dX {:.2e})",
            f.label, f.tol, last.0, last.1
        );
        let passed = f
            .result
            .rounds_needed
            .is_some_and(|r| r <= f.rounds_allowed);
        check.holds(
            format!("fixed-time equivalence {}", f.label),
            format!("{needed} rounds"),
            format!("<= {} rounds to {:.0e}", f.rounds_allowed, f.tol),
            passed,
        );
    }

    // Closed loop.
    let c = central_with(p, s.settings, duration, &s.schedule)?;
    #[cfg(feature = "zenoh")]
    let zenoh = {
        let options = Options::loopback()?;
        let z = over_zenoh(p, s.settings, duration, &s.schedule, &options)?;
        (z, options)
    };
    let copies = distributed(
        p,
        s.settings,
        duration,
        &Exchange {
            schedule: s.schedule.clone(),
            ..Exchange::default()
        },
    )?;
    #[cfg(feature = "zenoh")]
    let d = &zenoh.0.run;
    #[cfg(not(feature = "zenoh"))]
    let d = &copies;
    let (sc, sd) = (shape(p, &s.schedule, &c), shape(p, &s.schedule, d));
    let formation_gap = sc
        .iter()
        .zip(&sd)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let (jc, jd) = (cost(p, &c, s.settings.dt)?, cost(p, d, s.settings.dt)?);
    let (mc, md) = (min_distance(p, &c), min_distance(p, d));
    let _ = writeln!(
        w,
        "closed loop (one exchange per interval, {}, vs central):",
        if cfg!(feature = "zenoh") {
            "agents on threads over zenoh"
        } else {
            "predictions exchanged by direct copies (built without the `zenoh` feature)"
        }
    );
    let _ = writeln!(
        w,
        "  final formation (pairwise distances, distances to the targets): differs by {formation_gap:.3e} m"
    );
    let _ = writeln!(
        w,
        "  closed-loop cost: central {jc:.4}, distributed {jd:.4} ({:+.3} %)",
        100.0 * (jd - jc) / jc
    );
    let _ = writeln!(
        w,
        "  minimum distance between agents: central {mc:.4} m, distributed {md:.4} m"
    );
    check.at_most(
        "final formation vs central [m]",
        formation_gap,
        FORMATION_TOL,
    );
    check.at_most(
        "closed-loop cost vs central (relative)",
        ((jd - jc) / jc).abs(),
        COST_TOL,
    );
    check.at_least(
        "minimum distance [m] (central's minus 0.05)",
        md,
        mc - DISTANCE_MARGIN,
    );
    check.at_most(
        "allocations per update, every agent and central",
        (d.allocations + c.allocations) as f64,
        0.0,
    );
    #[cfg(feature = "zenoh")]
    zenoh_checks(
        w,
        &mut check,
        &zenoh.0,
        &zenoh.1,
        max_difference(d, &copies),
    );
    #[cfg(not(feature = "zenoh"))]
    let _ = writeln!(
        w,
        "  (the run over zenoh sessions needs the `zenoh` feature: cargo run --release -p denmpc-cli --features zenoh -- distributed {})",
        s.id
    );

    // Update times.
    let (cm, am) = (mean_us(&c.update), mean_us(&d.update));
    let _ = writeln!(
        w,
        "update times (wall, this machine; build with --release):"
    );
    let _ = writeln!(
        w,
        "  central: mean {cm:.1} µs, p99 {:.1} µs",
        p99_us(&c.update)
    );
    #[cfg(feature = "zenoh")]
    let _ = writeln!(
        w,
        "  per agent: mean {am:.1} µs, p99 {:.1} µs, slowest agent's mean {:.1} µs (agents on {} threads sharing this machine's cores)",
        p99_us(&d.update),
        zenoh.0.agent_mean_us.iter().copied().fold(0.0, f64::max),
        n
    );
    #[cfg(not(feature = "zenoh"))]
    let _ = writeln!(
        w,
        "  per agent: mean {am:.1} µs, p99 {:.1} µs (agents one after another on one thread)",
        p99_us(&d.update),
    );
    let _ = writeln!(w, "  central / per agent (means): {:.2}", cm / am);

    let files = write_files(s, dir, &c, d, &fixed)?;
    let verdict = if check.passed() { "PASSED" } else { "FAILED" };
    let _ = writeln!(w, "check: {verdict}");
    let _ = write!(w, "{check}");
    Ok(Outcome { text, check, files })
}

/// The zenoh run's own figures and checks: the transport (identical to the direct copies), the
/// exchange's counts.
#[cfg(feature = "zenoh")]
fn zenoh_checks(
    w: &mut String,
    check: &mut Check,
    z: &ZenohRun,
    options: &Options,
    transport: f64,
) {
    let _ = writeln!(
        w,
        "  zenoh run vs the same exchange by direct copies: largest state difference {transport:.3e}"
    );
    let _ = writeln!(
        w,
        "  exchange: {} predictions sent, {} accepted, {} bytes each, {} late (deadline {:?}), {} rejected, {} membership events; set-up {:.2} s, intervals {:.2} s wall",
        z.sent,
        z.accepted,
        z.bytes_per_message,
        z.missed,
        options.deadline,
        z.rejected,
        z.membership_events,
        z.setup.as_secs_f64(),
        z.wall.as_secs_f64()
    );
    check.at_most(
        "predictions late or rejected",
        (z.missed + z.rejected) as f64,
        0.0,
    );
    check.at_most(
        "zenoh run vs direct copies, largest state difference",
        transport,
        TRANSPORT_TOL,
    );
}

fn write(dir: &Path, name: String, contents: &str, files: &mut Vec<PathBuf>) -> Result<(), String> {
    let path = dir.join(name);
    denmpc_report::write_file(&path, contents).map_err(|e| e.to_string())?;
    files.push(path);
    Ok(())
}

fn svg(dir: &Path, name: String, fig: &Figure, files: &mut Vec<PathBuf>) -> Result<(), String> {
    let path = dir.join(name);
    render_svg(fig, &path)?;
    files.push(path);
    Ok(())
}

/// Column names of the states and controls in the central layout (`agent.state`).
fn columns(p: &Problem) -> (Vec<String>, Vec<String>) {
    let (mut xs, mut us) = (Vec::new(), Vec::new());
    for a in &p.agents {
        let side = &(a.make)().info().sides[0];
        xs.extend(side.states.iter().map(|s| format!("{}.{s}", a.name)));
        us.extend(side.controls.iter().map(|s| format!("{}.{s}", a.name)));
    }
    (xs, us)
}

fn run_csv(p: &Problem, r: &Run) -> String {
    let (xs, us) = columns(p);
    let mut cols: Vec<(String, Vec<f64>)> = Vec::new();
    for (k, name) in xs.iter().enumerate() {
        cols.push((name.clone(), r.x.iter().map(|x| x[k]).collect()));
    }
    for (k, name) in us.iter().enumerate() {
        cols.push((name.clone(), r.u.iter().map(|u| u[k]).collect()));
    }
    let refs: Vec<(&str, &[f64])> = cols.iter().map(|(n, v)| (n.as_str(), &v[..])).collect();
    denmpc_report::csv::columns(Some(&r.t), &refs)
}

fn write_files(
    s: &Setup,
    dir: &Path,
    c: &Run,
    d: &Run,
    fixed: &[FixedTime],
) -> Result<Vec<PathBuf>, String> {
    let p = &s.problem;
    let id = s.id;
    let mut files = Vec::new();
    let st = starts(p);

    // Position difference distributed - central per agent over time.
    let mut cols: Vec<(String, Vec<f64>)> = Vec::new();
    let mut norm_lines = Vec::new();
    for (k, (a, &i)) in p.agents.iter().zip(&st).enumerate() {
        let mut norms = Vec::with_capacity(c.x.len());
        let mut comps: [Vec<f64>; 3] = Default::default();
        for (xc, xd) in c.x.iter().zip(&d.x) {
            let (pc, pd) = (position(xc, i), position(xd, i));
            for q in 0..3 {
                comps[q].push(pd[q] - pc[q]);
            }
            norms.push(dist(pc, pd));
        }
        for (q, axis) in ["x", "y", "z"].iter().enumerate() {
            cols.push((format!("{}.d{axis}", a.name), comps[q].clone()));
        }
        cols.push((format!("{}.distance", a.name), norms.clone()));
        norm_lines.push(Line::new(a.name.clone(), c.t.clone(), norms, k));
    }
    let min_pair = |r: &Run| -> Vec<f64> {
        r.x.iter()
            .map(|x| {
                let mut m = f64::INFINITY;
                for (k, &i) in st.iter().enumerate() {
                    for &j in &st[k + 1..] {
                        m = m.min(dist(position(x, i), position(x, j)));
                    }
                }
                m
            })
            .collect()
    };
    let (mc, md) = (min_pair(c), min_pair(d));
    cols.push(("min_distance.central".into(), mc.clone()));
    cols.push(("min_distance.distributed".into(), md.clone()));
    let refs: Vec<(&str, &[f64])> = cols.iter().map(|(n, v)| (n.as_str(), &v[..])).collect();
    write(
        dir,
        format!("{id}-difference.csv"),
        &denmpc_report::csv::columns(Some(&c.t), &refs),
        &mut files,
    )?;
    let mut top = Panel::new("|p distributed - p central| [m]");
    top.lines = norm_lines;
    let mut bottom = Panel::new("min distance [m]");
    bottom.lines = vec![
        Line::new("central", c.t.clone(), mc, 0),
        Line::new("distributed", d.t.clone(), md, 1),
    ];
    svg(
        dir,
        format!("{id}-position-difference.svg"),
        &Figure::time(
            format!("{id}: position difference, distributed - central"),
            vec![top, bottom],
        ),
        &mut files,
    )?;

    // Both trajectories.
    write(dir, format!("{id}-central.csv"), &run_csv(p, c), &mut files)?;
    write(
        dir,
        format!("{id}-distributed.csv"),
        &run_csv(p, d),
        &mut files,
    )?;

    // Update times per interval: central, and every agent.
    let steps = c.update.len();
    let n = p.agents.len();
    let us = |v: &Duration| v.as_secs_f64() * 1e6;
    let mut cols: Vec<(String, Vec<f64>)> =
        vec![("central".into(), c.update.iter().map(us).collect())];
    for (k, a) in p.agents.iter().enumerate() {
        cols.push((
            a.name.clone(),
            (0..steps)
                .map(|i| d.update.get(i * n + k).map_or(f64::NAN, us))
                .collect(),
        ));
    }
    let refs: Vec<(&str, &[f64])> = cols.iter().map(|(n, v)| (n.as_str(), &v[..])).collect();
    write(
        dir,
        format!("{id}-update-times.csv"),
        &denmpc_report::csv::columns(Some(&c.t), &refs),
        &mut files,
    )?;

    // Fixed-time rounds.
    let mut cols: Vec<(String, Vec<f64>)> = Vec::new();
    let mut lines = Vec::new();
    let most = fixed
        .iter()
        .map(|f| f.result.rounds.len())
        .max()
        .unwrap_or(0);
    let rounds: Vec<f64> = (1..=most).map(|r| r as f64).collect();
    for (k, f) in fixed.iter().enumerate() {
        let r: Vec<f64> = (1..=f.result.rounds.len()).map(|r| r as f64).collect();
        let du: Vec<f64> = f.result.rounds.iter().map(|x| x.0).collect();
        let dx: Vec<f64> = f.result.rounds.iter().map(|x| x.1).collect();
        lines.push(Line::new(
            format!("dU, {}", f.label),
            r.clone(),
            du.clone(),
            2 * k,
        ));
        lines.push(Line::new(
            format!("dX, {}", f.label),
            r,
            dx.clone(),
            2 * k + 1,
        ));
        cols.push((format!("dU {}", f.label), du));
        cols.push((format!("dX {}", f.label), dx));
    }
    let refs: Vec<(&str, &[f64])> = cols.iter().map(|(n, v)| (n.as_str(), &v[..])).collect();
    let table = denmpc_report::csv::columns(Some(&rounds), &refs);
    write(
        dir,
        format!("{id}-equivalence.csv"),
        &format!("round{}", &table[1..]),
        &mut files,
    )?;
    let mut panel = Panel::new("relative difference to central");
    panel.lines = lines;
    panel.log_y = true;
    let mut fig = Figure::time(format!("{id}: fixed-time exchange rounds"), vec![panel]);
    fig.x_label = "round".into();
    svg(dir, format!("{id}-equivalence.svg"), &fig, &mut files)?;
    Ok(files)
}
