//! Functions with singular or non-smooth points and their gradients there, as documented in
//! `codegen/src/diff.rs`. Shared by `tests/safe_derivatives.rs` (the evaluator) and the
//! `denmpc-tests` crate (the emitted code, compiled), so that both check the same numbers.
//!
//! Every case is a scalar of one vector `x` of [`N`] entries; where a case has two points, `p` is
//! `x[0..3]` and `q` is `x[3..6]`. Expected gradients are closed forms written here in plain
//! `f64`, with the documented choice at the singular point.
#![allow(dead_code)]

use denmpc_codegen::{Graph, Id, VectorId};

/// Length of the argument vector of every case.
pub const N: usize = 6;

/// One function, its gradient, and points with the exact gradient expected there.
pub struct Case {
    pub name: &'static str,
    pub graph: Graph,
    pub x: VectorId,
    pub value: Id,
    pub gradient: Vec<Id>,
    /// Points and the gradients expected there.
    pub checks: Vec<Check>,
}

/// A point and the gradient expected there. At a singular point the expected gradient is the
/// documented choice and must come out exactly; elsewhere to 1e-12 relative.
pub struct Check {
    pub point: [f64; N],
    pub gradient: [f64; N],
    pub singular: bool,
}

fn singular(point: [f64; N], gradient: [f64; N]) -> Check {
    Check {
        point,
        gradient,
        singular: true,
    }
}

fn regular(point: [f64; N], gradient: [f64; N]) -> Check {
    Check {
        point,
        gradient,
        singular: false,
    }
}

fn case(
    name: &'static str,
    build: impl FnOnce(&mut Graph, &[Id]) -> Id,
    checks: Vec<Check>,
) -> Case {
    let mut graph = Graph::new();
    let x = graph.vector("x", N);
    let vars = graph.vars(x);
    let value = build(&mut graph, &vars);
    let gradient = graph.gradient(value, &vars);
    Case {
        name,
        graph,
        x,
        value,
        gradient,
        checks,
    }
}

/// `p - q` for `p = x[0..3]`, `q = x[3..6]`.
fn difference(g: &mut Graph, x: &[Id]) -> Vec<Id> {
    (0..3).map(|i| g.sub(x[i], x[i + 3])).collect()
}

fn norm3(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// Gradient `[s v, -s v]` of a function of `p - q` whose gradient in `p` is `s v`.
fn pq(s: f64, v: [f64; 3]) -> [f64; N] {
    [
        s * v[0],
        s * v[1],
        s * v[2],
        -s * v[0],
        -s * v[1],
        -s * v[2],
    ]
}

fn logistic(z: f64) -> f64 {
    1.0 / (1.0 + (-z).exp())
}

/// Collision-avoidance constants: weight, sigmoid steepness, safety distance.
const K_H: f64 = 10.0;
const K_A: f64 = 4.0;
const D: f64 = 0.5;

/// 2^-30.
const TINY: f64 = 1.0 / (1u64 << 30) as f64;

/// All cases.
pub fn cases() -> Vec<Case> {
    let e = [0.0; N];
    let mut out = vec![
        case(
            "distance |p - q| at p = q",
            |g, x| {
                let d = difference(g, x);
                g.norm(&d)
            },
            vec![
                singular([1.0, -2.0, 0.5, 1.0, -2.0, 0.5], e),
                singular(e, e),
                regular(
                    [1.0, 2.0, 2.0, 0.0, 0.0, 0.0],
                    pq(1.0 / 3.0, [1.0, 2.0, 2.0]),
                ),
                regular(
                    [0.0, 1.0, 1.0, 3.0, 1.0, -3.0],
                    pq(1.0 / 5.0, [-3.0, 0.0, 4.0]),
                ),
            ],
        ),
        case(
            "|p|^2 written norm(p)^2 at p = 0",
            |g, x| {
                let n = g.norm(&x[0..3]);
                g.powi(n, 2)
            },
            vec![
                singular(e, e),
                regular(
                    [1.0, 2.0, 3.0, 0.0, 0.0, 0.0],
                    [2.0, 4.0, 6.0, 0.0, 0.0, 0.0],
                ),
            ],
        ),
        case(
            "|p|^3 at p = 0",
            |g, x| {
                let n = g.norm(&x[0..3]);
                g.powi(n, 3)
            },
            vec![
                singular(e, e),
                // 3 |p| p
                regular(
                    [1.0, 2.0, 2.0, 0.0, 0.0, 0.0],
                    [9.0, 18.0, 18.0, 0.0, 0.0, 0.0],
                ),
            ],
        ),
        case(
            "(|p| - d)^2 at p = 0, d = x[3]",
            |g, x| {
                let n = g.norm(&x[0..3]);
                let r = g.sub(n, x[3]);
                g.powi(r, 2)
            },
            vec![
                // d/dp: the guarded 2 (|p| - d) p / |p| is 0 at p = 0; d/dd = -2 (|p| - d).
                singular(
                    [0.0, 0.0, 0.0, 1.5, 0.0, 0.0],
                    [0.0, 0.0, 0.0, 3.0, 0.0, 0.0],
                ),
                regular(
                    [0.0, 3.0, 4.0, 1.0, 0.0, 0.0],
                    [0.0, 4.8, 6.4, -8.0, 0.0, 0.0],
                ),
            ],
        ),
        case(
            "sqrt(x) at 0",
            |g, x| g.sqrt(x[0]),
            vec![
                singular(e, e),
                regular(
                    [4.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                    [0.25, 0.0, 0.0, 0.0, 0.0, 0.0],
                ),
            ],
        ),
        case(
            "|x| at 0",
            |g, x| g.abs(x[0]),
            vec![
                singular(e, e),
                regular(
                    [-2.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                    [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                ),
            ],
        ),
        case(
            "x^1.5 at 0",
            |g, x| g.powf(x[0], 1.5),
            vec![
                singular(e, e),
                regular(
                    [4.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                    [3.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                ),
            ],
        ),
        case(
            "x^0.5 at 0",
            |g, x| g.powf(x[0], 0.5),
            vec![
                singular(e, e),
                regular(
                    [4.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                    [0.25, 0.0, 0.0, 0.0, 0.0, 0.0],
                ),
            ],
        ),
        case(
            "x^2.5 y at x = 0",
            |g, x| {
                let p = g.powf(x[0], 2.5);
                g.mul(p, x[1])
            },
            vec![
                singular([0.0, 3.0, 0.0, 0.0, 0.0, 0.0], e),
                regular(
                    [4.0, 3.0, 0.0, 0.0, 0.0, 0.0],
                    [2.5 * 8.0 * 3.0, 32.0, 0.0, 0.0, 0.0, 0.0],
                ),
            ],
        ),
        case(
            "atan2(y, x) at the origin",
            |g, x| g.atan2(x[1], x[0]),
            vec![
                singular(e, e),
                regular(
                    [1.0, 1.0, 0.0, 0.0, 0.0, 0.0],
                    [-0.5, 0.5, 0.0, 0.0, 0.0, 0.0],
                ),
            ],
        ),
        case(
            "collision avoidance kH sig(d^2 - |po - p|^2, kA) at po = p",
            |g, x| {
                let diff = difference(g, x);
                let n = g.norm(&diff);
                let n2 = g.powi(n, 2);
                let d2 = g.constant(D * D);
                let c = g.sub(d2, n2);
                let ka = g.constant(K_A);
                let s = g.sig(c, ka);
                let kh = g.constant(K_H);
                g.mul(kh, s)
            },
            {
                // d/dpo = kH kA s (1 - s) (-2 (po - p)), s = sig(kA (d^2 - |po - p|^2)).
                let grad = |v: [f64; 3]| {
                    let s = logistic(K_A * (D * D - norm3(v).powi(2)));
                    pq(-2.0 * K_H * K_A * s * (1.0 - s), v)
                };
                vec![
                    singular([0.3, -1.0, 2.0, 0.3, -1.0, 2.0], e),
                    regular([0.3, 0.0, 0.0, 0.0, 0.2, 0.0], grad([0.3, -0.2, 0.0])),
                ]
            },
        ),
        case(
            "collision avoidance kH sig(d - |po - p|, kA) at po = p",
            |g, x| {
                let diff = difference(g, x);
                let n = g.norm(&diff);
                let d = g.constant(D);
                let c = g.sub(d, n);
                let ka = g.constant(K_A);
                let s = g.sig(c, ka);
                let kh = g.constant(K_H);
                g.mul(kh, s)
            },
            {
                // d/dpo = -kH kA s (1 - s) (po - p) / |po - p|; the distance's gradient is 0 at 0.
                let grad = |v: [f64; 3]| {
                    let n = norm3(v);
                    let s = logistic(K_A * (D - n));
                    pq(-K_H * K_A * s * (1.0 - s) / n, v)
                };
                vec![
                    singular([0.3, -1.0, 2.0, 0.3, -1.0, 2.0], e),
                    regular([0.3, 0.0, 0.0, 0.0, 0.2, 0.0], grad([0.3, -0.2, 0.0])),
                ]
            },
        ),
    ];
    // Near (not at) singularities the true, finite derivative comes out.
    out.push(case(
        "ln(x) near 0",
        |g, x| g.ln(x[0]),
        vec![regular(
            [1e-300, 0.0, 0.0, 0.0, 0.0, 0.0],
            [1e300, 0.0, 0.0, 0.0, 0.0, 0.0],
        )],
    ));
    out.push(case(
        "y / x near x = 0",
        |g, x| g.div(x[1], x[0]),
        vec![regular(
            [1e-150, 2.0, 0.0, 0.0, 0.0, 0.0],
            [-2e300, 1e150, 0.0, 0.0, 0.0, 0.0],
        )],
    ));
    out.push(case(
        "ln |p| near p = 0",
        |g, x| {
            let n = g.norm(&x[0..3]);
            g.ln(n)
        },
        // p / |p|^2
        vec![regular(
            [3e-100, 0.0, 4e-100, 0.0, 0.0, 0.0],
            [1.2e99, 0.0, 1.6e99, 0.0, 0.0, 0.0],
        )],
    ));
    out.push(case(
        "|p - q| near p = q",
        |g, x| {
            let d = difference(g, x);
            g.norm(&d)
        },
        // p - q = (3, 0, 4) 2^-30 exactly, so |p - q| = 5 2^-30.
        vec![regular(
            [1.0 + 3.0 * TINY, 2.0, 4.0 * TINY, 1.0, 2.0, 0.0],
            pq(1.0, [0.6, 0.0, 0.8]),
        )],
    ));
    out
}

/// `actual` matches `expected`: exactly at singular points, to 1e-12 relative elsewhere.
pub fn matches(actual: f64, expected: f64, check: &Check) -> bool {
    if check.singular {
        actual == expected
    } else {
        (actual - expected).abs() <= 1e-12 * expected.abs()
    }
}
