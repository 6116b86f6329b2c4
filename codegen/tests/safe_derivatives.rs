//! Safe derivatives: the documented choices at non-smooth points (module doc of
//! `codegen/src/diff.rs`) and finite derivatives near singular points.
//!
//! The cases live in `common/singular.rs`, which the `denmpc-tests` crate shares to check the
//! same numbers on the emitted code after compilation.

#[path = "common/singular.rs"]
mod singular;

use denmpc_codegen::{Function, Graph, Id, Node, pretty};
use singular::{Case, N};

/// The function of a case as emitted: value returned, gradient written to `grad`.
fn function(case: &Case) -> Function {
    Function::new("case", &[case.x])
        .output("grad", case.gradient.clone())
        .returns(case.value)
}

/// Every case, every point: the value is finite, and the reverse-mode gradient and the
/// forward-mode derivatives (one per variable) are finite and equal the expected gradient
/// (exactly the documented choice at singular points).
#[test]
fn gradients_are_finite_and_the_documented_choice() {
    let mut failures = Vec::new();
    for mut case in singular::cases() {
        case.graph
            .emit_function(&function(&case))
            .unwrap_or_else(|e| panic!("{}: {e}", case.name));
        let vars = case.graph.vars(case.x);
        let forward: Vec<Id> = vars
            .iter()
            .map(|&v| case.graph.derivative(case.value, v))
            .collect();
        for check in &case.checks {
            let inputs = [(case.x, &check.point[..])];
            let value = case.graph.eval_f64(case.value, &inputs);
            let reverse = case.graph.eval(&case.gradient, &inputs);
            let forward = case.graph.eval(&forward, &inputs);
            if !value.is_finite() {
                failures.push(format!("{}: value {value} at {:?}", case.name, check.point));
            }
            for j in 0..N {
                let expected = check.gradient[j];
                for (mode, actual) in [("reverse", reverse[j]), ("forward", forward[j])] {
                    if !actual.is_finite() || !singular::matches(actual, expected, check) {
                        failures.push(format!(
                            "{}: {mode} d/dx[{j}] = {actual:e}, expected {expected:e} at {:?}",
                            case.name, check.point
                        ));
                    }
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The Euclidean distance between two 3-vectors: its gradient at coincident points is exactly
/// zero, through one guarded division that the emitted code shows.
#[test]
fn distance_gradient_is_guarded_in_emitted_code() {
    let mut g = Graph::new();
    let p1 = g.vector("p1", 3);
    let p2 = g.vector("p2", 3);
    let (a, b) = (g.vars(p1), g.vars(p2));
    let d: Vec<Id> = a.iter().zip(&b).map(|(&x, &y)| g.sub(x, y)).collect();
    let dist = g.norm(&d);
    let wrt: Vec<Id> = a.iter().chain(&b).copied().collect();
    let grad = g.gradient(dist, &wrt);
    let same = [0.5, -1.0, 2.0];
    let at = g.eval(&grad, &[(p1, &same), (p2, &same)]);
    assert!(at.iter().all(|&v| v == 0.0), "{at:?}");
    let guarded = g
        .reachable(&grad)
        .into_iter()
        .filter(|&id| matches!(g.node(id), Node::SafeDiv(..)))
        .count();
    assert_eq!(guarded, 1, "one guarded division shared by all six entries");
    let f = Function::new("distance_grad", &[p1, p2]).output("out", grad);
    let code = pretty(g.emit_function(&f).unwrap());
    assert!(code.contains("== 0.0 { 0.0 } else {"), "{code}");
    assert_eq!(code.matches(" / ").count(), 1, "one division:\n{code}");
    assert_eq!(
        code.matches(".sqrt()").count(),
        1,
        "the norm computed once:\n{code}"
    );
}

/// `sign` has derivative 0 everywhere, so its gradient is the constant 0, not a node that
/// evaluates to 0.
#[test]
fn sign_has_zero_derivative() {
    let mut g = Graph::new();
    let x = g.vector("x", 1);
    let x0 = g.var(x, 0);
    let s = g.func(denmpc_codegen::Func::Sign, x0);
    let f = g.mul(s, x0);
    let grad = g.gradient(s, &[x0]);
    assert!(g.is_const(grad[0], 0.0));
    // |x| written sign(x) x: derivative sign(x), 0 at 0.
    let grad = g.gradient(f, &[x0]);
    for (at, expected) in [(0.0, 0.0), (-3.0, -1.0), (2.0, 1.0)] {
        assert_eq!(g.eval_f64(grad[0], &[(x, &[at])]), expected);
    }
}
