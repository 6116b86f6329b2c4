//! Hand-written test OCPs and an independent dense Newton oracle for the solver tests.
#![allow(dead_code)] // each test binary uses a subset

use denmpc::inequality::{Auxiliary, Method};
use denmpc::{Ocp, OcpDims};
use nalgebra::{DMatrix, DVector};

// ---------------------------------------------------------------------------------------------
// benchmark-physical: the physical-euler model (3.14), thesis §4.4.

/// Quadrotor (3.14): x = (x, y, z, vx, vy, vz, roll, pitch, yaw, p, q, r), u = (thrust,
/// torque x, y, z). L = (x - xdes)^T Q (x - xdes) + (u - udes)^T R (u - udes) as printed (no
/// 1/2), V = 0. Derivatives by hand (checked against central differences in a test).
#[derive(Clone, Debug)]
pub struct Quadrotor {
    pub g: f64,
    pub m: f64,
    pub inertia: [f64; 3],
    pub q: [f64; 12],
    pub r: [f64; 4],
    pub xdes: [f64; 12],
    pub udes: [f64; 4],
}

impl Default for Quadrotor {
    fn default() -> Self {
        Self {
            g: 9.81,
            m: 1.0,
            inertia: [1.0, 1.0, 0.5],
            q: [10., 10., 10., 0., 0., 0., 1., 1., 1., 0., 0., 0.],
            r: [0.1; 4],
            xdes: [0.0; 12],
            udes: [9.81, 0.0, 0.0, 0.0],
        }
    }
}

pub const QUAD_X0: [f64; 12] = [
    1.0,
    -1.0,
    1.0,
    0.0,
    0.0,
    0.0,
    0.0,
    0.0,
    core::f64::consts::FRAC_PI_2,
    0.0,
    0.0,
    0.0,
];

impl Quadrotor {
    pub fn f(&self, x: &[f64], u: &[f64], dx: &mut [f64]) {
        let (phi, th, psi) = (x[6], x[7], x[8]);
        let (p, q, r) = (x[9], x[10], x[11]);
        let [ix, iy, iz] = self.inertia;
        let (sf, cf) = phi.sin_cos();
        let (st, ct) = th.sin_cos();
        let (sp, cp) = psi.sin_cos();
        let tt = st / ct;
        let a = u[0] / self.m;
        dx[0] = x[3];
        dx[1] = x[4];
        dx[2] = x[5];
        dx[3] = a * (cf * cp * st + sf * sp);
        dx[4] = a * (-cp * sf + cf * st * sp);
        dx[5] = -self.g + a * ct * cf;
        dx[6] = p + r * cf * tt + q * sf * tt;
        dx[7] = q * cf - r * sf;
        dx[8] = (r * cf + q * sf) / ct;
        dx[9] = (u[1] + q * r * (iy - iz)) / ix;
        dx[10] = (u[2] + p * r * (iz - ix)) / iy;
        dx[11] = (u[3] + p * q * (ix - iy)) / iz;
    }

    /// (d(lambda^T f)/dx, d(lambda^T f)/du).
    fn lambda_f_grad(&self, x: &[f64], u: &[f64], l: &[f64], gx: &mut [f64], gu: &mut [f64]) {
        let (phi, th, psi) = (x[6], x[7], x[8]);
        let (p, q, r) = (x[9], x[10], x[11]);
        let [ix, iy, iz] = self.inertia;
        let (sf, cf) = phi.sin_cos();
        let (st, ct) = th.sin_cos();
        let (sp, cp) = psi.sin_cos();
        let tt = st / ct;
        let sec = 1.0 / ct;
        let a = u[0] / self.m;
        gx[0] = 0.0;
        gx[1] = 0.0;
        gx[2] = 0.0;
        gx[3] = l[0];
        gx[4] = l[1];
        gx[5] = l[2];
        gx[6] = l[3] * a * (-sf * cp * st + cf * sp)
            + l[4] * a * (-cp * cf - sf * st * sp)
            + l[5] * a * (-ct * sf)
            + l[6] * (-r * sf * tt + q * cf * tt)
            + l[7] * (-q * sf - r * cf)
            + l[8] * (-r * sf + q * cf) * sec;
        gx[7] = l[3] * a * cf * cp * ct + l[4] * a * cf * ct * sp - l[5] * a * st * cf
            + l[6] * (r * cf + q * sf) * sec * sec
            + l[8] * (r * cf + q * sf) * st * sec * sec;
        gx[8] = l[3] * a * (-cf * sp * st + sf * cp) + l[4] * a * (sp * sf + cf * st * cp);
        gx[9] = l[6] + l[10] * r * (iz - ix) / iy + l[11] * q * (ix - iy) / iz;
        gx[10] = l[6] * sf * tt
            + l[7] * cf
            + l[8] * sf * sec
            + l[9] * r * (iy - iz) / ix
            + l[11] * p * (ix - iy) / iz;
        gx[11] = l[6] * cf * tt - l[7] * sf
            + l[8] * cf * sec
            + l[9] * q * (iy - iz) / ix
            + l[10] * p * (iz - ix) / iy;
        gu[0] =
            (l[3] * (cf * cp * st + sf * sp) + l[4] * (-cp * sf + cf * st * sp) + l[5] * ct * cf)
                / self.m;
        gu[1] = l[9] / ix;
        gu[2] = l[10] / iy;
        gu[3] = l[11] / iz;
    }

    /// H = L + lambda^T f (for the finite-difference check of the hand derivatives).
    pub fn hamiltonian(&self, x: &[f64], u: &[f64], l: &[f64]) -> f64 {
        let mut dx = [0.0; 12];
        self.f(x, u, &mut dx);
        let mut h = 0.0;
        for i in 0..12 {
            h += self.q[i] * (x[i] - self.xdes[i]).powi(2) + l[i] * dx[i];
        }
        for i in 0..4 {
            h += self.r[i] * (u[i] - self.udes[i]).powi(2);
        }
        h
    }
}

impl Ocp for Quadrotor {
    fn dims(&self) -> OcpDims {
        OcpDims {
            nx: 12,
            nu: 4,
            neq: 0,
            naux: 0,
        }
    }
    fn dynamics(&mut self, _t: f64, x: &[f64], w: &[f64], dx: &mut [f64]) {
        self.f(x, &w[..4], dx);
    }
    fn final_costate(&mut self, _t: f64, _x: &[f64], lambda: &mut [f64]) {
        lambda.fill(0.0);
    }
    fn stage(
        &mut self,
        _t: f64,
        x: &[f64],
        w: &[f64],
        _aux_target: Option<&[f64]>,
        lambda_next: &[f64],
        dhdx: &mut [f64],
        residual: &mut [f64],
    ) {
        let u = &w[..4];
        self.lambda_f_grad(x, u, lambda_next, dhdx, residual);
        for i in 0..12 {
            dhdx[i] += 2.0 * self.q[i] * (x[i] - self.xdes[i]);
        }
        for i in 0..4 {
            residual[i] += 2.0 * self.r[i] * (u[i] - self.udes[i]);
        }
    }
    fn init_aux(&mut self, _t: f64, _x: &[f64], _w: &mut [f64]) {}
    fn project(&self, _w: &mut [f64]) {}
    fn initial_guess(&self, w: &mut [f64]) {
        w[..4].copy_from_slice(&self.udes);
    }
}

// ---------------------------------------------------------------------------------------------
// Linear-quadratic: double integrator with two inputs tied by an equality constraint.

/// x = (p, v), u = (a1, a2), f = (v, a1 + a2), ceq = a1 - 2 a2 - c0.
/// L = (x - xd)^T Q (x - xd) + u^T R u, V = (x - xd)^T P (x - xd).
#[derive(Clone, Debug)]
pub struct Lq {
    pub q: [f64; 2],
    pub r: [f64; 2],
    pub p: [f64; 2],
    pub xd: [f64; 2],
    pub c0: f64,
}

impl Default for Lq {
    fn default() -> Self {
        Self {
            q: [1.0, 0.5],
            r: [0.1, 0.2],
            p: [2.0, 1.0],
            xd: [1.0, 0.0],
            c0: 0.1,
        }
    }
}

impl Ocp for Lq {
    fn dims(&self) -> OcpDims {
        OcpDims {
            nx: 2,
            nu: 2,
            neq: 1,
            naux: 0,
        }
    }
    fn dynamics(&mut self, _t: f64, x: &[f64], w: &[f64], dx: &mut [f64]) {
        dx[0] = x[1];
        dx[1] = w[0] + w[1];
    }
    fn final_costate(&mut self, _t: f64, x: &[f64], lambda: &mut [f64]) {
        for i in 0..2 {
            lambda[i] = 2.0 * self.p[i] * (x[i] - self.xd[i]);
        }
    }
    fn stage(
        &mut self,
        _t: f64,
        x: &[f64],
        w: &[f64],
        _aux_target: Option<&[f64]>,
        l: &[f64],
        dhdx: &mut [f64],
        res: &mut [f64],
    ) {
        let (a1, a2, mu) = (w[0], w[1], w[2]);
        dhdx[0] = 2.0 * self.q[0] * (x[0] - self.xd[0]);
        dhdx[1] = 2.0 * self.q[1] * (x[1] - self.xd[1]) + l[0];
        res[0] = 2.0 * self.r[0] * a1 + l[1] + mu;
        res[1] = 2.0 * self.r[1] * a2 + l[1] - 2.0 * mu;
        res[2] = a1 - 2.0 * a2 - self.c0;
    }
    fn init_aux(&mut self, _t: f64, _x: &[f64], _w: &mut [f64]) {}
    fn project(&self, _w: &mut [f64]) {}
    fn initial_guess(&self, w: &mut [f64]) {
        w[..3].fill(0.0);
    }
}

// ---------------------------------------------------------------------------------------------
// Nonlinear: damped pendulum, optionally with a bounded input by an auxiliary variable.

/// x = (theta, omega), f = (omega, -a sin theta - b omega + u).
/// L = q0 (theta - thd)^2 + q1 omega^2 + r u^2, V = p0 (theta - thd)^2 + p1 omega^2.
/// With `bound = Some(umax)`: u^2 - umax^2 <= 0 by the auxiliary-variable method, w = [u, nu,
/// lambda_in], F = [dH/du, 2 lambda_in nu - r_aux, u^2 - umax^2 + nu^2] (thesis (4.121)-(4.131)).
/// `poison` makes the dynamics return NaN (failure injection); `nan_in_calls` makes the
/// stage residual NaN on those call numbers.
#[derive(Clone, Debug)]
pub struct Pendulum {
    pub a: f64,
    pub b: f64,
    pub thd: f64,
    pub q: [f64; 2],
    pub r: f64,
    pub p: [f64; 2],
    pub bound: Option<f64>,
    pub r_aux: f64,
    pub nu_min: f64,
    pub poison: bool,
    pub nan_in_calls: core::ops::Range<u64>,
    pub stage_calls: u64,
}

impl Default for Pendulum {
    fn default() -> Self {
        Self {
            a: 2.0,
            b: 0.3,
            thd: 1.0,
            q: [2.0, 0.2],
            r: 0.5,
            p: [1.0, 0.1],
            bound: None,
            r_aux: 1e-3,
            nu_min: 1e-3,
            poison: false,
            nan_in_calls: 0..0,
            stage_calls: 0,
        }
    }
}

impl Ocp for Pendulum {
    fn dims(&self) -> OcpDims {
        OcpDims {
            nx: 2,
            nu: 1,
            neq: 0,
            naux: if self.bound.is_some() { 2 } else { 0 },
        }
    }
    fn dynamics(&mut self, _t: f64, x: &[f64], w: &[f64], dx: &mut [f64]) {
        dx[0] = x[1];
        dx[1] = -self.a * x[0].sin() - self.b * x[1] + w[0];
        if self.poison {
            dx[1] = f64::NAN;
        }
    }
    fn final_costate(&mut self, _t: f64, x: &[f64], lambda: &mut [f64]) {
        lambda[0] = 2.0 * self.p[0] * (x[0] - self.thd);
        lambda[1] = 2.0 * self.p[1] * x[1];
    }
    fn stage(
        &mut self,
        _t: f64,
        x: &[f64],
        w: &[f64],
        aux_target: Option<&[f64]>,
        l: &[f64],
        dhdx: &mut [f64],
        res: &mut [f64],
    ) {
        dhdx[0] = 2.0 * self.q[0] * (x[0] - self.thd) - self.a * x[0].cos() * l[1];
        dhdx[1] = 2.0 * self.q[1] * x[1] + l[0] - self.b * l[1];
        res[0] = 2.0 * self.r * w[0] + l[1];
        if let Some(umax) = self.bound {
            let c = w[0] * w[0] - umax * umax;
            // The row's weight is lambda_in: as stored (F holds the aux rows, written out here
            // by hand), or condensed towards the target by the runtime's method.
            let lin = match aux_target {
                None => {
                    let (nu, lin) = (w[1], w[2]);
                    res[1] = 2.0 * lin * nu - self.r_aux;
                    res[2] = c + nu * nu;
                    lin
                }
                Some(z) => Auxiliary {
                    r: self.r_aux,
                    nu_min: self.nu_min,
                }
                .row_condense(c, &w[1..3], &z[1..3], &mut res[1..3]),
            };
            res[0] += 2.0 * lin * w[0];
        }
        if self.nan_in_calls.contains(&self.stage_calls) {
            res[0] = f64::NAN;
        }
        self.stage_calls += 1;
    }
    fn init_aux(&mut self, _t: f64, _x: &[f64], w: &mut [f64]) {
        if let Some(umax) = self.bound {
            let c = w[0] * w[0] - umax * umax;
            let nu = (-c).max(0.0).sqrt().max(self.nu_min);
            w[1] = nu;
            w[2] = self.r_aux / (2.0 * nu);
        }
    }
    fn project(&self, w: &mut [f64]) {
        // The runtime's projection, consistent with its condensing used in `stage`.
        if self.bound.is_some() {
            Auxiliary {
                r: self.r_aux,
                nu_min: self.nu_min,
            }
            .row_project(&mut w[1..3]);
        }
    }
    fn initial_guess(&self, w: &mut [f64]) {
        w[0] = 0.0;
    }
}

// ---------------------------------------------------------------------------------------------
// Independent oracle: plain-Vec condensing and a dense Newton solve (nalgebra).

/// Explicit Euler step of the model with the whole stage vector `w`.
pub fn euler_step<O: Ocp>(ocp: &mut O, t: f64, x: &[f64], w: &[f64], dt: f64) -> Vec<f64> {
    let mut dx = vec![0.0; x.len()];
    ocp.dynamics(t, x, w, &mut dx);
    x.iter().zip(&dx).map(|(a, b)| a + dt * b).collect()
}

/// F(U, S(U, 0, x0, t), x0, t) written independently of the solver (single shooting).
pub fn condensed_residual<O: Ocp>(
    ocp: &mut O,
    t: f64,
    horizon: f64,
    n: usize,
    x0: &[f64],
    u: &[f64],
) -> Vec<f64> {
    let d = ocp.dims();
    let (nx, nw) = (d.nx, d.nw());
    let dtau = horizon / n as f64;
    let mut xs = vec![x0.to_vec()];
    for l in 0..n {
        let next = euler_step(
            ocp,
            t + l as f64 * dtau,
            &xs[l],
            &u[l * nw..(l + 1) * nw],
            dtau,
        );
        xs.push(next);
    }
    let mut lam = vec![0.0; nx];
    ocp.final_costate(t + horizon, &xs[n], &mut lam);
    let mut f = vec![0.0; n * nw];
    let mut dhdx = vec![0.0; nx];
    for l in (0..n).rev() {
        ocp.stage(
            t + l as f64 * dtau,
            &xs[l],
            &u[l * nw..(l + 1) * nw],
            None,
            &lam,
            &mut dhdx,
            &mut f[l * nw..(l + 1) * nw],
        );
        for i in 0..nx {
            lam[i] += dtau * dhdx[i];
        }
    }
    f
}

/// Newton's method on `F(U, S(U, 0, x0, t), x0, t) = 0` from `u0`, central-difference Jacobian,
/// dense LU. Returns the solution and its residual norm.
pub fn newton_oracle<O: Ocp>(
    ocp: &mut O,
    t: f64,
    horizon: f64,
    n: usize,
    x0: &[f64],
    u0: &[f64],
) -> (Vec<f64>, f64) {
    let mut u = u0.to_vec();
    let dim = u.len();
    let mut f = condensed_residual(ocp, t, horizon, n, x0, &u);
    for _ in 0..30 {
        let fnorm = DVector::from_column_slice(&f).norm();
        if fnorm < 1e-13 {
            break;
        }
        let mut jac = DMatrix::zeros(dim, dim);
        for j in 0..dim {
            let step = 1e-6 * u[j].abs().max(1.0);
            let mut up = u.clone();
            up[j] += step;
            let mut um = u.clone();
            um[j] -= step;
            let fp = condensed_residual(ocp, t, horizon, n, x0, &up);
            let fm = condensed_residual(ocp, t, horizon, n, x0, &um);
            for i in 0..dim {
                jac[(i, j)] = (fp[i] - fm[i]) / (2.0 * step);
            }
        }
        let delta = jac
            .lu()
            .solve(&DVector::from_column_slice(&f))
            .expect("oracle Jacobian singular");
        for j in 0..dim {
            u[j] -= delta[j];
        }
        f = condensed_residual(ocp, t, horizon, n, x0, &u);
    }
    let fnorm = DVector::from_column_slice(&f).norm();
    (u, fnorm)
}

pub fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

pub fn max_abs(a: &[f64]) -> f64 {
    a.iter().fold(0.0, |m, v| m.max(v.abs()))
}
