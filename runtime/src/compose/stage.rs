//! The composed OCP functions (Listing 7.1): loops over the components in the global order,
//! calling each component's bound kernel with its binding, or (components without bound
//! kernels) gathering each side's inputs, calling the slice interface and adding its outputs
//! into the global slices. No allocation and no panic: every index below is within the layout
//! computed by `Composition::relayout`, and buffer lengths are checked once on entry.

use std::ops::Range;

use super::{Composition, Entry, Handle, Scratch, Slot};
use crate::component::{Binding, Gradient, Kind, Multipliers, Point, StageArgs, scatter_add};
use crate::inequality::{self, Handler};
use crate::ocp::{Focus, Ocp, OcpDims, Sweep};
use crate::solver::{StageFns, per_stage_cache, stage_cache, stage_cache_mut};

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
pub(super) fn gather<'a>(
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
    #[inline]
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
    #[inline]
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
        x: sx,
        u: su,
        gx,
        gu,
        ..
    } = scratch;
    let p = &params[e.layout.params.clone()];
    let (xs, us) = gather(e, x, None, sx, su);
    let at = Point { t, x: xs, u: us, p };
    accumulate(e, lambda, None, gx, gu, |out| {
        e.component.final_gradient(&at, out.dx)
    });
}

/// Runs `kernel` on `e`'s per-side accumulators of `gx` (and, given `gu`, of its control
/// rows): an agent's own ranges, a contiguous component's two ranges of the global buffers
/// (kernels accumulate, so they add into them directly), or the scratch `sx`, `su` zeroed and
/// scattered through the binding afterwards.
#[inline(always)]
pub(super) fn accumulate(
    e: &Entry,
    gx: &mut [f64],
    gu: Option<&mut [f64]>,
    [sx0, sx1]: &mut [Vec<f64>; 2],
    [su0, su1]: &mut [Vec<f64>; 2],
    kernel: impl FnOnce(Gradient<'_>),
) {
    if e.kind() == Kind::Agent {
        let du: &mut [f64] = match gu {
            Some(g) => &mut g[e.layout.u.clone()],
            None => &mut [],
        };
        kernel(Gradient {
            dx: [&mut gx[e.layout.x.clone()], &mut []],
            du: [du, &mut []],
        });
    } else if let Some(d) = &e.direct {
        let (dx0, dx1) = two_mut(gx, d.x[0].clone(), d.x[1].clone());
        let (du0, du1): (&mut [f64], &mut [f64]) = match gu {
            Some(g) => two_mut(g, d.u[0].clone(), d.u[1].clone()),
            None => (&mut [], &mut []),
        };
        kernel(Gradient {
            dx: [dx0, dx1],
            du: [du0, du1],
        });
    } else {
        let gx0 = zeroed(sx0, e.x_local[0].len());
        let gx1 = zeroed(sx1, e.x_local[1].len());
        let (gu0, gu1): (&mut [f64], &mut [f64]) = match gu {
            Some(_) => (
                zeroed(su0, e.u_local[0].len()),
                zeroed(su1, e.u_local[1].len()),
            ),
            None => (&mut [], &mut []),
        };
        kernel(Gradient {
            dx: [&mut *gx0, &mut *gx1],
            du: [&mut *gu0, &mut *gu1],
        });
        scatter_add(&e.binding.x[0], gx0, gx);
        scatter_add(&e.binding.x[1], gx1, gx);
        if let Some(g) = gu {
            scatter_add(&e.binding.u[0], gu0, g);
            scatter_add(&e.binding.u[1], gu1, g);
        }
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
    accumulate(e, dhdx, Some(residual), gx, gu, |out| {
        e.component.stage_gradient(&at, &m, out)
    });
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl Composition {
    /// Lengths as the dims announce; on a mismatch the Ocp methods write NaN (a solver bug must
    /// surface as a NaN the solver detects, not as a panic in the control loop).
    #[inline]
    pub(super) fn fits(&self, x: &[f64], w: Option<&[f64]>) -> bool {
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

/// `f` on the live entries `list` of `slots`, in order; false if one returned false. The
/// composed dynamics and stage are inlined into the solver's sweeps: one entry (a single
/// agent) runs there, more in a loop kept out of line, where the sweep's live values do not
/// crowd the registers around every entry's virtual call (inlined, that loop cost the
/// 32-agent swarm +3.6 % instructions per update).
#[inline(always)]
fn each_entry(slots: &[Slot], list: &[usize], mut f: impl FnMut(&Entry) -> bool) -> bool {
    match list {
        [i] => slots[*i].entry.as_ref().is_none_or(f),
        _ => each_entry_loop(slots, list, &mut f),
    }
}

#[inline(never)]
fn each_entry_loop(slots: &[Slot], list: &[usize], f: &mut impl FnMut(&Entry) -> bool) -> bool {
    let mut fitted = true;
    for &i in list {
        let Some(e) = slots[i].entry.as_ref() else {
            continue;
        };
        fitted &= f(e);
    }
    fitted
}

impl Composition {
    /// Whether a cache of `len` values per stage can be filled and read: it has the
    /// composition's length, and no focus is set (a focus evaluates only some agents'
    /// dynamics, which would leave the others' ranges stale).
    #[inline]
    pub(super) fn cache_usable(&self, len: usize) -> bool {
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
        cache: Option<&mut [f64]>,
    ) {
        if !self.fits(x, Some(w)) || dx.len() != self.dims.nx {
            dx.fill(f64::NAN);
            return;
        }
        self.dynamics_fitted(t, x, w, dx, cache);
    }

    /// [`Composition::dynamics_into`] on buffers of the composition's lengths.
    #[inline(always)]
    fn dynamics_fitted(
        &mut self,
        t: f64,
        x: &[f64],
        w: &[f64],
        dx: &mut [f64],
        mut cache: Option<&mut [f64]>,
    ) {
        // No zero fill: the agents' state ranges tile `dx` and each kernel assigns its range.
        let Self {
            slots,
            focus,
            active_agents,
            params,
            ..
        } = self;
        let agents = match focus {
            Some(f) => &f.agents,
            None => active_agents,
        };
        let fitted = each_entry(slots, agents, |e| {
            e.dynamics_kernel(t, x, w, params, dx, cache.as_deref_mut())
        });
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
        self.stage_fitted(t, x, w, aux_target, lambda_next, dhdx, residual, cache);
    }

    /// [`Composition::stage_into`] on buffers of the composition's lengths.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn stage_fitted(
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
        let fitted = each_entry(slots, list, |e| e.stage_kernel(&mut a, scratch, cache));
        if !fitted {
            a.dhdx.fill(f64::NAN);
            a.residual.fill(f64::NAN);
        }
    }
}

/// [`Ocp::final_costate`] of the components `finals` on buffers of the composition's lengths.
fn final_costate_fitted(
    slots: &[Slot],
    finals: &[usize],
    params: &[f64],
    scratch: &mut Scratch,
    t: f64,
    x: &[f64],
    lambda: &mut [f64],
) {
    lambda.fill(0.0);
    let mut fitted = true;
    for &i in finals {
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

/// Most stage entries a [`SingleAgentSweep`] calls in line (an agent and a few constraints);
/// larger compositions keep the out-of-line entry loop (in line, the swarm's sweeps slowed).
const INLINE_ENTRIES: usize = 4;

/// A checked sweep ([`Ocp::sweep`]) of a composition of one bound agent and up to
/// [`INLINE_ENTRIES`] bound components in all: their kernels called directly, the entries,
/// their kinds and the agent's cache range resolved once per sweep (the same calls in the
/// same order as through [`CheckedSweep`]). Not through [`Entry::dynamics_kernel`] and
/// [`Entry::stage_kernel`]: their per-call bound check and cache-range look-up cost 1.6-3.0 %
/// more instructions per update on the scenarios that take this path (measured).
///
/// `ALONE`: the agent is the only entry; its stage kernel is called without the entry loop
/// (a separate instantiation of the sweeps: with the loop, benchmark-physical took 2 % more
/// instructions per update).
struct SingleAgentSweep<'a, const ALONE: bool> {
    agent: &'a Entry,
    /// The active entries in their order (the first `n_stage`; the agent among them).
    stage: [&'a Entry; INLINE_ENTRIES],
    n_stage: usize,
    slots: &'a [Slot],
    finals: &'a [usize],
    params: &'a [f64],
    scratch: &'a mut Scratch,
    cache: &'a mut [f64],
    /// Cache values per stage (the agent's, starting at 0); 0: the plain kernels.
    per_stage: usize,
}

impl<const ALONE: bool> StageFns for SingleAgentSweep<'_, ALONE> {
    #[inline(always)]
    fn dynamics(&mut self, l: usize, t: f64, x: &[f64], w: &[f64], dx: &mut [f64]) {
        let e = self.agent;
        let fitted = match stage_cache_mut(self.cache, self.per_stage, l) {
            Some(c) => {
                let fitted =
                    e.component
                        .dynamics_bound_caching(&e.binding, t, x, w, self.params, dx, c);
                if !fitted {
                    c.fill(f64::NAN);
                }
                fitted
            }
            None => e
                .component
                .dynamics_bound(&e.binding, t, x, w, self.params, dx),
        };
        if !fitted {
            dx.fill(f64::NAN);
        }
    }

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
        dhdx.fill(0.0);
        residual.fill(0.0);
        let mut a = StageArgs {
            t,
            x,
            w,
            aux_target,
            lambda_next,
            params: self.params,
            dhdx,
            residual,
        };
        let cache = stage_cache(self.cache, self.per_stage, l);
        if ALONE {
            let e = self.agent;
            let fitted = match cache {
                Some(c) => e.component.stage_bound_cached(&e.binding, &mut a, c),
                None => e.component.stage_bound(&e.binding, &mut a),
            };
            if !fitted {
                a.dhdx.fill(f64::NAN);
                a.residual.fill(f64::NAN);
            }
            return;
        }
        let mut fitted = true;
        for e in &self.stage[..self.n_stage.min(INLINE_ENTRIES)] {
            fitted &= match cache {
                Some(c) if e.stage_cache_len > 0 => {
                    e.component.stage_bound_cached(&e.binding, &mut a, c)
                }
                _ => e.component.stage_bound(&e.binding, &mut a),
            };
        }
        if !fitted {
            a.dhdx.fill(f64::NAN);
            a.residual.fill(f64::NAN);
        }
    }

    #[inline(always)]
    fn final_costate(&mut self, t: f64, x: &[f64], lambda: &mut [f64]) {
        final_costate_fitted(
            self.slots,
            self.finals,
            self.params,
            self.scratch,
            t,
            x,
            lambda,
        );
    }
}

/// The composition's stage functions for one sweep whose lengths, focus and cache were
/// checked once ([`Ocp::sweep`]): the same calls as [`Ocp::dynamics_caching`] and
/// [`Ocp::stage_cached`] without their per-call checks.
struct CheckedSweep<'a> {
    composition: &'a mut Composition,
    cache: &'a mut [f64],
    /// Cache values per stage; 0: the plain kernels.
    per_stage: usize,
}

impl StageFns for CheckedSweep<'_> {
    #[inline(always)]
    fn dynamics(&mut self, l: usize, t: f64, x: &[f64], w: &[f64], dx: &mut [f64]) {
        let cache = stage_cache_mut(self.cache, self.per_stage, l);
        self.composition.dynamics_fitted(t, x, w, dx, cache);
    }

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
        let cache = stage_cache(self.cache, self.per_stage, l);
        self.composition
            .stage_fitted(t, x, w, aux_target, lambda_next, dhdx, residual, cache);
    }

    #[inline(always)]
    fn final_costate(&mut self, t: f64, x: &[f64], lambda: &mut [f64]) {
        self.composition.final_costate(t, x, lambda);
    }
}

impl Ocp for Composition {
    fn dims(&self) -> OcpDims {
        self.dims
    }

    /// Without a focus and with the sweep's buffers of the composition's lengths, the length
    /// checks and the cache choice of the per-stage methods once per sweep instead of per
    /// call (same calls in the same order, so the same results); else per stage.
    #[inline(always)]
    fn sweep(&mut self, sweep: Sweep<'_>) {
        let d = self.dims;
        if self.focus.is_some() || !sweep.fits(d.nx, d.nw()) {
            sweep.run_per_stage(self);
            return;
        }
        let per_stage = per_stage_cache(&*self, sweep.layout().n, sweep.cache_len());
        let single = match self.active_agents[..] {
            [i] => self.slots[i].entry.as_ref().and_then(|e| {
                let cache_fits = per_stage == 0 || e.stage_cache == (0..per_stage);
                let inline = self.active.len() <= INLINE_ENTRIES
                    && self.active.iter().all(|&j| {
                        self.slots[j]
                            .entry
                            .as_ref()
                            .is_some_and(|o| o.bound && (j == i || o.stage_cache_len == 0))
                    });
                (e.bound && e.kind() == Kind::Agent && cache_fits && inline).then_some(i)
            }),
            _ => None,
        };
        if let Some(i) = single {
            let Self {
                slots,
                active,
                active_final,
                params,
                scratch,
                ..
            } = self;
            if let Some(agent) = slots[i].entry.as_ref() {
                let mut stage = [agent; INLINE_ENTRIES];
                let mut n_stage = 0;
                for (s, e) in stage
                    .iter_mut()
                    .zip(active.iter().filter_map(|&j| slots[j].entry.as_ref()))
                {
                    *s = e;
                    n_stage += 1;
                }
                macro_rules! run {
                    ($alone:literal) => {
                        sweep.run(|cache| SingleAgentSweep::<$alone> {
                            agent,
                            stage,
                            n_stage,
                            slots,
                            finals: active_final,
                            params,
                            scratch,
                            cache,
                            per_stage,
                        })
                    };
                }
                if n_stage == 1 {
                    run!(true);
                } else {
                    run!(false);
                }
                return;
            }
        }
        sweep.run(|cache| CheckedSweep {
            composition: self,
            cache,
            per_stage,
        });
    }

    /// `dx = f(x, u)`: each agent's dynamics into its slice of `dx`.
    // Inlined into the solver's sweeps as the cached pair below (problems without shared
    // calls sweep through these).
    #[inline(always)]
    fn dynamics(&mut self, t: f64, x: &[f64], w: &[f64], dx: &mut [f64]) {
        self.dynamics_into(t, x, w, dx, None);
    }

    /// The agents' ranges of `cache` tile it (lengths of [`crate::component::Component::stage_cache_len`]).
    fn stage_cache_len(&self) -> usize {
        self.stage_cache_len
    }

    /// [`Ocp::dynamics`] with each agent's cached values into its range of `cache`; as
    /// [`Ocp::dynamics`] (nothing stored) under a focus or with a cache of another length, and
    /// [`Ocp::stage_cached`] then falls back alike.
    // Inlined into the solver's sweeps (instantiated in the caller's crate, where a plain
    // `#[inline]` was not taken): the call and its register saves alone were ~19 of the
    // 120-160 instructions the composition spent per call (BENCHMARKS.md, issue 12).
    #[inline(always)]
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

    #[inline(always)]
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
        final_costate_fitted(slots, finals, params, scratch, t, x, lambda);
    }

    /// Per component: residuals, inequality weights and aux rows (or condensed aux values),
    /// then the fused gradient kernel with `lambda_next` (agents), `mu` and the weights; `ceq`
    /// goes to the component's `mu` rows of `F_l`, `dH/du` to the `u` rows of the bound
    /// agents, `dH/dx` to `dhdx`.
    #[inline(always)]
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

    fn has_jvp(&self) -> bool {
        self.supports_jvp()
    }

    fn dynamics_jvp(
        &mut self,
        t: f64,
        x: &[f64],
        w: &[f64],
        dir_x: &[f64],
        dir_w: &[f64],
        out: &mut [f64],
        cache: Option<&[f64]>,
    ) {
        self.dynamics_jvp_into(t, x, w, dir_x, dir_w, out, cache);
    }

    fn stage_jvp(
        &mut self,
        t: f64,
        x: &[f64],
        w: &[f64],
        aux_target: Option<&[f64]>,
        lambda_next: &[f64],
        dir_x: &[f64],
        dir_w: &[f64],
        dir_lambda: &[f64],
        dhdx: &mut [f64],
        residual: &mut [f64],
        cache: Option<&[f64]>,
    ) {
        self.stage_jvp_into(
            t,
            x,
            w,
            aux_target,
            lambda_next,
            dir_x,
            dir_w,
            dir_lambda,
            dhdx,
            residual,
            cache,
        );
    }

    fn final_costate_jvp(&mut self, t: f64, x: &[f64], dir_x: &[f64], lambda: &mut [f64]) {
        self.final_costate_jvp_into(t, x, dir_x, lambda);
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
    /// (`Composition::focus_lists`); allocates the lists when a focus is set.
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
