//! The event phase of one strategy of `denmpc bench event-strategies` on one problem and event
//! kind, for a profiler: the loop runs to the event, then [`ClosedLoop::step`] handles it; the
//! event phase is `ClosedLoop::handle_events` (composition changes, plants, record,
//! `prepare_events`, `adopt_layout`).
//!
//! ```sh
//! cargo build --release -p denmpc-problems --example event_phase
//! valgrind --tool=callgrind --toggle-collect='*handle_events*' --callgrind-out-file=cg.out \
//!     target/release/examples/event_phase default runtime-formation add-agent unbounded
//! callgrind_annotate --inclusive=yes cg.out | head -60
//! ```
//!
//! `unbounded` lifts the event budget (`Settings::event_budget`, wall time): under valgrind
//! the budget would stop the horizon start and the polish, and the profile would be of
//! another path. Prints the phase's wall time, allocations, the adoption's report and the
//! minor page faults of the event's step (Linux).

use denmpc::alloc_counter::CountingAllocator;
use denmpc_problems::report::events::{KINDS, PROBLEMS, STRATEGIES};

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |k: usize, default: &str| args.get(k).cloned().unwrap_or_else(|| default.into());
    let (strategy, problem, kind) = (
        arg(0, "default"),
        arg(1, "runtime-formation"),
        arg(2, "add-agent"),
    );
    let strategy = STRATEGIES
        .iter()
        .find(|s| s.label == strategy)
        .ok_or_else(|| format!("no strategy `{strategy}`"))?;
    let problem = PROBLEMS
        .iter()
        .find(|p| p.label == problem)
        .ok_or_else(|| format!("no problem `{problem}`"))?;
    let kind = *KINDS
        .iter()
        .find(|k| k.label() == kind)
        .ok_or_else(|| format!("no event kind `{kind}`"))?;
    let mut settings = strategy.settings(denmpc_problems::scenarios::runtime_formation_settings());
    if arg(3, "") == "unbounded" {
        settings.event_budget = Some(f64::INFINITY);
    }
    let mut cl = problem.build(kind, settings)?;
    // Up to the step before the event, then the event's step.
    cl.run(problem.event_at - 1.5 * settings.dt)
        .map_err(|e| e.to_string())?;
    // A step without events, for comparison.
    let faults = minor_faults();
    cl.step();
    let plain = minor_faults()
        .zip(faults)
        .map(|(after, before)| after - before);
    let faults = minor_faults();
    cl.step();
    let faults = minor_faults()
        .zip(faults)
        .map(|(after, before)| after - before);
    let phase = cl
        .phase_log()
        .iter()
        .find(|p| p.events > 0)
        .ok_or("no event phase")?;
    println!(
        "event phase at t = {:.3} s: {} events, {:.1} µs, {} allocations, fallback {:?}",
        phase.t,
        phase.events,
        phase.elapsed.as_secs_f64() * 1e6,
        phase.allocations,
        phase.fallback
    );
    if let Some(a) = cl.adopt_log().last() {
        println!("{:?}", a.result);
    }
    if let (Some(f), Some(p)) = (faults, plain) {
        println!("minor page faults in the event's step: {f} (in the step before: {p})");
    }
    Ok(())
}

/// The process's minor page faults so far (Linux: `/proc/self/stat` field 10), else `None`.
/// Fresh heap pages fault on their first touch: wall time that instruction counts miss.
fn minor_faults() -> Option<u64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the parenthesised command name (which may hold spaces).
    let rest = stat.rsplit_once(')')?.1;
    rest.split_whitespace().nth(7)?.parse().ok()
}
