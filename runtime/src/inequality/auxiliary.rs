//! Auxiliary-variable method (thesis (4.121)-(4.131)).
//!
//! Each row `c <= 0` becomes the equality `c + nu^2 = 0` with a slack `nu` and a multiplier
//! `lambda_in`, both stage variables, and a small reward `-r nu` that keeps the slack away from
//! the singular point `nu = 0`. The row's Hamiltonian term is
//!
//! ```text
//! h(c, nu, lambda_in) = lambda_in (c + nu^2) - r nu
//! ```
//!
//! so its weight is `v = dh/dc = lambda_in` and its two rows of `F_l` are
//!
//! ```text
//! dh/dnu        = 2 nu lambda_in - r        (4.126)
//! dh/dlambda_in = c + nu^2                  (4.127)
//! ```
//!
//! Layout: row `k` of a block owns two consecutive aux entries `[nu_k, lambda_in_k]` of `w`, and
//! the same two entries of `F_l` hold `[dh/dnu_k, dh/dlambda_in_k]` (`F_l = dH/dw` entry by
//! entry).
//!
//! Start values (closed form, not Newton, which can land on the mirrored branch `nu < 0`,
//! `lambda_in < 0`): `nu = max(sqrt(max(-c, 0)), nu_min)`, `lambda_in = r / (2 nu)`; they solve
//! both rows exactly whenever `-c >= nu_min^2`.
//!
//! Condensing ([`Method::row_condense`]): the solver does not iterate `nu` and `lambda_in` in
//! GMRES; per row and stage it takes one Newton step of the two rows from the reference values
//! towards their target residuals `z` at the current `c`:
//!
//! ```text
//! d_nu     = (z_lambda - (c + nu^2)) / (2 nu)
//! d_lambda = (z_nu - (2 nu lambda_in - r) - 2 lambda_in d_nu) / (2 nu)
//! ```
//!
//! exact at the reference (target = own residual gives zero steps) and the linearised
//! elimination of the two rows. The map is affine in `c`, so the solver's forward differences
//! are exact for it at any step size; the non-smooth safeguards belong to the projection.
//!
//! Projection after every update (the method's feasible region, (4.129)): the multiplier of an
//! inequality is kept non-negative, `lambda_in <- max(lambda_in, 0)`, and the slack is kept
//! above a floor that follows the multiplier ([`Auxiliary::slack_floor`]):
//!
//! ```text
//! nu <- max(nu, max(min(nu_min, CENTRALITY r / (2 lambda_in)), SLACK_FLOOR))
//! ```
//!
//! Without a floor the slack can cross zero and the method flips to the non-physical branch.
//! `r / (2 lambda_in)` is the slack that meets the slack row at the current multiplier, so the
//! floor never cuts off a solution: unlike a fixed clip `nu >= nu_min`, which capped the
//! multiplier that could be reached with both rows met at `r / (2 nu_min)` (0.5 at the
//! defaults), a bound can be pressed with any force. A clip to `nu_min` from a positive slack
//! scales `lambda_in` by `nu / nu_min`, which keeps the product `nu lambda_in` and so the
//! slack row's residual; a clip to the floor that follows the multiplier keeps the multiplier
//! and leaves the slack row's residual at `-(1 - CENTRALITY) r`. The projection never moves
//! that row far from being met, and projecting twice changes nothing.
//! (An interior point method's centrality condition `s z >= gamma mu` is the same idea.)
//!
//! Parameters: `r > 0` finite, `nu_min > 0` finite.

use super::{Method, saturate};

/// Auxiliary-variable method with slack reward `r` and slack floor `nu_min` (while the
/// multiplier is small, see [`Auxiliary::slack_floor`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Auxiliary {
    /// Slack reward `r` (the thesis's `r_nu`).
    pub r: f64,
    /// Floor of the slack after each update while the multiplier is at most
    /// `CENTRALITY r / (2 nu_min)`.
    pub nu_min: f64,
}

impl Method for Auxiliary {
    fn aux_per_row(&self) -> usize {
        2
    }

    fn validate(&self) -> Result<(), &'static str> {
        if !(self.r.is_finite() && self.r > 0.0) {
            return Err("auxiliary-variable reward r must be finite and > 0");
        }
        if !(self.nu_min.is_finite() && self.nu_min > 0.0) {
            return Err("auxiliary-variable slack bound nu_min must be finite and > 0");
        }
        Ok(())
    }

    fn row_hamiltonian(&self, c: f64, aux: &[f64]) -> f64 {
        let [nu, lambda] = pair(aux);
        lambda * (c + nu * nu) - self.r * nu
    }

    fn row_stage(&self, c: f64, aux: &[f64], aux_residual: &mut [f64]) -> f64 {
        let [nu, lambda] = pair(aux);
        if let [dnu, dlambda] = aux_residual {
            *dnu = 2.0 * nu * lambda - self.r;
            *dlambda = c + nu * nu;
        }
        lambda
    }

    fn row_condense(&self, c: f64, aux: &[f64], target: &[f64], aux_out: &mut [f64]) -> f64 {
        let [nu, lambda] = pair(aux);
        let [z_nu, z_lambda] = pair(target);
        // One Newton step of the two rows from the reference towards their targets. The map
        // is affine in c, so the solver's forward differences along u are exact for it
        // whatever their step; nonlinear safeguards (clamps, exact square roots) inside it
        // made those differences wrong near an active bound, where nu is small. The
        // safeguards act in the projection after the update instead. The projection keeps the
        // reference at or above its floor (> 0); `max` also maps a NaN slack there.
        let nu_ref = nu.max(self.slack_floor(lambda.max(0.0)));
        if z_lambda > VIOLATED_ROW_FACTOR * nu_ref * nu_ref {
            return self.violated_condense(c, nu_ref, lambda, z_lambda, aux_out);
        }
        let d_nu = saturate(z_lambda - (c + nu_ref * nu_ref)) / (2.0 * nu_ref);
        let d_lambda = saturate(z_nu - (2.0 * nu_ref * lambda - self.r) - 2.0 * lambda * d_nu)
            / (2.0 * nu_ref);
        let lambda_out = saturate(lambda + d_lambda);
        if let [n, l] = aux_out {
            *n = saturate(nu_ref + d_nu);
            *l = lambda_out;
        }
        lambda_out
    }

    fn row_weight_slope(&self, c: f64, aux: &[f64], target: Option<&[f64]>) -> Option<f64> {
        // The condensed weight is affine in c on the branch chosen at the reference (see
        // `row_condense`): its slope is the coefficient of c there.
        let _ = c;
        let [nu, lambda] = pair(aux);
        let [_, z_lambda] = pair(target?);
        let nu_ref = nu.max(self.slack_floor(lambda.max(0.0)));
        Some(if z_lambda > VIOLATED_ROW_FACTOR * nu_ref * nu_ref {
            let force = lambda.max(self.r / (2.0 * nu_ref));
            saturate(force / (2.0 * z_lambda))
        } else {
            // lambda_out = lambda + (z_nu - (2 nu lambda - r) - 2 lambda d_nu) / (2 nu) with
            // d_nu = (z_lambda - c - nu^2) / (2 nu): d lambda_out / dc = lambda / (2 nu^2).
            saturate(lambda / (2.0 * nu_ref * nu_ref))
        })
    }

    fn row_init(&self, c: f64, aux: &mut [f64]) {
        // `max` also maps a NaN margin to nu_min, so the start is always on the physical branch.
        let nu = (-c).max(0.0).sqrt().max(self.nu_min);
        if let [n, l] = aux {
            *n = nu;
            *l = saturate(self.r / (2.0 * nu));
        }
    }

    fn row_project(&self, aux: &mut [f64]) {
        if let [n, l] = aux {
            *l = l.max(0.0);
            let floor = self.slack_floor(*l);
            // `is_nan` catches a NaN slack (every comparison with it is false).
            if n.is_nan() || *n < floor {
                // At the floor nu_min, a clip from a positive slack keeps nu lambda_in and so
                // the slack row's residual (the multiplier falls, the floor stays nu_min). At
                // the floor that follows the multiplier, the multiplier is kept (the slack row's
                // residual becomes -(1 - CENTRALITY) r). Either way a second projection changes
                // nothing.
                if floor == self.nu_min && *n > 0.0 {
                    *l *= *n / floor;
                }
                *n = floor;
            }
        }
    }
}

/// A row is condensed as violated ([`Auxiliary::violated_condense`]) once its target exceeds
/// this many times the slack's square: a violation of less than about `99 nu^2` (`1e-4` at
/// the floor slack `1e-3`) keeps the plain Newton step, at most this many times stiffer in
/// the multiplier than the violated rule. Measured (problems/tests/violated_start.rs,
/// reward_schedule.rs): at 1 the continuation's small overshoots of a pressed bound were
/// pulled back too softly (the adaptive reward's mass-spring passed `|v| <= 2` by 0.0066); at
/// 10 and 100 it holds as before (peak 1.9896), and the violated starts are restored without
/// rollback at 1, 2, 10 and 100 alike.
const VIOLATED_ROW_FACTOR: f64 = 100.0;

impl Auxiliary {
    /// [`Method::row_condense`] for a row whose reference violates the bound: the target of
    /// the row `c + nu^2` exceeds [`VIOLATED_ROW_FACTOR`] `nu^2`, so `c > 0`. No
    /// real slack meets that row; the plain Newton step asks the slack for the whole residual
    /// (`d_nu = (z - c - nu^2) / (2 nu)`, far below zero) and the multiplier for
    /// `lambda / (2 nu^2)` per unit of `c`, which at a floor slack made the multiplier grow
    /// without bound and the GMRES operator useless. Here the slack's square in that
    /// stiffness is taken at the row's target `z`, the residual the row still has: the
    /// multiplier moves by `lambda / (2 z)` per unit of `c`, so while the violation does not
    /// decay at the rate `zeta` it grows at about `zeta / 2` (from at least `r / (2 nu)`, the
    /// multiplier that meets the slack row); at `z = nu^2` the map would be the Newton step's.
    /// The slack is only allowed to shrink (by the Newton step, the projection floors it);
    /// its own row is not asked for while the bound is violated. Affine in `c`, like the
    /// Newton step, so the solver's forward differences of the weight stay exact.
    fn violated_condense(
        &self,
        c: f64,
        nu_ref: f64,
        lambda: f64,
        z_lambda: f64,
        aux_out: &mut [f64],
    ) -> f64 {
        let square = nu_ref * nu_ref;
        let force = lambda.max(self.r / (2.0 * nu_ref));
        let stiffness = force / (2.0 * z_lambda);
        let lambda_out = saturate(lambda + saturate(stiffness * saturate(c + square - z_lambda)));
        let newton = nu_ref + saturate(z_lambda - (c + square)) / (2.0 * nu_ref);
        if let [n, l] = aux_out {
            *n = newton.min(nu_ref);
            *l = lambda_out;
        }
        lambda_out
    }

    /// The fraction of the slack row's solution `r / (2 lambda_in)` below which the projection
    /// does not let the slack fall. 0.5 let the slack shrink fast enough, on a start outside
    /// the bound, to need a second rollback (problems/tests/infeasible_start.rs); 0.9 does not.
    pub const CENTRALITY: f64 = 0.9;
    /// Absolute lower bound of the slack (keeps the condensing's `1 / (2 nu)` finite).
    pub const SLACK_FLOOR: f64 = 1e-12;

    /// Lower bound of the slack at multiplier `lambda >= 0`: `nu_min` while the multiplier is
    /// small, `CENTRALITY * r / (2 lambda)` (a fixed fraction of the slack that meets the slack
    /// row at this multiplier) once that is smaller, never below [`Auxiliary::SLACK_FLOOR`].
    pub fn slack_floor(&self, lambda: f64) -> f64 {
        let central = Self::CENTRALITY * self.r / (2.0 * lambda);
        // `min` with a NaN or infinite quotient (lambda = 0) gives nu_min.
        self.nu_min.min(central).max(Self::SLACK_FLOOR)
    }
}

/// A reward that decays over a closed loop from a large start value, at which the
/// continuation follows a pressed bound easily but the slack's margin keeps the solution off
/// the bound, towards a small end value, at which the bound is reached:
///
/// ```text
/// r(t) = end + (start - end) exp(-(t - t_0) / time_constant)
/// ```
///
/// Like an interior point method's barrier parameter, but along the closed loop: each update
/// sees the reward as a constant parameter, set before it (by a step hook through
/// `StepContext::set_param`, see [`RewardSchedule::apply`]). The solver's time derivative does
/// not include the reward's rate: the slack row `2 nu lambda_in - r` then lags by
/// `-dr/dt / zeta`, a fraction `1 / (zeta time_constant)` of the decaying part of the reward
/// (below 1 % whenever `time_constant > 100 / zeta`), which the row's own decay at the rate
/// `zeta` removes once the reward has settled.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RewardSchedule {
    /// The reward at `t_0`.
    pub start: f64,
    /// The reward the schedule tends to.
    pub end: f64,
    /// Time constant of the decay.
    pub time_constant: f64,
    /// Start time `t_0` (the reward is `start` before it).
    pub t0: f64,
}

impl RewardSchedule {
    /// The schedule from `start` to `end` with the documented rule for the time constant: the
    /// horizon length `horizon` (the time over which the solution's first part is replaced).
    pub fn over_horizon(start: f64, end: f64, horizon: f64) -> Self {
        Self {
            start,
            end,
            time_constant: horizon,
            t0: 0.0,
        }
    }

    /// Checks the values: rewards finite and `> 0`, `start >= end`, time constant finite and
    /// `> 0`, `t0` finite; the message names the offending value.
    pub fn validate(&self) -> Result<(), &'static str> {
        for r in [self.start, self.end] {
            if !(r.is_finite() && r > 0.0) {
                return Err("reward schedule: start and end rewards must be finite and > 0");
            }
        }
        if self.start < self.end {
            return Err("reward schedule: start reward must be at least the end reward");
        }
        if !(self.time_constant.is_finite() && self.time_constant > 0.0) {
            return Err("reward schedule: time constant must be finite and > 0");
        }
        if !self.t0.is_finite() {
            return Err("reward schedule: start time t0 must be finite");
        }
        Ok(())
    }

    /// The reward at time `t` (`start` before `t0`).
    pub fn at(&self, t: f64) -> f64 {
        let elapsed = (t - self.t0).max(0.0);
        self.end + (self.start - self.end) * (-elapsed / self.time_constant).exp()
    }

    /// Sets the reward parameter `reward` (resolved once with `ClosedLoop::param_index`) to
    /// its value at the step's time; call it from the closed loop's step hook. Allocation-free.
    pub fn apply(
        &self,
        ctx: &mut crate::closed_loop::StepContext<'_>,
        reward: crate::compose::ParamIndex,
    ) -> Result<(), crate::compose::ComposeError> {
        let r = self.at(ctx.t);
        ctx.set_param(reward, &[r])
    }
}

/// A reward adapted along the closed loop from the continuation's own residual, like an
/// interior point method's barrier parameter update (the closed loop runs it,
/// [`crate::closed_loop::ClosedLoop::adapt_rewards`]): it starts at `start` and, after each
/// update, falls by the factor `decrease` while `||F|| <= tracking * r` (the continuation
/// follows the conditions to a small fraction of the reward), and holds while it does not
/// (also after a failed update: a NaN residual). It never falls below `floor`.
///
/// The residual is compared with the reward because the slack row `2 nu lambda_in - r` is in
/// the reward's units, and because each change of the reward moves that row by the change: a
/// fall faster than the continuation's rate `zeta` shows up in `||F||` and stops the fall. It
/// never rises: a rise moves the row too, which the comparison reads as not tracking and
/// answers with a further rise (measured on the double integrator of BENCHMARKS.md: the
/// reward ran away to 1e6). Allocation-free.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdaptiveReward {
    /// The reward at the first update.
    pub start: f64,
    /// The lowest reward.
    pub floor: f64,
    /// Factor per update while tracking, in `(0, 1]`.
    pub decrease: f64,
    /// `||F|| <= tracking * r` counts as tracking (`> 0`).
    pub tracking: f64,
}

impl AdaptiveReward {
    /// The documented start: this many times the floor (the reward the row ends at).
    pub const START_RATIO: f64 = 1e4;
    /// The documented tracking level: the reward holds while `||F||` exceeds the reward
    /// itself (the continuation is far from the conditions: a hard stretch, a failed
    /// update), and falls otherwise.
    pub const TRACKING: f64 = 1.0;

    /// The documented rule for a row whose reward (its end value) is `floor`, under a solver
    /// with update interval `dt` and horizon length `horizon`: start at
    /// [`AdaptiveReward::START_RATIO`] times `floor` and fall with the horizon as time
    /// constant while `||F||` is at most [`AdaptiveReward::TRACKING`] times the reward.
    ///
    /// The horizon is the time over which the solution's first part is replaced: a reward
    /// that falls over it is still large while the first hard presses of a bound come and go
    /// (a quarter of it let the swing-up of the docs overshoot its bound), whatever the
    /// continuation's rate `zeta`. A time constant tied to `zeta` instead (`10 / zeta`, the
    /// rule before) fell within tens of milliseconds at `zeta = 1000` and hardly at all at
    /// `zeta = 1`.
    pub fn rule(floor: f64, dt: f64, horizon: f64) -> Self {
        Self {
            start: Self::START_RATIO * floor,
            floor,
            decrease: (-dt / horizon).exp(),
            tracking: Self::TRACKING,
        }
    }

    /// [`AdaptiveReward::rule`] for a solver of `settings` (its interval and horizon), as a
    /// function of the floor: the rule the control loops give a reward left to the default.
    pub fn rule_for(settings: &crate::solver::Settings) -> impl Fn(f64) -> Self + Copy + use<> {
        let (dt, horizon) = (settings.dt, settings.horizon);
        move |floor| Self::rule(floor, dt, horizon)
    }

    /// Checks the values (rewards finite and `> 0`, `start >= floor`, `decrease` in
    /// `(0, 1]`, tracking finite and `> 0`); the message names the offending value.
    pub fn validate(&self) -> Result<(), &'static str> {
        for r in [self.start, self.floor] {
            if !(r.is_finite() && r > 0.0) {
                return Err("adaptive reward: start and floor must be finite and > 0");
            }
        }
        if self.start < self.floor {
            return Err("adaptive reward: start must be at least the floor");
        }
        if !(self.decrease > 0.0 && self.decrease <= 1.0) {
            return Err("adaptive reward: decrease factor must be in (0, 1]");
        }
        if !(self.tracking.is_finite() && self.tracking > 0.0) {
            return Err("adaptive reward: tracking level must be finite and > 0");
        }
        Ok(())
    }

    /// The reward after an update with residual `f_norm` at reward `r`.
    pub fn next(&self, r: f64, f_norm: f64) -> f64 {
        // A NaN residual compares false: the reward holds.
        if f_norm <= self.tracking * r {
            (r * self.decrease).max(self.floor)
        } else {
            r
        }
    }
}

fn pair(aux: &[f64]) -> [f64; 2] {
    match aux {
        [nu, lambda] => [*nu, *lambda],
        _ => [f64::NAN; 2],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::inequality::testutil::{EXTREME, fd_weight};

    const A: Auxiliary = Auxiliary {
        r: 0.05,
        nu_min: 1e-3,
    };

    #[test]
    fn weight_and_rows_are_derivatives_of_the_term() {
        let aux = [0.7, 0.2];
        let c = -0.3;
        let mut res = [0.0; 2];
        let v = A.row_stage(c, &aux, &mut res);
        assert_eq!(v, 0.2);
        assert!((v - fd_weight(&A, c, &aux, 1e-6)).abs() < 1e-9);
        let h = 1e-6;
        let d = |k: usize| {
            let (mut p, mut m) = (aux, aux);
            p[k] += h;
            m[k] -= h;
            (A.row_hamiltonian(c, &p) - A.row_hamiltonian(c, &m)) / (2.0 * h)
        };
        assert!((res[0] - d(0)).abs() < 1e-9);
        assert!((res[1] - d(1)).abs() < 1e-9);
        assert!((res[0] - (2.0 * 0.7 * 0.2 - 0.05)).abs() < 1e-15);
        assert!((res[1] - (-0.3 + 0.49)).abs() < 1e-15);
    }

    #[test]
    fn start_values_solve_the_rows_when_feasible() {
        for c in [-4.0, -1.0, -1e-2, -1e-6] {
            let mut aux = [0.0; 2];
            A.row_init(c, &mut aux);
            assert!(aux[0] > 0.0 && aux[1] > 0.0);
            let mut res = [0.0; 2];
            A.row_stage(c, &aux, &mut res);
            assert!(res[0].abs() < 1e-12, "c={c} {res:?}");
            if -c >= A.nu_min * A.nu_min {
                assert!(res[1].abs() < 1e-12, "c={c} {res:?}");
            }
        }
    }

    #[test]
    fn start_values_on_violation_use_nu_min() {
        let mut aux = [0.0; 2];
        A.row_init(0.5, &mut aux);
        assert_eq!(aux, [1e-3, 25.0]);
        A.row_init(f64::NAN, &mut aux);
        assert_eq!(aux[0], 1e-3);
    }

    #[test]
    fn projection_clips_the_slack_and_keeps_the_multiplier_non_negative() {
        let mut aux = [-0.5, -3.0];
        A.row_project(&mut aux);
        assert_eq!(aux, [1e-3, 0.0]);
        let mut aux = [0.4, 1.0];
        A.row_project(&mut aux);
        assert_eq!(aux, [0.4, 1.0]);
        // A small multiplier: the floor is nu_min, and a clip from a positive slack keeps
        // nu * lambda_in, so the slack row's residual.
        let mut aux = [2.5e-4, 8.0];
        A.row_project(&mut aux);
        assert_eq!(aux[0], 1e-3);
        assert!((aux[0] * aux[1] - 2.5e-4 * 8.0).abs() < 1e-18);
        let again = aux;
        A.row_project(&mut aux);
        assert_eq!(aux, again, "idempotent");
        let mut aux = [f64::NAN, 1.0];
        A.row_project(&mut aux);
        assert_eq!(aux[0], 1e-3);
        let mut aux = [f64::NAN, f64::NAN];
        A.row_project(&mut aux);
        assert_eq!(aux, [1e-3, 0.0]);
    }

    #[test]
    fn slack_floor_follows_a_large_multiplier() {
        // Above 0.9 r / (2 nu_min) = 22.5 the floor is 0.9 of the slack that meets the slack
        // row, so that row can be met at any multiplier: r / (2 nu_min) = 25 is no longer a limit.
        for lambda in [50.0, 1e3, 1e6] {
            let floor = A.slack_floor(lambda);
            let solving = A.r / (2.0 * lambda);
            assert!((floor - Auxiliary::CENTRALITY * solving).abs() < 1e-15 * solving);
            let mut aux = [-1.0, lambda];
            A.row_project(&mut aux);
            assert_eq!(aux, [floor, lambda]);
            // The slack that meets the row is kept as it is.
            let mut aux = [solving, lambda];
            A.row_project(&mut aux);
            assert_eq!(aux, [solving, lambda]);
            let mut res = [0.0; 2];
            A.row_stage(-solving * solving, &aux, &mut res);
            assert!(res[0].abs() < 1e-15 && res[1].abs() < 1e-15, "{res:?}");
        }
        assert_eq!(A.slack_floor(0.0), A.nu_min);
        assert_eq!(A.slack_floor(f64::INFINITY), Auxiliary::SLACK_FLOOR);
    }

    #[test]
    fn condensing_at_the_own_residual_returns_the_reference() {
        let (aux, c) = ([0.7, 0.2], -0.3);
        let mut res = [0.0; 2];
        A.row_stage(c, &aux, &mut res);
        let mut out = [0.0; 2];
        let v = A.row_condense(c, &aux, &res, &mut out);
        assert!((out[0] - aux[0]).abs() < 1e-15 && (out[1] - aux[1]).abs() < 1e-15);
        assert_eq!(v, out[1]);
    }

    #[test]
    fn condensed_values_meet_the_target_to_second_order() {
        // From the reference, move c and the target by eps: the rows at the condensed values
        // equal the target up to O(eps^2) (one Newton step of a smooth system).
        let (aux, c) = ([0.7, 0.2], -0.3);
        let mut r0 = [0.0; 2];
        A.row_stage(c, &aux, &mut r0);
        let mut errors = Vec::new();
        for eps in [1e-2, 1e-3] {
            let target = [r0[0] - 0.5 * eps, r0[1] + 0.3 * eps];
            let mut out = [0.0; 2];
            A.row_condense(c + eps, &aux, &target, &mut out);
            let mut r = [0.0; 2];
            A.row_stage(c + eps, &out, &mut r);
            errors.push((r[0] - target[0]).abs() + (r[1] - target[1]).abs());
        }
        assert!(errors[0] < 1e-3, "{errors:?}");
        assert!(errors[1] < errors[0] / 50.0, "second order: {errors:?}");
    }

    #[test]
    fn finite_for_extreme_inputs() {
        for c in EXTREME {
            let mut aux = [0.0; 2];
            A.row_init(c, &mut aux);
            assert!(aux.iter().all(|a| a.is_finite()), "c={c}");
            let mut res = [0.0; 2];
            assert!(A.row_stage(c, &aux, &mut res).is_finite());
            assert!(res.iter().all(|a| a.is_finite()), "c={c} {res:?}");
            for z in [[0.0, 0.0], [c, -c], [f64::MAX, f64::MAX]] {
                let mut out = [0.0; 2];
                assert!(A.row_condense(c, &aux, &z, &mut out).is_finite());
                assert!(out.iter().all(|a| a.is_finite()), "c={c} z={z:?} {out:?}");
            }
        }
    }

    #[test]
    fn reward_schedule_decays_from_start_to_end() {
        let s = RewardSchedule {
            start: 10.0,
            end: 1e-3,
            time_constant: 2.0,
            t0: 1.0,
        };
        assert!(s.validate().is_ok());
        assert_eq!(s.at(-5.0), 10.0, "start value before t0");
        assert_eq!(s.at(1.0), 10.0);
        let one_tau = 1e-3 + (10.0 - 1e-3) * (-1.0f64).exp();
        assert!((s.at(3.0) - one_tau).abs() < 1e-12);
        assert!((s.at(1e3) - 1e-3).abs() < 1e-15);
        let mut last = f64::INFINITY;
        for k in 0..100 {
            let r = s.at(k as f64 * 0.1);
            assert!(r <= last && r >= s.end, "monotone towards the end value");
            last = r;
        }
        assert_eq!(
            RewardSchedule::over_horizon(3.0, 0.1, 0.8),
            RewardSchedule {
                start: 3.0,
                end: 0.1,
                time_constant: 0.8,
                t0: 0.0
            }
        );
    }

    #[test]
    fn adaptive_reward_falls_while_tracking_and_holds_otherwise() {
        let a = AdaptiveReward::rule(1e-3, 0.01, 0.1);
        assert!(a.validate().is_ok());
        assert_eq!(a.start, 10.0);
        assert!((a.decrease - (-0.1f64).exp()).abs() < 1e-15);
        // Tracking: ||F|| <= r.
        assert!((a.next(10.0, 10.0) - 10.0 * a.decrease).abs() < 1e-15);
        assert_eq!(a.next(10.0, 10.1), 10.0, "holds above the tracking level");
        assert_eq!(a.next(10.0, f64::NAN), 10.0, "holds after a failed update");
        assert_eq!(a.next(1.01e-3, 0.0), 1e-3, "never below the floor");
        let mut r = a.start;
        for _ in 0..1000 {
            r = a.next(r, 0.0);
        }
        assert_eq!(r, a.floor);
        let bad = [
            (AdaptiveReward { floor: 0.0, ..a }, "floor"),
            (AdaptiveReward { start: 1e-4, ..a }, "at least"),
            (AdaptiveReward { decrease: 1.5, ..a }, "decrease"),
            (
                AdaptiveReward {
                    tracking: f64::NAN,
                    ..a
                },
                "tracking",
            ),
        ];
        for (b, word) in bad {
            assert!(b.validate().unwrap_err().contains(word), "{b:?}");
        }
    }

    #[test]
    fn invalid_reward_schedules_are_named() {
        let ok = RewardSchedule::over_horizon(1.0, 1e-3, 1.0);
        let bad = [
            (RewardSchedule { end: 0.0, ..ok }, "end"),
            (
                RewardSchedule {
                    start: f64::NAN,
                    ..ok
                },
                "start",
            ),
            (RewardSchedule { start: 1e-4, ..ok }, "at least"),
            (
                RewardSchedule {
                    time_constant: 0.0,
                    ..ok
                },
                "time constant",
            ),
            (
                RewardSchedule {
                    t0: f64::INFINITY,
                    ..ok
                },
                "t0",
            ),
        ];
        for (s, word) in bad {
            assert!(s.validate().unwrap_err().contains(word), "{s:?}");
        }
    }

    #[test]
    fn invalid_parameters_are_named() {
        assert!(
            Auxiliary {
                r: 0.0,
                nu_min: 1e-3
            }
            .validate()
            .unwrap_err()
            .contains(" r ")
        );
        assert!(
            Auxiliary {
                r: 1.0,
                nu_min: -1.0
            }
            .validate()
            .unwrap_err()
            .contains("nu_min")
        );
    }
}
