//! The report of one closed-loop run ([`Report`]): its figures, CSV files and summary.

use std::path::{Path, PathBuf};

use denmpc::closed_loop::{ClosedLoop, LoopError, Record, StepStatus};
use denmpc::component::Kind;
use denmpc::solver::Status;

use crate::constraints::{self, BlockValues, agent_label};
use crate::diagnose::{Diagnosis, Thresholds};
use crate::figure::{
    Band, Colour, EventMark, Figure, HLine, Line, Marker, Panel, Shape, Stroke, render_svg,
};
use crate::limits::{self, Bound, Input};
use crate::stats::rolling_quantiles;
use crate::summary::RunStats;
use crate::{WriteError, file_stem, unique_stem, write_file};

/// A target: parameter `param` of an agent holds the desired value of each of its states (or
/// controls), entry by entry; entries whose weight (entry of `weight`) is zero are not
/// pursued and not drawn.
#[derive(Clone, Debug, PartialEq)]
pub struct Target {
    /// The agent's name in the record.
    pub agent: String,
    /// The parameter (tracked with [`ClosedLoop::track_param`] before the run, so that the
    /// drawn target follows its changes).
    pub param: String,
    /// Of the controls (else of the states).
    pub controls: bool,
    /// The weight parameter whose zero entries mark untracked signals.
    pub weight: Option<String>,
}

/// The conventions of the thesis's models: `x_des` weighted by `weight_x` for the states,
/// `u_des` weighted by `weight_u` for the controls.
pub const TARGET_CONVENTION: [(&str, bool, &str); 2] =
    [("x_des", false, "weight_x"), ("u_des", true, "weight_u")];

/// Tracks, for every agent of `cl` and every agent an event adds later, the parameters of
/// [`TARGET_CONVENTION`] that it has with one entry per state (control), so that reports
/// draw targets that follow their changes, from the step the agent exists; call before the
/// loop starts. Returns how many were tracked now.
pub fn track_targets(cl: &mut ClosedLoop) -> Result<usize, LoopError> {
    cl.track_params_by(|c, h| {
        let Ok(info) = c.info(h) else {
            return Vec::new();
        };
        if info.kind != Kind::Agent {
            return Vec::new();
        }
        TARGET_CONVENTION
            .iter()
            .filter(|(param, controls, _)| {
                let side = &info.sides[0];
                let n = if *controls {
                    side.controls.len()
                } else {
                    side.states.len()
                };
                info.param(param).is_some_and(|p| p.len == n)
            })
            .map(|(param, _, _)| *param)
            .collect()
    })
}

/// Tracks every parameter of every component with constraint blocks (now and added by
/// events later), so that the reported constraint values use the parameters of each step
/// (an obstacle moved by an event); call before the loop starts. Returns how many were
/// tracked now.
pub fn track_constraint_params(cl: &mut ClosedLoop) -> Result<usize, LoopError> {
    cl.track_params_by(|c, h| match c.info(h) {
        Ok(info) if info.n_in + info.n_eq > 0 => info.params.iter().map(|p| p.name).collect(),
        _ => Vec::new(),
    })
}

/// A limit given by the user.
#[derive(Clone, Debug, PartialEq)]
struct UserLimit {
    agent: String,
    name: String,
    bound: Bound,
}

/// The report of one closed-loop run: figures (states and controls per agent, one panel per
/// unit, with targets and limits; constraint values; `||F||` and GMRES iterations; update
/// times; the x-y paths), CSV files and a summary with a [`Diagnosis`].
///
/// ```no_run
/// # fn demo(cl: &denmpc::closed_loop::ClosedLoop) -> Result<(), denmpc_report::WriteError> {
/// let files = denmpc_report::Report::new(cl)
///     .label("unicycles")
///     .obstacle([0.0, 0.0], 0.5, "obstacle")
///     .write(std::path::Path::new("out"))?;
/// # Ok(()) }
/// ```
pub struct Report<'a> {
    cl: &'a ClosedLoop,
    label: String,
    limits: Vec<UserLimit>,
    derive_limits: bool,
    targets: Vec<Target>,
    conventions: bool,
    markers: Vec<Marker>,
    thresholds: Thresholds,
}

impl<'a> Report<'a> {
    /// The report of `cl` (after it ran), labelled `run`, with limits derived from the
    /// inequality blocks and targets by [`TARGET_CONVENTION`].
    pub fn new(cl: &'a ClosedLoop) -> Self {
        Self {
            cl,
            label: "run".to_owned(),
            limits: Vec::new(),
            derive_limits: true,
            targets: Vec::new(),
            conventions: true,
            markers: Vec::new(),
            thresholds: Thresholds::default(),
        }
    }

    /// The label: file name prefix and title.
    pub fn label(mut self, label: impl Into<String>) -> Self {
        self.label = label.into();
        self
    }

    /// A limit `lo <= v <= hi` of state or control `name` of `agent` (drawn dotted in the
    /// signal's colour). It replaces a limit derived from the inequality blocks.
    pub fn limit(mut self, agent: &str, name: &str, lo: Option<f64>, hi: Option<f64>) -> Self {
        self.limits.push(UserLimit {
            agent: agent.to_owned(),
            name: name.to_owned(),
            bound: Bound { lo, hi },
        });
        self
    }

    /// Whether to derive limits from the components' inequality blocks (default: yes; see
    /// [`crate::limits`]).
    pub fn derive_limits(mut self, on: bool) -> Self {
        self.derive_limits = on;
        self
    }

    /// A target beyond [`TARGET_CONVENTION`] (which applies unless
    /// [`Report::target_convention`] turns it off).
    pub fn target(mut self, target: Target) -> Self {
        self.targets.push(target);
        self
    }

    /// Whether targets follow [`TARGET_CONVENTION`] (default: yes).
    pub fn target_convention(mut self, on: bool) -> Self {
        self.conventions = on;
        self
    }

    /// An obstacle in the x-y plane: a circle of radius `radius` at `center` on the path plot.
    pub fn obstacle(mut self, center: [f64; 2], radius: f64, name: &str) -> Self {
        self.markers.push(Marker {
            name: name.to_owned(),
            at: (center[0], center[1]),
            shape: Shape::Circle(radius),
            colour: Colour::Black,
        });
        self
    }

    /// A waypoint in the x-y plane (a cross on the path plot).
    pub fn waypoint(mut self, at: [f64; 2], name: &str) -> Self {
        self.markers.push(Marker {
            name: name.to_owned(),
            at: (at[0], at[1]),
            shape: Shape::Cross,
            colour: Colour::Grey,
        });
        self
    }

    /// The thresholds of the diagnosis.
    pub fn thresholds(mut self, thresholds: Thresholds) -> Self {
        self.thresholds = thresholds;
        self
    }

    fn record(&self) -> &Record {
        self.cl.record()
    }

    /// The run's statistics.
    pub fn stats(&self) -> RunStats {
        RunStats::of(&self.label, self.cl)
    }

    /// The values of every constraint block over the run.
    pub fn constraint_values(&self) -> Vec<BlockValues> {
        constraints::values(self.cl)
    }

    /// The diagnosis of the run.
    pub fn diagnosis(&self) -> Diagnosis {
        Diagnosis::with(self.cl, &self.thresholds, &self.constraint_values())
    }

    /// The summary text: statistics and diagnosis.
    pub fn summary_text(&self) -> String {
        format!("{}\n{}", self.stats(), self.diagnosis())
    }

    /// The targets in force: the user's, then the convention's for every tracked parameter.
    fn targets(&self) -> Vec<Target> {
        let mut t = self.targets.clone();
        if self.conventions {
            for agent in self.record().agent_names() {
                for (param, controls, weight) in TARGET_CONVENTION {
                    let label = format!("{agent}.{param}");
                    let tracked = self.record().tracked().any(|(l, _)| l == label);
                    if tracked && !t.iter().any(|x| x.agent == agent && x.param == param) {
                        t.push(Target {
                            agent: agent.clone(),
                            param: param.to_owned(),
                            controls,
                            weight: Some(weight.to_owned()),
                        });
                    }
                }
            }
        }
        t
    }

    /// The target series of `agent`'s signal `k` (a state, or a control): the tracked
    /// parameter entry over time, `None` if there is none or its weight is zero.
    fn target_series(
        &self,
        targets: &[Target],
        agent: &str,
        controls: bool,
        k: usize,
    ) -> Option<Vec<f64>> {
        let t = targets
            .iter()
            .find(|t| t.agent == agent && t.controls == controls)?;
        // The weight of the agent (still in the composition, or removed by an event).
        let r = self.record();
        let views = constraints::views(self.cl);
        let view = views
            .iter()
            .find(|v| v.info.kind == Kind::Agent && agent_label(r, v.handle) == agent);
        if let (Some(w), Some(v)) = (&t.weight, view)
            && let Some(p) = v.info.param(w)
            && k < p.len
            && v.params.get(p.offset + k) == Some(&0.0)
        {
            return None;
        }
        self.record().param(&format!("{agent}.{}", t.param), k)
    }

    /// Limits per agent: `(agent, name, control, bound)`, derived and given.
    pub fn limits(&self) -> Vec<(String, String, bool, Bound)> {
        let r = self.record();
        let mut out: Vec<(String, String, bool, Bound)> = Vec::new();
        if self.derive_limits {
            for v in constraints::views(self.cl) {
                let (info, component) = (v.info, v.component);
                if info.n_in == 0 || info.kind == Kind::Coupling {
                    continue;
                }
                let Some(&agent) = v.sides.first() else {
                    continue;
                };
                let name = agent_label(r, agent);
                let side = &info.sides[0];
                // The operating point: the first step with every input recorded.
                let xs: Vec<Vec<f64>> = side
                    .states
                    .iter()
                    .map(|n| r.state(&name, n).unwrap_or_default())
                    .collect();
                let us: Vec<Vec<f64>> = side
                    .controls
                    .iter()
                    .map(|n| r.control(&name, n).unwrap_or_default())
                    .collect();
                let k = (0..r.len()).find(|&k| {
                    xs.iter()
                        .chain(&us)
                        .all(|s| s.get(k).is_some_and(|v| v.is_finite()))
                });
                let at = |s: &[Vec<f64>]| -> Vec<f64> {
                    s.iter()
                        .map(|v| k.and_then(|k| v.get(k).copied()).unwrap_or(0.0))
                        .collect()
                };
                let params = v.params_over_time(r);
                let p = match k.and_then(|k| params.get(k)) {
                    Some(p) => p.clone(),
                    None => v.params.to_vec(),
                };
                for (input, bound) in limits::derive(component, &p, &at(&xs), &at(&us)) {
                    let (n, control) = match input {
                        Input::State(i) => (side.states[i], false),
                        Input::Control(i) => (side.controls[i], true),
                    };
                    match out
                        .iter_mut()
                        .find(|l| l.0 == name && l.1 == n && l.2 == control)
                    {
                        Some(l) => l.3 = l.3.and(bound),
                        None => out.push((name.clone(), n.to_owned(), control, bound)),
                    }
                }
            }
        }
        for u in &self.limits {
            let control = r.control(&u.agent, &u.name).is_some();
            out.retain(|l| !(l.0 == u.agent && l.1 == u.name));
            out.push((u.agent.clone(), u.name.clone(), control, u.bound));
        }
        out
    }

    fn events(&self) -> Vec<EventMark> {
        self.cl
            .event_log()
            .iter()
            .map(|e| EventMark {
                t: e.t,
                label: event_label(&e.what),
                refused: e.result.is_err(),
            })
            .collect()
    }

    /// Every figure of the report, in file order.
    pub fn figures(&self) -> Vec<Figure> {
        let r = self.record();
        let t = r.time().to_vec();
        let targets = self.targets();
        let limits = self.limits();
        let events = self.events();
        let mut figs = Vec::new();
        for agent in r.agent_names() {
            for controls in [false, true] {
                let signals = signals(r, &agent, controls);
                if signals.is_empty() {
                    continue;
                }
                // One panel per unit, in order of first appearance.
                let mut units: Vec<&str> = Vec::new();
                for (_, u) in &signals {
                    if !units.contains(&u.as_str()) {
                        units.push(u);
                    }
                }
                let mut panels = Vec::new();
                for unit in units {
                    let mut p = Panel::new(unit_label(unit));
                    let mut bounded: Vec<(Bound, Vec<String>, usize)> = Vec::new();
                    let members = signals.iter().filter(|(_, u)| u == unit);
                    for (k, (name, _)) in members.enumerate() {
                        let y = if controls {
                            r.control(&agent, name)
                        } else {
                            r.state(&agent, name)
                        }
                        .unwrap_or_default();
                        p.lines.push(Line::new(name.clone(), t.clone(), y, k));
                        let index = index_of(r, &agent, name, controls);
                        if let Some(target) =
                            index.and_then(|i| self.target_series(&targets, &agent, controls, i))
                        {
                            p.lines.push(Line {
                                name: Some(format!("{name} target")),
                                x: t.clone(),
                                y: target,
                                colour: Colour::Palette(k),
                                stroke: Stroke::Dashed,
                                width: 2,
                            });
                        }
                        if let Some((_, _, _, b)) = limits
                            .iter()
                            .find(|l| l.0 == agent && &l.1 == name && l.2 == controls)
                        {
                            match bounded.iter_mut().find(|(x, _, _)| x == b) {
                                Some((_, names, _)) => names.push(name.clone()),
                                None => bounded.push((*b, vec![name.clone()], k)),
                            }
                        }
                    }
                    // Limits shared by several signals (the same box on every input) are one
                    // grey pair; a signal's own limits are drawn in its colour.
                    for (b, names, k) in std::mem::take(&mut bounded) {
                        let colour = if names.len() > 1 {
                            Colour::Grey
                        } else {
                            Colour::Palette(k)
                        };
                        let mut label = Some(format!("{} limits", names.join(", ")));
                        for v in [b.lo, b.hi].into_iter().flatten() {
                            p.hlines.push(HLine {
                                y: v,
                                name: label.take(),
                                colour,
                                stroke: Stroke::Dotted,
                            });
                        }
                    }
                    panels.push(p);
                }
                let what = if controls { "controls" } else { "states" };
                let mut f = Figure::time(format!("{} {agent} {what}", self.label), panels);
                f.events = events.clone();
                figs.push(f);
            }
        }
        if let Some(f) = self.path_figure(&targets) {
            figs.push(f);
        }
        if let Some(f) = self.constraint_figure(&t, &events) {
            figs.push(f);
        }
        figs.push(self.residual_figure(&t, &events));
        figs.push(self.time_figure(&t, &events));
        figs
    }

    fn path_figure(&self, targets: &[Target]) -> Option<Figure> {
        let r = self.record();
        let mut p = Panel::new("y [m]");
        let mut unit = None;
        for (k, agent) in r.agent_names().into_iter().enumerate() {
            let (Some(x), Some(y)) = (r.state(&agent, "x"), r.state(&agent, "y")) else {
                continue;
            };
            unit = unit.or_else(|| state_unit(r, &agent, "x"));
            if let Some(start) = x
                .iter()
                .zip(&y)
                .find(|(a, b)| a.is_finite() && b.is_finite())
            {
                p.markers.push(Marker {
                    name: "start".into(),
                    at: (*start.0, *start.1),
                    shape: Shape::Dot,
                    colour: Colour::Palette(k),
                });
            }
            p.lines.push(Line::new(agent.clone(), x, y, k));
            // The targets' distinct x-y positions: waypoints.
            let (ix, iy) = (
                index_of(r, &agent, "x", false),
                index_of(r, &agent, "y", false),
            );
            if let (Some(ix), Some(iy)) = (ix, iy)
                && let (Some(tx), Some(ty)) = (
                    self.target_series(targets, &agent, false, ix),
                    self.target_series(targets, &agent, false, iy),
                )
            {
                let mut seen: Vec<(f64, f64)> = Vec::new();
                for (a, b) in tx.into_iter().zip(ty) {
                    if a.is_finite() && b.is_finite() && !seen.contains(&(a, b)) {
                        seen.push((a, b));
                        p.markers.push(Marker {
                            name: format!("{agent} target"),
                            at: (a, b),
                            shape: Shape::Cross,
                            colour: Colour::Palette(k),
                        });
                    }
                }
            }
        }
        if p.lines.is_empty() {
            return None;
        }
        p.markers.extend(self.markers.iter().cloned());
        let u = unit.filter(|u| !u.is_empty()).unwrap_or("m");
        p.y_label = format!("y [{u}]");
        Some(Figure {
            title: format!("{} xy path", self.label),
            x_label: format!("x [{u}]"),
            panels: vec![p],
            events: Vec::new(),
            path: true,
        })
    }

    fn constraint_figure(&self, t: &[f64], events: &[EventMark]) -> Option<Figure> {
        let blocks = self.constraint_values();
        let mut panels: Vec<Panel> = Vec::new();
        let mut by_component: Vec<(String, Vec<&BlockValues>)> = Vec::new();
        for b in &blocks {
            match by_component.iter_mut().find(|(c, _)| *c == b.component) {
                Some((_, v)) => v.push(b),
                None => by_component.push((b.component.clone(), vec![b])),
            }
        }
        for (component, blocks) in by_component {
            let mut p = Panel::new(format!("{component}: c"));
            let mut k = 0;
            for b in blocks {
                for (row, v) in b.rows.iter().enumerate() {
                    let rel = if b.inequality { "<= 0" } else { "= 0" };
                    let name = if b.rows.len() == 1 {
                        format!("{} {rel}", b.block)
                    } else {
                        format!("{}[{row}] {rel}", b.block)
                    };
                    p.lines.push(Line::new(name, t.to_vec(), v.clone(), k));
                    k += 1;
                }
            }
            p.hlines.push(HLine {
                y: 0.0,
                name: None,
                colour: Colour::Black,
                stroke: Stroke::Solid,
            });
            panels.push(p);
        }
        if panels.is_empty() {
            return None;
        }
        let mut f = Figure::time(format!("{} constraints", self.label), panels);
        f.events = events.to_vec();
        Some(f)
    }

    fn residual_figure(&self, t: &[f64], events: &[EventMark]) -> Figure {
        let r = self.record();
        let set = self.cl.solver().settings();
        let mut f_norm = Panel::new("||F||");
        f_norm.log_y = true;
        f_norm
            .lines
            .push(Line::new("||F||", t.to_vec(), r.f_norm().to_vec(), 0));
        // Updates that stopped at kmax, as dots on the residual.
        let at_kmax: Vec<f64> = r
            .status()
            .iter()
            .zip(r.f_norm())
            .map(|(s, &f)| {
                if matches!(s, StepStatus::Solved(Status::MaxIterations)) {
                    f
                } else {
                    f64::NAN
                }
            })
            .collect();
        if at_kmax.iter().any(|v| v.is_finite()) {
            f_norm.lines.push(Line {
                name: Some("stopped at kmax".into()),
                x: t.to_vec(),
                y: at_kmax,
                colour: Colour::Palette(1),
                stroke: Stroke::Solid,
                width: 1,
            });
        }
        let mut iters = Panel::new("GMRES iterations");
        iters.lines.push(Line::new(
            "iterations",
            t.to_vec(),
            r.gmres_iterations().iter().map(|&k| f64::from(k)).collect(),
            2,
        ));
        iters.hlines.push(HLine {
            y: set.kmax as f64,
            name: Some(format!("kmax = {}", set.kmax)),
            colour: Colour::Red,
            stroke: Stroke::Dashed,
        });
        let mut f = Figure::time(
            format!("{} optimality residual", self.label),
            vec![f_norm, iters],
        );
        f.events = events.to_vec();
        f
    }

    fn time_figure(&self, t: &[f64], events: &[EventMark]) -> Figure {
        let r = self.record();
        let dt_ms = self.cl.solver().settings().dt * 1e3;
        let ms: Vec<f64> = r
            .update_time()
            .iter()
            .zip(r.status())
            .map(|(d, s)| {
                if matches!(s, StepStatus::Refused(_)) {
                    f64::NAN
                } else {
                    d.as_secs_f64() * 1e3
                }
            })
            .collect();
        let window = (ms.len() / 50).clamp(5, 501);
        let q = rolling_quantiles(&ms, window, &[0.05, 0.5, 0.95]);
        let mut p = Panel::new("update time [ms]");
        p.log_y = true;
        p.lines.push(Line {
            name: Some("each update".into()),
            x: t.to_vec(),
            y: ms,
            colour: Colour::LightGrey,
            stroke: Stroke::Solid,
            width: 1,
        });
        p.bands.push(Band {
            name: format!("p5-p95 over {window} updates"),
            x: t.to_vec(),
            lo: q[0].clone(),
            hi: q[2].clone(),
            colour: Colour::Palette(0),
        });
        p.lines
            .push(Line::new("running median", t.to_vec(), q[1].clone(), 0));
        p.hlines.push(HLine {
            y: dt_ms,
            name: Some(format!(
                "t_c = dt = {} ms",
                crate::summary::trim_float(dt_ms)
            )),
            colour: Colour::Red,
            stroke: Stroke::Dashed,
        });
        let mut f = Figure::time(format!("{} computation time", self.label), vec![p]);
        f.events = events.to_vec();
        f
    }

    /// The CSV files: `(stem, contents)`: the record ([`Record::to_csv`]) and, if there are
    /// any, the constraint values (`<label>-constraint-values`).
    pub fn csv_files(&self) -> Vec<(String, String)> {
        let r = self.record();
        let mut out = vec![(self.label.clone(), r.to_csv())];
        let blocks = self.constraint_values();
        if !blocks.is_empty() {
            let names: Vec<String> = blocks
                .iter()
                .flat_map(|b| {
                    (0..b.rows.len()).map(move |k| format!("{}.{}[{k}]", b.component, b.block))
                })
                .collect();
            let cols: Vec<(&str, &[f64])> = names
                .iter()
                .map(String::as_str)
                .zip(blocks.iter().flat_map(|b| b.rows.iter().map(Vec::as_slice)))
                .collect();
            out.push((
                format!("{}-constraint-values", self.label),
                crate::csv::columns(Some(r.time()), &cols),
            ));
        }
        out
    }

    /// Writes the CSV files, the SVG plots and `<label>-summary.txt` into `dir` (which must
    /// exist); returns the files written, in order. File names are [`file_stem`]s of the
    /// titles, made unique among those of this call.
    pub fn write(&self, dir: &Path) -> Result<Vec<PathBuf>, WriteError> {
        let mut taken = Vec::new();
        self.write_into(dir, &mut taken)
    }

    /// [`Report::write`] with file stems kept unique among `taken` (several reports in one
    /// directory).
    pub fn write_into(
        &self,
        dir: &Path,
        taken: &mut Vec<String>,
    ) -> Result<Vec<PathBuf>, WriteError> {
        let mut written = Vec::new();
        for (stem, text) in self.csv_files() {
            let path = dir.join(format!("{}.csv", unique_stem(file_stem(&stem), taken)));
            write_file(&path, &text)?;
            written.push(path);
        }
        for fig in self.figures() {
            if !fig.has_data() {
                continue;
            }
            let path = dir.join(format!("{}.svg", unique_stem(file_stem(&fig.title), taken)));
            render_svg(&fig, &path).map_err(|e| WriteError {
                path: path.clone(),
                error: std::io::Error::other(e),
            })?;
            written.push(path);
        }
        let stem = unique_stem(file_stem(&format!("{}-summary", self.label)), taken);
        let path = dir.join(format!("{stem}.txt"));
        write_file(&path, &self.summary_text())?;
        written.push(path);
        Ok(written)
    }
}

/// An agent's states (or controls) with their units, over every segment, in order of
/// appearance.
fn signals(r: &Record, agent: &str, controls: bool) -> Vec<(String, String)> {
    let mut out: Vec<(String, String)> = Vec::new();
    for a in r.segments().iter().flat_map(|s| &s.agents) {
        if a.name != agent {
            continue;
        }
        let (names, units) = if controls {
            (a.controls, a.control_units)
        } else {
            (a.states, a.state_units)
        };
        for (k, n) in names.iter().enumerate() {
            if !out.iter().any(|(m, _)| m == n) {
                out.push((
                    (*n).to_owned(),
                    units.get(k).copied().unwrap_or("").to_owned(),
                ));
            }
        }
    }
    out
}

/// The index of a signal in its agent's states (controls).
fn index_of(r: &Record, agent: &str, name: &str, controls: bool) -> Option<usize> {
    r.segments()
        .iter()
        .flat_map(|s| &s.agents)
        .find(|a| a.name == agent)
        .and_then(|a| {
            let names = if controls { a.controls } else { a.states };
            names.iter().position(|n| *n == name)
        })
}

fn state_unit(r: &Record, agent: &str, name: &str) -> Option<&'static str> {
    r.segments()
        .iter()
        .flat_map(|s| &s.agents)
        .find(|a| a.name == agent)
        .and_then(|a| {
            let k = a.states.iter().position(|n| *n == name)?;
            a.state_units.get(k).copied()
        })
}

/// `[m/s]`, or `(no unit)`.
fn unit_label(unit: &str) -> String {
    if unit.is_empty() {
        "(no unit)".to_owned()
    } else {
        format!("[{unit}]")
    }
}

/// A short label of an event from its `Debug` form: the variant and the first quoted name
/// (`SetParam uav`, `AddAgent uav3`).
pub fn event_label(what: &str) -> String {
    let kind: String = what
        .chars()
        .take_while(|c| c.is_alphanumeric() || *c == '_')
        .collect();
    let quoted_after = |key: &str| {
        let rest = &what[what.find(key)? + key.len()..];
        rest.split('"').next()
    };
    let name = quoted_after("name: Some(\"")
        .or_else(|| quoted_after("Name(\""))
        .or_else(|| what.split('"').nth(1))
        .filter(|n| !n.is_empty() && n.len() <= 24);
    match name {
        Some(n) => format!("{kind} {n}"),
        None => kind,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn event_labels_are_short() {
        assert_eq!(
            event_label(r#"SetParam { target: Name("uav"), name: "x_des", values: [0.0] }"#),
            "SetParam uav"
        );
        assert_eq!(event_label("Remove { target: Handle(#0.0) }"), "Remove");
        assert_eq!(
            event_label(
                r#"AddAgent { component: "Rhmy", options: AddOptions { name: Some("uav3"), params: None } }"#
            ),
            "AddAgent uav3"
        );
        assert_eq!(unit_label(""), "(no unit)");
        assert_eq!(unit_label("m/s"), "[m/s]");
    }
}
