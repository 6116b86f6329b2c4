//! CSV files of a scenario run: one per run (everything its [`Record`] holds) and the scenario's
//! derived series.
//!
//! Run files are [`Record::to_csv`]: `t`, every agent's states and controls (`agent.name`, NaN
//! while the agent is absent), tracked parameters such as targets (`agent.param[k]`), `f_norm`,
//! `g_norm`, `gmres_iterations`, `update_us`, `allocations`, `events`, `status`.
//!
//! Derived series ([`crate::scenarios::Prepared::derived`]) carry no time axis of their own:
//! each is aligned with the runs whose record has its length (runs of a scenario share the
//! duration, so equal lengths mean the same time steps). Series are grouped by that time axis;
//! one group is written as `derived.csv`, several as `derived-<run label>.csv` after the first
//! run of each group's axis; series matching no run go to `derived-steps.csv` with a `step`
//! column instead of `t`.

use std::fmt::Write as _;
use std::io;
use std::path::{Path, PathBuf};

use denmpc::closed_loop::Record;

use super::{file_stem, unique_stem};
use crate::scenarios::{Prepared, Series};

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

/// The index of the first run whose record has `len` steps.
pub fn run_with_len(records: &[&Record], len: usize) -> Option<usize> {
    records.iter().position(|r| r.len() == len)
}

/// Derived series grouped by time axis: `(run index or None, series indices)` in order of
/// first appearance.
pub fn group_by_axis(records: &[&Record], derived: &[Series]) -> Vec<(Option<usize>, Vec<usize>)> {
    let mut groups: Vec<(Option<usize>, Vec<usize>)> = Vec::new();
    for (k, s) in derived.iter().enumerate() {
        let axis = run_with_len(records, s.values.len());
        match groups.iter_mut().find(|g| g.0 == axis) {
            Some(g) => g.1.push(k),
            None => groups.push((axis, vec![k])),
        }
    }
    groups
}

/// CSV text of some derived series on one axis: `t` (or `step` without a time axis), then one
/// column per series; shorter series leave empty cells.
pub fn derived_csv(time: Option<&[f64]>, series: &[&Series]) -> String {
    let rows = series.iter().map(|s| s.values.len()).max().unwrap_or(0);
    let mut s = String::from(if time.is_some() { "t" } else { "step" });
    for ser in series {
        let _ = write!(s, ",{}", csv_field(&ser.name));
    }
    s.push('\n');
    for k in 0..rows {
        match time {
            Some(t) => {
                let _ = write!(s, "{}", t.get(k).copied().unwrap_or(f64::NAN));
            }
            None => {
                let _ = write!(s, "{k}");
            }
        }
        for ser in series {
            s.push(',');
            if let Some(v) = ser.values.get(k) {
                let _ = write!(s, "{v}");
            }
        }
        s.push('\n');
    }
    s
}

/// A CSV field, quoted if it holds a comma, quote or line break.
fn csv_field(name: &str) -> String {
    if name.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", name.replace('"', "\"\""))
    } else {
        name.to_owned()
    }
}

/// Writes one CSV per run (`<run label>.csv`) and the files of the derived series
/// (`(prepared.derived)(records)`, computed by the caller) into `dir`; returns the paths
/// written, in order.
pub fn write_all(
    dir: &Path,
    prepared: &Prepared,
    derived: &[Series],
) -> Result<Vec<PathBuf>, WriteError> {
    let records = prepared.records();
    let mut taken = Vec::new();
    let mut written = Vec::new();
    for run in &prepared.runs {
        let stem = unique_stem(file_stem(run.label), &mut taken);
        let path = dir.join(format!("{stem}.csv"));
        write_file(&path, &run.closed_loop.record().to_csv())?;
        written.push(path);
    }
    if derived.is_empty() {
        return Ok(written);
    }
    let groups = group_by_axis(&records, derived);
    for (axis, members) in &groups {
        let series: Vec<&Series> = members.iter().map(|&k| &derived[k]).collect();
        let (stem, time) = match axis {
            Some(r) => {
                let stem = if groups.len() == 1 {
                    "derived".to_owned()
                } else {
                    format!("derived-{}", file_stem(prepared.runs[*r].label))
                };
                (stem, Some(records[*r].time()))
            }
            None => ("derived-steps".to_owned(), None),
        };
        let stem = unique_stem(stem, &mut taken);
        let path = dir.join(format!("{stem}.csv"));
        write_file(&path, &derived_csv(time, &series))?;
        written.push(path);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derived_columns_pad_shorter_series() {
        let a = Series {
            name: "d12".into(),
            values: vec![1.0, 2.0],
        };
        let b = Series {
            name: "angle, rad".into(),
            values: vec![0.5],
        };
        let csv = derived_csv(Some(&[0.0, 0.1]), &[&a, &b]);
        assert_eq!(csv, "t,d12,\"angle, rad\"\n0,1,0.5\n0.1,2,\n");
        let csv = derived_csv(None, &[&b]);
        assert_eq!(csv, "step,\"angle, rad\"\n0,0.5\n");
    }
}
