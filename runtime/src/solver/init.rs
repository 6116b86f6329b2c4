//! Zero-horizon initialisation (algorithm.md §3 "Initialisation"): Newton on the `u` and `mu`
//! rows of `F_0(x_0, w, dV/dx(x_0)) = 0`, with a forward-difference Jacobian and a dense LU
//! with partial pivoting, all in buffers allocated once, so that the solver can re-initialise
//! inside a control update without allocating. Every index is below `m <= nw` or `nx`, the
//! sizes the buffers were allocated with.

use crate::ocp::Ocp;

/// Result of the zero-horizon Newton solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InitInfo {
    /// Newton iterations done.
    pub iterations: usize,
    /// Final `||F_0||` over the `u` and `mu` rows.
    pub residual: f64,
    /// `residual <= init_tol` was reached within `init_max_iterations`.
    pub converged: bool,
}

/// The Newton iteration met a NaN or infinity (at the start, or in every trial step).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct NonFinite;

/// Buffers of the zero-horizon Newton solve for `m = nu + neq` unknowns.
#[derive(Clone, Debug)]
pub(crate) struct Newton {
    m: usize,
    /// Current iterate (a whole stage vector; its aux part is set by `init_aux`).
    pub w: Vec<f64>,
    trial: Vec<f64>,
    r: Vec<f64>,
    r_trial: Vec<f64>,
    /// Row-major `m x m` Jacobian, overwritten by its LU factors.
    jac: Vec<f64>,
    piv: Vec<usize>,
    step: Vec<f64>,
    lam: Vec<f64>,
    dhdx: Vec<f64>,
    full: Vec<f64>,
}

fn norm(a: &[f64]) -> f64 {
    a.iter().map(|v| v * v).sum::<f64>().sqrt()
}

impl Newton {
    pub fn new(nx: usize, nu: usize, neq: usize, nw: usize) -> Self {
        let m = nu + neq;
        Self {
            m,
            w: vec![0.0; nw],
            trial: vec![0.0; nw],
            r: vec![0.0; m],
            r_trial: vec![0.0; m],
            jac: vec![0.0; m * m],
            piv: vec![0; m],
            step: vec![0.0; m],
            lam: vec![0.0; nx],
            dhdx: vec![0.0; nx],
            full: vec![0.0; nw],
        }
    }

    /// `r = F_0[..m]` at `w` (aux part of `w` set in closed form first). `lam` must hold
    /// `dV/dx(x0)`.
    fn eval<O: Ocp + ?Sized>(
        ocp: &mut O,
        t: f64,
        x0: &[f64],
        lam: &[f64],
        w: &mut [f64],
        dhdx: &mut [f64],
        full: &mut [f64],
        r: &mut [f64],
    ) {
        ocp.init_aux(t, x0, w);
        ocp.stage(t, x0, w, lam, dhdx, full);
        let m = r.len();
        r.copy_from_slice(&full[..m]);
    }

    /// Solves the zero-horizon problem at `(t, x0)` from `ocp.initial_guess`; the result is in
    /// `self.w`. `x0.len() == nx` is the caller's responsibility.
    pub fn solve<O: Ocp + ?Sized>(
        &mut self,
        ocp: &mut O,
        t: f64,
        x0: &[f64],
        max_iterations: usize,
        tol: f64,
    ) -> Result<InitInfo, NonFinite> {
        let m = self.m;
        self.w.fill(0.0);
        ocp.initial_guess(&mut self.w);
        ocp.final_costate(t, x0, &mut self.lam);
        Self::eval(
            ocp,
            t,
            x0,
            &self.lam,
            &mut self.w,
            &mut self.dhdx,
            &mut self.full,
            &mut self.r,
        );
        let mut rn = norm(&self.r);
        if !rn.is_finite() || !self.w.iter().all(|v| v.is_finite()) {
            return Err(NonFinite);
        }
        let mut iterations = 0;
        while rn > tol && iterations < max_iterations {
            iterations += 1;
            // Forward-difference Jacobian, column j = (r(w + e_j d) - r(w)) / d.
            for j in 0..m {
                self.trial.copy_from_slice(&self.w);
                let d = f64::EPSILON.sqrt() * self.w[j].abs().max(1.0);
                self.trial[j] += d;
                let d = self.trial[j] - self.w[j]; // the step actually representable
                Self::eval(
                    ocp,
                    t,
                    x0,
                    &self.lam,
                    &mut self.trial,
                    &mut self.dhdx,
                    &mut self.full,
                    &mut self.r_trial,
                );
                for i in 0..m {
                    self.jac[i * m + j] = (self.r_trial[i] - self.r[i]) / d;
                }
            }
            for i in 0..m {
                self.step[i] = -self.r[i];
            }
            if lu_solve(&mut self.jac, m, &mut self.piv, &mut self.step).is_err() {
                break;
            }
            // Backtracking on ||r||: full step first (one step for linear F_0).
            let mut accepted = false;
            let mut s = 1.0;
            for _ in 0..30 {
                self.trial.copy_from_slice(&self.w);
                for i in 0..m {
                    self.trial[i] += s * self.step[i];
                }
                Self::eval(
                    ocp,
                    t,
                    x0,
                    &self.lam,
                    &mut self.trial,
                    &mut self.dhdx,
                    &mut self.full,
                    &mut self.r_trial,
                );
                let rt = norm(&self.r_trial);
                if rt.is_finite() && rt < (1.0 - 1e-4 * s) * rn {
                    self.w.copy_from_slice(&self.trial);
                    self.r.copy_from_slice(&self.r_trial);
                    rn = rt;
                    accepted = true;
                    break;
                }
                s *= 0.5;
            }
            if !accepted {
                break;
            }
        }
        // `init_aux` ran on the accepted iterate inside `eval`; keep it consistent anyway.
        ocp.init_aux(t, x0, &mut self.w);
        Ok(InitInfo {
            iterations,
            residual: rn,
            converged: rn <= tol,
        })
    }
}

/// The matrix is singular to working precision.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Singular;

/// Solves `A x = b` in place (`b` becomes `x`) by LU with partial pivoting; `a` is row-major
/// `n x n` and is overwritten by its factors, `piv` has length `n`. No allocation.
pub(crate) fn lu_solve(
    a: &mut [f64],
    n: usize,
    piv: &mut [usize],
    b: &mut [f64],
) -> Result<(), Singular> {
    let scale = a.iter().fold(0.0f64, |s, v| s.max(v.abs()));
    if !scale.is_finite() || scale == 0.0 {
        return if n == 0 { Ok(()) } else { Err(Singular) };
    }
    let tiny = f64::EPSILON * scale * n as f64;
    for k in 0..n {
        let mut p = k;
        for i in k + 1..n {
            if a[i * n + k].abs() > a[p * n + k].abs() {
                p = i;
            }
        }
        if a[p * n + k].abs() <= tiny {
            return Err(Singular);
        }
        piv[k] = p;
        if p != k {
            for j in 0..n {
                a.swap(k * n + j, p * n + j);
            }
        }
        let pivot = a[k * n + k];
        for i in k + 1..n {
            let lik = a[i * n + k] / pivot;
            a[i * n + k] = lik;
            for j in k + 1..n {
                a[i * n + j] -= lik * a[k * n + j];
            }
        }
    }
    // Apply the row interchanges to b, then L y = P b, U x = y.
    for k in 0..n {
        b.swap(k, piv[k]);
    }
    for i in 0..n {
        let mut s = b[i];
        for j in 0..i {
            s -= a[i * n + j] * b[j];
        }
        b[i] = s;
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for j in i + 1..n {
            s -= a[i * n + j] * b[j];
        }
        b[i] = s / a[i * n + i];
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    #[test]
    fn lu_matches_nalgebra() {
        let n = 5;
        let m = DMatrix::from_fn(n, n, |i, j| {
            ((i * 3 + j * 5) % 7) as f64 - 3.0 + (i == j) as u8 as f64
        });
        let b = DVector::from_fn(n, |i, _| i as f64 - 1.5);
        let exact = m.clone().lu().solve(&b).unwrap();
        let mut a: Vec<f64> = (0..n * n).map(|k| m[(k / n, k % n)]).collect();
        let mut x = b.as_slice().to_vec();
        let mut piv = vec![0; n];
        lu_solve(&mut a, n, &mut piv, &mut x).unwrap();
        for (xi, ei) in x.iter().zip(exact.iter()) {
            assert!((xi - ei).abs() < 1e-12 * exact.norm(), "{x:?} vs {exact}");
        }
    }

    #[test]
    fn lu_reports_singular() {
        let mut a = vec![1.0, 2.0, 2.0, 4.0];
        let mut b = vec![1.0, 1.0];
        let mut piv = vec![0; 2];
        assert_eq!(lu_solve(&mut a, 2, &mut piv, &mut b), Err(Singular));
        let mut z = vec![0.0; 4];
        assert_eq!(lu_solve(&mut z, 2, &mut piv, &mut b), Err(Singular));
    }
}
