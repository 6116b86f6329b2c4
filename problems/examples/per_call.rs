//! Instructions per `Ocp` call, fixed (`ocp!`) vs modular (`Composition`) composition of the
//! same components, for a profiler: each function is called 10,000 times with the same inputs
//! from one `#[inline(never)]` driver per function, so that callgrind's inclusive count of a
//! driver divided by 10,000 is the cost of one call.
//!
//! ```sh
//! cargo build --release -p denmpc-problems --example per_call
//! valgrind --tool=callgrind --callgrind-out-file=cg.out target/release/examples/per_call formation
//! callgrind_annotate --inclusive=yes cg.out | grep -E '=> .*per_call::run_'
//! ```
//!
//! Each driver appears twice (fixed first, then modular). Problems: `one` (one RHMY agent),
//! `limits` (with auxiliary-variable input limits), `pair` (two agents and the formation
//! coupling), `formation` (the §7.5.1 problem, the default).

use std::hint::black_box;

use denmpc::{Composition, Ocp};
use denmpc_problems::fixed::FormationFixed;
use denmpc_problems::models::Rhmy;
use denmpc_problems::terms::{FormationDistance, InputLimitsAuxiliary};

denmpc_macros::ocp! {
    /// One RHMY agent.
    pub struct OneAgent { agent a: Rhmy; }
}
denmpc_macros::ocp! {
    /// One RHMY agent with auxiliary-variable input limits.
    pub struct AgentLimits { agent a: Rhmy; constraint InputLimitsAuxiliary on a; }
}
denmpc_macros::ocp! {
    /// Two RHMY agents and the formation distance coupling.
    pub struct Pair { agent a: Rhmy; agent b: Rhmy; coupling FormationDistance(a, b); }
}

const CALLS: usize = 10_000;

#[inline(never)]
fn run_stage<O: Ocp>(o: &mut O, x: &[f64], w: &[f64], l: &[f64], g: &mut [f64], r: &mut [f64]) {
    for k in 0..CALLS {
        o.stage(
            black_box(k as f64 * 1e-3),
            black_box(x),
            black_box(w),
            None,
            black_box(l),
            g,
            r,
        );
    }
}

#[inline(never)]
fn run_dynamics<O: Ocp>(o: &mut O, x: &[f64], w: &[f64], dx: &mut [f64]) {
    for k in 0..CALLS {
        o.dynamics(black_box(k as f64 * 1e-3), black_box(x), black_box(w), dx);
    }
}

#[inline(never)]
fn run_final_costate<O: Ocp>(o: &mut O, x: &[f64], lambda: &mut [f64]) {
    for k in 0..CALLS {
        o.final_costate(black_box(k as f64 * 1e-3), black_box(x), lambda);
    }
}

/// Calls every driver on the fixed composition, then on the modular one.
fn measure<F: Ocp>(mut fixed: F, modular: Result<Composition, denmpc::ComposeError>) {
    let mut modular = modular.expect("the components compose");
    let d = fixed.dims();
    let x: Vec<f64> = (0..d.nx).map(|k| 0.1 * k as f64).collect();
    let mut w: Vec<f64> = (0..d.nw()).map(|k| 0.01 * k as f64).collect();
    // Positive slacks: the physical branch of auxiliary-variable rows.
    w[d.nu + d.neq..].fill(0.5);
    let (mut g, mut r) = (vec![0.0; d.nx], vec![0.0; d.nw()]);
    run_stage(&mut fixed, &x, &w, &x, &mut g, &mut r);
    run_stage(&mut modular, &x, &w, &x, &mut g, &mut r);
    run_dynamics(&mut fixed, &x, &w, &mut g);
    run_dynamics(&mut modular, &x, &w, &mut g);
    run_final_costate(&mut fixed, &x, &mut g);
    run_final_costate(&mut modular, &x, &mut g);
    println!("{}", g[0] + r[0]);
}

fn main() {
    match std::env::args().nth(1).as_deref().unwrap_or("formation") {
        "one" => measure(OneAgent::default(), OneAgent::default().modular()),
        "limits" => measure(AgentLimits::default(), AgentLimits::default().modular()),
        "pair" => measure(Pair::default(), Pair::default().modular()),
        "formation" => measure(
            FormationFixed::default(),
            FormationFixed::default().modular(),
        ),
        other => {
            eprintln!("unknown problem `{other}` (one, limits, pair, formation)");
            std::process::exit(2);
        }
    }
}
