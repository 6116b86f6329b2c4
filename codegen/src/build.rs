//! Building expressions with canonicalising simplification.
//!
//! Every constructor here simplifies locally before interning: constant folding, identities
//! (`x + 0`, `x * 1`, `x * 0`, `x - x`, `--x`), merging constant coefficients (`2x + 3x = 5x`,
//! `2 (3 x) = 6 x`) and repeated factors into powers (`x x = x^2`, `x^2 x = x^3`), and moving
//! negations and constant factors outwards. Operands of `+` and `*` are put in a canonical order
//! (constant first, then by id), so the result depends only on the input, never on hash order.
//!
//! The rules preserve values wherever the original expression is defined. Rules that assume the
//! expression's own domain (`x / x = 1`, `sqrt(x)^2 = x`, `exp(ln x) = x`) are sound there and
//! listed on the constructors. Folding never creates a non-finite constant: such nodes stay
//! unfolded.

use crate::graph::{Func, Graph, Id, Node, Real};

impl Graph {
    fn fold(&mut self, value: f64) -> Option<Id> {
        value.is_finite().then(|| self.constant(value))
    }

    /// Splits `c * t` into `(c, t)`; any other node is `(1, node)`.
    fn coefficient(&self, id: Id) -> (f64, Id) {
        match self.node(id) {
            Node::Mul(a, b) => match self.as_const(a) {
                Some(c) => (c, b),
                None => (1.0, id),
            },
            _ => (1.0, id),
        }
    }

    /// Splits `t^n` into `(t, n)`; any other node is `(node, 1)`.
    fn base_exponent(&self, id: Id) -> (Id, i32) {
        match self.node(id) {
            Node::Powi(t, n) => (t, n),
            _ => (id, 1),
        }
    }

    /// Canonical operand order of a commutative node: a constant first; else a node of the same
    /// kind first (so that chains read left to right, `a + b + c`); else by id.
    fn ordered(&self, a: Id, b: Id, same_kind: fn(Node) -> bool) -> (Id, Id) {
        let rank = |id: Id| match (self.as_const(id).is_some(), same_kind(self.node(id))) {
            (true, _) => 0,
            (false, true) => 1,
            (false, false) => 2,
        };
        if (rank(b), b) < (rank(a), a) {
            (b, a)
        } else {
            (a, b)
        }
    }

    /// `a + b`.
    pub fn add(&mut self, a: Id, b: Id) -> Id {
        if let (Some(x), Some(y)) = (self.as_const(a), self.as_const(b))
            && let Some(c) = self.fold(x + y)
        {
            return c;
        }
        if self.is_const(a, 0.0) {
            return b;
        }
        if self.is_const(b, 0.0) {
            return a;
        }
        if let Node::Neg(y) = self.node(b) {
            return self.sub(a, y);
        }
        if let Node::Neg(x) = self.node(a) {
            return self.sub(b, x);
        }
        let (ca, ta) = self.coefficient(a);
        let (cb, tb) = self.coefficient(b);
        if ta == tb {
            let c = self.constant(ca + cb);
            return self.mul(c, ta);
        }
        // A negative coefficient reads as a subtraction: a + (-c) t = a - c t.
        if cb < 0.0 && self.as_const(a).is_none() {
            let pos = self.constant(-cb);
            let m = self.mul(pos, tb);
            return self.sub(a, m);
        }
        if ca < 0.0 && self.as_const(b).is_none() {
            let pos = self.constant(-ca);
            let m = self.mul(pos, ta);
            return self.sub(b, m);
        }
        let (a, b) = self.ordered(a, b, |n| matches!(n, Node::Add(..) | Node::Sub(..)));
        // Constants gather at the front of a sum: c + (d + t) = (c + d) + t.
        if let Some(c) = self.as_const(a) {
            match self.node(b) {
                Node::Add(d, t) if self.as_const(d).is_some() => {
                    let cd = self.constant(c + self.as_const(d).unwrap_or(0.0));
                    return self.add(cd, t);
                }
                Node::Sub(d, t) if self.as_const(d).is_some() => {
                    let cd = self.constant(c + self.as_const(d).unwrap_or(0.0));
                    return self.sub(cd, t);
                }
                _ => {}
            }
        }
        self.intern(Node::Add(a, b))
    }

    /// `a - b`.
    pub fn sub(&mut self, a: Id, b: Id) -> Id {
        if let (Some(x), Some(y)) = (self.as_const(a), self.as_const(b))
            && let Some(c) = self.fold(x - y)
        {
            return c;
        }
        if a == b {
            return self.constant(0.0);
        }
        if self.is_const(b, 0.0) {
            return a;
        }
        if self.is_const(a, 0.0) {
            return self.neg(b);
        }
        if let Node::Neg(y) = self.node(b) {
            return self.add(a, y);
        }
        if let Node::Neg(x) = self.node(a) {
            let s = self.add(x, b);
            return self.neg(s);
        }
        if let Some(c) = self.as_const(b) {
            let minus_c = self.constant(-c);
            return self.add(minus_c, a);
        }
        let (ca, ta) = self.coefficient(a);
        let (cb, tb) = self.coefficient(b);
        if ta == tb {
            let c = self.constant(ca - cb);
            return self.mul(c, ta);
        }
        // a - (-c) t = a + c t.
        if cb < 0.0 {
            let pos = self.constant(-cb);
            let m = self.mul(pos, tb);
            return self.add(a, m);
        }
        // Cancellation against one summand: (x + y) - y = x, x - (x + y) = -y.
        if let Node::Add(x, y) = self.node(a) {
            if y == b {
                return x;
            }
            if x == b {
                return y;
            }
        }
        if let Node::Add(x, y) = self.node(b) {
            if x == a {
                return self.neg(y);
            }
            if y == a {
                return self.neg(x);
            }
        }
        if let (Some(c), Node::Add(d, t)) = (self.as_const(a), self.node(b))
            && let Some(d) = self.as_const(d)
        {
            let cd = self.constant(c - d);
            return self.sub(cd, t);
        }
        self.intern(Node::Sub(a, b))
    }

    /// `-a`.
    pub fn neg(&mut self, a: Id) -> Id {
        if let Some(x) = self.as_const(a) {
            return self.constant(-x);
        }
        match self.node(a) {
            Node::Neg(x) => x,
            Node::Sub(x, y) => self.sub(y, x),
            Node::Mul(c, t) if self.as_const(c).is_some() => {
                let minus_c = self.constant(-self.as_const(c).unwrap_or(0.0));
                self.mul(minus_c, t)
            }
            _ => self.intern(Node::Neg(a)),
        }
    }

    /// `a * b`.
    pub fn mul(&mut self, a: Id, b: Id) -> Id {
        if let (Some(x), Some(y)) = (self.as_const(a), self.as_const(b))
            && let Some(c) = self.fold(x * y)
        {
            return c;
        }
        let (a, b) = self.ordered(a, b, |n| matches!(n, Node::Mul(..)));
        if let Some(c) = self.as_const(a) {
            if c == 0.0 {
                return a;
            }
            if c == 1.0 {
                return b;
            }
            if c == -1.0 {
                return self.neg(b);
            }
        }
        if let Node::Neg(x) = self.node(a) {
            let p = self.mul(x, b);
            return self.neg(p);
        }
        if let Node::Neg(y) = self.node(b) {
            let p = self.mul(a, y);
            return self.neg(p);
        }
        // Constant factors gather at the front: c (d t) = (c d) t, (c x) y = c (x y).
        if let Some(c) = self.as_const(a) {
            let (d, t) = self.coefficient(b);
            if d != 1.0
                && let Some(cd) = self.fold(c * d)
            {
                return self.mul(cd, t);
            }
            return self.intern(Node::Mul(a, b));
        }
        let (ca, ta) = self.coefficient(a);
        let (cb, tb) = self.coefficient(b);
        if (ca != 1.0 || cb != 1.0)
            && let Some(c) = self.fold(ca * cb)
        {
            let rest = self.mul(ta, tb);
            return self.mul(c, rest);
        }
        // Repeated factors become powers: x^n x^m = x^(n+m).
        let (xa, na) = self.base_exponent(a);
        let (xb, nb) = self.base_exponent(b);
        if xa == xb {
            return self.powi(xa, na + nb);
        }
        self.intern(Node::Mul(a, b))
    }

    /// `a / b`. Assumes `b != 0` where the quotient is used: `x / x = 1`, `0 / x = 0`.
    pub fn div(&mut self, a: Id, b: Id) -> Id {
        if let (Some(x), Some(y)) = (self.as_const(a), self.as_const(b))
            && let Some(c) = self.fold(x / y)
        {
            return c;
        }
        if self.is_const(a, 0.0) {
            return a;
        }
        if a == b {
            return self.constant(1.0);
        }
        if let Some(c) = self.as_const(b)
            && c != 0.0
            && let Some(inv) = self.fold(1.0 / c)
        {
            return self.mul(inv, a);
        }
        if let Node::Neg(x) = self.node(a) {
            let q = self.div(x, b);
            return self.neg(q);
        }
        if let Node::Neg(y) = self.node(b) {
            let q = self.div(a, y);
            return self.neg(q);
        }
        let (ca, ta) = self.coefficient(a);
        if ca != 1.0 {
            let q = self.div(ta, b);
            let c = self.constant(ca);
            return self.mul(c, q);
        }
        let (xa, na) = self.base_exponent(a);
        let (xb, nb) = self.base_exponent(b);
        if xa == xb {
            return self.powi(xa, na - nb);
        }
        self.intern(Node::Div(a, b))
    }

    /// `a / b` with the value 0 where `b == 0` (used by derivative rules at non-smooth points).
    pub fn safe_div(&mut self, a: Id, b: Id) -> Id {
        if self.is_const(a, 0.0) {
            return a;
        }
        if let Some(c) = self.as_const(b) {
            return if c == 0.0 {
                self.constant(0.0)
            } else {
                self.div(a, b)
            };
        }
        if let Node::Neg(x) = self.node(a) {
            let q = self.safe_div(x, b);
            return self.neg(q);
        }
        let (ca, ta) = self.coefficient(a);
        if ca != 1.0 {
            let q = self.safe_div(ta, b);
            let c = self.constant(ca);
            return self.mul(c, q);
        }
        // A constant numerator becomes a coefficient, so that it merges with the chain rule's
        // factors (the norm gradient is p / |p|, not 2 p (0.5 / |p|)).
        if let Some(c) = self.as_const(a)
            && c != 1.0
        {
            let one = self.constant(1.0);
            let q = self.safe_div(one, b);
            return self.mul(a, q);
        }
        self.intern(Node::SafeDiv(a, b))
    }

    /// `a^n` for an integer `n`. Uses `(x^m)^n = x^(m n)`, `sqrt(x)^(2k) = x^k` and
    /// `|x|^(2k) = x^(2k)`.
    pub fn powi(&mut self, a: Id, n: i32) -> Id {
        if n == 0 {
            return self.constant(1.0);
        }
        if n == 1 {
            return a;
        }
        if let Some(x) = self.as_const(a)
            && let Some(c) = self.fold(x.powi(n))
        {
            return c;
        }
        match self.node(a) {
            Node::Powi(x, m) => {
                if let Some(mn) = m.checked_mul(n) {
                    return self.powi(x, mn);
                }
            }
            Node::Func(Func::Sqrt, x) if n % 2 == 0 => return self.powi(x, n / 2),
            Node::Func(Func::Abs, x) if n % 2 == 0 => return self.powi(x, n),
            Node::Neg(x) => {
                let p = self.powi(x, n);
                return if n % 2 == 0 { p } else { self.neg(p) };
            }
            Node::Mul(c, x) if self.as_const(c).is_some() => {
                if let Some(cn) = self.fold(self.as_const(c).unwrap_or(1.0).powi(n)) {
                    let p = self.powi(x, n);
                    return self.mul(cn, p);
                }
            }
            _ => {}
        }
        self.intern(Node::Powi(a, n))
    }

    /// `a^e` for a real constant `e`; integer exponents become [`Graph::powi`], `e = 0.5` a
    /// square root. Defined for `a >= 0` (for non-integer `e`).
    pub fn powf(&mut self, a: Id, e: f64) -> Id {
        if e.fract() == 0.0 && e.abs() < f64::from(i32::MAX) {
            return self.powi(a, e as i32);
        }
        if e == 0.5 {
            return self.sqrt(a);
        }
        if let Some(x) = self.as_const(a)
            && let Some(c) = self.fold(x.powf(e))
        {
            return c;
        }
        let real = Real::new(e).unwrap_or_else(|| panic!("non-finite exponent {e}"));
        self.intern(Node::Powf(a, real))
    }

    /// An elementary function of `a`.
    pub fn func(&mut self, f: Func, a: Id) -> Id {
        if let Some(x) = self.as_const(a)
            && let Some(c) = self.fold(f.apply(x))
        {
            return c;
        }
        if f == Func::Tan {
            // tan = sin / cos: the pair shares one `sincos` call with the sines and cosines a
            // model already needs (trigonometry dominates the physical model's kernels).
            let (s, c) = (self.sin(a), self.cos(a));
            return self.div(s, c);
        }
        let node = self.node(a);
        match (f, node) {
            (Func::Sqrt, Node::Powi(x, 2)) => return self.func(Func::Abs, x),
            (Func::Abs, Node::Func(Func::Abs | Func::Sqrt | Func::Exp | Func::Logistic, _)) => {
                return a;
            }
            (Func::Abs, Node::Powi(_, n)) if n % 2 == 0 => return a,
            (Func::Abs, Node::Neg(x)) => return self.func(Func::Abs, x),
            (Func::Abs, Node::Mul(c, x)) if self.as_const(c).is_some() => {
                let c = self.constant(self.as_const(c).unwrap_or(0.0).abs());
                let ax = self.func(Func::Abs, x);
                return self.mul(c, ax);
            }
            (Func::Ln, Node::Func(Func::Exp, x)) => return x,
            (Func::Exp, Node::Func(Func::Ln, x)) => return x,
            (Func::Cos, Node::Neg(x)) => return self.func(Func::Cos, x),
            (Func::Sin | Func::Tan | Func::Tanh | Func::Sign, Node::Neg(x)) => {
                let y = self.func(f, x);
                return self.neg(y);
            }
            _ => {}
        }
        self.intern(Node::Func(f, a))
    }

    /// `atan2(y, x)`: the angle of the point `(x, y)`.
    pub fn atan2(&mut self, y: Id, x: Id) -> Id {
        if let (Some(yc), Some(xc)) = (self.as_const(y), self.as_const(x))
            && let Some(c) = self.fold(yc.atan2(xc))
        {
            return c;
        }
        self.intern(Node::Atan2(y, x))
    }

    /// Square root.
    pub fn sqrt(&mut self, a: Id) -> Id {
        self.func(Func::Sqrt, a)
    }
    /// Natural exponential.
    pub fn exp(&mut self, a: Id) -> Id {
        self.func(Func::Exp, a)
    }
    /// Natural logarithm.
    pub fn ln(&mut self, a: Id) -> Id {
        self.func(Func::Ln, a)
    }
    /// Sine.
    pub fn sin(&mut self, a: Id) -> Id {
        self.func(Func::Sin, a)
    }
    /// Cosine.
    pub fn cos(&mut self, a: Id) -> Id {
        self.func(Func::Cos, a)
    }
    /// Tangent, built as `sin / cos`.
    pub fn tan(&mut self, a: Id) -> Id {
        self.func(Func::Tan, a)
    }
    /// Hyperbolic tangent.
    pub fn tanh(&mut self, a: Id) -> Id {
        self.func(Func::Tanh, a)
    }
    /// Absolute value.
    pub fn abs(&mut self, a: Id) -> Id {
        self.func(Func::Abs, a)
    }
    /// The thesis's sigmoid `sig(c, a) = 1 / (1 + exp(-a c))` (4.141).
    pub fn sig(&mut self, c: Id, a: Id) -> Id {
        let ac = self.mul(a, c);
        self.func(Func::Logistic, ac)
    }

    /// Sum of many terms (0 for none), added left to right.
    pub fn sum(&mut self, terms: &[Id]) -> Id {
        let zero = self.constant(0.0);
        terms.iter().fold(zero, |acc, &t| self.add(acc, t))
    }

    /// Dot product `a^T b` of two equally long vectors of expressions.
    ///
    /// # Panics
    /// If the lengths differ.
    pub fn dot(&mut self, a: &[Id], b: &[Id]) -> Id {
        assert_eq!(
            a.len(),
            b.len(),
            "dot product of vectors of different length"
        );
        let products: Vec<Id> = a.iter().zip(b).map(|(&x, &y)| self.mul(x, y)).collect();
        self.sum(&products)
    }

    /// Euclidean norm `sqrt(a^T a)`. Its gradient is 0 at `a = 0` (see [`crate::diff`]).
    pub fn norm(&mut self, a: &[Id]) -> Id {
        let s = self.dot(a, a);
        self.sqrt(s)
    }
}
