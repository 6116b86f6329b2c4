//! Statistics of a closed-loop run ([`RunStats`]) in numbers and in words.

use std::fmt;

use denmpc::closed_loop::ClosedLoop;
use denmpc::solver::Shooting;

use crate::stats::{median, median_usize};

/// `cmscgmres` (multiple shooting) or `cgmres` (single shooting).
pub fn solver_name(s: Shooting) -> &'static str {
    match s {
        Shooting::Multiple => "cmscgmres",
        Shooting::Single => "cgmres",
    }
}

/// What one closed-loop run cost and how it went.
#[derive(Clone, Debug, PartialEq)]
pub struct RunStats {
    /// The run's label.
    pub label: String,
    /// `cmscgmres` or `cgmres`.
    pub solver: &'static str,
    /// `modular` (a runtime [`denmpc::Composition`]) or `fixed` (an `ocp!` composition).
    pub composition: &'static str,
    /// Largest number of agents at any time.
    pub agents: usize,
    /// Horizon stages N.
    pub stages: usize,
    /// GMRES iteration cap.
    pub kmax: usize,
    /// Updates the solver ran.
    pub updates: usize,
    /// Update wall time: mean (µs).
    pub mean_us: f64,
    /// Median (µs).
    pub p50_us: f64,
    /// 99th percentile (µs).
    pub p99_us: f64,
    /// Maximum (µs).
    pub max_us: f64,
    /// Allocations of the recorded steps (their event phases excluded) per step; each step
    /// runs one update. Zero unless the counting allocator is installed (the `denmpc` binary
    /// installs it).
    pub allocs_per_update: f64,
    /// Largest allocation count inside one `Solver::update`.
    pub max_update_allocations: u64,
    /// Steps that allocated outside their event phase.
    pub steps_with_allocations: usize,
    /// Updates in which the solver rolled back and recovered.
    pub recoveries: usize,
    /// Updates refused (fallback control applied).
    pub refused: usize,
    /// Events applied.
    pub events_applied: usize,
    /// Events refused.
    pub events_failed: usize,
    /// Mean GMRES iterations per update.
    pub gmres_iterations: f64,
    /// `||F||` of the last update.
    pub final_f_norm: f64,
    /// Largest `||F||`.
    pub max_f_norm: f64,
    /// Updates whose GMRES met its tolerance.
    pub converged: usize,
    /// Updates whose GMRES stopped at `kmax` without meeting `rtol`.
    pub max_iterations: usize,
}

impl RunStats {
    /// The statistics of a run that has been run.
    pub fn of(label: &str, cl: &ClosedLoop) -> Self {
        let s = cl.summary();
        let r = cl.record();
        let settings = cl.solver().settings();
        let allocs: u64 = r.allocations().iter().sum();
        let agents = r
            .segments()
            .iter()
            .map(|s| s.agents.len())
            .max()
            .unwrap_or(0);
        let us = |d: std::time::Duration| d.as_secs_f64() * 1e6;
        Self {
            label: label.to_owned(),
            solver: solver_name(settings.shooting),
            composition: "modular",
            agents,
            stages: settings.stages,
            kmax: settings.kmax,
            updates: s.updates,
            mean_us: us(s.update_mean),
            p50_us: us(s.update_p50),
            p99_us: us(s.update_p99),
            max_us: us(s.update_max),
            allocs_per_update: if r.is_empty() {
                0.0
            } else {
                allocs as f64 / r.len() as f64
            },
            max_update_allocations: s.max_update_allocations,
            steps_with_allocations: s.steps_with_allocations,
            recoveries: s.recoveries,
            refused: s.refused,
            events_applied: s.events_applied,
            events_failed: s.events_failed,
            gmres_iterations: if r.is_empty() {
                0.0
            } else {
                r.gmres_iterations()
                    .iter()
                    .map(|&k| f64::from(k))
                    .sum::<f64>()
                    / r.len() as f64
            },
            final_f_norm: s.final_f_norm,
            max_f_norm: s.max_f_norm,
            converged: s.converged,
            max_iterations: s.max_iterations,
        }
    }

    /// Field-wise median of repetitions of the same run (the first one's names and settings;
    /// counts and times are medians). `None` for no repetitions.
    pub fn median_of(reps: &[Self]) -> Option<Self> {
        let first = reps.first()?;
        let f = |g: fn(&Self) -> f64| median(&reps.iter().map(g).collect::<Vec<_>>());
        let n = |g: fn(&Self) -> usize| median_usize(&reps.iter().map(g).collect::<Vec<_>>());
        Some(Self {
            agents: n(|s| s.agents),
            updates: n(|s| s.updates),
            mean_us: f(|s| s.mean_us),
            p50_us: f(|s| s.p50_us),
            p99_us: f(|s| s.p99_us),
            max_us: f(|s| s.max_us),
            allocs_per_update: f(|s| s.allocs_per_update),
            max_update_allocations: reps
                .iter()
                .map(|s| s.max_update_allocations)
                .max()
                .unwrap_or(0),
            steps_with_allocations: n(|s| s.steps_with_allocations),
            recoveries: n(|s| s.recoveries),
            refused: n(|s| s.refused),
            gmres_iterations: f(|s| s.gmres_iterations),
            final_f_norm: f(|s| s.final_f_norm),
            max_f_norm: f(|s| s.max_f_norm),
            converged: n(|s| s.converged),
            max_iterations: n(|s| s.max_iterations),
            ..first.clone()
        })
    }
}

/// A duration in microseconds for people: `12.3 µs`, `1.234 ms`.
pub fn human_us(us: f64) -> String {
    if !us.is_finite() {
        "-".to_owned()
    } else if us >= 1000.0 {
        format!("{:.3} ms", us / 1000.0)
    } else if us >= 100.0 {
        format!("{us:.0} µs")
    } else {
        format!("{us:.1} µs")
    }
}

impl fmt::Display for RunStats {
    /// The run in a few lines: size, update outcomes, update times, allocations, `||F||`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let r = self;
        writeln!(
            f,
            "run {}: {} updates, {}, {} composition, {} agent{}, N {}, kmax {}",
            r.label,
            r.updates,
            r.solver,
            r.composition,
            r.agents,
            if r.agents == 1 { "" } else { "s" },
            r.stages,
            r.kmax
        )?;
        writeln!(
            f,
            "  updates: {} converged, {} stopped at kmax, {} recovered, {} refused",
            r.converged, r.max_iterations, r.recoveries, r.refused
        )?;
        writeln!(
            f,
            "  update time: mean {}, p50 {}, p99 {}, max {}",
            human_us(r.mean_us),
            human_us(r.p50_us),
            human_us(r.p99_us),
            human_us(r.max_us)
        )?;
        writeln!(
            f,
            "  allocations per update: {} (largest in one update {}, steps that allocated {})",
            trim_float(r.allocs_per_update),
            r.max_update_allocations,
            r.steps_with_allocations
        )?;
        write!(
            f,
            "  events {} applied / {} refused, GMRES iterations {:.2} per update, ||F|| final {:.3e} (max {:.3e})",
            r.events_applied, r.events_failed, r.gmres_iterations, r.final_f_norm, r.max_f_norm
        )
    }
}

/// `0`, `0.5`, `12.25`: a float without trailing zeros (three decimals at most).
pub fn trim_float(v: f64) -> String {
    if !v.is_finite() {
        return "-".to_owned();
    }
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s.is_empty() || s == "-" {
        "0".to_owned()
    } else {
        s.to_owned()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floats_and_durations_for_people() {
        assert_eq!(trim_float(0.0), "0");
        assert_eq!(trim_float(2.5), "2.5");
        assert_eq!(trim_float(1.0 / 3.0), "0.333");
        assert_eq!(human_us(12.34), "12.3 µs");
        assert_eq!(human_us(250.4), "250 µs");
        assert_eq!(human_us(1234.5), "1.234 ms");
    }
}
