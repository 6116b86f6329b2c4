//! The plots of a scenario ([`Plot`]): the generic report of each of its runs
//! ([`denmpc_report::Report`]: states and controls per unit with targets and limits, the x-y
//! paths with the scenario's obstacles, constraint values, `||F||`, update times) and the
//! scenario's own time plots of derived series and of series across runs, drawn with the
//! same primitives ([`denmpc_report::figure`]). One file per plot, named after its title.

use std::path::{Path, PathBuf};

use denmpc::closed_loop::Record;
use denmpc_report::Report;
use denmpc_report::figure::{Figure, Line, Panel, render_svg};

use super::csv::{WriteError, run_with_len};
use super::{file_stem, unique_stem};
use crate::scenarios::{Plot, Prepared, Series, SeriesRef};

/// What a plot refers to, resolved against the records.
struct Context<'a> {
    records: &'a [&'a Record],
    labels: &'a [&'a str],
    derived: &'a [Series],
}

impl Context<'_> {
    fn run(&self, run: usize) -> Result<&Record, String> {
        self.records
            .get(run)
            .copied()
            .ok_or_else(|| format!("run {run} does not exist"))
    }
}

fn ref_run(r: &SeriesRef) -> Option<usize> {
    match r {
        SeriesRef::State { run, .. } | SeriesRef::Control { run, .. } => Some(*run),
        SeriesRef::FNorm(run) | SeriesRef::UpdateTime(run) => Some(*run),
        SeriesRef::Derived(_) => None,
    }
}

fn ref_agent(r: &SeriesRef) -> Option<(usize, &str)> {
    match r {
        SeriesRef::State { run, agent, .. } | SeriesRef::Control { run, agent, .. } => {
            Some((*run, agent.as_str()))
        }
        _ => None,
    }
}

fn distinct<T: PartialEq>(items: impl Iterator<Item = T>) -> usize {
    let mut seen: Vec<T> = Vec::new();
    for i in items {
        if !seen.contains(&i) {
            seen.push(i);
        }
    }
    seen.len()
}

/// A scenario time plot resolved against the records; series that cannot be found are left
/// out and reported in `warnings`.
pub fn time_figure(
    title: &str,
    y_label: &str,
    series: &[SeriesRef],
    records: &[&Record],
    labels: &[&str],
    derived: &[Series],
    warnings: &mut Vec<String>,
) -> Figure {
    let cx = Context {
        records,
        labels,
        derived,
    };
    // Legends name only what differs between the lines of the plot.
    let many_runs = distinct(series.iter().filter_map(ref_run)) > 1;
    let many_agents = distinct(series.iter().filter_map(ref_agent)) > 1;
    let prefix = |run: usize| {
        if many_runs {
            format!("{}: ", cx.labels.get(run).copied().unwrap_or("?"))
        } else {
            String::new()
        }
    };
    let mut panel = Panel::new(y_label);
    for (k, r) in series.iter().enumerate() {
        let resolved: Result<(String, Vec<f64>, Vec<f64>), String> = (|| match r {
            SeriesRef::State { run, agent, name } | SeriesRef::Control { run, agent, name } => {
                let rec = cx.run(*run)?;
                let control = matches!(r, SeriesRef::Control { .. });
                let y = if control {
                    rec.control(agent, name)
                } else {
                    rec.state(agent, name)
                }
                .ok_or_else(|| {
                    let what = if control { "control" } else { "state" };
                    format!("no {what} `{name}` of agent `{agent}` in run {run}")
                })?;
                let who = if many_agents {
                    format!("{agent}.{name}")
                } else {
                    name.clone()
                };
                Ok((format!("{}{who}", prefix(*run)), rec.time().to_vec(), y))
            }
            SeriesRef::FNorm(run) => {
                let rec = cx.run(*run)?;
                Ok((
                    format!("{}||F||", prefix(*run)),
                    rec.time().to_vec(),
                    rec.f_norm().to_vec(),
                ))
            }
            SeriesRef::UpdateTime(run) => {
                let rec = cx.run(*run)?;
                let ms = rec
                    .update_time()
                    .iter()
                    .map(|d| d.as_secs_f64() * 1e3)
                    .collect();
                Ok((
                    format!("{}update time", prefix(*run)),
                    rec.time().to_vec(),
                    ms,
                ))
            }
            SeriesRef::Derived(name) => {
                let s = cx
                    .derived
                    .iter()
                    .find(|s| &s.name == name)
                    .ok_or_else(|| format!("no derived series `{name}`"))?;
                let x = match run_with_len(cx.records, s.values.len()) {
                    Some(k) => cx.records[k].time().to_vec(),
                    None => (0..s.values.len()).map(|k| k as f64).collect(),
                };
                Ok((name.clone(), x, s.values.clone()))
            }
        })();
        match resolved {
            Ok((name, x, y)) => panel.lines.push(Line::new(name, x, y, k)),
            Err(e) => warnings.push(format!("plot `{title}`: {e}")),
        }
    }
    // `||F||` and update times span decades.
    panel.log_y = !series.is_empty()
        && series
            .iter()
            .all(|r| matches!(r, SeriesRef::FNorm(_) | SeriesRef::UpdateTime(_)));
    if panel.lines.len() == 1 {
        // One line needs no legend.
        panel.lines[0].name = None;
    }
    Figure::time(title, vec![panel])
}

/// The generic report of run `run` of `prepared`, with the scenario's obstacles.
pub fn run_report<'a>(
    prepared: &'a Prepared,
    run: usize,
    label: &str,
    obstacles: &[crate::scenarios::Obstacle],
) -> Option<Report<'a>> {
    let r = prepared.runs.get(run)?;
    let mut report = Report::new(&r.closed_loop).label(label);
    for o in obstacles {
        report = report.obstacle(o.center, o.radius, &o.name);
    }
    Some(report)
}

/// Writes every plot of `prepared` into `dir`: for a [`Plot::Run`] the whole generic report
/// (its CSV files, SVG plots and summary), for a [`Plot::Time`] one SVG; returns the files
/// written and warnings about series that could not be found (their plots are drawn without
/// them, a plot left without data is skipped). File stems are unique among `taken`.
pub fn write_all(
    dir: &Path,
    prepared: &Prepared,
    derived: &[Series],
    taken: &mut Vec<String>,
) -> Result<(Vec<PathBuf>, Vec<String>), WriteError> {
    let records = prepared.records();
    let labels: Vec<&str> = prepared.runs.iter().map(|r| r.label).collect();
    let mut warnings = Vec::new();
    let mut written = Vec::new();
    for plot in &prepared.plots {
        match plot {
            Plot::Run {
                run,
                label,
                obstacles,
            } => match run_report(prepared, *run, label, obstacles) {
                Some(r) => written.extend(r.write_into(dir, taken)?),
                None => warnings.push(format!("report `{label}`: run {run} does not exist")),
            },
            Plot::Time {
                title,
                y_label,
                series,
            } => {
                let fig = time_figure(
                    title,
                    y_label,
                    series,
                    &records,
                    &labels,
                    derived,
                    &mut warnings,
                );
                if !fig.has_data() {
                    warnings.push(format!("plot `{title}` has no data; skipped"));
                    continue;
                }
                let stem = unique_stem(file_stem(&fig.title), taken);
                let path = dir.join(format!("{stem}.svg"));
                render_svg(&fig, &path).map_err(|e| WriteError {
                    path: path.clone(),
                    error: std::io::Error::other(e),
                })?;
                written.push(path);
            }
        }
    }
    Ok((written, warnings))
}
