//! The reference evaluator: interprets a graph directly, for tests and oracles.
//!
//! [`Graph::eval`] is generic over [`Number`], so the same interpreter evaluates in `f64` and in
//! any other arithmetic a test brings (forward-mode dual numbers, intervals, ...), which makes it
//! an oracle that shares no code with [`crate::diff`].

use std::collections::HashMap;

use crate::graph::{Func, Graph, Id, Node, VectorId, logistic, safe_div, sign};

/// The arithmetic the evaluator needs.
pub trait Number: Clone {
    /// A constant.
    fn constant(c: f64) -> Self;
    /// The real part, used for branches (`sign`, guarded divisions).
    fn value(&self) -> f64;
    /// `a + b`.
    fn add(&self, b: &Self) -> Self;
    /// `a - b`.
    fn sub(&self, b: &Self) -> Self;
    /// `a * b`.
    fn mul(&self, b: &Self) -> Self;
    /// `a / b`.
    fn div(&self, b: &Self) -> Self;
    /// `-a`.
    fn neg(&self) -> Self;
    /// `a^n`.
    fn powi(&self, n: i32) -> Self;
    /// `a^e`.
    fn powf(&self, e: f64) -> Self;
    /// An elementary function.
    fn func(&self, f: Func) -> Self;
    /// `atan2(self, x)`.
    fn atan2(&self, x: &Self) -> Self;
}

impl Number for f64 {
    fn constant(c: f64) -> Self {
        c
    }
    fn value(&self) -> f64 {
        *self
    }
    fn add(&self, b: &Self) -> Self {
        self + b
    }
    fn sub(&self, b: &Self) -> Self {
        self - b
    }
    fn mul(&self, b: &Self) -> Self {
        self * b
    }
    fn div(&self, b: &Self) -> Self {
        self / b
    }
    fn neg(&self) -> Self {
        -self
    }
    fn powi(&self, n: i32) -> Self {
        f64::powi(*self, n)
    }
    fn powf(&self, e: f64) -> Self {
        f64::powf(*self, e)
    }
    fn func(&self, f: Func) -> Self {
        match f {
            Func::Sign => sign(*self),
            Func::Logistic => logistic(*self),
            _ => f.apply(*self),
        }
    }
    fn atan2(&self, x: &Self) -> Self {
        f64::atan2(*self, *x)
    }
}

impl Graph {
    /// Evaluates `outputs` with the variable vectors bound to `inputs` (vector, values). A vector
    /// read by the outputs but not bound evaluates as zeros.
    pub fn eval<T: Number>(&self, outputs: &[Id], inputs: &[(VectorId, &[T])]) -> Vec<T> {
        let nodes = self.reachable(outputs);
        let mut values: HashMap<Id, T> = HashMap::with_capacity(nodes.len());
        for &id in &nodes {
            let get = |i: Id| values[&i].clone();
            let v = match self.node(id) {
                Node::Const(c) => T::constant(c.get()),
                Node::Var(var) => inputs
                    .iter()
                    .find(|(v, _)| *v == var.vector)
                    .and_then(|(_, xs)| xs.get(var.index as usize).cloned())
                    .unwrap_or_else(|| T::constant(0.0)),
                Node::Add(a, b) => get(a).add(&get(b)),
                Node::Sub(a, b) => get(a).sub(&get(b)),
                Node::Mul(a, b) => get(a).mul(&get(b)),
                Node::Div(a, b) => get(a).div(&get(b)),
                Node::SafeDiv(a, b) => {
                    let (a, b) = (get(a), get(b));
                    if b.value() == 0.0 {
                        T::constant(safe_div(a.value(), 0.0))
                    } else {
                        a.div(&b)
                    }
                }
                Node::Neg(a) => get(a).neg(),
                Node::Powi(a, n) => get(a).powi(n),
                Node::Powf(a, e) => get(a).powf(e.get()),
                Node::Func(f, a) => get(a).func(f),
                Node::Atan2(y, x) => get(y).atan2(&get(x)),
            };
            values.insert(id, v);
        }
        outputs.iter().map(|o| values[o].clone()).collect()
    }

    /// Evaluates one scalar in `f64`.
    pub fn eval_f64(&self, output: Id, inputs: &[(VectorId, &[f64])]) -> f64 {
        self.eval(&[output], inputs)[0]
    }
}
