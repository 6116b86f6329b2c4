//! The examples' adaptive reward (`adapt=1`) and reward replay (`replay=path`), included by
//! path.

use std::collections::HashMap;

use denmpc::closed_loop::{ClosedLoop, Summary};
use denmpc::compose::ParamIndex;
use denmpc::inequality::AdaptiveReward;

type Error = Box<dyn std::error::Error>;

/// Runs `cl` for `duration` with the loop's adaptive reward: the documented rule
/// ([`AdaptiveReward::rule`] for the interval `dt` and the horizon length `horizon`), or its parts from the
/// arguments `reward_start`, `tau_down` (time constant of the fall) and `tracking`. Writes the
/// reward of every update (the parameter `reward`) to the file `reward_log`, if given.
/// Returns the summary and the last reward.
pub fn run_adapted(
    cl: &mut ClosedLoop,
    args: &HashMap<String, String>,
    (dt, horizon): (f64, f64),
    duration: f64,
    reward: ParamIndex,
) -> Result<(Summary, f64), Error> {
    let arg = |k: &str| args.get(k).map(|v| v.parse::<f64>()).transpose();
    let (start, tau, tracking) = (arg("reward_start")?, arg("tau_down")?, arg("tracking")?);
    cl.adapt_rewards_by(|floor| {
        let mut a = AdaptiveReward::rule(floor, dt, horizon);
        a.start = start.unwrap_or(a.start);
        a.decrease = tau.map_or(a.decrease, |tau| (-dt / tau).exp());
        a.tracking = tracking.unwrap_or(a.tracking);
        a
    })?;
    cl.start()?;
    let steps = (duration / dt - 1e-9).ceil() as usize;
    cl.reserve(steps);
    let mut log = String::new();
    for _ in 0..steps {
        cl.step();
        // The reward this update used.
        log += &format!("{}\n", cl.composition().param_at(reward)?[0]);
    }
    if let Some(path) = args.get("reward_log") {
        std::fs::write(path, &log)?;
    }
    Ok((cl.summary(), cl.composition().param_at(reward)?[0]))
}

/// The rewards of the file `replay` (one per update, from a `reward_log` run), if given.
pub fn replay(args: &HashMap<String, String>) -> Result<Option<Vec<f64>>, Error> {
    let Some(path) = args.get("replay") else {
        return Ok(None);
    };
    let rewards = std::fs::read_to_string(path)?
        .lines()
        .map(str::parse)
        .collect::<Result<Vec<f64>, _>>()?;
    if rewards.is_empty() {
        return Err(format!("{path}: no rewards").into());
    }
    Ok(Some(rewards))
}
