//! Zero-horizon initialisation: Newton on the `u` and `mu`
//! rows of `F_0(x_0, w, dV/dx(x_0)) = 0`, with a forward-difference Jacobian and a dense LU
//! with partial pivoting, all in buffers allocated once, so that the solver can re-initialise
//! inside a control update without allocating. Every index is below `m <= nw` or `nx`, the
//! sizes the buffers were allocated with.

use super::gmres::norm;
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

/// Where [`crate::solver::Solver::initialize_with`] starts.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum InitialGuess<'a> {
    /// The OCP's own guess ([`crate::Ocp::initial_guess`]; for a
    /// [`crate::compose::Composition`] per agent the controls set by
    /// [`crate::compose::Composition::set_initial_controls`], else its parameter `u_des`, else
    /// zeros), refined by the zero-horizon Newton solve and copied to every stage.
    #[default]
    Ocp,
    /// These controls (length `nu`, all agents in layout order) as the start of the
    /// zero-horizon Newton solve, whose result is copied to every stage
    /// ([`crate::Settings::init_max_iterations`] `= 0`: used as they are).
    Controls(&'a [f64]),
    /// A control trajectory, `N` stages of `nu` controls, used as it is (no Newton solve):
    /// equality multipliers zero, auxiliary variables in closed form at the states the
    /// trajectory predicts.
    Trajectory(&'a [f64]),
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
    /// Copy of `w` for the closed-form aux values of a subset solve.
    aux: Vec<f64>,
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
            aux: vec![0.0; nw],
        }
    }

    /// `r` = the unknowns' rows of `F_0` at `w`, the aux part of `w` set in closed form first
    /// (all of it, or only the entries `u.aux` for a subset). `lam` must hold `dV/dx(x0)`.
    fn eval<O: Ocp + ?Sized>(
        ocp: &mut O,
        t: f64,
        x0: &[f64],
        lam: &[f64],
        u: Unknowns<'_>,
        w: &mut [f64],
        b: &mut Buffers<'_>,
        r: &mut [f64],
    ) {
        match u {
            Unknowns::All(m) => {
                ocp.init_aux(t, x0, w);
                ocp.stage(t, x0, w, None, lam, b.dhdx, b.full);
                r.copy_from_slice(&b.full[..m]);
            }
            Unknowns::Subset { rows, aux } => {
                // init_aux sets every aux entry; only the new ones may change.
                b.aux.copy_from_slice(w);
                ocp.init_aux(t, x0, b.aux);
                for &k in aux {
                    w[k] = b.aux[k];
                }
                ocp.stage(t, x0, w, None, lam, b.dhdx, b.full);
                for (ri, &k) in r.iter_mut().zip(rows) {
                    *ri = b.full[k];
                }
            }
        }
    }

    /// Solves the zero-horizon problem at `(t, x0)` from `ocp.initial_guess`, with its controls
    /// replaced by `controls` if given (length `nu`); the result is in `self.w`. Zero
    /// iterations keep the start (its aux part in closed form). `x0.len() == nx` and the length
    /// of `controls` are the caller's responsibility.
    pub fn solve<O: Ocp + ?Sized>(
        &mut self,
        ocp: &mut O,
        t: f64,
        x0: &[f64],
        controls: Option<&[f64]>,
        max_iterations: usize,
        tol: f64,
    ) -> Result<InitInfo, NonFinite> {
        self.w.fill(0.0);
        ocp.initial_guess(&mut self.w);
        if let Some(c) = controls {
            self.w[..c.len()].copy_from_slice(c);
        }
        let m = self.m;
        self.iterate(ocp, t, x0, Unknowns::All(m), max_iterations, tol)
    }

    /// The local zero-horizon solve of an event: Newton on the stage entries
    /// `rows` (controls and equality multipliers of new components) and their rows of `F_0`,
    /// every other entry of `self.w` fixed at the value the caller put there; of the aux part
    /// only the entries `aux` are set in closed form. `rows.len() <= nu + neq`.
    pub fn solve_subset<O: Ocp + ?Sized>(
        &mut self,
        ocp: &mut O,
        t: f64,
        x0: &[f64],
        rows: &[usize],
        aux: &[usize],
        max_iterations: usize,
        tol: f64,
    ) -> Result<InitInfo, NonFinite> {
        if rows.len() > self.m || rows.iter().chain(aux).any(|&k| k >= self.w.len()) {
            return Err(NonFinite);
        }
        let u = Unknowns::Subset { rows, aux };
        self.iterate(ocp, t, x0, u, max_iterations, tol)
    }

    /// Damped Newton from `self.w` on the unknowns `u`.
    fn iterate<O: Ocp + ?Sized>(
        &mut self,
        ocp: &mut O,
        t: f64,
        x0: &[f64],
        u: Unknowns<'_>,
        max_iterations: usize,
        tol: f64,
    ) -> Result<InitInfo, NonFinite> {
        let m = u.len();
        let Self {
            w,
            trial,
            r,
            r_trial,
            jac,
            piv,
            step,
            lam,
            dhdx,
            full,
            aux,
            ..
        } = self;
        let (r, r_trial) = (&mut r[..m], &mut r_trial[..m]);
        let (jac, piv, step) = (&mut jac[..m * m], &mut piv[..m], &mut step[..m]);
        let mut b = Buffers { dhdx, full, aux };
        ocp.final_costate(t, x0, lam);
        Self::eval(ocp, t, x0, lam, u, w, &mut b, r);
        let mut rn = norm(r);
        if !rn.is_finite() || !w.iter().all(|v| v.is_finite()) {
            return Err(NonFinite);
        }
        let mut iterations = 0;
        while rn > tol && iterations < max_iterations {
            iterations += 1;
            // Forward-difference Jacobian, column j = (r(w + e_j d) - r(w)) / d.
            for j in 0..m {
                let k = u.index(j);
                trial.copy_from_slice(w);
                let d = f64::EPSILON.sqrt() * w[k].abs().max(1.0);
                trial[k] += d;
                let d = trial[k] - w[k]; // the step actually representable
                Self::eval(ocp, t, x0, lam, u, trial, &mut b, r_trial);
                for i in 0..m {
                    jac[i * m + j] = (r_trial[i] - r[i]) / d;
                }
            }
            for i in 0..m {
                step[i] = -r[i];
            }
            if lu_solve(jac, m, piv, step).is_err() {
                break;
            }
            // Backtracking on ||r||: full step first (one step for linear F_0).
            let mut accepted = false;
            let mut s = 1.0;
            for _ in 0..30 {
                trial.copy_from_slice(w);
                for i in 0..m {
                    trial[u.index(i)] += s * step[i];
                }
                Self::eval(ocp, t, x0, lam, u, trial, &mut b, r_trial);
                let rt = norm(r_trial);
                if rt.is_finite() && rt < (1.0 - 1e-4 * s) * rn {
                    w.copy_from_slice(trial);
                    r.copy_from_slice(r_trial);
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
        match u {
            Unknowns::All(_) => ocp.init_aux(t, x0, w),
            Unknowns::Subset { aux: idx, .. } => {
                b.aux.copy_from_slice(w);
                ocp.init_aux(t, x0, b.aux);
                for &k in idx {
                    w[k] = b.aux[k];
                }
            }
        }
        Ok(InitInfo {
            iterations,
            residual: rn,
            converged: rn <= tol,
        })
    }
}

/// The unknowns of a Newton solve: the first `m` stage entries (`u` and `mu`), or a subset.
#[derive(Clone, Copy)]
enum Unknowns<'a> {
    All(usize),
    Subset { rows: &'a [usize], aux: &'a [usize] },
}

impl Unknowns<'_> {
    fn len(&self) -> usize {
        match self {
            Self::All(m) => *m,
            Self::Subset { rows, .. } => rows.len(),
        }
    }
    /// Stage-vector index of unknown `j`.
    fn index(&self, j: usize) -> usize {
        match self {
            Self::All(_) => j,
            Self::Subset { rows, .. } => rows[j],
        }
    }
}

/// Scratch of one evaluation.
struct Buffers<'a> {
    dhdx: &'a mut [f64],
    full: &'a mut [f64],
    aux: &'a mut [f64],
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
