//! The cheap-gradient bound: every generated gradient costs at most 4 times the operations of
//! the scalar it is the gradient of (issue requirement 3). Deterministic operation counts of the
//! emitted code, not timings.
//!
//! Covered: the atomic functions of the HMDV model (3.40), the physical model with Euler angles
//! (3.14) and the sensor cone (5.71)-(5.74) (stage cost gradients dL/dx and dL/du, the
//! transposed products (df/dx)^T lambda and (df/du)^T lambda as gradients of lambda^T f, and the
//! fused dH/dx, dH/du of H = L + lambda^T f), and the MUAV end-effector position (6.8): the
//! gradient of w^T p_E against p_E . w.
//!
//! The table is printed (`cargo test --test cheap_gradient -- --nocapture`) and snapshotted, so
//! a change of any count shows in review.

#[path = "common/models.rs"]
mod models;

use denmpc_codegen::{Function, Graph};

const BOUND: f64 = 4.0;

struct Row {
    model: &'static str,
    gradient: String,
    gradient_ops: usize,
    scalar: String,
    scalar_ops: usize,
}

impl Row {
    fn ratio(&self) -> f64 {
        self.gradient_ops as f64 / self.scalar_ops as f64
    }
}

fn row(g: &Graph, model: &'static str, gradient: &Function, scalar: &Function) -> Row {
    Row {
        model,
        gradient: gradient.name.clone(),
        gradient_ops: g.op_counts(gradient).total(),
        scalar: scalar.name.clone(),
        scalar_ops: g.op_counts(scalar).total(),
    }
}

fn rows() -> Vec<Row> {
    let mut rows = Vec::new();
    let builders: [fn() -> (Graph, models::Model); 3] =
        [models::hmdv, models::physical_euler, models::sensor_cone];
    for build in builders {
        let (mut g, m) = build();
        for (f, scalar) in models::atomic_functions(&mut g, &m) {
            if let Some(s) = scalar {
                rows.push(row(&g, m.name, &f, &s));
            }
        }
    }
    let (mut g, x, p, pe) = models::muav_end_effector();
    let w = g.vector("w", 3);
    let ws = g.vars(w);
    let wpe = g.dot(&ws, &pe);
    let xs = g.vars(x);
    let grad = g.gradient(wpe, &xs);
    let scalar = Function::new("w_dot_p_e", &[x, p, w]).returns(wpe);
    let gradient = Function::new("p_e_dx_t_w", &[x, p, w]).output("out", grad);
    rows.push(row(&g, "muav_end_effector", &gradient, &scalar));
    rows
}

fn table(rows: &[Row]) -> String {
    let mut t = String::from(
        "| model | gradient | gradient ops | scalar | scalar ops | ratio |\n|---|---|---|---|---|---|\n",
    );
    for r in rows {
        t.push_str(&format!(
            "| {} | {} | {} | {} | {} | {:.2} |\n",
            r.model,
            r.gradient,
            r.gradient_ops,
            r.scalar,
            r.scalar_ops,
            r.ratio()
        ));
    }
    t
}

#[test]
fn gradients_cost_at_most_four_times_their_scalar() {
    let rows = rows();
    let table = table(&rows);
    println!("{table}");
    assert_eq!(
        rows.len(),
        5 + 5 + 2 + 1,
        "every gradient of the four models"
    );
    let over: Vec<&Row> = rows.iter().filter(|r| r.ratio() > BOUND).collect();
    assert!(
        over.is_empty(),
        "over the cheap-gradient bound {BOUND}:\n{table}"
    );
    insta::assert_snapshot!("cheap_gradient_table", table);
}
