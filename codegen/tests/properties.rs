//! Property tests on random expressions.
//!
//! A random expression is first a plain tree ([`Expr`]) that knows nothing of the engine. It is
//! built into a [`Graph`] through the simplifying constructors and checked against oracles that
//! share no code with `build.rs` or `diff.rs`:
//!
//! - values: the tree interpreted directly ([`raw`], in `f64`);
//! - derivatives: the tree interpreted in forward-mode dual numbers ([`Dual`], with derivative
//!   formulas written independently of `diff.rs`, e.g. `tan' = 1 / cos^2`), and central finite
//!   differences of the `f64` interpretation (with Richardson extrapolation).
//!
//! Points where the comparison means nothing are skipped: non-finite values, and values whose
//! running rounding-error bound ([`Cond`]) is large (cancellation, branch cuts, discontinuities)
//! or that sit on a kink (`|x|`, `sign`, `sqrt` near 0). Derivative tolerances are scaled by the
//! spread of the dual oracle under tiny random perturbations of every intermediate value and
//! derivative ([`Perturb`]) plus 1e-12 times the magnitude of the derivative's terms
//! ([`Scale`]), so that ill-conditioned derivatives are compared loosely and well-conditioned
//! ones tightly (to about 1e-9). [`checks_are_not_vacuous`] makes sure most points are actually
//! compared, and [`hard_cases`] keeps the cases that shaped these rules.
//!
//! Run longer with `PROPTEST_CASES=20000 cargo test --release -p denmpc-codegen --test
//! properties`; it passed 250 000 cases per property when written.

#[path = "common/dual.rs"]
mod dual;
use denmpc_codegen::{Func, Function, Graph, Id, Number, VectorId, pretty};
use dual::{Dual, sgn};
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::{Config, TestRunner};

// ---------------------------------------------------------------------------------------------
// Random expression trees.

/// Variable slots: `x[0..3]`, `y[0..2]`, the scalar `t`.
const NVARS: usize = 6;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Bin {
    Add,
    Sub,
    Mul,
    Div,
    Atan2,
    /// `sig(a, b) = 1 / (1 + exp(-b a))`.
    Sig,
    /// The Euclidean norm `|(a, b)|`, built with [`Graph::norm`].
    Norm,
}

#[derive(Clone, Debug)]
enum Expr {
    Const(f64),
    Var(usize),
    Bin(Bin, Box<Expr>, Box<Expr>),
    Neg(Box<Expr>),
    Powi(Box<Expr>, i32),
    Powf(Box<Expr>, f64),
    Func(Func, Box<Expr>),
}

fn leaf() -> impl Strategy<Value = Expr> {
    prop_oneof![
        4 => (0..NVARS).prop_map(Expr::Var),
        1 => prop::sample::select(vec![0.0, 1.0, -1.0, 2.0, 0.5, 3.0]).prop_map(Expr::Const),
        1 => (-3.0..3.0f64).prop_map(Expr::Const),
    ]
}

fn bin() -> impl Strategy<Value = Bin> {
    prop::sample::select(vec![
        Bin::Add,
        Bin::Sub,
        Bin::Mul,
        Bin::Div,
        Bin::Atan2,
        Bin::Sig,
        Bin::Norm,
    ])
}

/// Random trees over all node kinds: at most 5 levels of recursion (a related-operand shape
/// spans two levels), about 40 nodes at most.
fn expr() -> impl Strategy<Value = Expr> {
    leaf().prop_recursive(5, 40, 2, |inner| {
        let b = |e: Expr| Box::new(e);
        prop_oneof![
            4 => (bin(), inner.clone(), inner.clone()).prop_map(move |(op, x, y)| Expr::Bin(op, b(x), b(y))),
            // Related operands, which the simplification rules are about: the same operand twice
            // (x - x, x / x, x x = x^2, atan2(x, x)), a multiple of it (c x + x, c x - x,
            // x / (c x)), and an operand inside the other ((x + y) - x, x (x y), x - (x - y)).
            1 => (bin(), inner.clone()).prop_map(move |(op, x)| Expr::Bin(op, b(x.clone()), b(x))),
            1 => (bin(), inner.clone(), prop::sample::select(vec![-1.0, 2.0, 0.5, -3.0]))
                .prop_map(move |(op, x, c)| {
                    let cx = Expr::Bin(Bin::Mul, b(Expr::Const(c)), b(x.clone()));
                    Expr::Bin(op, b(cx), b(x))
                }),
            1 => (bin(), bin(), any::<bool>(), inner.clone(), inner.clone())
                .prop_map(move |(op, inner_op, swap, x, y)| {
                    let xy = Expr::Bin(inner_op, b(x.clone()), b(y));
                    if swap { Expr::Bin(op, b(xy), b(x)) } else { Expr::Bin(op, b(x), b(xy)) }
                }),
            1 => inner.clone().prop_map(move |x| Expr::Neg(b(x))),
            1 => (inner.clone(), -3..=4i32).prop_map(move |(x, n)| Expr::Powi(b(x), n)),
            1 => (inner.clone(), prop::sample::select(vec![0.5, 1.5, 2.5, -0.5, 0.3, 2.0, -1.0]))
                .prop_map(move |(x, e)| Expr::Powf(b(x), e)),
            2 => (prop::sample::select(Func::ALL.to_vec()), inner)
                .prop_map(move |(f, x)| Expr::Func(f, b(x))),
        ]
    })
}

/// A point: mostly uniform, sometimes exactly 0 or 1 (singular and special points).
fn point() -> impl Strategy<Value = [f64; NVARS]> {
    let coordinate = prop_oneof![6 => -2.5..2.5f64, 1 => Just(0.0), 1 => Just(1.0)];
    prop::array::uniform6(coordinate)
}

// ---------------------------------------------------------------------------------------------
// Building a tree into a graph.

struct Built {
    g: Graph,
    vectors: Vec<VectorId>,
    /// One id per variable slot.
    vars: Vec<Id>,
}

fn fresh() -> Built {
    let mut g = Graph::new();
    let x = g.vector("x", 3);
    let y = g.vector("y", 2);
    let t = g.scalar("t");
    let tv = g.find_vector("t").unwrap();
    let mut vars = g.vars(x);
    vars.extend(g.vars(y));
    vars.push(t);
    Built {
        g,
        vectors: vec![x, y, tv],
        vars,
    }
}

fn build(g: &mut Graph, vars: &[Id], e: &Expr) -> Id {
    match e {
        Expr::Const(c) => g.constant(*c),
        Expr::Var(k) => vars[*k],
        Expr::Bin(op, a, b) => {
            let a = build(g, vars, a);
            let b = build(g, vars, b);
            match op {
                Bin::Add => g.add(a, b),
                Bin::Sub => g.sub(a, b),
                Bin::Mul => g.mul(a, b),
                Bin::Div => g.div(a, b),
                Bin::Atan2 => g.atan2(a, b),
                Bin::Sig => g.sig(a, b),
                Bin::Norm => g.norm(&[a, b]),
            }
        }
        Expr::Neg(a) => {
            let a = build(g, vars, a);
            g.neg(a)
        }
        Expr::Powi(a, n) => {
            let a = build(g, vars, a);
            g.powi(a, *n)
        }
        Expr::Powf(a, p) => {
            let a = build(g, vars, a);
            g.powf(a, *p)
        }
        Expr::Func(f, a) => {
            let a = build(g, vars, a);
            match f {
                Func::Sqrt => g.sqrt(a),
                Func::Exp => g.exp(a),
                Func::Ln => g.ln(a),
                Func::Sin => g.sin(a),
                Func::Cos => g.cos(a),
                Func::Tan => g.tan(a),
                Func::Tanh => g.tanh(a),
                Func::Abs => g.abs(a),
                Func::Sign | Func::Logistic => g.func(*f, a),
            }
        }
    }
}

/// Binds a point to the graph's vectors.
fn inputs<'a>(b: &Built, p: &'a [f64; NVARS]) -> [(VectorId, &'a [f64]); 3] {
    [
        (b.vectors[0], &p[0..3]),
        (b.vectors[1], &p[3..5]),
        (b.vectors[2], &p[5..6]),
    ]
}

// ---------------------------------------------------------------------------------------------
// The independent interpreter, generic over the arithmetic.

/// Interprets the tree directly. `trace` records the side of every kink and branch cut
/// (arguments of `abs`, `sign`, `atan2`) so that finite differences can detect crossing one.
/// With `noise = Some(salt)`, every intermediate result is perturbed by relative `1e-12 r` with
/// pseudo-random `r` in [-1, 1] (see [`Perturb`]), to measure how sensitive the oracle is to
/// rounding.
fn raw<T: Perturb>(e: &Expr, env: &[T], trace: &mut Vec<i8>, noise: Option<u64>) -> T {
    let mut counter = 0;
    raw_rec(e, env, trace, noise, &mut counter)
}

fn raw_rec<T: Perturb>(
    e: &Expr,
    env: &[T],
    trace: &mut Vec<i8>,
    noise: Option<u64>,
    k: &mut u64,
) -> T {
    let mut rec = |e: &Expr, trace: &mut Vec<i8>| raw_rec(e, env, trace, noise, k);
    let r = match e {
        Expr::Const(c) => T::constant(*c),
        Expr::Var(j) => env[*j].clone(),
        Expr::Bin(op, a, b) => {
            let a = rec(a, trace);
            let b = rec(b, trace);
            match op {
                Bin::Add => a.add(&b),
                Bin::Sub => a.sub(&b),
                Bin::Mul => a.mul(&b),
                Bin::Div => a.div(&b),
                Bin::Atan2 => {
                    trace.push(sgn(b.value()) as i8);
                    trace.push(sgn(a.value()) as i8);
                    a.atan2(&b)
                }
                Bin::Sig => b.mul(&a).func(Func::Logistic),
                Bin::Norm => a.mul(&a).add(&b.mul(&b)).func(Func::Sqrt),
            }
        }
        Expr::Neg(a) => rec(a, trace).neg(),
        Expr::Powi(a, n) => rec(a, trace).powi(*n),
        Expr::Powf(a, p) => rec(a, trace).powf(*p),
        Expr::Func(f, a) => {
            let a = rec(a, trace);
            if matches!(f, Func::Abs | Func::Sign) {
                trace.push(sgn(a.value()) as i8);
            }
            a.func(*f)
        }
    };
    match noise {
        None => r,
        Some(salt) => {
            *k += 1;
            let mut draw = || {
                *k += 1;
                let h = splitmix(salt.wrapping_mul(0x9e37_79b9).wrapping_add(*k));
                1e-12 * ((h >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0)
            };
            let (a, b) = (draw(), draw());
            r.perturb(a, b)
        }
    }
}

/// Relative perturbation of an intermediate result by `a` (and of a derivative part,
/// independently, by `b`: rounding errors of derivative computations are independent of those
/// of values, and a common factor would keep structural cancellations exact).
trait Perturb: Number {
    fn perturb(&self, a: f64, b: f64) -> Self;
}

impl Perturb for f64 {
    fn perturb(&self, a: f64, _: f64) -> Self {
        self * (1.0 + a)
    }
}

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

impl Perturb for Dual {
    fn perturb(&self, a: f64, b: f64) -> Self {
        Dual {
            re: self.re * (1.0 + a),
            eps: self.eps * (1.0 + b),
        }
    }
}

/// The magnitude of a directional derivative's terms: the chain rule with every partial and
/// every term taken in absolute value, and partials at the magnitude of the formulas a symbolic
/// engine may use (`sig' = sig (1 - sig)` has an absolute error of about `u sig`, so its
/// magnitude is taken as `sig`; `tanh' = 1 - tanh^2` as 1). A derivative computed by any such
/// formula has an absolute error of a few `u` times this.
#[derive(Clone, Copy, Debug)]
struct Scale {
    re: f64,
    eps: f64,
}

impl Scale {
    fn chain(re: f64, slope: f64, eps: f64) -> Scale {
        Scale {
            re,
            eps: if eps == 0.0 { 0.0 } else { slope.abs() * eps },
        }
    }
}

impl Perturb for Scale {
    fn perturb(&self, _: f64, _: f64) -> Self {
        *self
    }
}

impl Number for Scale {
    fn constant(c: f64) -> Self {
        Scale { re: c, eps: 0.0 }
    }
    fn value(&self) -> f64 {
        self.re
    }
    fn add(&self, b: &Self) -> Self {
        Scale {
            re: self.re + b.re,
            eps: self.eps + b.eps,
        }
    }
    fn sub(&self, b: &Self) -> Self {
        Scale {
            re: self.re - b.re,
            eps: self.eps + b.eps,
        }
    }
    fn mul(&self, b: &Self) -> Self {
        Scale {
            re: self.re * b.re,
            eps: self.eps * b.re.abs() + self.re.abs() * b.eps,
        }
    }
    fn div(&self, b: &Self) -> Self {
        let re = self.re / b.re;
        Scale {
            re,
            eps: (self.eps + re.abs() * b.eps) / b.re.abs(),
        }
    }
    fn neg(&self) -> Self {
        Scale {
            re: -self.re,
            eps: self.eps,
        }
    }
    fn powi(&self, n: i32) -> Self {
        let slope = if n == 0 {
            0.0
        } else {
            f64::from(n) * self.re.powi(n - 1)
        };
        Scale::chain(self.re.powi(n), slope, self.eps)
    }
    fn powf(&self, e: f64) -> Self {
        Scale::chain(self.re.powf(e), e * self.re.powf(e - 1.0), self.eps)
    }
    fn func(&self, f: Func) -> Self {
        let x = self.re;
        let (re, slope) = match f {
            Func::Sqrt => (x.sqrt(), 0.5 / x.sqrt()),
            Func::Exp => (x.exp(), x.exp()),
            Func::Ln => (x.ln(), 1.0 / x),
            Func::Sin => (x.sin(), 1.0),
            Func::Cos => (x.cos(), 1.0),
            Func::Tan => (x.tan(), 1.0 + x.tan().powi(2)),
            Func::Tanh => (x.tanh(), 1.0),
            Func::Abs => (x.abs(), 1.0),
            Func::Sign => (sgn(x), 0.0),
            Func::Logistic => {
                let s = 1.0 / (1.0 + (-x).exp());
                (s, s)
            }
        };
        Scale::chain(re, slope, self.eps)
    }
    fn atan2(&self, x: &Self) -> Self {
        let y = self;
        let r2 = x.re * x.re + y.re * y.re;
        Scale {
            re: y.re.atan2(x.re),
            eps: (x.re.abs() * y.eps + y.re.abs() * x.eps) / r2,
        }
    }
}

/// A value with a first-order running bound of its rounding error, and a flag for kinks (points
/// where the derivative is a convention, or jumps, within the error bound).
#[derive(Clone, Copy, Debug)]
struct Cond {
    v: f64,
    err: f64,
    kink: bool,
}

/// Unit roundoff with some slack for library functions that are not correctly rounded.
const U: f64 = 4.0 * f64::EPSILON;
/// How many error bounds away from a kink a value must be to count as clear of it.
const CLEAR: f64 = 64.0;

impl Cond {
    fn new(v: f64, err: f64, kink: bool) -> Cond {
        let out_of_range = v.abs() > 1e100 || (v != 0.0 && v.abs() < 1e-100);
        let err = if !v.is_finite() || out_of_range || err.is_nan() {
            f64::INFINITY
        } else {
            err
        };
        Cond { v, err, kink }
    }
    /// `slope * err`, with `0 * inf = 0` for exact inputs.
    fn prop(slope: f64, err: f64) -> f64 {
        if err == 0.0 { 0.0 } else { slope.abs() * err }
    }
    fn near_zero(&self) -> bool {
        self.v.abs() <= CLEAR * self.err && (self.err > 0.0 || self.v == 0.0)
    }
}

impl Perturb for Cond {
    fn perturb(&self, _: f64, _: f64) -> Self {
        *self
    }
}

impl Number for Cond {
    fn constant(c: f64) -> Self {
        Cond::new(c, 0.0, false)
    }
    fn value(&self) -> f64 {
        self.v
    }
    fn add(&self, b: &Self) -> Self {
        let v = self.v + b.v;
        Cond::new(v, self.err + b.err + U * v.abs(), self.kink || b.kink)
    }
    fn sub(&self, b: &Self) -> Self {
        let v = self.v - b.v;
        Cond::new(v, self.err + b.err + U * v.abs(), self.kink || b.kink)
    }
    fn mul(&self, b: &Self) -> Self {
        let v = self.v * b.v;
        let err = Cond::prop(b.v, self.err) + Cond::prop(self.v, b.err) + self.err * b.err;
        Cond::new(v, err + U * v.abs(), self.kink || b.kink)
    }
    fn div(&self, b: &Self) -> Self {
        let v = self.v / b.v;
        if b.near_zero() {
            return Cond::new(v, f64::INFINITY, true);
        }
        let err = (self.err + Cond::prop(v, b.err)) / (b.v.abs() - b.err);
        Cond::new(v, err + U * v.abs(), self.kink || b.kink)
    }
    fn neg(&self) -> Self {
        Cond::new(-self.v, self.err, self.kink)
    }
    fn powi(&self, n: i32) -> Self {
        let v = self.v.powi(n);
        if n < 0 && self.near_zero() {
            return Cond::new(v, f64::INFINITY, true);
        }
        let slope = f64::from(n) * (self.v.abs() + self.err).powi(n - 1);
        let err = Cond::prop(slope, self.err) + U * f64::from(n.abs() + 1) * v.abs();
        Cond::new(v, err, self.kink)
    }
    fn powf(&self, e: f64) -> Self {
        let v = self.v.powf(e);
        let kink = self.kink || self.near_zero();
        if e < 0.0 && self.near_zero() {
            return Cond::new(v, f64::INFINITY, true);
        }
        let slope = if e >= 1.0 {
            e * (self.v + self.err).powf(e - 1.0)
        } else {
            e * v / self.v
        };
        Cond::new(v, Cond::prop(slope, self.err) + U * v.abs(), kink)
    }
    fn func(&self, f: Func) -> Self {
        let (x, ex) = (self.v, self.err);
        let near = self.near_zero();
        let (v, err, kink) = match f {
            Func::Sqrt => {
                let v = x.sqrt();
                (v, Cond::prop(0.5 / v, ex), near)
            }
            Func::Exp => {
                let v = x.exp();
                (v, Cond::prop(v * (1.0 + ex), ex), false)
            }
            Func::Ln => {
                if near {
                    (x.ln(), f64::INFINITY, true)
                } else {
                    (x.ln(), ex / (x.abs() - ex), false)
                }
            }
            Func::Sin => (x.sin(), ex, false),
            Func::Cos => (x.cos(), ex, false),
            Func::Tan => {
                let v = x.tan();
                let c = x.cos().abs() - ex;
                let err = if c <= 0.0 {
                    f64::INFINITY
                } else {
                    ex / (c * c)
                };
                (v, err, false)
            }
            Func::Tanh => (x.tanh(), ex, false),
            Func::Abs => (x.abs(), ex, near),
            Func::Sign => {
                let jump = near || ex.is_infinite();
                (sgn(x), if jump { f64::INFINITY } else { 0.0 }, near)
            }
            Func::Logistic => (1.0 / (1.0 + (-x).exp()), 0.25 * ex, false),
        };
        Cond::new(v, err + U * v.abs(), self.kink || kink)
    }
    fn atan2(&self, x: &Self) -> Self {
        let y = self;
        let v = y.v.atan2(x.v);
        // On or near the branch cut (y = 0, x <= 0) or the origin: ill-conditioned.
        if y.near_zero() && (x.v < 0.0 || x.near_zero()) {
            return Cond::new(v, f64::INFINITY, true);
        }
        let r2 = x.v * x.v + y.v * y.v;
        let r_err = (x.v.abs() + y.v.abs()) * (x.err + y.err);
        if r2 <= CLEAR * r_err {
            return Cond::new(v, f64::INFINITY, true);
        }
        let err = (x.v.abs() * y.err + y.v.abs() * x.err) / (r2 - r_err);
        Cond::new(v, err + U * v.abs(), y.kink || x.kink)
    }
}

// ---------------------------------------------------------------------------------------------
// Oracles and comparisons.

/// The raw value at `p`, if it is finite and well-conditioned; plus whether `p` is on a kink.
fn raw_value(e: &Expr, p: &[f64; NVARS]) -> Option<(f64, f64, bool)> {
    let env: Vec<Cond> = p.iter().map(|&v| Cond::constant(v)).collect();
    let c = raw(e, &env, &mut Vec::new(), None);
    let well_conditioned = c.err <= 1e-11 * c.v.abs() + 1e-14;
    (c.v.is_finite() && well_conditioned).then_some((c.v, c.err, c.kink))
}

/// Directional derivative of the raw tree along `dir` by dual numbers, and the slack a
/// comparison with it needs: the spread of the oracle under perturbations of all intermediate
/// results by 1e-12 (a measure of its condition) plus 1e-12 times the magnitude of the
/// derivative's terms ([`Scale`]).
fn dual_oracle(e: &Expr, p: &[f64; NVARS], dir: &[f64; NVARS]) -> Option<(f64, f64)> {
    let env: Vec<Dual> = p
        .iter()
        .zip(dir)
        .map(|(&re, &eps)| Dual { re, eps })
        .collect();
    let d = raw(e, &env, &mut Vec::new(), None).eps;
    let spread = [1u64, 2]
        .iter()
        .map(|&salt| (raw(e, &env, &mut Vec::new(), Some(salt)).eps - d).abs())
        .fold(0.0, f64::max);
    let scale_env: Vec<Scale> = p
        .iter()
        .zip(dir)
        .map(|(&re, &eps)| Scale { re, eps: eps.abs() })
        .collect();
    let scale = raw(e, &scale_env, &mut Vec::new(), None).eps;
    let slack = spread + 1e-12 * scale;
    (d.is_finite() && slack.is_finite()).then_some((d, slack))
}

fn unit(j: usize) -> [f64; NVARS] {
    let mut d = [0.0; NVARS];
    d[j] = 1.0;
    d
}

/// `|actual - expected| <= 1e-9 |expected| + 1e-12 + spread` (the spread from perturbations of
/// 1e-12 per operation is about 10^4 times the rounding error the comparison must absorb).
fn close_to_oracle(actual: f64, expected: f64, spread: f64) -> bool {
    (actual - expected).abs() <= 1e-9 * expected.abs() + 1e-12 + spread
}

/// Central difference along coordinate `j`, Richardson-extrapolated, and an error estimate.
/// `None` where the difference is meaningless: a kink or branch cut between the sample points,
/// a non-finite value, or disagreement between the two step sizes.
fn finite_difference(e: &Expr, p: &[f64; NVARS], j: usize, err_f: f64) -> Option<(f64, f64)> {
    let h = 1e-4 * p[j].abs().max(1.0);
    let mut trace0 = Vec::new();
    raw(e, p, &mut trace0, None);
    let at = |s: f64| {
        let mut q = *p;
        q[j] += s * h;
        let mut trace = Vec::new();
        let v = raw(e, &q, &mut trace, None);
        (v.is_finite() && trace == trace0).then_some(v)
    };
    let (f1p, f1m, f2p, f2m) = (at(1.0)?, at(-1.0)?, at(2.0)?, at(-2.0)?);
    let d1 = (f1p - f1m) / (2.0 * h);
    let d2 = (f2p - f2m) / (4.0 * h);
    let richardson = (4.0 * d1 - d2) / 3.0;
    // The two step sizes must agree, else the function varies too fast for this step (e.g.
    // cos(x^-2) near 0) and the difference says nothing.
    if (d1 - d2).abs() > 1e-4 * (1.0 + richardson.abs()) {
        return None;
    }
    let scale = [f1p, f1m, f2p, f2m]
        .iter()
        .fold(err_f, |m, v| m.max(U * v.abs()));
    Some((richardson, (d1 - d2).abs() + 100.0 * scale / h))
}

/// Counts of comparisons made and skipped, for the non-vacuity check.
#[derive(Default, Debug)]
struct Tally {
    points: usize,
    values: usize,
    gradients: usize,
    gradients_tight: usize,
    finite_differences: usize,
}

/// All properties (a) and (b) for one tree at one point. Returns an error message on failure.
fn check_point(e: &Expr, p: &[f64; NVARS], tally: &mut Tally) -> Result<(), String> {
    let mut b = fresh();
    let f = build(&mut b.g, &b.vars, e);
    tally.points += 1;
    // (a) Simplification preserves values.
    let Some((value, err_f, kink)) = raw_value(e, p) else {
        return Ok(());
    };
    let built = b.g.eval_f64(f, &inputs(&b, p));
    if !close_to_oracle(built, value, 0.0) {
        return Err(format!(
            "value: built {built:e}, raw {value:e} (err bound {err_f:e}); built = {}",
            b.g.sexpr(f)
        ));
    }
    tally.values += 1;
    if kink {
        return Ok(());
    }
    // (b) Reverse-mode gradient against dual numbers and finite differences.
    let grad = b.g.gradient(f, &b.vars);
    let grad_values = b.g.eval(&grad, &inputs(&b, p));
    let mut oracle = [None; NVARS];
    for j in 0..NVARS {
        let gj = grad_values[j];
        let Some((d, spread)) = dual_oracle(e, p, &unit(j)) else {
            continue;
        };
        oracle[j] = Some((d, spread));
        if !close_to_oracle(gj, d, spread) {
            return Err(format!(
                "d/d slot {j}: gradient {gj:e}, dual {d:e} (spread {spread:e}); \
                 f = {}; gradient = {}",
                b.g.sexpr(f),
                b.g.sexpr(grad[j])
            ));
        }
        tally.gradients += 1;
        if spread <= 1e-6 * d.abs().max(1e-3) {
            tally.gradients_tight += 1;
        }
        if let Some((fd, fd_err)) = finite_difference(e, p, j, err_f) {
            if (gj - fd).abs() > 1e-7 * (1.0 + gj.abs()) + fd_err + spread {
                return Err(format!(
                    "d/d slot {j}: gradient {gj:e}, finite difference {fd:e} (err {fd_err:e}); \
                     f = {}",
                    b.g.sexpr(f)
                ));
            }
            tally.finite_differences += 1;
        }
        // Forward mode, one variable.
        let dj = b.g.derivative(f, b.vars[j]);
        let dj = b.g.eval_f64(dj, &inputs(&b, p));
        if !close_to_oracle(dj, d, spread) {
            return Err(format!(
                "derivative d/d slot {j}: {dj:e}, dual {d:e}; f = {}",
                b.g.sexpr(f)
            ));
        }
    }
    // Forward mode along a direction with constant tangents.
    let dir: [f64; NVARS] = std::array::from_fn(|j| 0.25 * j as f64 - 0.6);
    if let Some((d, spread)) = dual_oracle(e, p, &dir) {
        let tangents: Vec<Id> = dir.iter().map(|&c| b.g.constant(c)).collect();
        let jv = b.g.jvp(&[f], &b.vars, &tangents)[0];
        let jv = b.g.eval_f64(jv, &inputs(&b, p));
        if !close_to_oracle(jv, d, spread) {
            return Err(format!(
                "jvp: {jv:e}, dual {d:e} (spread {spread:e}); f = {}",
                b.g.sexpr(f)
            ));
        }
    }
    Ok(())
}

/// Property (b) for `vjp`: the transposed Jacobian product of `[f1, f2]` with cotangents `w`
/// (a variable vector) equals the gradient of `w^T [f1, f2]` and the dual oracle.
fn check_vjp(e1: &Expr, e2: &Expr, p: &[f64; NVARS], w: [f64; 2]) -> Result<(), String> {
    let mut b = fresh();
    let f1 = build(&mut b.g, &b.vars, e1);
    let f2 = build(&mut b.g, &b.vars, e2);
    let wv = b.g.vector("w", 2);
    let ws = b.g.vars(wv);
    let product = b.g.vjp(&[f1, f2], &ws, &b.vars);
    let dot = b.g.dot(&ws, &[f1, f2]);
    let grad = b.g.gradient(dot, &b.vars);
    let mut ins = inputs(&b, p).to_vec();
    ins.push((wv, &w));
    let product = b.g.eval(&product, &ins);
    let grad = b.g.eval(&grad, &ins);
    let (Some((_, _, false)), Some((_, _, false))) = (raw_value(e1, p), raw_value(e2, p)) else {
        return Ok(());
    };
    for j in 0..NVARS {
        let (Some((d1, s1)), Some((d2, s2))) =
            (dual_oracle(e1, p, &unit(j)), dual_oracle(e2, p, &unit(j)))
        else {
            continue;
        };
        let d = w[0] * d1 + w[1] * d2;
        let spread = (w[0] * s1).abs() + (w[1] * s2).abs() + 1e-12 * (w[0] * d1).abs();
        if !close_to_oracle(product[j], d, spread) || !close_to_oracle(grad[j], d, spread) {
            return Err(format!(
                "slot {j}: vjp {:e}, gradient of w^T f {:e}, dual {d:e} (spread {spread:e})",
                product[j], grad[j]
            ));
        }
    }
    Ok(())
}

/// Property (c): emitted code of value, gradient and forward derivative as one text.
fn emitted(e: &Expr) -> (String, String) {
    let mut b = fresh();
    let f = build(&mut b.g, &b.vars, e);
    let again = build(&mut b.g, &b.vars, e);
    assert_eq!(f, again, "building the same tree twice gives the same node");
    let grad = b.g.gradient(f, &b.vars);
    let forward = b.g.derivative(f, b.vars[0]);
    let func = Function::new("f", &b.vectors)
        .output("grad", grad)
        .output("dfdx0", vec![forward])
        .returns(f);
    let code = pretty(b.g.emit_function(&func).expect("emits"));
    (b.g.sexpr(f).to_string(), code)
}

// ---------------------------------------------------------------------------------------------
// The properties.

fn config() -> Config {
    Config {
        cases: 256,
        ..Config::default()
    }
}

proptest! {
    #![proptest_config(config())]

    /// (a) and (b): values, gradients, `derivative` and `jvp` at four random points.
    #[test]
    fn values_and_derivatives_agree_with_oracles(e in expr(), points in prop::array::uniform4(point())) {
        let mut tally = Tally::default();
        for p in &points {
            if let Err(msg) = check_point(&e, p, &mut tally) {
                prop_assert!(false, "{msg}\n at {p:?}\n tree {e:?}");
            }
        }
    }

    /// (b): `vjp` is the gradient of `cotangents^T outputs`.
    #[test]
    fn vjp_is_gradient_of_weighted_sum(e1 in expr(), e2 in expr(), p in point(), w in prop::array::uniform2(-2.0..2.0f64)) {
        if let Err(msg) = check_vjp(&e1, &e2, &p, w) {
            prop_assert!(false, "{msg}\n at {p:?}, w = {w:?}\n trees {e1:?}\n {e2:?}");
        }
    }

    /// (c): building the same tree into two fresh graphs gives byte-identical code.
    #[test]
    fn emission_is_deterministic(e in expr()) {
        let (s1, c1) = emitted(&e);
        let (s2, c2) = emitted(&e);
        prop_assert_eq!(s1, s2);
        prop_assert_eq!(c1, c2);
    }
}

/// The skipping rules above must not make the properties vacuous: on a fixed sample, most points
/// are compared for values and most partial derivatives against both oracles.
#[test]
fn checks_are_not_vacuous() {
    let mut runner = TestRunner::deterministic();
    let mut tally = Tally::default();
    for _ in 0..200 {
        let e = expr().new_tree(&mut runner).unwrap().current();
        let p = point().new_tree(&mut runner).unwrap().current();
        check_point(&e, &p, &mut tally).unwrap();
    }
    println!("{tally:?}");
    let partials = tally.points * NVARS;
    assert!(tally.values * 10 >= tally.points * 7, "{tally:?}");
    assert!(tally.gradients * 10 >= partials * 5, "{tally:?}");
    assert!(
        tally.gradients_tight * 10 >= tally.gradients * 8,
        "{tally:?}"
    );
    assert!(tally.finite_differences * 10 >= partials * 4, "{tally:?}");
}

/// Cases found while tuning the oracles, kept as regressions of the oracles' skip rules and
/// tolerances (each once failed for a reason that was not an engine bug).
#[test]
fn hard_cases() {
    let var = Expr::Var;
    let op = |o: Bin, a: Expr, b: Expr| Expr::Bin(o, Box::new(a), Box::new(b));
    let f = |func: Func, a: Expr| Expr::Func(func, Box::new(a));
    let powi = |a: Expr, n: i32| Expr::Powi(Box::new(a), n);
    let cases = [
        // sig(tan(1/x), tan(1/x)) with sig near 1: the engine's sig (1 - sig) has an absolute,
        // not relative, error of about u sig (the `Scale` term of the tolerance).
        (
            op(
                Bin::Sig,
                f(Func::Tan, powi(var(2), -1)),
                f(Func::Tan, powi(var(2), -1)),
            ),
            [0.0, 0.0, 0.08924143569689444, 0.0, 0.0, 0.0],
        ),
        // exp(t / (t y)): d/dt is 0 by cancellation of two terms of 1e71 (perturbing values and
        // derivatives independently measures that).
        (
            f(
                Func::Exp,
                op(Bin::Div, var(5), op(Bin::Mul, var(4), var(5))),
            ),
            [
                0.0,
                0.0,
                0.0,
                0.0,
                0.0062899490654632646,
                1.2391513505210687,
            ],
        ),
        // y + cos(y^-2) near 0 varies too fast for a finite difference step of 1e-4.
        (
            op(Bin::Add, var(1), f(Func::Cos, powi(var(1), -2))),
            [0.0, 0.022771165435989178, 0.0, 0.0, 0.0, 0.0],
        ),
        // sign(sqrt(atan2(x, x))) at x < 0: the sign of NaN is NaN, not 0.
        (
            f(
                Func::Sign,
                Expr::Powf(Box::new(op(Bin::Atan2, var(0), var(0))), 0.5),
            ),
            [-0.6474576032364148, 0.0, 0.0, 0.0, 0.0, 0.0],
        ),
    ];
    let mut tally = Tally::default();
    for (e, p) in &cases {
        check_point(e, p, &mut tally).unwrap();
    }
    // (t + sig(t / y1, y0))^3 with sig near 1, through vjp.
    let e2 = powi(
        op(
            Bin::Add,
            var(5),
            op(Bin::Sig, op(Bin::Div, var(5), var(4)), var(3)),
        ),
        3,
    );
    let p = [0.0, 0.0, 0.0, 1.0, 0.029363512585657368, 1.0];
    check_vjp(&var(0), &e2, &p, [0.0, 1.4956373990297482]).unwrap();
}

/// The reverse sweep applies constant factors once per variable: the gradient of
/// `q0 (x0 - x1)^2 + q1 (x0 + x1)^2` is `2 (q0 (x0 - x1) + q1 (x0 + x1))` per entry (one
/// multiplication by 2), not `2 q0 (x0 - x1) + 2 q1 (x0 + x1)`; and its values are right.
#[test]
fn constant_factors_are_applied_once_per_variable() {
    let mut g = Graph::new();
    let x = g.vector("x", 2);
    let q = g.vector("q", 2);
    let (xs, qs) = (g.vars(x), g.vars(q));
    let d = g.sub(xs[0], xs[1]);
    let s = g.add(xs[0], xs[1]);
    let (d2, s2) = (g.powi(d, 2), g.powi(s, 2));
    let (a, b) = (g.mul(qs[0], d2), g.mul(qs[1], s2));
    let f = g.add(a, b);
    let grad = g.gradient(f, &xs);
    let func = Function::new("grad", &[x, q]).output("out", grad.clone());
    let ops = g.op_counts(&func);
    // Shared: x0 - x1, x0 + x1, q0 (x0 - x1), q1 (x0 + x1); per entry one add or sub and one
    // multiplication by 2.
    assert_eq!(
        ops.mul,
        2 + 2,
        "{}",
        pretty(g.emit_function(&func).expect("emits"))
    );
    assert_eq!(ops.total(), 4 + 2 * 2, "{ops}");
    let (xv, qv) = ([0.7, -1.3], [2.5, 0.25]);
    let got = g.eval(&grad, &[(x, &xv[..]), (q, &qv[..])]);
    let want = [
        2.0 * qv[0] * (xv[0] - xv[1]) + 2.0 * qv[1] * (xv[0] + xv[1]),
        -2.0 * qv[0] * (xv[0] - xv[1]) + 2.0 * qv[1] * (xv[0] + xv[1]),
    ];
    for (g, w) in got.iter().zip(want) {
        assert!(
            (g - w).abs() <= 1e-14 * w.abs().max(1.0),
            "{got:?} vs {want:?}"
        );
    }
}
