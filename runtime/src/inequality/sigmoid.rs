//! Saturation-function soft constraint (thesis (4.137)-(4.141)).
//!
//! A smooth step replaces the indicator of a violation: the row's Hamiltonian term is
//!
//! ```text
//! h(c) = kappa_h sig(c, kappa_a),   sig(c, a) = 1 / (1 + exp(-a c))
//! ```
//!
//! (`kappa_h`: height of the penalty, `kappa_a`: sharpness). No stage variables; the OCP stays
//! feasible when the constraint is violated, which is also why violations must be reported
//! ([`crate::inequality::max_violation`]). The weight is
//!
//! ```text
//! v = dh/dc = kappa_h kappa_a s (1 - s),   s = sig(c, kappa_a)
//! ```
//!
//! Overflow-safe evaluation: with `e = exp(-|a c|)` (never overflows, in `[0, 1]`),
//! `s (1 - s) = e / (1 + e)^2` for either sign of `a c`, and `s = 1 / (1 + e)` for `a c >= 0`,
//! `s = e / (1 + e)` otherwise.
//!
//! Parameters: `kappa_h >= 0` finite, `kappa_a > 0` finite.

use super::{Method, saturate};

/// Sigmoid soft constraint with height `kappa_h` and sharpness `kappa_a`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sigmoid {
    /// Penalty height `kappa_H`.
    pub kappa_h: f64,
    /// Sharpness `kappa_A`.
    pub kappa_a: f64,
}

impl Sigmoid {
    /// `(sig(c, kappa_a), sig (1 - sig))`, both without overflow.
    pub fn sig(&self, c: f64) -> (f64, f64) {
        let ac = self.kappa_a * c;
        let e = (-ac.abs()).exp();
        let d = 1.0 + e;
        let s = if ac >= 0.0 { 1.0 / d } else { e / d };
        (s, e / (d * d))
    }
}

impl Method for Sigmoid {
    fn aux_per_row(&self) -> usize {
        0
    }

    fn validate(&self) -> Result<(), &'static str> {
        if !(self.kappa_h.is_finite() && self.kappa_h >= 0.0) {
            return Err("sigmoid height kappa_h must be finite and >= 0");
        }
        if !(self.kappa_a.is_finite() && self.kappa_a > 0.0) {
            return Err("sigmoid sharpness kappa_a must be finite and > 0");
        }
        Ok(())
    }

    fn row_hamiltonian(&self, c: f64, _aux: &[f64]) -> f64 {
        self.kappa_h * self.sig(c).0
    }

    fn row_stage(&self, c: f64, _aux: &[f64], _aux_residual: &mut [f64]) -> f64 {
        // Product ordered so that an overflow of kappa_h * kappa_a is multiplied by a factor
        // in [0, 1/4] first.
        saturate(self.kappa_h * (self.kappa_a * self.sig(c).1))
    }

    fn row_weight_slope(&self, c: f64, _aux: &[f64], _target: Option<&[f64]>) -> Option<f64> {
        // d/dc [s (1 - s)] = kappa_a s (1 - s) (1 - 2 s).
        let (s, ds) = self.sig(c);
        Some(saturate(
            self.kappa_h * (self.kappa_a * (self.kappa_a * ds * (1.0 - 2.0 * s))),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::inequality::testutil::{EXTREME, fd_weight};

    const S: Sigmoid = Sigmoid {
        kappa_h: 2.0,
        kappa_a: 5.0,
    };

    #[test]
    fn value_is_the_logistic_function() {
        for c in [-3.0, -0.1, 0.0, 0.2, 2.0] {
            let naive = 1.0 / (1.0 + (-5.0f64 * c).exp());
            let (s, ds) = S.sig(c);
            assert!((s - naive).abs() < 1e-15);
            assert!((ds - naive * (1.0 - naive)).abs() < 1e-15);
        }
        assert_eq!(S.sig(0.0).0, 0.5);
    }

    #[test]
    fn weight_is_derivative_of_cost() {
        for c in [-3.0, -0.5, -0.01, 0.0, 0.05, 0.4, 3.0] {
            let v = S.row_stage(c, &[], &mut []);
            let fd = fd_weight(&S, c, &[], 1e-6);
            assert!((v - fd).abs() < 1e-8, "c={c}: {v} vs {fd}");
        }
        assert_eq!(S.row_stage(0.0, &[], &mut []), 2.0 * 5.0 * 0.25);
    }

    #[test]
    fn finite_for_extreme_inputs() {
        for kappa_a in [1e-300, 1.0, 1e300] {
            for kappa_h in [0.0, 1.0, 1e300] {
                let m = Sigmoid { kappa_h, kappa_a };
                for c in EXTREME {
                    let v = m.row_stage(c, &[], &mut []);
                    let h = m.row_hamiltonian(c, &[]);
                    assert!(v.is_finite() && v >= 0.0, "{m:?} c={c}: {v}");
                    assert!(h.is_finite() && h >= 0.0, "{m:?} c={c}: {h}");
                }
            }
        }
        let (s, ds) = S.sig(1e308);
        assert_eq!((s, ds), (1.0, 0.0));
        let (s, ds) = S.sig(-1e308);
        assert_eq!((s, ds), (0.0, 0.0));
    }

    #[test]
    fn invalid_parameters_are_named() {
        assert!(
            Sigmoid {
                kappa_h: -1.0,
                kappa_a: 1.0
            }
            .validate()
            .unwrap_err()
            .contains("kappa_h")
        );
        assert!(
            Sigmoid {
                kappa_h: 1.0,
                kappa_a: 0.0
            }
            .validate()
            .unwrap_err()
            .contains("kappa_a")
        );
    }
}
