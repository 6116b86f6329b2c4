//! Constraint values over a run: every equality and inequality row of the components of a
//! closed loop, evaluated after the run at the recorded states and applied controls.
//!
//! The record holds no constraint values (the control update stays free of extra work), so
//! they are recomputed here from the components: those still in the composition at the end
//! of the run and those an event removed ([`Record::retired`], kept with their objects), each
//! over the steps it existed (the record's segments list the components of each layout).
//! Parameters are taken per step where the record tracks them
//! ([`denmpc::closed_loop::ClosedLoop::track_param`], [`crate::track_constraint_params`]), the
//! current values (for a removed component: those at its removal) otherwise. Steps where the
//! component did not exist or an input is missing are NaN.

use denmpc::closed_loop::{ClosedLoop, Record};
use denmpc::component::{Component, ComponentInfo, Kind, Point};
use denmpc::compose::{Composition, Handle};

/// A component of the run, live or removed by an event: what the report needs of it.
pub(crate) struct View<'a> {
    pub handle: Handle,
    pub name: Option<&'a str>,
    pub info: &'static ComponentInfo,
    pub component: &'a dyn Component,
    /// The agents of its sides (an agent's own side is itself).
    pub sides: Vec<Handle>,
    /// Its parameters at the end of the run, or at its removal.
    pub params: &'a [f64],
}

impl View<'_> {
    /// The component's parameters at every step: tracked ones per step (the record labels
    /// them by the component's name, else its handle), the others at their last values.
    pub fn params_over_time(&self, r: &Record) -> Vec<Vec<f64>> {
        let prefix = self
            .name
            .map_or_else(|| self.handle.to_string(), str::to_owned);
        tracked_params(r, self.info, self.params, &prefix)
    }
}

/// Every component of the run: those of the composition in its order, then those removed
/// by events in removal order.
pub(crate) fn views(cl: &ClosedLoop) -> Vec<View<'_>> {
    let c = cl.composition();
    let mut out = Vec::new();
    for &h in c.handles() {
        let (Ok(info), Ok(component), Ok(params)) = (c.info(h), c.component(h), c.params(h)) else {
            continue;
        };
        out.push(View {
            handle: h,
            name: c.name(h).ok().flatten(),
            info,
            component,
            sides: side_agents(c, h),
            params,
        });
    }
    for r in cl.record().retired() {
        let info = r.info();
        let sides = if info.kind == Kind::Agent {
            vec![r.handle]
        } else {
            r.agents.iter().flatten().copied().collect()
        };
        out.push(View {
            handle: r.handle,
            name: r.name.as_deref(),
            info,
            component: r.component.as_ref(),
            sides,
            params: &r.params,
        });
    }
    out
}

/// Whether component `h` existed at each step (in the segments that list it).
pub(crate) fn existed(r: &Record, h: Handle) -> Vec<bool> {
    let mut out = vec![false; r.len()];
    let segments = r.segments();
    for (i, s) in segments.iter().enumerate() {
        if !s.components.contains(&h) {
            continue;
        }
        let end = segments.get(i + 1).map_or(r.len(), |n| n.first_step);
        for e in out.iter_mut().take(end).skip(s.first_step) {
            *e = true;
        }
    }
    out
}

/// How the record names agent `h`: the name of its layout in the record, else its handle.
pub(crate) fn agent_label(r: &Record, h: Handle) -> String {
    r.segments()
        .iter()
        .flat_map(|s| &s.agents)
        .find(|a| a.handle == h)
        .map_or_else(|| h.to_string(), |a| a.name.clone())
}

/// How reports name a component: its given name, else its type and the agents it is on
/// (`InputLimits on uav1`, `CollisionAvoidance uav1-uav2`).
pub(crate) fn view_label(r: &Record, v: &View<'_>) -> String {
    if let Some(n) = v.name {
        return n.to_owned();
    }
    if v.info.kind == Kind::Agent {
        return format!("{} {}", v.info.name, v.handle);
    }
    let agents: Vec<String> = v.sides.iter().map(|&a| agent_label(r, a)).collect();
    match agents.as_slice() {
        [] => format!("{} {}", v.info.name, v.handle),
        [a] => format!("{} on {a}", v.info.name),
        many => format!("{} {}", v.info.name, many.join("-")),
    }
}

/// The values of one constraint block over the run.
#[derive(Clone, Debug, PartialEq)]
pub struct BlockValues {
    /// The component's label (its given name, or its type and handle).
    pub component: String,
    /// The block's name.
    pub block: &'static str,
    /// Inequality (`c <= 0`) or equality (`c = 0`).
    pub inequality: bool,
    /// One series per row, aligned with [`Record::time`].
    pub rows: Vec<Vec<f64>>,
}

impl BlockValues {
    /// The largest finite value of any row from step `from` on (`-inf` for none): positive
    /// means the constraint was violated.
    pub fn max_from(&self, from: usize) -> f64 {
        self.rows
            .iter()
            .flat_map(|r| r.iter().skip(from))
            .copied()
            .filter(|v| v.is_finite())
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

/// The agents bound to the sides of component `h` (an agent's own side is itself).
pub(crate) fn side_agents(c: &Composition, h: Handle) -> Vec<Handle> {
    match (c.kind(h), c.attached(h)) {
        (Ok(Kind::Agent), _) => vec![h],
        (_, Ok(a)) => a.into_iter().flatten().collect(),
        _ => Vec::new(),
    }
}

/// The parameter vector of a component labelled `prefix` in the record at every step:
/// its tracked parameters per step, `now` for the rest.
pub(crate) fn tracked_params(
    r: &Record,
    info: &ComponentInfo,
    now: &[f64],
    prefix: &str,
) -> Vec<Vec<f64>> {
    let mut rows = vec![now.to_vec(); r.len()];
    for p in info.params {
        let tracked = format!("{prefix}.{}", p.name);
        for k in 0..p.len {
            if let Some(v) = r.param(&tracked, k) {
                for (row, v) in rows.iter_mut().zip(v) {
                    // After its removal the component is not evaluated anyway.
                    if v.is_finite() {
                        row[p.offset + k] = v;
                    }
                }
            }
        }
    }
    rows
}

/// The recorded inputs of one side: `(states, controls)`, one series per name.
pub(crate) fn side_series(
    r: &Record,
    agent: &str,
    states: &[&str],
    controls: &[&str],
) -> [Vec<Vec<f64>>; 2] {
    let nan = || vec![f64::NAN; r.len()];
    [
        states
            .iter()
            .map(|n| r.state(agent, n).unwrap_or_else(nan))
            .collect(),
        controls
            .iter()
            .map(|n| r.control(agent, n).unwrap_or_else(nan))
            .collect(),
    ]
}

/// Walks the recorded steps at which `v` existed: `visit(k, Some(point))` with its recorded
/// inputs and its parameters at step `k`, `visit(k, None)` where one of its inputs is missing
/// or not finite. Nothing when its sides do not match its agents.
pub(crate) fn walk_points(
    r: &Record,
    v: &View<'_>,
    mut visit: impl FnMut(usize, Option<&Point<'_>>),
) {
    if v.sides.len() != v.info.sides.len() {
        return;
    }
    let inputs: Vec<[Vec<Vec<f64>>; 2]> = v
        .info
        .sides
        .iter()
        .zip(&v.sides)
        .map(|(s, &a)| side_series(r, &agent_label(r, a), s.states, s.controls))
        .collect();
    let params = v.params_over_time(r);
    let existed = existed(r, v.handle);
    let mut buf: Vec<[Vec<f64>; 2]> = vec![[Vec::new(), Vec::new()]; 2];
    for k in (0..r.len()).filter(|&k| existed[k]) {
        for (s, side) in inputs.iter().enumerate() {
            for v in 0..2 {
                buf[s][v].clear();
                buf[s][v].extend(side[v].iter().map(|series| series[k]));
            }
        }
        if buf.iter().flatten().flatten().any(|v| !v.is_finite()) {
            visit(k, None);
            continue;
        }
        let at = Point {
            t: r.time()[k],
            x: [&buf[0][0], &buf[1][0]],
            u: [&buf[0][1], &buf[1][1]],
            p: &params[k],
        };
        visit(k, Some(&at));
    }
}

/// Every constraint block of every component of `cl` (live, then removed by events),
/// evaluated at every recorded step it existed (NaN at the others).
pub fn values(cl: &ClosedLoop) -> Vec<BlockValues> {
    let r = cl.record();
    let mut out = Vec::new();
    for v in views(cl) {
        let (info, component) = (v.info, v.component);
        if info.n_in == 0 && info.n_eq == 0 || v.sides.len() != info.sides.len() {
            continue;
        }
        let name = view_label(r, &v);
        let mut ceq_rows = vec![vec![f64::NAN; r.len()]; info.n_eq];
        let mut cin_rows = vec![vec![f64::NAN; r.len()]; info.n_in];
        let mut ceq = vec![0.0; info.n_eq];
        let mut cin = vec![0.0; info.n_in];
        walk_points(r, &v, |k, at| {
            let Some(at) = at else { return };
            ceq.fill(f64::NAN);
            cin.fill(f64::NAN);
            component.residuals(at, &mut ceq, &mut cin);
            for (row, &v) in ceq_rows.iter_mut().zip(&ceq) {
                row[k] = v;
            }
            for (row, &v) in cin_rows.iter_mut().zip(&cin) {
                row[k] = v;
            }
        });
        for b in info.inequalities {
            out.push(BlockValues {
                component: name.clone(),
                block: b.name,
                inequality: true,
                rows: cin_rows[b.offset..b.offset + b.len].to_vec(),
            });
        }
        for b in info.equalities {
            out.push(BlockValues {
                component: name.clone(),
                block: b.name,
                inequality: false,
                rows: ceq_rows[b.offset..b.offset + b.len].to_vec(),
            });
        }
    }
    out
}
