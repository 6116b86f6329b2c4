//! Matrix-free GMRES (Saad and Schultz) without restart.
//!
//! Solves `A x = b` for an operator known only through products `v -> A v`
//! ([`LinearOperator`]). From the warm start `x_0` with residual `r_0 = b - A x_0` and
//! `beta = ||r_0||`, iteration `k` extends the Arnoldi relation `A V_k = V_{k+1} H_k` (modified
//! Gram-Schmidt) and minimises `||beta e_1 - H_k y||` with Givens rotations, whose last
//! rotated entry `|g_{k+1}|` is the residual norm `||b - A (x_0 + V_k y)||` in exact arithmetic.
//! The iteration stops at the first of
//! - `|g_{k+1}| <= max(rtol ||b||, atol)` ([`GmresStatus::Converged`]),
//! - happy breakdown `h_{k+1,k} <= breakdown_tol ||A v_k||`: the Krylov space is invariant and
//!   the least-squares solution is the exact solution in it ([`GmresStatus::Breakdown`]),
//! - `kmax` iterations ([`GmresStatus::MaxIterations`]).
//!
//! All memory (basis `(kmax + 1) x n`, Hessenberg `(kmax + 1) x kmax`, rotations) is allocated
//! by [`Gmres::new`]; [`Gmres::solve`] never allocates. It checks the vector lengths and `kmax`
//! against the workspace first, so every index below is bounded by `n` and the capacity.

use core::fmt;

/// A linear operator `out = A v`, applied without forming `A`.
///
/// Implemented for every `FnMut(&[f64], &mut [f64])`; `out` has the length of `v` and need not
/// be cleared by the caller.
pub trait LinearOperator {
    /// Writes `A v` into `out`.
    fn apply(&mut self, v: &[f64], out: &mut [f64]);
}

impl<F: FnMut(&[f64], &mut [f64])> LinearOperator for F {
    fn apply(&mut self, v: &[f64], out: &mut [f64]) {
        self(v, out)
    }
}

/// Tolerances and iteration cap of one [`Gmres::solve`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GmresParams {
    /// Relative tolerance: stop when `||b - A x|| <= rtol ||b||`. `0` disables it.
    pub rtol: f64,
    /// Absolute tolerance: stop when `||b - A x|| <= atol`. `0` disables it.
    pub atol: f64,
    /// Iteration cap; at most the `kmax` the workspace was built for.
    pub kmax: usize,
    /// Happy-breakdown threshold relative to `||A v_k||` (default `1e-12`).
    pub breakdown_tol: f64,
}

impl Default for GmresParams {
    fn default() -> Self {
        Self {
            rtol: 1e-8,
            atol: 0.0,
            kmax: 10,
            breakdown_tol: 1e-12,
        }
    }
}

/// Why [`Gmres::solve`] stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GmresStatus {
    /// The residual met the relative or absolute tolerance.
    Converged,
    /// `kmax` iterations were done without meeting the tolerance.
    MaxIterations,
    /// Happy breakdown: the Krylov space became invariant under `A`; `x` is the least-squares
    /// solution in it (the exact solution when `A` is nonsingular).
    Breakdown,
    /// The operator or `b` produced a NaN or an infinity; `x` was left unchanged.
    NonFinite,
}

/// Result of one [`Gmres::solve`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GmresInfo {
    /// Arnoldi iterations done (operator applications, not counting the warm-start residual).
    pub iterations: usize,
    /// Residual norm `||b - A x||` of the returned `x` (the Givens estimate `|g_{k+1}|`).
    pub residual: f64,
    /// Why the iteration stopped.
    pub status: GmresStatus,
}

/// A call of [`Gmres::solve`] that does not fit the workspace.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GmresError {
    /// `b` or `x` does not have the workspace's dimension.
    DimensionMismatch {
        /// Dimension of the workspace.
        expected: usize,
        /// Length found.
        found: usize,
    },
    /// `params.kmax` exceeds the workspace's iteration capacity.
    KmaxTooLarge {
        /// Capacity of the workspace.
        capacity: usize,
        /// Requested cap.
        requested: usize,
    },
}

impl fmt::Display for GmresError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::DimensionMismatch { expected, found } => {
                write!(
                    f,
                    "GMRES vector of length {found}, workspace dimension {expected}"
                )
            }
            Self::KmaxTooLarge {
                capacity,
                requested,
            } => write!(
                f,
                "GMRES kmax {requested} exceeds the workspace capacity {capacity}"
            ),
        }
    }
}

impl std::error::Error for GmresError {}

/// GMRES workspace for dimension `n` and at most `kmax` iterations.
#[derive(Clone, Debug)]
pub struct Gmres {
    n: usize,
    kmax: usize,
    /// Krylov basis, row `j` = `v_j`, `(kmax + 1) x n`.
    basis: Vec<f64>,
    /// Hessenberg matrix by columns: column `k` holds `h_{0..=k+1, k}`, stride `kmax + 1`.
    hess: Vec<f64>,
    /// Givens cosines and sines.
    cs: Vec<f64>,
    sn: Vec<f64>,
    /// Rotated right-hand side `beta e_1`, length `kmax + 1`.
    g: Vec<f64>,
    /// Coefficients of the update `x += V y`.
    y: Vec<f64>,
    /// `A v_k` being orthogonalised.
    w: Vec<f64>,
}

/// `a . b` in four interleaved partial sums, added pairwise at the end: the sums are
/// independent, so the loop vectorises and does not wait on one addition per entry (a single
/// running sum was the largest cost of GMRES's own arithmetic). The same rounding on every
/// machine: the order depends only on the length. `a` and `b` have one length.
fn dot(a: &[f64], b: &[f64]) -> f64 {
    debug_assert_eq!(a.len(), b.len());
    let mut sums = [0.0; 4];
    let (a4, b4) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = a4
        .remainder()
        .iter()
        .zip(b4.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in a4.zip(b4) {
        for k in 0..4 {
            sums[k] += x[k] * y[k];
        }
    }
    ((sums[0] + sums[1]) + (sums[2] + sums[3])) + tail
}

/// The Euclidean norm, summed as [`dot`]; every norm of the solvers goes through it.
pub(super) fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

impl Gmres {
    /// Allocates a workspace for `n`-dimensional systems and up to `kmax` iterations.
    pub fn new(n: usize, kmax: usize) -> Self {
        Self {
            n,
            kmax,
            basis: vec![0.0; (kmax + 1) * n],
            hess: vec![0.0; (kmax + 1) * kmax],
            cs: vec![0.0; kmax],
            sn: vec![0.0; kmax],
            g: vec![0.0; kmax + 1],
            y: vec![0.0; kmax],
            w: vec![0.0; n],
        }
    }

    /// Makes this workspace one of [`Gmres::new`]`(n, kmax)`, reusing its memory: the contents
    /// are scratch (every solve writes before it reads), so only missing room is allocated,
    /// and a buffer is never copied to grow.
    pub(crate) fn reshape(&mut self, n: usize, kmax: usize) {
        self.reserve(n, kmax);
        (self.n, self.kmax) = (n, kmax);
        // `A v_k` lands here: exactly `n` long.
        self.w.resize(n, 0.0);
    }

    /// Room for a later [`Gmres::reshape`]`(n, kmax)` (the shape stays); the longer buffers
    /// are harmless, a solve indexes them by its shape.
    pub(crate) fn reserve(&mut self, n: usize, kmax: usize) {
        fn room(v: &mut Vec<f64>, len: usize) {
            if v.capacity() < len {
                *v = vec![0.0; len];
            } else if v.len() < len {
                v.resize(len, 0.0);
            }
        }
        room(&mut self.basis, (kmax + 1) * n);
        room(&mut self.hess, (kmax + 1) * kmax);
        room(&mut self.cs, kmax);
        room(&mut self.sn, kmax);
        room(&mut self.g, kmax + 1);
        room(&mut self.y, kmax);
    }

    /// Dimension `n` of the systems this workspace solves.
    pub fn dim(&self) -> usize {
        self.n
    }

    /// Iteration capacity of this workspace.
    pub fn capacity(&self) -> usize {
        self.kmax
    }

    /// Solves `A x = b` starting from the initial guess in `x`, overwriting `x` with the result.
    ///
    /// The warm-start residual costs one operator application unless `x` is zero (then
    /// `A x = 0` is taken exactly; for a difference-quotient operator it is exactly zero too).
    /// At most `params.kmax` further applications. Never allocates.
    pub fn solve<A: LinearOperator + ?Sized>(
        &mut self,
        a: &mut A,
        b: &[f64],
        x: &mut [f64],
        params: &GmresParams,
    ) -> Result<GmresInfo, GmresError> {
        let n = self.n;
        for len in [b.len(), x.len()] {
            if len != n {
                return Err(GmresError::DimensionMismatch {
                    expected: n,
                    found: len,
                });
            }
        }
        if params.kmax > self.kmax {
            return Err(GmresError::KmaxTooLarge {
                capacity: self.kmax,
                requested: params.kmax,
            });
        }
        // Beyond n iterations the basis cannot stay orthonormal: exact arithmetic ends by n.
        let kmax = params.kmax.min(n);
        let tol = (params.rtol * norm(b)).max(params.atol);
        let non_finite = GmresInfo {
            iterations: 0,
            residual: f64::NAN,
            status: GmresStatus::NonFinite,
        };

        // r_0 = b - A x_0 into v_0.
        let (v0, _) = self.basis.split_at_mut(n);
        if x.iter().all(|&xi| xi == 0.0) {
            v0.copy_from_slice(b);
        } else {
            a.apply(x, &mut self.w);
            for ((r, bi), wi) in v0.iter_mut().zip(b).zip(&self.w) {
                *r = bi - wi;
            }
        }
        let beta = norm(v0);
        if !beta.is_finite() {
            return Ok(non_finite);
        }
        if beta <= tol || kmax == 0 {
            let status = if beta <= tol {
                GmresStatus::Converged
            } else {
                GmresStatus::MaxIterations
            };
            return Ok(GmresInfo {
                iterations: 0,
                residual: beta,
                status,
            });
        }
        v0.iter_mut().for_each(|r| *r /= beta);
        self.g.iter_mut().for_each(|gi| *gi = 0.0);
        self.g[0] = beta;

        let ld = self.kmax + 1; // column stride of `hess`
        let mut status = GmresStatus::MaxIterations;
        let mut residual = beta;
        let mut iterations = 0;
        // Number of Hessenberg columns that enter the least-squares solution.
        let mut m = 0;
        for k in 0..kmax {
            iterations = k + 1;
            // w = A v_k.
            let (head, tail) = self.basis.split_at_mut((k + 1) * n);
            let vk = &head[k * n..];
            a.apply(vk, &mut self.w);
            let wnorm = norm(&self.w);
            // Modified Gram-Schmidt against v_0..v_k.
            let col = &mut self.hess[k * ld..(k + 1) * ld];
            for (j, vj) in head.chunks_exact(n).enumerate() {
                let hjk = dot(&self.w, vj);
                col[j] = hjk;
                for (wi, vi) in self.w.iter_mut().zip(vj) {
                    *wi -= hjk * vi;
                }
            }
            let hk1 = norm(&self.w);
            if !(wnorm.is_finite() && hk1.is_finite()) {
                return Ok(non_finite);
            }
            // Previous rotations on the new column.
            for j in 0..k {
                let (c, s) = (self.cs[j], self.sn[j]);
                let (h0, h1) = (col[j], col[j + 1]);
                col[j] = c * h0 + s * h1;
                col[j + 1] = -s * h0 + c * h1;
            }
            let breakdown = hk1 <= params.breakdown_tol * wnorm;
            let r = col[k].hypot(hk1);
            if r == 0.0 {
                // A v_k = 0 within the span: the column adds nothing, solve with the first k.
                status = GmresStatus::Breakdown;
                break;
            }
            let (c, s) = (col[k] / r, hk1 / r);
            self.cs[k] = c;
            self.sn[k] = s;
            col[k] = r;
            col[k + 1] = 0.0;
            self.g[k + 1] = -s * self.g[k];
            self.g[k] *= c;
            residual = self.g[k + 1].abs();
            m = k + 1;
            if breakdown {
                status = GmresStatus::Breakdown;
                break;
            }
            if residual <= tol {
                status = GmresStatus::Converged;
                break;
            }
            // v_{k+1} = w / h_{k+1,k}; `tail` holds rows k+1..=capacity, k < capacity.
            let vnext = &mut tail[..n];
            for (vi, wi) in vnext.iter_mut().zip(&self.w) {
                *vi = wi / hk1;
            }
        }

        // Back substitution H[0..m, 0..m] y = g[0..m] (upper triangular after the rotations).
        for i in (0..m).rev() {
            let mut s = self.g[i];
            for j in i + 1..m {
                s -= self.hess[j * ld + i] * self.y[j];
            }
            self.y[i] = s / self.hess[i * ld + i];
        }
        if !self.y[..m].iter().all(|yi| yi.is_finite()) {
            return Ok(GmresInfo {
                iterations,
                ..non_finite
            });
        }
        for (j, vj) in self.basis.chunks_exact(n).take(m).enumerate() {
            let yj = self.y[j];
            for (xi, vi) in x.iter_mut().zip(vj) {
                *xi += yj * vi;
            }
        }
        Ok(GmresInfo {
            iterations,
            residual,
            status,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    /// A well-conditioned nonsymmetric test matrix (diagonally dominant, deterministic).
    fn matrix(n: usize) -> DMatrix<f64> {
        DMatrix::from_fn(n, n, |i, j| {
            let s = ((i * 7 + j * 13) % 11) as f64 / 11.0 - 0.5;
            if i == j { 4.0 + s } else { s }
        })
    }

    fn rhs(n: usize) -> DVector<f64> {
        DVector::from_fn(n, |i, _| 1.0 + (i as f64).sin())
    }

    fn op(a: &DMatrix<f64>) -> impl FnMut(&[f64], &mut [f64]) + '_ {
        move |v: &[f64], out: &mut [f64]| {
            let y = a * DVector::from_column_slice(v);
            out.copy_from_slice(y.as_slice());
        }
    }

    fn true_residual(a: &DMatrix<f64>, b: &DVector<f64>, x: &[f64]) -> f64 {
        (b - a * DVector::from_column_slice(x)).norm()
    }

    #[test]
    fn dot_counts_every_entry_at_every_length() {
        // Small integers: every partial sum is exact, so any dropped or doubled entry (in the
        // chunks or the remainder) shows as a wrong integer.
        for n in 0..=11 {
            let a: Vec<f64> = (0..n).map(|i| (i + 1) as f64).collect();
            let b: Vec<f64> = (0..n).map(|i| (2 * i + 3) as f64).collect();
            let want: f64 = (0..n).map(|i| ((i + 1) * (2 * i + 3)) as f64).sum();
            assert_eq!(dot(&a, &b), want, "length {n}");
            assert_eq!(
                norm(&a),
                (0..n)
                    .map(|i| ((i + 1) * (i + 1)) as f64)
                    .sum::<f64>()
                    .sqrt()
            );
        }
    }

    #[test]
    fn exact_in_n_iterations() {
        let n = 6;
        let (a, b) = (matrix(n), rhs(n));
        let exact = a.clone().lu().solve(&b).unwrap();
        let mut g = Gmres::new(n, 10);
        let mut x = vec![0.0; n];
        let params = GmresParams {
            rtol: 1e-13,
            kmax: 10,
            ..GmresParams::default()
        };
        let info = g.solve(&mut op(&a), b.as_slice(), &mut x, &params).unwrap();
        assert!(info.iterations <= n, "{info:?}");
        assert!(matches!(
            info.status,
            GmresStatus::Converged | GmresStatus::Breakdown
        ));
        let err = (DVector::from_column_slice(&x) - &exact).norm() / exact.norm();
        assert!(err < 1e-12, "relative error {err}");
        // With the tolerance at zero it must take exactly n iterations and end in breakdown.
        let mut x = vec![0.0; n];
        let params = GmresParams {
            rtol: 0.0,
            kmax: 10,
            ..GmresParams::default()
        };
        let info = g.solve(&mut op(&a), b.as_slice(), &mut x, &params).unwrap();
        assert_eq!(info.iterations, n, "{info:?}");
        assert!(true_residual(&a, &b, &x) < 1e-12);
    }

    #[test]
    fn residual_estimate_matches_true_residual() {
        let n = 8;
        let (a, b) = (matrix(n), rhs(n));
        let mut g = Gmres::new(n, 3);
        let mut x = vec![0.0; n];
        let params = GmresParams {
            rtol: 0.0,
            kmax: 3,
            ..GmresParams::default()
        };
        let info = g.solve(&mut op(&a), b.as_slice(), &mut x, &params).unwrap();
        assert_eq!(info.status, GmresStatus::MaxIterations);
        assert_eq!(info.iterations, 3);
        let r = true_residual(&a, &b, &x);
        assert!(
            (info.residual - r).abs() < 1e-12 * b.norm(),
            "{info:?} vs {r}"
        );
        assert!(r < b.norm());
    }

    #[test]
    fn rtol_zero_always_runs_kmax() {
        let n = 12;
        let (a, b) = (matrix(n), rhs(n));
        let mut g = Gmres::new(n, 5);
        let params = GmresParams {
            rtol: 0.0,
            atol: 0.0,
            kmax: 5,
            ..GmresParams::default()
        };
        let mut x = vec![0.0; n];
        let info = g.solve(&mut op(&a), b.as_slice(), &mut x, &params).unwrap();
        assert_eq!(
            (info.iterations, info.status),
            (5, GmresStatus::MaxIterations)
        );
        // A loose tolerance stops early.
        let mut x = vec![0.0; n];
        let loose = GmresParams {
            rtol: 0.5,
            ..params
        };
        let info = g.solve(&mut op(&a), b.as_slice(), &mut x, &loose).unwrap();
        assert_eq!(info.status, GmresStatus::Converged);
        assert!(info.iterations < 5);
        assert!(info.residual <= 0.5 * b.norm());
    }

    #[test]
    fn happy_breakdown_on_invariant_subspace() {
        // b is a combination of two eigenvectors of a diagonal matrix: exact after 2 steps.
        let n = 5;
        let a = DMatrix::from_diagonal(&DVector::from_vec(vec![1.0, 2.0, 3.0, 4.0, 5.0]));
        let b = DVector::from_vec(vec![0.0, 2.0, 0.0, 8.0, 0.0]);
        let mut g = Gmres::new(n, 5);
        let mut x = vec![0.0; n];
        let params = GmresParams {
            rtol: 0.0,
            kmax: 5,
            ..GmresParams::default()
        };
        let info = g.solve(&mut op(&a), b.as_slice(), &mut x, &params).unwrap();
        assert_eq!(info.status, GmresStatus::Breakdown);
        assert_eq!(info.iterations, 2);
        assert!(info.residual < 1e-14);
        for (xi, ei) in x.iter().zip([0.0, 1.0, 0.0, 2.0, 0.0]) {
            assert!((xi - ei).abs() < 1e-14, "{x:?}");
        }
        // Identity: breakdown in the first iteration.
        let eye = DMatrix::<f64>::identity(n, n);
        let mut x = vec![0.0; n];
        let info = g
            .solve(&mut op(&eye), b.as_slice(), &mut x, &params)
            .unwrap();
        assert_eq!((info.iterations, info.status), (1, GmresStatus::Breakdown));
        assert!(true_residual(&eye, &b, &x) < 1e-14);
    }

    #[test]
    fn singular_operator_breaks_down_without_nan() {
        // A v_0 = 0: no direction helps, x stays, residual is ||b||.
        let n = 3;
        let a = DMatrix::<f64>::zeros(n, n);
        let b = rhs(n);
        let mut g = Gmres::new(n, 3);
        let mut x = vec![0.0; n];
        let params = GmresParams {
            kmax: 3,
            ..GmresParams::default()
        };
        let info = g.solve(&mut op(&a), b.as_slice(), &mut x, &params).unwrap();
        assert_eq!(info.status, GmresStatus::Breakdown);
        assert!((info.residual - b.norm()).abs() < 1e-14);
        assert!(x.iter().all(|&xi| xi == 0.0));
    }

    #[test]
    fn warm_start_from_solution_needs_no_iteration() {
        let n = 6;
        let (a, b) = (matrix(n), rhs(n));
        let exact = a.clone().lu().solve(&b).unwrap();
        let mut g = Gmres::new(n, 6);
        let params = GmresParams {
            rtol: 1e-10,
            kmax: 6,
            ..GmresParams::default()
        };
        let mut x = exact.as_slice().to_vec();
        let info = g.solve(&mut op(&a), b.as_slice(), &mut x, &params).unwrap();
        assert_eq!((info.iterations, info.status), (0, GmresStatus::Converged));
        // A nearby warm start converges in fewer iterations than the cold start.
        let params = GmresParams {
            rtol: 1e-6,
            ..params
        };
        let mut cold = vec![0.0; n];
        let cold_info = g
            .solve(&mut op(&a), b.as_slice(), &mut cold, &params)
            .unwrap();
        let mut warm: Vec<f64> = exact.iter().map(|e| e * (1.0 + 1e-5)).collect();
        let warm_info = g
            .solve(&mut op(&a), b.as_slice(), &mut warm, &params)
            .unwrap();
        assert!(warm_info.iterations < cold_info.iterations);
        assert!(true_residual(&a, &b, &warm) <= 1e-6 * b.norm() * (1.0 + 1e-9));
    }

    #[test]
    fn absolute_tolerance_and_zero_rhs() {
        let n = 4;
        let a = matrix(n);
        let mut g = Gmres::new(n, 4);
        let mut x = vec![0.0; n];
        let params = GmresParams {
            rtol: 0.0,
            atol: 0.0,
            kmax: 4,
            ..GmresParams::default()
        };
        let zero = vec![0.0; n];
        let info = g.solve(&mut op(&a), &zero, &mut x, &params).unwrap();
        assert_eq!((info.iterations, info.status), (0, GmresStatus::Converged));
        let b = rhs(n);
        let params = GmresParams {
            atol: 10.0 * b.norm(),
            ..params
        };
        let info = g.solve(&mut op(&a), b.as_slice(), &mut x, &params).unwrap();
        assert_eq!((info.iterations, info.status), (0, GmresStatus::Converged));
    }

    #[test]
    fn errors_and_non_finite() {
        let mut g = Gmres::new(3, 2);
        let mut x = vec![0.0; 3];
        let mut id = |v: &[f64], out: &mut [f64]| out.copy_from_slice(v);
        let params = GmresParams {
            kmax: 2,
            ..GmresParams::default()
        };
        assert_eq!(
            g.solve(&mut id, &[1.0; 2], &mut x, &params),
            Err(GmresError::DimensionMismatch {
                expected: 3,
                found: 2
            })
        );
        let too_many = GmresParams { kmax: 3, ..params };
        assert!(matches!(
            g.solve(&mut id, &[1.0; 3], &mut x, &too_many),
            Err(GmresError::KmaxTooLarge { .. })
        ));
        let mut nan = |_: &[f64], out: &mut [f64]| out.fill(f64::NAN);
        let info = g.solve(&mut nan, &[1.0; 3], &mut x, &params).unwrap();
        assert_eq!(info.status, GmresStatus::NonFinite);
        assert!(x.iter().all(|&xi| xi == 0.0));
    }
}
