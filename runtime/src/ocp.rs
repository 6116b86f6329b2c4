//! The interface between a discretised optimal control problem and the solvers.
//!
//! Both the modular composition ([`crate::compose`]) and the fixed composition emitted by the
//! `ocp!` macro implement [`Ocp`]; the solvers are generic over it, so the two can be compared on
//! the same scenario.
//!
//! Stage variables. Per horizon stage the solver iterates one vector `w` laid out as
//! `[u (n_u), mu (n_eq), aux (n_aux)]`: the controls of all agents, the multipliers of all
//! equality constraints, and the extra variables of inequality methods that need them (for the
//! auxiliary-variable method two per row: slack `nu` and multiplier `lambda_in`). The stage
//! residual `F_l` has the same length and order: `[dH/du, ceq, aux rows]`.
//!
//! Condensed aux variables. The solvers eliminate the aux variables stage by stage in closed
//! form, like the states and costates of multiple shooting, so that GMRES works on the
//! controls and equality multipliers only ([`Ocp::stage`] with an `aux_target`).

pub use crate::solver::Sweep;

/// Sizes of an [`Ocp`] as the solver sees it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct OcpDims {
    /// Global state dimension (all agents).
    pub nx: usize,
    /// Global control dimension (all agents): the first `nu` entries of a stage vector.
    pub nu: usize,
    /// Equality multipliers: the next `neq` entries.
    pub neq: usize,
    /// Variables of inequality methods (slacks, their multipliers): the last `naux` entries.
    pub naux: usize,
}

impl OcpDims {
    /// Length of one stage vector `w` and of one stage residual `F_l`.
    pub const fn nw(&self) -> usize {
        self.nu + self.neq + self.naux
    }
}

/// The entries a restricted evaluation must get right ([`Ocp::set_focus`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Focus<'a> {
    /// Stage-vector entries (controls, multipliers, aux variables), ascending.
    pub w: &'a [usize],
    /// State entries, ascending.
    pub x: &'a [usize],
}

/// A multi-agent optimal control problem, discretised by the solver.
///
/// All methods write into caller buffers of the lengths given by [`Ocp::dims`] and must neither
/// allocate nor panic nor block. Implementations may keep scratch buffers, hence `&mut self`.
pub trait Ocp {
    /// Current dimensions. They change only when an event is applied.
    fn dims(&self) -> OcpDims;

    /// State derivative `dx = f(t, x, u)`; `w` is a whole stage vector, only its `u` part is read.
    fn dynamics(&mut self, t: f64, x: &[f64], w: &[f64], dx: &mut [f64]);

    /// Terminal costate `lambda = dV/dx (t, x)`.
    fn final_costate(&mut self, t: f64, x: &[f64], lambda: &mut [f64]);

    /// One stage of the optimality conditions at `(t, x, w)` with the costate `lambda_next` of the
    /// following node: writes `dhdx = dH/dx` (length `nx`) and `residual = F_l` (length `nw`).
    ///
    /// With `aux_target = Some(z)` (length `nw`, only its aux part is read) the aux variables
    /// are condensed: from the reference values in the aux part of `w` and the target residual
    /// `z` of the aux rows, each inequality method first computes aux values at which those
    /// rows equal `z` (to first order) at this `(x, u)`, in closed form, and evaluates the
    /// stage there; the aux part of `residual` then receives these condensed aux values instead
    /// of the aux rows. With the aux rows' own residual as target the condensed values are the
    /// reference values. Without aux variables both forms are the same. Rows whose target
    /// entries are NaN are evaluated as without a target (their aux values are data).
    fn stage(
        &mut self,
        t: f64,
        x: &[f64],
        w: &[f64],
        aux_target: Option<&[f64]>,
        lambda_next: &[f64],
        dhdx: &mut [f64],
        residual: &mut [f64],
    );

    /// Values per stage that [`Ocp::dynamics_caching`] leaves for [`Ocp::stage_cached`] (the
    /// elementary-function calls an agent's dynamics and stage kernel share). 0: the cached
    /// pair is the plain one. It changes only when an event is applied.
    fn stage_cache_len(&self) -> usize {
        0
    }

    /// [`Ocp::dynamics`], also storing into `cache` (length [`Ocp::stage_cache_len`]) the values
    /// [`Ocp::stage_cached`] reads at the same point.
    fn dynamics_caching(
        &mut self,
        t: f64,
        x: &[f64],
        w: &[f64],
        dx: &mut [f64],
        cache: &mut [f64],
    ) {
        let _ = cache;
        self.dynamics(t, x, w, dx);
    }

    /// [`Ocp::stage`] reading the values of `cache` instead of computing them. The caller
    /// guarantees that [`Ocp::dynamics_caching`] filled `cache` at the same `t`, `x` and `u`
    /// part of `w`, with no call that changes the problem (events, [`Ocp::set_focus`]) in
    /// between; the sweeps of the solver do so by construction (each stage's buffer is filled
    /// and read within one sweep).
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
        let _ = cache;
        self.stage(t, x, w, aux_target, lambda_next, dhdx, residual);
    }

    /// One of the solver's sweeps over the horizon (the discretised optimality conditions at
    /// all `N` stages, [`crate::solver`]). The default, [`Sweep::run_per_stage`], calls the
    /// per-stage methods above; an implementation may run it with what those check per call
    /// checked once per sweep, with the same results.
    #[inline(always)]
    fn sweep(&mut self, sweep: Sweep<'_>) {
        sweep.run_per_stage(self);
    }

    /// True if the three `*_jvp` methods below give exact directional derivatives: the
    /// solver's exact GMRES operator ([`crate::solver::Derivatives::Exact`]) uses them, and
    /// falls back to forward differences on an update where this is false. It may change
    /// only when an event is applied. The default: false.
    fn has_jvp(&self) -> bool {
        false
    }

    /// Directional derivative of [`Ocp::dynamics`] at `(t, x, w)` along `(dir_x, dir_w)`
    /// into `out` (length `nx`). With `cache`, the values [`Ocp::dynamics_caching`] stored
    /// at this `(t, x, u)` (the caller guarantees it, as for [`Ocp::stage_cached`]) may be
    /// read instead of computed. The default writes NaN.
    #[allow(clippy::too_many_arguments)]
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
        let _ = (t, x, w, dir_x, dir_w, cache);
        out.fill(f64::NAN);
    }

    /// Directional derivative of [`Ocp::stage`] at `(t, x, w, aux_target, lambda_next)`
    /// along `(dir_x, dir_w, dir_lambda)`: `dhdx` and the `u` and `mu` rows of `residual`
    /// receive the derivatives of `dH/dx` and `F_l`. The aux variables are not directions:
    /// with a target they are condensed (their values move with `x` and `u`, and that is
    /// differentiated), the aux part of `residual` is 0. Rows with aux variables need a target
    /// (NaN otherwise). `cache` as for [`Ocp::dynamics_jvp`]. The default writes NaN.
    #[allow(clippy::too_many_arguments)]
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
        let _ = (
            t,
            x,
            w,
            aux_target,
            lambda_next,
            dir_x,
            dir_w,
            dir_lambda,
            cache,
        );
        dhdx.fill(f64::NAN);
        residual.fill(f64::NAN);
    }

    /// Directional derivative of [`Ocp::final_costate`] at `(t, x)` along `dir_x` into
    /// `lambda`. The default writes NaN.
    fn final_costate_jvp(&mut self, t: f64, x: &[f64], dir_x: &[f64], lambda: &mut [f64]) {
        let _ = (t, x, dir_x);
        lambda.fill(f64::NAN);
    }

    /// Sets the `aux` part of `w` in closed form from its `u` part at `(t, x)` (start values of
    /// auxiliary variables, the solver's initialisation). No-op without such variables.
    fn init_aux(&mut self, t: f64, x: &[f64], w: &mut [f64]);

    /// Projects `w` back into the region where the inequality methods are valid after an
    /// explicit update step (auxiliary slacks above their floor). No-op without such variables
    /// (the solver calls it only when [`OcpDims::naux`] is not 0).
    fn project(&self, w: &mut [f64]);

    /// A starting guess for the controls and multipliers of one stage before the zero-horizon
    /// solve (e.g. the desired controls); writes the `u` and `mu` parts of `w`.
    fn initial_guess(&self, w: &mut [f64]);

    /// Restricts the evaluations that follow ([`Ocp::dynamics`], [`Ocp::final_costate`],
    /// [`Ocp::stage`], [`Ocp::init_aux`]) to what determines the `focus` entries: with a
    /// focus set, only the entries `focus.w` of `residual` (and of `w` for `init_aux`) and
    /// `focus.x` of `dx`, `lambda` and `dhdx` need be exact, the others are unspecified.
    /// `None` restores the full evaluation. The solver's event phase uses it for the new
    /// agents' local problem ([`crate::solver::EventStart::Horizon`]) and always clears it
    /// before returning. The default ignores the focus (every evaluation stays full, which is
    /// always exact); an implementation may allocate when a focus is set, not when it is
    /// cleared.
    fn set_focus(&mut self, focus: Option<Focus<'_>>) {
        let _ = focus;
    }
}
