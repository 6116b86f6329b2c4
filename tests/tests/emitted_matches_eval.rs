//! The emitted code, compiled, computes what the evaluator computes.
//!
//! `build.rs` emits Rust for random expressions (`shared/random_expressions.rs`) and for the
//! singular-point cases of `codegen/tests/common/singular.rs`; this test regenerates the same
//! graphs from the same seed and compares the compiled functions with `Graph::eval` at random
//! points (some coordinates exactly 0, so that guarded divisions take both branches).

#[path = "../shared/random_expressions.rs"]
mod random_expressions;

#[path = "../../codegen/tests/common/singular.rs"]
mod singular;

/// The code emitted by `build.rs`.
mod emitted {
    include!(concat!(env!("OUT_DIR"), "/emitted.rs"));
}

use random_expressions::{NVARS, Rng};

const POINTS: usize = 25;

/// Equal to 1e-12 relative; NaN matches NaN (both sides must fail alike).
fn agree(compiled: f64, evaluated: f64) -> bool {
    compiled == evaluated
        || (compiled.is_nan() && evaluated.is_nan())
        || (compiled - evaluated).abs() <= 1e-12 * compiled.abs().max(evaluated.abs())
}

#[derive(Default, Debug)]
struct Tally {
    compared: usize,
    finite: usize,
    bit_identical: usize,
}

impl Tally {
    fn record(&mut self, compiled: f64, evaluated: f64) {
        self.compared += 1;
        self.finite += usize::from(evaluated.is_finite());
        self.bit_identical += usize::from(compiled.to_bits() == evaluated.to_bits());
    }
}

#[test]
fn random_expressions_compiled_equal_the_evaluator() {
    let e = random_expressions::generate();
    assert_eq!(
        emitted::RANDOM.len(),
        e.values.len(),
        "build.rs and test disagree"
    );
    let mut rng = Rng::new(random_expressions::SEED ^ 0x0bad_5eed);
    let mut tally = Tally::default();
    let mut failures = Vec::new();
    for (k, (value, gradient, fused)) in emitted::RANDOM.iter().enumerate() {
        for _ in 0..POINTS {
            let p: [f64; NVARS] = std::array::from_fn(|_| {
                if rng.below(5) == 0 {
                    0.0
                } else {
                    rng.uniform(-2.0, 2.0)
                }
            });
            let (x, y, t) = ([p[0], p[1], p[2]], [p[3], p[4]], p[5]);
            let inputs = [(e.t, &[t][..]), (e.x, &x[..]), (e.y, &y[..])];
            let value_eval = e.graph.eval_f64(e.values[k], &inputs);
            let gradient_eval = e.graph.eval(&e.gradients[k], &inputs);

            let value_compiled = value(t, &x, &y);
            let mut gradient_compiled = [f64::NAN; NVARS];
            gradient(t, &x, &y, &mut gradient_compiled);
            // `fused_k` accumulates into `grad` (`+=`) and returns the value.
            let mut accumulated = [1.0; NVARS];
            let fused_value = fused(t, &x, &y, &mut accumulated);

            let mut compare = |what: String, compiled: f64, evaluated: f64| {
                tally.record(compiled, evaluated);
                if !agree(compiled, evaluated) {
                    failures.push(format!(
                        "expression {k} at {p:?}: {what}: compiled {compiled:e}, evaluated {evaluated:e}\n  {}",
                        e.graph.sexpr(e.values[k])
                    ));
                }
            };
            compare("value".into(), value_compiled, value_eval);
            compare("fused value".into(), fused_value, value_eval);
            for j in 0..NVARS {
                compare(
                    format!("d/d var {j}"),
                    gradient_compiled[j],
                    gradient_eval[j],
                );
                compare(
                    format!("accumulated d/d var {j}"),
                    accumulated[j],
                    1.0 + gradient_eval[j],
                );
            }
        }
    }
    println!("{tally:?}");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert!(
        tally.finite * 10 >= tally.compared * 8,
        "most comparisons are of finite numbers: {tally:?}"
    );
}

/// The emitted code at the singular points: finite, the documented choice exactly, and equal to
/// the evaluator.
#[test]
fn singular_cases_compiled_are_finite_and_the_documented_choice() {
    let cases = singular::cases();
    assert_eq!(
        emitted::SINGULAR.len(),
        cases.len(),
        "build.rs and test disagree"
    );
    let mut failures = Vec::new();
    for (case, f) in cases.iter().zip(emitted::SINGULAR) {
        for check in &case.checks {
            let mut grad = [f64::NAN; singular::N];
            let value = f(&check.point, &mut grad);
            let inputs = [(case.x, &check.point[..])];
            let value_eval = case.graph.eval_f64(case.value, &inputs);
            let grad_eval = case.graph.eval(&case.gradient, &inputs);
            if !value.is_finite() || !agree(value, value_eval) {
                failures.push(format!("{}: value {value:e} vs {value_eval:e}", case.name));
            }
            for j in 0..singular::N {
                let (compiled, expected) = (grad[j], check.gradient[j]);
                if !compiled.is_finite()
                    || !singular::matches(compiled, expected, check)
                    || !agree(compiled, grad_eval[j])
                {
                    failures.push(format!(
                        "{}: d/dx[{j}] compiled {compiled:e}, expected {expected:e}, \
                         evaluated {:e} at {:?}",
                        case.name, grad_eval[j], check.point
                    ));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
