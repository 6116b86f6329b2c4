//! CSV files of a scenario run: the generic report's files of every run
//! ([`denmpc_report::Report::csv_files`], written by [`super::plot::write_all`]) and the
//! scenario's derived series, written here.
//!
//! Derived series ([`crate::scenarios::Prepared::derived`]) carry no time axis of their own:
//! each is aligned with the runs whose record has its length (runs of a scenario share the
//! duration, so equal lengths mean the same time steps). Series are grouped by that time axis;
//! one group is written as `derived.csv`, several as `derived-<run label>.csv` after the first
//! run of each group's axis; series matching no run go to `derived-steps.csv` with a `step`
//! column instead of `t`.

use std::path::{Path, PathBuf};

use denmpc::closed_loop::Record;
pub use denmpc_report::{WriteError, write_file};

use super::{file_stem, unique_stem};
use crate::scenarios::{Prepared, Series};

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

/// CSV text of some derived series on one axis ([`denmpc_report::csv::columns`]).
pub fn derived_csv(time: Option<&[f64]>, series: &[&Series]) -> String {
    let cols: Vec<(&str, &[f64])> = series
        .iter()
        .map(|s| (s.name.as_str(), s.values.as_slice()))
        .collect();
    denmpc_report::csv::columns(time, &cols)
}

/// Writes the files of the derived series (`(prepared.derived)(records)`, computed by the
/// caller) into `dir`, file stems unique among `taken`; returns the paths written, in order.
pub fn write_derived(
    dir: &Path,
    prepared: &Prepared,
    derived: &[Series],
    taken: &mut Vec<String>,
) -> Result<Vec<PathBuf>, WriteError> {
    let records = prepared.records();
    let mut written = Vec::new();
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
        let stem = unique_stem(stem, taken);
        let path = dir.join(format!("{stem}.csv"));
        write_file(&path, &derived_csv(time, &series))?;
        written.push(path);
    }
    Ok(written)
}
