//! Solver parameters ([`Settings`]), their validation and its findings ([`SettingsError`],
//! [`Warning`]).

use core::fmt;

/// Which variant of the continuation method [`crate::solver::Solver`] runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Shooting {
    /// CMSC/GMRES (thesis §4.3.4): the predicted states and costates `X` are iterated together
    /// with `U`; their continuity residual `G` is asked to decay like `exp(-zeta t)`.
    #[default]
    Multiple,
    /// C/GMRES (thesis §4.3.3, Ohtsuka): `X = S(U, 0, x_0, t)` is recomputed by one forward and
    /// one backward sweep whenever it is needed, so `G = 0` always.
    Single,
}

/// How the solver forms GMRES's operator, the directional derivative of the condensed
/// optimality residual along a direction of the controls and multipliers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Derivatives {
    /// Forward differences with the step [`Settings::fd_step`] (the thesis's and the C/GMRES
    /// codes' choice): one residual sweep per GMRES iteration, for any [`crate::Ocp`].
    #[default]
    ForwardDifference,
    /// Exact directional derivatives by the OCP's `*_jvp` methods ([`crate::Ocp::has_jvp`]:
    /// generated for every DSL component): one tangent sweep per GMRES iteration, with no
    /// truncation error (condensed auxiliary variables included). An update where the OCP
    /// has no such methods (a hand-written component, an `ocp!` fixed composition) uses
    /// forward differences instead. The right-hand side and the state update keep their
    /// forward differences in time.
    Exact,
}

/// How [`crate::solver::Solver::adopt_layout`] starts the new components' entries of `U` after
/// a structural event (the staying entries are carried over in every case).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EventStart {
    /// The thesis's rule: the new entries' zero-horizon solution (Newton at the measured state,
    /// every staying entry fixed) copied into every stage.
    ZeroHorizon,
    /// The zero-horizon copy, then damped Newton-GMRES on the new agents' local problem over
    /// the whole horizon: unknowns the new controls and multipliers of every stage, residual
    /// their rows of `F(U, S(U, G_kept))`, the new agents' states and costates condensed, the
    /// new aux variables condensed in closed form, everything else held (the staying agents'
    /// predictions, controls and multipliers). Only the new agents, their constraints and
    /// their couplings are evaluated ([`crate::Ocp::set_focus`]). Within
    /// [`Settings::event_budget`].
    Horizon {
        /// Newton iterations at most.
        iterations: usize,
    },
}

impl EventStart {
    /// [`EventStart::Horizon`] with 2 Newton iterations, the default: on runtime-formation's
    /// add-agent event `||F||` after the event 10.8 instead of 54.9 and a 4 % lower
    /// closed-loop cost. Alone it is not safe everywhere: on a head-on join of two unicycles
    /// (a new agent heading into a steep coupling cost) it leaves `||F||` 11 over the whole
    /// horizon and the loop is rolled back 1.1 s later. That is the problem's, not the
    /// start's: the zero-horizon copy (`||F||` 15) is rolled back too with `kmax` 20; a
    /// restart with a regrowing horizon goes through, which the default
    /// [`EventRestart::FALLBACK`] does where the warm start leaves a large `||F||`.
    pub const HORIZON: Self = Self::Horizon { iterations: 2 };
}

impl Default for EventStart {
    /// [`EventStart::HORIZON`] (the thesis's rule is [`EventStart::ZeroHorizon`]).
    fn default() -> Self {
        Self::HORIZON
    }
}

/// Newton-GMRES on the whole solution after the start of the new entries
/// ([`Settings::event_polish`]): every control and multiplier of every stage, the staying
/// agents' included, residual `F(U, S(U, G_kept))`, aux variables condensed in closed form.
/// The staying agents' reaction to the new components (their couplings act on the staying
/// agents' costates), which no start of the new entries alone removes. Within
/// [`Settings::event_budget`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EventPolish {
    /// Newton iterations at most (0: off).
    pub iterations: usize,
    /// GMRES iterations per Newton iteration at most (each one evaluation of the whole
    /// problem).
    pub kmax: usize,
}

impl EventPolish {
    /// No polish.
    pub const OFF: Self = Self {
        iterations: 0,
        kmax: 6,
    };
    /// One Newton iteration with at most 6 GMRES iterations, the default of [`Settings`]:
    /// lowers `||F||` right after an agent joins (runtime-formation: 10.8 to 0.69). Alone
    /// it is not safe everywhere: on a head-on join of two unicycles it leaves `||F||` 10
    /// and the loop is rolled back 1.8 s later (see [`EventStart::HORIZON`];
    /// the default [`EventRestart::FALLBACK`] restarts there).
    pub const ONE: Self = Self {
        iterations: 1,
        kmax: 6,
    };
}

impl Default for EventPolish {
    /// [`EventPolish::ONE`].
    fn default() -> Self {
        Self::ONE
    }
}

/// Whether the solver keeps its solution at an event or restarts cold.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum EventRestart {
    /// Keep it (warm start, [`EventStart`] for the new entries).
    Never,
    /// Cold restart as DENMPC does: zero-horizon solve of the whole problem at the event's
    /// measurement, the horizon clock restarted there (`T` regrows from zero).
    Regrow,
    /// Cold restart keeping the horizon length: the zero-horizon solution of the whole problem
    /// copied over the current horizon `T(t)`, the clock kept.
    KeepHorizon,
    /// The fallback rule: warm start as [`EventRestart::Never`], then a cold restart as
    /// [`EventRestart::Regrow`] if the warm solution's `||F||` in the new problem is above
    /// `max_residual`: for structural events the adopted solution's (after the start and the
    /// polish), for parameter events in a [`crate::ClosedLoop`] the held solution's under
    /// the new parameters (one residual sweep). Above the threshold the warm start is not
    /// near the new problem's solution and a restart wins the closed loop (the bench
    /// `event-strategies`). The restart is reported ([`crate::solver::AdoptInfo::fallback`],
    /// [`crate::closed_loop::PhaseRecord::fallback`]).
    Fallback {
        /// `||F||` of the warm solution above which the solver restarts (positive).
        max_residual: f64,
    },
}

impl EventRestart {
    /// [`EventRestart::Fallback`] with `max_residual` 10, the default. Chosen by the bench
    /// `event-strategies`: on runtime-formation the warm start stays (add-agent `||F||`
    /// 0.69 after the polish, remove-agent 1.1: 4.0 % and 1.1 % lower 5 s closed-loop cost
    /// than the restart) and an added coupling (`||F||` 17) restarts; on the 32-agent swarm
    /// in transit (`||F||` 11 before any event, a loop the restart's regrowing horizon
    /// helps) every event restarts, and settled only the large jumps do. A head-on join of
    /// two unicycles (`||F||` 10-15 after any warm start, then rolled back) restarts and goes
    /// through. A rule relative to the pre-event `||F||` does not fit these cases: the
    /// swarm's events that the restart wins raise `||F||` by 1.06-7.4 times, the
    /// formation's that the warm start wins by 500-1500 times. `||F||` has no natural
    /// scale: scale the threshold with the problem.
    pub const FALLBACK: Self = Self::Fallback { max_residual: 10.0 };
}

impl Default for EventRestart {
    /// [`EventRestart::FALLBACK`].
    fn default() -> Self {
        Self::FALLBACK
    }
}

/// Parameters of the continuation solver (thesis Table 4.3 and (5.20)-(5.21)).
///
/// The thesis's names are given in brackets. Constructors:
/// - [`Settings::fixed_horizon`] and [`Settings::growing_horizon`]: a horizon, a stage count and
///   an update interval of the user's problem, the other fields by the rules documented there;
/// - [`Settings::thesis_pose_tracking`], also [`Default`]: the parametrisation the thesis uses
///   for its pose-tracking experiments (5.20)-(5.21), `zeta 1, alpha 1, dt 0.01, T 1, N 10,
///   h 1e-3, rtol 1e-8, kmax 10` (a slow continuation rate for a 100 Hz loop; fine for those
///   robots, not a general choice).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    /// Continuation rate `zeta` (xi): the optimality residuals are asked to decay like
    /// `exp(-zeta t)`. Must be positive; `zeta dt > 1` is past the stability edge of the explicit
    /// step (a [`Warning`]).
    pub zeta: f64,
    /// Horizon growth rate `alpha` (upsilon) in `T(t) = T_f (1 - exp(-alpha t))`, `t` the time
    /// since [`crate::solver::Solver::initialize`]. `0` means a fixed horizon `T = T_f`.
    pub alpha: f64,
    /// Final horizon length `T_f` (seconds), positive.
    pub horizon: f64,
    /// Number of stages `N` of the horizon grid, `dtau = T(t) / N`. At least 1.
    pub stages: usize,
    /// Forward-difference step `h` (hdir) of the directional derivatives, positive.
    pub fd_step: f64,
    /// How GMRES's operator is formed (default: forward differences with `fd_step`).
    pub derivatives: Derivatives,
    /// Relative GMRES tolerance `rtol` (eps): stop when `||b - A Udot|| <= rtol ||b||`.
    /// `0` means GMRES always runs `kmax` iterations (unless the Krylov space is exhausted).
    pub rtol: f64,
    /// Absolute GMRES tolerance: GMRES also stops when `||b - A Udot|| <= atol`. `0` (default)
    /// disables it, so that every test is relative.
    pub atol: f64,
    /// Maximum GMRES iterations per update `kmax` (imax), at least 1. Capped internally at the
    /// GMRES dimension `N (nu + neq)` ([`crate::solver::Solver::gmres_dimension`]), where the
    /// Krylov space is exhausted.
    pub kmax: usize,
    /// Nominal control update interval `dt` (seconds). Only the first update after
    /// [`crate::solver::Solver::initialize`] uses it; later updates use the real interval
    /// between their time arguments.
    pub dt: f64,
    /// Multiple (CMSC/GMRES, default) or single (C/GMRES) shooting.
    pub shooting: Shooting,
    /// Iteration cap of the zero-horizon Newton solve of the initialisation. `0` uses the
    /// initial guess as it is ([`crate::solver::InitialGuess`]).
    pub init_max_iterations: usize,
    /// Absolute tolerance on `||F_0||` (the `u` and `mu` rows) of the zero-horizon Newton solve.
    pub init_tol: f64,
    /// Divergence threshold: an update that meets `||F|| > max_residual` or
    /// `||G|| > max_residual` at its entry (or any non-finite value) rolls back and
    /// re-initialises (see [`crate::solver::Status::Recovered`]). Default `1e6`; scale it with
    /// the problem.
    pub max_residual: f64,
    /// Plausibility guard on measurements: a measured state entry with magnitude above
    /// `max_state` is refused ([`crate::solver::UpdateError::ImplausibleState`], the solver
    /// unchanged): no robot state is 1e20, a sensor fault or a unit error is. Default `1e12`;
    /// `f64::INFINITY` turns the guard off.
    pub max_state: f64,
    /// Guard on time jumps: an update whose interval since the previous one exceeds this
    /// re-initialises at the measurement instead of extrapolating the held solution over the
    /// gap ([`crate::solver::Failure::IntervalTooLong`]). `None` (default): the horizon length
    /// `T_f`, beyond which the held prediction says nothing; `Some(f64::INFINITY)` turns the
    /// guard off.
    pub max_interval: Option<f64>,
    /// Beyond the thesis (which stops at the zero-horizon solve): Newton iterations on the
    /// new components' controls and multipliers over the whole horizon after a structural
    /// event ([`crate::solver::Solver::adopt_layout`]), staying entries fixed, aux variables in
    /// closed form at every stage. It removes most of the `||F||` jump a long horizon causes
    /// (the zero-horizon solution is then far from the new agent's plan). `0` (default): off.
    pub event_refine_iterations: usize,
    /// How the new components' entries start after a structural event (default
    /// [`EventStart::HORIZON`]; [`EventStart::ZeroHorizon`] is the thesis's copy).
    pub event_start: EventStart,
    /// Newton-GMRES on the whole solution after the start (default [`EventPolish::ONE`]).
    pub event_polish: EventPolish,
    /// Wall-time budget (seconds) of the horizon start and the polish of a structural event
    /// together: no Newton iteration starts that is predicted to end past it (from the
    /// previous iteration, or for the first one from the time of one evaluation times the
    /// GMRES iterations it may take). `None` (default): a quarter of [`Settings::dt`], so
    /// that the event and the update that follows it fit in one control interval;
    /// `Some(f64::INFINITY)`: the iteration caps alone.
    pub event_budget: Option<f64>,
    /// Warm start or cold restart at events: structural ones
    /// ([`crate::solver::Solver::adopt_layout`]) and, in a [`crate::ClosedLoop`], parameter
    /// events. Default [`EventRestart::FALLBACK`]: the warm start (horizon start and one
    /// polish iteration within the budget), a cold restart where it leaves `||F||` above 10.
    pub event_restart: EventRestart,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            zeta: 1.0,
            alpha: 1.0,
            horizon: 1.0,
            stages: 10,
            fd_step: 1e-3,
            derivatives: Derivatives::ForwardDifference,
            rtol: 1e-8,
            atol: 0.0,
            kmax: 10,
            dt: 0.01,
            shooting: Shooting::Multiple,
            init_max_iterations: 50,
            init_tol: 1e-10,
            max_residual: 1e6,
            max_state: 1e12,
            max_interval: None,
            event_refine_iterations: 0,
            event_start: EventStart::default(),
            event_polish: EventPolish::default(),
            event_budget: None,
            event_restart: EventRestart::default(),
        }
    }
}

/// A setting that is invalid; [`crate::solver::Solver::new`] refuses it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SettingsError {
    /// A real parameter is NaN or infinite.
    NonFinite {
        /// Field name in [`Settings`].
        field: &'static str,
        /// The offending value.
        value: f64,
    },
    /// A parameter that must be strictly positive is not.
    NotPositive {
        /// Field name in [`Settings`].
        field: &'static str,
        /// The offending value.
        value: f64,
    },
    /// A parameter that must be non-negative is negative.
    Negative {
        /// Field name in [`Settings`].
        field: &'static str,
        /// The offending value.
        value: f64,
    },
    /// A count that must be at least 1 is zero.
    ZeroCount {
        /// Field name in [`Settings`].
        field: &'static str,
    },
}

impl fmt::Display for SettingsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::NonFinite { field, value } => {
                write!(f, "setting `{field}` must be finite, got {value}")
            }
            Self::NotPositive { field, value } => {
                write!(f, "setting `{field}` must be positive, got {value}")
            }
            Self::Negative { field, value } => {
                write!(f, "setting `{field}` must not be negative, got {value}")
            }
            Self::ZeroCount { field } => write!(f, "setting `{field}` must be at least 1, got 0"),
        }
    }
}

impl std::error::Error for SettingsError {}

/// A valid but questionable setting, found by [`Settings::validate`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Warning {
    /// `zeta dt > 1`: past the stability edge of the explicit continuation step. The thesis's
    /// §4.4 benchmark sits exactly at `zeta dt = 1`.
    ContinuationUnstable {
        /// The product `zeta * dt`.
        zeta_dt: f64,
    },
    /// `h zeta >= 1`: the factor `1 - h zeta` of the right-hand side is not positive, the
    /// difference quotients no longer approximate the continuation.
    FdStepTooLarge {
        /// The product `fd_step * zeta`.
        h_zeta: f64,
    },
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::ContinuationUnstable { zeta_dt } => write!(
                f,
                "zeta * dt = {zeta_dt} > 1: the explicit continuation step is past its stability edge"
            ),
            Self::FdStepTooLarge { h_zeta } => write!(
                f,
                "fd_step * zeta = {h_zeta} >= 1: the forward differences do not approximate the continuation"
            ),
        }
    }
}

impl Settings {
    /// A fixed horizon of length `horizon` (seconds) over `stages` stages, updated every `dt`
    /// (seconds), with the rules:
    ///
    /// - `zeta = 0.5 / dt`: residuals decay by half an update interval's worth each update,
    ///   half way to the explicit step's stability edge `zeta dt = 1`;
    /// - `fd_step = 1e-6` (forward differences of order-one variables), `kmax = 10`,
    ///   `rtol = 1e-6`;
    /// - zero-horizon initialisation with up to 50 Newton iterations to `1e-10`,
    ///   `max_residual = 1e6`, multiple shooting;
    /// - at events the defaults of [`Settings`]' event fields (horizon start, one polish
    ///   iteration within `dt / 4`, the fallback restart above `||F||` 10).
    ///
    /// A fixed horizon starts at full length from the initial guess: give a good guess
    /// ([`crate::solver::InitialGuess`]) or use [`Settings::growing_horizon`].
    pub fn fixed_horizon(horizon: f64, stages: usize, dt: f64) -> Self {
        Self {
            zeta: 0.5 / dt,
            alpha: 0.0,
            horizon,
            stages,
            fd_step: 1e-6,
            derivatives: Derivatives::ForwardDifference,
            rtol: 1e-6,
            atol: 0.0,
            kmax: 10,
            dt,
            shooting: Shooting::Multiple,
            init_max_iterations: 50,
            init_tol: 1e-10,
            max_residual: 1e6,
            max_state: 1e12,
            max_interval: None,
            event_refine_iterations: 0,
            event_start: EventStart::default(),
            event_polish: EventPolish::default(),
            event_budget: None,
            event_restart: EventRestart::default(),
        }
    }

    /// As [`Settings::fixed_horizon`], with the horizon growing from zero,
    /// `T(t) = horizon (1 - exp(-alpha t))`: the zero-horizon solution is exact at the start,
    /// so the solver needs no guess (the thesis's start). `alpha` about `3 / (time to reach
    /// 95 % of the horizon)`.
    pub fn growing_horizon(horizon: f64, stages: usize, dt: f64, alpha: f64) -> Self {
        Self {
            alpha,
            ..Self::fixed_horizon(horizon, stages, dt)
        }
    }

    /// The thesis's pose-tracking parametrisation (5.20)-(5.21), the [`Default`].
    pub fn thesis_pose_tracking() -> Self {
        Self::default()
    }

    /// Checks the settings (setup time only; allocates the warning list).
    ///
    /// Errors: non-finite reals; `zeta`, `horizon`, `fd_step`, `dt`, `init_tol`, `max_residual`
    /// not positive; `alpha`, `rtol`, `atol` negative; `stages`, `kmax` zero; `max_state`,
    /// `max_interval`, `event_budget` NaN or not positive (infinite is allowed). Warnings: see [`Warning`].
    pub fn validate(&self) -> Result<Vec<Warning>, SettingsError> {
        let reals = [
            ("zeta", self.zeta),
            ("alpha", self.alpha),
            ("horizon", self.horizon),
            ("fd_step", self.fd_step),
            ("rtol", self.rtol),
            ("atol", self.atol),
            ("dt", self.dt),
            ("init_tol", self.init_tol),
            ("max_residual", self.max_residual),
        ];
        for (field, value) in reals {
            if !value.is_finite() {
                return Err(SettingsError::NonFinite { field, value });
            }
        }
        let positive = [
            ("zeta", self.zeta),
            ("horizon", self.horizon),
            ("fd_step", self.fd_step),
            ("dt", self.dt),
            ("init_tol", self.init_tol),
            ("max_residual", self.max_residual),
        ];
        for (field, value) in positive {
            if value <= 0.0 {
                return Err(SettingsError::NotPositive { field, value });
            }
        }
        for (field, value) in [
            ("alpha", self.alpha),
            ("rtol", self.rtol),
            ("atol", self.atol),
        ] {
            if value < 0.0 {
                return Err(SettingsError::Negative { field, value });
            }
        }
        for (field, value) in [("stages", self.stages), ("kmax", self.kmax)] {
            if value == 0 {
                return Err(SettingsError::ZeroCount { field });
            }
        }
        for (field, value) in [
            ("max_state", Some(self.max_state)),
            ("max_interval", self.max_interval),
            ("event_budget", self.event_budget),
        ] {
            match value {
                Some(v) if v.is_nan() => return Err(SettingsError::NonFinite { field, value: v }),
                Some(v) if v <= 0.0 => return Err(SettingsError::NotPositive { field, value: v }),
                _ => {}
            }
        }
        if let EventRestart::Fallback { max_residual } = self.event_restart {
            let field = "event_restart.max_residual";
            if max_residual.is_nan() {
                return Err(SettingsError::NonFinite {
                    field,
                    value: max_residual,
                });
            }
            if max_residual <= 0.0 {
                return Err(SettingsError::NotPositive {
                    field,
                    value: max_residual,
                });
            }
        }
        let mut warnings = Vec::new();
        let zeta_dt = self.zeta * self.dt;
        if zeta_dt > 1.0 {
            warnings.push(Warning::ContinuationUnstable { zeta_dt });
        }
        let h_zeta = self.fd_step * self.zeta;
        if h_zeta >= 1.0 {
            warnings.push(Warning::FdStepTooLarge { h_zeta });
        }
        Ok(warnings)
    }

    /// The wall-time budget of an event's Newton solves ([`Settings::event_budget`]).
    pub fn event_budget(&self) -> f64 {
        self.event_budget.unwrap_or(0.25 * self.dt)
    }

    /// The interval above which an update re-initialises ([`Settings::max_interval`]).
    pub fn max_interval(&self) -> f64 {
        self.max_interval.unwrap_or(self.horizon)
    }

    /// Horizon length `T(t) = T_f (1 - exp(-alpha t))` at time `t` since initialisation
    /// (`T_f` for `alpha = 0`; `0` for `t <= 0`).
    pub fn horizon_at(&self, t: f64) -> f64 {
        if self.alpha == 0.0 {
            self.horizon
        } else if t <= 0.0 {
            0.0
        } else {
            // -expm1(-x) = 1 - exp(-x) without cancellation for small alpha t.
            -self.horizon * (-self.alpha * t).exp_m1()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid_without_warnings() {
        assert_eq!(Settings::default().validate(), Ok(vec![]));
    }

    #[test]
    fn errors_carry_the_field() {
        let s = Settings {
            horizon: -1.0,
            ..Settings::default()
        };
        assert_eq!(
            s.validate(),
            Err(SettingsError::NotPositive {
                field: "horizon",
                value: -1.0
            })
        );
        let s = Settings {
            zeta: f64::NAN,
            ..Settings::default()
        };
        assert!(matches!(
            s.validate(),
            Err(SettingsError::NonFinite { field: "zeta", .. })
        ));
        let s = Settings {
            stages: 0,
            ..Settings::default()
        };
        assert_eq!(
            s.validate(),
            Err(SettingsError::ZeroCount { field: "stages" })
        );
        let s = Settings {
            kmax: 0,
            ..Settings::default()
        };
        assert_eq!(
            s.validate(),
            Err(SettingsError::ZeroCount { field: "kmax" })
        );
        let s = Settings {
            alpha: -0.5,
            ..Settings::default()
        };
        assert!(matches!(
            s.validate(),
            Err(SettingsError::Negative { field: "alpha", .. })
        ));
        assert!(!format!("{}", SettingsError::ZeroCount { field: "kmax" }).is_empty());
    }

    #[test]
    fn stability_edge_is_a_warning() {
        let s = Settings {
            zeta: 20.0,
            dt: 0.1,
            ..Settings::default()
        };
        let w = s.validate().unwrap();
        assert!(matches!(w[..], [Warning::ContinuationUnstable { .. }]));
        // The thesis's benchmark sits exactly at the edge: no warning.
        let s = Settings {
            zeta: 10.0,
            dt: 0.1,
            ..Settings::default()
        };
        assert_eq!(s.validate(), Ok(vec![]));
    }

    #[test]
    fn every_constructor_has_the_event_defaults() {
        for s in [
            Settings::default(),
            Settings::fixed_horizon(2.0, 20, 0.01),
            Settings::growing_horizon(2.0, 20, 0.01, 1.5),
        ] {
            assert_eq!(s.event_start, EventStart::HORIZON);
            assert_eq!(s.event_polish, EventPolish::ONE);
            assert_eq!(s.event_restart, EventRestart::FALLBACK);
            assert_eq!((s.event_budget, s.event_refine_iterations), (None, 0));
            assert_eq!(s.validate(), Ok(vec![]));
        }
    }

    #[test]
    fn horizon_grows_to_t_f() {
        let s = Settings {
            alpha: 1.5,
            horizon: 2.0,
            ..Settings::default()
        };
        assert_eq!(s.horizon_at(0.0), 0.0);
        assert!((s.horizon_at(1.0) - 2.0 * (1.0 - (-1.5f64).exp())).abs() < 1e-15);
        let fixed = Settings { alpha: 0.0, ..s };
        assert_eq!(fixed.horizon_at(0.0), 2.0);
    }
}
