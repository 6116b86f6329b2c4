//! Constraint values over a run: every equality and inequality row of the components of a
//! closed loop, evaluated after the run at the recorded states and applied controls.
//!
//! The record holds no constraint values (the control update stays free of extra work), so
//! they are recomputed here from the components that are still in the composition at the end
//! of the run (a component removed by an event is gone with its object). Parameters are taken
//! per step where the record tracks them ([`denmpc::closed_loop::ClosedLoop::track_param`],
//! [`crate::track_constraint_params`]), the current values otherwise. Steps where an input is
//! missing (its agent absent) are NaN.

use denmpc::closed_loop::{ClosedLoop, Record};
use denmpc::component::{Kind, Point};
use denmpc::compose::{Composition, Handle};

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

/// How the record names agent `h`: its given name, else its handle (as the record does).
pub(crate) fn label(c: &Composition, h: Handle) -> String {
    match c.name(h) {
        Ok(Some(n)) => n.to_owned(),
        _ => h.to_string(),
    }
}

/// How reports name component `h`: its given name, else its type and the agents it is on
/// (`InputLimits on uav1`, `CollisionAvoidance uav1-uav2`).
pub(crate) fn component_label(c: &Composition, h: Handle) -> String {
    match (c.name(h), c.info(h)) {
        (Ok(Some(n)), _) => n.to_owned(),
        (_, Ok(info)) => {
            let agents: Vec<String> = match c.attached(h) {
                Ok(a) => a.into_iter().flatten().map(|a| label(c, a)).collect(),
                Err(_) => Vec::new(),
            };
            match agents.as_slice() {
                [] => format!("{} {h}", info.name),
                [a] => format!("{} on {a}", info.name),
                many => format!("{} {}", info.name, many.join("-")),
            }
        }
        _ => h.to_string(),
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

/// A component's parameter vector at every step: tracked parameters per step, the current
/// values for the rest.
pub(crate) fn params_over_time(cl: &ClosedLoop, h: Handle) -> Vec<Vec<f64>> {
    let (c, r) = (cl.composition(), cl.record());
    let (Ok(info), Ok(now)) = (c.info(h), c.params(h)) else {
        return Vec::new();
    };
    let mut rows = vec![now.to_vec(); r.len()];
    let prefix = label(c, h);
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

/// Every constraint block of every live component of `cl`, evaluated at every recorded step.
pub fn values(cl: &ClosedLoop) -> Vec<BlockValues> {
    let (c, r) = (cl.composition(), cl.record());
    let mut out = Vec::new();
    for &h in c.handles() {
        let (Ok(info), Ok(component)) = (c.info(h), c.component(h)) else {
            continue;
        };
        if info.n_in == 0 && info.n_eq == 0 {
            continue;
        }
        let agents = side_agents(c, h);
        if agents.len() != info.sides.len() {
            continue;
        }
        let inputs: Vec<[Vec<Vec<f64>>; 2]> = info
            .sides
            .iter()
            .zip(&agents)
            .map(|(s, &a)| side_series(r, &label(c, a), s.states, s.controls))
            .collect();
        let params = params_over_time(cl, h);
        let mut ceq_rows = vec![vec![f64::NAN; r.len()]; info.n_eq];
        let mut cin_rows = vec![vec![f64::NAN; r.len()]; info.n_in];
        let mut ceq = vec![0.0; info.n_eq];
        let mut cin = vec![0.0; info.n_in];
        let mut buf: Vec<[Vec<f64>; 2]> = vec![[Vec::new(), Vec::new()]; 2];
        for k in 0..r.len() {
            for (s, side) in inputs.iter().enumerate() {
                for v in 0..2 {
                    buf[s][v].clear();
                    buf[s][v].extend(side[v].iter().map(|series| series[k]));
                }
            }
            if buf.iter().flatten().flatten().any(|v| !v.is_finite()) {
                continue;
            }
            let at = Point {
                t: r.time()[k],
                x: [&buf[0][0], &buf[1][0]],
                u: [&buf[0][1], &buf[1][1]],
                p: &params[k],
            };
            ceq.fill(f64::NAN);
            cin.fill(f64::NAN);
            component.residuals(&at, &mut ceq, &mut cin);
            for (row, &v) in ceq_rows.iter_mut().zip(&ceq) {
                row[k] = v;
            }
            for (row, &v) in cin_rows.iter_mut().zip(&cin) {
                row[k] = v;
            }
        }
        let name = component_label(c, h);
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
