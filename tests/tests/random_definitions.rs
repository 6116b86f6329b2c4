//! Random DSL definitions, compiled: `build.rs` generates agents, constraints and couplings with
//! random expressions over every function the language offers (`shared/random_definitions.rs`)
//! into `$OUT_DIR/random_definitions.rs`, which `agent!`, `constraint!` and `coupling!` expand
//! here. Every atomic function of each is checked against central differences of the same
//! definition's compiled primal functions (costs, dynamics, residuals), at random points; the
//! fused kernels too, and the slack derivative against its closed form.

use denmpc::component::{ComponentInfo, InequalityMethod};

/// The inputs of every function at one point; side 0 is the agent (or side `i`), side 1 `j`.
struct Args {
    t: f64,
    x: [Vec<f64>; 2],
    u: [Vec<f64>; 2],
    p: Vec<f64>,
    lambda: Vec<f64>,
    mu: Vec<f64>,
    lin: Vec<f64>,
    w: Vec<f64>,
    nu: Vec<f64>,
}

/// The primal functions at a point.
#[derive(Default)]
struct Primal {
    l: f64,
    v: f64,
    f: Vec<f64>,
    ceq: Vec<f64>,
    cin: Vec<f64>,
}

/// The derivative functions at a point, per side.
#[derive(Default)]
struct Derivs {
    /// dL/dx, dL/du (`stage_cost_dx`, `stage_cost_du[i|j]`).
    l_dx: [Vec<f64>; 2],
    l_du: [Vec<f64>; 2],
    /// dV/dx (`final_cost_dx`).
    v_dx: [Vec<f64>; 2],
    /// (df/dx)^T lambda, (df/du)^T lambda (agents).
    f_dx: Vec<f64>,
    f_du: Vec<f64>,
    /// (dceq/d.)^T mu.
    eq_dx: [Vec<f64>; 2],
    eq_du: [Vec<f64>; 2],
    /// (dcin/d.)^T lambda_in.
    in_dx: [Vec<f64>; 2],
    in_du: [Vec<f64>; 2],
    /// `ineq_dnu_t`.
    dnu: Vec<f64>,
    /// Fused `stage_gradient` with weights `w`: dH/dx, dH/du.
    h_dx: [Vec<f64>; 2],
    h_du: [Vec<f64>; 2],
    /// Fused `final_gradient`.
    vg_dx: [Vec<f64>; 2],
    /// Fused `residuals`.
    ceq: Vec<f64>,
    cin: Vec<f64>,
}

/// One compiled random definition.
struct Entry {
    name: &'static str,
    source: &'static str,
    sides: usize,
    agent: bool,
    acts_on_i: bool,
    dims: [(usize, usize); 2],
    neq: usize,
    nin: usize,
    defaults: &'static [f64],
    info: &'static ComponentInfo,
    /// How many atomic and fused functions `derivs` calls.
    functions: usize,
    primal: fn(&Args) -> Primal,
    derivs: fn(&Args) -> Derivs,
}

fn arr<const N: usize>(v: &[f64]) -> &[f64; N] {
    v.try_into().expect("argument of the component's length")
}

macro_rules! agent_entry {
    ($t:ident, $src:expr) => {
        Entry {
            name: stringify!($t),
            source: $src,
            sides: 1,
            agent: true,
            acts_on_i: false,
            dims: [($t::NX, $t::NU), (0, 0)],
            neq: $t::NEQ,
            nin: $t::NIN,
            defaults: &$t::DEFAULT_PARAMS,
            info: &$t::INFO,
            functions: 13,
            primal: |a| {
                let (x, u, p) = (
                    arr::<{ $t::NX }>(&a.x[0]),
                    arr::<{ $t::NU }>(&a.u[0]),
                    arr::<{ $t::NP }>(&a.p),
                );
                let mut f = [0.0; $t::NX];
                let mut ceq = [0.0; $t::NEQ];
                let mut cin = [0.0; $t::NIN];
                $t::dynamics(a.t, x, u, p, &mut f);
                $t::eq(a.t, x, u, p, &mut ceq);
                $t::ineq(a.t, x, u, p, &mut cin);
                Primal {
                    l: $t::stage_cost(a.t, x, u, p),
                    v: $t::final_cost(a.t, x, p),
                    f: f.to_vec(),
                    ceq: ceq.to_vec(),
                    cin: cin.to_vec(),
                }
            },
            derivs: |a| {
                let (t, x, u, p) = (
                    a.t,
                    arr::<{ $t::NX }>(&a.x[0]),
                    arr::<{ $t::NU }>(&a.u[0]),
                    arr::<{ $t::NP }>(&a.p),
                );
                let (lam, mu, lin, w, nu) = (
                    arr::<{ $t::NX }>(&a.lambda),
                    arr::<{ $t::NEQ }>(&a.mu),
                    arr::<{ $t::NIN }>(&a.lin),
                    arr::<{ $t::NIN }>(&a.w),
                    arr::<{ $t::NIN }>(&a.nu),
                );
                let (mut gx, mut gu) = ([0.0; $t::NX], [0.0; $t::NU]);
                let mut d = Derivs::default();
                $t::stage_cost_dx(t, x, u, p, &mut gx);
                $t::stage_cost_du(t, x, u, p, &mut gu);
                (d.l_dx[0], d.l_du[0]) = (gx.to_vec(), gu.to_vec());
                $t::final_cost_dx(t, x, p, &mut gx);
                d.v_dx[0] = gx.to_vec();
                $t::dynamics_dx_t(t, x, u, p, lam, &mut gx);
                $t::dynamics_du_t(t, x, u, p, lam, &mut gu);
                (d.f_dx, d.f_du) = (gx.to_vec(), gu.to_vec());
                $t::eq_dx_t(t, x, u, p, mu, &mut gx);
                $t::eq_du_t(t, x, u, p, mu, &mut gu);
                (d.eq_dx[0], d.eq_du[0]) = (gx.to_vec(), gu.to_vec());
                $t::ineq_dx_t(t, x, u, p, lin, &mut gx);
                $t::ineq_du_t(t, x, u, p, lin, &mut gu);
                (d.in_dx[0], d.in_du[0]) = (gx.to_vec(), gu.to_vec());
                let mut dnu = [0.0; $t::NIN];
                $t::ineq_dnu_t(nu, lin, &mut dnu);
                d.dnu = dnu.to_vec();
                let (mut hx, mut hu) = ([0.0; $t::NX], [0.0; $t::NU]);
                $t::stage_gradient(t, x, u, p, lam, mu, w, &mut hx, &mut hu);
                (d.h_dx[0], d.h_du[0]) = (hx.to_vec(), hu.to_vec());
                let mut vg = [0.0; $t::NX];
                $t::final_gradient(t, x, p, &mut vg);
                d.vg_dx[0] = vg.to_vec();
                let (mut ceq, mut cin) = ([0.0; $t::NEQ], [0.0; $t::NIN]);
                $t::residuals(t, x, u, p, &mut ceq, &mut cin);
                (d.ceq, d.cin) = (ceq.to_vec(), cin.to_vec());
                d
            },
        }
    };
}

macro_rules! constraint_entry {
    ($t:ident, $src:expr) => {
        Entry {
            name: stringify!($t),
            source: $src,
            sides: 1,
            agent: false,
            acts_on_i: false,
            dims: [($t::NX, $t::NU), (0, 0)],
            neq: $t::NEQ,
            nin: $t::NIN,
            defaults: &$t::DEFAULT_PARAMS,
            info: &$t::INFO,
            functions: 11,
            primal: |a| {
                let (x, u, p) = (
                    arr::<{ $t::NX }>(&a.x[0]),
                    arr::<{ $t::NU }>(&a.u[0]),
                    arr::<{ $t::NP }>(&a.p),
                );
                let mut ceq = [0.0; $t::NEQ];
                let mut cin = [0.0; $t::NIN];
                $t::eq(a.t, x, u, p, &mut ceq);
                $t::ineq(a.t, x, u, p, &mut cin);
                Primal {
                    l: $t::stage_cost(a.t, x, u, p),
                    v: $t::final_cost(a.t, x, p),
                    f: Vec::new(),
                    ceq: ceq.to_vec(),
                    cin: cin.to_vec(),
                }
            },
            derivs: |a| {
                let (t, x, u, p) = (
                    a.t,
                    arr::<{ $t::NX }>(&a.x[0]),
                    arr::<{ $t::NU }>(&a.u[0]),
                    arr::<{ $t::NP }>(&a.p),
                );
                let (mu, lin, w, nu) = (
                    arr::<{ $t::NEQ }>(&a.mu),
                    arr::<{ $t::NIN }>(&a.lin),
                    arr::<{ $t::NIN }>(&a.w),
                    arr::<{ $t::NIN }>(&a.nu),
                );
                let (mut gx, mut gu) = ([0.0; $t::NX], [0.0; $t::NU]);
                let mut d = Derivs::default();
                $t::stage_cost_dx(t, x, u, p, &mut gx);
                $t::stage_cost_du(t, x, u, p, &mut gu);
                (d.l_dx[0], d.l_du[0]) = (gx.to_vec(), gu.to_vec());
                $t::final_cost_dx(t, x, p, &mut gx);
                d.v_dx[0] = gx.to_vec();
                $t::eq_dx_t(t, x, u, p, mu, &mut gx);
                $t::eq_du_t(t, x, u, p, mu, &mut gu);
                (d.eq_dx[0], d.eq_du[0]) = (gx.to_vec(), gu.to_vec());
                $t::ineq_dx_t(t, x, u, p, lin, &mut gx);
                $t::ineq_du_t(t, x, u, p, lin, &mut gu);
                (d.in_dx[0], d.in_du[0]) = (gx.to_vec(), gu.to_vec());
                let mut dnu = [0.0; $t::NIN];
                $t::ineq_dnu_t(nu, lin, &mut dnu);
                d.dnu = dnu.to_vec();
                let (mut hx, mut hu) = ([0.0; $t::NX], [0.0; $t::NU]);
                $t::stage_gradient(t, x, u, p, mu, w, &mut hx, &mut hu);
                (d.h_dx[0], d.h_du[0]) = (hx.to_vec(), hu.to_vec());
                let mut vg = [0.0; $t::NX];
                $t::final_gradient(t, x, p, &mut vg);
                d.vg_dx[0] = vg.to_vec();
                let (mut ceq, mut cin) = ([0.0; $t::NEQ], [0.0; $t::NIN]);
                $t::residuals(t, x, u, p, &mut ceq, &mut cin);
                (d.ceq, d.cin) = (ceq.to_vec(), cin.to_vec());
                d
            },
        }
    };
}

macro_rules! coupling_entry {
    ($t:ident, $src:expr, $acts_on_i:expr) => {
        Entry {
            name: stringify!($t),
            source: $src,
            sides: 2,
            agent: false,
            acts_on_i: $acts_on_i,
            dims: [($t::NXI, $t::NUI), ($t::NXJ, $t::NUJ)],
            neq: $t::NEQ,
            nin: $t::NIN,
            defaults: &$t::DEFAULT_PARAMS,
            info: &$t::INFO,
            functions: 18,
            primal: |a| {
                let (xi, ui, xj, uj, p) = (
                    arr::<{ $t::NXI }>(&a.x[0]),
                    arr::<{ $t::NUI }>(&a.u[0]),
                    arr::<{ $t::NXJ }>(&a.x[1]),
                    arr::<{ $t::NUJ }>(&a.u[1]),
                    arr::<{ $t::NP }>(&a.p),
                );
                let mut ceq = [0.0; $t::NEQ];
                let mut cin = [0.0; $t::NIN];
                $t::eq(a.t, xi, ui, xj, uj, p, &mut ceq);
                $t::ineq(a.t, xi, ui, xj, uj, p, &mut cin);
                Primal {
                    l: $t::stage_cost(a.t, xi, ui, xj, uj, p),
                    v: $t::final_cost(a.t, xi, xj, p),
                    f: Vec::new(),
                    ceq: ceq.to_vec(),
                    cin: cin.to_vec(),
                }
            },
            derivs: |a| {
                let (t, xi, ui, xj, uj, p) = (
                    a.t,
                    arr::<{ $t::NXI }>(&a.x[0]),
                    arr::<{ $t::NUI }>(&a.u[0]),
                    arr::<{ $t::NXJ }>(&a.x[1]),
                    arr::<{ $t::NUJ }>(&a.u[1]),
                    arr::<{ $t::NP }>(&a.p),
                );
                let (mu, lin, w, nu) = (
                    arr::<{ $t::NEQ }>(&a.mu),
                    arr::<{ $t::NIN }>(&a.lin),
                    arr::<{ $t::NIN }>(&a.w),
                    arr::<{ $t::NIN }>(&a.nu),
                );
                let (mut gxi, mut gui) = ([0.0; $t::NXI], [0.0; $t::NUI]);
                let (mut gxj, mut guj) = ([0.0; $t::NXJ], [0.0; $t::NUJ]);
                let mut d = Derivs::default();
                $t::stage_cost_dxi(t, xi, ui, xj, uj, p, &mut gxi);
                $t::stage_cost_dui(t, xi, ui, xj, uj, p, &mut gui);
                $t::stage_cost_dxj(t, xi, ui, xj, uj, p, &mut gxj);
                $t::stage_cost_duj(t, xi, ui, xj, uj, p, &mut guj);
                d.l_dx = [gxi.to_vec(), gxj.to_vec()];
                d.l_du = [gui.to_vec(), guj.to_vec()];
                $t::final_cost_dxi(t, xi, xj, p, &mut gxi);
                $t::final_cost_dxj(t, xi, xj, p, &mut gxj);
                d.v_dx = [gxi.to_vec(), gxj.to_vec()];
                $t::eq_dxi_t(t, xi, ui, xj, uj, p, mu, &mut gxi);
                $t::eq_dui_t(t, xi, ui, xj, uj, p, mu, &mut gui);
                $t::eq_dxj_t(t, xi, ui, xj, uj, p, mu, &mut gxj);
                $t::eq_duj_t(t, xi, ui, xj, uj, p, mu, &mut guj);
                d.eq_dx = [gxi.to_vec(), gxj.to_vec()];
                d.eq_du = [gui.to_vec(), guj.to_vec()];
                $t::ineq_dxi_t(t, xi, ui, xj, uj, p, lin, &mut gxi);
                $t::ineq_dui_t(t, xi, ui, xj, uj, p, lin, &mut gui);
                $t::ineq_dxj_t(t, xi, ui, xj, uj, p, lin, &mut gxj);
                $t::ineq_duj_t(t, xi, ui, xj, uj, p, lin, &mut guj);
                d.in_dx = [gxi.to_vec(), gxj.to_vec()];
                d.in_du = [gui.to_vec(), guj.to_vec()];
                let mut dnu = [0.0; $t::NIN];
                $t::ineq_dnu_t(nu, lin, &mut dnu);
                d.dnu = dnu.to_vec();
                let (mut hxi, mut hui) = ([0.0; $t::NXI], [0.0; $t::NUI]);
                let (mut hxj, mut huj) = ([0.0; $t::NXJ], [0.0; $t::NUJ]);
                $t::stage_gradient(
                    t, xi, ui, xj, uj, p, mu, w, &mut hxi, &mut hui, &mut hxj, &mut huj,
                );
                d.h_dx = [hxi.to_vec(), hxj.to_vec()];
                d.h_du = [hui.to_vec(), huj.to_vec()];
                let (mut vi, mut vj) = ([0.0; $t::NXI], [0.0; $t::NXJ]);
                $t::final_gradient(t, xi, xj, p, &mut vi, &mut vj);
                d.vg_dx = [vi.to_vec(), vj.to_vec()];
                let (mut ceq, mut cin) = ([0.0; $t::NEQ], [0.0; $t::NIN]);
                $t::residuals(t, xi, ui, xj, uj, p, &mut ceq, &mut cin);
                (d.ceq, d.cin) = (ceq.to_vec(), cin.to_vec());
                d
            },
        }
    };
}

include!(concat!(env!("OUT_DIR"), "/random_definitions.rs"));

/// xorshift64*: test randomness, uniform in [-1, 1).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let bits = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11;
        bits as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
    fn vec(&mut self, n: usize) -> Vec<f64> {
        (0..n).map(|_| self.next()).collect()
    }
}

const POINTS: usize = 25;
/// Central differences with step 1e-6 agree to about 1e-9 relative for these expressions; the
/// tolerance leaves room for the larger third derivatives of some.
const FD_TOL: f64 = 1e-5;

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The scalar functions differentiated: L, V, lambda^T f, mu^T ceq, lambda_in^T cin and the
/// stage Hamiltonian H = L + lambda^T f + mu^T ceq + w^T cin.
fn scalars(e: &Entry, a: &Args) -> [f64; 6] {
    let p = (e.primal)(a);
    let lf = if e.agent { dot(&a.lambda, &p.f) } else { 0.0 };
    let eq = dot(&a.mu, &p.ceq);
    let h = p.l + lf + eq + dot(&a.w, &p.cin);
    [p.l, p.v, lf, eq, dot(&a.lin, &p.cin), h]
}

struct Report {
    comparisons: usize,
    max_error: f64,
    worst: String,
}

impl Report {
    /// Compares a generated derivative with its oracle; the error is relative above 1.
    fn compare(&mut self, e: &Entry, what: &str, got: f64, want: f64) {
        let err = (got - want).abs() / want.abs().max(got.abs()).max(1.0);
        self.comparisons += 1;
        if err > self.max_error || err.is_nan() {
            self.max_error = if err.is_nan() { f64::INFINITY } else { err };
            self.worst = format!("{}: {what}: generated {got}, oracle {want}", e.name);
        }
        assert!(
            err <= FD_TOL,
            "{}: {what}: generated {got}, central differences {want}\n{}",
            e.name,
            e.source
        );
    }
}

fn check(e: &Entry, rng: &mut Rng, report: &mut Report) {
    for _ in 0..POINTS {
        let dims = e.dims;
        let mut p = e.defaults.to_vec();
        for v in p.iter_mut() {
            *v *= 1.0 + 0.1 * rng.next();
        }
        let a = Args {
            t: rng.next(),
            x: [rng.vec(dims[0].0), rng.vec(dims[1].0)],
            u: [rng.vec(dims[0].1), rng.vec(dims[1].1)],
            p,
            lambda: rng.vec(dims[0].0),
            mu: rng.vec(e.neq),
            lin: rng.vec(e.nin),
            w: rng.vec(e.nin).iter().map(|w| w.abs()).collect(),
            nu: rng.vec(e.nin),
        };
        let d = (e.derivs)(&a);
        for side in 0..e.sides {
            for (is_u, n) in [(false, dims[side].0), (true, dims[side].1)] {
                for k in 0..n {
                    let at = |delta: f64| {
                        let mut b = Args {
                            x: a.x.clone(),
                            u: a.u.clone(),
                            p: a.p.clone(),
                            lambda: a.lambda.clone(),
                            mu: a.mu.clone(),
                            lin: a.lin.clone(),
                            w: a.w.clone(),
                            nu: a.nu.clone(),
                            ..a
                        };
                        let v = if is_u {
                            &mut b.u[side][k]
                        } else {
                            &mut b.x[side][k]
                        };
                        *v += delta;
                        scalars(e, &b)
                    };
                    let base = if is_u { a.u[side][k] } else { a.x[side][k] };
                    let h = 1e-6 * base.abs().max(1.0);
                    let (plus, minus) = (at(h), at(-h));
                    let fd: Vec<f64> = (0..6).map(|m| (plus[m] - minus[m]) / (2.0 * h)).collect();
                    let var = format!(
                        "d/d{}{}[{k}]",
                        if is_u { "u" } else { "x" },
                        if e.sides == 2 { ["i", "j"][side] } else { "" }
                    );
                    // A coupling acting on side i only gives side j no gradient at all.
                    let zero_j = e.acts_on_i && side == 1;
                    let want = |m: usize| if zero_j { 0.0 } else { fd[m] };
                    let pick = |v: &[Vec<f64>; 2]| v[side][k];
                    if is_u {
                        report.compare(e, &format!("stage_cost_du {var}"), pick(&d.l_du), want(0));
                        report.compare(e, &format!("eq_du_t {var}"), pick(&d.eq_du), want(3));
                        report.compare(e, &format!("ineq_du_t {var}"), pick(&d.in_du), want(4));
                        report.compare(
                            e,
                            &format!("stage_gradient dH {var}"),
                            pick(&d.h_du),
                            want(5),
                        );
                        if e.agent {
                            report.compare(e, &format!("dynamics_du_t {var}"), d.f_du[k], fd[2]);
                        }
                    } else {
                        report.compare(e, &format!("stage_cost_dx {var}"), pick(&d.l_dx), want(0));
                        report.compare(e, &format!("final_cost_dx {var}"), pick(&d.v_dx), want(1));
                        report.compare(
                            e,
                            &format!("final_gradient {var}"),
                            pick(&d.vg_dx),
                            want(1),
                        );
                        report.compare(e, &format!("eq_dx_t {var}"), pick(&d.eq_dx), want(3));
                        report.compare(e, &format!("ineq_dx_t {var}"), pick(&d.in_dx), want(4));
                        report.compare(
                            e,
                            &format!("stage_gradient dH {var}"),
                            pick(&d.h_dx),
                            want(5),
                        );
                        if e.agent {
                            report.compare(e, &format!("dynamics_dx_t {var}"), d.f_dx[k], fd[2]);
                        }
                    }
                }
            }
        }
        // The slack derivative of auxiliary-variable rows: 2 nu lambda_in (0 on other rows).
        for b in e.info.inequalities {
            let aux = matches!(b.method, InequalityMethod::Auxiliary { .. });
            for r in b.offset..b.offset + b.len {
                let want = if aux { 2.0 * a.nu[r] * a.lin[r] } else { 0.0 };
                report.compare(e, &format!("ineq_dnu_t[{r}]"), d.dnu[r], want);
            }
        }
        // The fused residuals are the atomic ones.
        let primal = (e.primal)(&a);
        for (r, (g, w)) in d.ceq.iter().zip(&primal.ceq).enumerate() {
            report.compare(e, &format!("residuals ceq[{r}]"), *g, *w);
        }
        for (r, (g, w)) in d.cin.iter().zip(&primal.cin).enumerate() {
            report.compare(e, &format!("residuals cin[{r}]"), *g, *w);
        }
    }
}

#[test]
fn random_definitions_match_central_differences() {
    let entries = definitions();
    let count = |pick: fn(&Entry) -> bool| entries.iter().filter(|e| pick(e)).count();
    let (agents, couplings) = (count(|e| e.agent), count(|e| e.sides == 2));
    assert!(entries.len() >= 50, "{} random definitions", entries.len());
    assert!(agents > 0 && couplings > 0 && entries.len() > agents + couplings);
    for (f, n) in FUNCTION_USES {
        assert!(n > 0, "no random definition calls `{f}`");
    }
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut report = Report {
        comparisons: 0,
        max_error: 0.0,
        worst: String::new(),
    };
    for e in &entries {
        check(e, &mut rng, &mut report);
    }
    let functions: usize = entries.iter().map(|e| e.functions).sum();
    println!(
        "{} random definitions ({agents} agents, {} constraints, {couplings} couplings), \
         {functions} generated functions, {} comparisons at {POINTS} points each: max error \
         {:.2e} ({})",
        entries.len(),
        entries.len() - agents - couplings,
        report.comparisons,
        report.max_error,
        report.worst
    );
}
