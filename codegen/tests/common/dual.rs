//! A forward-mode dual number: the independent derivative oracle of the engine's tests and of
//! the workspace's atomic-function test (`tests/tests/atomic_oracle.rs`). Its derivative
//! formulas are deliberately different from the engine's where there is a choice
//! (`tan' = 1 / cos^2`, `tanh' = 1 / cosh^2`, `sig' = 1 / (2 + 2 cosh)`).
#![allow(dead_code)]

use denmpc_codegen::{Func, Number};

/// Sign with `sign(0) = 0` (the engine's documented choice for `|x|'` at 0) and NaN for NaN,
/// written independently of the engine's.
pub fn sgn(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else if x == 0.0 {
        0.0
    } else {
        f64::NAN
    }
}

/// Forward-mode dual number `re + eps ε`, `ε² = 0`. The derivative formulas are deliberately
/// different from the engine's where there is a choice.
#[derive(Clone, Copy, Debug)]
pub struct Dual {
    /// Value.
    pub re: f64,
    /// Derivative part.
    pub eps: f64,
}

impl Dual {
    fn chain(re: f64, slope: f64, eps: f64) -> Dual {
        Dual {
            re,
            eps: slope * eps,
        }
    }
}

impl Number for Dual {
    fn constant(c: f64) -> Self {
        Dual { re: c, eps: 0.0 }
    }
    fn value(&self) -> f64 {
        self.re
    }
    fn add(&self, b: &Self) -> Self {
        Dual {
            re: self.re + b.re,
            eps: self.eps + b.eps,
        }
    }
    fn sub(&self, b: &Self) -> Self {
        Dual {
            re: self.re - b.re,
            eps: self.eps - b.eps,
        }
    }
    fn mul(&self, b: &Self) -> Self {
        Dual {
            re: self.re * b.re,
            eps: self.eps * b.re + self.re * b.eps,
        }
    }
    fn div(&self, b: &Self) -> Self {
        Dual {
            re: self.re / b.re,
            eps: (self.eps * b.re - self.re * b.eps) / (b.re * b.re),
        }
    }
    fn neg(&self) -> Self {
        Dual {
            re: -self.re,
            eps: -self.eps,
        }
    }
    fn powi(&self, n: i32) -> Self {
        let slope = if n == 0 {
            0.0
        } else {
            f64::from(n) * self.re.powi(n - 1)
        };
        Dual::chain(self.re.powi(n), slope, self.eps)
    }
    fn powf(&self, e: f64) -> Self {
        Dual::chain(self.re.powf(e), e * self.re.powf(e - 1.0), self.eps)
    }
    fn func(&self, f: Func) -> Self {
        let x = self.re;
        let (re, slope) = match f {
            Func::Sqrt => (x.sqrt(), 0.5 / x.sqrt()),
            Func::Exp => (x.exp(), x.exp()),
            Func::Ln => (x.ln(), 1.0 / x),
            Func::Sin => (x.sin(), x.cos()),
            Func::Cos => (x.cos(), -x.sin()),
            Func::Tan => (x.tan(), 1.0 / x.cos().powi(2)),
            Func::Tanh => (x.tanh(), 1.0 / x.cosh().powi(2)),
            Func::Abs => (x.abs(), sgn(x)),
            Func::Sign => (sgn(x), 0.0),
            Func::Logistic => (1.0 / (1.0 + (-x).exp()), 1.0 / (2.0 + 2.0 * x.cosh())),
        };
        Dual::chain(re, slope, self.eps)
    }
    fn atan2(&self, x: &Self) -> Self {
        let y = self;
        Dual {
            re: y.re.atan2(x.re),
            eps: (x.re * y.eps - y.re * x.eps) / (x.re.hypot(y.re).powi(2)),
        }
    }
}
