//! Benchmark of differentiating and emitting a large bundle: the MUAV end-effector position
//! (6.8) built from its transform chain (6.1)-(6.5) (`tests/common/models.rs`).
//!
//! Per run, on a fresh graph: build p_E; differentiate (the transposed Jacobian product
//! `(dp_E/dx)^T w` as the gradient of `w^T p_E`, the full 3x9 Jacobian as three gradients, and
//! the forward-mode product `(dp_E/dx) v`); emit the bundle; prettyprint it. Prints median and
//! minimum wall times per phase, node counts, op counts and cheap-gradient ratios.
//!
//! Run: `cargo bench -p denmpc-codegen --bench muav_fk`

#[path = "../tests/common/models.rs"]
mod models;

use std::time::{Duration, Instant};

use denmpc_codegen::{Function, Graph, Id, pretty};

const RUNS: usize = 51;

/// The result of one run.
struct Run {
    times: [Duration; 4],
    graph: Graph,
    /// Node counts after building and after differentiating.
    nodes: [usize; 2],
    functions: Vec<Function>,
    /// The scalar `w^T p_E` the transposed product is the gradient of.
    scalar: Function,
    lines: usize,
}

fn run() -> Run {
    let t0 = Instant::now();
    let (mut g, x, p, pe) = models::muav_end_effector();
    let t1 = Instant::now();
    let built = g.len();
    let w = g.vector("w", 3);
    let v = g.vector("v", 9);
    let (xs, ws, vs) = (g.vars(x), g.vars(w), g.vars(v));
    let wpe = g.dot(&ws, &pe);
    let product = g.gradient(wpe, &xs);
    let jacobian: Vec<Id> = pe.iter().flat_map(|&c| g.gradient(c, &xs)).collect();
    let forward = g.jvp(&pe, &xs, &vs);
    let t2 = Instant::now();
    let differentiated = g.len();
    let functions = vec![
        Function::new("p_e", &[x, p]).output("out", pe.to_vec()),
        Function::new("p_e_dx_t_w", &[x, p, w]).output("out", product.clone()),
        Function::new("p_e_jacobian", &[x, p])
            .doc("Row-major 3x9 Jacobian of the end-effector position.")
            .output("out", jacobian.clone()),
        Function::new("p_e_dx_v", &[x, p, v]).output("out", forward.clone()),
        Function::new("p_e_bundle", &[x, p, w, v])
            .doc("All of the above in one function, sharing temporaries.")
            .output("p_e", pe.to_vec())
            .output("dx_t_w", product)
            .output("jacobian", jacobian)
            .output("dx_v", forward),
    ];
    let tokens = g.emit_functions(&functions).expect("emits");
    let t3 = Instant::now();
    let code = pretty(tokens);
    let t4 = Instant::now();
    Run {
        times: [t1 - t0, t2 - t1, t3 - t2, t4 - t3],
        graph: g,
        nodes: [built, differentiated],
        functions,
        scalar: Function::new("w_dot_p_e", &[x, p, w]).returns(wpe),
        lines: code.lines().count(),
    }
}

fn micros(d: Duration) -> f64 {
    d.as_secs_f64() * 1e6
}

/// The derivatives agree with each other at a point: `J^T w` and `J v` from the Jacobian.
fn sanity_check(r: &Run) {
    let g = &r.graph;
    let [x, p, w, v] = ["x", "p", "w", "v"].map(|n| g.find_vector(n).unwrap());
    let xs = [0.1, -0.2, 1.3, 0.9, 0.1, -0.3, 0.2, 0.7, -0.4];
    let ps = [0.05, 0.0, -0.1, 0.2, 0.01, 0.03, 0.1, 0.3, 0.25];
    let (ws, vs) = (
        [1.0, -2.0, 0.5],
        [0.3, 0.1, -0.2, 0.5, 0.4, -0.1, 0.2, 1.0, -0.7],
    );
    let inputs = [(x, &xs[..]), (p, &ps[..]), (w, &ws[..]), (v, &vs[..])];
    let out = |k: usize| g.eval(&r.functions[k].outputs[0].values, &inputs);
    let (jtw, jac, jv) = (out(1), out(2), out(3));
    for j in 0..9 {
        let expected: f64 = (0..3).map(|i| ws[i] * jac[9 * i + j]).sum();
        assert!((jtw[j] - expected).abs() <= 1e-12 * (1.0 + expected.abs()));
    }
    for i in 0..3 {
        let expected: f64 = (0..9).map(|j| jac[9 * i + j] * vs[j]).sum();
        assert!((jv[i] - expected).abs() <= 1e-12 * (1.0 + expected.abs()));
    }
}

fn main() {
    let mut runs: Vec<Run> = (0..RUNS).map(|_| run()).collect();
    println!("MUAV end-effector position (6.8): {RUNS} runs, fresh graph each\n");
    println!("| phase | median (us) | min (us) |\n|---|---|---|");
    let phases = ["build p_E", "differentiate", "emit bundle", "prettyplease"];
    for (k, phase) in phases.iter().enumerate() {
        let mut t: Vec<Duration> = runs.iter().map(|r| r.times[k]).collect();
        t.sort();
        println!(
            "| {phase} | {:.1} | {:.1} |",
            micros(t[t.len() / 2]),
            micros(t[0])
        );
    }
    let mut totals: Vec<Duration> = runs.iter().map(|r| r.times.iter().sum()).collect();
    totals.sort();
    println!(
        "| total | {:.1} | {:.1} |",
        micros(totals[totals.len() / 2]),
        micros(totals[0])
    );

    let r = runs.pop().expect("at least one run");
    sanity_check(&r);
    let g = &r.graph;
    println!(
        "\nnodes: {} after building p_E, {} after differentiating; emitted code: {} lines\n",
        r.nodes[0], r.nodes[1], r.lines
    );
    let ops = |f: &Function| g.op_counts(f);
    let pe_ops = ops(&r.functions[0]).total();
    let scalar_ops = ops(&r.scalar).total();
    println!("| function | ops | ratio | of |\n|---|---|---|---|");
    println!("| {} | {} | - | - |", r.scalar.name, ops(&r.scalar));
    let reference = [
        None,
        Some(("w_dot_p_e", scalar_ops)),
        Some(("3 x p_e", 3 * pe_ops)),
        Some(("p_e", pe_ops)),
        None,
    ];
    for (f, reference) in r.functions.iter().zip(reference) {
        let o = ops(f);
        let (ratio, of) = match reference {
            Some((name, base)) => (format!("{:.2}", o.total() as f64 / base as f64), name),
            None => ("-".to_string(), "-"),
        };
        println!("| {} | {o} | {ratio} | {of} |", f.name);
    }
    let separate: usize = r.functions[..4].iter().map(|f| ops(f).total()).sum();
    println!(
        "\nbundle: {} ops in one function vs {separate} in four separate ones (shared temporaries)",
        ops(&r.functions[4]).total()
    );
}
