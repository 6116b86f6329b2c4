//! The text of `denmpc run` and `denmpc check`: every run's statistics and diagnosis
//! ([`denmpc_report::RunStats`], [`denmpc_report::Diagnosis`]) with the thesis's computation
//! time, and the checks.

use std::fmt::Write as _;

pub use denmpc_report::RunStats;
pub use denmpc_report::summary::{human_us, trim_float};

use crate::scenarios::{Check, Prepared, Scenario};

/// The statistics of every run of a prepared scenario, in run order.
pub fn stats_of(p: &Prepared) -> Vec<RunStats> {
    p.runs
        .iter()
        .map(|r| RunStats::of(r.label, &r.closed_loop))
        .collect()
}

/// The run part of `denmpc run`'s summary: per run its statistics, the thesis's computation
/// time and the diagnosis.
pub fn runs_text(scenario: &Scenario, prepared: &Prepared) -> String {
    let mut s = String::new();
    for run in &prepared.runs {
        let report = denmpc_report::Report::new(&run.closed_loop).label(run.label);
        let _ = writeln!(s, "{}", report.stats());
        let _ = writeln!(s, "  (thesis t_c: {})", scenario.thesis_time);
        let _ = write!(s, "{}", report.diagnosis());
    }
    s
}

/// The check part of `denmpc run`'s summary: the verdict, then every item with its measured
/// value and bound.
pub fn check_text(check: &Check) -> String {
    let verdict = if check.passed() { "PASSED" } else { "FAILED" };
    let mut s = format!("check: {verdict}\n");
    if check.items.is_empty() {
        s.push_str("  (the check has no items)\n");
    }
    s.push_str(&check.to_string());
    s
}

/// One line of `denmpc check`: `PASS id` or `FAIL id: what (measured m, wanted b); ...` with
/// the failing items.
pub fn check_line(id: &str, check: &Check) -> String {
    if check.passed() {
        return format!("PASS {id}");
    }
    let failing: Vec<String> = check
        .items
        .iter()
        .filter(|i| !i.passed)
        .map(|i| format!("{} (measured {}, wanted {})", i.what, i.measured, i.bound))
        .collect();
    if failing.is_empty() {
        format!("FAIL {id}: the check has no items")
    } else {
        format!("FAIL {id}: {}", failing.join("; "))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_lines() {
        let mut c = Check::default();
        c.at_most("distance", 0.5, 1.0);
        assert_eq!(check_line("x", &c), "PASS x");
        c.at_least("angle", 0.1, 0.2);
        let line = check_line("x", &c);
        assert!(line.starts_with("FAIL x: angle (measured 0.1000, wanted >= 0.2000)"));
        assert!(!line.contains("distance"));
        assert_eq!(
            check_line("y", &Check::default()),
            "FAIL y: the check has no items"
        );
    }
}
