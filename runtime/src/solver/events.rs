//! Events on the solver side: adopting a new layout with a warm start.
//!
//! After a structural event the [`crate::Composition`] reports a [`LayoutMap`] from the old
//! to the new layout. [`Solver::adopt_layout`] then
//!
//! 1. keeps the horizon clock (`T(t)` does not regrow),
//! 2. resizes the workspace if the dimensions changed (the only allocation of the solver after
//!    [`Solver::new`]),
//! 3. carries the staying components' entries of `U`, `Udot` and `X` (states and costates)
//!    over through the map ([`Solver::carry_layout`]),
//! 4. initialises only the new components' stage entries by a local zero-horizon solve:
//!    Newton on their controls and equality multipliers and on their rows of
//!    `F_0(x_0, w, dV/dx(x_0))`, every staying entry of `w_0` fixed; their aux variables in
//!    closed form ([`crate::Ocp::init_aux`]); the result is copied into every stage, their
//!    `Udot` is zero,
//! 5. re-condenses `X = S(U, G_kept, x_0, t)`, where `G_kept` is the continuity residual
//!    `G(U, X, x_0, t)` of the old solution carried through the map, zero for new entries.
//!
//! Because the components' dynamics are agent-local, step 5 reproduces the staying agents'
//! predicted states (to rounding), while their costates take up the terms of new or removed
//! couplings. `G_kept` needs the residual in the *old* layout, i.e. before the composition is
//! changed: call [`Solver::prepare_events`] at the same time `t` before applying the events
//! (without it, `G_kept = 0`: the staying states are then re-simulated from `U`, a small jump
//! for a converged multiple-shooting solution). Parameter events need no solver call: the
//! next update reads the new parameters.

use core::fmt;
use std::time::{Duration, Instant};

use super::condensing::{Grid, Layout, condense, condense_states, residuals};
use super::continuation::{Clock, InitError, Solver, UpdateError, Work};
use super::gmres::{Gmres, GmresInfo, GmresParams, GmresStatus, norm};
use super::init::{InitInfo, InitialGuess, Newton};
use super::settings::{EventPolish, EventRestart, EventStart, Shooting};
use crate::compose::LayoutMap;
use crate::ocp::{Focus, Ocp, OcpDims};

/// The continuity residual saved by [`Solver::prepare_events`].
#[derive(Clone, Debug)]
pub(super) struct EventState {
    /// `G(U, X, x_0, t)` in the layout `saved.dims` (`2 N nx`).
    g: Vec<f64>,
    saved: Option<Saved>,
}

#[derive(Clone, Copy, Debug)]
struct Saved {
    t: f64,
    dims: OcpDims,
    f_norm: f64,
}

impl EventState {
    pub(super) fn new(layout: Layout) -> Self {
        Self {
            g: vec![0.0; layout.nx_total()],
            saved: None,
        }
    }
}

/// Residuals of the solution held before events, from [`Solver::prepare_events`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PreEventInfo {
    /// `||F(U, X, x_0, t)||` in the old layout.
    pub f_norm: f64,
    /// `||G(U, X, x_0, t)||` in the old layout (0 for single shooting).
    pub g_norm: f64,
}

/// Report of [`Solver::adopt_layout`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdoptInfo {
    /// `||F||` before the events (from [`Solver::prepare_events`]; NaN if it was not called).
    pub f_norm_before: f64,
    /// `||F(U, X, x_0, t)||` of the adopted solution in the new layout.
    pub f_norm: f64,
    /// `||G_kept||`, the carried continuity residual used in the re-condensing.
    pub g_norm: f64,
    /// Whether `G_kept` was carried from [`Solver::prepare_events`] (else it is zero).
    pub g_carried: bool,
    /// Unknowns of the local zero-horizon Newton solve (new controls and multipliers).
    pub new_unknowns: usize,
    /// New aux entries set in closed form.
    pub new_aux: usize,
    /// The local Newton solve (zero iterations when nothing is new).
    pub init: InitInfo,
    /// `||F||` of the zero-horizon copy start, before the horizon start
    /// ([`EventStart::Horizon`]) and the refinement
    /// ([`crate::Settings::event_refine_iterations`]); equals `f_norm` without either.
    pub f_norm_unrefined: f64,
    /// The horizon start of the new entries, if it ran ([`EventStart::Horizon`] with new
    /// controls or multipliers).
    pub horizon: Option<NewtonInfo>,
    /// The polish of the whole solution, if it ran ([`crate::Settings::event_polish`]; its
    /// residuals are over every control and multiplier row).
    pub polish: Option<NewtonInfo>,
    /// `||F||` of the adopted solution over the new entries' rows (controls, multipliers and
    /// aux variables of new components, every stage); 0 without new entries.
    pub f_norm_new_rows: f64,
    /// `||F||` of the adopted solution over the staying entries' rows: what the new
    /// components' couplings change for the staying agents, which no start of the new entries
    /// removes.
    pub f_norm_staying_rows: f64,
    /// Accepted Newton iterations of the refinement (0 when off or not improving).
    pub refine_iterations: usize,
    /// Whether the dimensions changed (the workspace was reallocated).
    pub resized: bool,
    /// The solver was cold-initialised in the new layout (zero-horizon solve of everything):
    /// asked for by [`crate::Settings::event_restart`] (the clock restarted at `t`, or kept
    /// for [`EventRestart::KeepHorizon`]), or because the warm start produced a non-finite
    /// value (clock restarted at `t`).
    pub cold: bool,
    /// The cold restart was the fallback of [`EventRestart::Fallback`]: the warm start ran and
    /// left `||F||` above its threshold (both given).
    pub fallback: Option<EventFallback>,
    /// Wall time of the adoption.
    pub elapsed: Duration,
}

/// Why [`EventRestart::Fallback`] restarted cold at an event: the warm solution's `||F||` in
/// the new problem and the threshold it exceeded (or a non-finite `||F||`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EventFallback {
    /// `||F||` the warm start left (structural events: after the start and the polish;
    /// parameter events: the held solution under the new parameters).
    pub f_norm: f64,
    /// [`EventRestart::Fallback`]'s `max_residual`.
    pub max_residual: f64,
}

impl fmt::Display for EventFallback {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "the warm start left ||F|| = {:.3e} above the fallback threshold {:.3e} (EventRestart::Fallback): cold restart, horizon regrowing from zero",
            self.f_norm, self.max_residual
        )
    }
}

/// Report of a Newton-GMRES solve of the event phase: the horizon start of the new entries
/// ([`EventStart::Horizon`]) or the polish ([`crate::Settings::event_polish`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NewtonInfo {
    /// Accepted Newton iterations.
    pub iterations: usize,
    /// GMRES iterations over all Newton iterations (each one evaluation of the local problem).
    pub gmres_iterations: usize,
    /// `||F||` over the rows solved for (the new controls and multipliers, or all of them),
    /// every stage, before.
    pub residual_before: f64,
    /// As `residual_before`, after the horizon start.
    pub residual: f64,
    /// The wall-time budget ([`crate::Settings::event_budget`]) stopped the iteration before
    /// its cap.
    pub budget_exhausted: bool,
    /// Wall time of the horizon start.
    pub elapsed: Duration,
    /// The solve did not lower the whole `||F||` and its result was dropped (the fallback:
    /// the solution before it is kept).
    pub reverted: bool,
}

/// A refused [`Solver::adopt_layout`] or [`Solver::carry_layout`]; the solver is unchanged.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AdoptError {
    /// The solver was never initialised: initialise it in the new layout instead.
    NotInitialized,
    /// The map starts from other dimensions than the solver's.
    MapMismatch {
        /// Dimensions of the solver.
        expected: OcpDims,
        /// `map.old`.
        found: OcpDims,
    },
    /// The OCP's dimensions are not the map's new ones.
    OcpDimsChanged {
        /// `map.new`.
        expected: OcpDims,
        /// Dimensions the OCP reports.
        found: OcpDims,
    },
    /// The map's index vectors do not fit its dimensions.
    InvalidMap,
    /// `x0` has the wrong length for the new layout.
    DimensionMismatch {
        /// Length of the new state.
        expected: usize,
        /// Length passed.
        found: usize,
    },
    /// The measured state or time contains a NaN or an infinity.
    NonFiniteMeasurement,
    /// The new layout has no states or no controls (no agent left): nothing to solve.
    EmptyProblem,
    /// The warm start and the cold initialisation both produced non-finite values.
    NonFiniteResidual,
}

impl fmt::Display for AdoptError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::NotInitialized => f.write_str("layout adoption before initialize"),
            Self::MapMismatch { expected, found } => write!(
                f,
                "layout map starts from {found:?}, the solver has {expected:?}"
            ),
            Self::OcpDimsChanged { expected, found } => write!(
                f,
                "OCP dimensions {found:?} differ from the map's new {expected:?}"
            ),
            Self::InvalidMap => f.write_str("layout map inconsistent with its dimensions"),
            Self::DimensionMismatch { expected, found } => {
                write!(f, "`x0` has length {found}, expected {expected}")
            }
            Self::NonFiniteMeasurement => f.write_str("measured state or time is not finite"),
            Self::EmptyProblem => f.write_str("the new layout has no agent"),
            Self::NonFiniteResidual => {
                f.write_str("warm start and cold initialisation produced non-finite values")
            }
        }
    }
}

impl std::error::Error for AdoptError {}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|e| e.is_finite())
}

impl Solver {
    fn grid_at(&self, t: f64) -> Grid {
        let s = &self.settings;
        Grid {
            t,
            dtau: s.horizon_at(t - self.clock.t0) / s.stages as f64,
        }
    }

    /// A cold restart at `(t, x0)` in the current layout (after a parameter event, say): the
    /// zero-horizon solve of the whole problem copied into every stage, `Udot = 0`. With
    /// `keep_horizon` the horizon clock is kept (the copy spans the current horizon `T(t)`,
    /// [`EventRestart::KeepHorizon`]); otherwise, or before the first initialisation, the
    /// clock restarts at `t` and the horizon regrows from zero ([`EventRestart::Regrow`], the
    /// same as [`Solver::initialize`]). The next update uses [`crate::Settings::dt`] as its
    /// interval. No allocation; errors leave the solver as it was.
    pub fn restart<O: Ocp + ?Sized>(
        &mut self,
        ocp: &mut O,
        t: f64,
        x0: &[f64],
        keep_horizon: bool,
    ) -> Result<InitInfo, InitError> {
        if !(keep_horizon && self.clock.initialized) {
            return self.initialize(ocp, t, x0);
        }
        self.check_input(ocp.dims(), t, x0)?;
        let t0 = self.clock.t0;
        self.reinitialize_or_restore(ocp, t, x0, InitialGuess::Ocp, t0)
    }

    /// Saves `F` and `G` of the held solution at `(t, x0)` in the current layout, for
    /// [`Solver::adopt_layout`] at the same `t` (its `G_kept`). Call it before the composition
    /// is changed. One residual sweep; no allocation; the solution is not changed.
    pub fn prepare_events<O: Ocp + ?Sized>(
        &mut self,
        ocp: &mut O,
        t: f64,
        x0: &[f64],
    ) -> Result<PreEventInfo, UpdateError> {
        if !self.clock.initialized {
            return Err(UpdateError::NotInitialized);
        }
        self.check_input(ocp.dims(), t, x0)?;
        let grid = self.grid_at(t);
        let (d, w, g) = (self.layout, &mut self.work, &mut self.event.g);
        match self.settings.shooting {
            Shooting::Multiple => {
                residuals(
                    ocp,
                    d,
                    grid,
                    &w.u,
                    &w.x,
                    x0,
                    &mut w.fs,
                    g,
                    &mut w.scratch,
                    &mut w.cache,
                );
            }
            Shooting::Single => {
                condense(
                    ocp,
                    d,
                    grid,
                    &w.u,
                    None,
                    None,
                    x0,
                    &mut w.xs,
                    &mut w.fs,
                    &mut w.scratch,
                    &mut w.cache,
                );
                g.fill(0.0);
            }
        }
        let info = PreEventInfo {
            f_norm: norm(&w.fs),
            g_norm: norm(g),
        };
        self.event.saved = Some(Saved {
            t,
            dims: self.dims,
            f_norm: info.f_norm,
        });
        Ok(info)
    }

    fn check_map(&self, map: &LayoutMap) -> Result<(), AdoptError> {
        if !self.clock.initialized {
            return Err(AdoptError::NotInitialized);
        }
        if map.old != self.dims {
            return Err(AdoptError::MapMismatch {
                expected: self.dims,
                found: map.old,
            });
        }
        let (old, new) = (map.old, map.new);
        let fits = |v: &[Option<usize>], len, bound| {
            v.len() == len && v.iter().flatten().all(|&k| k < bound)
        };
        // Controls map to controls: the carried `control` vector relies on it.
        let u_to_u = map.w[..new.nu.min(map.w.len())]
            .iter()
            .flatten()
            .all(|&k| k < old.nu);
        if !(fits(&map.x, new.nx, old.nx) && fits(&map.w, new.nw(), old.nw()) && u_to_u) {
            return Err(AdoptError::InvalidMap);
        }
        if new.nx == 0 || new.nu == 0 {
            return Err(AdoptError::EmptyProblem);
        }
        Ok(())
    }

    /// Step 3 of [`Solver::adopt_layout`] alone: resizes the workspace to `map.new` and carries
    /// the staying entries of `U`, `Udot`, `X` and the last control over (bitwise); new entries
    /// are zero. The result is not a consistent solution until the new entries are initialised
    /// and `X` is re-condensed; use it to inspect the carry, otherwise call
    /// [`Solver::adopt_layout`]. Allocates when the dimensions change.
    pub fn carry_layout(&mut self, map: &LayoutMap) -> Result<(), AdoptError> {
        self.check_map(map)?;
        let _ = self.carry(map);
        Ok(())
    }

    /// Returns what it replaced, for [`Carried::restore`].
    fn carry(&mut self, map: &LayoutMap) -> Carried {
        let (old, new) = (map.old, map.new);
        let layout = Layout::new(new, self.settings.stages);
        let mut work = Work::new(new, layout);
        let src = &self.work;
        map.carry_w(&src.u, &mut work.u, 0.0);
        map.carry_w(&src.udot, &mut work.udot, 0.0);
        let (ho, hn) = (self.layout.n * old.nx, layout.n * new.nx);
        let carry_x = |a: &[f64], b: &mut [f64]| {
            map.carry_x(&a[..ho], &mut b[..hn], 0.0);
            map.carry_x(&a[ho..], &mut b[hn..], 0.0);
        };
        carry_x(&src.x, &mut work.x);
        for (c, k) in work.control.iter_mut().zip(&map.w) {
            *c = k.and_then(|k| src.control.get(k).copied()).unwrap_or(0.0);
        }
        let mut g = vec![0.0; layout.nx_total()];
        let saved = self.event.saved;
        match self.event.saved {
            Some(s) if s.dims == old => {
                carry_x(&self.event.g, &mut g);
                self.event.saved = Some(Saved { dims: new, ..s });
            }
            _ => self.event.saved = None,
        }
        let event_g = std::mem::replace(&mut self.event.g, g);
        work.backup();
        let mut carried = Carried {
            work: std::mem::replace(&mut self.work, work),
            event_g,
            event_saved: saved,
            solvers: None,
            dims: old,
            layout: self.layout,
            clock: self.clock,
            f_norm: self.f_norm,
        };
        if new != old {
            let n = layout.nr_total();
            let kmax = self.settings.kmax.min(n);
            // GMRES's workspace is scratch: reshaped in place, not replaced.
            carried.solvers = Some((
                (self.gmres.dim(), self.gmres.capacity()),
                self.gmres_params,
                std::mem::replace(
                    &mut self.newton,
                    Newton::new(new.nx, new.nu, new.neq, new.nw()),
                ),
            ));
            // One allocation for the update's shape and the horizon start's (the new rows
            // alone, `HORIZON_KMAX`), the larger basis first.
            let fresh = map.w.iter().filter(|k| k.is_none()).count();
            let horizon_dim = layout.n * fresh;
            let horizon_kmax = horizon_dim.clamp(1, HORIZON_KMAX);
            let horizon = matches!(self.settings.event_start,
                EventStart::Horizon { iterations } if iterations > 0 && fresh > 0);
            if horizon && (horizon_kmax + 1) * horizon_dim > (kmax + 1) * n {
                self.gmres.reserve(horizon_dim, horizon_kmax);
            }
            self.gmres.reshape(n, kmax);
            self.gmres_params.kmax = kmax;
        }
        self.dims = new;
        self.layout = layout;
        carried
    }

    /// Adopts the layout `map.new` of `ocp` after structural events, with a warm start
    ///: carries the staying entries ([`Solver::carry_layout`]), initialises
    /// the new components' stage entries by a local zero-horizon solve (Newton on their controls
    /// and multipliers with every staying entry fixed, their aux variables in closed form),
    /// copies them into every stage (their `Udot` is zero), and re-condenses
    /// `X = S(U, G_kept, x0, t)`. `t` and `x0` are the time and the measured state (new layout)
    /// of the update that follows; the horizon clock is kept. Call [`Solver::prepare_events`] at the same `t` before changing the composition to
    /// carry the continuity residual.
    ///
    /// If the warm start yields a non-finite value, the solver is cold-initialised in the new
    /// layout (`cold` in the info). Errors leave the solver unchanged (then it no longer fits
    /// the changed OCP: re-create and initialise it). Allocates (events may); updates between
    /// events do not.
    pub fn adopt_layout<O: Ocp + ?Sized>(
        &mut self,
        ocp: &mut O,
        map: &LayoutMap,
        t: f64,
        x0: &[f64],
    ) -> Result<AdoptInfo, AdoptError> {
        let start = Instant::now();
        self.check_map(map)?;
        let found = ocp.dims();
        if found != map.new {
            return Err(AdoptError::OcpDimsChanged {
                expected: map.new,
                found,
            });
        }
        if x0.len() != map.new.nx {
            return Err(AdoptError::DimensionMismatch {
                expected: map.new.nx,
                found: x0.len(),
            });
        }
        if !t.is_finite() || !finite(x0) {
            return Err(AdoptError::NonFiniteMeasurement);
        }
        let prepared = self.event.saved.filter(|s| s.t == t && s.dims == map.old);
        let resized = map.old != map.new;
        let before = self.carry(map);
        self.fit_stage_cache(ocp);
        if prepared.is_none() {
            self.event.g.fill(0.0);
        }
        let restart = self.settings.event_restart;
        let mut warm = match restart {
            EventRestart::Never | EventRestart::Fallback { .. } => self.warm_start(ocp, map, t, x0),
            EventRestart::Regrow | EventRestart::KeepHorizon => None,
        };
        let mut fallback = None;
        if let (EventRestart::Fallback { max_residual }, Some(w)) = (restart, &warm)
            && (w.f_norm.is_nan() || w.f_norm > max_residual)
        {
            fallback = Some(EventFallback {
                f_norm: w.f_norm,
                max_residual,
            });
            warm = None;
        }
        let g_norm = norm(&self.event.g);
        self.event.saved = None;
        let mut info = AdoptInfo {
            f_norm_before: prepared.map_or(f64::NAN, |s| s.f_norm),
            f_norm: f64::NAN,
            g_norm,
            g_carried: prepared.is_some(),
            new_unknowns: 0,
            new_aux: 0,
            init: InitInfo {
                iterations: 0,
                residual: 0.0,
                converged: true,
            },
            f_norm_unrefined: f64::NAN,
            horizon: None,
            polish: None,
            f_norm_new_rows: 0.0,
            f_norm_staying_rows: f64::NAN,
            refine_iterations: 0,
            resized,
            cold: false,
            fallback,
            elapsed: Duration::ZERO,
        };
        match warm {
            Some(w) => {
                info.init = w.init;
                info.f_norm = w.f_norm;
                info.f_norm_unrefined = w.f_norm_unrefined;
                info.horizon = w.horizon;
                info.polish = w.polish;
                info.refine_iterations = w.refine_iterations;
                info.new_unknowns = w.unknowns;
                info.new_aux = w.aux;
            }
            None => match self.reinitialize_with(
                ocp,
                t,
                x0,
                InitialGuess::Ocp,
                match restart {
                    EventRestart::KeepHorizon => t - self.clock.t0,
                    _ => 0.0,
                },
            ) {
                Some((init, f_norm)) => {
                    if restart != EventRestart::KeepHorizon {
                        self.clock.t0 = t;
                    }
                    self.clock.t_prev = None;
                    info.init = init;
                    info.f_norm = f_norm;
                    info.f_norm_unrefined = f_norm;
                    info.g_norm = 0.0;
                    info.cold = true;
                }
                None => {
                    before.restore(self);
                    return Err(AdoptError::NonFiniteResidual);
                }
            },
        }
        self.f_norm = info.f_norm;
        let nw = self.layout.nw;
        let (mut fresh, mut staying) = (0.0, 0.0);
        for fl in self.work.f0.chunks_exact(nw) {
            for (v, k) in fl.iter().zip(&map.w) {
                match (k, info.cold) {
                    (None, false) => fresh += v * v,
                    _ => staying += v * v,
                }
            }
        }
        info.f_norm_new_rows = f64::sqrt(fresh);
        info.f_norm_staying_rows = f64::sqrt(staying);
        self.work.backup();
        info.elapsed = start.elapsed();
        Ok(info)
    }

    /// Steps 4 and 5 after [`Solver::carry`]: the local zero-horizon solve of the new entries,
    /// the re-condensing, the horizon start and the refinement. Returns the reports, or `None`
    /// on a non-finite value. The OCP's focus is cleared on every path.
    fn warm_start<O: Ocp + ?Sized>(
        &mut self,
        ocp: &mut O,
        map: &LayoutMap,
        t: f64,
        x0: &[f64],
    ) -> Option<Warm> {
        let warm = self.warm_start_focused(ocp, map, t, x0);
        ocp.set_focus(None);
        warm
    }

    fn warm_start_focused<O: Ocp + ?Sized>(
        &mut self,
        ocp: &mut O,
        map: &LayoutMap,
        t: f64,
        x0: &[f64],
    ) -> Option<Warm> {
        let d = self.dims;
        let (nw, m) = (d.nw(), d.nu + d.neq);
        let fresh = |k: &usize| map.w[*k].is_none();
        let rows: Vec<usize> = (0..m).filter(fresh).collect();
        let aux: Vec<usize> = (m..nw).filter(fresh).collect();
        // The new agents' states (the map gives none of them an old entry).
        let states: Vec<usize> = (0..d.nx).filter(|&k| map.x[k].is_none()).collect();
        let focus_w: Vec<usize> = (0..nw).filter(fresh).collect();
        let focus = Focus {
            w: &focus_w,
            x: &states,
        };
        let s = self.settings;
        if !focus_w.is_empty() {
            ocp.set_focus(Some(focus));
        }
        let newton = &mut self.newton;
        let work = &mut self.work;
        newton.w.copy_from_slice(&work.u[..nw]);
        // Start values of the new entries as in a full initialisation.
        let guess = &mut work.us[..nw];
        guess.fill(0.0);
        ocp.initial_guess(guess);
        for &k in &rows {
            newton.w[k] = guess[k];
        }
        let init = newton
            .solve_subset(ocp, t, x0, &rows, &aux, s.init_max_iterations, s.init_tol)
            .ok()?;
        guess.copy_from_slice(&newton.w);
        ocp.project(guess);
        for &k in &aux {
            newton.w[k] = guess[k];
        }
        for wl in work.u.chunks_exact_mut(nw) {
            for &k in rows.iter().chain(&aux) {
                wl[k] = newton.w[k];
            }
        }
        ocp.set_focus(None);
        self.recondense(ocp, t, x0);
        let work = &self.work;
        let f_norm_unrefined = norm(&work.f0);
        if !(f_norm_unrefined.is_finite() && work.solution_is_finite()) {
            return None;
        }
        let deadline = Deadline::after(s.event_budget());
        let horizon = match s.event_start {
            EventStart::Horizon { iterations } if iterations > 0 && !rows.is_empty() => {
                ocp.set_focus(Some(focus));
                // The new aux variables iterated with the controls and multipliers (their
                // rows solved too), not condensed: the condensed local problem is not the one
                // the update solves, and its solution can be worse on the whole F.
                let with_aux: Vec<usize> = rows.iter().chain(&aux).copied().collect();
                let set = Unknowns {
                    rows: &with_aux,
                    aux: &[],
                    states: &states,
                };
                let saved = self.work.u.clone();
                let mut h = self.newton_solve(
                    ocp,
                    set,
                    t,
                    x0,
                    iterations,
                    HORIZON_KMAX,
                    deadline,
                    Accuracy::EVENT,
                );
                ocp.set_focus(None);
                if h.iterations > 0 {
                    h.reverted = !self.keep_if_better(ocp, t, x0, &saved, f_norm_unrefined)?;
                }
                Some(h)
            }
            _ => None,
        };
        let polish = match s.event_polish {
            EventPolish { iterations, kmax } if iterations > 0 && kmax > 0 => {
                let all: Vec<usize> = (0..m).collect();
                let all_aux: Vec<usize> = (m..nw).collect();
                let all_states: Vec<usize> = (0..d.nx).collect();
                let set = Unknowns {
                    rows: &all,
                    aux: &all_aux,
                    states: &all_states,
                };
                let saved = self.work.u.clone();
                let before = norm(&self.work.f0);
                let mut p =
                    self.newton_solve(ocp, set, t, x0, iterations, kmax, deadline, Accuracy::EVENT);
                if p.iterations > 0 {
                    p.reverted = !self.keep_if_better(ocp, t, x0, &saved, before)?;
                    let work = &mut self.work;
                    work.control.copy_from_slice(&work.u[..d.nu]);
                }
                Some(p)
            }
            _ => None,
        };
        let refine_iterations = if s.event_refine_iterations > 0 && !rows.is_empty() {
            self.refine(ocp, &rows, &aux, t, x0, s.event_refine_iterations)
        } else {
            0
        };
        let work = &mut self.work;
        for &k in rows.iter().filter(|&&k| k < d.nu) {
            work.control[k] = work.u[k];
        }
        Some(Warm {
            init,
            f_norm: norm(&work.f0),
            f_norm_unrefined,
            horizon,
            polish,
            refine_iterations,
            unknowns: rows.len(),
            aux: aux.len(),
        })
    }

    /// Solves the optimality conditions at time `t` and measured state `x0` (the next
    /// update's) to `||F|| <= tol`: damped Newton-GMRES on every control and multiplier of
    /// every stage, GMRES to the relative tolerance `rtol` or `kmax` iterations, the states and
    /// costates condensed with the continuity met (`X = S(U, 0, x0, t)`), the aux variables in
    /// closed form, at most `iterations` Newton iterations. Kept only if it lowers `||F||`.
    /// Returns the iterations' record and the whole `||F||` after, `None` before
    /// initialisation or on a non-finite result (the solution is then the one before).
    ///
    /// For reference runs and offline checks (the closed loop solved exactly at every step, to
    /// compare the continuation against); it allocates and has no time budget, so it does not
    /// belong in a control loop. Do not call it between [`Solver::prepare_events`] and
    /// [`Solver::adopt_layout`] (it clears the carried continuity residual).
    #[allow(clippy::too_many_arguments)]
    pub fn solve_at<O: Ocp + ?Sized>(
        &mut self,
        ocp: &mut O,
        t: f64,
        x0: &[f64],
        iterations: usize,
        kmax: usize,
        rtol: f64,
        tol: f64,
    ) -> Option<(NewtonInfo, f64)> {
        if !self.clock.initialized || ocp.dims() != self.dims || x0.len() != self.dims.nx {
            return None;
        }
        let d = self.layout;
        self.event.g.fill(0.0);
        self.event.saved = None;
        self.recondense(ocp, t, x0);
        let before = norm(&self.work.f0);
        if !before.is_finite() {
            return None;
        }
        let all: Vec<usize> = (0..d.nr).collect();
        let all_aux: Vec<usize> = (d.nr..d.nw).collect();
        let all_states: Vec<usize> = (0..d.nx).collect();
        let set = Unknowns {
            rows: &all,
            aux: &all_aux,
            states: &all_states,
        };
        let accuracy = Accuracy { rtol, tol };
        // The local residual condenses the aux variables at the current reference, which a
        // converged local solve moves; the whole `F` (aux rows included) decides, so the solve
        // restarts from the new reference while it lowers the whole `||F||`.
        let mut info: Option<NewtonInfo> = None;
        let mut f_norm = before;
        let mut left = iterations;
        while left > 0 && f_norm > tol {
            let saved = self.work.u.clone();
            let mut round =
                self.newton_solve(ocp, set, t, x0, left, kmax, Deadline(None), accuracy);
            let kept = self.keep_if_better(ocp, t, x0, &saved, f_norm)?;
            round.reverted = !kept;
            left = left.saturating_sub(round.iterations.max(1));
            info = Some(match info {
                None => round,
                Some(acc) => NewtonInfo {
                    iterations: acc.iterations + round.iterations,
                    gmres_iterations: acc.gmres_iterations + round.gmres_iterations,
                    residual: round.residual,
                    elapsed: acc.elapsed + round.elapsed,
                    reverted: round.reverted,
                    ..acc
                },
            });
            if !kept {
                break;
            }
            f_norm = norm(&self.work.f0);
        }
        let work = &mut self.work;
        work.control.copy_from_slice(&work.u[..self.dims.nu]);
        let info = info.unwrap_or(NewtonInfo {
            iterations: 0,
            gmres_iterations: 0,
            residual_before: before,
            residual: before,
            budget_exhausted: false,
            elapsed: Duration::ZERO,
            reverted: false,
        });
        Some((info, norm(&work.f0)))
    }

    /// `X = S(U, G_kept, x0, t)` and `F` into the workspace (full evaluation).
    fn recondense<O: Ocp + ?Sized>(&mut self, ocp: &mut O, t: f64, x0: &[f64]) {
        let grid = self.grid_at(t);
        let z = match self.settings.shooting {
            Shooting::Multiple => Some(&self.event.g[..]),
            Shooting::Single => None,
        };
        let work = &mut self.work;
        condense(
            ocp,
            self.layout,
            grid,
            &work.u,
            z,
            None,
            x0,
            &mut work.x,
            &mut work.f0,
            &mut work.scratch,
            &mut work.cache,
        );
    }

    /// The fallback of the event solves: re-condenses at the solved `U` and keeps it if the
    /// whole `||F||` is below `before` (that of `saved`); else restores `saved` and its
    /// condensing. The local residual of a solve is not the whole `F` (the held entries of
    /// `X`, the condensed aux variables), so a local decrease may be a global increase.
    /// Returns whether it kept the solve, `None` on a non-finite result.
    fn keep_if_better<O: Ocp + ?Sized>(
        &mut self,
        ocp: &mut O,
        t: f64,
        x0: &[f64],
        saved: &[f64],
        before: f64,
    ) -> Option<bool> {
        self.recondense(ocp, t, x0);
        let after = norm(&self.work.f0);
        let kept = after.is_finite() && self.work.solution_is_finite() && after < before;
        if !kept {
            self.work.u.copy_from_slice(saved);
            self.recondense(ocp, t, x0);
            if !(norm(&self.work.f0).is_finite() && self.work.solution_is_finite()) {
                return None;
            }
        }
        Some(kept)
    }

    /// Damped Newton-GMRES on the stage entries `set.rows` of every stage (the horizon start:
    /// the new controls and multipliers; the polish: all of them), residual their rows of
    /// `F(U, S(U, G_kept))` with only the states (and costates) `set.states` condensed and
    /// every other entry of `X` held; the aux variables `set.aux` condensed in closed form at
    /// every evaluation (aux rows' target 0) and taken over as reference values after each
    /// accepted step. Jacobian products by forward differences; GMRES to
    /// [`HORIZON_RTOL`] or `kmax` iterations. Stops at `iterations`, at a non-decreasing
    /// residual, or before an iteration predicted to end past `deadline`. Writes the result
    /// into `U`; the caller re-condenses ([`Solver::keep_if_better`]). Allocates (events
    /// only).
    #[allow(clippy::too_many_arguments)]
    fn newton_solve<O: Ocp + ?Sized>(
        &mut self,
        ocp: &mut O,
        set: Unknowns<'_>,
        t: f64,
        x0: &[f64],
        iterations: usize,
        kmax: usize,
        deadline: Deadline,
        accuracy: Accuracy,
    ) -> NewtonInfo {
        let start = Instant::now();
        let d = self.layout;
        let Unknowns { rows, aux, states } = set;
        let (m, dim) = (rows.len(), d.n * rows.len());
        let z = match self.settings.shooting {
            Shooting::Multiple => Some(self.event.g.clone()),
            Shooting::Single => None,
        };
        let z_aux = (!aux.is_empty()).then(|| vec![0.0; d.nu_total()]);
        let mut local = HorizonLocal {
            d,
            grid: self.grid_at(t),
            z: z.as_deref(),
            z_aux: z_aux.as_deref(),
            rows,
            aux,
            states,
            x0,
            u: self.work.u.clone(),
            x: self.work.x.clone(),
            f: vec![0.0; d.nu_total()],
            scratch: vec![0.0; d.nx],
            dx: vec![0.0; d.nx],
            tmp: vec![0.0; d.nw],
        };
        let mut v: Vec<f64> = (0..dim)
            .map(|j| self.work.u[(j / m) * d.nw + rows[j % m]])
            .collect();
        let mut r = vec![0.0; dim];
        let began = Instant::now();
        local.eval(ocp, &v, &mut r);
        let eval_time = began.elapsed();
        let mut rn = norm(&r);
        let mut info = NewtonInfo {
            iterations: 0,
            gmres_iterations: 0,
            residual_before: rn,
            residual: rn,
            budget_exhausted: false,
            elapsed: Duration::ZERO,
            reverted: false,
        };
        let kmax = dim.min(kmax).max(1);
        // The update's GMRES workspace is scratch between updates and fits the polish (every
        // row); the horizon start (the new rows alone) borrows its memory in another shape.
        let update_shape = (self.gmres.dim(), self.gmres.capacity());
        if !(update_shape.0 == dim && update_shape.1 >= kmax) {
            self.gmres.reshape(dim, kmax);
        }
        let gmres = &mut self.gmres;
        let params = GmresParams {
            rtol: accuracy.rtol,
            atol: 0.0,
            kmax,
            ..GmresParams::default()
        };
        let (mut b, mut dv) = (vec![0.0; dim], vec![0.0; dim]);
        let (mut vt, mut rt) = (vec![0.0; dim], vec![0.0; dim]);
        let mut accepted_u = local.u.clone();
        // An iteration: GMRES (kmax evaluations) and the line search (one, usually).
        let mut predicted = eval_time * (kmax as u32 + 1);
        let mut kept_aux = Vec::new();
        for _ in 0..iterations {
            if !rn.is_finite() || rn <= accuracy.tol {
                break;
            }
            if deadline.passed_after(predicted) {
                info.budget_exhausted = true;
                break;
            }
            let began = Instant::now();
            let rn_start = rn;
            let eval = |vt: &[f64], out: &mut [f64]| local.eval(ocp, vt, out);
            match newton_direction(gmres, &params, &v, &r, &mut b, &mut dv, &mut vt, eval) {
                Some(g) => info.gmres_iterations += g.iterations,
                None => break,
            }
            let mut accepted = false;
            let mut alpha = 1.0;
            for _ in 0..HORIZON_BACKTRACKS {
                for ((p, vi), di) in vt.iter_mut().zip(&v).zip(&dv) {
                    *p = vi + alpha * di;
                }
                local.eval(ocp, &vt, &mut rt);
                let n = norm(&rt);
                if n.is_finite() && n < (1.0 - 1e-4 * alpha) * rn {
                    v.copy_from_slice(&vt);
                    r.copy_from_slice(&rt);
                    rn = n;
                    accepted = true;
                    break;
                }
                alpha *= 0.5;
            }
            if !accepted {
                break;
            }
            // The condensed aux values of the accepted point become the reference values, if
            // that does not undo the step's decrease.
            if local.take_aux(ocp, &mut kept_aux) {
                local.eval(ocp, &v, &mut r);
                let n = norm(&r);
                if n.is_finite() && n < rn_start {
                    rn = n;
                } else {
                    local.restore_aux(&kept_aux);
                    local.eval(ocp, &v, &mut r);
                    rn = norm(&r);
                }
            }
            if !(rn.is_finite() && finite(&local.u)) {
                break;
            }
            accepted_u.copy_from_slice(&local.u);
            info.iterations += 1;
            info.residual = rn;
            predicted = began.elapsed();
        }
        // A converged local solve leaves the aux rows of the whole F at the condensing's
        // second-order error; the solves to a tolerance take the condensed aux values over once
        // more (the caller keeps the result only if the whole ||F|| falls).
        let settled = accuracy.tol > 0.0 && rn.is_finite() && {
            local.eval(ocp, &v, &mut r);
            local.take_aux(ocp, &mut kept_aux) && finite(&local.u)
        };
        if settled {
            accepted_u.copy_from_slice(&local.u);
        }
        if info.iterations > 0 || settled {
            self.work.u.copy_from_slice(&accepted_u);
        }
        self.gmres.reshape(update_shape.0, update_shape.1);
        info.elapsed = start.elapsed();
        info
    }

    /// The optional refinement ([`crate::Settings::event_refine_iterations`]): damped
    /// Newton-GMRES on every new stage entry (`rows`: controls and multipliers, `aux`: slacks
    /// and their multipliers, started from the closed form) of every stage, with their rows of
    /// `F(U, S(U, G_kept, x0, t), x0, t)` as residual and every staying entry fixed; the aux
    /// entries are projected ([`Ocp::project`]) after every step so that the slacks stay on
    /// the physical branch. Kept only if the whole `||F||` decreases; returns the accepted
    /// iterations. Allocates (events only).
    fn refine<O: Ocp + ?Sized>(
        &mut self,
        ocp: &mut O,
        rows: &[usize],
        aux: &[usize],
        t: f64,
        x0: &[f64],
        iterations: usize,
    ) -> usize {
        let d = self.layout;
        let idx: Vec<usize> = rows.iter().chain(aux).copied().collect();
        let (m, dim) = (idx.len(), d.n * idx.len());
        let g = match self.settings.shooting {
            Shooting::Multiple => Some(self.event.g.clone()),
            Shooting::Single => None,
        };
        let mut local = Local {
            d,
            grid: self.grid_at(t),
            z: g.as_deref(),
            idx: &idx,
            aux,
            x0,
            u: self.work.u.clone(),
            x: self.work.x.clone(),
            f: self.work.f0.clone(),
            scratch: vec![0.0; d.nx],
            tmp: vec![0.0; d.nw],
        };
        let mut v: Vec<f64> = (0..dim)
            .map(|j| self.work.u[(j / m) * d.nw + idx[j % m]])
            .collect();
        let mut r = vec![0.0; dim];
        local.eval(ocp, &mut v, &mut r);
        let mut rn = norm(&r);
        let kmax = dim.min(40);
        let mut gmres = Gmres::new(dim, kmax);
        let params = GmresParams {
            rtol: 1e-4,
            atol: 0.0,
            kmax,
            ..GmresParams::default()
        };
        let mut b = vec![0.0; dim];
        let mut dv = vec![0.0; dim];
        let mut vt = vec![0.0; dim];
        let mut rt = vec![0.0; dim];
        let mut done = 0;
        for _ in 0..iterations {
            if !rn.is_finite() || rn == 0.0 {
                break;
            }
            // Without the projection: the Jacobian of the smooth residual.
            let eval = |vt: &[f64], out: &mut [f64]| local.eval_raw(ocp, vt, out);
            if newton_direction(&mut gmres, &params, &v, &r, &mut b, &mut dv, &mut vt, eval)
                .is_none()
            {
                break;
            }
            let mut accepted = false;
            let mut alpha = 1.0;
            for _ in 0..12 {
                for ((p, vi), di) in vt.iter_mut().zip(&v).zip(&dv) {
                    *p = vi + alpha * di;
                }
                local.eval(ocp, &mut vt, &mut rt);
                let n = norm(&rt);
                if n.is_finite() && n < (1.0 - 1e-4 * alpha) * rn {
                    v.copy_from_slice(&vt);
                    r.copy_from_slice(&rt);
                    rn = n;
                    accepted = true;
                    break;
                }
                alpha *= 0.5;
            }
            if !accepted {
                break;
            }
            done += 1;
        }
        if done == 0 {
            return 0;
        }
        local.eval(ocp, &mut v, &mut r);
        let better = norm(&local.f) < norm(&self.work.f0);
        if !(better && finite(&local.u) && finite(&local.x)) {
            return 0;
        }
        let w = &mut self.work;
        w.u.copy_from_slice(&local.u);
        w.x.copy_from_slice(&local.x);
        w.f0.copy_from_slice(&local.f);
        done
    }
}

/// What [`Solver::carry`] replaced: the solver before the carry, restored when the warm
/// start and the cold initialisation both fail (moved, not copied: the event phase stays
/// short).
struct Carried {
    work: Work,
    event_g: Vec<f64>,
    event_saved: Option<Saved>,
    /// GMRES's shape (dimension, capacity), its parameters and the Newton buffers, if the
    /// dimensions changed.
    solvers: Option<((usize, usize), GmresParams, Newton)>,
    dims: OcpDims,
    layout: Layout,
    clock: Clock,
    f_norm: f64,
}

impl Carried {
    fn restore(self, s: &mut Solver) {
        s.work = self.work;
        s.event.g = self.event_g;
        s.event.saved = self.event_saved;
        if let Some(((n, kmax), params, newton)) = self.solvers {
            s.gmres.reshape(n, kmax);
            s.gmres_params = params;
            s.newton = newton;
        }
        s.dims = self.dims;
        s.layout = self.layout;
        s.clock = self.clock;
        s.f_norm = self.f_norm;
    }
}

/// Result of the warm start.
struct Warm {
    init: InitInfo,
    f_norm: f64,
    f_norm_unrefined: f64,
    horizon: Option<NewtonInfo>,
    polish: Option<NewtonInfo>,
    refine_iterations: usize,
    unknowns: usize,
    aux: usize,
}

/// GMRES iterations per Newton iteration of the horizon start, at most.
const HORIZON_KMAX: usize = 30;
/// Relative GMRES tolerance of the horizon start's Newton steps.
const HORIZON_RTOL: f64 = 1e-3;

/// How far [`Solver::newton_solve`] solves: GMRES's relative tolerance per Newton iteration and
/// the residual at which the iteration stops.
#[derive(Clone, Copy, Debug)]
struct Accuracy {
    rtol: f64,
    tol: f64,
}

impl Accuracy {
    /// The event solves: a rough linear solve, Newton until no further decrease.
    const EVENT: Self = Self {
        rtol: HORIZON_RTOL,
        tol: 0.0,
    };
}

/// The unknowns of [`Solver::newton_solve`]: stage entries with their rows, condensed aux
/// entries, condensed states.
#[derive(Clone, Copy)]
struct Unknowns<'a> {
    rows: &'a [usize],
    aux: &'a [usize],
    states: &'a [usize],
}

/// When the event phase's Newton solves must have ended ([`crate::Settings::event_budget`]).
#[derive(Clone, Copy, Debug)]
struct Deadline(Option<Instant>);

impl Deadline {
    /// `budget` seconds from now (none if infinite or not representable).
    fn after(budget: f64) -> Self {
        Self(
            Duration::try_from_secs_f64(budget)
                .ok()
                .and_then(|b| Instant::now().checked_add(b)),
        )
    }

    /// Whether a piece of work taking `work` would end past the deadline.
    fn passed_after(&self, work: Duration) -> bool {
        self.0.is_some_and(|d| Instant::now() + work > d)
    }
}
/// Step halvings of the horizon start's line search.
const HORIZON_BACKTRACKS: usize = 8;

/// The residual of the horizon start: a trial `U` with the new controls and multipliers `v`,
/// only the new agents' states and costates condensed.
struct HorizonLocal<'a> {
    d: Layout,
    grid: Grid,
    z: Option<&'a [f64]>,
    /// Aux rows' targets (zeros), if there are new aux variables.
    z_aux: Option<&'a [f64]>,
    rows: &'a [usize],
    aux: &'a [usize],
    states: &'a [usize],
    x0: &'a [f64],
    u: Vec<f64>,
    x: Vec<f64>,
    f: Vec<f64>,
    scratch: Vec<f64>,
    dx: Vec<f64>,
    tmp: Vec<f64>,
}

impl HorizonLocal<'_> {
    /// `r` = the rows `rows` of every stage of `F` with the new entries `v`.
    fn eval<O: Ocp + ?Sized>(&mut self, ocp: &mut O, v: &[f64], r: &mut [f64]) {
        let (nw, m) = (self.d.nw, self.rows.len());
        for (l, wl) in self.u.chunks_exact_mut(nw).enumerate() {
            for (i, &k) in self.rows.iter().enumerate() {
                wl[k] = v[l * m + i];
            }
        }
        condense_states(
            ocp,
            self.d,
            self.grid,
            &self.u,
            self.z,
            self.z_aux,
            self.x0,
            self.states,
            &mut self.x,
            &mut self.f,
            &mut self.scratch,
            &mut self.dx,
        );
        for (l, fl) in self.f.chunks_exact(nw).enumerate() {
            for (i, &k) in self.rows.iter().enumerate() {
                r[l * m + i] = fl[k];
            }
        }
    }

    /// The new aux entries of `U` moved towards the condensed values of the last evaluation,
    /// stage by stage, by the largest step of 1, 1/2, 1/4, ... (at most
    /// [`HORIZON_BACKTRACKS`] halvings, else none) that [`Ocp::project`] leaves unchanged: a
    /// full step to a condensed slack outside its method's domain would be clipped to the
    /// boundary, where the aux multipliers' closed form blows up. `keep` receives the entries
    /// before, for [`HorizonLocal::restore_aux`]. Returns whether there were any.
    fn take_aux<O: Ocp + ?Sized>(&mut self, ocp: &mut O, keep: &mut Vec<f64>) -> bool {
        if self.z_aux.is_none() {
            return false;
        }
        let nw = self.d.nw;
        keep.clear();
        for (wl, fl) in self.u.chunks_exact_mut(nw).zip(self.f.chunks_exact(nw)) {
            keep.extend(self.aux.iter().map(|&k| wl[k]));
            let mut theta = 1.0;
            for _ in 0..=HORIZON_BACKTRACKS {
                self.tmp.copy_from_slice(wl);
                for &k in self.aux {
                    self.tmp[k] = wl[k] + theta * (fl[k] - wl[k]);
                }
                let trial: Vec<f64> = self.aux.iter().map(|&k| self.tmp[k]).collect();
                ocp.project(&mut self.tmp);
                if self
                    .aux
                    .iter()
                    .zip(&trial)
                    .all(|(&k, v)| self.tmp[k].to_bits() == v.to_bits())
                {
                    for &k in self.aux {
                        wl[k] = self.tmp[k];
                    }
                    break;
                }
                theta *= 0.5;
            }
        }
        true
    }

    /// Undoes [`HorizonLocal::take_aux`] with its `keep`.
    fn restore_aux(&mut self, keep: &[f64]) {
        let (nw, a) = (self.d.nw, self.aux.len());
        for (wl, kl) in self.u.chunks_exact_mut(nw).zip(keep.chunks_exact(a.max(1))) {
            for (&k, &v) in self.aux.iter().zip(kl) {
                wl[k] = v;
            }
        }
    }
}

/// The residual of the refinement: a trial `U` with the new entries `v`, condensed.
struct Local<'a> {
    d: Layout,
    grid: Grid,
    z: Option<&'a [f64]>,
    /// New stage entries (unknowns and residual rows), per stage.
    idx: &'a [usize],
    /// The new aux entries among them (projected).
    aux: &'a [usize],
    x0: &'a [f64],
    u: Vec<f64>,
    x: Vec<f64>,
    f: Vec<f64>,
    scratch: Vec<f64>,
    tmp: Vec<f64>,
}

impl Local<'_> {
    /// Projects the new aux entries of `v` (slacks above their floor), then [`Local::eval_raw`].
    fn eval<O: Ocp + ?Sized>(&mut self, ocp: &mut O, v: &mut [f64], r: &mut [f64]) {
        let (nw, m) = (self.d.nw, self.idx.len());
        self.scatter(v);
        for (l, wl) in self.u.chunks_exact_mut(nw).enumerate() {
            self.tmp.copy_from_slice(wl);
            ocp.project(&mut self.tmp);
            for &k in self.aux {
                wl[k] = self.tmp[k];
            }
            for (i, &k) in self.idx.iter().enumerate() {
                v[l * m + i] = wl[k];
            }
        }
        self.eval_raw(ocp, v, r);
    }

    fn scatter(&mut self, v: &[f64]) {
        let (nw, m) = (self.d.nw, self.idx.len());
        for (l, wl) in self.u.chunks_exact_mut(nw).enumerate() {
            for (i, &k) in self.idx.iter().enumerate() {
                wl[k] = v[l * m + i];
            }
        }
    }

    /// `r` = the new rows of `F(U, S(U, G_kept))` with the new entries `v`, stage after stage.
    fn eval_raw<O: Ocp + ?Sized>(&mut self, ocp: &mut O, v: &[f64], r: &mut [f64]) {
        let (nw, m) = (self.d.nw, self.idx.len());
        self.scatter(v);
        condense(
            ocp,
            self.d,
            self.grid,
            &self.u,
            self.z,
            None,
            self.x0,
            &mut self.x,
            &mut self.f,
            &mut self.scratch,
            // Uncached: an event solve, not worth a buffer per local problem.
            &mut [],
        );
        for (l, fl) in self.f.chunks_exact(nw).enumerate() {
            for (i, &k) in self.idx.iter().enumerate() {
                r[l * m + i] = fl[k];
            }
        }
    }
}

/// Solves `J dv = -r` by GMRES from `dv = 0`, `J` applied as forward differences of `eval` at
/// `v` (residual `r`) along the GMRES basis, step `sqrt(eps) max(1, |v|_inf)`. `b` and `vt` are
/// scratch of `v`'s length. `None` when GMRES fails or meets a non-finite value.
#[allow(clippy::too_many_arguments)]
fn newton_direction(
    gmres: &mut Gmres,
    params: &GmresParams,
    v: &[f64],
    r: &[f64],
    b: &mut [f64],
    dv: &mut [f64],
    vt: &mut [f64],
    mut eval: impl FnMut(&[f64], &mut [f64]),
) -> Option<GmresInfo> {
    for (bi, ri) in b.iter_mut().zip(r) {
        *bi = -ri;
    }
    dv.fill(0.0);
    let scale = v.iter().fold(1.0f64, |a, x| a.max(x.abs()));
    let h = f64::EPSILON.sqrt() * scale;
    let mut op = |dir: &[f64], out: &mut [f64]| {
        for ((p, vi), di) in vt.iter_mut().zip(v).zip(dir) {
            *p = vi + h * di;
        }
        eval(vt, out);
        for (o, ri) in out.iter_mut().zip(r) {
            *o = (*o - ri) / h;
        }
    };
    match gmres.solve(&mut op, b, dv, params) {
        Ok(g) if g.status != GmresStatus::NonFinite => Some(g),
        _ => None,
    }
}
