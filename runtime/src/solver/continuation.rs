//! The continuation solver: CMSC/GMRES (multiple shooting) and C/GMRES (single shooting).

use core::fmt;
use std::time::{Duration, Instant};

use super::condensing::{Grid, Layout, condense, residuals, tangent};
use super::events::EventState;
use super::gmres::{Gmres, GmresInfo, GmresParams, GmresStatus, norm};
use super::init::{InitInfo, InitialGuess, Newton};
use super::settings::{Derivatives, Settings, SettingsError, Shooting, Warning};
use crate::num::Num;
use crate::ocp::{Ocp, OcpDims};

/// What went wrong inside an update that the solver recovered from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Failure {
    /// `F` or `G` at the update's entry was NaN or infinite.
    NonFiniteResidual,
    /// `||F||` at the update's entry exceeded [`Settings::max_residual`] (divergence).
    ResidualTooLarge,
    /// The continuation step produced a NaN or infinity in `Udot`, `U` or `X`.
    NonFiniteStep,
    /// The interval since the previous update exceeded [`Settings::max_interval`]: the held
    /// prediction no longer covers the present, so the solver re-initialised.
    IntervalTooLong,
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::NonFiniteResidual => "non-finite optimality residual",
            Self::ResidualTooLarge => "optimality residual above max_residual",
            Self::NonFiniteStep => "non-finite continuation step",
            Self::IntervalTooLong => "interval since the previous update above max_interval",
        })
    }
}

/// Outcome of one [`Solver::update`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// GMRES met its tolerance; `U` was advanced.
    Converged,
    /// GMRES stopped at `kmax` without meeting `rtol` (normal for small `kmax`); `U` was advanced.
    MaxIterations,
    /// GMRES hit a happy breakdown (exact solution in the Krylov space); `U` was advanced.
    Breakdown,
    /// The update failed (`cause`); `U`, `X`, `Udot` were rolled back to the update's entry and,
    /// if `reinitialized`, replaced by a fresh zero-horizon initialisation at this measurement
    /// (horizon clock restarted); otherwise the rolled-back solution is kept.
    Recovered {
        /// What failed.
        cause: Failure,
        /// Whether the re-initialisation succeeded.
        reinitialized: bool,
    },
}

/// Report of one [`Solver::update`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UpdateInfo {
    /// `||F(U, X, x_0, t)||`: the optimality residual of the solution held on entry, `U(t)`, at
    /// the measured state (the quantity of the reference tables). After a recovery: that of
    /// the re-initialised solution, or the failed entry value if re-initialisation failed.
    pub f_norm: f64,
    /// `||G(U, X, x_0, t)||` on entry (always 0 for single shooting).
    pub g_norm: f64,
    /// GMRES iterations done (0 if GMRES did not run).
    pub gmres_iterations: usize,
    /// GMRES residual `||b - A Udot||` (NaN if GMRES did not run).
    pub gmres_residual: f64,
    /// Outcome.
    pub status: Status,
    /// Interval `dt` used for the explicit step.
    pub dt: f64,
    /// Wall time of the update.
    pub elapsed: Duration,
}

/// An update that was refused; the solver state is unchanged.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum UpdateError {
    /// [`Solver::update`] before a successful [`Solver::initialize`].
    NotInitialized,
    /// The measured state or time contains a NaN or an infinity.
    NonFiniteMeasurement,
    /// A measured state entry beyond [`Settings::max_state`] (a sensor fault, not a state).
    ImplausibleState {
        /// Entry of the state vector.
        index: usize,
        /// Its value.
        value: f64,
        /// The limit.
        limit: f64,
    },
    /// A vector argument has the wrong length.
    DimensionMismatch {
        /// Which argument.
        what: &'static str,
        /// Length the solver was built for.
        expected: usize,
        /// Length passed.
        found: usize,
    },
    /// The OCP's dimensions differ from those the solver was built for.
    OcpDimsChanged {
        /// Dimensions the solver was built for.
        expected: OcpDims,
        /// Dimensions the OCP reports now.
        found: OcpDims,
    },
    /// `t` does not advance past the previous update (or lies before the initialisation).
    TimeNotIncreasing {
        /// Time passed.
        t: f64,
        /// Time of the previous update (or of the initialisation).
        previous: f64,
    },
}

impl fmt::Display for UpdateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::NotInitialized => f.write_str("solver update before initialize"),
            Self::NonFiniteMeasurement => f.write_str("measured state or time is not finite"),
            Self::ImplausibleState {
                index,
                value,
                limit,
            } => write!(
                f,
                "measured state entry {index} is {}, beyond the plausible magnitude {} (max_state)",
                Num(value),
                Num(limit)
            ),
            Self::DimensionMismatch {
                what,
                expected,
                found,
            } => write!(f, "`{what}` has length {found}, expected {expected}"),
            Self::OcpDimsChanged { expected, found } => {
                write!(
                    f,
                    "OCP dimensions {found:?} differ from the solver's {expected:?}"
                )
            }
            Self::TimeNotIncreasing { t, previous } => {
                write!(f, "time {} does not advance past {}", Num(t), Num(previous))
            }
        }
    }
}

impl std::error::Error for UpdateError {}

/// An initialisation that failed; the solver keeps its previous state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum InitError {
    /// The measured state or time contains a NaN or an infinity.
    NonFiniteMeasurement,
    /// The OCP produced a NaN or an infinity during the zero-horizon solve or the condensing.
    NonFiniteResidual,
    /// The initial guess contains a NaN or an infinity.
    NonFiniteGuess,
    /// A measured state entry beyond [`Settings::max_state`].
    ImplausibleState {
        /// Entry of the state vector.
        index: usize,
        /// Its value.
        value: f64,
        /// The limit.
        limit: f64,
    },
    /// `t0` is so large that `f64` cannot resolve the update interval at it (`t0 + dt` is
    /// not `dt` later): pass times relative to a recent origin.
    TimeResolution {
        /// The start time.
        t0: f64,
        /// The update interval [`Settings::dt`].
        dt: f64,
    },
    /// A vector argument has the wrong length.
    DimensionMismatch {
        /// Which argument.
        what: &'static str,
        /// Length the solver was built for.
        expected: usize,
        /// Length passed.
        found: usize,
    },
    /// The OCP's dimensions differ from those the solver was built for.
    OcpDimsChanged {
        /// Dimensions the solver was built for.
        expected: OcpDims,
        /// Dimensions the OCP reports now.
        found: OcpDims,
    },
}

impl fmt::Display for InitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::NonFiniteMeasurement => f.write_str("initial state or time is not finite"),
            Self::NonFiniteResidual => {
                f.write_str("the OCP produced a non-finite value during initialisation")
            }
            Self::NonFiniteGuess => f.write_str("the initial guess is not finite"),
            Self::ImplausibleState {
                index,
                value,
                limit,
            } => write!(
                f,
                "initial state entry {index} is {}, beyond the plausible magnitude {} (max_state)",
                Num(value),
                Num(limit)
            ),
            Self::TimeResolution { t0, dt } => write!(
                f,
                "start time {} cannot resolve the update interval {} in f64: pass times relative to a recent origin",
                Num(t0),
                Num(dt)
            ),
            Self::DimensionMismatch {
                what,
                expected,
                found,
            } => write!(f, "`{what}` has length {found}, expected {expected}"),
            Self::OcpDimsChanged { expected, found } => {
                write!(
                    f,
                    "OCP dimensions {found:?} differ from the solver's {expected:?}"
                )
            }
        }
    }
}

impl std::error::Error for InitError {}

/// A measurement every entry point rejects before touching any state.
#[derive(Clone, Copy, Debug)]
pub(super) enum Rejected {
    NonFinite,
    Implausible {
        index: usize,
        value: f64,
        limit: f64,
    },
    Length {
        expected: usize,
        found: usize,
    },
    Dims {
        expected: OcpDims,
        found: OcpDims,
    },
}

impl From<Rejected> for UpdateError {
    fn from(r: Rejected) -> Self {
        match r {
            Rejected::NonFinite => Self::NonFiniteMeasurement,
            Rejected::Implausible {
                index,
                value,
                limit,
            } => Self::ImplausibleState {
                index,
                value,
                limit,
            },
            Rejected::Length { expected, found } => Self::DimensionMismatch {
                what: "x0",
                expected,
                found,
            },
            Rejected::Dims { expected, found } => Self::OcpDimsChanged { expected, found },
        }
    }
}

impl From<Rejected> for InitError {
    fn from(r: Rejected) -> Self {
        match r {
            Rejected::NonFinite => Self::NonFiniteMeasurement,
            Rejected::Implausible {
                index,
                value,
                limit,
            } => Self::ImplausibleState {
                index,
                value,
                limit,
            },
            Rejected::Length { expected, found } => Self::DimensionMismatch {
                what: "x0",
                expected,
                found,
            },
            Rejected::Dims { expected, found } => Self::OcpDimsChanged { expected, found },
        }
    }
}

/// A prepared copy's workspace for [`Solver::probe_residuals`] and siblings.
struct Probe<'a> {
    work: &'a mut Work,
    multiple: bool,
    condensed: bool,
}

/// All vectors of the solver, allocated by [`Solver::new`] (and anew when an event changes the
/// dimensions, [`Solver::adopt_layout`]). Lengths: `N nw` for the `U`
/// family, `2 N nx` for the `X` family (see [`super::condensing`] for the layout).
#[derive(Clone, Debug)]
pub(super) struct Work {
    pub(super) u: Vec<f64>,
    pub(super) udot: Vec<f64>,
    pub(super) x: Vec<f64>,
    // Last good solution (the entry of the running update), for rollback.
    pub(super) u_good: Vec<f64>,
    pub(super) udot_good: Vec<f64>,
    pub(super) x_good: Vec<f64>,
    pub(super) control_good: Vec<f64>,
    /// `u_0` of `U` on entry of the last update (length `nu`).
    pub(super) control: Vec<f64>,
    /// `F(U, X, x_0, t)`.
    pub(super) f0: Vec<f64>,
    /// `F' = F(U, S(U, Z', x_0', t'), x_0', t')`.
    pub(super) fp: Vec<f64>,
    /// GMRES right-hand side (reduced: `N nr`).
    pub(super) b: Vec<f64>,
    /// The reduced `Udot`, GMRES's unknown (`N nr`).
    pub(super) ur: Vec<f64>,
    /// `Z'_a = (1 - h zeta) E_a`: the aux rows' target residuals (`N nw`, aux entries read).
    pub(super) za: Vec<f64>,
    /// `F` of a condensation along a direction (the GMRES operator's, then the final one's,
    /// whose aux part holds the condensed aux values).
    pub(super) fs: Vec<f64>,
    /// `U + h v`.
    pub(super) us: Vec<f64>,
    /// `G` on entry, then `Z' = (1 - h zeta) G`.
    pub(super) z: Vec<f64>,
    /// Scratch `X` of the condensing.
    pub(super) xs: Vec<f64>,
    pub(super) x0p: Vec<f64>,
    pub(super) xdot: Vec<f64>,
    pub(super) scratch: Vec<f64>,
    /// The tangent of `X` of the exact operator ([`Derivatives::Exact`]).
    pub(super) xt: Vec<f64>,
    /// `nx` zeros: the tangent of the measured state, which does not move with `U`.
    pub(super) zeros: Vec<f64>,
    /// The values each stage's dynamics leave for its stage kernel within one sweep
    /// (`N` [`Ocp::stage_cache_len`]; empty: uncached kernels), see [`Solver::for_ocp`].
    pub(super) cache: Vec<f64>,
}

impl Work {
    pub(super) fn new(dims: OcpDims, d: Layout) -> Self {
        let (nu, nx, nr) = (d.nu_total(), d.nx_total(), d.nr_total());
        let v = |n| vec![0.0; n];
        Self {
            u: v(nu),
            udot: v(nu),
            x: v(nx),
            u_good: v(nu),
            udot_good: v(nu),
            x_good: v(nx),
            control_good: v(dims.nu),
            control: v(dims.nu),
            f0: v(nu),
            fp: v(nu),
            b: v(nr),
            ur: v(nr),
            za: v(nu),
            fs: v(nu),
            us: v(nu),
            z: v(nx),
            xs: v(nx),
            x0p: v(d.nx),
            xdot: v(d.nx),
            scratch: v(d.nx),
            xt: v(nx),
            zeros: v(d.nx),
            cache: Vec::new(),
        }
    }

    pub(super) fn backup(&mut self) {
        self.u_good.copy_from_slice(&self.u);
        self.udot_good.copy_from_slice(&self.udot);
        self.x_good.copy_from_slice(&self.x);
        self.control_good.copy_from_slice(&self.control);
    }

    pub(super) fn restore(&mut self) {
        self.u.copy_from_slice(&self.u_good);
        self.udot.copy_from_slice(&self.udot_good);
        self.x.copy_from_slice(&self.x_good);
        self.control.copy_from_slice(&self.control_good);
    }

    /// `F` and, for multiple shooting, `G` at the update's entry into `f0` and `z` (single
    /// shooting condenses `X` into `x` instead and leaves `z` alone).
    fn entry_residuals<O: Ocp + ?Sized>(
        &mut self,
        ocp: &mut O,
        d: Layout,
        grid: Grid,
        x0: &[f64],
        multiple: bool,
    ) {
        let w = self;
        if multiple {
            residuals(
                ocp,
                d,
                grid,
                &w.u,
                &w.x,
                x0,
                &mut w.f0,
                &mut w.z,
                &mut w.scratch,
                &mut w.cache,
            );
        } else {
            condense(
                ocp,
                d,
                grid,
                &w.u,
                None,
                None,
                x0,
                &mut w.x,
                &mut w.f0,
                &mut w.scratch,
                &mut w.cache,
            );
        }
    }

    /// The condensing's targets at `t + h` from the entry residuals: `Z' = c G` and, with aux
    /// variables (`condensed`), `Z'_a = c E_a`, where `c = 1 - h zeta`.
    fn scale_targets(&mut self, c: f64, condensed: bool) {
        self.z.iter_mut().for_each(|e| *e *= c);
        if condensed {
            for (a, f) in self.za.iter_mut().zip(self.f0.iter()) {
                *a = c * f;
            }
        }
    }

    pub(super) fn solution_is_finite(&self) -> bool {
        // Without early exit (the common case is all finite), so that it vectorises.
        [&self.u, &self.udot, &self.x]
            .iter()
            .all(|v| !v.iter().fold(false, |bad, e| bad | !e.is_finite()))
    }
}

/// Horizon clock: `t0` of the initialisation and the time of the last update.
#[derive(Clone, Copy, Debug)]
pub(super) struct Clock {
    pub(super) initialized: bool,
    pub(super) t0: f64,
    pub(super) t_prev: Option<f64>,
}

/// Measurements of one continuation step.
struct Step {
    f_norm: f64,
    g_norm: f64,
    gmres: Option<GmresInfo>,
}

// The reduced vectors of GMRES hold the leading `nr` entries of every stage (controls and
// equality multipliers); with `nr == nw` (no aux variables) they are the whole vectors.

/// `out` = the reduced part of `full` (`N nw` -> `N nr`).
fn gather(d: Layout, full: &[f64], out: &mut [f64]) {
    if d.nr == d.nw {
        out.copy_from_slice(full);
        return;
    }
    for (o, f) in out.chunks_exact_mut(d.nr).zip(full.chunks_exact(d.nw)) {
        o.copy_from_slice(&f[..d.nr]);
    }
}

/// The reduced part of `full` set from `reduced` (`N nr` -> `N nw`, aux entries kept).
fn scatter(d: Layout, reduced: &[f64], full: &mut [f64]) {
    if d.nr == d.nw {
        full.copy_from_slice(reduced);
        return;
    }
    for (f, r) in full.chunks_exact_mut(d.nw).zip(reduced.chunks_exact(d.nr)) {
        f[..d.nr].copy_from_slice(r);
    }
}

/// `out` = the reduced part of `a - b`.
fn gather_difference(d: Layout, a: &[f64], b: &[f64], out: &mut [f64]) {
    for ((o, a), b) in out
        .chunks_exact_mut(d.nr)
        .zip(a.chunks_exact(d.nw))
        .zip(b.chunks_exact(d.nw))
    {
        for ((o, a), b) in o.iter_mut().zip(a).zip(b) {
            *o = a - b;
        }
    }
}

/// `us = u + h v` on the reduced entries (`v` reduced), the aux entries of `u` unchanged (they
/// are the reference values of the condensing).
fn displace(d: Layout, u: &[f64], h: f64, v: &[f64], us: &mut [f64]) {
    if d.nr == d.nw {
        // No aux entries: one flat pass (stage-wise loops of a few entries cost ~4x more).
        for ((s, ui), vi) in us.iter_mut().zip(u).zip(v) {
            *s = ui + h * vi;
        }
        return;
    }
    for ((s, ul), vl) in us
        .chunks_exact_mut(d.nw)
        .zip(u.chunks_exact(d.nw))
        .zip(v.chunks_exact(d.nr))
    {
        for ((s, ui), vi) in s.iter_mut().zip(ul).zip(vl) {
            *s = ui + h * vi;
        }
        s[d.nr..].copy_from_slice(&ul[d.nr..]);
    }
}

/// The continuation NMPC solver: CMSC/GMRES or C/GMRES on an [`Ocp`].
///
/// Unknowns: `U = (w_0, .., w_{N-1})`, for multiple shooting also `X = (x_1, lambda_1, ..,
/// x_N, lambda_N)` (stored as `[x_1..x_N | lambda_1..lambda_N]`), and the rate `Udot` (the
/// GMRES warm start). Each [`Solver::update`] at the measured `x_0(t)` computes, with
/// `h` = [`Settings::fd_step`], `x_0' = x_0 + h f(x_0, u_0)`, `t' = t + h`,
/// `Z' = (1 - h zeta) G(U, X, x_0, t)`, `F' = F(U, S(U, Z', x_0', t'), x_0', t')`:
///
/// ```text
/// b     = (1 - h zeta) F(U, X, x_0, t) - F'
/// A v   = F(U + h v, S(U + h v, Z', x_0', t'), x_0', t') - F'
/// A Udot = b                          (matrix-free GMRES, warm start: previous Udot)
/// X    <- X + (dt/h) (S(U + h Udot, Z', x_0', t') - X)
/// U    <- U + dt Udot,   then Ocp::project on every stage
/// ```
///
/// The auxiliary variables of inequality methods are condensed like `X`: their rows' residual
/// `E_a` on entry gets the target `Z'_a = (1 - h zeta) E_a`, every `S` above evaluates each
/// stage at the aux values meeting it in closed form ([`Ocp::stage`]), GMRES solves for the
/// controls and equality multipliers of `Udot` only ([`Solver::gmres_dimension`]), and the aux
/// part of `Udot` is the difference quotient of the condensed aux values along it.
///
/// Single shooting drops `X` from the iteration (`X = S(U, 0, x_0, t)`, `Z' = 0`). Horizon
/// `T(t) = T_f (1 - exp(-alpha (t - t_0)))`, stages `dtau = T / N`, nodes `tau_l = t + l dtau`
/// (absolute time is passed to the [`Ocp`]).
///
/// Timing: the control to apply over `[t, t + dt]` is `u_0` of `U` on entry of the update at
/// `t` ([`Solver::control`]); the update leaves `U(t + dt)`. `update` never allocates, locks,
/// does I/O or panics (the [`Ocp`] implementation must not either).
#[derive(Clone, Debug)]
pub struct Solver {
    pub(super) settings: Settings,
    pub(super) warnings: Vec<Warning>,
    pub(super) dims: OcpDims,
    pub(super) layout: Layout,
    pub(super) gmres: Gmres,
    pub(super) gmres_params: GmresParams,
    pub(super) newton: Newton,
    pub(super) work: Work,
    pub(super) clock: Clock,
    pub(super) f_norm: f64,
    /// Residuals saved before events ([`Solver::prepare_events`]).
    pub(super) event: EventState,
}

impl Solver {
    /// Validates `settings` and allocates every buffer for an OCP of dimensions `dims`. The
    /// warnings of [`Settings::validate`] are kept in [`Solver::warnings`].
    pub fn new(dims: OcpDims, settings: Settings) -> Result<Self, SettingsError> {
        let warnings = settings.validate()?;
        let layout = Layout::new(dims, settings.stages);
        let n = layout.nr_total();
        // Exact arithmetic exhausts the Krylov space after n iterations.
        let kmax = settings.kmax.min(n);
        Ok(Self {
            gmres: Gmres::new(n, kmax),
            gmres_params: GmresParams {
                rtol: settings.rtol,
                atol: settings.atol,
                kmax,
                ..GmresParams::default()
            },
            newton: Newton::new(dims.nx, dims.nu, dims.neq, dims.nw()),
            work: Work::new(dims, layout),
            event: EventState::new(layout),
            clock: Clock {
                initialized: false,
                t0: 0.0,
                t_prev: None,
            },
            settings,
            warnings,
            dims,
            layout,
            f_norm: f64::NAN,
        })
    }

    /// [`Solver::new`] for `ocp`, with the buffer in which each stage's dynamics leave the
    /// values its stage kernel shares with them ([`Ocp::stage_cache_len`]: the sines and
    /// cosines of a generated agent) for the same sweep, so that the stage kernels do not
    /// compute them again. [`Solver::adopt_layout`] resizes it; a solver from [`Solver::new`]
    /// has none and calls the uncached kernels (the same results).
    pub fn for_ocp<O: Ocp + ?Sized>(ocp: &O, settings: Settings) -> Result<Self, SettingsError> {
        let mut solver = Self::new(ocp.dims(), settings)?;
        solver.fit_stage_cache(ocp);
        Ok(solver)
    }

    /// Sizes the sweep cache for `ocp` (allocates when its length changes).
    pub(super) fn fit_stage_cache<O: Ocp + ?Sized>(&mut self, ocp: &O) {
        let len = self.layout.n * ocp.stage_cache_len();
        self.work.cache.clear();
        self.work.cache.resize(len, 0.0);
    }

    /// The checks of every entry point on `(dims of the OCP, t, x0)`, in the order dims,
    /// length, finiteness, plausibility ([`Settings::max_state`]).
    pub(super) fn check_input(&self, found: OcpDims, t: f64, x0: &[f64]) -> Result<(), Rejected> {
        if found != self.dims {
            return Err(Rejected::Dims {
                expected: self.dims,
                found,
            });
        }
        if x0.len() != self.dims.nx {
            return Err(Rejected::Length {
                expected: self.dims.nx,
                found: x0.len(),
            });
        }
        if !t.is_finite() || !x0.iter().all(|v| v.is_finite()) {
            return Err(Rejected::NonFinite);
        }
        let limit = self.settings.max_state;
        if let Some(index) = x0.iter().position(|v| v.abs() > limit) {
            return Err(Rejected::Implausible {
                index,
                value: x0[index],
                limit,
            });
        }
        Ok(())
    }

    /// Zero-horizon initialisation at `(t0, x0)`: Newton on the `u` and `mu`
    /// rows of `F_0(x_0, w, dV/dx(x_0)) = 0` from [`Ocp::initial_guess`], the aux part of `w`
    /// set in closed form by [`Ocp::init_aux`] in every evaluation; then `w_l = w` for all
    /// stages, `X = S(U, 0, x_0, t_0)`, `Udot = 0`, and the horizon clock starts at `t0`.
    /// [`Solver::initialize_with`] starts from other guesses.
    ///
    /// Does not allocate. A Newton solve that does not reach [`Settings::init_tol`] still
    /// initialises the solver (`converged == false` in the info); errors leave the solver as it
    /// was.
    pub fn initialize<O: Ocp + ?Sized>(
        &mut self,
        ocp: &mut O,
        t0: f64,
        x0: &[f64],
    ) -> Result<InitInfo, InitError> {
        self.initialize_with(ocp, t0, x0, InitialGuess::Ocp)
    }

    /// [`Solver::initialize`] from `guess`: the OCP's guess, given controls for every stage
    /// (refined by the zero-horizon solve unless [`Settings::init_max_iterations`] is 0), or a
    /// whole control trajectory used as it is. Recoveries inside later updates re-initialise
    /// from the OCP's guess. A guess of the wrong length or with non-finite entries is refused
    /// ([`InitError::DimensionMismatch`] with `what: "guess"`, [`InitError::NonFiniteGuess`]).
    pub fn initialize_with<O: Ocp + ?Sized>(
        &mut self,
        ocp: &mut O,
        t0: f64,
        x0: &[f64],
        guess: InitialGuess<'_>,
    ) -> Result<InitInfo, InitError> {
        self.check_input(ocp.dims(), t0, x0)?;
        let dt = self.settings.dt;
        if ((t0 + dt) - t0 - dt).abs() > 1e-6 * dt {
            return Err(InitError::TimeResolution { t0, dt });
        }
        let expected = match guess {
            InitialGuess::Ocp => None,
            InitialGuess::Controls(c) => Some((c, self.dims.nu)),
            InitialGuess::Trajectory(c) => Some((c, self.dims.nu * self.layout.n)),
        };
        if let Some((c, expected)) = expected {
            if c.len() != expected {
                return Err(InitError::DimensionMismatch {
                    what: "guess",
                    expected,
                    found: c.len(),
                });
            }
            if !c.iter().all(|v| v.is_finite()) {
                return Err(InitError::NonFiniteGuess);
            }
        }
        self.reinitialize_or_restore(ocp, t0, x0, guess, t0)
    }

    /// [`Solver::reinitialize_with`] at `t` with the horizon grown since `t0`, adopted with the
    /// clock restarted at `t0`; when it yields a non-finite residual the solution is restored.
    pub(super) fn reinitialize_or_restore<O: Ocp + ?Sized>(
        &mut self,
        ocp: &mut O,
        t: f64,
        x0: &[f64],
        guess: InitialGuess<'_>,
        t0: f64,
    ) -> Result<InitInfo, InitError> {
        self.work.backup();
        match self.reinitialize_with(ocp, t, x0, guess, t - t0) {
            Some((info, f_norm)) => {
                self.f_norm = f_norm;
                self.clock = Clock {
                    initialized: true,
                    t0,
                    t_prev: None,
                };
                Ok(info)
            }
            None => {
                self.work.restore();
                Err(InitError::NonFiniteResidual)
            }
        }
    }

    /// The zero-horizon solve and the derived `U`, `X`, `Udot`, control for a horizon clock
    /// started at `t`, from the OCP's guess. Returns the Newton info and `||F||`, or `None` on a
    /// non-finite value (then `U`, `X`, `Udot` may be clobbered; the caller restores them).
    pub(super) fn reinitialize<O: Ocp + ?Sized>(
        &mut self,
        ocp: &mut O,
        t: f64,
        x0: &[f64],
    ) -> Option<(InitInfo, f64)> {
        self.reinitialize_with(ocp, t, x0, InitialGuess::Ocp, 0.0)
    }

    /// As [`Solver::reinitialize`] from `guess`, with `X` condensed on the grid of the horizon
    /// `T(since)` (`since = 0` for a clock started at `t`).
    pub(super) fn reinitialize_with<O: Ocp + ?Sized>(
        &mut self,
        ocp: &mut O,
        t: f64,
        x0: &[f64],
        guess: InitialGuess<'_>,
        since: f64,
    ) -> Option<(InitInfo, f64)> {
        let s = &self.settings;
        let d = self.layout;
        let grid = Grid {
            t,
            dtau: s.horizon_at(since) / s.stages as f64,
        };
        let work = &mut self.work;
        let info = match guess {
            InitialGuess::Ocp | InitialGuess::Controls(_) => {
                let controls = match guess {
                    InitialGuess::Controls(c) => Some(c),
                    _ => None,
                };
                let info = self
                    .newton
                    .solve(ocp, t, x0, controls, s.init_max_iterations, s.init_tol)
                    .ok()?;
                let w = &mut self.newton.w;
                ocp.project(w);
                for wl in work.u.chunks_exact_mut(d.nw) {
                    wl.copy_from_slice(w);
                }
                info
            }
            InitialGuess::Trajectory(controls) => {
                // Controls as given, multipliers zero, aux variables in closed form at the
                // states the trajectory predicts on the initial grid.
                let nu = self.dims.nu;
                let (x, dx) = (&mut work.x0p, &mut work.xdot);
                x.copy_from_slice(x0);
                for (l, (wl, ul)) in work
                    .u
                    .chunks_exact_mut(d.nw)
                    .zip(controls.chunks_exact(nu))
                    .enumerate()
                {
                    wl.fill(0.0);
                    wl[..nu].copy_from_slice(ul);
                    ocp.init_aux(grid.tau(l), x, wl);
                    ocp.project(wl);
                    ocp.dynamics(grid.tau(l), x, wl, dx);
                    for (xi, v) in x.iter_mut().zip(dx.iter()) {
                        *xi += grid.dtau * v;
                    }
                }
                InitInfo {
                    iterations: 0,
                    residual: f64::NAN,
                    converged: false,
                }
            }
        };
        work.udot.fill(0.0);
        condense(
            ocp,
            d,
            grid,
            &work.u,
            None,
            None,
            x0,
            &mut work.x,
            &mut work.f0,
            &mut work.scratch,
            &mut work.cache,
        );
        work.control.copy_from_slice(&work.u[..self.dims.nu]);
        let f_norm = norm(&work.f0);
        (f_norm.is_finite() && work.solution_is_finite()).then_some((info, f_norm))
    }

    /// One control update at absolute time `t` with the measured state `x0`.
    ///
    /// Afterwards [`Solver::control`] is the input to apply over `[t, t + dt]` (`u_0` of `U` on
    /// entry) and the solver holds `U(t + dt)`. `dt` is `t` minus the previous update's time,
    /// or [`Settings::dt`] for the first update after [`Solver::initialize`].
    ///
    /// Refused (state unchanged): before initialisation, wrong `x0` length or OCP dimensions,
    /// non-finite `t` or `x0`, `t` not advancing. Non-finite values or `||F||` above
    /// [`Settings::max_residual`] inside the update are recovered from (see
    /// [`Status::Recovered`]). Never allocates, locks, does I/O or panics.
    pub fn update<O: Ocp + ?Sized>(
        &mut self,
        ocp: &mut O,
        t: f64,
        x0: &[f64],
    ) -> Result<UpdateInfo, UpdateError> {
        let start = Instant::now();
        let clock = self.clock;
        if !clock.initialized {
            return Err(UpdateError::NotInitialized);
        }
        self.check_input(ocp.dims(), t, x0)?;
        let (dt, previous) = match clock.t_prev {
            None => (self.settings.dt, clock.t0),
            Some(tp) => (t - tp, tp),
        };
        let advancing = match clock.t_prev {
            None => t >= clock.t0,
            Some(_) => dt > 0.0,
        };
        if !advancing {
            return Err(UpdateError::TimeNotIncreasing { t, previous });
        }

        self.work.backup();
        let nu = self.dims.nu;
        // The input for [t, t + dt] is u_0 of U(t), the value on entry.
        self.work.control.copy_from_slice(&self.work.u[..nu]);
        let multiple = self.settings.shooting == Shooting::Multiple;
        let result = if dt > self.settings.max_interval() {
            let nan = f64::NAN;
            let step = Step {
                f_norm: nan,
                g_norm: nan,
                gmres: None,
            };
            Err((Failure::IntervalTooLong, step))
        } else {
            self.step(ocp, t, dt, x0, multiple)
        };
        let result = match result {
            Ok(step) if self.work.solution_is_finite() => Ok(step),
            Ok(step) => Err((Failure::NonFiniteStep, step)),
            Err(e) => Err(e),
        };
        let (status, step) = match result {
            Ok(step) => {
                // A step only succeeds after GMRES ran; NonFinite was turned into a failure.
                let status = match step.gmres.map(|g| g.status) {
                    Some(GmresStatus::Breakdown) => Status::Breakdown,
                    Some(GmresStatus::MaxIterations) => Status::MaxIterations,
                    _ => Status::Converged,
                };
                (status, step)
            }
            Err((cause, mut step)) => {
                // Roll back to the entry state (the last good one), then start afresh from
                // this measurement; if even that fails, keep the entry state.
                self.work.restore();
                let w = &mut self.work;
                w.control.copy_from_slice(&w.u[..nu]);
                let reinitialized = match self.reinitialize(ocp, t, x0) {
                    Some((_, f_norm)) => {
                        step.f_norm = f_norm;
                        step.g_norm = 0.0;
                        self.clock.t0 = t;
                        true
                    }
                    None => {
                        self.work.restore();
                        let w = &mut self.work;
                        w.control.copy_from_slice(&w.u[..nu]);
                        false
                    }
                };
                (
                    Status::Recovered {
                        cause,
                        reinitialized,
                    },
                    step,
                )
            }
        };
        self.clock.t_prev = Some(t);
        self.f_norm = step.f_norm;
        Ok(UpdateInfo {
            f_norm: step.f_norm,
            g_norm: step.g_norm,
            gmres_iterations: step.gmres.map_or(0, |g| g.iterations),
            gmres_residual: step.gmres.map_or(f64::NAN, |g| g.residual),
            status,
            dt,
            elapsed: start.elapsed(),
        })
    }

    /// The grids at `t` and `t + h` and the shared preparation `xdot = f(x_0, u_0)`,
    /// `x_0' = x_0 + h xdot`.
    fn prepare<O: Ocp + ?Sized>(&mut self, ocp: &mut O, t: f64, x0: &[f64]) -> (Grid, Grid) {
        let s = &self.settings;
        let h = s.fd_step;
        let since = t - self.clock.t0;
        let n = s.stages as f64;
        let grid = Grid {
            t,
            dtau: s.horizon_at(since) / n,
        };
        let grid_p = Grid {
            t: t + h,
            dtau: s.horizon_at(since + h) / n,
        };
        let w = &mut self.work;
        ocp.dynamics(t, x0, &w.u[..self.layout.nw], &mut w.xdot);
        for ((p, x), v) in w.x0p.iter_mut().zip(x0).zip(&w.xdot) {
            *p = x + h * v;
        }
        (grid, grid_p)
    }

    /// Entry check of `||F||` and `||G||`.
    fn check_entry(&self, step: Step) -> Result<Step, (Failure, Step)> {
        if !(step.f_norm.is_finite() && step.g_norm.is_finite()) {
            Err((Failure::NonFiniteResidual, step))
        } else if step.f_norm.max(step.g_norm) > self.settings.max_residual {
            Err((Failure::ResidualTooLarge, step))
        } else {
            Ok(step)
        }
    }

    /// One continuation step, CMSC/GMRES (`multiple`) or C/GMRES. The aux variables are
    /// condensed like the states and costates: their rows' residual `E_a` on entry is asked to
    /// decay like `G` (`Z'_a = (1 - h zeta) E_a`), every sweep below evaluates at the aux values
    /// that meet that target in closed form ([`Ocp::stage`]), and GMRES solves for the reduced
    /// `Udot` (controls and equality multipliers). The aux rate is the forward difference of
    /// the condensed aux values along `Udot`, so `U <- U + dt Udot` moves them as `X` moves.
    fn step<O: Ocp + ?Sized>(
        &mut self,
        ocp: &mut O,
        t: f64,
        dt: f64,
        x0: &[f64],
        multiple: bool,
    ) -> Result<Step, (Failure, Step)> {
        let (grid, grid_p) = self.prepare(ocp, t, x0);
        let d = self.layout;
        let h = self.settings.fd_step;
        let c = 1.0 - h * self.settings.zeta;
        let condensed = d.nr < d.nw;
        self.work.entry_residuals(ocp, d, grid, x0, multiple);
        let mut step = self.check_entry(Step {
            f_norm: norm(&self.work.f0),
            g_norm: if multiple { norm(&self.work.z) } else { 0.0 },
            gmres: None,
        })?;
        self.work.scale_targets(c, condensed);
        let Work {
            u,
            udot,
            x,
            f0,
            fp,
            b,
            fs,
            us,
            z,
            za,
            ur,
            xs,
            x0p,
            scratch,
            cache,
            xt,
            zeros,
            ..
        } = &mut self.work;
        let zx = multiple.then_some(&z[..]);
        let za = condensed.then_some(&za[..]);
        condense(ocp, d, grid_p, u, zx, za, x0p, xs, fp, scratch, cache);
        // Exact operator: `h J v` by one tangent sweep at the point just condensed (`xs`).
        let exact = self.settings.derivatives == Derivatives::Exact && ocp.has_jvp();
        if exact {
            // The direction's aux entries are not read; zeroed once for a defined buffer.
            us.fill(0.0);
        }
        for ((bl, f), p) in b
            .chunks_exact_mut(d.nr)
            .zip(f0.chunks_exact(d.nw))
            .zip(fp.chunks_exact(d.nw))
        {
            for ((bi, f), p) in bl.iter_mut().zip(f).zip(p) {
                *bi = c * f - p;
            }
        }
        gather(d, udot, ur);
        let mut op = |v: &[f64], out: &mut [f64]| {
            if exact {
                scatter(d, v, us);
                tangent(
                    ocp, d, grid_p, u, za, x0p, xs, us, xt, fs, scratch, zeros, cache,
                );
                gather(d, fs, out);
                for o in out.iter_mut() {
                    *o *= h;
                }
                return;
            }
            displace(d, u, h, v, us);
            if condensed {
                condense(ocp, d, grid_p, us, zx, za, x0p, xs, fs, scratch, cache);
                gather_difference(d, fs, fp, out);
            } else {
                condense(ocp, d, grid_p, us, zx, za, x0p, xs, out, scratch, cache);
                for (o, p) in out.iter_mut().zip(fp.iter()) {
                    *o -= p;
                }
            }
        };
        let info = match self.gmres.solve(&mut op, b, ur, &self.gmres_params) {
            Ok(info) => info,
            // Unreachable: the workspace was built for these sizes; treat as a failed step.
            Err(_) => return Err((Failure::NonFiniteStep, step)),
        };
        step.gmres = Some(info);
        if info.status == GmresStatus::NonFinite {
            return Err((Failure::NonFiniteStep, step));
        }
        scatter(d, ur, udot);
        if multiple || condensed {
            // S(U + h Udot, Z', x_0', t'): X <- X + (dt/h) (S - X) and the aux rate.
            displace(d, u, h, ur, us);
            condense(ocp, d, grid_p, us, zx, za, x0p, xs, fs, scratch, cache);
            if multiple {
                let r = dt / h;
                for (xi, si) in x.iter_mut().zip(xs.iter()) {
                    *xi += r * (si - *xi);
                }
            }
            if condensed {
                for ((rate, a), ui) in udot
                    .chunks_exact_mut(d.nw)
                    .zip(fs.chunks_exact(d.nw))
                    .zip(u.chunks_exact(d.nw))
                {
                    for ((r, a), ui) in rate[d.nr..].iter_mut().zip(&a[d.nr..]).zip(&ui[d.nr..]) {
                        *r = (a - ui) / h;
                    }
                }
            }
        }
        self.advance(ocp, dt);
        Ok(step)
    }

    /// `U <- U + dt Udot`, then [`Ocp::project`] on every stage.
    fn advance<O: Ocp + ?Sized>(&mut self, ocp: &mut O, dt: f64) {
        let w = &mut self.work;
        for (ui, vi) in w.u.iter_mut().zip(w.udot.iter()) {
            *ui += dt * vi;
        }
        // `Ocp::project` only acts on aux variables; without them it is a no-op per stage.
        if self.layout.nr < self.layout.nw {
            for wl in w.u.chunks_exact_mut(self.layout.nw) {
                ocp.project(wl);
            }
        }
    }

    /// A measurement aid, not for a control loop (it allocates and copies the solver): the
    /// reduced optimality residual that [`Solver::update`] at `(t, x0)` linearises, evaluated
    /// at `U + eps v` for every `eps` in `steps`,
    ///
    /// ```text
    /// F(U + eps v, S(U + eps v, Z', x_0', t'), x_0', t')
    /// ```
    ///
    /// with `Z'`, `x_0'`, `t'` formed with [`Settings::fd_step`] `h` exactly as in the update
    /// (`v`: [`Solver::gmres_dimension`] entries, controls and equality multipliers of every
    /// stage). The update's GMRES operator is `A v = F(h) - F(0)`, so `(F(h) - F(0)) / h` is
    /// the forward-difference directional derivative it iterates on, and central differences at
    /// small `eps` are a reference for it (the `fd-accuracy` bench target). The solver is not
    /// changed. Errors: the update's input checks, a wrong length of `v`.
    #[doc(hidden)]
    pub fn probe_residuals<O: Ocp + ?Sized>(
        &self,
        ocp: &mut O,
        t: f64,
        x0: &[f64],
        v: &[f64],
        steps: &[f64],
    ) -> Result<Vec<Vec<f64>>, UpdateError> {
        self.probe(ocp, t, x0, v, |ocp, d, grid_p, w| {
            let Work {
                u,
                fs,
                us,
                z,
                za,
                xs,
                x0p,
                scratch,
                cache,
                ..
            } = &mut *w.work;
            let zx = w.multiple.then_some(&z[..]);
            let za = w.condensed.then_some(&za[..]);
            steps
                .iter()
                .map(|&eps| {
                    displace(d, u, eps, v, us);
                    condense(ocp, d, grid_p, us, zx, za, x0p, xs, fs, scratch, cache);
                    let mut reduced = vec![0.0; v.len()];
                    gather(d, fs, &mut reduced);
                    reduced
                })
                .collect()
        })
    }

    /// A measurement aid like [`Solver::probe_residuals`]: the exact directional derivative
    /// of the same residual at `U` along `v`, by the OCP's `*_jvp` methods (the operator of
    /// [`Derivatives::Exact`] divided by `h`). `Ok(None)` where the update would fall back to
    /// forward differences (no [`Ocp::has_jvp`]).
    #[doc(hidden)]
    pub fn probe_directional<O: Ocp + ?Sized>(
        &self,
        ocp: &mut O,
        t: f64,
        x0: &[f64],
        v: &[f64],
    ) -> Result<Option<Vec<f64>>, UpdateError> {
        self.probe(ocp, t, x0, v, |ocp, d, grid_p, w| {
            if !ocp.has_jvp() {
                return None;
            }
            let Work {
                u,
                fp,
                fs,
                us,
                z,
                za,
                xs,
                x0p,
                scratch,
                cache,
                xt,
                zeros,
                ..
            } = &mut *w.work;
            let zx = w.multiple.then_some(&z[..]);
            let za = w.condensed.then_some(&za[..]);
            condense(ocp, d, grid_p, u, zx, za, x0p, xs, fp, scratch, cache);
            us.fill(0.0);
            scatter(d, v, us);
            tangent(
                ocp, d, grid_p, u, za, x0p, xs, us, xt, fs, scratch, zeros, cache,
            );
            let mut out = vec![0.0; v.len()];
            gather(d, fs, &mut out);
            Some(out)
        })
    }

    /// The set-up the probes share: the update's checks, then `f` on a copy of the solver
    /// prepared as [`Solver::step`] prepares it (grids, `x_0'`, entry residuals, targets).
    fn probe<O: Ocp + ?Sized, R>(
        &self,
        ocp: &mut O,
        t: f64,
        x0: &[f64],
        v: &[f64],
        f: impl FnOnce(&mut O, Layout, Grid, &mut Probe<'_>) -> R,
    ) -> Result<R, UpdateError> {
        if !self.clock.initialized {
            return Err(UpdateError::NotInitialized);
        }
        self.check_input(ocp.dims(), t, x0)?;
        if v.len() != self.gmres_dimension() {
            return Err(UpdateError::DimensionMismatch {
                what: "direction",
                expected: self.gmres_dimension(),
                found: v.len(),
            });
        }
        let mut s = self.clone();
        let multiple = s.settings.shooting == Shooting::Multiple;
        let (grid, grid_p) = s.prepare(ocp, t, x0);
        let d = s.layout;
        let c = 1.0 - s.settings.fd_step * s.settings.zeta;
        let condensed = d.nr < d.nw;
        s.work.entry_residuals(ocp, d, grid, x0, multiple);
        s.work.scale_targets(c, condensed);
        Ok(f(
            ocp,
            d,
            grid_p,
            &mut Probe {
                work: &mut s.work,
                multiple,
                condensed,
            },
        ))
    }

    /// The settings the solver was built with.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// Warnings of [`Settings::validate`] found at construction.
    pub fn warnings(&self) -> &[Warning] {
        &self.warnings
    }

    /// The OCP dimensions the solver was built for.
    pub fn dims(&self) -> OcpDims {
        self.dims
    }

    /// Length of the vectors GMRES iterates: `N (nu + neq)`, the controls and equality
    /// multipliers of every stage (the auxiliary variables are condensed).
    pub fn gmres_dimension(&self) -> usize {
        self.layout.nr_total()
    }

    /// Whether [`Solver::initialize`] has succeeded.
    pub fn is_initialized(&self) -> bool {
        self.clock.initialized
    }

    /// Start `t_0` of the horizon clock (the initialisation, or the last re-initialisation).
    pub fn time_origin(&self) -> f64 {
        self.clock.t0
    }

    /// Horizon length `T = T_f (1 - exp(-alpha (t - t_0)))` at absolute time `t`.
    pub fn horizon_length(&self, t: f64) -> f64 {
        self.settings.horizon_at(t - self.clock.t0)
    }

    /// The input to apply over `[t, t + dt]` after the update at `t`: `u_0` of `U(t)`, the
    /// stage vector held on entry (length `nu`). After [`Solver::initialize`]: the initial `u`.
    pub fn control(&self) -> &[f64] {
        &self.work.control
    }

    /// `U`: the `N` stage vectors `w_l = [u_l, mu_l, aux_l]`, stage after stage (`N nw`).
    /// After an update this is `U(t + dt)`.
    pub fn stage_vectors(&self) -> &[f64] {
        &self.work.u
    }

    /// Stage vector `w_l`, or `None` for `l >= N`.
    pub fn stage_vector(&self, l: usize) -> Option<&[f64]> {
        self.work.u.chunks_exact(self.layout.nw).nth(l)
    }

    /// `Udot`, the rate of the last update (the next GMRES warm start).
    pub fn stage_rates(&self) -> &[f64] {
        &self.work.udot
    }

    /// Predicted states `x_1 .. x_N`, node after node (`N nx`). Multiple shooting: the
    /// iterated `X(t + dt)`; single shooting: `S(U, 0, x_0, t)` at the last update's entry.
    pub fn states(&self) -> &[f64] {
        &self.work.x[..self.layout.n * self.layout.nx]
    }

    /// Predicted costates `lambda_1 .. lambda_N` (`N nx`), as [`Solver::states`].
    pub fn costates(&self) -> &[f64] {
        &self.work.x[self.layout.n * self.layout.nx..]
    }

    /// `||F||` reported by the last update or initialisation (NaN before).
    pub fn f_norm(&self) -> f64 {
        self.f_norm
    }
}
