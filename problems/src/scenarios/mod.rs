//! The thesis's scenarios (chapters 5 and 7) as closed-loop simulations with checks.
//!
//! A [`Scenario`] builds one or more closed loops ([`Prepared::runs`]); after they ran, its check
//! evaluates the records against the thesis's claims and reports measured values next to their
//! bounds. The plant is a simulation of the prediction model (the thesis did the same in V-REP,
//! §5.3.1), stepped with explicit Euler at the controller rate unless a scenario says otherwise.

use std::fmt;

use denmpc::closed_loop::{ClosedLoop, LoopError, Record};
use denmpc::solver::Shooting;

mod collision;
pub mod common;
mod formation;
mod manipulation;
mod physical;
mod pose;
mod sensor;

pub use common::{Options, Series};
pub use formation::{formation_modular_settings, runtime_formation_settings};

/// One thesis scenario.
pub struct Scenario {
    /// Command-line name, e.g. `benchmark-physical`.
    pub id: &'static str,
    /// Thesis section.
    pub section: &'static str,
    /// One line: what runs.
    pub title: &'static str,
    /// The thesis's computation time for it (`-` if none is given), for reports.
    pub thesis_time: &'static str,
    /// Simulated duration when the user gives none \[s\].
    pub duration: f64,
    /// Builds the closed loops.
    pub build: fn(&Options) -> Result<Prepared, ScenarioError>,
}

impl fmt::Debug for Scenario {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Scenario")
            .field("id", &self.id)
            .finish_non_exhaustive()
    }
}

/// A named closed loop of a scenario (most have one; comparisons have two).
pub struct Run {
    /// Label in reports and file names (`main`, `with-tpc`, ...).
    pub label: &'static str,
    /// The loop, built and ready to start.
    pub closed_loop: ClosedLoop,
}

/// The check of a scenario over the records of its runs, in run order.
pub type CheckFn = Box<dyn Fn(&[&Record]) -> Check>;

/// Extra series of a scenario for CSV files and plots (distances, tracking angles, targets).
pub type DerivedFn = Box<dyn Fn(&[&Record]) -> Vec<Series>>;

/// A scenario ready to run.
pub struct Prepared {
    /// The closed loops.
    pub runs: Vec<Run>,
    /// Simulated duration \[s\].
    pub duration: f64,
    /// The scenario's check.
    pub check: CheckFn,
    /// Its extra series.
    pub derived: DerivedFn,
    /// Plots like the thesis's figures.
    pub plots: Vec<Plot>,
}

impl Prepared {
    /// Runs every loop for the duration; returns the first error.
    pub fn run(&mut self) -> Result<(), ScenarioError> {
        self.run_with_progress(&mut |_, _| {})
    }

    /// Runs every loop, calling `progress(run index, fraction done)` now and then.
    pub fn run_with_progress(
        &mut self,
        progress: &mut dyn FnMut(usize, f64),
    ) -> Result<(), ScenarioError> {
        for (k, run) in self.runs.iter_mut().enumerate() {
            let cl = &mut run.closed_loop;
            cl.start().map_err(ScenarioError::Loop)?;
            let dt = cl.solver().settings().dt;
            let steps = (self.duration / dt).round() as usize;
            cl.reserve(steps + 1);
            let every = (steps / 100).max(1);
            for s in 0..steps {
                cl.step();
                if s % every == 0 {
                    progress(k, s as f64 / steps as f64);
                }
            }
            progress(k, 1.0);
        }
        Ok(())
    }

    /// The records of the runs, in order.
    pub fn records(&self) -> Vec<&Record> {
        self.runs.iter().map(|r| r.closed_loop.record()).collect()
    }

    /// Evaluates the check on the runs' records.
    pub fn evaluate(&self) -> Check {
        (self.check)(&self.records())
    }
}

/// A plot, drawn from the records (see the `denmpc` command).
#[derive(Clone, Debug)]
pub enum Plot {
    /// The generic report of run `run` ([`denmpc_report::Report`]): states and controls
    /// per unit with targets and limits, the x-y paths, constraint values, `||F||`, update
    /// times; files prefixed with `label`.
    Run {
        /// Run index.
        run: usize,
        /// File prefix and title.
        label: String,
        /// Obstacles drawn on the x-y path.
        obstacles: Vec<Obstacle>,
    },
    /// Series over time.
    Time {
        /// File stem and title.
        title: String,
        /// Y axis label.
        y_label: String,
        /// The series.
        series: Vec<SeriesRef>,
    },
}

/// An obstacle on the x-y path plots: a keep-out circle.
#[derive(Clone, Debug, PartialEq)]
pub struct Obstacle {
    /// Centre (x, y) \[m\].
    pub center: [f64; 2],
    /// Radius \[m\].
    pub radius: f64,
    /// Legend entry.
    pub name: String,
}

/// A series of a recorded run.
#[derive(Clone, Debug)]
pub enum SeriesRef {
    /// A state of an agent in run `run`.
    State {
        /// Run index.
        run: usize,
        /// Agent name.
        agent: String,
        /// State name.
        name: String,
    },
    /// A control of an agent.
    Control {
        /// Run index.
        run: usize,
        /// Agent name.
        agent: String,
        /// Control name.
        name: String,
    },
    /// A derived series by name ([`Prepared::derived`]).
    Derived(String),
    /// `||F||` of run `run`.
    FNorm(usize),
    /// Update wall time of run `run` \[ms\].
    UpdateTime(usize),
}

/// One line of a check: what, the measured value, the bound and the verdict.
#[derive(Clone, Debug, PartialEq)]
pub struct CheckItem {
    /// What is checked.
    pub what: String,
    /// The measured value, formatted.
    pub measured: String,
    /// The bound it must meet, formatted.
    pub bound: String,
    /// Whether it met it.
    pub passed: bool,
}

/// The result of a scenario's check.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Check {
    /// The lines.
    pub items: Vec<CheckItem>,
}

/// A number for a report: fixed point for ordinary magnitudes, scientific otherwise.
pub fn number(v: f64) -> String {
    if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e5) {
        format!("{v:.3e}")
    } else {
        format!("{v:.4}")
    }
}

impl Check {
    /// Adds a line `what: measured <= bound`.
    pub fn at_most(&mut self, what: impl Into<String>, measured: f64, bound: f64) {
        self.items.push(CheckItem {
            what: what.into(),
            measured: number(measured),
            bound: format!("<= {}", number(bound)),
            passed: measured <= bound,
        });
    }

    /// Adds a line `what: measured >= bound`.
    pub fn at_least(&mut self, what: impl Into<String>, measured: f64, bound: f64) {
        self.items.push(CheckItem {
            what: what.into(),
            measured: number(measured),
            bound: format!(">= {}", number(bound)),
            passed: measured >= bound,
        });
    }

    /// Adds a line with a free-form verdict.
    pub fn holds(
        &mut self,
        what: impl Into<String>,
        measured: impl Into<String>,
        bound: impl Into<String>,
        passed: bool,
    ) {
        self.items.push(CheckItem {
            what: what.into(),
            measured: measured.into(),
            bound: bound.into(),
            passed,
        });
    }

    /// True if every line passed (and there is at least one).
    pub fn passed(&self) -> bool {
        !self.items.is_empty() && self.items.iter().all(|i| i.passed)
    }
}

impl fmt::Display for Check {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for i in &self.items {
            let mark = if i.passed { "ok  " } else { "FAIL" };
            writeln!(
                f,
                "  {mark} {}: {} (wanted {})",
                i.what, i.measured, i.bound
            )?;
        }
        Ok(())
    }
}

/// Why a scenario could not be built or run.
#[derive(Debug)]
pub enum ScenarioError {
    /// Composition, solver or loop setup failed.
    Loop(LoopError),
    /// Something else, described.
    Setup(String),
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Loop(e) => write!(f, "closed loop: {e}"),
            Self::Setup(s) => f.write_str(s),
        }
    }
}

impl std::error::Error for ScenarioError {}

impl From<LoopError> for ScenarioError {
    fn from(e: LoopError) -> Self {
        Self::Loop(e)
    }
}

impl From<denmpc::compose::ComposeError> for ScenarioError {
    fn from(e: denmpc::compose::ComposeError) -> Self {
        Self::Setup(format!("composition: {e}"))
    }
}

impl From<denmpc::sim::SimError> for ScenarioError {
    fn from(e: denmpc::sim::SimError) -> Self {
        Self::Setup(format!("plant: {e}"))
    }
}

/// Every scenario, in the order of the thesis.
pub fn all() -> Vec<Scenario> {
    let mut v = Vec::new();
    v.extend(physical::scenarios());
    v.extend(pose::scenarios());
    v.extend(collision::scenarios());
    v.extend(sensor::scenarios());
    v.extend(manipulation::scenarios());
    v.extend(formation::scenarios());
    v
}

/// The scenario called `id`.
pub fn find(id: &str) -> Option<Scenario> {
    all().into_iter().find(|s| s.id == id)
}

/// The shooting method of an options value (for the command line).
pub fn shooting_name(s: Shooting) -> &'static str {
    denmpc_report::summary::solver_name(s)
}
