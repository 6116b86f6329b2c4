//! Cart-pole swing-up with a bounded force, as a closed loop, for comparing inequality methods
//! and solver settings side by side (BENCHMARKS.md, "Bounded inputs").
//!
//! ```text
//! cargo run --release -p denmpc-problems --example swing_up -- method=aux kmax=5
//! ```
//!
//! Arguments `key=value`: `method` (aux | barrier | none), `f_max`, `reward`, `nu_min`,
//! `weight` (barrier), `delta`, `n` (stages), `horizon`, `alpha`, `dt`, `zeta`, `kmax`, `h`,
//! `rtol`, `plant` (euler | rk4), `substeps`, `duration`, `shooting` (multiple | single),
//! `csv` (path: writes the record). Prints one line of `key=value` results.

use std::collections::HashMap;
use std::f64::consts::PI;

use denmpc::closed_loop::{ClosedLoop, StepStatus};
use denmpc::compose::{AddOptions, Composition};
use denmpc::sim::{Integrator, Plant};
use denmpc::solver::{Settings, Shooting, Status};
use denmpc_problems::models::{CartPole, ForceLimitAuxiliary, ForceLimitBarrier};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: HashMap<String, String> = std::env::args()
        .skip(1)
        .filter_map(|a| {
            a.split_once('=')
                .map(|(k, v)| (k.to_string(), v.to_string()))
        })
        .collect();
    let num = |k: &str, d: f64| -> f64 { args.get(k).map_or(d, |v| v.parse().expect(k)) };
    let text = |k: &str, d: &str| -> String { args.get(k).cloned().unwrap_or_else(|| d.into()) };

    let f_max = num("f_max", 80.0);
    let method = text("method", "aux");
    let mut c = Composition::new();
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
            c.add_constraint(
                Box::new(ForceLimitAuxiliary),
                agent,
                AddOptions::default().with_params(p),
            )?;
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
    let mut cl = ClosedLoop::new(c, settings)?;
    cl.add_plant(agent, plant)?;
    let duration = num("duration", 5.0);
    let every = num("every", 0.0) as usize;
    let summary = if every > 0 {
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

    // Closed-loop cost: the stage cost of the agent's defaults along the run (rectangle rule).
    let mut cost = 0.0;
    let mut f_abs_max: f64 = 0.0;
    for k in 0..r.len() {
        let (Some(x), Some(u)) = (r.x_at(k), r.u_at(k)) else {
            continue;
        };
        let l: f64 = (0..4).map(|i| q[i] * x[i] * x[i]).sum::<f64>() + rw * u[0] * u[0];
        cost += dt * l;
        f_abs_max = f_abs_max.max(u[0].abs());
    }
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
         max_abs_force={f_abs_max:.2} cost={cost:.2} final_p={:.4} final_theta={:.4} \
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
