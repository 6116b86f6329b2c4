//! Every atomic function of thesis Table 7.1, for every component in `problems/`, against two
//! independent oracles at many random points:
//! - forward-mode dual numbers evaluating the component's *primal* expressions (the graph the
//!   DSL lowers, interpreted by `Graph::eval`, which shares no code with reverse-mode
//!   differentiation or emission);
//! - central finite differences of the *compiled* primal functions (value, dynamics,
//!   residuals), where the scalar differentiated is well defined without the acts-on split.

#[path = "../../codegen/tests/common/dual.rs"]
mod dual;

use denmpc_codegen::{Graph, Id, Number, VectorId};
use denmpc_problems::models::*;
use denmpc_problems::terms::*;
use dual::Dual;

/// xorshift64*: deterministic, dependency-free test randomness.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let bits = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11;
        bits as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
    fn fill<const N: usize>(&mut self) -> [f64; N] {
        std::array::from_fn(|_| self.next())
    }
}

mod support;
use support::model;

/// Values bound to the vectors of a model's graph, by vector name.
struct Point {
    values: Vec<(String, Vec<f64>)>,
}

impl Point {
    fn get(&self, name: &str) -> &[f64] {
        &self
            .values
            .iter()
            .find(|(n, _)| n == name)
            .expect("bound vector")
            .1
    }
}

/// d/dv of `scalar(graph values)` for every entry of vector `wrt`, by dual numbers.
fn dual_gradient(
    g: &Graph,
    point: &Point,
    wrt: &str,
    scalar: &dyn Fn(&[Dual]) -> Dual,
    outputs: &[Id],
) -> Vec<f64> {
    let n = point.get(wrt).len();
    (0..n)
        .map(|k| {
            let bound: Vec<(VectorId, Vec<Dual>)> = point
                .values
                .iter()
                .filter_map(|(name, vals)| {
                    let v = g.find_vector(name)?;
                    let duals = vals
                        .iter()
                        .enumerate()
                        .map(|(i, &re)| Dual {
                            re,
                            eps: if name == wrt && i == k { 1.0 } else { 0.0 },
                        })
                        .collect();
                    Some((v, duals))
                })
                .collect();
            let refs: Vec<(VectorId, &[Dual])> =
                bound.iter().map(|(v, d)| (*v, d.as_slice())).collect();
            scalar(&g.eval(outputs, &refs)).eps
        })
        .collect()
}

#[track_caller]
fn close(what: &str, got: &[f64], want: &[f64], tol: f64) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (k, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(g.is_finite(), "{what}[{k}] is not finite: {g}");
        let scale = 1.0_f64.max(w.abs());
        assert!(
            (g - w).abs() <= tol * scale,
            "{what}[{k}]: generated {g}, oracle {w}"
        );
    }
}

/// Central finite differences of `f` at `x`.
fn fd<const N: usize>(x: &[f64; N], f: impl Fn(&[f64; N]) -> f64) -> [f64; N] {
    std::array::from_fn(|k| {
        let h = 1e-6 * x[k].abs().max(1.0);
        let (mut a, mut b) = (*x, *x);
        a[k] += h;
        b[k] -= h;
        (f(&a) - f(&b)) / (2.0 * h)
    })
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Sum over the blocks' rows of `weights * rows`, optionally only the rows acting on every side.
fn weighted(
    blocks: &[denmpc_dsl::model::Block],
    w: &[Dual],
    rows: &[Dual],
    all_sides: bool,
) -> Dual {
    let mut acc = Dual::constant(0.0);
    for b in blocks {
        if all_sides || !b.i_only {
            for k in 0..b.rows.len() {
                acc = acc.add(&w[b.offset + k].mul(&rows[b.offset + k]));
            }
        }
    }
    acc
}

const POINTS: usize = 40;
const DUAL_TOL: f64 = 1e-9;
const FD_TOL: f64 = 1e-5;

macro_rules! check_single_sided {
    ($t:ty, $name:literal, agent = $agent:tt) => {{
        type C = $t;
        let m = model($name);
        let g = &m.graph;
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15 ^ $name.len() as u64);
        for _ in 0..POINTS {
            let t = rng.next();
            let x: [f64; C::NX] = rng.fill();
            let u: [f64; C::NU] = rng.fill();
            let mut p = C::DEFAULT_PARAMS;
            for v in p.iter_mut() {
                *v *= 1.0 + 0.1 * rng.next();
            }
            let mu: [f64; C::NEQ] = rng.fill();
            let lin: [f64; C::NIN] = rng.fill();
            let nu: [f64; C::NIN] = rng.fill();
            let lam: [f64; C::NX] = rng.fill();
            let point = Point {
                values: vec![
                    ("t".into(), vec![t]),
                    ("x".into(), x.to_vec()),
                    ("u".into(), u.to_vec()),
                    ("p".into(), p.to_vec()),
                ],
            };
            let l_ids = [m.stage_cost.both, m.stage_cost.i_only];
            let l_of = |v: &[Dual]| v[0].add(&v[1]);
            let v_ids = [m.final_cost.both, m.final_cost.i_only];
            let ceq_ids: Vec<Id> = m.equalities.iter().flat_map(|b| b.rows.clone()).collect();
            let cin_ids: Vec<Id> = m.inequalities.iter().flat_map(|b| b.rows.clone()).collect();
            let mu_d: Vec<Dual> = mu.iter().map(|&v| Dual::constant(v)).collect();
            let lin_d: Vec<Dual> = lin.iter().map(|&v| Dual::constant(v)).collect();
            let eq_of = |v: &[Dual]| weighted(&m.equalities, &mu_d, v, true);
            let in_of = |v: &[Dual]| weighted(&m.inequalities, &lin_d, v, true);

            // Costs.
            let mut out_x = [0.0; C::NX];
            let mut out_u = [0.0; C::NU];
            C::stage_cost_dx(t, &x, &u, &p, &mut out_x);
            C::stage_cost_du(t, &x, &u, &p, &mut out_u);
            close("dL/dx", &out_x, &dual_gradient(g, &point, "x", &l_of, &l_ids), DUAL_TOL);
            close("dL/du", &out_u, &dual_gradient(g, &point, "u", &l_of, &l_ids), DUAL_TOL);
            close("dL/dx (fd)", &out_x, &fd(&x, |x| C::stage_cost(t, x, &u, &p)), FD_TOL);
            close("dL/du (fd)", &out_u, &fd(&u, |u| C::stage_cost(t, &x, u, &p)), FD_TOL);
            let mut out_v = [0.0; C::NX];
            C::final_cost_dx(t, &x, &p, &mut out_v);
            close("dV/dx", &out_v, &dual_gradient(g, &point, "x", &l_of, &v_ids), DUAL_TOL);
            close("dV/dx (fd)", &out_v, &fd(&x, |x| C::final_cost(t, x, &p)), FD_TOL);

            // Equalities and inequalities.
            let mut eq_x = [0.0; C::NX];
            let mut eq_u = [0.0; C::NU];
            C::eq_dx_t(t, &x, &u, &p, &mu, &mut eq_x);
            C::eq_du_t(t, &x, &u, &p, &mu, &mut eq_u);
            close("(dceq/dx)^T mu", &eq_x, &dual_gradient(g, &point, "x", &eq_of, &ceq_ids), DUAL_TOL);
            close("(dceq/du)^T mu", &eq_u, &dual_gradient(g, &point, "u", &eq_of, &ceq_ids), DUAL_TOL);
            let ceq_dot = |x: &[f64; C::NX], u: &[f64; C::NU]| {
                let mut c = [0.0; C::NEQ];
                C::eq(t, x, u, &p, &mut c);
                dot(&c, &mu)
            };
            close("(dceq/dx)^T mu (fd)", &eq_x, &fd(&x, |x| ceq_dot(x, &u)), FD_TOL);
            let mut in_x = [0.0; C::NX];
            let mut in_u = [0.0; C::NU];
            C::ineq_dx_t(t, &x, &u, &p, &lin, &mut in_x);
            C::ineq_du_t(t, &x, &u, &p, &lin, &mut in_u);
            close("(dcin/dx)^T l", &in_x, &dual_gradient(g, &point, "x", &in_of, &cin_ids), DUAL_TOL);
            close("(dcin/du)^T l", &in_u, &dual_gradient(g, &point, "u", &in_of, &cin_ids), DUAL_TOL);
            let cin_dot = |x: &[f64; C::NX], u: &[f64; C::NU]| {
                let mut c = [0.0; C::NIN];
                C::ineq(t, x, u, &p, &mut c);
                dot(&c, &lin)
            };
            close("(dcin/du)^T l (fd)", &in_u, &fd(&u, |u| cin_dot(&x, u)), FD_TOL);
            let mut dnu = [0.0; C::NIN];
            C::ineq_dnu_t(&nu, &lin, &mut dnu);
            let want: Vec<f64> = C::INFO
                .inequalities
                .iter()
                .flat_map(|b| {
                    let aux = matches!(b.method, denmpc::component::InequalityMethod::Auxiliary { .. });
                    (b.offset..b.offset + b.len).map(move |k| if aux { 2.0 * nu[k] * lin[k] } else { 0.0 })
                })
                .collect();
            close("(dcin/dnu)^T l", &dnu, &want, DUAL_TOL);

            // Residuals and the fused kernels agree with the atomic functions.
            let mut ceq = [0.0; C::NEQ];
            let mut cin = [0.0; C::NIN];
            C::residuals(t, &x, &u, &p, &mut ceq, &mut cin);
            let mut ceq2 = [0.0; C::NEQ];
            let mut cin2 = [0.0; C::NIN];
            C::eq(t, &x, &u, &p, &mut ceq2);
            C::ineq(t, &x, &u, &p, &mut cin2);
            close("residuals ceq", &ceq, &ceq2, 1e-14);
            close("residuals cin", &cin, &cin2, 1e-14);
            let mut gv = [0.0; C::NX];
            C::final_gradient(t, &x, &p, &mut gv);
            close("final_gradient", &gv, &out_v, 1e-12);
            check_single_sided!(@dynamics $agent, C, m, g, point, t, x, u, p, lam, mu, lin,
                out_x, out_u, eq_x, eq_u, in_x, in_u, rng);
        }
    }};
    (@dynamics true, $c:ty, $m:ident, $g:ident, $point:ident, $t:ident, $x:ident, $u:ident, $p:ident,
     $lam:ident, $mu:ident, $lin:ident, $ox:ident, $ou:ident, $ex:ident, $eu:ident, $ix:ident, $iu:ident, $rng:ident) => {{
        let lam_d: Vec<Dual> = $lam.iter().map(|&v| Dual::constant(v)).collect();
        let lf = |v: &[Dual]| {
            v.iter().zip(&lam_d).fold(Dual::constant(0.0), |acc, (f, l)| acc.add(&f.mul(l)))
        };
        let mut fx = [0.0; <$c>::NX];
        let mut fu = [0.0; <$c>::NU];
        <$c>::dynamics_dx_t($t, &$x, &$u, &$p, &$lam, &mut fx);
        <$c>::dynamics_du_t($t, &$x, &$u, &$p, &$lam, &mut fu);
        close("(df/dx)^T lambda", &fx, &dual_gradient($g, &$point, "x", &lf, &$m.dynamics), DUAL_TOL);
        close("(df/du)^T lambda", &fu, &dual_gradient($g, &$point, "u", &lf, &$m.dynamics), DUAL_TOL);
        let lam_f = |x: &[f64; <$c>::NX], u: &[f64; <$c>::NU]| {
            let mut f = [0.0; <$c>::NX];
            <$c>::dynamics($t, x, u, &$p, &mut f);
            dot(&f, &$lam)
        };
        close("(df/dx)^T lambda (fd)", &fx, &fd(&$x, |x| lam_f(x, &$u)), FD_TOL);
        close("(df/du)^T lambda (fd)", &fu, &fd(&$u, |u| lam_f(&$x, u)), FD_TOL);
        let w: [f64; <$c>::NIN] = $rng.fill();
        let mut hx = [0.0; <$c>::NX];
        let mut hu = [0.0; <$c>::NU];
        <$c>::stage_gradient($t, &$x, &$u, &$p, &$lam, &$mu, &w, &mut hx, &mut hu);
        let mut wx = [0.0; <$c>::NX];
        let mut wu = [0.0; <$c>::NU];
        <$c>::ineq_dx_t($t, &$x, &$u, &$p, &w, &mut wx);
        <$c>::ineq_du_t($t, &$x, &$u, &$p, &w, &mut wu);
        let sum_x: Vec<f64> = (0..<$c>::NX).map(|k| $ox[k] + fx[k] + $ex[k] + wx[k]).collect();
        let sum_u: Vec<f64> = (0..<$c>::NU).map(|k| $ou[k] + fu[k] + $eu[k] + wu[k]).collect();
        close("stage_gradient dH/dx", &hx, &sum_x, 1e-12);
        close("stage_gradient dH/du", &hu, &sum_u, 1e-12);
        let _ = (&$ix, &$iu, &$lin);
    }};
    (@dynamics false, $c:ty, $m:ident, $g:ident, $point:ident, $t:ident, $x:ident, $u:ident, $p:ident,
     $lam:ident, $mu:ident, $lin:ident, $ox:ident, $ou:ident, $ex:ident, $eu:ident, $ix:ident, $iu:ident, $rng:ident) => {{
        let w: [f64; <$c>::NIN] = $rng.fill();
        let mut hx = [0.0; <$c>::NX];
        let mut hu = [0.0; <$c>::NU];
        <$c>::stage_gradient($t, &$x, &$u, &$p, &$mu, &w, &mut hx, &mut hu);
        let mut wx = [0.0; <$c>::NX];
        let mut wu = [0.0; <$c>::NU];
        <$c>::ineq_dx_t($t, &$x, &$u, &$p, &w, &mut wx);
        <$c>::ineq_du_t($t, &$x, &$u, &$p, &w, &mut wu);
        let sum_x: Vec<f64> = (0..<$c>::NX).map(|k| $ox[k] + $ex[k] + wx[k]).collect();
        let sum_u: Vec<f64> = (0..<$c>::NU).map(|k| $ou[k] + $eu[k] + wu[k]).collect();
        close("stage_gradient dH/dx", &hx, &sum_x, 1e-12);
        close("stage_gradient dH/du", &hu, &sum_u, 1e-12);
        let _ = (&$m, &$g, &$point, &$lam, &$ix, &$iu, &$lin);
    }};
}

macro_rules! check_coupling {
    ($t:ty, $name:literal) => {{
        type C = $t;
        let m = model($name);
        let g = &m.graph;
        let mut rng = Rng(0x2545_f491_4f6c_dd1d ^ $name.len() as u64);
        for _ in 0..POINTS {
            let t = rng.next();
            let xi: [f64; C::NXI] = rng.fill();
            let ui: [f64; C::NUI] = rng.fill();
            let xj: [f64; C::NXJ] = rng.fill();
            let uj: [f64; C::NUJ] = rng.fill();
            let mut p = C::DEFAULT_PARAMS;
            for v in p.iter_mut() {
                *v *= 1.0 + 0.1 * rng.next();
            }
            let mu: [f64; C::NEQ] = rng.fill();
            let lin: [f64; C::NIN] = rng.fill();
            let point = Point {
                values: vec![
                    ("t".into(), vec![t]),
                    ("xi".into(), xi.to_vec()),
                    ("ui".into(), ui.to_vec()),
                    ("xj".into(), xj.to_vec()),
                    ("uj".into(), uj.to_vec()),
                    ("p".into(), p.to_vec()),
                ],
            };
            // Side i sees every term; side j only those not marked #[acts_on(i)].
            let l_ids = [m.stage_cost.both, m.stage_cost.i_only];
            let all = |v: &[Dual]| v[0].add(&v[1]);
            let both = |v: &[Dual]| v[0];
            let mut dxi = [0.0; C::NXI];
            let mut dui = [0.0; C::NUI];
            let mut dxj = [0.0; C::NXJ];
            let mut duj = [0.0; C::NUJ];
            C::stage_cost_dxi(t, &xi, &ui, &xj, &uj, &p, &mut dxi);
            C::stage_cost_dui(t, &xi, &ui, &xj, &uj, &p, &mut dui);
            C::stage_cost_dxj(t, &xi, &ui, &xj, &uj, &p, &mut dxj);
            C::stage_cost_duj(t, &xi, &ui, &xj, &uj, &p, &mut duj);
            close(
                "dL/dxi",
                &dxi,
                &dual_gradient(g, &point, "xi", &all, &l_ids),
                DUAL_TOL,
            );
            close(
                "dL/dui",
                &dui,
                &dual_gradient(g, &point, "ui", &all, &l_ids),
                DUAL_TOL,
            );
            close(
                "dL/dxj",
                &dxj,
                &dual_gradient(g, &point, "xj", &both, &l_ids),
                DUAL_TOL,
            );
            close(
                "dL/duj",
                &duj,
                &dual_gradient(g, &point, "uj", &both, &l_ids),
                DUAL_TOL,
            );
            close(
                "dL/dxi (fd)",
                &dxi,
                &fd(&xi, |xi| C::stage_cost(t, xi, &ui, &xj, &uj, &p)),
                FD_TOL,
            );
            let mut vi = [0.0; C::NXI];
            let mut vj = [0.0; C::NXJ];
            C::final_cost_dxi(t, &xi, &xj, &p, &mut vi);
            C::final_cost_dxj(t, &xi, &xj, &p, &mut vj);
            let v_ids = [m.final_cost.both, m.final_cost.i_only];
            close(
                "dV/dxi",
                &vi,
                &dual_gradient(g, &point, "xi", &all, &v_ids),
                DUAL_TOL,
            );
            close(
                "dV/dxj",
                &vj,
                &dual_gradient(g, &point, "xj", &both, &v_ids),
                DUAL_TOL,
            );

            let ceq_ids: Vec<Id> = m.equalities.iter().flat_map(|b| b.rows.clone()).collect();
            let cin_ids: Vec<Id> = m.inequalities.iter().flat_map(|b| b.rows.clone()).collect();
            let mu_d: Vec<Dual> = mu.iter().map(|&v| Dual::constant(v)).collect();
            let lin_d: Vec<Dual> = lin.iter().map(|&v| Dual::constant(v)).collect();
            let mut e = ([0.0; C::NXI], [0.0; C::NUI], [0.0; C::NXJ], [0.0; C::NUJ]);
            C::eq_dxi_t(t, &xi, &ui, &xj, &uj, &p, &mu, &mut e.0);
            C::eq_dui_t(t, &xi, &ui, &xj, &uj, &p, &mu, &mut e.1);
            C::eq_dxj_t(t, &xi, &ui, &xj, &uj, &p, &mu, &mut e.2);
            C::eq_duj_t(t, &xi, &ui, &xj, &uj, &p, &mu, &mut e.3);
            let eq_i = |v: &[Dual]| weighted(&m.equalities, &mu_d, v, true);
            let eq_j = |v: &[Dual]| weighted(&m.equalities, &mu_d, v, false);
            close(
                "(dceq/dxi)^T mu",
                &e.0,
                &dual_gradient(g, &point, "xi", &eq_i, &ceq_ids),
                DUAL_TOL,
            );
            close(
                "(dceq/dui)^T mu",
                &e.1,
                &dual_gradient(g, &point, "ui", &eq_i, &ceq_ids),
                DUAL_TOL,
            );
            close(
                "(dceq/dxj)^T mu",
                &e.2,
                &dual_gradient(g, &point, "xj", &eq_j, &ceq_ids),
                DUAL_TOL,
            );
            close(
                "(dceq/duj)^T mu",
                &e.3,
                &dual_gradient(g, &point, "uj", &eq_j, &ceq_ids),
                DUAL_TOL,
            );
            let mut n = ([0.0; C::NXI], [0.0; C::NUI], [0.0; C::NXJ], [0.0; C::NUJ]);
            C::ineq_dxi_t(t, &xi, &ui, &xj, &uj, &p, &lin, &mut n.0);
            C::ineq_dui_t(t, &xi, &ui, &xj, &uj, &p, &lin, &mut n.1);
            C::ineq_dxj_t(t, &xi, &ui, &xj, &uj, &p, &lin, &mut n.2);
            C::ineq_duj_t(t, &xi, &ui, &xj, &uj, &p, &lin, &mut n.3);
            let in_i = |v: &[Dual]| weighted(&m.inequalities, &lin_d, v, true);
            let in_j = |v: &[Dual]| weighted(&m.inequalities, &lin_d, v, false);
            close(
                "(dcin/dxi)^T l",
                &n.0,
                &dual_gradient(g, &point, "xi", &in_i, &cin_ids),
                DUAL_TOL,
            );
            close(
                "(dcin/dui)^T l",
                &n.1,
                &dual_gradient(g, &point, "ui", &in_i, &cin_ids),
                DUAL_TOL,
            );
            close(
                "(dcin/dxj)^T l",
                &n.2,
                &dual_gradient(g, &point, "xj", &in_j, &cin_ids),
                DUAL_TOL,
            );
            close(
                "(dcin/duj)^T l",
                &n.3,
                &dual_gradient(g, &point, "uj", &in_j, &cin_ids),
                DUAL_TOL,
            );

            // The fused kernel is the sum of the atomic products (with weight = lambda_in).
            let mut h = ([0.0; C::NXI], [0.0; C::NUI], [0.0; C::NXJ], [0.0; C::NUJ]);
            C::stage_gradient(
                t, &xi, &ui, &xj, &uj, &p, &mu, &lin, &mut h.0, &mut h.1, &mut h.2, &mut h.3,
            );
            let s = |a: &[f64], b: &[f64], c: &[f64]| -> Vec<f64> {
                a.iter()
                    .zip(b)
                    .zip(c)
                    .map(|((a, b), c)| a + b + c)
                    .collect()
            };
            close("kernel dH/dxi", &h.0, &s(&dxi, &e.0, &n.0), 1e-12);
            close("kernel dH/dui", &h.1, &s(&dui, &e.1, &n.1), 1e-12);
            close("kernel dH/dxj", &h.2, &s(&dxj, &e.2, &n.2), 1e-12);
            close("kernel dH/duj", &h.3, &s(&duj, &e.3, &n.3), 1e-12);
        }
    }};
}

#[test]
fn agents() {
    check_single_sided!(PhysicalEuler, "PhysicalEuler", agent = true);
    check_single_sided!(PhysicalQuat, "PhysicalQuat", agent = true);
    check_single_sided!(Hmy, "Hmy", agent = true);
    check_single_sided!(Rhmy, "Rhmy", agent = true);
    check_single_sided!(Rhmdv, "Rhmdv", agent = true);
    check_single_sided!(Hmdv, "Hmdv", agent = true);
}

#[test]
fn constraints() {
    check_single_sided!(InputLimitsBarrier, "InputLimitsBarrier", agent = false);
    check_single_sided!(InputLimitsAuxiliary, "InputLimitsAuxiliary", agent = false);
    check_single_sided!(InputLimitsSigmoid, "InputLimitsSigmoid", agent = false);
    check_single_sided!(ObstacleAvoidance, "ObstacleAvoidance", agent = false);
    check_single_sided!(MinDistance, "MinDistance", agent = false);
    check_single_sided!(MaxDistance, "MaxDistance", agent = false);
    check_single_sided!(SensorCone, "SensorCone", agent = false);
    check_single_sided!(EndEffectorTracking, "EndEffectorTracking", agent = false);
    check_single_sided!(HeadingToObject, "HeadingToObject", agent = false);
}

#[test]
fn couplings() {
    check_coupling!(FormationDistance, "FormationDistance");
    check_coupling!(CollisionAvoidancePair, "CollisionAvoidancePair");
    check_coupling!(CameraFacing, "CameraFacing");
    check_coupling!(SensorConePair, "SensorConePair");
    check_coupling!(MinDistancePair, "MinDistancePair");
    check_coupling!(MaxDistancePair, "MaxDistancePair");
}
