//! Relaxed primal barrier (thesis (4.119)).
//!
//! The thesis adds `-q ln(-c)` to the stage cost, which is undefined for `c >= 0`; the explicit
//! update `U += dt Udot` can step there. With `s = -c` (the margin) this method uses the relaxed
//! barrier
//!
//! ```text
//! B(s) = -ln s                                        s >= delta
//! B(s) = ((s - 2 delta) / delta)^2 / 2 - 1/2 - ln delta   s <  delta
//! ```
//!
//! At `s = delta` both pieces have value `-ln delta`, slope `-1/delta` and curvature
//! `1/delta^2`, so `B` is C². The Hamiltonian term of a row is `h = q B(-c)` and its weight
//! `v = dh/dc = -q B'(s)`:
//!
//! ```text
//! v = q / s                      s >= delta   (the thesis's -(q / c) grad c)
//! v = q (2 delta - s) / delta^2  s <  delta   (grows linearly with the violation)
//! ```
//!
//! A relaxed barrier is a soft constraint: when the cost pushes hard enough, the solution sits in
//! the quadratic piece and may violate `c <= 0` slightly; report it with
//! [`crate::inequality::max_violation`].
//!
//! **Default delta = 1e-3** (in the units of `c`; the value itself is set by the DSL). At an
//! optimum the barrier force `q / s` balances the cost gradient `g` pushing along `grad c`, so
//! the margin is `s* = q / g`, and the barrier is exact (unrelaxed) there iff `s* >= delta`,
//! i.e. `g <= q / delta`. With `delta = 1e-3` that holds for `g` up to `1000 q` (up to 10 for
//! `q = 1e-2`); with `delta = 1e-2` only up to `100 q`, so typical optima would sit in the
//! quadratic piece, a penalty that tolerates violations. A smaller `delta` buys exactness only
//! for tiny margins and raises the curvature `q / delta^2` of the relaxed piece (stiffness for
//! the explicit continuation step). Scale `delta` with `c` when `c` is not of order one.
//!
//! Parameters: `q >= 0` finite, `delta > 0` finite. Output is finite for every finite `c`.

use super::{Method, saturate};

/// Relaxed barrier with weight `q` and threshold `delta`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Barrier {
    /// Barrier weight `q` (the thesis's smoothing constant `q_cin`).
    pub q: f64,
    /// Relaxation threshold `delta` on the margin `s = -c`.
    pub delta: f64,
}

/// In the quadratic piece `z = (2 delta - s) / delta >= 1`; clamping `z` keeps `z^2` finite for
/// any finite `c` (beyond it the penalty stays constant: such a violation is nonsense anyway).
const Z_MAX: f64 = 1e150;

impl Barrier {
    /// `B(s)` (without `q`).
    pub fn b(&self, s: f64) -> f64 {
        if s >= self.delta {
            -s.ln()
        } else {
            let z = self.z(s);
            0.5 * z * z - 0.5 - self.delta.ln()
        }
    }

    /// `B'(s)` (without `q`).
    pub fn db(&self, s: f64) -> f64 {
        if s >= self.delta {
            -1.0 / s
        } else {
            // Saturated so that `q * B'` is never `0 * inf` for a tiny `delta`.
            -saturate(self.z(s) / self.delta)
        }
    }

    /// `B''(s)` (without `q`): 0 where `B'` saturates.
    pub fn ddb(&self, s: f64) -> f64 {
        if s >= self.delta {
            1.0 / (s * s)
        } else if self.z(s) < Z_MAX && (self.z(s) / self.delta).is_finite() {
            1.0 / (self.delta * self.delta)
        } else {
            0.0
        }
    }

    fn z(&self, s: f64) -> f64 {
        ((2.0 * self.delta - s) / self.delta).min(Z_MAX)
    }
}

impl Method for Barrier {
    fn aux_per_row(&self) -> usize {
        0
    }

    fn validate(&self) -> Result<(), &'static str> {
        if !(self.q.is_finite() && self.q >= 0.0) {
            return Err("barrier weight q must be finite and >= 0");
        }
        if !(self.delta.is_finite() && self.delta > 0.0) {
            return Err("barrier threshold delta must be finite and > 0");
        }
        Ok(())
    }

    fn row_hamiltonian(&self, c: f64, _aux: &[f64]) -> f64 {
        saturate(self.q * self.b(-c))
    }

    fn row_stage(&self, c: f64, _aux: &[f64], _aux_residual: &mut [f64]) -> f64 {
        saturate(-self.q * self.db(-c))
    }

    fn row_weight_slope(&self, c: f64, _aux: &[f64], _target: Option<&[f64]>) -> Option<f64> {
        Some(saturate(self.q * self.ddb(-c)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::inequality::testutil::{EXTREME, fd_weight};

    const B: Barrier = Barrier {
        q: 0.3,
        delta: 1e-2,
    };

    #[test]
    fn pieces_match_in_value_slope_and_curvature_at_delta() {
        let d = B.delta;
        let exact = |s: f64| -s.ln();
        let quad = |s: f64| ((s - 2.0 * d) / d).powi(2) / 2.0 - 0.5 - d.ln();
        assert!((exact(d) - quad(d)).abs() < 1e-14);
        let e = 1e-6;
        let slope = |f: &dyn Fn(f64) -> f64| (f(d + e) - f(d - e)) / (2.0 * e);
        let curv = |f: &dyn Fn(f64) -> f64| (f(d + e) - 2.0 * f(d) + f(d - e)) / (e * e);
        assert!((slope(&exact) - slope(&quad)).abs() < 1e-6);
        assert!((slope(&exact) + 1.0 / d).abs() < 1e-6);
        assert!((curv(&exact) - curv(&quad)).abs() / curv(&exact) < 1e-4);
        // The implementation switches pieces at delta without a jump in B or B'.
        assert!((B.b(d * (1.0 - 1e-12)) - B.b(d)).abs() < 1e-9);
        assert!((B.db(d * (1.0 - 1e-12)) - B.db(d)).abs() < 1e-6);
    }

    #[test]
    fn weight_is_derivative_of_cost() {
        for c in [
            -2.0, -0.5, -0.02, -0.011, -0.009, -0.005, 0.0, 0.003, 0.1, 4.0,
        ] {
            let v = B.row_stage(c, &[], &mut []);
            let fd = fd_weight(&B, c, &[], 1e-7);
            assert!(
                (v - fd).abs() <= 1e-6 * (1.0 + v.abs()),
                "c={c}: {v} vs {fd}"
            );
        }
    }

    #[test]
    fn exact_piece_is_the_thesis_barrier() {
        let c = -0.5;
        assert!((B.row_hamiltonian(c, &[]) + 0.3 * (0.5f64).ln()).abs() < 1e-15);
        assert!((B.row_stage(c, &[], &mut []) - (-0.3 / c)).abs() < 1e-15);
    }

    #[test]
    fn finite_for_extreme_inputs() {
        for q in [0.0, 1e-3, 1.0, 1e200] {
            for delta in [1e-300, 1e-3, 1.0, 1e300] {
                let m = Barrier { q, delta };
                assert!(m.validate().is_ok());
                for c in EXTREME {
                    assert!(m.row_stage(c, &[], &mut []).is_finite(), "{m:?} c={c}");
                    assert!(m.row_hamiltonian(c, &[]).is_finite(), "{m:?} c={c}");
                }
            }
        }
    }

    #[test]
    fn weight_grows_with_violation() {
        let v: Vec<f64> = [0.0, 0.1, 1.0, 10.0]
            .iter()
            .map(|&c| B.row_stage(c, &[], &mut []))
            .collect();
        assert!(v.windows(2).all(|p| p[1] > p[0]));
    }

    #[test]
    fn invalid_parameters_are_named() {
        assert!(
            Barrier {
                q: -1.0,
                delta: 1e-3
            }
            .validate()
            .unwrap_err()
            .contains("q")
        );
        assert!(
            Barrier { q: 1.0, delta: 0.0 }
                .validate()
                .unwrap_err()
                .contains("delta")
        );
        assert!(
            Barrier {
                q: f64::NAN,
                delta: 1e-3
            }
            .validate()
            .is_err()
        );
    }
}
