//! Shared building blocks of the scenarios: settings, agents with parameter overrides, plants,
//! standard plots and derived series.

use std::f64::consts::{PI, TAU};

use denmpc::Component;
use denmpc::closed_loop::{ClosedLoop, Record, StepStatus};
use denmpc::compose::{AddOptions, Composition, Handle};
use denmpc::event::Event;
use denmpc::sim::Plant;
use denmpc::solver::{Derivatives, Settings, Shooting, Status};

use super::{Check, Plot, ScenarioError, SeriesRef};

/// What the user chose on the command line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options {
    /// Simulated duration \[s\]; `None`: the scenario's default.
    pub duration: Option<f64>,
    /// CMSC/GMRES (default) or C/GMRES.
    pub shooting: Shooting,
    /// The solver's forward-difference step `h` instead of the scenario's; `None`: the
    /// scenario's.
    pub fd_step: Option<f64>,
    /// How the GMRES operator is formed (default: forward differences).
    pub derivatives: Derivatives,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            duration: None,
            shooting: Shooting::Multiple,
            fd_step: None,
            derivatives: Derivatives::ForwardDifference,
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
    /// Control update interval \[s\].
    pub dt: f64,
    /// Final horizon length T_f \[s\].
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
            fd_step: options.fd_step.unwrap_or(self.h),
            rtol: self.rtol,
            kmax: self.kmax,
            shooting: options.shooting,
            derivatives: options.derivatives,
            ..Settings::default()
        }
    }
}

/// The parameter vector of `component` with `overrides` (name, values) applied.
pub fn params(
    component: &dyn Component,
    overrides: &[(&str, &[f64])],
) -> Result<Vec<f64>, ScenarioError> {
    params_from(component, component.info().default_params, overrides)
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

/// The standard plots of run `run`: its generic report ([`Plot::Run`]), files prefixed with
/// `label`.
pub fn standard_plots(run: usize, label: &str, _cl: &ClosedLoop) -> Vec<Plot> {
    vec![Plot::Run {
        run,
        label: label.to_owned(),
        obstacles: Vec::new(),
    }]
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

/// Adds an agent named `name` with the parameter set `base` (e.g. `Rhmy::PARAMS_SET_5_32`)
/// and overrides.
pub fn add_agent_from(
    c: &mut Composition,
    component: impl Component + 'static,
    name: &str,
    base: &[f64],
    overrides: &[(&str, &[f64])],
) -> Result<Handle, ScenarioError> {
    let p = params_from(&component, base, overrides)?;
    Ok(c.add_agent(Box::new(component), AddOptions::named(name).with_params(p))?)
}

/// A closed loop of `c` with the solver settings of `tuning` and one plant per agent.
pub fn closed_loop(
    c: Composition,
    tuning: &Tuning,
    options: &Options,
    plants: Vec<(Handle, Plant)>,
) -> Result<ClosedLoop, ScenarioError> {
    let mut cl = ClosedLoop::new(c, tuning.settings(options))?;
    for (h, p) in plants {
        cl.add_plant(h, p)?;
    }
    // The reports draw the targets as they change.
    denmpc_report::track_targets(&mut cl)?;
    Ok(cl)
}

/// Schedules `SetParam` events of parameter `name` of the component named `target`, one per
/// `(time, values)`.
pub fn schedule_param(
    cl: &mut ClosedLoop,
    target: &str,
    name: &str,
    changes: &[(f64, Vec<f64>)],
) -> Result<(), ScenarioError> {
    for (t, values) in changes {
        cl.schedule(
            *t,
            Event::SetParam {
                target: target.into(),
                name: name.into(),
                values: values.clone(),
            },
        )?;
    }
    Ok(())
}

/// An angle wrapped into `(-pi, pi]`.
pub fn wrap_angle(a: f64) -> f64 {
    let w = a - TAU * (a / TAU).round();
    if w <= -PI { w + TAU } else { w }
}

/// A continuous angle series from one with jumps of about `2 pi` (wrapped measurements).
pub fn unwrap_angles(v: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(v.len());
    let mut last = f64::NAN;
    for &a in v {
        let u = if last.is_finite() {
            last + wrap_angle(a - last)
        } else {
            a
        };
        out.push(u);
        if u.is_finite() {
            last = u;
        }
    }
    out
}

/// Yaw `atan2(oy, ox)` of an agent with a direction vector (3.31).
pub fn heading(r: &Record, agent: &str) -> Vec<f64> {
    let (ox, oy) = (state(r, agent, "ox"), state(r, agent, "oy"));
    ox.iter().zip(&oy).map(|(c, s)| s.atan2(*c)).collect()
}

/// Euclidean distance of an agent's position to a target position series `(x, y, z)` over
/// time.
pub fn distance_to(r: &Record, agent: &str, target: [&[f64]; 3]) -> Vec<f64> {
    let p: Vec<Vec<f64>> = ["x", "y", "z"].iter().map(|s| state(r, agent, s)).collect();
    (0..r.len())
        .map(|k| {
            (0..3)
                .map(|d| match (p[d].get(k), target[d].get(k)) {
                    (Some(a), Some(b)) => (a - b).powi(2),
                    _ => f64::NAN,
                })
                .sum::<f64>()
                .sqrt()
        })
        .collect()
}

/// Time from `t[from]` until `err` drops below `tol` and stays there up to step `to`
/// (exclusive); infinite if it is above `tol` at `to - 1`.
pub fn settling_time(t: &[f64], err: &[f64], from: usize, to: usize, tol: f64) -> f64 {
    let to = to.min(err.len()).min(t.len());
    if from >= to {
        return f64::INFINITY;
    }
    match (from..to).rev().find(|&k| err[k].is_nan() || err[k] > tol) {
        None => 0.0,
        Some(k) if k + 1 == to => f64::INFINITY,
        Some(k) => t[k + 1] - t[from],
    }
}

/// Largest `|u|` of any control of `agent` over the record.
pub fn max_abs_control(r: &Record, agent: &str, controls: &[&str]) -> f64 {
    controls
        .iter()
        .flat_map(|n| r.control(agent, n).unwrap_or_default())
        .map(f64::abs)
        .fold(0.0, f64::max)
}

/// The minimiser of a unimodal `f` on `[lo, hi]` (golden-section search to 1e-10), for the
/// analytic equilibria the checks compare with.
pub fn argmin(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    let g = (5f64.sqrt() - 1.0) / 2.0;
    while hi - lo > 1e-10 {
        let (a, b) = (hi - g * (hi - lo), lo + g * (hi - lo));
        if f(a) < f(b) {
            hi = b;
        } else {
            lo = a;
        }
    }
    (lo + hi) / 2.0
}

/// Whether every record reaches time `t` (its last step's interval ends at or after `t`);
/// otherwise adds a failed line to `c` (a check needs the whole scenario, e.g. after a
/// shorter `--duration`).
pub fn ran_until(c: &mut Check, records: &[&Record], t: f64) -> bool {
    let reached = |r: &Record| match r.time() {
        [.., a, b] => b + (b - a),
        [b] => *b,
        [] => 0.0,
    };
    let short = records
        .iter()
        .map(|r| reached(r))
        .fold(f64::INFINITY, f64::min);
    if short >= t - 1e-9 {
        return true;
    }
    c.holds(
        "simulated time",
        format!("{short:.2} s"),
        format!(">= {t} s (the check needs the whole scenario)"),
        false,
    );
    false
}

/// Updates in which the solver rolled back ([`Status::Recovered`]) or that were refused.
pub fn failed_updates(r: &Record) -> usize {
    r.status()
        .iter()
        .filter(|s| {
            matches!(
                s,
                StepStatus::Refused(_) | StepStatus::Solved(Status::Recovered { .. })
            )
        })
        .count()
}

// ---- helpers of the sensor and manipulation scenarios ----------------------------------------

/// The parameter vector `base` (the defaults or a `param_set` constant such as
/// `Hmdv::PARAMS_DJI_M100`) of `component` with `overrides` (name, values) applied.
pub fn params_from(
    component: &dyn Component,
    base: &[f64],
    overrides: &[(&str, &[f64])],
) -> Result<Vec<f64>, ScenarioError> {
    let info = component.info();
    if base.len() != info.n_params() {
        return Err(ScenarioError::Setup(format!(
            "{} has {} parameter entries, the base set {}",
            info.name,
            info.n_params(),
            base.len()
        )));
    }
    let mut p = base.to_vec();
    for (name, values) in overrides {
        let pi = info.param(name).ok_or_else(|| {
            let close = denmpc::compose::closest(name, info.params.iter().map(|p| p.name));
            let hint = close.map_or_else(String::new, |c| format!("; did you mean `{c}`?"));
            ScenarioError::Setup(format!("{} has no parameter `{name}`{hint}", info.name))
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

/// Adds a constraint named `name` on `agent` (so that events, hooks and
/// [`ClosedLoop::track_param`] can address it) with parameter overrides.
pub fn add_named_constraint(
    c: &mut Composition,
    component: impl Component + 'static,
    agent: Handle,
    name: &str,
    overrides: &[(&str, &[f64])],
) -> Result<Handle, ScenarioError> {
    let p = params(&component, overrides)?;
    Ok(c.add_constraint(
        Box::new(component),
        agent,
        AddOptions::named(name).with_params(p),
    )?)
}

/// [`plant`] for a direction-vector model: `(ox, oy)` renormalised after every step (3.45).
pub fn direction_plant(
    c: &Composition,
    agent: Handle,
    component: impl Component + 'static,
    x0: &[f64],
) -> Result<Plant, ScenarioError> {
    Ok(plant(c, agent, component, x0)?.normalize(&["ox", "oy"])?)
}

/// An agent's recorded position `[x, y, z]` series.
pub fn positions(r: &Record, agent: &str) -> [Vec<f64>; 3] {
    ["x", "y", "z"].map(|s| state(r, agent, s))
}

/// Entry `k` of every series in `v` (NaN where missing).
pub fn row<const N: usize>(v: &[Vec<f64>; N], k: usize) -> [f64; N] {
    std::array::from_fn(|d| v[d].get(k).copied().unwrap_or(f64::NAN))
}

/// A tracked parameter's entries `0..N` over time (label `"component.param"`); NaN-filled
/// when it was not tracked.
pub fn tracked_array<const N: usize>(r: &Record, label: &str) -> [Vec<f64>; N] {
    std::array::from_fn(|k| r.param(label, k).unwrap_or_else(|| vec![f64::NAN; r.len()]))
}

/// A derived series named `name`.
pub fn series(name: &str, values: Vec<f64>) -> Series {
    Series {
        name: name.to_owned(),
        values,
    }
}

/// A time plot of derived series.
pub fn derived_plot(title: &str, y_label: &str, names: &[&str]) -> Plot {
    Plot::Time {
        title: title.to_owned(),
        y_label: y_label.to_owned(),
        series: names
            .iter()
            .map(|n| SeriesRef::Derived((*n).to_owned()))
            .collect(),
    }
}

/// Adds a check line per agent: its largest applied `|u|` against the limit 1 of (5.18) (a
/// soft limit under the relaxed barrier: small violations are possible and reported).
pub fn check_input_limits(c: &mut Check, r: &Record, agents: &[&str]) {
    for a in agents {
        c.at_most(
            format!("max |u| of {a}"),
            max_abs_control(r, a, &["ux", "uy", "uz", "uw"]),
            1.0,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::Rhmy;

    #[test]
    fn parameter_typos_get_a_suggestion() {
        let e = params(&Rhmy, &[("x_dse", &[0.0; 6])]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "Rhmy has no parameter `x_dse`; did you mean `x_des`?"
        );
        let e = params(&Rhmy, &[("speed", &[1.0])]).unwrap_err();
        assert_eq!(e.to_string(), "Rhmy has no parameter `speed`");
    }
}
