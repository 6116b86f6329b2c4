//! A double integrator driven from rest at `p = 3` to rest at the origin with `|a| <= 1` by
//! auxiliary variables: the optimum brakes and accelerates at the bound for most of the first
//! seconds (unconstrained it asks for about 5). The second problem of BENCHMARKS.md, "Bounds
//! without tuning"; `problem=spring` the third, a mass on a damped spring from rest at 2 with
//! the state bound `|v| <= v_max` (2).
//!
//! ```text
//! cargo run --release -p denmpc-problems --example bounded_double_integrator -- reward=1 reward_end=1e-3
//! ```
//!
//! Arguments `key=value`: `reward` (the DSL's default 1e-3 unless given), `reward_end` (the
//! reward decays from `reward` to it, [`RewardSchedule`], time constant `reward_tau`, the
//! horizon unless given), `a_max` (1), `horizon` (1), `n` (20), `dt` (0.01), `zeta` (1 / dt),
//! `kmax` (5), `duration` (8), `reference` (1: `Solver::solve_at` to `||F|| <= 1e-8` before
//! every update, as in the swing-up example), `adapt` (1: the loop's adaptive reward,
//! `ClosedLoop::adapt_rewards`, ending at `reward`; `reward_start`, `tau_down`, `tracking`
//! replace parts of its rule; the loop's default for these bounds, whose reward is left
//! out; without `adapt=1` the example keeps the reward fixed, `ClosedLoop::fix_rewards`), `reward_log` (path: the reward of every update),
//! `replay` (path of such a log: the reference closed loop at those rewards). Prints one
//! line of `key=value` results; `max_abs_bounded` is the largest `|a|` (`|v|`).

use denmpc::Ocp;
use denmpc::closed_loop::ClosedLoop;
use denmpc::compose::{AddOptions, Composition};
use denmpc::inequality::RewardSchedule;
use denmpc::sim::Plant;
use denmpc::solver::{Settings, Solver};

#[path = "../tests/support/bounded_double_integrator.rs"]
mod model;
use model::{AccelerationBound, DoubleIntegrator, MassSpring, SpeedBound};

#[path = "support/adaptive_reward.rs"]
mod adaptive_reward;
#[path = "support/key_value.rs"]
mod key_value;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = key_value::args();
    let num = |k: &str, d: f64| -> f64 { args.get(k).map_or(d, |v| v.parse().expect(k)) };
    // `problem=spring`: the mass-spring with the speed bound `|v| <= v_max` instead.
    let spring = args.get("problem").is_some_and(|p| p == "spring");
    let (a_max, reward_name) = if spring {
        (num("v_max", 2.0), "speed.reward")
    } else {
        (num("a_max", 1.0), "bound.reward")
    };
    let mut c = Composition::new();
    let (agent, mut p, limit, reward) = if spring {
        let agent = c.add_agent(Box::new(MassSpring), AddOptions::named("spring"))?;
        let p = SpeedBound::DEFAULT_PARAMS.to_vec();
        let (limit, reward) = (SpeedBound::P_V_MAX.start, SpeedBound::P_SPEED_REWARD.start);
        (agent, p, limit, reward)
    } else {
        let agent = c.add_agent(Box::new(DoubleIntegrator), AddOptions::named("di"))?;
        let p = AccelerationBound::DEFAULT_PARAMS.to_vec();
        let (limit, reward) = (
            AccelerationBound::P_A_MAX.start,
            AccelerationBound::P_BOUND_REWARD.start,
        );
        (agent, p, limit, reward)
    };
    p[limit] = a_max;
    let start = num("reward", p[reward]);
    p[reward] = start;
    let options = AddOptions::default().with_params(p);
    let bound = if spring {
        c.add_constraint(Box::new(SpeedBound), agent, options)?
    } else {
        c.add_constraint(Box::new(AccelerationBound), agent, options)?
    };
    let dt = num("dt", 0.01);
    let settings = Settings {
        zeta: num("zeta", 1.0 / dt),
        horizon: num("horizon", 1.0),
        stages: num("n", 20.0) as usize,
        kmax: num("kmax", 5.0) as usize,
        dt,
        ..Settings::default()
    };
    let schedule = match args.get("reward_end") {
        Some(end) => {
            let s = RewardSchedule {
                start,
                end: end.parse()?,
                time_constant: num("reward_tau", settings.horizon),
                t0: 0.0,
            };
            s.validate()?;
            Some((s, c.param_index(bound, reward_name)?))
        }
        None => None,
    };
    let bound_reward = c.param_index(bound, reward_name)?;
    // The loop's adaptive reward (`adapt=1`, `ClosedLoop::adapt_rewards`): down to `reward`.
    let adaptive = num("adapt", 0.0) == 1.0;
    // `replay=path`: the rewards of each step from a `reward_log=path` run.
    let replay = adaptive_reward::replay(&args)?;
    let x0 = if spring { [2.0, 0.0] } else { [3.0, 0.0] };
    let duration = num("duration", 8.0);
    let steps = (duration / dt).ceil() as usize;
    let mut plant = if spring {
        Plant::new(Box::new(MassSpring), &x0)?
    } else {
        Plant::new(Box::new(DoubleIntegrator), &x0)?
    };
    let (mut xs, mut us) = (Vec::with_capacity(steps), Vec::with_capacity(steps));
    let mut line = String::new();
    if num("reference", 0.0) == 1.0 {
        let mut solver = Solver::new(c.dims(), settings)?;
        solver.initialize(&mut c, 0.0, &x0)?;
        let (mut misses, mut worst) = (0usize, 0.0f64);
        for k in 0..steps {
            let t = k as f64 * dt;
            let x = plant.state().to_vec();
            if let Some((s, index)) = schedule {
                c.set_param_at(index, &[s.at(t)])?;
            }
            if let Some(rs) = &replay {
                c.set_param_at(bound_reward, &[rs[k.min(rs.len() - 1)]])?;
            }
            let (_, f) = solver
                .solve_at(&mut c, t, &x, 20, 4 * settings.stages, 1e-12, 1e-8)
                .ok_or("reference solve failed")?;
            worst = worst.max(f);
            misses += usize::from(f > 1e-8);
            solver.update(&mut c, t, &x)?;
            let u = solver.control().to_vec();
            plant.step(t, &u, dt)?;
            xs.push(x);
            us.push(u);
        }
        line += &format!("reference=1 steps_above_tol={misses} max_f_norm_solved={worst:.3e} ");
    } else {
        let mut cl = ClosedLoop::new(c, settings)?;
        cl.add_plant(agent, plant)?;
        if !adaptive {
            // The bounds leave their reward to the default, which the loop would adapt:
            // without `adapt=1` the reward stays as given (fixed, or the schedule's).
            cl.fix_rewards()?;
        }
        if let Some((s, index)) = schedule {
            cl.set_hook(move |ctx| {
                // Valid by construction (validated schedule, resolved index).
                let _ = s.apply(ctx, index);
            });
        }
        let summary = if adaptive {
            let (summary, last) = adaptive_reward::run_adapted(
                &mut cl,
                &args,
                (settings.dt, settings.horizon),
                duration,
                bound_reward,
            )?;
            line += &format!("final_reward={last:.3e} ");
            summary
        } else {
            cl.run(duration)?
        };
        let r = cl.record();
        for k in 0..r.len() {
            xs.extend(r.x_at(k).map(<[f64]>::to_vec));
            us.extend(r.u_at(k).map(<[f64]>::to_vec));
        }
        line += &format!(
            "recoveries={} max_f_norm={:.3e} final_f_norm={:.3e} ",
            summary.recoveries, summary.max_f_norm, summary.final_f_norm
        );
    }
    let (mut cost, mut peak) = (0.0, 0.0f64);
    for (x, u) in xs.iter().zip(&us) {
        // The stage cost and the bounded quantity of the problem.
        let (weight_v, weight_u, bounded) = if spring {
            (0.1, 0.01, x[1])
        } else {
            (1.0, 0.1, u[0])
        };
        cost += dt * (10.0 * x[0] * x[0] + weight_v * x[1] * x[1] + weight_u * u[0] * u[0]);
        peak = peak.max(bounded.abs());
    }
    let last = xs.last().map_or([f64::NAN; 2], |x| [x[0], x[1]]);
    println!(
        "{line}max_abs_bounded={peak:.4} bound_violation={:.3e} cost={cost:.4} final_p={:.4} final_v={:.4}",
        (peak - a_max).max(0.0),
        last[0],
        last[1]
    );
    Ok(())
}
