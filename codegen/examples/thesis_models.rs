//! Demo of the symbolic engine on the thesis's models: prints the generated Rust for the atomic
//! functions of the HMDV model (3.40) and a table of operation counts and cheap-gradient ratios
//! for the HMDV (3.40), the physical model (3.14) and the sensor cone (5.71)-(5.74).
//!
//! Run: `cargo run -p denmpc-codegen --example thesis_models`

#[path = "../tests/common/models.rs"]
mod models;

use denmpc_codegen::{Function, Graph, pretty};
use models::Model;

/// The atomic functions of Table 7.1 that an agent's dynamics and stage cost give, plus the
/// fused stage kernel, each with the op count of the scalar whose gradient it is.
fn atomic_functions(g: &mut Graph, m: &Model) -> Vec<(Function, Option<Function>)> {
    let v = &m.vectors;
    let args = [g.find_vector("t").unwrap(), v.x, v.u, v.p];
    let x = g.vars(v.x);
    let u = g.vars(v.u);
    let mut out = Vec::new();
    let l = Function::new("stage_cost", &args).returns(m.stage_cost);
    let dldx = g.gradient(m.stage_cost, &x);
    let dldu = g.gradient(m.stage_cost, &u);
    out.push((
        Function::new("stage_cost_dx", &args).output("out", dldx),
        Some(l.clone()),
    ));
    out.push((
        Function::new("stage_cost_du", &args).output("out", dldu),
        Some(l.clone()),
    ));
    out.insert(0, (l, None));
    if !m.f.is_empty() {
        let lam = g.vars(v.lambda);
        let lam_f = g.dot(&lam, &m.f);
        let fargs = [args[0], v.x, v.u, v.p, v.lambda];
        let scalar = Function::new("lambda_dot_f", &fargs).returns(lam_f);
        out.push((
            Function::new("dynamics", &args).output("out", m.f.clone()),
            None,
        ));
        let fx = g.gradient(lam_f, &x);
        let fu = g.gradient(lam_f, &u);
        out.push((
            Function::new("dynamics_dx_t_lambda", &fargs).output("out", fx),
            Some(scalar.clone()),
        ));
        out.push((
            Function::new("dynamics_du_t_lambda", &fargs).output("out", fu),
            Some(scalar),
        ));
        let h = g.add(m.stage_cost, lam_f);
        let xu: Vec<_> = x.iter().chain(&u).copied().collect();
        let grad = g.gradient(h, &xu);
        let (hx, hu) = grad.split_at(x.len());
        let hamiltonian = Function::new("hamiltonian", &fargs).returns(h);
        out.push((
            Function::new("stage_kernel", &fargs)
                .doc("Fused dH/dx and dH/du of H = L + lambda^T f, accumulated.")
                .accumulate("dhdx", hx.to_vec())
                .accumulate("dhdu", hu.to_vec()),
            Some(hamiltonian),
        ));
    }
    out
}

fn main() {
    let builders: [fn() -> (Graph, Model); 3] =
        [models::hmdv, models::physical_euler, models::sensor_cone];
    let mut table = String::new();
    for build in builders {
        let (mut g, m) = build();
        let fs = atomic_functions(&mut g, &m);
        if m.name == "hmdv" {
            let all: Vec<Function> = fs.iter().map(|(f, _)| f.clone()).collect();
            let code = pretty(g.emit_functions(&all).expect("emits"));
            println!("// ===== Generated atomic functions of the HMDV model (3.40) =====\n");
            println!("{code}");
        }
        for (f, scalar) in &fs {
            let ops = g.op_counts(f);
            let ratio = scalar.as_ref().map(|s| {
                let base = g.op_counts(s).total();
                format!(
                    "{:.2} (of `{}`: {base})",
                    ops.total() as f64 / base as f64,
                    s.name
                )
            });
            table.push_str(&format!(
                "| {} | {} | {} | {} |\n",
                m.name,
                f.name,
                ops,
                ratio.unwrap_or_else(|| "-".into())
            ));
        }
    }
    println!("// ===== Operation counts and cheap-gradient ratios (bound: 4) =====");
    println!("| model | function | ops | gradient / scalar |\n|---|---|---|---|");
    print!("{table}");
}
