//! The components' kernels of a [`Composition`] called alone, for benchmarks that separate the
//! time of the generated code from the glue around it (`denmpc bench glue`).
//!
//! [`Kernels`] calls, for one stage, exactly the kernels the composed [`crate::Ocp`] functions
//! call (the bound kernels of generated components, the slice-interface path of hand-written
//! ones), in the same order and on the same global buffers, but without the length checks, the
//! zero fills and the NaN handling of the composed functions: the outputs accumulate across
//! calls. Nothing here is used by the solvers.

use super::Composition;
use super::stage::generic_final_gradient;
use crate::component::StageArgs;

/// Kernel calls one composed function makes (one stage, or the terminal node).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct KernelCalls {
    /// Per [`crate::Ocp::dynamics`]: one per agent.
    pub dynamics: usize,
    /// Per [`crate::Ocp::stage`]: one per component.
    pub stage: usize,
    /// Per [`crate::Ocp::final_costate`]: one per component with a final cost.
    pub final_costate: usize,
}

/// The kernels of a composition without the composed functions' glue ([`Composition::kernels`]).
pub struct Kernels<'a> {
    c: &'a mut Composition,
}

impl Composition {
    /// The components' kernels alone, for benchmarks (see [`Kernels`]).
    pub fn kernels(&mut self) -> Kernels<'_> {
        Kernels { c: self }
    }
}

impl Kernels<'_> {
    /// How many kernel calls each composed function makes at the current layout.
    pub fn calls(&self) -> KernelCalls {
        KernelCalls {
            dynamics: self.c.active_agents.len(),
            stage: self.c.active.len(),
            final_costate: self.c.active_final.len(),
        }
    }

    /// The agents' dynamics kernels into `dx` (lengths as for [`crate::Ocp::dynamics`]).
    pub fn dynamics(&mut self, t: f64, x: &[f64], w: &[f64], dx: &mut [f64]) {
        self.dynamics_into(t, x, w, dx, None);
    }

    /// The agents' caching dynamics kernels, as [`crate::Ocp::dynamics_caching`] calls them
    /// (`cache` of [`crate::Ocp::stage_cache_len`]).
    pub fn dynamics_caching(
        &mut self,
        t: f64,
        x: &[f64],
        w: &[f64],
        dx: &mut [f64],
        cache: &mut [f64],
    ) {
        self.dynamics_into(t, x, w, dx, Some(cache));
    }

    fn dynamics_into(
        &mut self,
        t: f64,
        x: &[f64],
        w: &[f64],
        dx: &mut [f64],
        mut cache: Option<&mut [f64]>,
    ) {
        let c = &*self.c;
        for &i in &c.active_agents {
            let Some(e) = c.slots[i].entry.as_ref() else {
                continue;
            };
            e.dynamics_kernel(t, x, w, &c.params, dx, cache.as_deref_mut());
        }
    }

    /// Every component's stage kernel, accumulating into `dhdx` and `residual` (lengths as
    /// for [`crate::Ocp::stage`]).
    #[allow(clippy::too_many_arguments)]
    pub fn stage(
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

    /// Every component's stage kernel reading `cache`, as [`crate::Ocp::stage_cached`] calls
    /// them.
    #[allow(clippy::too_many_arguments)]
    pub fn stage_cached(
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
        self.stage_into(
            t,
            x,
            w,
            aux_target,
            lambda_next,
            dhdx,
            residual,
            Some(cache),
        );
    }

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
        let Composition {
            slots,
            active,
            params,
            scratch,
            ..
        } = &mut *self.c;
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
        for &i in active.iter() {
            let Some(e) = slots[i].entry.as_ref() else {
                continue;
            };
            e.stage_kernel(&mut a, scratch, cache);
        }
    }

    /// The final-cost gradient kernels, accumulating into `lambda` (lengths as for
    /// [`crate::Ocp::final_costate`]).
    pub fn final_costate(&mut self, t: f64, x: &[f64], lambda: &mut [f64]) {
        let Composition {
            slots,
            active_final,
            params,
            scratch,
            ..
        } = &mut *self.c;
        for &i in active_final.iter() {
            let Some(e) = slots[i].entry.as_ref() else {
                continue;
            };
            if e.bound {
                e.component
                    .final_gradient_bound(&e.binding, t, x, params, lambda);
            } else {
                generic_final_gradient(e, t, x, params, scratch, lambda);
            }
        }
    }
}
