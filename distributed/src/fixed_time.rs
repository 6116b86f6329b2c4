//! The discretised optimality conditions at one frozen time, solved exactly: the reference by
//! which a distributed solution is compared with the central one (fixed-time equivalence).
//!
//! With time `t`, the measured state `x_0` and the horizon frozen, the discretised
//! optimality conditions (thesis §4.3) condensed by single shooting are one system `F(U) = 0`:
//!
//! ```text
//! x_{l+1} = x_l + dtau f(x_l, u_l),      lambda_N = dV/dx(x_N),
//! lambda_l = lambda_{l+1} + dtau dH/dx(x_l, w_l, lambda_{l+1}),
//! F_l = [dH/du ; ceq ; aux rows](x_l, w_l, lambda_{l+1}),           l = 0 .. N-1.
//! ```
//!
//! [`Newton`] solves it by Newton's method with matrix-free GMRES (forward-difference
//! Jacobian products, a backtracking line search on `||F||`, [`Ocp::project`] after every step).
//! The real-time loop never uses it: it tracks the same solution by continuation
//! ([`denmpc::Solver`]); here it is solved to a tolerance, for comparisons.

use denmpc::Ocp;
use denmpc::solver::{Gmres, GmresParams};

/// The frozen grid: node `l` at `t + l dtau`, `stages` stages.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    /// Time of node 0.
    pub t: f64,
    /// Stage interval.
    pub dtau: f64,
    /// Number of stages `N`.
    pub stages: usize,
}

impl Grid {
    /// Time of node `l`, as the solver computes it.
    pub fn tau(&self, l: usize) -> f64 {
        self.t + l as f64 * self.dtau
    }
}

/// States and costates of one sweep: `x_0 .. x_N` and `lambda_0 .. lambda_N`, node after node.
#[derive(Clone, Debug)]
pub struct Sweep {
    nx: usize,
    /// States, `(N + 1) nx`.
    pub x: Vec<f64>,
    /// Costates, `(N + 1) nx` (`lambda_0` is computed too).
    pub lambda: Vec<f64>,
    dx: Vec<f64>,
    dhdx: Vec<f64>,
}

impl Sweep {
    /// Buffers for `stages` stages of `nx` states.
    pub fn new(nx: usize, stages: usize) -> Self {
        Self {
            nx,
            x: vec![0.0; (stages + 1) * nx],
            lambda: vec![0.0; (stages + 1) * nx],
            dx: vec![0.0; nx],
            dhdx: vec![0.0; nx],
        }
    }

    /// Node `l`'s states.
    pub fn state(&self, l: usize) -> &[f64] {
        &self.x[l * self.nx..(l + 1) * self.nx]
    }
}

/// The predicted states `x_1 .. x_N` of `u` from `x0` at the frozen grid (by [`residual`];
/// allocates: for set-ups and measurements, not for a loop).
pub fn states<O: Ocp + ?Sized>(ocp: &mut O, grid: Grid, x0: &[f64], u: &[f64]) -> Vec<f64> {
    let mut sweep = Sweep::new(x0.len(), grid.stages);
    let mut f = vec![0.0; u.len()];
    residual(ocp, grid, x0, u, &mut sweep, &mut f);
    sweep.x[x0.len()..].to_vec()
}

/// `F(U)` at the frozen grid (module documentation); states and costates into `s`. Returns
/// `||F||` (NaN or infinite if a value was).
pub fn residual<O: Ocp + ?Sized>(
    ocp: &mut O,
    grid: Grid,
    x0: &[f64],
    u: &[f64],
    s: &mut Sweep,
    f: &mut [f64],
) -> f64 {
    let d = ocp.dims();
    let (nx, nw, n) = (d.nx, d.nw(), grid.stages);
    s.x[..nx].copy_from_slice(x0);
    for l in 0..n {
        let (done, next) = s.x.split_at_mut((l + 1) * nx);
        let xl = &done[l * nx..];
        ocp.dynamics(grid.tau(l), xl, &u[l * nw..(l + 1) * nw], &mut s.dx);
        for ((xn, xv), dv) in next[..nx].iter_mut().zip(xl).zip(&s.dx) {
            *xn = xv + grid.dtau * dv;
        }
    }
    ocp.final_costate(grid.tau(n), &s.x[n * nx..], &mut s.lambda[n * nx..]);
    for l in (0..n).rev() {
        let (head, tail) = s.lambda.split_at_mut((l + 1) * nx);
        let next = &tail[..nx];
        ocp.stage(
            grid.tau(l),
            &s.x[l * nx..(l + 1) * nx],
            &u[l * nw..(l + 1) * nw],
            None,
            next,
            &mut s.dhdx,
            &mut f[l * nw..(l + 1) * nw],
        );
        for ((lv, nv), g) in head[l * nx..].iter_mut().zip(next).zip(&s.dhdx) {
            *lv = nv + grid.dtau * g;
        }
    }
    norm(f)
}

/// `dF/dU` at `u` by central differences (step `1e-6 max(1, |u_k|)`), row-major, one column
/// per entry of `U`. Without constraint rows `F` is the gradient of the discretised cost
/// (divided by `dtau`), so this is its reduced Hessian: symmetric up to the differences'
/// error, and positive definite at a strict local minimum.
pub fn jacobian<O: Ocp + ?Sized>(ocp: &mut O, grid: Grid, x0: &[f64], u: &[f64]) -> Vec<f64> {
    let d = ocp.dims();
    let n = u.len();
    let mut s = Sweep::new(d.nx, grid.stages);
    let (mut plus, mut minus) = (vec![0.0; n], vec![0.0; n]);
    let mut at = u.to_vec();
    let mut j = vec![0.0; n * n];
    for k in 0..n {
        let h = 1e-6 * u[k].abs().max(1.0);
        at[k] = u[k] + h;
        residual(ocp, grid, x0, &at, &mut s, &mut plus);
        at[k] = u[k] - h;
        residual(ocp, grid, x0, &at, &mut s, &mut minus);
        at[k] = u[k];
        for (row, (p, m)) in plus.iter().zip(&minus).enumerate() {
            j[row * n + k] = (p - m) / (2.0 * h);
        }
    }
    j
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Report of one [`Newton::solve`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NewtonInfo {
    /// Newton steps taken.
    pub iterations: usize,
    /// `||F||` at the returned `U`.
    pub f_norm: f64,
    /// Whether `||F|| <= tol` was reached.
    pub converged: bool,
    /// GMRES iterations over all steps.
    pub gmres_iterations: usize,
}

/// Newton's method on `F(U) = 0` (module documentation), with buffers for one problem size.
#[derive(Clone, Debug)]
pub struct Newton {
    n: usize,
    gmres: Gmres,
    kmax: usize,
    f: Vec<f64>,
    ft: Vec<f64>,
    du: Vec<f64>,
    ut: Vec<f64>,
    rhs: Vec<f64>,
    /// The sweep of the last accepted `U`.
    pub sweep: Sweep,
    trial: Sweep,
}

impl Newton {
    /// Buffers for an OCP of `nx` states and `nw` stage entries over `stages` stages, GMRES
    /// with at most `kmax` iterations per step (capped at the dimension).
    pub fn new(nx: usize, nw: usize, stages: usize, kmax: usize) -> Self {
        let n = nw * stages;
        let kmax = kmax.min(n).max(1);
        Self {
            n,
            gmres: Gmres::new(n, kmax),
            kmax,
            f: vec![0.0; n],
            ft: vec![0.0; n],
            du: vec![0.0; n],
            ut: vec![0.0; n],
            rhs: vec![0.0; n],
            sweep: Sweep::new(nx, stages),
            trial: Sweep::new(nx, stages),
        }
    }

    /// `F` at the last accepted `U`.
    pub fn residual(&self) -> &[f64] {
        &self.f
    }

    /// Solves `F(U) = 0` from the `U` given (`N nw`, overwritten by the solution) until
    /// `||F|| <= tol` or `max_steps` steps.
    pub fn solve<O: Ocp + ?Sized>(
        &mut self,
        ocp: &mut O,
        grid: Grid,
        x0: &[f64],
        u: &mut [f64],
        tol: f64,
        max_steps: usize,
    ) -> NewtonInfo {
        let nw = ocp.dims().nw();
        let mut info = NewtonInfo {
            iterations: 0,
            f_norm: f64::NAN,
            converged: false,
            gmres_iterations: 0,
        };
        if u.len() != self.n || nw * grid.stages != self.n {
            return info;
        }
        let mut fn0 = residual(ocp, grid, x0, u, &mut self.sweep, &mut self.f);
        info.f_norm = fn0;
        while info.iterations < max_steps && fn0.is_finite() && fn0 > tol {
            info.iterations += 1;
            let Self {
                gmres,
                f,
                ft,
                du,
                ut,
                rhs,
                trial,
                kmax,
                sweep,
                ..
            } = self;
            for (r, v) in rhs.iter_mut().zip(f.iter()) {
                *r = -v;
            }
            du.fill(0.0);
            let unorm = norm(u);
            let eps = 1e-7 * (1.0 + unorm);
            let mut op = |v: &[f64], out: &mut [f64]| {
                let vn = norm(v);
                if vn == 0.0 {
                    out.fill(0.0);
                    return;
                }
                let e = eps / vn;
                for ((t, a), b) in ut.iter_mut().zip(u.iter()).zip(v) {
                    *t = a + e * b;
                }
                residual(ocp, grid, x0, ut, trial, out);
                for (o, b) in out.iter_mut().zip(f.iter()) {
                    *o = (*o - b) / e;
                }
            };
            let params = GmresParams {
                rtol: 1e-6,
                atol: 0.0,
                kmax: *kmax,
                ..GmresParams::default()
            };
            match gmres.solve(&mut op, rhs, du, &params) {
                Ok(g) => info.gmres_iterations += g.iterations,
                Err(_) => break,
            }
            // Backtracking on ||F||.
            let mut alpha = 1.0;
            let mut accepted = false;
            for _ in 0..30 {
                for ((t, a), d) in ut.iter_mut().zip(u.iter()).zip(du.iter()) {
                    *t = a + alpha * d;
                }
                for wl in ut.chunks_exact_mut(nw.max(1)) {
                    ocp.project(wl);
                }
                let fnt = residual(ocp, grid, x0, ut, trial, ft);
                if fnt.is_finite() && fnt < (1.0 - 1e-4 * alpha) * fn0 {
                    u.copy_from_slice(ut);
                    std::mem::swap(f, ft);
                    std::mem::swap(sweep, trial);
                    fn0 = fnt;
                    accepted = true;
                    break;
                }
                alpha *= 0.5;
            }
            if !accepted {
                break;
            }
        }
        info.f_norm = fn0;
        info.converged = fn0 <= tol;
        info
    }
}

impl Newton {
    /// [`Newton::solve`] along a continuation in the horizon length: `dtau` grows from
    /// `grid.dtau / pieces` to `grid.dtau`, each solve starting from the previous solution (as
    /// the real-time solver's growing horizon does); a step whose solve fails is retried at
    /// half the increment (down to 1/64 of it). From a cold start on a problem with active
    /// couplings a direct solve can stall in a local minimum of `||F||`; short horizons are
    /// nearly the zero-horizon problem and lead it to the solution.
    pub fn solve_continued<O: Ocp + ?Sized>(
        &mut self,
        ocp: &mut O,
        grid: Grid,
        x0: &[f64],
        u: &mut [f64],
        tol: f64,
        max_steps: usize,
        pieces: usize,
    ) -> NewtonInfo {
        let step = 1.0 / pieces.max(1) as f64;
        let (mut done, mut inc) = (0.0f64, step);
        let (mut total, mut gmres) = (0, 0);
        let mut saved = u.to_vec();
        while done < 1.0 {
            let next = (done + inc).min(1.0);
            let g = Grid {
                dtau: grid.dtau * next,
                ..grid
            };
            let i = self.solve(ocp, g, x0, u, tol, max_steps);
            total += i.iterations;
            gmres += i.gmres_iterations;
            if i.converged || inc < step / 64.0 {
                done = next;
                saved.copy_from_slice(u);
                inc = (2.0 * inc).min(step);
            } else {
                u.copy_from_slice(&saved);
                inc *= 0.5;
            }
        }
        let mut info = self.solve(ocp, grid, x0, u, tol, max_steps);
        info.iterations += total;
        info.gmres_iterations += gmres;
        info
    }
}

/// A start for Newton: every stage `w` from [`Ocp::initial_guess`] with its aux part from
/// [`Ocp::init_aux`] at `(t, x0)`.
pub fn initial_u<O: Ocp + ?Sized>(ocp: &mut O, t: f64, x0: &[f64], stages: usize) -> Vec<f64> {
    let nw = ocp.dims().nw();
    let mut w = vec![0.0; nw];
    ocp.initial_guess(&mut w);
    ocp.init_aux(t, x0, &mut w);
    ocp.project(&mut w);
    w.repeat(stages)
}
