//! Reports of any denmpc closed-loop run: CSV files, SVG plots and a diagnosis.
//!
//! ```no_run
//! # fn demo(mut cl: denmpc::closed_loop::ClosedLoop) -> Result<(), Box<dyn std::error::Error>> {
//! // Before the run: record the targets (and the constraint parameters) at every step.
//! denmpc_report::track_targets(&mut cl)?;
//! denmpc_report::track_constraint_params(&mut cl)?;
//! cl.run(10.0)?;
//! let report = denmpc_report::Report::new(&cl).label("my-robot");
//! print!("{}", report.summary_text());
//! std::fs::create_dir_all("out")?;
//! for file in report.write(std::path::Path::new("out"))? {
//!     println!("{}", file.display());
//! }
//! # Ok(()) }
//! ```
//!
//! What a [`Report`] writes, named after its label:
//!
//! - `<label>.csv`: the whole record ([`denmpc::closed_loop::Record::to_csv`]), and
//!   `<label>-constraint-values.csv`: every constraint row over time ([`constraints`]);
//! - per agent `<label>-<agent>-states.svg` and `-controls.svg`: one panel per unit (the units
//!   declared in the DSL, `state x [m], v [m/s];`, carried in
//!   [`denmpc::component::Side::state_units`]); targets dashed in the colour of their signal,
//!   following the tracked target parameter over time ([`track_targets`], [`Target`]); limits
//!   dotted in the colour of their signal, derived from the inequality blocks where a row
//!   bounds a single input ([`limits`]) or given with [`Report::limit`];
//! - `<label>-xy-path.svg`: the agents' paths with their start points, the targets' positions
//!   and the obstacles and waypoints given with [`Report::obstacle`] and [`Report::waypoint`];
//! - `<label>-constraints.svg`: the constraint values per component, `c <= 0` holding below the
//!   zero line;
//! - `<label>-optimality-residual.svg`: `||F||` on a log axis with the updates that stopped at
//!   `kmax` marked, and the GMRES iterations against `kmax`;
//! - `<label>-computation-time.svg`: every update's wall time on a log axis, the running median
//!   with a p5-p95 band, and the sampling time `t_c = dt` as reference;
//! - `<label>-summary.txt`: [`RunStats`] and the [`Diagnosis`].
//!
//! Components that events add or remove are reported for the steps they existed: the
//! tracking of [`track_targets`] and [`track_constraint_params`] extends to agents and
//! constraints added later (their targets drawn from their first step), and the constraint
//! values of a removed component are recomputed from the record's
//! [`denmpc::closed_loop::Record::retired`] (NaN after its removal in the CSV, its line ending
//! in the plot; the diagnosis counts its violations).
//!
//! Time figures mark the run's events with vertical lines. [`figure`] holds the drawing
//! primitives, for figures of one's own (e.g. derived series).

pub mod constraints;
pub mod cost;
pub mod csv;
pub mod diagnose;
pub mod figure;
pub mod limits;
mod run;
pub mod stats;
pub mod summary;

use std::io;
use std::path::{Path, PathBuf};

pub use diagnose::{Diagnosis, Finding, Thresholds};
pub use run::{
    Report, TARGET_CONVENTION, Target, event_label, track_constraint_params, track_targets,
};
pub use summary::RunStats;

/// A file that could not be written.
#[derive(Debug)]
pub struct WriteError {
    /// The file.
    pub path: PathBuf,
    /// Why.
    pub error: io::Error,
}

impl std::fmt::Display for WriteError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "cannot write {}: {}", self.path.display(), self.error)
    }
}

impl std::error::Error for WriteError {}

/// Writes `contents` to `path`.
pub fn write_file(path: &Path, contents: &str) -> Result<(), WriteError> {
    std::fs::write(path, contents).map_err(|error| WriteError {
        path: path.to_owned(),
        error,
    })
}

/// A file name stem from a plot title or run label: lower case ASCII letters, digits, `.` and
/// `_` kept, every other run of characters one `-`, no leading or trailing `-` or `.`
/// (`"dt-0.1 quadrotor states"` → `"dt-0.1-quadrotor-states"`); `"plot"` if nothing is left.
pub fn file_stem(title: &str) -> String {
    let mut s = String::with_capacity(title.len());
    for c in title.chars() {
        let c = c.to_ascii_lowercase();
        if c.is_ascii_alphanumeric() || c == '.' || c == '_' {
            s.push(c);
        } else if !s.ends_with('-') {
            s.push('-');
        }
    }
    let s = s.trim_matches(|c| c == '-' || c == '.');
    if s.is_empty() {
        "plot".to_owned()
    } else {
        s.to_owned()
    }
}

/// `stem` made unique among `taken` by a numeric suffix (`name`, `name-2`, `name-3`, ...);
/// the result is added to `taken`.
pub fn unique_stem(stem: String, taken: &mut Vec<String>) -> String {
    let mut candidate = stem.clone();
    let mut k = 2;
    while taken.contains(&candidate) {
        candidate = format!("{stem}-{k}");
        k += 1;
    }
    taken.push(candidate.clone());
    candidate
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn file_stems_are_sanitized() {
        assert_eq!(
            file_stem("dt-0.1 quadrotor states"),
            "dt-0.1-quadrotor-states"
        );
        assert_eq!(file_stem("  ||F|| / time [ms] "), "f-time-ms");
        assert_eq!(file_stem("../etc/passwd"), "etc-passwd");
        assert_eq!(file_stem("***"), "plot");
        assert_eq!(file_stem("UAV1 xy-Path"), "uav1-xy-path");
    }

    #[test]
    fn stems_are_made_unique() {
        let mut taken = Vec::new();
        assert_eq!(unique_stem("a".into(), &mut taken), "a");
        assert_eq!(unique_stem("a".into(), &mut taken), "a-2");
        assert_eq!(unique_stem("a".into(), &mut taken), "a-3");
        assert_eq!(unique_stem("b".into(), &mut taken), "b");
    }
}
