//! Demo of the symbolic engine on the thesis's models: prints the generated Rust for the atomic
//! functions of the HMDV model (3.40) and a table of operation counts and cheap-gradient ratios
//! for the HMDV (3.40), the physical model (3.14) and the sensor cone (5.71)-(5.74).
//!
//! Run: `cargo run -p denmpc-codegen --example thesis_models`

#[path = "../tests/common/models.rs"]
mod models;

use denmpc_codegen::{Function, Graph, pretty};
use models::{Model, atomic_functions};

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
