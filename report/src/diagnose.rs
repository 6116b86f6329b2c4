//! What a run's record says about the controller, in words a user can act on.
//!
//! [`Diagnosis::of`] looks at the outcome of every update, the optimality residual `||F||`,
//! the constraint values and the settings, and reports findings with their likely causes:
//! most updates stopping at `kmax`, a large or growing `||F||`, recoveries, refused updates,
//! violated constraints, update times beyond the control interval, refused events. The
//! thresholds are [`Thresholds`]; `||F||` has no natural scale, so "large" is an absolute
//! threshold the user can change.

use std::fmt;

use denmpc::Ocp;
use denmpc::closed_loop::{ClosedLoop, StepStatus};
use denmpc::solver::Status;

use crate::constraints::{self, BlockValues};
use crate::stats::quantile;
use crate::summary::human_us;

/// When a finding is reported.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Thresholds {
    /// Share of updates at `kmax` above which it is reported (default 0.5).
    pub max_iterations_share: f64,
    /// `||F||` over the last tenth of the run (median) above which it is "large" (default 1).
    pub large_residual: f64,
    /// Growth of `||F||` (median of the last tenth over that of the first) reported (default 10).
    pub residual_growth: f64,
    /// Constraint violation `c > tolerance` reported (default 1e-3).
    pub violation: f64,
}

impl Default for Thresholds {
    fn default() -> Self {
        Self {
            max_iterations_share: 0.5,
            large_residual: 1.0,
            residual_growth: 10.0,
            violation: 1e-3,
        }
    }
}

/// One finding: what was seen, and what may cause it.
#[derive(Clone, Debug, PartialEq)]
pub struct Finding {
    /// What the record shows, with numbers.
    pub what: String,
    /// Likely causes and what to try, most likely first.
    pub causes: Vec<String>,
}

/// The findings of a run (empty: nothing unusual).
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Diagnosis {
    /// The findings, most important first.
    pub findings: Vec<Finding>,
}

impl fmt::Display for Diagnosis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.findings.is_empty() {
            return writeln!(f, "  diagnosis: nothing unusual");
        }
        for x in &self.findings {
            writeln!(f, "  warning: {}", x.what)?;
            if !x.causes.is_empty() {
                writeln!(f, "    likely causes:")?;
                for c in &x.causes {
                    writeln!(f, "    - {c}")?;
                }
            }
        }
        Ok(())
    }
}

/// A share in percent: whole numbers, one decimal near 0 % and 100 % (so that 599 of 600 is
/// not "100 %").
fn pct(share: f64) -> String {
    let p = 100.0 * share;
    if (99.5..100.0).contains(&p) || (p > 0.0 && p < 0.5) {
        format!("{p:.1} %")
    } else {
        format!("{p:.0} %")
    }
}

/// Median of `v[a..b]`'s finite values (NaN for none).
fn median_of(v: &[f64], a: usize, b: usize) -> f64 {
    quantile(&v[a.min(v.len())..b.min(v.len())], 0.5)
}

/// The spread of the cost weights (parameters named `weight*`): `(smallest nonzero, largest)`
/// absolute entry over every live component.
fn weight_spread(cl: &ClosedLoop) -> Option<(f64, f64)> {
    let c = cl.composition();
    let mut lo = f64::INFINITY;
    let mut hi = 0.0f64;
    for &h in c.handles() {
        let (Ok(info), Ok(p)) = (c.info(h), c.params(h)) else {
            continue;
        };
        for pi in info.params.iter().filter(|p| p.name.starts_with("weight")) {
            for &w in &p[pi.offset..pi.offset + pi.len] {
                if w != 0.0 && w.is_finite() {
                    lo = lo.min(w.abs());
                    hi = hi.max(w.abs());
                }
            }
        }
    }
    (hi > 0.0).then_some((lo, hi))
}

impl Diagnosis {
    /// The findings of `cl`'s record with the default [`Thresholds`].
    pub fn of(cl: &ClosedLoop) -> Self {
        Self::with(cl, &Thresholds::default(), &constraints::values(cl))
    }

    /// The findings with thresholds `th` and constraint values already computed.
    pub fn with(cl: &ClosedLoop, th: &Thresholds, constraints: &[BlockValues]) -> Self {
        let r = cl.record();
        let s = cl.summary();
        let set = cl.solver().settings();
        let dims = cl.composition().dims();
        let mut findings = Vec::new();
        let n = r.len();
        if n == 0 {
            return Self::default();
        }
        let gmres_dim = set.stages * (dims.nu + dims.neq + dims.naux);
        let zeta_dt = set.zeta * set.dt;
        let spread = weight_spread(cl);
        let badly_scaled = spread.filter(|(lo, hi)| hi / lo > 1e4);
        let scaled = |causes: &mut Vec<String>| {
            if let Some((lo, hi)) = badly_scaled {
                causes.push(format!(
                    "badly scaled weights: the cost weights range from {lo:.1e} to {hi:.1e} (ratio {:.0e}); scale states, controls and weights to similar magnitudes",
                    hi / lo
                ));
            }
        };
        let first_status = |pred: &dyn Fn(&StepStatus) -> bool| {
            r.status()
                .iter()
                .position(pred)
                .map(|k| (r.time()[k], r.status()[k]))
        };

        if s.refused > 0 {
            let first = first_status(&|st| matches!(st, StepStatus::Refused(_)));
            let (t, why) = match first {
                Some((t, StepStatus::Refused(e))) => (t, e.to_string()),
                _ => (f64::NAN, String::new()),
            };
            findings.push(Finding {
                what: format!(
                    "{} of {n} updates were refused and the fallback control applied (first at t = {t:.3} s: {why})",
                    s.refused
                ),
                causes: vec![
                    "a measurement that is not finite (a sensor fault, a plant that diverged)".into(),
                    "a solver that could not be initialised at the measurement (see the initialisation error)".into(),
                ],
            });
        }
        if s.recoveries > 0 {
            let first =
                first_status(&|st| matches!(st, StepStatus::Solved(Status::Recovered { .. })));
            let what = match first {
                Some((t, StepStatus::Solved(Status::Recovered { cause, .. }))) => {
                    format!(" (first at t = {t:.3} s: {cause:?})")
                }
                _ => String::new(),
            };
            let mut causes = vec![format!(
                "||F|| beyond max_residual = {:.1e} or non-finite values: a diverging continuation; try a smaller zeta dt (now {zeta_dt:.3}) or a shorter horizon",
                set.max_residual
            )];
            causes.push("an infeasible or conflicting constraint".into());
            scaled(&mut causes);
            findings.push(Finding {
                what: format!(
                    "{} of {n} updates rolled back and recovered{what}",
                    s.recoveries
                ),
                causes,
            });
        }

        // kmax.
        let share = if s.updates > 0 {
            s.max_iterations as f64 / s.updates as f64
        } else {
            0.0
        };
        let tenth = (n / 10).max(1);
        let f_start = median_of(r.f_norm(), 0, tenth);
        let f_end = median_of(r.f_norm(), n - tenth, n);
        let large = f_end > th.large_residual;
        if share > th.max_iterations_share {
            let mut causes = Vec::new();
            if large {
                if set.kmax < gmres_dim {
                    causes.push(format!(
                        "kmax = {} is small against the GMRES dimension N nw = {gmres_dim}: raise kmax (each iteration costs one directional derivative)",
                        set.kmax
                    ));
                }
                scaled(&mut causes);
                causes.push(
                    "a poorly conditioned problem (units of very different magnitude, weights near zero)".into(),
                );
            } else {
                causes.push(format!(
                    "rtol = {:.0e} is tighter than GMRES gets in kmax = {} iterations (of at most N nw = {gmres_dim}); ||F|| stays small (final {:.2e}), so this is normal for a small kmax and harmless here (loosen rtol or raise kmax to silence it)",
                    set.rtol, set.kmax, s.final_f_norm
                ));
            }
            findings.push(Finding {
                what: format!(
                    "{} of the updates ({} of {}) stopped at kmax = {} without meeting rtol = {:.0e}",
                    pct(share),
                    s.max_iterations,
                    s.updates,
                    set.kmax,
                    set.rtol
                ),
                causes,
            });
        }

        // ||F||.
        let grows = f_start > 0.0 && f_end / f_start > th.residual_growth;
        if large || grows {
            let what = if large {
                format!(
                    "||F|| stays large: median {f_end:.2e} over the last tenth of the run (threshold {:.1e}; max {:.2e}); the applied controls are far from optimal",
                    th.large_residual, s.max_f_norm
                )
            } else {
                format!(
                    "||F|| grows over the run: median {f_start:.2e} in the first tenth, {f_end:.2e} in the last"
                )
            };
            let mut causes = Vec::new();
            if grows && !large {
                if let Some(last) = cl.event_log().last() {
                    causes.push(format!(
                        "a change the continuation is still absorbing: {} event(s), the last at t = {:.3} s",
                        cl.event_log().len(),
                        last.t
                    ));
                }
                causes.push(
                    "a disturbance or model mismatch in the plant that the prediction model does not know".into(),
                );
            }
            if zeta_dt > 1.0 {
                causes.push(format!(
                    "zeta dt = {zeta_dt:.3} > 1: past the stability edge of the explicit continuation step; lower zeta or dt"
                ));
            } else if zeta_dt < 0.05 {
                causes.push(format!(
                    "zeta dt = {zeta_dt:.3} is small: the continuation removes only {:.1} % of ||F|| per update; raise zeta (at most 1/dt = {:.0}, the stability edge of the explicit step)",
                    100.0 * zeta_dt,
                    1.0 / set.dt
                ));
            } else {
                causes.push(format!(
                    "zeta dt = {zeta_dt:.3}: within range; a disturbance or a target jump faster than the continuation follows"
                ));
            }
            if share > th.max_iterations_share && set.kmax < gmres_dim {
                causes.push(format!(
                    "kmax = {} too small: {} of the updates stopped at it",
                    set.kmax,
                    pct(share)
                ));
            }
            let violated: Vec<String> = constraints
                .iter()
                .filter(|b| b.inequality || !b.rows.is_empty())
                .filter_map(|b| {
                    let v = if b.inequality {
                        b.max_from(n - tenth)
                    } else {
                        b.rows
                            .iter()
                            .flat_map(|r| r.iter().skip(n - tenth))
                            .map(|v| v.abs())
                            .filter(|v| v.is_finite())
                            .fold(f64::NEG_INFINITY, f64::max)
                    };
                    (v > th.violation)
                        .then(|| format!("`{}` of `{}` ({v:.2e})", b.block, b.component))
                })
                .collect();
            if !violated.is_empty() {
                causes.push(format!(
                    "an infeasible or conflicting constraint: {} violated at the end of the run",
                    violated.join(", ")
                ));
            }
            scaled(&mut causes);
            if badly_scaled.is_none() {
                causes.push(
                    "weights or a horizon that make the problem stiff (large weights against small ones, T long against the dynamics)".into(),
                );
            }
            findings.push(Finding { what, causes });
        }

        // Constraints violated (also when ||F|| is fine: soft methods allow it).
        for b in constraints.iter().filter(|b| b.inequality) {
            let v = b.max_from(0);
            if v > th.violation {
                let k = b
                    .rows
                    .iter()
                    .flat_map(|r| r.iter().enumerate())
                    .filter(|(_, x)| **x > th.violation)
                    .map(|(k, _)| k)
                    .min()
                    .unwrap_or(0);
                findings.push(Finding {
                    what: format!(
                        "inequality `{}` of `{}` is violated by up to {v:.3e} (first at t = {:.3} s)",
                        b.block,
                        b.component,
                        r.time().get(k).copied().unwrap_or(f64::NAN)
                    ),
                    causes: vec![
                        "a soft method (barrier relaxation delta, sigmoid, small auxiliary reward) that trades the limit against the cost: raise its weight".into(),
                        "a target outside the feasible set".into(),
                    ],
                });
            }
        }

        // Real time.
        let p99_us = s.update_p99.as_secs_f64() * 1e6;
        if p99_us > set.dt * 1e6 {
            findings.push(Finding {
                what: format!(
                    "update times exceed the control interval: p99 {} against dt = {} (in real time, updates would miss their interval)",
                    human_us(p99_us),
                    human_us(set.dt * 1e6)
                ),
                causes: vec![
                    "a debug build: build with --release".into(),
                    format!(
                        "N = {} or kmax = {} larger than the interval allows: each GMRES iteration costs one pass over the horizon",
                        set.stages, set.kmax
                    ),
                ],
            });
        }

        if s.events_failed > 0 {
            let first = cl.event_log().iter().find(|e| e.result.is_err());
            let what = match first {
                Some(e) => format!(
                    "{} event(s) refused; first at t = {:.3} s: {}",
                    s.events_failed,
                    e.t,
                    e.result
                        .as_ref()
                        .err()
                        .map(|e| e.to_string())
                        .unwrap_or_default()
                ),
                None => format!("{} event(s) refused", s.events_failed),
            };
            findings.push(Finding {
                what,
                causes: vec!["see the error: a refused event changes nothing".into()],
            });
        }
        let fallbacks = cl.fallback_lines();
        if let Some(first) = fallbacks.first() {
            findings.push(Finding {
                what: format!(
                    "{} event phase(s) restarted the solver cold by the fallback rule; first at {first}",
                    fallbacks.len()
                ),
                causes: vec![
                    "the warm start was far from the new problem's solution (a joining agent heading into a steep coupling, an unconverged loop): the restart regrows the horizon from zero".into(),
                    "to keep the warm start, raise the threshold of EventRestart::Fallback or set EventRestart::Never (check the closed loop: `denmpc bench event-strategies`)".into(),
                ],
            });
        }
        Self { findings }
    }
}
