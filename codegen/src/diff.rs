//! Symbolic differentiation: reverse mode (gradients, transposed Jacobian products) and forward
//! mode (directional derivatives).
//!
//! Every transposed Jacobian product the solver needs is the gradient of a scalar,
//! `(df/dx)^T lambda = d/dx (lambda^T f)`, so [`Graph::gradient`] of one scalar with respect to
//! one or more variable vectors is the workhorse; no Jacobian is ever formed. A reverse sweep
//! costs a small constant times the operations of the function itself (the cheap-gradient
//! principle); the op counts of [`crate::emit`] report the measured ratio.
//!
//! Non-smooth points (a documented choice, tested in `tests/safe_derivatives.rs`):
//! - `sqrt(s)` at `s = 0`: derivative contribution 0 (emitted as a guarded division). Where
//!   `sqrt(g(x))` is differentiable at a zero of `g >= 0` the zero is a minimum of `g`, so its
//!   true derivative is 0 too; where it is not (the Euclidean norm at 0) 0 is a subgradient.
//!   Distances between agents are norms and may be zero: their gradient there is 0, never NaN.
//! - `|x|` at 0: derivative `sign(0) = 0` (a subgradient).
//! - `x^e` with real `e` at `x = 0`: derivative `e x^e / x` guarded to 0 (exact for `e > 1`).
//! - `atan2(y, x)` at the origin: derivative 0.
//! - `sign(x)`: derivative 0 everywhere.

use std::collections::HashMap;

use crate::graph::{Func, Graph, Id, Node};

/// A local partial derivative `d node / d operand` in the form `sign * (g * factor) / divisor`
/// applied to an incoming derivative `g`, so that quotients are not expanded into reciprocals.
#[derive(Clone, Copy, Debug)]
struct Partial {
    factor: Option<Id>,
    divisor: Option<Id>,
    safe: bool,
    negate: bool,
}

impl Partial {
    fn factor(f: Id) -> Self {
        Partial {
            factor: Some(f),
            divisor: None,
            safe: false,
            negate: false,
        }
    }
    fn one() -> Self {
        Partial {
            factor: None,
            divisor: None,
            safe: false,
            negate: false,
        }
    }
    fn neg(mut self) -> Self {
        self.negate = !self.negate;
        self
    }
    fn over(mut self, d: Id, safe: bool) -> Self {
        self.divisor = Some(d);
        self.safe = safe;
        self
    }
}

/// An adjoint in the reverse sweep as `c * node`: the constant factors of the local partials
/// (the 2 of `d(a^2)/da`, the signs of subtractions, the 1/2 of a square root) multiply `c`
/// instead of every term they reach, and are applied once, where the adjoint of a variable is
/// read (or where two terms of different coefficients meet). So `d/da (a^2 + b)^2` is
/// `4 * (a * (a^2 + b))`, not `2 * (2 * a) * ...` in every term of a sum.
#[derive(Clone, Copy, Debug)]
struct Scaled {
    c: f64,
    node: Id,
}

impl Graph {
    /// `sign * (g * factor) / divisor`.
    fn apply_partial(&mut self, g: Id, p: Partial) -> Id {
        let mut r = match p.factor {
            Some(f) => self.mul(g, f),
            None => g,
        };
        if let Some(d) = p.divisor {
            r = if p.safe {
                self.safe_div(r, d)
            } else {
                self.div(r, d)
            };
        }
        if p.negate { self.neg(r) } else { r }
    }

    /// The local partial derivatives of node `id` with respect to its operands, in operand order.
    fn partials(&mut self, id: Id) -> [Option<(Id, Partial)>; 2] {
        let n = id;
        match self.node(id) {
            Node::Const(_) | Node::Var(_) => [None, None],
            Node::Add(a, b) => [Some((a, Partial::one())), Some((b, Partial::one()))],
            Node::Sub(a, b) => [Some((a, Partial::one())), Some((b, Partial::one().neg()))],
            Node::Mul(a, b) => [Some((a, Partial::factor(b))), Some((b, Partial::factor(a)))],
            Node::Div(a, b) => [
                Some((a, Partial::one().over(b, false))),
                Some((b, Partial::factor(n).over(b, false).neg())),
            ],
            Node::SafeDiv(a, b) => [
                Some((a, Partial::one().over(b, true))),
                Some((b, Partial::factor(n).over(b, true).neg())),
            ],
            Node::Neg(a) => [Some((a, Partial::one().neg())), None],
            Node::Powi(a, k) => {
                let k_c = self.constant(f64::from(k));
                let p = self.powi(a, k - 1);
                let f = self.mul(k_c, p);
                [Some((a, Partial::factor(f))), None]
            }
            Node::Powf(a, e) => {
                // e a^(e-1) = e n / a, guarded at a = 0.
                let e_c = self.constant(e.get());
                let f = self.mul(e_c, n);
                [Some((a, Partial::factor(f).over(a, true))), None]
            }
            Node::Func(func, a) => {
                let p = match func {
                    Func::Sqrt => {
                        let half = self.constant(0.5);
                        Partial::factor(half).over(n, true)
                    }
                    Func::Exp => Partial::factor(n),
                    Func::Ln => Partial::one().over(a, false),
                    Func::Sin => {
                        let c = self.cos(a);
                        Partial::factor(c)
                    }
                    Func::Cos => {
                        let s = self.sin(a);
                        Partial::factor(s).neg()
                    }
                    Func::Tan => {
                        let one = self.constant(1.0);
                        let n2 = self.powi(n, 2);
                        let f = self.add(one, n2);
                        Partial::factor(f)
                    }
                    Func::Tanh => {
                        let one = self.constant(1.0);
                        let n2 = self.powi(n, 2);
                        let f = self.sub(one, n2);
                        Partial::factor(f)
                    }
                    Func::Abs => {
                        let s = self.func(Func::Sign, a);
                        Partial::factor(s)
                    }
                    Func::Sign => {
                        let zero = self.constant(0.0);
                        Partial::factor(zero)
                    }
                    Func::Logistic => {
                        let one = self.constant(1.0);
                        let c = self.sub(one, n);
                        let f = self.mul(n, c);
                        Partial::factor(f)
                    }
                };
                [Some((a, p)), None]
            }
            Node::Atan2(y, x) => {
                let x2 = self.powi(x, 2);
                let y2 = self.powi(y, 2);
                let r2 = self.add(x2, y2);
                [
                    Some((y, Partial::factor(x).over(r2, true))),
                    Some((x, Partial::factor(y).over(r2, true).neg())),
                ]
            }
        }
    }

    /// Marks the nodes among `nodes` (sorted ascending) that depend on any of `wrt`.
    fn active_set(&self, nodes: &[Id], wrt: &[Id]) -> HashMap<Id, bool> {
        let mut active = HashMap::with_capacity(nodes.len());
        for &id in nodes {
            let a = wrt.contains(&id)
                || self
                    .node(id)
                    .operands()
                    .any(|c| active.get(&c) == Some(&true));
            active.insert(id, a);
        }
        active
    }

    /// Gradient of the scalar `f` with respect to the variables `wrt` (ids of variable nodes),
    /// by one reverse sweep.
    pub fn gradient(&mut self, f: Id, wrt: &[Id]) -> Vec<Id> {
        let one = self.constant(1.0);
        self.vjp(&[f], &[one], wrt)
    }

    /// Transposed Jacobian product `(d outputs / d wrt)^T cotangents`, i.e. the gradient of
    /// `cotangents^T outputs`, by one reverse sweep without forming the Jacobian.
    ///
    /// # Panics
    /// If `outputs` and `cotangents` differ in length or `wrt` holds a non-variable node
    /// (code-generation-time programming errors).
    pub fn vjp(&mut self, outputs: &[Id], cotangents: &[Id], wrt: &[Id]) -> Vec<Id> {
        assert_eq!(outputs.len(), cotangents.len(), "one cotangent per output");
        assert!(
            wrt.iter().all(|&v| matches!(self.node(v), Node::Var(_))),
            "gradients are taken with respect to variables"
        );
        let nodes = self.reachable(outputs);
        let active = self.active_set(&nodes, wrt);
        let mut adjoint: HashMap<Id, Scaled> = HashMap::new();
        for (&out, &cot) in outputs.iter().zip(cotangents) {
            let seed = self.split(cot);
            self.accumulate(&mut adjoint, out, seed);
        }
        for &id in nodes.iter().rev() {
            if active.get(&id) != Some(&true) || matches!(self.node(id), Node::Var(_)) {
                continue;
            }
            let Some(&g) = adjoint.get(&id) else { continue };
            if g.c == 0.0 || self.is_const(g.node, 0.0) {
                continue;
            }
            for (child, p) in self.partials(id).into_iter().flatten() {
                if active.get(&child) == Some(&true) {
                    let contribution = self.apply_scaled(g, p);
                    self.accumulate(&mut adjoint, child, contribution);
                }
            }
        }
        let zero = self.constant(0.0);
        wrt.iter()
            .map(|v| match adjoint.get(v) {
                Some(&s) => self.materialise(s),
                None => zero,
            })
            .collect()
    }

    /// Splits the constant factors and the sign off `id`: `c * t` and `-t` give `(c, t)` and
    /// `(-1, t)`, a constant `k` gives `(k, 1)`.
    fn split(&mut self, id: Id) -> Scaled {
        let (mut c, mut node) = (1.0, id);
        loop {
            match self.node(node) {
                Node::Neg(t) => {
                    c = -c;
                    node = t;
                }
                Node::Mul(a, t) if self.as_const(a).is_some() => {
                    c *= self.as_const(a).unwrap_or(1.0);
                    node = t;
                }
                Node::Const(k) if k.get() != 1.0 => {
                    c *= k.get();
                    node = self.constant(1.0);
                }
                _ => break,
            }
        }
        if c.is_finite() {
            Scaled { c, node }
        } else {
            Scaled { c: 1.0, node: id }
        }
    }

    /// `c * s`, split; multiplied out if `c` times the split coefficient is out of range.
    fn times(&mut self, c: f64, s: Id) -> Scaled {
        let rest = self.split(s);
        let cc = c * rest.c;
        if cc.is_finite() {
            Scaled {
                c: cc,
                node: rest.node,
            }
        } else {
            let node = self.materialise(Scaled { c, node: s });
            Scaled { c: 1.0, node }
        }
    }

    /// `c * node` as one node.
    fn materialise(&mut self, s: Scaled) -> Id {
        if s.c == 1.0 {
            return s.node;
        }
        let c = self.constant(s.c);
        self.mul(c, s.node)
    }

    /// [`Graph::apply_partial`] on a scaled adjoint: the partial's constant factor and sign
    /// multiply the coefficient, only the rest of it becomes nodes.
    fn apply_scaled(&mut self, g: Scaled, p: Partial) -> Scaled {
        let mut c = g.c;
        let mut r = g.node;
        if let Some(f) = p.factor {
            let f = self.split(f);
            c *= f.c;
            r = self.mul(r, f.node);
        }
        if let Some(d) = p.divisor {
            r = if p.safe {
                self.safe_div(r, d)
            } else {
                self.div(r, d)
            };
        }
        if p.negate {
            c = -c;
        }
        let rest = self.split(r);
        let c = c * rest.c;
        if c.is_finite() {
            Scaled { c, node: rest.node }
        } else {
            // Out of range as a coefficient: keep the product in the graph.
            let m = self.materialise(g);
            let v = self.apply_partial(m, p);
            Scaled { c: 1.0, node: v }
        }
    }

    /// Adds `contribution` to the adjoint of `id`. Terms with equal (or opposite) coefficients
    /// add (or subtract) under the common coefficient; others are multiplied out first.
    fn accumulate(&mut self, adjoint: &mut HashMap<Id, Scaled>, id: Id, contribution: Scaled) {
        let sum = match adjoint.get(&id) {
            Some(&prev) if prev.c == contribution.c => {
                let s = self.add(prev.node, contribution.node);
                self.times(prev.c, s)
            }
            // Opposite signs: under the positive coefficient, so that a sum which starts with
            // a negative term does not end in a negation.
            Some(&prev) if prev.c == -contribution.c && prev.c > 0.0 => {
                let s = self.sub(prev.node, contribution.node);
                self.times(prev.c, s)
            }
            Some(&prev) if prev.c == -contribution.c => {
                let s = self.sub(contribution.node, prev.node);
                self.times(contribution.c, s)
            }
            Some(&prev) => {
                let (a, b) = (self.materialise(prev), self.materialise(contribution));
                let s = self.add(a, b);
                self.split(s)
            }
            None => contribution,
        };
        adjoint.insert(id, sum);
    }

    /// Directional derivatives `(d outputs / d wrt) tangents` by one forward sweep.
    ///
    /// # Panics
    /// If `wrt` and `tangents` differ in length.
    pub fn jvp(&mut self, outputs: &[Id], wrt: &[Id], tangents: &[Id]) -> Vec<Id> {
        assert_eq!(wrt.len(), tangents.len(), "one tangent per variable");
        let nodes = self.reachable(outputs);
        let active = self.active_set(&nodes, wrt);
        let mut tangent: HashMap<Id, Id> =
            wrt.iter().copied().zip(tangents.iter().copied()).collect();
        let zero = self.constant(0.0);
        for &id in &nodes {
            if active.get(&id) != Some(&true) || tangent.contains_key(&id) {
                continue;
            }
            let mut d = zero;
            for (child, p) in self.partials(id).into_iter().flatten() {
                if let Some(&dc) = tangent.get(&child)
                    && !self.is_const(dc, 0.0)
                {
                    let term = self.apply_partial(dc, p);
                    d = self.add(d, term);
                }
            }
            tangent.insert(id, d);
        }
        outputs
            .iter()
            .map(|o| tangent.get(o).copied().unwrap_or(zero))
            .collect()
    }

    /// Derivative of `f` with respect to one variable by forward mode (cheaper than a reverse
    /// sweep when there is one input and one output).
    pub fn derivative(&mut self, f: Id, var: Id) -> Id {
        let one = self.constant(1.0);
        self.jvp(&[f], &[var], &[one])[0]
    }
}
