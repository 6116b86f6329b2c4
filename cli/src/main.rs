//! `denmpc`: list, run, check and benchmark the thesis's scenarios
//! (its chapters 5 and 7), and run the multi-agent ones central and distributed side by side.
//! Argument parsing and printing only; the work is in `denmpc_problems::scenarios`,
//! `denmpc_problems::report` and (`denmpc distributed`) `denmpc_distributed`.

mod distributed;

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use clap::{Parser, Subcommand, ValueEnum};
use denmpc::alloc_counter::CountingAllocator;
use denmpc::solver::{Derivatives, Shooting};
use denmpc_problems::report::summary::{check_line, check_text, runs_text};
use denmpc_problems::report::{bench, csv, events, fd_accuracy, glue, plot};
use denmpc_problems::scenarios::{self, Options, Scenario};

// Counts allocations per thread so that the summaries can report allocations per update; it
// only forwards to the system allocator.
#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

/// Fast NMPC of single and cooperating robots: the thesis's scenarios as closed-loop
/// simulations.
#[derive(Parser)]
#[command(name = "denmpc", version, about, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The scenarios, one line each: id, thesis section, title.
    List,
    /// Runs a scenario's closed loops: progress on stderr, a summary (check, update times,
    /// allocations per update, recoveries), CSV files and SVG plots in the output directory.
    ///
    /// The exit status is 0 when the runs completed and the files were written, whatever the
    /// check says (`denmpc check` gives a verdict).
    Run(RunArgs),
    /// Runs the check of every scenario (or of the ones named) with default options: one line
    /// per scenario, `N passed, M failed` last; the exit status is 1 on any failure.
    Check {
        /// Only these scenarios (default: all).
        scenarios: Vec<String>,
    },
    /// Timing only, no files: update times per run of every scenario and of the extra
    /// benchmark targets (or of the one named). Build with --release for meaningful numbers.
    #[command(after_long_help = bench_help(), after_help = bench_help())]
    Bench(BenchArgs),
    /// Runs a multi-agent problem central and distributed side by side: every agent on a
    /// thread of its own with its own solver and zenoh session (loopback, through a router
    /// session in the process). Prints the fixed-time equivalence (rounds of the exchange to
    /// the central solution), the closed-loop checks (formation, cost, minimum distance,
    /// allocations against the central run) and the update times; writes CSV files and SVG
    /// plots of the difference. `N passed, M failed` last.
    ///
    /// The exit status is 0 when the runs completed and the files were written, whatever the
    /// checks say.
    #[command(after_long_help = distributed_help(), after_help = distributed_help())]
    Distributed(DistributedArgs),
}

#[derive(clap::Args)]
struct DistributedArgs {
    /// runtime-formation, formation-modular or scaling (see below).
    scenario: String,
    /// Output directory [default: out/distributed-<scenario>].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Simulated duration in seconds [default: 30 for runtime-formation, 50 for
    /// formation-modular, 5 for scaling].
    #[arg(long, value_name = "S", value_parser = parse_duration, allow_negative_numbers = true)]
    duration: Option<f64>,
    /// scaling only: the number of agents.
    #[arg(long, value_name = "N", default_value_t = 8, value_parser = parse_agents)]
    agents: usize,
}

#[derive(clap::Args)]
struct RunArgs {
    /// Scenario id (see `denmpc list`).
    scenario: String,
    /// Output directory [default: out/<scenario>].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Simulated duration in seconds [default: the scenario's].
    #[arg(long, value_name = "S", value_parser = parse_duration, allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Solver: CMSC/GMRES (multiple shooting) or C/GMRES (single shooting).
    #[arg(long, value_enum, default_value_t = SolverArg::Cmscgmres)]
    solver: SolverArg,
    /// GMRES operator: forward differences (default) or the exact directional derivatives
    /// of the generated code.
    #[arg(long, value_enum, default_value_t = DerivativesArg::ForwardDifference)]
    derivatives: DerivativesArg,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum DerivativesArg {
    /// Forward differences with the scenario's step h.
    ForwardDifference,
    /// Exact directional derivatives (generated).
    Exact,
}

impl From<DerivativesArg> for Derivatives {
    fn from(d: DerivativesArg) -> Self {
        match d {
            DerivativesArg::ForwardDifference => Derivatives::ForwardDifference,
            DerivativesArg::Exact => Derivatives::Exact,
        }
    }
}

#[derive(clap::Args)]
struct BenchArgs {
    /// A scenario id or an extra target (see below) [default: every scenario, then every
    /// extra target].
    target: Option<String>,
    /// One JSON object per line instead of a table.
    #[arg(long)]
    json: bool,
    /// Repetitions; rows report medians [default: 1 for scenarios, 30 for
    /// formation-fixed-vs-modular and event-cost, 3 for scaling, 5 for event-strategies
    /// (its swarm runs once), 200 replays for glue].
    #[arg(long, value_name = "R", value_parser = parse_repeat, allow_negative_numbers = true)]
    repeat: Option<u64>,
    /// glue and fd-accuracy only: the runs of this scenario id alone (glue: `scaling` for the
    /// 32-agent swarm).
    #[arg(long, value_name = "ID")]
    only: Option<String>,
    /// Scenario targets only: the GMRES operator (as `denmpc run --derivatives`).
    #[arg(long, value_enum, default_value_t = DerivativesArg::ForwardDifference)]
    derivatives: DerivativesArg,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum SolverArg {
    /// CMSC/GMRES, condensed multiple shooting (default).
    Cmscgmres,
    /// C/GMRES, single shooting.
    Cgmres,
}

impl From<SolverArg> for Shooting {
    fn from(s: SolverArg) -> Self {
        match s {
            SolverArg::Cmscgmres => Shooting::Multiple,
            SolverArg::Cgmres => Shooting::Single,
        }
    }
}

fn bench_help() -> String {
    let mut s = String::from("Extra targets (besides the scenario ids):\n");
    for (name, what) in bench::EXTRA_TARGETS {
        s.push_str(&format!("  {name:<28} {what}\n"));
    }
    s.push_str(
        "\nColumns: scenario, run, solver, composition (modular or fixed), agents, N, kmax, \
         updates, mean/p50/p99/max update time [µs], allocations per update, the thesis's t_c. \
         For event-cost and event-strategies the times and allocations are per event and \
         `updates` counts events.",
    );
    s
}

fn distributed_help() -> String {
    let mut s = String::from("Scenarios:\n");
    for (name, what) in distributed::SCENARIOS {
        s.push_str(&format!("  {name:<20} {what}\n"));
    }
    s
}

fn parse_agents(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(n) if n >= 2 => Ok(n),
        _ => Err(format!(
            "`{s}` is not a number of agents (a whole number, at least 2)"
        )),
    }
}

fn parse_duration(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("`{s}` is not a number"))?;
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(format!("the duration must be positive and finite, got {s}"))
    }
}

fn parse_repeat(s: &str) -> Result<u64, String> {
    match s.parse::<u64>() {
        Ok(0) => Err("the number of repetitions must be at least 1, got 0".to_owned()),
        Ok(r) => Ok(r),
        Err(_) => Err(format!(
            "`{s}` is not a number of repetitions (a whole number, at least 1)"
        )),
    }
}

/// `; did you mean `x`?` for the name closest to `name` among `candidates` (by edit distance,
/// else the one candidate containing it), or nothing.
fn did_you_mean<'a>(name: &str, candidates: impl Iterator<Item = &'a str> + Clone) -> String {
    let close = denmpc::compose::closest(name, candidates.clone()).or_else(|| {
        let mut containing = candidates.filter(|c| !name.is_empty() && c.contains(name));
        match (containing.next(), containing.next()) {
            (Some(c), None) => Some(c),
            _ => None,
        }
    });
    close.map_or_else(String::new, |c| format!("; did you mean `{c}`?"))
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::List => {
            list();
            Ok(true)
        }
        Command::Run(args) => run(args).map(|()| true),
        Command::Check { scenarios } => check(&scenarios),
        Command::Bench(args) => bench(args),
        Command::Distributed(args) => run_distributed(args).map(|()| true),
    };
    match result {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("denmpc: error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn find(id: &str) -> Result<Scenario, String> {
    scenarios::find(id).ok_or_else(|| {
        let all = scenarios::all();
        format!(
            "unknown scenario `{id}`{} (see `denmpc list`)",
            did_you_mean(id, all.iter().map(|s| s.id))
        )
    })
}

fn list() {
    let all = scenarios::all();
    let w = all.iter().map(|s| s.id.len()).max().unwrap_or(0);
    for s in all {
        println!("{:<w$}  §{:<6} {}", s.id, s.section, s.title);
    }
}

/// A progress line on stderr: redrawn in place on a terminal, one line per finished run
/// otherwise (logs stay short).
struct Progress {
    id: &'static str,
    labels: Vec<&'static str>,
    tty: bool,
    shown: Option<(usize, u32)>,
    started: Instant,
}

impl Progress {
    fn update(&mut self, run: usize, fraction: f64) {
        let pct = (fraction * 100.0).clamp(0.0, 100.0) as u32;
        if self.shown == Some((run, pct)) {
            return;
        }
        if self.shown.is_none_or(|(r, _)| r != run) {
            self.started = Instant::now();
        }
        self.shown = Some((run, pct));
        let label = self.labels.get(run).copied().unwrap_or("?");
        let n = self.labels.len();
        let mut err = std::io::stderr().lock();
        if self.tty {
            let _ = write!(err, "\r{} run {}/{n} {label}: {pct:>3}%", self.id, run + 1);
            if pct == 100 {
                let _ = writeln!(err, " ({:.1} s)", self.started.elapsed().as_secs_f64());
            }
        } else if pct == 100 {
            let _ = writeln!(
                err,
                "{} run {}/{n} {label}: done ({:.1} s)",
                self.id,
                run + 1,
                self.started.elapsed().as_secs_f64()
            );
        }
        let _ = err.flush();
    }
}

/// Creates `dir` and makes sure a file can be written there before anything runs.
fn prepare_dir(dir: &Path) -> Result<(), String> {
    if dir.exists() && !dir.is_dir() {
        return Err(format!(
            "--out {} names a file; give a directory (it is created if needed)",
            dir.display()
        ));
    }
    let fail =
        |e: std::io::Error| format!("cannot write to output directory {}: {e}", dir.display());
    std::fs::create_dir_all(dir).map_err(fail)?;
    let probe = dir.join(".denmpc-write-test");
    std::fs::write(&probe, b"").map_err(fail)?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

fn run(args: RunArgs) -> Result<(), String> {
    let scenario = find(&args.scenario)?;
    let options = Options {
        duration: args.duration,
        shooting: args.solver.into(),
        derivatives: args.derivatives.into(),
        ..Options::default()
    };
    let dir = args
        .out
        .unwrap_or_else(|| PathBuf::from("out").join(scenario.id));
    prepare_dir(&dir)?;
    let mut prepared = (scenario.build)(&options).map_err(|e| format!("{}: {e}", scenario.id))?;
    println!(
        "{} (thesis §{}): {}",
        scenario.id, scenario.section, scenario.title
    );
    println!(
        "{} s simulated, solver {}",
        prepared.duration,
        scenarios::shooting_name(options.shooting)
    );
    let mut progress = Progress {
        id: scenario.id,
        labels: prepared.runs.iter().map(|r| r.label).collect(),
        tty: std::io::stderr().is_terminal(),
        shown: None,
        started: Instant::now(),
    };
    prepared
        .run_with_progress(&mut |k, f| progress.update(k, f))
        .map_err(|e| format!("{}: {e}", scenario.id))?;

    print!("{}", runs_text(&scenario, &prepared));
    let check = prepared.evaluate();
    print!("{}", check_text(&check));
    if !check.passed() && options != Options::default() {
        let mut used = Vec::new();
        if options.shooting != Options::default().shooting {
            used.push(format!(
                "--solver {}",
                scenarios::shooting_name(options.shooting)
            ));
        }
        if let Some(d) = options.duration {
            used.push(format!("--duration {d}"));
        }
        println!(
            "  note: the checks hold for the default options (solver cmscgmres, the scenario's {} s); this run used {}, so a failed item may reflect the options rather than a fault (`denmpc check {}` checks the defaults)",
            scenario.duration,
            used.join(" "),
            scenario.id
        );
    }

    let derived = (prepared.derived)(&prepared.records());
    let mut taken = Vec::new();
    let (mut files, warnings) =
        plot::write_all(&dir, &prepared, &derived, &mut taken).map_err(|e| e.to_string())?;
    files.extend(
        csv::write_derived(&dir, &prepared, &derived, &mut taken).map_err(|e| e.to_string())?,
    );
    for w in warnings {
        eprintln!("denmpc: warning: {w}");
    }
    println!("files in {}:", dir.display());
    for f in &files {
        let name = f.file_name().map_or_else(
            || f.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        println!("  {name}");
    }
    Ok(())
}

fn check(ids: &[String]) -> Result<bool, String> {
    let list: Vec<Scenario> = if ids.is_empty() {
        scenarios::all()
    } else {
        ids.iter().map(|id| find(id)).collect::<Result<_, _>>()?
    };
    let tty = std::io::stderr().is_terminal();
    let (mut passed, mut failed) = (0, 0);
    for s in &list {
        if tty {
            eprint!("checking {} ...\r", s.id);
        }
        let outcome = (s.build)(&Options::default()).and_then(|mut p| {
            p.run()?;
            Ok(p.evaluate())
        });
        let line = match outcome {
            Ok(c) => {
                if c.passed() {
                    passed += 1;
                } else {
                    failed += 1;
                }
                check_line(s.id, &c)
            }
            Err(e) => {
                failed += 1;
                format!("FAIL {}: {e}", s.id)
            }
        };
        if tty {
            eprint!("\x1b[2K");
        }
        println!("{line}");
        let _ = std::io::stdout().flush();
    }
    println!("{passed} passed, {failed} failed");
    Ok(failed == 0)
}

enum Target {
    Scenario(Scenario),
    Extra(&'static str),
}

fn bench(args: BenchArgs) -> Result<bool, String> {
    let targets: Vec<Target> = match &args.target {
        None => scenarios::all()
            .into_iter()
            .map(Target::Scenario)
            .chain(bench::EXTRA_TARGETS.iter().map(|t| Target::Extra(t.0)))
            .collect(),
        Some(name) => match bench::EXTRA_TARGETS.iter().find(|t| t.0 == name) {
            Some(t) => vec![Target::Extra(t.0)],
            None => vec![Target::Scenario(scenarios::find(name).ok_or_else(|| {
                let all = scenarios::all();
                let names = all.iter().map(|s| s.id).chain(bench::EXTRA_TARGETS.iter().map(|t| t.0));
                format!("unknown benchmark target `{name}`{} (a scenario id of `denmpc list` or one of: {})",
                    did_you_mean(name, names),
                    bench::EXTRA_TARGETS.map(|t| t.0).join(", "))
            })?)],
        },
    };
    let repeat = |default: usize| args.repeat.map_or(default, |r| r as usize);
    if !args.json {
        println!("{}", bench::table_header());
    }
    let mut notes = Vec::new();
    let mut ok = true;
    for t in &targets {
        let report = match t {
            Target::Scenario(s) => {
                let options = Options {
                    derivatives: args.derivatives.into(),
                    ..Options::default()
                };
                bench::scenario_with(s, repeat(1), &options).map_err(|e| format!("{}: {e}", s.id))
            }
            Target::Extra("formation-fixed-vs-modular") => bench::fixed_vs_modular(repeat(30)),
            Target::Extra("cooperative-fixed-vs-modular") => {
                bench::cooperative_fixed_vs_modular(repeat(10))
            }
            Target::Extra("scaling") => bench::scaling(&bench::SCALING_SIZES, repeat(3), 5.0),
            Target::Extra("event-cost") => bench::event_cost(repeat(30)),
            Target::Extra("glue") => glue::glue(repeat(200), args.only.as_deref()),
            Target::Extra("fd-accuracy") => fd_accuracy::fd_accuracy(args.only.as_deref()),
            Target::Extra("event-strategies") => events::event_strategies(repeat(5), None),
            Target::Extra("event-strategies-formation") => {
                events::event_strategies(repeat(5), Some("runtime-formation"))
            }
            Target::Extra(other) => Err(format!("no benchmark for `{other}`")),
        };
        match report {
            Ok(r) => {
                for row in &r.rows {
                    if args.json {
                        println!("{}", row.to_json());
                    } else {
                        println!("{}", bench::table_line(row));
                    }
                }
                let _ = std::io::stdout().flush();
                notes.extend(r.notes);
            }
            Err(e) => {
                eprintln!("denmpc: error: {e}");
                ok = false;
            }
        }
    }
    if !args.json && !notes.is_empty() {
        println!();
        for n in notes {
            println!("{n}");
        }
    }
    Ok(ok)
}

fn run_distributed(args: DistributedArgs) -> Result<(), String> {
    let setup = distributed::setup(&args.scenario, args.agents).ok_or_else(|| {
        format!(
            "unknown scenario `{}`{} (one of: {})",
            args.scenario,
            did_you_mean(&args.scenario, distributed::SCENARIOS.iter().map(|s| s.0)),
            distributed::SCENARIOS.map(|s| s.0).join(", ")
        )
    })?;
    let dir = args
        .out
        .unwrap_or_else(|| PathBuf::from("out").join(format!("distributed-{}", setup.id)));
    prepare_dir(&dir)?;
    let duration = args.duration.unwrap_or(setup.duration);
    let outcome = distributed::compare(&setup, duration, &dir)?;
    print!("{}", outcome.text);
    let failed = outcome.check.items.iter().filter(|i| !i.passed).count();
    println!("files in {}:", dir.display());
    for f in &outcome.files {
        let name = f.file_name().map_or_else(
            || f.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        println!("  {name}");
    }
    println!(
        "{} passed, {failed} failed",
        outcome.check.items.len() - failed
    );
    Ok(())
}
