//! Cart-pole swing-up with a bounded force, as a closed loop, for comparing inequality methods
//! and solver settings side by side (BENCHMARKS.md, "Bounded inputs").
//!
//! ```text
//! cargo run --release -p denmpc-problems --example swing_up -- method=aux kmax=5
//! ```
//!
//! Arguments `key=value`: `method` (aux | default | barrier | none; `default` is the bound as a
//! user writes it, `auxiliary()` with no option, whose reward the loop adapts; `aux` writes
//! its reward, fixed unless `adapt=1`), `f_max`, `reward`, `nu_min`,
//! `weight` (barrier), `delta`, `n` (stages), `horizon`, `alpha`, `dt`, `zeta`, `kmax`, `h`,
//! `rtol`, `plant` (euler | rk4), `substeps`, `duration`, `shooting` (multiple | single),
//! `csv` (path: writes the record), `reward_end` (with `method=aux`: the reward decays from
//! `reward` to `reward_end` with time constant `reward_tau`, the horizon unless given,
//! [`RewardSchedule`]), `reference` (1: the reference closed loop, solved to
//! `||F|| <= ref_tol` at every step by Newton-GMRES, see below), `adapt` (1, with
//! `method=aux`: the loop's adaptive reward `ClosedLoop::adapt_rewards`, ending at `reward`;
//! `reward_start`, `tau_down`, `tracking` replace parts of its rule), `reward_log` (path: the
//! reward of every update), `replay` (with `reference=1`: the rewards of such a log). Prints one line of
//! `key=value` results; `bound_violation` is the force's largest excess over `f_max` over the
//! run (0 if it held).
//!
//! The reference closed loop (`reference=1`) solves the optimality conditions at every
//! measured state with `Solver::solve_at` (Newton-GMRES, GMRES to rtol 1e-12 with up to
//! `ref_kmax` = 400 iterations, at most `ref_iterations` = 20 Newton iterations, to
//! `ref_tol` = 1e-8) before the update applies the solution's first control: the closed loop
//! of the exact optimum of the same problem, against which the continuation's cost is compared
//! (BENCHMARKS.md, "Bounds without tuning").

use std::collections::HashMap;
use std::f64::consts::PI;

use denmpc::Ocp;
use denmpc::closed_loop::{ClosedLoop, StepStatus};
use denmpc::compose::{AddOptions, Composition, ParamIndex};
use denmpc::inequality::RewardSchedule;
use denmpc::sim::{Integrator, Plant};
use denmpc::solver::{Settings, Shooting, Solver, Status};
use denmpc_problems::models::{CartPole, ForceLimit, ForceLimitAuxiliary, ForceLimitBarrier};

#[path = "support/adaptive_reward.rs"]
mod adaptive_reward;
#[path = "support/key_value.rs"]
mod key_value;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = key_value::args();
    let num = |k: &str, d: f64| -> f64 { args.get(k).map_or(d, |v| v.parse().expect(k)) };
    let text = |k: &str, d: &str| -> String { args.get(k).cloned().unwrap_or_else(|| d.into()) };

    let f_max = num("f_max", 80.0);
    let method = text("method", "aux");
    let mut c = Composition::new();
    // The reward schedule (`reward_end` given): from `reward` to `reward_end`.
    let mut schedule: Option<(RewardSchedule, ParamIndex)> = None;
    // The reward parameter of the bound (`method=aux`), for `adapt=1` and `replay=path`.
    let mut reward_index: Option<ParamIndex> = None;
    let list = |k: &str, d: &[f64]| -> Vec<f64> {
        args.get(k).map_or(d.to_vec(), |v| {
            v.split(',').map(|e| e.parse().expect(k)).collect()
        })
    };
    let q = list("q", &[1000.0, 1000.0, 0.01, 0.01]);
    let qf = list("qf", &q);
    let rw = num("r", 0.01);
    let model = list("model", &[1.0, 0.1, 0.8, 9.81]);
    let mut agent_params = CartPole::DEFAULT_PARAMS.to_vec();
    agent_params[CartPole::P_WEIGHT_X].copy_from_slice(&q);
    agent_params[CartPole::P_WEIGHT_FINAL].copy_from_slice(&qf);
    agent_params[CartPole::P_WEIGHT_U.start] = rw;
    agent_params[CartPole::P_M_CART.start] = model[0];
    agent_params[CartPole::P_M_POLE.start] = model[1];
    agent_params[CartPole::P_L.start] = model[2];
    agent_params[CartPole::P_G.start] = model[3];
    let agent = c.add_agent(
        Box::new(CartPole),
        AddOptions::named("cartpole").with_params(agent_params.clone()),
    )?;
    match method.as_str() {
        "aux" => {
            let mut p = ForceLimitAuxiliary::DEFAULT_PARAMS.to_vec();
            p[ForceLimitAuxiliary::P_F_MAX.start] = f_max;
            if let Some(r) = args.get("reward") {
                p[ForceLimitAuxiliary::P_FORCE_LIMIT_REWARD.start] = r.parse()?;
            }
            if let Some(r) = args.get("nu_min") {
                p[ForceLimitAuxiliary::P_FORCE_LIMIT_NU_MIN.start] = r.parse()?;
            }
            let bound = c.add_constraint(
                Box::new(ForceLimitAuxiliary),
                agent,
                AddOptions::default().with_params(p.clone()),
            )?;
            reward_index = Some(c.param_index(bound, "force_limit.reward")?);
            if let Some(end) = args.get("reward_end") {
                let start = p[ForceLimitAuxiliary::P_FORCE_LIMIT_REWARD.start];
                let tau = num("reward_tau", num("horizon", 0.8));
                let s = RewardSchedule {
                    start,
                    end: end.parse()?,
                    time_constant: tau,
                    t0: 0.0,
                };
                s.validate()?;
                schedule = Some((s, c.param_index(bound, "force_limit.reward")?));
            }
        }
        "default" => {
            let mut p = ForceLimit::DEFAULT_PARAMS.to_vec();
            p[ForceLimit::P_F_MAX.start] = f_max;
            let bound = c.add_constraint(
                Box::new(ForceLimit),
                agent,
                AddOptions::default().with_params(p),
            )?;
            reward_index = Some(c.param_index(bound, "force_limit.reward")?);
        }
        "barrier" => {
            let mut p = ForceLimitBarrier::DEFAULT_PARAMS.to_vec();
            p[ForceLimitBarrier::P_F_MAX.start] = f_max;
            if let Some(r) = args.get("weight") {
                p[ForceLimitBarrier::P_FORCE_LIMIT_WEIGHT.start] = r.parse()?;
            }
            if let Some(r) = args.get("delta") {
                p[ForceLimitBarrier::P_FORCE_LIMIT_DELTA.start] = r.parse()?;
            }
            c.add_constraint(
                Box::new(ForceLimitBarrier),
                agent,
                AddOptions::default().with_params(p),
            )?;
        }
        "none" => {}
        other => return Err(format!("unknown method {other}").into()),
    }
    let dt = num("dt", 0.02);
    let settings = Settings {
        zeta: num("zeta", 1.0 / dt),
        alpha: num("alpha", 0.0),
        horizon: num("horizon", 0.8),
        stages: num("n", 40.0) as usize,
        fd_step: num("h", 1e-6),
        rtol: num("rtol", 0.0),
        kmax: num("kmax", 5.0) as usize,
        dt,
        max_residual: num("max_residual", 1e6),
        shooting: if text("shooting", "multiple") == "single" {
            Shooting::Single
        } else {
            Shooting::Multiple
        },
        ..Settings::default()
    };
    let x0 = [0.0, PI, 0.0, 0.0];
    let integrator = if text("plant", "rk4") == "rk4" {
        Integrator::Rk4
    } else {
        Integrator::Euler
    };
    let plant = Plant::new(Box::new(CartPole), &x0)?
        .with_params(&agent_params)?
        .with_integrator(integrator)
        .with_substeps(num("substeps", 1.0) as usize)?;
    let duration = num("duration", 5.0);
    if text("reference", "0") == "1" {
        let replay = adaptive_reward::replay(&args)?.zip(reward_index);
        return reference(
            c, settings, plant, &x0, duration, &q, rw, schedule, replay, &args,
        );
    }
    let adaptive = num("adapt", 0.0) == 1.0;
    let mut cl = ClosedLoop::new(c, settings)?;
    if let Some((s, index)) = schedule {
        cl.set_hook(move |ctx| {
            // Valid by construction (validated schedule, resolved index).
            let _ = s.apply(ctx, index);
        });
    }
    cl.add_plant(agent, plant)?;
    let every = num("every", 0.0) as usize;
    let summary = if let (true, Some(index)) = (adaptive, reward_index) {
        let (summary, last) = adaptive_reward::run_adapted(
            &mut cl,
            &args,
            (settings.dt, settings.horizon),
            duration,
            index,
        )?;
        println!("final_reward={last:.3e}");
        summary
    } else if every > 0 {
        // Step by step, printing stage 0 and the horizon's extreme aux values.
        cl.start()?;
        let steps = (duration / dt).ceil() as usize;
        for k in 0..steps {
            let rep = cl.step();
            if k % every == 0 {
                let s = cl.solver();
                let nw = s.dims().nw();
                let u = s.stage_vectors();
                let (mut numin, mut lmax) = (f64::INFINITY, f64::NEG_INFINITY);
                for w in u.chunks_exact(nw) {
                    if nw > 1 {
                        numin = numin.min(w[1]);
                        lmax = lmax.max(w[2]);
                    }
                }
                println!(
                    "  t={:.3} {:?} f={:.3e} w0={:?} nu_min={numin:.3e} lambda_max={lmax:.3e}",
                    rep.t,
                    rep.status,
                    rep.f_norm,
                    &u[..nw]
                );
            }
        }
        cl.summary()
    } else {
        cl.run(duration)?
    };
    let r = cl.record();

    let (cost, f_abs_max) = cost_and_peak(
        (0..r.len()).filter_map(|k| Some((r.x_at(k)?, r.u_at(k)?))),
        &q,
        rw,
        dt,
    );
    let last = r.x_at(r.len() - 1).unwrap_or(&[f64::NAN; 4]).to_vec();
    let theta_wrapped = (last[1] + PI).rem_euclid(2.0 * PI) - PI;
    let max_iter = r
        .status()
        .iter()
        .filter(|s| matches!(s, StepStatus::Solved(Status::MaxIterations)))
        .count();
    let tail = r.len() * 4 / 5;
    let f_tail =
        r.f_norm()[tail..].iter().fold(
            0.0f64,
            |m, v| if v.is_nan() { f64::INFINITY } else { m.max(*v) },
        );
    let up = theta_wrapped.abs() < 0.05 && last[0].abs() < 0.1;
    println!(
        "method={method} kmax={} n={} dt={dt} zeta={} updates={} recoveries={} refused={} \
         max_iterations={max_iter} max_f_norm={:.3e} final_f_norm={:.3e} f_norm_last20%={:.3e} \
         max_abs_force={f_abs_max:.2} bound_violation={:.3e} cost={cost:.2} final_p={:.4} final_theta={:.4} \
         final_v={:.4} final_omega={:.4} swung_up={up} p50_us={:.1} gmres_dim={}",
        settings.kmax,
        settings.stages,
        settings.zeta,
        summary.updates,
        summary.recoveries,
        summary.refused,
        summary.max_f_norm,
        summary.final_f_norm,
        f_tail,
        violation(f_abs_max, &method, f_max),
        last[0],
        theta_wrapped,
        last[2],
        last[3],
        summary.update_p50.as_secs_f64() * 1e6,
        cl.solver().gmres_dimension(),
    );
    let trace = num("trace", 0.0) as usize;
    for k in 0..trace.min(r.len()) {
        println!(
            "  t={:.3} status={:?} f_norm={:.3e} u={:?} x={:?}",
            r.time()[k],
            r.status()[k],
            r.f_norm()[k],
            r.u_at(k),
            r.x_at(k)
        );
    }
    if let Some(path) = args.get("csv") {
        std::fs::write(path, r.to_csv())?;
    }
    Ok(())
}

/// Closed-loop cost (the stage cost with the run's weights along the record, rectangle rule) and
/// the largest `|force|`.
fn cost_and_peak<'a>(
    steps: impl Iterator<Item = (&'a [f64], &'a [f64])>,
    q: &[f64],
    rw: f64,
    dt: f64,
) -> (f64, f64) {
    let (mut cost, mut peak) = (0.0, 0.0f64);
    for (x, u) in steps {
        let l: f64 = (0..4).map(|i| q[i] * x[i] * x[i]).sum::<f64>() + rw * u[0] * u[0];
        cost += dt * l;
        peak = peak.max(u[0].abs());
    }
    (cost, peak)
}

/// The bound's largest violation in newtons (0 when it held; NaN without a bound).
fn violation(peak: f64, method: &str, f_max: f64) -> f64 {
    if method == "none" {
        f64::NAN
    } else {
        (peak - f_max).max(0.0)
    }
}

/// The reference closed loop: at every step the conditions are solved to `ref_tol` at the
/// measured state, then the update applies the solution's first control.
#[allow(clippy::too_many_arguments)]
fn reference(
    mut c: Composition,
    settings: Settings,
    mut plant: Plant,
    x0: &[f64],
    duration: f64,
    q: &[f64],
    rw: f64,
    schedule: Option<(RewardSchedule, ParamIndex)>,
    replay: Option<(Vec<f64>, ParamIndex)>,
    args: &HashMap<String, String>,
) -> Result<(), Box<dyn std::error::Error>> {
    let num = |k: &str, d: f64| -> f64 { args.get(k).map_or(d, |v| v.parse().expect(k)) };
    let (iterations, kmax) = (
        num("ref_iterations", 20.0) as usize,
        num("ref_kmax", 400.0) as usize,
    );
    let tol = num("ref_tol", 1e-8);
    let settings = Settings {
        kmax: kmax.min(settings.stages * 4),
        rtol: 1e-12,
        ..settings
    };
    let mut solver = Solver::new(c.dims(), settings)?;
    solver.initialize(&mut c, 0.0, x0)?;
    let dt = settings.dt;
    let steps = (duration / dt).ceil() as usize;
    let (mut xs, mut us) = (Vec::with_capacity(steps), Vec::with_capacity(steps));
    let (mut f_worst, mut misses, mut newton_total) = (0.0f64, 0usize, 0usize);
    for k in 0..steps {
        let t = k as f64 * dt;
        let x = plant.state().to_vec();
        if let Some((s, index)) = schedule {
            c.set_param_at(index, &[s.at(t)])?;
        }
        if let Some((rs, index)) = &replay {
            c.set_param_at(*index, &[rs[k.min(rs.len() - 1)]])?;
        }
        let (info, f) = solver
            .solve_at(&mut c, t, &x, iterations, kmax, 1e-12, tol)
            .ok_or("reference solve failed")?;
        newton_total += info.iterations;
        f_worst = f_worst.max(f);
        if f > tol {
            misses += 1;
            if f > num("ref_show_above", 1e-6) && misses <= num("ref_show", 0.0) as usize {
                println!(
                    "  t={t:.3} f_norm={f:.3e} newton={} before={:.3e} reverted={}",
                    info.iterations, info.residual_before, info.reverted
                );
            }
        }
        solver.update(&mut c, t, &x)?;
        let u = solver.control().to_vec();
        plant.step(t, &u, dt)?;
        xs.push(x);
        us.push(u);
    }
    let (cost, peak) = cost_and_peak(xs.iter().zip(&us).map(|(x, u)| (&x[..], &u[..])), q, rw, dt);
    let last = plant.state().to_vec();
    let theta = (last[1] + PI).rem_euclid(2.0 * PI) - PI;
    let method = args.get("method").map_or("aux", |m| m.as_str());
    let f_max = num("f_max", 80.0);
    println!(
        "reference=1 method={method} steps={steps} newton_iterations={newton_total} \
         max_f_norm_solved={f_worst:.3e} steps_above_tol={misses} max_abs_force={peak:.2} \
         bound_violation={:.3e} cost={cost:.2} final_p={:.4} final_theta={theta:.4} swung_up={}",
        violation(peak, method, f_max),
        last[0],
        theta.abs() < 0.05 && last[0].abs() < 0.1,
    );
    Ok(())
}
