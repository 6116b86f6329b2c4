//! The GMRES dimension of every scenario's closed loops: `N nw` when the auxiliary variables
//! were iterated by GMRES (before they were condensed) and `N (nu + neq)` now.
//!
//! ```text
//! cargo run --release -p denmpc-problems --example gmres_dims
//! ```

use denmpc_problems::scenarios::{self, Options};

fn main() {
    println!(
        "| scenario | run | N | nu | neq | naux | N nw (iterated aux) | N (nu + neq) (condensed) |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for s in scenarios::all() {
        let Ok(prepared) = (s.build)(&Options::default()) else {
            println!("| {} | (build failed) |", s.id);
            continue;
        };
        for run in &prepared.runs {
            let solver = run.closed_loop.solver();
            let d = solver.dims();
            let n = solver.settings().stages;
            println!(
                "| {} | {} | {n} | {} | {} | {} | {} | {} |",
                s.id,
                run.label,
                d.nu,
                d.neq,
                d.naux,
                n * d.nw(),
                solver.gmres_dimension()
            );
        }
    }
}
