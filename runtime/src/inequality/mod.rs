//! Inequality constraint handling (thesis §4.5 and appendix A.2).
//!
//! A component announces blocks of inequality rows `c(x, u) <= 0`, each with an
//! [`InequalityMethod`] that holds the *offsets* of the method's parameters in the component's
//! parameter vector. Per stage and per row the runtime turns the residual `c` into
//!
//! - the **weight** `v = dH/dc` that the component's fused gradient kernel multiplies into
//!   `(dc/dx)^T v` and `(dc/du)^T v` ([`crate::component::Multipliers::weight`]),
//! - for methods with extra stage variables ("aux", the last part of `w`), their residual rows of
//!   `F_l`, which are always `dH/d(aux)`, so that the whole stage residual is `F_l = dH/dw`,
//! - closed-form start values of the aux variables and their projection after an update.
//!
//! Methods: [`barrier`] (relaxed primal barrier, 0 aux per row), [`auxiliary`] (slack `nu` and
//! multiplier `lambda_in`, 2 aux per row), [`sigmoid`] (soft constraint, 0 aux per row).
//!
//! Adding a method (e.g. Fischer-Burmeister) means: a new module with a type implementing
//! [`Method`], a variant of [`InequalityMethod`] with its parameter offsets, and one variant of
//! [`Handler`] plus its arms in [`Handler::resolve`], [`Handler::method`] and
//! [`Handler::stage`]. Nothing else in the runtime dispatches on the method.
//!
//! Architecture invariant: nothing here allocates, panics or produces a NaN or an infinity from
//! finite inputs and valid parameters ([`Method::validate`]).

pub mod adapter;
pub mod auxiliary;
pub mod barrier;
pub mod sigmoid;

pub use adapter::RewardAdapter;
pub use auxiliary::{AdaptiveReward, Auxiliary, RewardSchedule};
pub use barrier::Barrier;
pub use sigmoid::Sigmoid;

use crate::component::InequalityMethod;

/// One inequality handling method with its parameter values, acting row by row.
///
/// Each row has residual `c` (wanted: `c <= 0`) and `aux_per_row()` stage variables `a`; the
/// method adds a term `h(c, a)` to the stage Hamiltonian `H`. The row functions return
/// `v = dh/dc` (the weight) and write `dh/da` (the aux rows of `F_l`). The block functions
/// (provided) loop over consecutive rows: `cin` has one entry per row, `aux` and `aux_residual`
/// `aux_per_row()` entries per row, row `k` owning `aux[k * n .. (k + 1) * n]`.
pub trait Method {
    /// Stage variables per row (slot length of each row in `aux`).
    fn aux_per_row(&self) -> usize;

    /// Checks the parameter values; the message names the offending parameter.
    fn validate(&self) -> Result<(), &'static str>;

    /// Hamiltonian term `h(c, a)` of one row.
    fn row_hamiltonian(&self, c: f64, aux: &[f64]) -> f64;

    /// Weight `v = dh/dc` of one row; writes `dh/da` into `aux_residual`.
    fn row_stage(&self, c: f64, aux: &[f64], aux_residual: &mut [f64]) -> f64;

    /// The condensed form of [`Method::row_stage`] (see [`crate::ocp::Ocp::stage`]): the row's
    /// aux variables are eliminated in closed form. From the reference values `aux` and the
    /// target residual `target` of the row's aux rows, writes into `aux_out` the aux values at
    /// which the aux rows take (to first order) the value `target` at this `c`, and returns the
    /// weight at those values. Methods without aux variables have nothing to eliminate: the
    /// default is [`Method::row_stage`].
    fn row_condense(&self, c: f64, aux: &[f64], target: &[f64], aux_out: &mut [f64]) -> f64 {
        let _ = target;
        self.row_stage(c, aux, aux_out)
    }

    /// `dv/dc`, the slope in `c` of the weight [`Method::stage`] gives one row (with
    /// `target`: the condensed weight of [`Method::row_condense`] at the reference `aux`),
    /// for the exact directional derivatives of a stage. `None` where the weight also moves
    /// with aux variables that are not condensed (no target): the default.
    fn row_weight_slope(&self, c: f64, aux: &[f64], target: Option<&[f64]>) -> Option<f64> {
        let _ = (c, aux, target);
        None
    }

    /// [`Method::row_weight_slope`] of row `k` of a block, with the row slots of
    /// [`Method::stage`] (a target holding a NaN counts as none, as there).
    fn block_weight_slope(
        &self,
        k: usize,
        c: f64,
        aux: &[f64],
        target: Option<&[f64]>,
    ) -> Option<f64> {
        let n = self.aux_per_row();
        let target = target
            .map(|z| slot(z, k, n))
            .filter(|z| !z.iter().any(|e| e.is_nan()));
        self.row_weight_slope(c, slot(aux, k, n), target)
    }

    /// Closed-form start values of the row's aux variables from `c`.
    fn row_init(&self, _c: f64, _aux: &mut [f64]) {}

    /// Projection of the row's aux variables after an explicit update step.
    fn row_project(&self, _aux: &mut [f64]) {}

    /// Weights and aux rows of a block: [`Method::row_stage`] per row without `target`
    /// (`out` receives the aux rows `dh/da`), [`Method::row_condense`] with it (`out` receives
    /// the condensed aux values). A row whose target holds a NaN is evaluated, not condensed:
    /// its aux values are data (a neighbour's, in a distributed local problem).
    fn stage(
        &self,
        cin: &[f64],
        aux: &[f64],
        target: Option<&[f64]>,
        weight: &mut [f64],
        out: &mut [f64],
    ) {
        let n = self.aux_per_row();
        for (k, (&c, v)) in cin.iter().zip(weight.iter_mut()).enumerate() {
            let (a, o) = (slot(aux, k, n), slot_mut(out, k, n));
            *v = match target.map(|z| slot(z, k, n)) {
                Some(z) if !z.iter().any(|e| e.is_nan()) => self.row_condense(c, a, z, o),
                _ => self.row_stage(c, a, o),
            };
        }
    }

    /// Sum of the Hamiltonian terms of a block.
    fn hamiltonian(&self, cin: &[f64], aux: &[f64]) -> f64 {
        let n = self.aux_per_row();
        cin.iter()
            .enumerate()
            .map(|(k, &c)| self.row_hamiltonian(c, slot(aux, k, n)))
            .sum()
    }

    /// Start values of a block's aux variables.
    fn init(&self, cin: &[f64], aux: &mut [f64]) {
        let n = self.aux_per_row();
        for (k, &c) in cin.iter().enumerate() {
            self.row_init(c, slot_mut(aux, k, n));
        }
    }

    /// Projection of a block's aux variables (`rows` rows).
    fn project(&self, rows: usize, aux: &mut [f64]) {
        let n = self.aux_per_row();
        for k in 0..rows {
            self.row_project(slot_mut(aux, k, n));
        }
    }
}

// Row slots; `get` keeps a too-short buffer from panicking (the runtime sizes them exactly).
fn slot(a: &[f64], k: usize, n: usize) -> &[f64] {
    a.get(k * n..(k + 1) * n).unwrap_or(&[])
}

fn slot_mut(a: &mut [f64], k: usize, n: usize) -> &mut [f64] {
    a.get_mut(k * n..(k + 1) * n).unwrap_or(&mut [])
}

/// A method with its parameter values read from a component's parameter vector: the enum
/// dispatch over [`InequalityMethod`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Handler {
    /// See [`Barrier`].
    Barrier(Barrier),
    /// See [`Auxiliary`].
    Auxiliary(Auxiliary),
    /// See [`Sigmoid`].
    Sigmoid(Sigmoid),
}

impl Handler {
    /// Reads the method's parameters from `p` at the offsets stored in `method`. A missing
    /// entry reads as NaN (rejected by [`Method::validate`]; the runtime checks offsets once when
    /// a component is added).
    pub fn resolve(method: &InequalityMethod, p: &[f64]) -> Self {
        let at = |k: usize| p.get(k).copied().unwrap_or(f64::NAN);
        match *method {
            InequalityMethod::Barrier { weight, delta } => Self::Barrier(Barrier {
                q: at(weight),
                delta: at(delta),
            }),
            InequalityMethod::Auxiliary { reward, nu_min, .. } => Self::Auxiliary(Auxiliary {
                r: at(reward),
                nu_min: at(nu_min),
            }),
            InequalityMethod::Sigmoid { kappa_h, kappa_a } => Self::Sigmoid(Sigmoid {
                kappa_h: at(kappa_h),
                kappa_a: at(kappa_a),
            }),
        }
    }

    /// The method behind the common interface.
    pub fn method(&self) -> &dyn Method {
        match self {
            Self::Barrier(m) => m,
            Self::Auxiliary(m) => m,
            Self::Sigmoid(m) => m,
        }
    }

    /// [`Method::stage`] dispatched statically, so that the row functions inline into the
    /// composed stage loop (its hot path).
    #[inline(always)]
    pub fn stage(
        &self,
        cin: &[f64],
        aux: &[f64],
        target: Option<&[f64]>,
        weight: &mut [f64],
        out: &mut [f64],
    ) {
        match self {
            Self::Barrier(m) => m.stage(cin, aux, target, weight, out),
            Self::Auxiliary(m) => m.stage(cin, aux, target, weight, out),
            Self::Sigmoid(m) => m.stage(cin, aux, target, weight, out),
        }
    }
}

/// Stage variables per row of `method` (without reading parameters).
pub fn aux_per_row(method: &InequalityMethod) -> usize {
    Handler::resolve(method, &[]).method().aux_per_row()
}

/// The offsets of the parameters `method` reads, for validating them against a component's
/// parameter count.
pub fn param_offsets(method: &InequalityMethod) -> [usize; 2] {
    match *method {
        InequalityMethod::Barrier { weight, delta } => [weight, delta],
        InequalityMethod::Auxiliary { reward, nu_min, .. } => [reward, nu_min],
        InequalityMethod::Sigmoid { kappa_h, kappa_a } => [kappa_h, kappa_a],
    }
}

/// Largest residual `max_k c_k` of a block (positive: violated by that much), for reports. NaN
/// if any row is NaN (a NaN must be reported, not hidden), `-inf` for an empty block.
pub fn max_violation(cin: &[f64]) -> f64 {
    let mut m = f64::NEG_INFINITY;
    for &c in cin {
        if c.is_nan() {
            return f64::NAN;
        }
        m = m.max(c);
    }
    m
}

/// `v` with `±inf` replaced by `±f64::MAX` (NaN is left alone): the last guard of the
/// methods' outputs, which can only overflow for extreme but finite inputs.
pub(crate) fn saturate(v: f64) -> f64 {
    v.clamp(-f64::MAX, f64::MAX)
}

#[cfg(test)]
pub(crate) mod testutil {
    use super::Method;

    /// Central difference of the block Hamiltonian w.r.t. `c` at one row.
    pub fn fd_weight(m: &dyn Method, c: f64, aux: &[f64], h: f64) -> f64 {
        (m.row_hamiltonian(c + h, aux) - m.row_hamiltonian(c - h, aux)) / (2.0 * h)
    }

    /// Extreme but finite inputs.
    pub const EXTREME: [f64; 13] = [
        0.0,
        -0.0,
        1e-300,
        -1e-300,
        1.0,
        -1.0,
        1e3,
        -1e3,
        1e150,
        -1e150,
        f64::MAX,
        -f64::MAX,
        f64::MIN_POSITIVE,
    ];
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resolve_reads_offsets_and_dispatches() {
        let p = [9.0, 0.5, 0.01, 7.0];
        let h = Handler::resolve(
            &InequalityMethod::Barrier {
                weight: 1,
                delta: 2,
            },
            &p,
        );
        assert_eq!(
            h,
            Handler::Barrier(Barrier {
                q: 0.5,
                delta: 0.01
            })
        );
        assert_eq!(h.method().aux_per_row(), 0);
        let h = Handler::resolve(
            &InequalityMethod::Auxiliary {
                reward: 3,
                nu_min: 2,
                adapt_reward: false,
            },
            &p,
        );
        assert_eq!(
            h,
            Handler::Auxiliary(Auxiliary {
                r: 7.0,
                nu_min: 0.01
            })
        );
        assert_eq!(h.method().aux_per_row(), 2);
        let h = Handler::resolve(
            &InequalityMethod::Sigmoid {
                kappa_h: 0,
                kappa_a: 1,
            },
            &p,
        );
        assert_eq!(
            h,
            Handler::Sigmoid(Sigmoid {
                kappa_h: 9.0,
                kappa_a: 0.5
            })
        );
    }

    #[test]
    fn weight_slopes_are_the_derivatives_of_the_weights() {
        let barrier = Barrier {
            q: 0.3,
            delta: 1e-2,
        };
        let sigmoid = Sigmoid {
            kappa_h: 2.0,
            kappa_a: 5.0,
        };
        let methods: [&dyn Method; 2] = [&barrier, &sigmoid];
        for m in methods {
            // Both sides of the barrier's threshold (c = -delta), away from it.
            for c in [-2.0, -0.3, -0.02, -0.005, 0.0, 0.004, 0.4, 1.5] {
                let e = 1e-7;
                let w = |c: f64| m.row_stage(c, &[], &mut []);
                let central = (w(c + e) - w(c - e)) / (2.0 * e);
                let slope = m
                    .row_weight_slope(c, &[], None)
                    .expect("methods without aux rows have one");
                assert!(
                    (slope - central).abs() <= 1e-5 * central.abs().max(1.0),
                    "c {c}: slope {slope}, central difference {central}"
                );
            }
        }
        let aux = Auxiliary {
            r: 1e-3,
            nu_min: 1e-3,
        };
        // Not condensed, the weight is the multiplier itself, an aux variable: no slope.
        assert_eq!(aux.row_weight_slope(-1.0, &[0.5, 0.1], None), None);
        // Condensed, at both branches (a met row and a violated one): the slope of the
        // condensed weight, which is affine in c.
        for (reference, target) in [([0.5, 0.1], [0.01, 0.02]), ([1e-3, 2.0], [0.0, 0.5])] {
            let w = |c: f64| aux.row_condense(c, &reference, &target, &mut [0.0; 2]);
            for c in [-0.3, -0.1, 0.05] {
                let e = 1e-6;
                let central = (w(c + e) - w(c - e)) / (2.0 * e);
                let slope = aux.row_weight_slope(c, &reference, Some(&target)).unwrap();
                assert!(
                    (slope - central).abs() <= 1e-6 * central.abs().max(1.0),
                    "c {c}, reference {reference:?}: slope {slope}, central {central}"
                );
            }
        }
    }

    #[test]
    fn missing_parameter_is_rejected_not_a_panic() {
        let h = Handler::resolve(
            &InequalityMethod::Barrier {
                weight: 5,
                delta: 6,
            },
            &[1.0],
        );
        assert!(h.method().validate().is_err());
    }

    #[test]
    fn violation_is_max_and_reports_nan() {
        assert_eq!(max_violation(&[-1.0, 0.25, -3.0]), 0.25);
        assert_eq!(max_violation(&[]), f64::NEG_INFINITY);
        assert!(max_violation(&[-1.0, f64::NAN]).is_nan());
    }

    #[test]
    fn block_functions_loop_rows_with_their_slots() {
        let m = Auxiliary {
            r: 0.1,
            nu_min: 1e-3,
        };
        let cin = [-0.25, 0.5];
        let mut aux = [0.0; 4];
        m.init(&cin, &mut aux);
        assert_eq!(aux, [0.5, 0.1, 1e-3, 50.0]);
        let mut w = [0.0; 2];
        let mut res = [0.0; 4];
        m.stage(&cin, &aux, None, &mut w, &mut res);
        assert_eq!(w, [0.1, 50.0]);
        assert!(res[0].abs() < 1e-15 && res[1].abs() < 1e-15);
        assert!((res[3] - (0.5 + 1e-6)).abs() < 1e-15);
    }
}
