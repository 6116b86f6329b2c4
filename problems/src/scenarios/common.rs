//! Shared building blocks of the scenarios: settings, agents with parameter overrides, plants,
//! standard plots and derived series.

use denmpc::Component;
use denmpc::closed_loop::{ClosedLoop, Record};
use denmpc::compose::{AddOptions, Composition, Handle};
use denmpc::sim::Plant;
use denmpc::solver::{Settings, Shooting};

use super::{Plot, ScenarioError, SeriesRef};

/// What the user chose on the command line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options {
    /// Simulated duration [s]; `None`: the scenario's default.
    pub duration: Option<f64>,
    /// CMSC/GMRES (default) or C/GMRES.
    pub shooting: Shooting,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            duration: None,
            shooting: Shooting::Multiple,
        }
    }
}

impl Options {
    /// The duration to simulate: the user's, else `default`.
    pub fn duration_or(&self, default: f64) -> f64 {
        self.duration.unwrap_or(default)
    }
}

/// A named series of values, one per recorded step.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Name (CSV column, plot legend).
    pub name: String,
    /// Values.
    pub values: Vec<f64>,
}

/// Solver settings with the thesis's names: continuation rate zeta, horizon growth alpha,
/// control interval dt, horizon T, stages N, difference step h, GMRES tolerance and iterations.
#[derive(Clone, Copy, Debug)]
pub struct Tuning {
    /// zeta (xi in the thesis).
    pub zeta: f64,
    /// alpha (upsilon).
    pub alpha: f64,
    /// Control update interval [s].
    pub dt: f64,
    /// Final horizon length T_f [s].
    pub horizon: f64,
    /// Stages N.
    pub stages: usize,
    /// Forward-difference step h.
    pub h: f64,
    /// GMRES relative tolerance.
    pub rtol: f64,
    /// GMRES iteration cap.
    pub kmax: usize,
}

impl Tuning {
    /// The solver settings for these values and the chosen shooting method.
    pub fn settings(&self, options: &Options) -> Settings {
        Settings {
            zeta: self.zeta,
            alpha: self.alpha,
            dt: self.dt,
            horizon: self.horizon,
            stages: self.stages,
            fd_step: self.h,
            rtol: self.rtol,
            kmax: self.kmax,
            shooting: options.shooting,
            ..Settings::default()
        }
    }
}

/// The parameter vector of `component` with `overrides` (name, values) applied.
pub fn params(
    component: &dyn Component,
    overrides: &[(&str, &[f64])],
) -> Result<Vec<f64>, ScenarioError> {
    let info = component.info();
    let mut p = info.default_params.to_vec();
    for (name, values) in overrides {
        let pi = info.param(name).ok_or_else(|| {
            ScenarioError::Setup(format!("{} has no parameter `{name}`", info.name))
        })?;
        if pi.len != values.len() {
            return Err(ScenarioError::Setup(format!(
                "{}.{name} has {} entries, got {}",
                info.name,
                pi.len,
                values.len()
            )));
        }
        p[pi.offset..pi.offset + pi.len].copy_from_slice(values);
    }
    Ok(p)
}

/// Adds an agent named `name` with parameter overrides.
pub fn add_agent(
    c: &mut Composition,
    component: impl Component + 'static,
    name: &str,
    overrides: &[(&str, &[f64])],
) -> Result<Handle, ScenarioError> {
    let p = params(&component, overrides)?;
    Ok(c.add_agent(Box::new(component), AddOptions::named(name).with_params(p))?)
}

/// Adds a constraint on `agent` with parameter overrides.
pub fn add_constraint(
    c: &mut Composition,
    component: impl Component + 'static,
    agent: Handle,
    overrides: &[(&str, &[f64])],
) -> Result<Handle, ScenarioError> {
    let p = params(&component, overrides)?;
    Ok(c.add_constraint(
        Box::new(component),
        agent,
        AddOptions::default().with_params(p),
    )?)
}

/// Adds a coupling over `(i, j)` with parameter overrides.
pub fn add_coupling(
    c: &mut Composition,
    component: impl Component + 'static,
    i: Handle,
    j: Handle,
    overrides: &[(&str, &[f64])],
) -> Result<Handle, ScenarioError> {
    let p = params(&component, overrides)?;
    Ok(c.add_coupling(
        Box::new(component),
        i,
        j,
        AddOptions::default().with_params(p),
    )?)
}

/// A plant of `component` starting at `x0`, with the controller's parameters of `agent` in `c`
/// (no model mismatch), explicit Euler at the controller rate.
pub fn plant(
    c: &Composition,
    agent: Handle,
    component: impl Component + 'static,
    x0: &[f64],
) -> Result<Plant, ScenarioError> {
    let p = c.params(agent)?.to_vec();
    Ok(Plant::new(Box::new(component), x0)?.with_params(&p)?)
}

/// Standard plots of run `run` (titles prefixed with `label`): every agent's states and
/// controls, the x-y paths, `||F||` and the update time.
pub fn standard_plots(run: usize, label: &str, cl: &ClosedLoop) -> Vec<Plot> {
    let c = cl.composition();
    let mut plots = Vec::new();
    let mut agents = Vec::new();
    for h in c.agents() {
        let (Ok(Some(name)), Ok(info)) = (c.name(h), c.info(h)) else {
            continue;
        };
        let side = &info.sides[0];
        let state = |n: &&str| SeriesRef::State {
            run,
            agent: name.to_string(),
            name: n.to_string(),
        };
        let control = |n: &&str| SeriesRef::Control {
            run,
            agent: name.to_string(),
            name: n.to_string(),
        };
        plots.push(Plot::Time {
            title: format!("{label} {name} states"),
            y_label: "state".into(),
            series: side.states.iter().map(state).collect(),
        });
        plots.push(Plot::Time {
            title: format!("{label} {name} controls"),
            y_label: "control".into(),
            series: side.controls.iter().map(control).collect(),
        });
        if side.states.contains(&"x") && side.states.contains(&"y") {
            agents.push((run, name.to_string()));
        }
    }
    if !agents.is_empty() {
        plots.push(Plot::Path {
            title: format!("{label} xy path"),
            agents,
        });
    }
    plots.push(Plot::Time {
        title: format!("{label} optimality residual"),
        y_label: "||F||".into(),
        series: vec![SeriesRef::FNorm(run)],
    });
    plots.push(Plot::Time {
        title: format!("{label} computation time"),
        y_label: "update time [ms]".into(),
        series: vec![SeriesRef::UpdateTime(run)],
    });
    plots
}

/// A state series of an agent, or an error naming what is missing.
pub fn state(r: &Record, agent: &str, name: &str) -> Vec<f64> {
    r.state(agent, name).unwrap_or_default()
}

/// Euclidean distance between two agents' positions `(x, y, z)` over time (NaN while one of
/// them is absent).
pub fn distance(r: &Record, a: &str, b: &str) -> Vec<f64> {
    let pa: Vec<Vec<f64>> = ["x", "y", "z"].iter().map(|s| state(r, a, s)).collect();
    let pb: Vec<Vec<f64>> = ["x", "y", "z"].iter().map(|s| state(r, b, s)).collect();
    let n = r.len();
    (0..n)
        .map(|k| {
            let mut s = 0.0;
            for d in 0..3 {
                let (ua, ub) = (pa[d].get(k), pb[d].get(k));
                match (ua, ub) {
                    (Some(x), Some(y)) => s += (x - y).powi(2),
                    _ => return f64::NAN,
                }
            }
            s.sqrt()
        })
        .collect()
}

/// Largest finite value of `v[from..]` (NaN for none).
pub fn max_from(v: &[f64], from: usize) -> f64 {
    v.iter()
        .skip(from)
        .copied()
        .filter(|x| x.is_finite())
        .fold(f64::NAN, f64::max)
}

/// Smallest finite value of `v[from..]` (NaN for none).
pub fn min_from(v: &[f64], from: usize) -> f64 {
    v.iter()
        .skip(from)
        .copied()
        .filter(|x| x.is_finite())
        .fold(f64::NAN, f64::min)
}

/// Index of the first recorded step at or after time `t`.
pub fn step_at(r: &Record, t: f64) -> usize {
    r.time()
        .iter()
        .position(|&s| s >= t - 1e-9)
        .unwrap_or(r.len())
}
