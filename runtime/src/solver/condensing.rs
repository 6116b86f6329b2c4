//! The discretised optimality conditions (thesis §4.3) as sweeps over the horizon grid.
//!
//! Storage. `U` is `N` stage vectors `w_l` of length `nw`, stage after stage. `X` (and the
//! continuity residual `G`, and `Z`) store the thesis's `(x_1, lambda_1, .., x_N, lambda_N)`
//! permuted into two halves `[x_1 .. x_N | lambda_1 .. lambda_N]`, each `N nx` long, so that the
//! predicted states and costates are contiguous slices. Norms and the elementwise updates of
//! the continuation are invariant under this permutation.
//!
//! Invariant: every slice handed to these functions has the length given in its doc line
//! (the [`crate::solver::Solver`] allocates them so at construction); all index ranges below
//! stay inside those lengths, so no slicing can panic.

use crate::ocp::{Ocp, OcpDims};

/// Sizes of one horizon discretisation.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Layout {
    /// State dimension.
    pub nx: usize,
    /// Stage vector length.
    pub nw: usize,
    /// Entries of a stage vector that GMRES iterates: controls and equality multipliers (the
    /// leading `nr` of `w`; the aux variables behind them are condensed).
    pub nr: usize,
    /// Number of stages `N >= 1`.
    pub n: usize,
}

impl Layout {
    pub fn new(dims: OcpDims, stages: usize) -> Self {
        Self {
            nx: dims.nx,
            nw: dims.nw(),
            nr: dims.nu + dims.neq,
            n: stages,
        }
    }
    /// Length of `U` and `F`.
    pub fn nu_total(&self) -> usize {
        self.n * self.nw
    }
    /// The GMRES dimension: the length of the reduced `U` and `F` (`N nr`).
    pub fn nr_total(&self) -> usize {
        self.n * self.nr
    }
    /// Length of `X`, `G` and `Z`.
    pub fn nx_total(&self) -> usize {
        2 * self.n * self.nx
    }
}

/// A time grid `tau_l = t + l dtau`, `l = 0..=N`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Grid {
    /// Time of node 0 (the measurement).
    pub t: f64,
    /// Stage length `T(t) / N`.
    pub dtau: f64,
}

impl Grid {
    pub(crate) fn tau(&self, l: usize) -> f64 {
        // A stage index fits an i64, and the signed conversion is one instruction where the
        // unsigned one takes seven (x86-64 before AVX-512); both are exact, the same value.
        #[allow(clippy::cast_possible_wrap)]
        let l = l as i64;
        self.t + l as f64 * self.dtau
    }
}

/// The per-stage evaluations of a sweep ([`condense`], [`residuals`]): stage `l`'s dynamics,
/// its stage kernel (called after the dynamics of the same stage, at the same point) and the
/// terminal costate. [`PerStage`] calls the [`Ocp`] methods; an implementation may check
/// once per sweep what the [`Ocp`] methods check per call ([`Ocp::sweep`]).
pub(crate) trait StageFns {
    fn dynamics(&mut self, l: usize, t: f64, x: &[f64], w: &[f64], dx: &mut [f64]);
    #[allow(clippy::too_many_arguments)]
    fn stage(
        &mut self,
        l: usize,
        t: f64,
        x: &[f64],
        w: &[f64],
        aux_target: Option<&[f64]>,
        lambda_next: &[f64],
        dhdx: &mut [f64],
        residual: &mut [f64],
    );
    fn final_costate(&mut self, t: f64, x: &[f64], lambda: &mut [f64]);
}

/// Stage `l`'s part of a sweep cache of `per_stage` values per stage (`None`: no cache, or a
/// buffer too short for stage `l`).
#[inline(always)]
pub(crate) fn stage_cache(buffer: &[f64], per_stage: usize, l: usize) -> Option<&[f64]> {
    let k = per_stage;
    (k > 0).then(|| buffer.get(l * k..(l + 1) * k)).flatten()
}

/// Values per stage a sweep caches: `ocp`'s [`Ocp::stage_cache_len`] where `buffer_len`
/// holds `n` stages of them, else 0 (a buffer too short, or none reserved: the uncached
/// kernels run).
#[inline(always)]
pub(crate) fn per_stage_cache<O: Ocp + ?Sized>(ocp: &O, n: usize, buffer_len: usize) -> usize {
    let per_stage = ocp.stage_cache_len();
    if buffer_len >= n * per_stage {
        per_stage
    } else {
        0
    }
}

/// [`stage_cache`], to be filled.
#[inline(always)]
pub(crate) fn stage_cache_mut(
    buffer: &mut [f64],
    per_stage: usize,
    l: usize,
) -> Option<&mut [f64]> {
    let k = per_stage;
    (k > 0)
        .then(|| buffer.get_mut(l * k..(l + 1) * k))
        .flatten()
}

/// The sweeps through the per-stage [`Ocp`] methods, with the values the dynamics of one
/// stage leave for its stage kernel ([`Ocp::dynamics_caching`], [`Ocp::stage_cached`]): `N`
/// stages of [`Ocp::stage_cache_len`] each, filled and read within one sweep, so a stage
/// kernel always reads what the dynamics at its own point stored.
pub(crate) struct PerStage<'a, O: ?Sized> {
    ocp: &'a mut O,
    buffer: &'a mut [f64],
    per_stage: usize,
}

impl<'a, O: Ocp + ?Sized> PerStage<'a, O> {
    /// `buffer` (the solver's, sized at layout time) for `n` stages of `ocp`; too short (a
    /// solver made for another problem, or none reserved) or empty, the sweeps call the
    /// uncached kernels.
    pub(crate) fn new(ocp: &'a mut O, n: usize, buffer: &'a mut [f64]) -> Self {
        let per_stage = per_stage_cache(&*ocp, n, buffer.len());
        Self {
            ocp,
            buffer,
            per_stage,
        }
    }
}

impl<O: Ocp + ?Sized> StageFns for PerStage<'_, O> {
    /// `dx = f` at stage `l`, storing its values (inlined, as the plain call it replaces).
    #[inline(always)]
    fn dynamics(&mut self, l: usize, t: f64, x: &[f64], w: &[f64], dx: &mut [f64]) {
        match stage_cache_mut(self.buffer, self.per_stage, l) {
            Some(c) => self.ocp.dynamics_caching(t, x, w, dx, c),
            None => self.ocp.dynamics(t, x, w, dx),
        }
    }

    /// The stage kernel at stage `l`, reading the values its dynamics stored.
    #[inline(always)]
    fn stage(
        &mut self,
        l: usize,
        t: f64,
        x: &[f64],
        w: &[f64],
        aux_target: Option<&[f64]>,
        lambda_next: &[f64],
        dhdx: &mut [f64],
        residual: &mut [f64],
    ) {
        match stage_cache(self.buffer, self.per_stage, l) {
            Some(c) => self
                .ocp
                .stage_cached(t, x, w, aux_target, lambda_next, dhdx, residual, c),
            None => self
                .ocp
                .stage(t, x, w, aux_target, lambda_next, dhdx, residual),
        }
    }

    #[inline(always)]
    fn final_costate(&mut self, t: f64, x: &[f64], lambda: &mut [f64]) {
        self.ocp.final_costate(t, x, lambda);
    }
}

/// One of the solver's sweeps over the horizon (opaque outside the crate), handed to
/// [`Ocp::sweep`]: [`Sweep::run_per_stage`] evaluates it through the per-stage [`Ocp`] methods.
pub struct Sweep<'a> {
    kind: SweepKind<'a>,
    /// The per-stage cache buffer ([`Ocp::stage_cache_len`] values per stage).
    cache: &'a mut [f64],
}

enum SweepKind<'a> {
    Condense {
        d: Layout,
        grid: Grid,
        u: &'a [f64],
        z: Option<&'a [f64]>,
        z_aux: Option<&'a [f64]>,
        x0: &'a [f64],
        x: &'a mut [f64],
        f: &'a mut [f64],
        scratch: &'a mut [f64],
    },
    Residuals {
        d: Layout,
        grid: Grid,
        u: &'a [f64],
        x: &'a [f64],
        x0: &'a [f64],
        f: &'a mut [f64],
        g: &'a mut [f64],
        scratch: &'a mut [f64],
    },
}

impl<'a> Sweep<'a> {
    /// Runs the sweep through `ocp`'s per-stage methods (the default of [`Ocp::sweep`]).
    #[inline(always)]
    pub fn run_per_stage<O: Ocp + ?Sized>(self, ocp: &mut O) {
        let n = self.layout().n;
        self.run(|cache| PerStage::new(ocp, n, cache));
    }

    /// Its discretisation.
    pub(crate) fn layout(&self) -> Layout {
        match self.kind {
            SweepKind::Condense { d, .. } | SweepKind::Residuals { d, .. } => d,
        }
    }

    /// Length of the cache buffer.
    pub(crate) fn cache_len(&self) -> usize {
        self.cache.len()
    }

    /// Whether the discretisation has `nx` states and stage vectors of `nw` and every buffer
    /// has the length [`condense_with`] or [`residuals_with`] lists: each stage's slices then
    /// have the lengths the [`Ocp`] methods check per call.
    pub(crate) fn fits(&self, nx: usize, nw: usize) -> bool {
        let d = self.layout();
        let (nu, nxx) = (d.nu_total(), d.nx_total());
        d.nx == nx
            && d.nw == nw
            && d.n >= 1
            && match &self.kind {
                SweepKind::Condense {
                    u,
                    z,
                    z_aux,
                    x0,
                    x,
                    f,
                    scratch,
                    ..
                } => {
                    u.len() == nu
                        && f.len() == nu
                        && z_aux.is_none_or(|z| z.len() == nu)
                        && z.is_none_or(|z| z.len() == nxx)
                        && x.len() == nxx
                        && x0.len() == nx
                        && scratch.len() == nx
                }
                SweepKind::Residuals {
                    u,
                    x,
                    x0,
                    f,
                    g,
                    scratch,
                    ..
                } => {
                    u.len() == nu
                        && f.len() == nu
                        && x.len() == nxx
                        && g.len() == nxx
                        && x0.len() == nx
                        && scratch.len() == nx
                }
            }
    }

    /// Runs the sweep with the stage functions `make` builds around the cache buffer.
    #[inline(always)]
    pub(crate) fn run<S: StageFns>(self, make: impl FnOnce(&'a mut [f64]) -> S) {
        let mut fns = make(self.cache);
        match self.kind {
            SweepKind::Condense {
                d,
                grid,
                u,
                z,
                z_aux,
                x0,
                x,
                f,
                scratch,
            } => condense_with(&mut fns, d, grid, u, z, z_aux, x0, x, f, scratch),
            SweepKind::Residuals {
                d,
                grid,
                u,
                x,
                x0,
                f,
                g,
                scratch,
            } => residuals_with(&mut fns, d, grid, u, x, x0, f, g, scratch),
        }
    }
}

/// [`condense_with`] through [`Ocp::sweep`].
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn condense<O: Ocp + ?Sized>(
    ocp: &mut O,
    d: Layout,
    grid: Grid,
    u: &[f64],
    z: Option<&[f64]>,
    z_aux: Option<&[f64]>,
    x0: &[f64],
    x: &mut [f64],
    f: &mut [f64],
    scratch: &mut [f64],
    cache: &mut [f64],
) {
    ocp.sweep(Sweep {
        kind: SweepKind::Condense {
            d,
            grid,
            u,
            z,
            z_aux,
            x0,
            x,
            f,
            scratch,
        },
        cache,
    });
}

/// [`residuals_with`] through [`Ocp::sweep`].
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn residuals<O: Ocp + ?Sized>(
    ocp: &mut O,
    d: Layout,
    grid: Grid,
    u: &[f64],
    x: &[f64],
    x0: &[f64],
    f: &mut [f64],
    g: &mut [f64],
    scratch: &mut [f64],
    cache: &mut [f64],
) {
    ocp.sweep(Sweep {
        kind: SweepKind::Residuals {
            d,
            grid,
            u,
            x,
            x0,
            f,
            g,
            scratch,
        },
        cache,
    });
}

/// Condensing map `X = S(U, Z, x_0, t)` and, as its by-product, `F(U, X, x_0, t)`.
///
/// Forward sweep `x_{l+1} = x_l + dtau f(x_l, u_l) + Z_x,l+1`; backward sweep
/// `lambda_N = dV/dx(x_N) + Z_lambda,N`, `lambda_l = lambda_{l+1} + dtau dH/dx(x_l, w_l,
/// lambda_{l+1}) + Z_lambda,l`. The same `Ocp::stage` call gives `dH/dx` and `F_l`, so one
/// sweep costs `N` dynamics, `N` stage and one terminal evaluation. `z = None` means `Z = 0`.
///
/// With `z_aux` (the aux rows' target residuals, `U`-shaped) the aux variables are condensed
/// too: stage `l` evaluates at the aux values that give its aux rows the residual `z_aux,l`
/// from the reference values in `u` ([`Ocp::stage`]), and the aux part of `F_l` receives
/// those values. `z_aux = None`: the aux variables are those of `u`, `F_l` their rows.
///
/// Lengths: `u`, `f`, `z_aux`: `N nw`; `z`, `x`: `2 N nx`; `x0`, `scratch`: `nx`.
#[allow(clippy::too_many_arguments)]
fn condense_with<S: StageFns>(
    fns: &mut S,
    d: Layout,
    grid: Grid,
    u: &[f64],
    z: Option<&[f64]>,
    z_aux: Option<&[f64]>,
    x0: &[f64],
    x: &mut [f64],
    f: &mut [f64],
    scratch: &mut [f64],
) {
    let (nx, nw, n) = (d.nx, d.nw, d.n);
    let half = n * nx;
    let dtau = grid.dtau;
    let (xs, lams) = x.split_at_mut(half);
    let (zx, zl) = match z {
        Some(z) => {
            let (a, b) = z.split_at(half);
            (Some(a), Some(b))
        }
        None => (None, None),
    };

    // Forward: states x_1..x_N, each step in one pass (`x_{l+1} = (x_l + dtau f) + Z_x`,
    // the same operations in the same order as two passes, so bit-identical).
    {
        let mut prev: &[f64] = x0;
        let mut next_iter = xs.chunks_exact_mut(nx);
        let mut zx_iter = zx.map(|z| z.chunks_exact(nx));
        for (l, w) in u.chunks_exact(nw).enumerate() {
            let Some(next) = next_iter.next() else {
                break;
            };
            fns.dynamics(l, grid.tau(l), prev, w, next);
            match zx_iter.as_mut().and_then(Iterator::next) {
                Some(zl) => {
                    for ((ni, p), zi) in next.iter_mut().zip(prev).zip(zl) {
                        *ni = p + dtau * *ni + zi;
                    }
                }
                None => {
                    for (ni, p) in next.iter_mut().zip(prev) {
                        *ni = p + dtau * *ni;
                    }
                }
            }
            prev = next;
        }
    }

    // Backward: lambda_N, then lambda_l from stage l for l = N-1..1 (stage 0 gives F_0 only).
    // Chunks are walked from the end: `lam_iter` yields lambda_N, lambda_{N-1}, .., lambda_1,
    // `x_iter` x_{N-1}, .., x_1 (x_0 is the measurement).
    let mut lam_iter = lams.chunks_exact_mut(nx).rev();
    let mut zl_iter = zl.map(|z| z.chunks_exact(nx).rev());
    let Some(lam_n) = lam_iter.next() else {
        return;
    };
    fns.final_costate(grid.tau(n), &xs[(n - 1) * nx..], lam_n);
    if let Some(zn) = zl_iter.as_mut().and_then(Iterator::next) {
        for (li, zi) in lam_n.iter_mut().zip(zn) {
            *li += zi;
        }
    }
    let mut lam_next: &[f64] = lam_n;
    let mut x_iter = xs[..(n - 1) * nx].chunks_exact(nx).rev();
    let mut za_iter = z_aux.map(|z| z.chunks_exact(nw).rev());
    let stages = u
        .chunks_exact(nw)
        .zip(f.chunks_exact_mut(nw))
        .enumerate()
        .rev();
    for (l, (w, fl)) in stages {
        let xl = if l == 0 {
            x0
        } else {
            x_iter.next().unwrap_or(x0)
        };
        let zal = za_iter.as_mut().and_then(Iterator::next);
        fns.stage(l, grid.tau(l), xl, w, zal, lam_next, scratch, fl);
        if l >= 1 {
            let Some(lam) = lam_iter.next() else {
                break;
            };
            // `(lambda_{l+1} + dtau dH/dx) + Z_lambda` in one pass (bit-identical to two).
            match zl_iter.as_mut().and_then(Iterator::next) {
                Some(zll) => {
                    for (((li, next_i), s), zi) in
                        lam.iter_mut().zip(lam_next).zip(&*scratch).zip(zll)
                    {
                        *li = next_i + dtau * s + zi;
                    }
                }
                None => {
                    for ((li, next_i), s) in lam.iter_mut().zip(lam_next).zip(&*scratch) {
                        *li = next_i + dtau * s;
                    }
                }
            }
            lam_next = lam;
        }
    }
}

/// The residuals at a given `X`: `F(U, X, x_0, t)` (stage residuals) and `G(U, X, x_0, t)`
/// (continuity, (4.79)): `x_{l+1} - x_l - dtau f(x_l, u_l)`, `lambda_l - lambda_{l+1} - dtau
/// dH/dx(x_l, w_l, lambda_{l+1})`, `lambda_N - dV/dx(x_N)`. Same cost as one [`condense`].
///
/// Lengths: `u`, `f`: `N nw`; `x`, `g`: `2 N nx`; `x0`, `scratch`: `nx`.
#[allow(clippy::too_many_arguments)]
fn residuals_with<S: StageFns>(
    fns: &mut S,
    d: Layout,
    grid: Grid,
    u: &[f64],
    x: &[f64],
    x0: &[f64],
    f: &mut [f64],
    g: &mut [f64],
    scratch: &mut [f64],
) {
    let (nx, nw, n) = (d.nx, d.nw, d.n);
    let half = n * nx;
    let (xs, lams) = x.split_at(half);
    let (gx, gl) = g.split_at_mut(half);
    for (l, (w, fl)) in u.chunks_exact(nw).zip(f.chunks_exact_mut(nw)).enumerate() {
        let tau = grid.tau(l);
        let prev: &[f64] = if l == 0 {
            x0
        } else {
            &xs[(l - 1) * nx..l * nx]
        };
        let next = &xs[l * nx..(l + 1) * nx];
        let gxl = &mut gx[l * nx..(l + 1) * nx];
        fns.dynamics(l, tau, prev, w, gxl);
        for ((g, n), p) in gxl.iter_mut().zip(next).zip(prev) {
            *g = n - p - grid.dtau * *g;
        }
        let lam_next = &lams[l * nx..(l + 1) * nx];
        fns.stage(l, tau, prev, w, None, lam_next, scratch, fl);
        if l >= 1 {
            let lam = &lams[(l - 1) * nx..l * nx];
            let gll = &mut gl[(l - 1) * nx..l * nx];
            for (((g, li), next_i), s) in gll.iter_mut().zip(lam).zip(lam_next).zip(&*scratch) {
                *g = li - next_i - grid.dtau * s;
            }
        }
    }
    fns.final_costate(grid.tau(n), &xs[(n - 1) * nx..], scratch);
    let lam_n = &lams[(n - 1) * nx..];
    let gln = &mut gl[(n - 1) * nx..];
    for ((g, li), s) in gln.iter_mut().zip(lam_n).zip(&*scratch) {
        *g = li - s;
    }
}

/// The exact directional derivative of [`condense`]'s `F` along `v` (stage-vector shaped),
/// at the point a condensing left in `x` (its `X = S(U, Z, x_0, t)`; `Z`, `x_0` and `t` do not
/// move with `U`, so `dx_0 = 0` and the targets drop out), through the OCP's `*_jvp` methods:
///
/// ```text
/// dx_{l+1} = dx_l + dtau f'(x_l, w_l)[dx_l, v_l]                      (dx_0 = 0)
/// dlambda_N = (dV/dx)'(x_N)[dx_N]
/// dlambda_l = dlambda_{l+1} + dtau (dH/dx)'(x_l, w_l, lambda_{l+1})[dx_l, v_l, dlambda_{l+1}]
/// dF_l = F_l'(x_l, w_l, lambda_{l+1})[dx_l, v_l, dlambda_{l+1}]
/// ```
///
/// With `z_aux` (the condensing's aux targets) the aux variables are condensed as there, and
/// their dependence on `x` and `u` is differentiated ([`Ocp::stage_jvp`]); the aux entries of
/// `v` are not read and those of `df` are 0. `cache`: the buffer the condensing at this
/// point filled (empty: none), read by the tangent kernels stage by stage. Lengths: `u`, `v`,
/// `df`, `z_aux`: `N nw`; `x`, `xt` (the tangent of `X`, written): `2 N nx`; `x0`, `scratch`,
/// `zeros` (all zero): `nx`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn tangent<O: Ocp + ?Sized>(
    ocp: &mut O,
    d: Layout,
    grid: Grid,
    u: &[f64],
    z_aux: Option<&[f64]>,
    x0: &[f64],
    x: &[f64],
    v: &[f64],
    xt: &mut [f64],
    df: &mut [f64],
    scratch: &mut [f64],
    zeros: &[f64],
    cache: &[f64],
) {
    let (nx, nw, n) = (d.nx, d.nw, d.n);
    let half = n * nx;
    let (xs, lams) = x.split_at(half);
    let (dxs, dlams) = xt.split_at_mut(half);
    // As the condensing's sweeps size it (the OCP checks it is usable).
    let per_stage = per_stage_cache(&*ocp, n, cache.len());
    let node = |l: usize| l * nx..(l + 1) * nx;
    for l in 0..n {
        let (w, vl) = (&u[l * nw..(l + 1) * nw], &v[l * nw..(l + 1) * nw]);
        let (done, rest) = dxs.split_at_mut(l * nx);
        let next = &mut rest[..nx];
        let (xl, dxl): (&[f64], &[f64]) = if l == 0 {
            (x0, zeros)
        } else {
            (&xs[node(l - 1)], &done[(l - 1) * nx..])
        };
        let c = stage_cache(cache, per_stage, l);
        ocp.dynamics_jvp(grid.tau(l), xl, w, dxl, vl, next, c);
        for (ni, p) in next.iter_mut().zip(dxl) {
            *ni = p + grid.dtau * *ni;
        }
    }
    ocp.final_costate_jvp(
        grid.tau(n),
        &xs[(n - 1) * nx..],
        &dxs[(n - 1) * nx..],
        &mut dlams[(n - 1) * nx..],
    );
    for l in (0..n).rev() {
        let (w, vl) = (&u[l * nw..(l + 1) * nw], &v[l * nw..(l + 1) * nw]);
        let (xl, dxl): (&[f64], &[f64]) = if l == 0 {
            (x0, zeros)
        } else {
            (&xs[node(l - 1)], &dxs[(l - 1) * nx..l * nx])
        };
        let (before, after) = dlams.split_at_mut(l * nx);
        let dlam_next = &after[..nx];
        let stage = l * nw..(l + 1) * nw;
        ocp.stage_jvp(
            grid.tau(l),
            xl,
            w,
            z_aux.map(|z| &z[stage.clone()]),
            &lams[node(l)],
            dxl,
            vl,
            dlam_next,
            scratch,
            &mut df[stage],
            stage_cache(cache, per_stage, l),
        );
        if l >= 1 {
            let dlam = &mut before[(l - 1) * nx..];
            for ((li, next_i), s) in dlam.iter_mut().zip(dlam_next).zip(&*scratch) {
                *li = next_i + grid.dtau * s;
            }
        }
    }
}

/// [`condense`] on the state entries `states` only (ascending indices into one node's `nx`):
/// their states and costates are recomputed, every other entry of `x` is read as it is (the
/// held predictions of the other agents). Exact on the `states` entries when no other state
/// depends on them, as for the agent-local dynamics of a composition; with a focus on them
/// ([`Ocp::set_focus`]) only what they and the focus rows depend on is evaluated.
///
/// Lengths as [`condense`], `states` entries below `nx`; `dx` (scratch): `nx`. Uncached
/// kernels: under a focus only some agents' dynamics run ([`Ocp::set_focus`]).
#[allow(clippy::too_many_arguments)]
pub(crate) fn condense_states<O: Ocp + ?Sized>(
    ocp: &mut O,
    d: Layout,
    grid: Grid,
    u: &[f64],
    z: Option<&[f64]>,
    z_aux: Option<&[f64]>,
    x0: &[f64],
    states: &[usize],
    x: &mut [f64],
    f: &mut [f64],
    scratch: &mut [f64],
    dx: &mut [f64],
) {
    let (nx, nw, n) = (d.nx, d.nw, d.n);
    let half = n * nx;
    let (xs, lams) = x.split_at_mut(half);
    let (zx, zl) = match z {
        Some(z) => {
            let (a, b) = z.split_at(half);
            (Some(a), Some(b))
        }
        None => (None, None),
    };
    for (l, w) in u.chunks_exact(nw).enumerate() {
        let (done, rest) = xs.split_at_mut(l * nx);
        let prev: &[f64] = if l == 0 { x0 } else { &done[(l - 1) * nx..] };
        let next = &mut rest[..nx];
        ocp.dynamics(grid.tau(l), prev, w, dx);
        for &k in states {
            next[k] = prev[k] + grid.dtau * dx[k] + zx.map_or(0.0, |z| z[l * nx + k]);
        }
    }
    {
        ocp.final_costate(grid.tau(n), &xs[(n - 1) * nx..], dx);
        let lam_n = &mut lams[(n - 1) * nx..];
        for &k in states {
            lam_n[k] = dx[k] + zl.map_or(0.0, |z| z[(n - 1) * nx + k]);
        }
    }
    for l in (0..n).rev() {
        let w = &u[l * nw..(l + 1) * nw];
        let xl: &[f64] = if l == 0 {
            x0
        } else {
            &xs[(l - 1) * nx..l * nx]
        };
        let (head, tail) = lams.split_at_mut(l * nx);
        let lam_next = &tail[..nx];
        ocp.stage(
            grid.tau(l),
            xl,
            w,
            z_aux.map(|z| &z[l * nw..(l + 1) * nw]),
            lam_next,
            scratch,
            &mut f[l * nw..(l + 1) * nw],
        );
        if l >= 1 {
            let lam = &mut head[(l - 1) * nx..];
            for &k in states {
                lam[k] =
                    lam_next[k] + grid.dtau * scratch[k] + zl.map_or(0.0, |z| z[(l - 1) * nx + k]);
            }
        }
    }
}
