//! Directional derivatives of the composed functions ([`Ocp::has_jvp`] and the `*_jvp`
//! methods), for the solver's exact GMRES operator: the per-call slice path of the composed
//! stage (`stage.rs`, `generic_stage`) with every component's generated `*_jvp` kernel beside
//! its primal one. The point and its direction are gathered alike (the direction into a second
//! scratch); an inequality block's weight `v(c)` moves by `v'(c) dc`, for auxiliary-variable
//! rows the slope of their condensed weight (`Method::row_weight_slope`).
//!
//! Like the rest of the composition these neither allocate nor panic: lengths are checked on
//! entry (NaN outputs otherwise), indices are those of the layout.

use super::stage::{accumulate, gather};
use super::{Composition, Entry, Scratch};
use crate::component::{Kind, Multipliers, Point, Tangent};

impl Composition {
    /// Whether every live component has `*_jvp` kernels.
    pub(super) fn supports_jvp(&self) -> bool {
        self.active.iter().all(|&i| {
            self.slots[i]
                .entry
                .as_ref()
                .is_none_or(|e| e.component.has_jvp())
        })
    }

    /// The agents (or, under a focus, the focused ones) and the stage entries.
    fn jvp_lists(&self) -> (&[usize], &[usize]) {
        match &self.focus {
            Some(f) => (&f.agents, &f.stage),
            None => (&self.active_agents, &self.active),
        }
    }

    #[allow(clippy::too_many_arguments)]
    pub(super) fn dynamics_jvp_into(
        &mut self,
        t: f64,
        x: &[f64],
        w: &[f64],
        dir_x: &[f64],
        dir_w: &[f64],
        out: &mut [f64],
        cache: Option<&[f64]>,
    ) {
        let nx = self.dims.nx;
        if !(self.fits(x, Some(w)) && self.fits(dir_x, Some(dir_w)) && out.len() == nx) {
            out.fill(f64::NAN);
            return;
        }
        let cache = self.usable(cache);
        let (agents, _) = self.jvp_lists();
        for &i in agents {
            let Some(e) = self.slots[i].entry.as_ref() else {
                continue;
            };
            let (xr, ur) = (e.layout.x.clone(), e.layout.u.clone());
            let at = Point {
                t,
                x: [&x[xr.clone()], &[]],
                u: [&w[ur.clone()], &[]],
                p: &self.params[e.layout.params.clone()],
            };
            let dir = Tangent {
                x: [&dir_x[xr.clone()], &[]],
                u: [&dir_w[ur], &[]],
            };
            match entry_cache(e, cache) {
                Some(c) => e.component.dynamics_jvp_cached(&at, &dir, &mut out[xr], c),
                None => e.component.dynamics_jvp(&at, &dir, &mut out[xr]),
            }
        }
    }

    /// `cache` where the sweeps fill it as [`Composition::cache_usable`] says (the stage's
    /// part of the solver's buffer, one stage's [`crate::Ocp::stage_cache_len`] values).
    fn usable<'c>(&self, cache: Option<&'c [f64]>) -> Option<&'c [f64]> {
        cache.filter(|c| self.cache_usable(c.len()))
    }

    #[allow(clippy::too_many_arguments)]
    pub(super) fn stage_jvp_into(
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
        let d = self.dims;
        if !(self.fits(x, Some(w))
            && self.fits(dir_x, Some(dir_w))
            && aux_target.is_none_or(|z| z.len() == d.nw())
            && lambda_next.len() == d.nx
            && dir_lambda.len() == d.nx
            && dhdx.len() == d.nx
            && residual.len() == d.nw())
        {
            dhdx.fill(f64::NAN);
            residual.fill(f64::NAN);
            return;
        }
        dhdx.fill(0.0);
        residual.fill(0.0);
        let cache = self.usable(cache);
        let Self {
            slots,
            active,
            focus,
            params,
            scratch,
            tangent_scratch,
            ..
        } = self;
        let list = match focus {
            Some(f) => &f.stage,
            None => active,
        };
        let point = StagePoint {
            t,
            x,
            w,
            aux_target,
            lambda_next,
            params,
        };
        let dir = StageDirection {
            x: dir_x,
            w: dir_w,
            lambda: dir_lambda,
        };
        for &i in list.iter() {
            let Some(e) = slots[i].entry.as_ref() else {
                continue;
            };
            entry_stage_jvp(
                e,
                &point,
                &dir,
                [&mut *scratch, &mut *tangent_scratch],
                dhdx,
                residual,
                entry_cache(e, cache),
            );
        }
    }

    pub(super) fn final_costate_jvp_into(
        &mut self,
        t: f64,
        x: &[f64],
        dir_x: &[f64],
        lambda: &mut [f64],
    ) {
        let nx = self.dims.nx;
        if !(x.len() == nx && dir_x.len() == nx && lambda.len() == nx) {
            lambda.fill(f64::NAN);
            return;
        }
        lambda.fill(0.0);
        let Self {
            slots,
            active_final,
            params,
            scratch,
            tangent_scratch,
            ..
        } = self;
        for &i in active_final.iter() {
            let Some(e) = slots[i].entry.as_ref() else {
                continue;
            };
            let p = &params[e.layout.params.clone()];
            let (xs, us) = gather(e, x, None, &mut scratch.x, &mut scratch.u);
            let (dxs, dus) = gather(
                e,
                dir_x,
                None,
                &mut tangent_scratch.x,
                &mut tangent_scratch.u,
            );
            let at = Point { t, x: xs, u: us, p };
            let dir = Tangent { x: dxs, u: dus };
            accumulate(e, lambda, None, &mut scratch.gx, &mut scratch.gu, |out| {
                e.component.final_gradient_jvp(&at, &dir, out.dx)
            });
        }
    }
}

/// Entry `e`'s range of a stage's cache (agents with cached kernels only).
fn entry_cache<'c>(e: &Entry, cache: Option<&'c [f64]>) -> Option<&'c [f64]> {
    if e.stage_cache_len == 0 {
        return None;
    }
    cache.and_then(|c| c.get(e.stage_cache.clone()))
}

/// The primal arguments of one stage.
struct StagePoint<'a> {
    t: f64,
    x: &'a [f64],
    w: &'a [f64],
    aux_target: Option<&'a [f64]>,
    lambda_next: &'a [f64],
    params: &'a [f64],
}

/// The direction of one stage's arguments.
struct StageDirection<'a> {
    x: &'a [f64],
    w: &'a [f64],
    lambda: &'a [f64],
}

/// One component's part of [`crate::Ocp::stage_jvp`]: residuals and their derivatives, the
/// blocks' weights and their derivatives, then the derivative of its stage gradient added
/// into `dhdx` and the control rows of `residual` (its `ceq` rows receive `dceq`).
fn entry_stage_jvp(
    e: &Entry,
    at: &StagePoint<'_>,
    dir: &StageDirection<'_>,
    [s, ts]: [&mut Scratch; 2],
    dhdx: &mut [f64],
    residual: &mut [f64],
    cache: Option<&[f64]>,
) {
    let info = e.info;
    let p = &at.params[e.layout.params.clone()];
    let (xs, us) = gather(e, at.x, Some(at.w), &mut s.x, &mut s.u);
    let (dxs, dus) = gather(e, dir.x, Some(dir.w), &mut ts.x, &mut ts.u);
    let point = Point {
        t: at.t,
        x: xs,
        u: us,
        p,
    };
    let tangent = Tangent { x: dxs, u: dus };
    let (ceq, cin, weight) = (
        &mut s.ceq[..info.n_eq],
        &mut s.cin[..info.n_in],
        &mut s.weight[..info.n_in],
    );
    let (dceq, dcin, dweight) = (
        &mut ts.ceq[..info.n_eq],
        &mut ts.cin[..info.n_in],
        &mut ts.weight[..info.n_in],
    );
    if info.n_eq + info.n_in > 0 {
        e.component.residuals(&point, ceq, cin);
        e.component.residuals_jvp(&point, &tangent, dceq, dcin);
        residual[e.layout.eq.clone()].copy_from_slice(dceq);
        for b in &e.blocks {
            let (rows, aux) = (b.rows.0..b.rows.1, b.aux.0..b.aux.1);
            let target = at.aux_target.map(|z| &z[aux.clone()]);
            let aux_ref = &at.w[aux.clone()];
            // The weights as the stage computes them (the condensed aux values it writes are
            // not differentiated: the aux part of the tangent residual is 0).
            b.handler.stage(
                &cin[rows.clone()],
                aux_ref,
                target,
                &mut weight[rows.clone()],
                &mut residual[aux.clone()],
            );
            residual[aux].fill(0.0);
            let m = b.handler.method();
            for (k, r) in rows.enumerate() {
                let slope = m.block_weight_slope(k, cin[r], aux_ref, target);
                dweight[r] = slope.unwrap_or(f64::NAN) * dcin[r];
            }
        }
    }
    let agent = e.kind() == Kind::Agent;
    let xr = if agent { e.layout.x.clone() } else { 0..0 };
    let m = Multipliers {
        lambda: &at.lambda_next[xr.clone()],
        mu: &at.w[e.layout.eq.clone()],
        weight,
    };
    let dm = Multipliers {
        lambda: &dir.lambda[xr],
        mu: &dir.w[e.layout.eq.clone()],
        weight: dweight,
    };
    accumulate(
        e,
        dhdx,
        Some(residual),
        &mut s.gx,
        &mut s.gu,
        |out| match cache {
            Some(c) => e
                .component
                .stage_gradient_jvp_cached(&point, &m, &tangent, &dm, out, c),
            None => e
                .component
                .stage_gradient_jvp(&point, &m, &tangent, &dm, out),
        },
    );
}
