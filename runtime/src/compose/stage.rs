//! The composed OCP functions (Listing 7.1): loops over the components in the global order,
//! calling each component's bound kernel with its binding, or (components without bound
//! kernels) gathering each side's inputs, calling the slice interface and adding its outputs
//! into the global slices. No allocation and no panic: every index below is within the layout
//! computed by `Composition::relayout`, and buffer lengths are checked once on entry.

use std::ops::Range;

use super::{Composition, Entry, Handle, Scratch};
use crate::component::{Binding, Gradient, Kind, Multipliers, Point, StageArgs, scatter_add};
use crate::inequality::{self, Handler};
use crate::ocp::{Focus, Ocp, OcpDims};

/// The most violated inequality row, for reports ([`Composition::max_violation`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Violation {
    /// The component.
    pub handle: Handle,
    /// Inequality block name.
    pub block: &'static str,
    /// Row within the block.
    pub row: usize,
    /// Residual `c` of the row (positive: violated; NaN is reported first).
    pub value: f64,
}

// The helpers below run once per component and stage; `#[inline(always)]` because LLVM kept
// them out of line, and inlining them cut the modular composition's instructions by 10 %
// (BENCHMARKS.md, formation-fixed-vs-modular under callgrind).

/// Copies the entries `idx` of `src` into the front of `buf`, or zeros without `src`;
/// returns the filled part.
#[inline(always)]
fn fill<'a>(idx: &[usize], src: Option<&[f64]>, buf: &'a mut [f64]) -> &'a [f64] {
    let buf = &mut buf[..idx.len()];
    match src {
        Some(src) => {
            for (b, &i) in buf.iter_mut().zip(idx) {
                *b = src[i];
            }
        }
        None => buf.fill(0.0),
    }
    buf
}

/// Zeroed front part of a gradient scratch buffer.
#[inline(always)]
fn zeroed(buf: &mut [f64], n: usize) -> &mut [f64] {
    let b = &mut buf[..n];
    b.fill(0.0);
    b
}

type Sides<'a> = [&'a [f64]; 2];

/// Disjoint mutable slices `buf[a]` and `buf[b]`: the ranges of two different agents never
/// overlap, and an empty range never conflicts.
#[inline(always)]
fn two_mut(buf: &mut [f64], a: Range<usize>, b: Range<usize>) -> (&mut [f64], &mut [f64]) {
    if b.is_empty() {
        return (&mut buf[a], &mut []);
    }
    if a.is_empty() {
        return (&mut [], &mut buf[b]);
    }
    if a.end <= b.start {
        let (lo, hi) = buf.split_at_mut(b.start);
        (&mut lo[a], &mut hi[..b.len()])
    } else {
        let (lo, hi) = buf.split_at_mut(a.start);
        (&mut hi[..a.len()], &mut lo[b])
    }
}

/// States and controls of every side of `e`: slices of `x` and `w` where the side is bound to
/// consecutive entries (an agent's own side always is), else the named entries gathered into
/// the scratch. Controls are zeros when `w` is `None` (terminal cost).
#[inline(always)]
fn gather<'a>(
    e: &Entry,
    x: &'a [f64],
    w: Option<&'a [f64]>,
    sx: &'a mut [Vec<f64>; 2],
    su: &'a mut [Vec<f64>; 2],
) -> (Sides<'a>, Sides<'a>) {
    let [sx0, sx1] = sx;
    let [su0, su1] = su;
    if e.kind() == Kind::Agent {
        let u: &[f64] = match w {
            Some(w) => &w[e.layout.u.clone()],
            None => zeroed(su0, e.layout.u.len()),
        };
        return ([&x[e.layout.x.clone()], &[]], [u, &[]]);
    }
    if let Some(d) = &e.direct {
        let us: Sides<'a> = match w {
            Some(w) => [&w[d.u[0].clone()], &w[d.u[1].clone()]],
            None => [
                zeroed(su0, e.u_local[0].len()),
                zeroed(su1, e.u_local[1].len()),
            ],
        };
        return ([&x[d.x[0].clone()], &x[d.x[1].clone()]], us);
    }
    let Binding { x: bx, u: bu, .. } = &e.binding;
    (
        [fill(&bx[0], Some(x), sx0), fill(&bx[1], Some(x), sx1)],
        [fill(&bu[0], w, su0), fill(&bu[1], w, su1)],
    )
}

/// Calls `f(name, handler, rows, aux)` for every inequality block of `e`, with the block's rows
/// in the component's `cin` and its aux range in `w` (resolved when the layout or the
/// parameters last changed).
#[inline(always)]
fn for_blocks(e: &Entry, mut f: impl FnMut(&'static str, Handler, Range<usize>, Range<usize>)) {
    for b in &e.blocks {
        f(b.name, b.handler, b.rows.0..b.rows.1, b.aux.0..b.aux.1);
    }
}

impl Entry {
    /// The agent's dynamics into its slice of `dx`: the bound kernel (with `cache`, the
    /// caching one into the agent's range of it) or the slice interface. False if a buffer
    /// did not fit.
    pub(super) fn dynamics_kernel(
        &self,
        t: f64,
        x: &[f64],
        w: &[f64],
        params: &[f64],
        dx: &mut [f64],
        cache: Option<&mut [f64]>,
    ) -> bool {
        if !self.bound {
            generic_dynamics(self, t, x, w, params, dx);
            return true;
        }
        let b = &self.binding;
        // The length first: most entries have no cache, and this runs per entry and call.
        if self.stage_cache_len > 0
            && let Some(c) = cache.and_then(|c| c.get_mut(self.stage_cache.clone()))
        {
            return self
                .component
                .dynamics_bound_caching(b, t, x, w, params, dx, c);
        }
        self.component.dynamics_bound(b, t, x, w, params, dx)
    }

    /// The component's part of a stage: the bound kernel (with `cache`, the cached one
    /// reading the agent's range of it) or the slice interface. False if a buffer did not fit.
    pub(super) fn stage_kernel(
        &self,
        a: &mut StageArgs<'_>,
        scratch: &mut Scratch,
        cache: Option<&[f64]>,
    ) -> bool {
        if !self.bound {
            generic_stage(self, a, scratch);
            return true;
        }
        if self.stage_cache_len > 0
            && let Some(c) = cache.and_then(|c| c.get(self.stage_cache.clone()))
        {
            return self.component.stage_bound_cached(&self.binding, a, c);
        }
        self.component.stage_bound(&self.binding, a)
    }
}

// The generic paths below serve components without bound kernels (hand-written ones). They
// stay out of line so that the composed functions' loops over bound kernels stay small: when
// inlined, their scratch set-up was hoisted into every call (~100 instructions per call).

/// An agent's dynamics through the per-call slice interface (its range of `dx` zeroed first,
/// in case a hand-written kernel leaves entries unwritten).
#[inline(never)]
pub(super) fn generic_dynamics(
    e: &Entry,
    t: f64,
    x: &[f64],
    w: &[f64],
    params: &[f64],
    dx: &mut [f64],
) {
    let at = Point {
        t,
        x: [&x[e.layout.x.clone()], &[]],
        u: [&w[e.layout.u.clone()], &[]],
        p: &params[e.layout.params.clone()],
    };
    let dx = &mut dx[e.layout.x.clone()];
    dx.fill(0.0);
    e.component.dynamics(&at, dx);
}

/// A component's `dV/dx` through the per-call slice interface, added into `lambda`.
#[inline(never)]
pub(super) fn generic_final_gradient(
    e: &Entry,
    t: f64,
    x: &[f64],
    params: &[f64],
    scratch: &mut Scratch,
    lambda: &mut [f64],
) {
    let Scratch {
        x: sx, u: su, gx, ..
    } = scratch;
    let p = &params[e.layout.params.clone()];
    let (xs, us) = gather(e, x, None, sx, su);
    let at = Point { t, x: xs, u: us, p };
    if e.kind() == Kind::Agent {
        let own = &mut lambda[e.layout.x.clone()];
        e.component.final_gradient(&at, [own, &mut []]);
    } else if let Some(d) = &e.direct {
        let (g0, g1) = two_mut(lambda, d.x[0].clone(), d.x[1].clone());
        e.component.final_gradient(&at, [g0, g1]);
    } else {
        let [g0, g1] = gx;
        let g0 = zeroed(g0, e.x_local[0].len());
        let g1 = zeroed(g1, e.x_local[1].len());
        e.component.final_gradient(&at, [&mut *g0, &mut *g1]);
        scatter_add(&e.binding.x[0], g0, lambda);
        scatter_add(&e.binding.x[1], g1, lambda);
    }
}

/// One component's part of [`Ocp::stage`] through the per-call slice interface: gather its
/// inputs, residuals and inequality weights, the fused gradient kernel, scatter its outputs.
#[inline(never)]
pub(super) fn generic_stage(e: &Entry, a: &mut StageArgs<'_>, scratch: &mut Scratch) {
    let StageArgs {
        t,
        x,
        w,
        aux_target,
        lambda_next,
        params,
        ref mut dhdx,
        ref mut residual,
    } = *a;
    let Scratch {
        x: sx,
        u: su,
        gx,
        gu,
        ceq,
        cin,
        weight,
        ..
    } = scratch;
    let info = e.info;
    let p = &params[e.layout.params.clone()];
    let (xs, us) = gather(e, x, Some(w), sx, su);
    let at = Point { t, x: xs, u: us, p };

    let (ceq, cin) = (&mut ceq[..info.n_eq], &mut cin[..info.n_in]);
    let weight = &mut weight[..info.n_in];
    // Components without constraint rows (most agents and couplings) skip this part.
    if info.n_eq + info.n_in > 0 {
        e.component.residuals(&at, ceq, cin);
        residual[e.layout.eq.clone()].copy_from_slice(ceq);
        for_blocks(e, |_, m, rows, aux| {
            m.stage(
                &cin[rows.clone()],
                &w[aux.clone()],
                aux_target.map(|z| &z[aux.clone()]),
                &mut weight[rows],
                &mut residual[aux],
            );
        });
    }

    let agent = e.kind() == Kind::Agent;
    let m = Multipliers {
        lambda: if agent {
            &lambda_next[e.layout.x.clone()]
        } else {
            &[]
        },
        mu: &w[e.layout.eq.clone()],
        weight,
    };
    if agent {
        let out = Gradient {
            dx: [&mut dhdx[e.layout.x.clone()], &mut []],
            du: [&mut residual[e.layout.u.clone()], &mut []],
        };
        e.component.stage_gradient(&at, &m, out);
    } else if let Some(d) = &e.direct {
        // Kernels accumulate, so they add into the global slices directly.
        let (dx0, dx1) = two_mut(dhdx, d.x[0].clone(), d.x[1].clone());
        let (du0, du1) = two_mut(residual, d.u[0].clone(), d.u[1].clone());
        let out = Gradient {
            dx: [dx0, dx1],
            du: [du0, du1],
        };
        e.component.stage_gradient(&at, &m, out);
    } else {
        let ([gx0, gx1], [gu0, gu1]) = (gx, gu);
        let gx0 = zeroed(gx0, e.x_local[0].len());
        let gx1 = zeroed(gx1, e.x_local[1].len());
        let gu0 = zeroed(gu0, e.u_local[0].len());
        let gu1 = zeroed(gu1, e.u_local[1].len());
        let out = Gradient {
            dx: [&mut *gx0, &mut *gx1],
            du: [&mut *gu0, &mut *gu1],
        };
        e.component.stage_gradient(&at, &m, out);
        scatter_add(&e.binding.x[0], gx0, dhdx);
        scatter_add(&e.binding.x[1], gx1, dhdx);
        scatter_add(&e.binding.u[0], gu0, residual);
        scatter_add(&e.binding.u[1], gu1, residual);
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl Composition {
    /// Lengths as the dims announce; on a mismatch the Ocp methods write NaN (a solver bug must
    /// surface as a NaN the solver detects, not as a panic in the control loop).
    fn fits(&self, x: &[f64], w: Option<&[f64]>) -> bool {
        let d = self.dims;
        x.len() == d.nx && w.is_none_or(|w| w.len() == d.nw())
    }

    /// Total stage Hamiltonian
    /// `H = sum_c [L_c + lambda^T f_c + mu_c^T ceq_c + sum_k h_k]` at `(t, x, w)` with the
    /// costate `lambda_next`: the function whose gradients [`Ocp::stage`] returns
    /// (`dhdx = dH/dx`, `F_l = dH/dw`, except for terms a component marks as acting on one side
    /// only). For reports and tests; NaN on wrong buffer lengths.
    pub fn hamiltonian(&mut self, t: f64, x: &[f64], w: &[f64], lambda_next: &[f64]) -> f64 {
        if !self.fits(x, Some(w)) || lambda_next.len() != self.dims.nx {
            return f64::NAN;
        }
        let Self {
            slots,
            active,
            params,
            scratch,
            ..
        } = self;
        let Scratch {
            x: sx,
            u: su,
            ceq,
            cin,
            f,
            ..
        } = scratch;
        let mut h = 0.0;
        for &i in active.iter() {
            let Some(e) = slots[i].entry.as_ref() else {
                continue;
            };
            let p = &params[e.layout.params.clone()];
            let (xs, us) = gather(e, x, Some(w), sx, su);
            let at = Point { t, x: xs, u: us, p };
            let (ceq, cin) = (&mut ceq[..e.info.n_eq], &mut cin[..e.info.n_in]);
            e.component.residuals(&at, ceq, cin);
            h += e.component.stage_cost(&at) + dot(&w[e.layout.eq.clone()], ceq);
            if e.kind() == Kind::Agent {
                let f = &mut f[..e.layout.x.len()];
                e.component.dynamics(&at, f);
                h += dot(&lambda_next[e.layout.x.clone()], f);
            }
            for_blocks(e, |_, m, rows, aux| {
                h += m.method().hamiltonian(&cin[rows], &w[aux]);
            });
        }
        h
    }

    /// Total terminal cost `V = sum_c V_c(x)` (controls passed as zeros). NaN on wrong length.
    pub fn final_cost(&mut self, t: f64, x: &[f64]) -> f64 {
        if !self.fits(x, None) {
            return f64::NAN;
        }
        let Self {
            slots,
            active,
            params,
            scratch,
            ..
        } = self;
        let mut v = 0.0;
        for &i in active.iter() {
            let Some(e) = slots[i].entry.as_ref() else {
                continue;
            };
            let p = &params[e.layout.params.clone()];
            let (xs, us) = gather(e, x, None, &mut scratch.x, &mut scratch.u);
            v += e.component.final_cost(&Point { t, x: xs, u: us, p });
        }
        v
    }

    /// The most violated inequality row over all components at `(t, x, w)` (largest `c`, a NaN
    /// row first), or `None` without inequality rows or on wrong buffer lengths. A relaxed
    /// barrier and the sigmoid are soft: their violations are expected to be small but nonzero
    /// and must be reported.
    pub fn max_violation(&mut self, t: f64, x: &[f64], w: &[f64]) -> Option<Violation> {
        if !self.fits(x, Some(w)) {
            return None;
        }
        let Self {
            slots,
            order,
            active,
            params,
            scratch,
            ..
        } = self;
        let mut worst: Option<Violation> = None;
        for (&handle, &i) in order.iter().zip(active.iter()) {
            let Some(e) = slots[i].entry.as_ref() else {
                continue;
            };
            if e.info.n_in == 0 {
                continue;
            }
            let p = &params[e.layout.params.clone()];
            let (xs, us) = gather(e, x, Some(w), &mut scratch.x, &mut scratch.u);
            let cin = &mut scratch.cin[..e.info.n_in];
            let ceq = &mut scratch.ceq[..e.info.n_eq];
            e.component
                .residuals(&Point { t, x: xs, u: us, p }, ceq, cin);
            for b in e.info.inequalities {
                let rows = &cin[b.offset..b.offset + b.len];
                let value = inequality::max_violation(rows);
                let better = match worst {
                    None => !rows.is_empty(),
                    Some(v) => !v.value.is_nan() && (value.is_nan() || value > v.value),
                };
                if better {
                    let row = rows
                        .iter()
                        .position(|&c| c == value || (c.is_nan() && value.is_nan()))
                        .unwrap_or(0);
                    worst = Some(Violation {
                        handle,
                        block: b.name,
                        row,
                        value,
                    });
                }
            }
        }
        worst
    }
}

impl Composition {
    /// Whether a cache of `len` values per stage can be filled and read: it has the
    /// composition's length, and no focus is set (a focus evaluates only some agents'
    /// dynamics, which would leave the others' ranges stale).
    fn cache_usable(&self, len: usize) -> bool {
        self.stage_cache_len > 0 && len == self.stage_cache_len && self.focus.is_none()
    }

    /// [`Ocp::dynamics`]; with `cache` (usable) the bound agents store their values into their
    /// ranges of it (NaN if a kernel did not fit).
    #[inline(always)]
    fn dynamics_into(
        &mut self,
        t: f64,
        x: &[f64],
        w: &[f64],
        dx: &mut [f64],
        mut cache: Option<&mut [f64]>,
    ) {
        if !self.fits(x, Some(w)) || dx.len() != self.dims.nx {
            dx.fill(f64::NAN);
            return;
        }
        // No zero fill: the agents' state ranges tile `dx` and each kernel assigns its range.
        let mut fitted = true;
        let agents = match &self.focus {
            Some(f) => &f.agents,
            None => &self.active_agents,
        };
        for &i in agents {
            let Some(e) = self.slots[i].entry.as_ref() else {
                continue;
            };
            fitted &= e.dynamics_kernel(t, x, w, &self.params, dx, cache.as_deref_mut());
        }
        if !fitted {
            dx.fill(f64::NAN);
            if let Some(c) = cache {
                c.fill(f64::NAN);
            }
        }
    }

    /// [`Ocp::stage`]; with `cache` (usable, [`Composition::cache_usable`]) the bound agents
    /// read their ranges of it.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn stage_into(
        &mut self,
        t: f64,
        x: &[f64],
        w: &[f64],
        aux_target: Option<&[f64]>,
        lambda_next: &[f64],
        dhdx: &mut [f64],
        residual: &mut [f64],
        cache: Option<&[f64]>,
    ) {
        let d = self.dims;
        if !self.fits(x, Some(w))
            || aux_target.is_some_and(|z| z.len() != d.nw())
            || lambda_next.len() != d.nx
            || dhdx.len() != d.nx
            || residual.len() != d.nw()
        {
            dhdx.fill(f64::NAN);
            residual.fill(f64::NAN);
            return;
        }
        dhdx.fill(0.0);
        residual.fill(0.0);
        let Self {
            slots,
            active,
            focus,
            params,
            scratch,
            ..
        } = self;
        let list = match focus {
            Some(f) => &f.stage,
            None => active,
        };
        let mut a = StageArgs {
            t,
            x,
            w,
            aux_target,
            lambda_next,
            params,
            dhdx,
            residual,
        };
        let mut fitted = true;
        for &i in list.iter() {
            let Some(e) = slots[i].entry.as_ref() else {
                continue;
            };
            fitted &= e.stage_kernel(&mut a, scratch, cache);
        }
        if !fitted {
            a.dhdx.fill(f64::NAN);
            a.residual.fill(f64::NAN);
        }
    }
}

impl Ocp for Composition {
    fn dims(&self) -> OcpDims {
        self.dims
    }

    /// `dx = f(x, u)`: each agent's dynamics into its slice of `dx`.
    fn dynamics(&mut self, t: f64, x: &[f64], w: &[f64], dx: &mut [f64]) {
        self.dynamics_into(t, x, w, dx, None);
    }

    /// The agents' ranges of `cache` tile it (lengths of [`Component::stage_cache_len`]).
    fn stage_cache_len(&self) -> usize {
        self.stage_cache_len
    }

    /// [`Ocp::dynamics`] with each agent's cached values into its range of `cache`; as
    /// [`Ocp::dynamics`] (nothing stored) under a focus or with a cache of another length, and
    /// [`Ocp::stage_cached`] then falls back alike.
    fn dynamics_caching(
        &mut self,
        t: f64,
        x: &[f64],
        w: &[f64],
        dx: &mut [f64],
        cache: &mut [f64],
    ) {
        let usable = self.cache_usable(cache.len());
        self.dynamics_into(t, x, w, dx, usable.then_some(cache));
    }

    #[allow(clippy::too_many_arguments)]
    fn stage_cached(
        &mut self,
        t: f64,
        x: &[f64],
        w: &[f64],
        aux_target: Option<&[f64]>,
        lambda_next: &[f64],
        dhdx: &mut [f64],
        residual: &mut [f64],
        cache: &[f64],
    ) {
        let usable = self.cache_usable(cache.len());
        let cache = usable.then_some(cache);
        self.stage_into(t, x, w, aux_target, lambda_next, dhdx, residual, cache);
    }

    /// `lambda_N = sum_c dV_c/dx`, side gradients scattered into the agents' slices.
    fn final_costate(&mut self, t: f64, x: &[f64], lambda: &mut [f64]) {
        if !self.fits(x, None) || lambda.len() != self.dims.nx {
            lambda.fill(f64::NAN);
            return;
        }
        lambda.fill(0.0);
        let Self {
            slots,
            active_final,
            focus,
            params,
            scratch,
            ..
        } = self;
        let finals = match focus {
            Some(f) => &f.finals,
            None => active_final,
        };
        let mut fitted = true;
        for &i in finals.iter() {
            let Some(e) = slots[i].entry.as_ref() else {
                continue;
            };
            if e.bound {
                fitted &= e
                    .component
                    .final_gradient_bound(&e.binding, t, x, params, lambda);
            } else {
                generic_final_gradient(e, t, x, params, scratch, lambda);
            }
        }
        if !fitted {
            lambda.fill(f64::NAN);
        }
    }

    /// Per component: residuals, inequality weights and aux rows (or condensed aux values),
    /// then the fused gradient kernel with `lambda_next` (agents), `mu` and the weights; `ceq`
    /// goes to the component's `mu` rows of `F_l`, `dH/du` to the `u` rows of the bound
    /// agents, `dH/dx` to `dhdx`.
    fn stage(
        &mut self,
        t: f64,
        x: &[f64],
        w: &[f64],
        aux_target: Option<&[f64]>,
        lambda_next: &[f64],
        dhdx: &mut [f64],
        residual: &mut [f64],
    ) {
        self.stage_into(t, x, w, aux_target, lambda_next, dhdx, residual, None);
    }

    /// Closed-form start values of every aux block from the residuals at `(t, x, u)`.
    fn init_aux(&mut self, t: f64, x: &[f64], w: &mut [f64]) {
        if !self.fits(x, Some(w)) {
            w.fill(f64::NAN);
            return;
        }
        let Self {
            slots,
            active,
            focus,
            params,
            scratch,
            ..
        } = self;
        let list = match focus {
            Some(f) => &f.stage,
            None => active,
        };
        for &i in list.iter() {
            let Some(e) = slots[i].entry.as_ref() else {
                continue;
            };
            if e.layout.aux.is_empty() {
                continue;
            }
            let p = &params[e.layout.params.clone()];
            let cin = &mut scratch.cin[..e.info.n_in];
            {
                let (xs, us) = gather(e, x, Some(w), &mut scratch.x, &mut scratch.u);
                let ceq = &mut scratch.ceq[..e.info.n_eq];
                e.component
                    .residuals(&Point { t, x: xs, u: us, p }, ceq, cin);
            }
            for_blocks(e, |_, m, rows, aux| {
                m.method().init(&cin[rows], &mut w[aux]);
            });
        }
    }

    /// Each method's projection (the auxiliary slack floor, `Auxiliary::slack_floor`) on every
    /// aux block.
    fn project(&self, w: &mut [f64]) {
        if w.len() != self.dims.nw() {
            w.fill(f64::NAN);
            return;
        }
        for e in self.entries() {
            for_blocks(e, |_, m, rows, aux| {
                m.method().project(rows.len(), &mut w[aux]);
            });
        }
    }

    /// Evaluates only the components that write a focus entry
    /// ([`Composition::focus_lists`]); allocates the lists when a focus is set.
    fn set_focus(&mut self, focus: Option<Focus<'_>>) {
        self.focus = focus.map(|f| self.focus_lists(f.w, f.x));
    }

    /// Controls per agent: those set by [`Composition::set_initial_controls`], else its
    /// parameter `u_des` if it has one of the right length, else 0; multipliers 0; the aux part
    /// is left alone.
    fn initial_guess(&self, w: &mut [f64]) {
        let d = self.dims;
        if w.len() != d.nw() {
            w.fill(f64::NAN);
            return;
        }
        w[..d.nu + d.neq].fill(0.0);
        for e in self.entries() {
            if e.kind() != Kind::Agent {
                continue;
            }
            if let Some(c) = &e.initial_controls {
                w[e.layout.u.clone()].copy_from_slice(c);
            } else if let Some(pi) = e.info.param("u_des")
                && pi.len == e.layout.u.len()
            {
                let start = e.layout.params.start + pi.offset;
                w[e.layout.u.clone()].copy_from_slice(&self.params[start..start + pi.len]);
            }
        }
    }
}
