//! The scenarios with the loop's adaptive reward (`ClosedLoop::adapt_rewards`) on or off,
//! every other option at its default: for each scenario its check, and for every run with an
//! auxiliary-variable block the recoveries, the closed-loop cost and the auxiliary blocks'
//! largest violation (BENCHMARKS.md, "Bounds without tuning").
//!
//! ```text
//! cargo run --release -p denmpc-problems --example scenario_rewards -- adapt=1
//! ```
//!
//! Arguments `key=value`: `adapt` (0: the rewards as written; 1: adapted), `start_ratio`
//! (the adapted reward's start over the written one, `AdaptiveReward::START_RATIO` unless
//! given), `ids` (comma-separated scenario ids; every scenario unless given). Prints one line
//! per scenario and one per run with auxiliary blocks (`reward_end`: the largest of their
//! rewards at the end; `f_norm_median`: the median `||F||` of the updates).

use std::collections::BTreeSet;

use denmpc::component::InequalityMethod;
use denmpc::inequality::AdaptiveReward;
use denmpc_problems::report::summary::check_line;
use denmpc_problems::scenarios::{self, Options};

#[path = "support/key_value.rs"]
mod key_value;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = key_value::args();
    let adapt = args.get("adapt").is_some_and(|v| v == "1");
    let start_ratio: f64 = args
        .get("start_ratio")
        .map_or(Ok(AdaptiveReward::START_RATIO), |v| v.parse())?;
    let arg = |k: &str| args.get(k).map(|v| v.parse::<f64>()).transpose();
    let (tau, tracking) = (arg("tau_down")?, arg("tracking")?);
    let list = match args.get("ids") {
        Some(ids) => ids
            .split(',')
            .map(|id| scenarios::find(id).ok_or_else(|| format!("unknown scenario `{id}`")))
            .collect::<Result<Vec<_>, _>>()?,
        None => scenarios::all(),
    };
    let (mut passed, mut failed) = (0, 0);
    for s in &list {
        let mut prepared = (s.build)(&Options::default())?;
        let mut adapted = Vec::new();
        for run in &mut prepared.runs {
            adapted.push(if adapt {
                let settings = *run.closed_loop.solver().settings();
                run.closed_loop.adapt_rewards_by(|floor| {
                    let rule = AdaptiveReward::rule_for(&settings)(floor);
                    AdaptiveReward {
                        start: start_ratio * floor,
                        decrease: tau.map_or(rule.decrease, |tau| (-settings.dt / tau).exp()),
                        tracking: tracking.unwrap_or(rule.tracking),
                        ..rule
                    }
                })?
            } else {
                0
            });
        }
        prepared.run()?;
        let check = prepared.evaluate();
        if check.passed() {
            passed += 1;
        } else {
            failed += 1;
        }
        println!("{}", check_line(s.id, &check));
        for (run, adapted) in prepared.runs.iter().zip(adapted) {
            let cl = &run.closed_loop;
            let c = cl.composition();
            // Names of the auxiliary blocks, and of the other inequality blocks (to tell
            // them apart in the report's values, which are labelled by block name).
            let (mut aux, mut other) = (BTreeSet::new(), BTreeSet::new());
            let mut reward_end = f64::NEG_INFINITY;
            for &h in c.handles() {
                let info = c.info(h)?;
                for b in info.inequalities {
                    if let InequalityMethod::Auxiliary { reward, .. } = b.method {
                        aux.insert(b.name);
                        reward_end = reward_end.max(c.params(h)?[reward]);
                    } else {
                        other.insert(b.name);
                    }
                }
            }
            if aux.is_empty() {
                continue;
            }
            if aux.iter().any(|n| other.contains(n)) {
                return Err(format!("{}: a block name is auxiliary and not", s.id).into());
            }
            let violation = denmpc_report::constraints::values(cl)
                .iter()
                .filter(|b| b.inequality && aux.contains(b.block))
                .map(|b| b.max_from(0))
                .fold(f64::NEG_INFINITY, f64::max);
            let summary = cl.summary();
            let mut f_norms: Vec<f64> = cl.record().f_norm().to_vec();
            f_norms.sort_by(f64::total_cmp);
            let f_norm_median = f_norms.get(f_norms.len() / 2).copied().unwrap_or(f64::NAN);
            let cost = denmpc_report::cost::closed_loop_cost(cl, 0, cl.record().len());
            println!(
                "  {} run {}: adapt={} adapted_blocks={adapted} recoveries={} cost={cost:.6} max_aux_violation={violation:.3e} reward_end={reward_end:.3e} f_norm_median={f_norm_median:.3e} steps={}",
                s.id,
                run.label,
                u8::from(adapt),
                summary.recoveries,
                cl.record().len()
            );
        }
    }
    println!("{passed} passed, {failed} failed");
    Ok(())
}
