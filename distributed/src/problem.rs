//! A multi-agent problem described once, built as the central composition or as any agent's
//! local problem, with the same component names in both, so that their solutions can be
//! compared entry by entry.

use denmpc::closed_loop::ClosedLoop;
use denmpc::compose::{AddOptions, Composition, Handle};
use denmpc::local::{CouplingOptions, LocalError, LocalProblem, constraint_key, coupling_key};
use denmpc::sim::Plant;
use denmpc::{Component, Ocp, Settings};

/// Makes a fresh component (components are boxed per composition).
pub type Make = fn() -> Box<dyn Component>;

/// One agent: its type, name, parameters, start state and constraints.
#[derive(Clone)]
pub struct AgentSpec {
    /// Unique name (`uav1`).
    pub name: String,
    /// The agent component.
    pub make: Make,
    /// Its whole parameter vector.
    pub params: Vec<f64>,
    /// Start state.
    pub x0: Vec<f64>,
    /// Constraints on it, each with its whole parameter vector.
    pub constraints: Vec<(Make, Vec<f64>)>,
}

/// One coupling over the ordered pair `(i, j)`.
#[derive(Clone)]
pub struct CouplingSpec {
    /// The coupling component.
    pub make: Make,
    /// Side `i` (the owner of its rows).
    pub i: String,
    /// Side `j`.
    pub j: String,
    /// Its whole parameter vector.
    pub params: Vec<f64>,
    /// Every term acts on `i` only: `j`'s local problem leaves it out.
    pub acting_on_i_only: bool,
}

impl CouplingSpec {
    /// The coupling's key in every composition built from the problem.
    pub fn key(&self) -> String {
        coupling_key((self.make)().info().name, &self.i, &self.j)
    }
}

/// A whole multi-agent problem.
#[derive(Clone, Default)]
pub struct Problem {
    /// The agents, in the central layout's order.
    pub agents: Vec<AgentSpec>,
    /// The couplings, in the central layout's order.
    pub couplings: Vec<CouplingSpec>,
}

/// A component's parameter vector: its defaults with named overrides.
///
/// # Panics
/// On an unknown name or a wrong length (problem definitions are code; a mistake there is a
/// programming error found by the first test that builds the problem).
pub fn params(make: Make, overrides: &[(&str, &[f64])]) -> Vec<f64> {
    let c = make();
    let info = c.info();
    let mut p = info.default_params.to_vec();
    for (name, v) in overrides {
        let pi = info
            .param(name)
            .unwrap_or_else(|| panic!("{} has no parameter `{name}`", info.name));
        assert_eq!(pi.len, v.len(), "length of {}.{name}", info.name);
        p[pi.offset..pi.offset + pi.len].copy_from_slice(v);
    }
    p
}

impl Problem {
    /// The agent named `name`.
    pub fn agent(&self, name: &str) -> Option<&AgentSpec> {
        self.agents.iter().find(|a| a.name == name)
    }

    /// The central composition: agents by name, constraints `"<Type>/<agent>"`, couplings
    /// `"<Type>/<i>/<j>"`.
    pub fn central(&self) -> Result<Composition, LocalError> {
        let mut c = Composition::new();
        let mut handles: Vec<(String, Handle)> = Vec::new();
        for a in &self.agents {
            let h = c.add_agent(
                (a.make)(),
                AddOptions::named(&a.name).with_params(a.params.clone()),
            )?;
            handles.push((a.name.clone(), h));
        }
        for a in &self.agents {
            let h = c.handle(&a.name)?;
            for (make, p) in &a.constraints {
                let comp = make();
                let key = constraint_key(comp.info().name, &a.name);
                c.add_constraint(comp, h, AddOptions::named(key).with_params(p.clone()))?;
            }
        }
        for k in &self.couplings {
            let (i, j) = (c.handle(&k.i)?, c.handle(&k.j)?);
            c.add_coupling(
                (k.make)(),
                i,
                j,
                AddOptions::named(k.key()).with_params(k.params.clone()),
            )?;
        }
        Ok(c)
    }

    /// The central start state.
    pub fn x0(&self) -> Vec<f64> {
        self.agents.iter().flat_map(|a| a.x0.clone()).collect()
    }

    /// The same problem with the start states taken from the central state `x`.
    pub fn with_states(&self, x: &[f64]) -> Problem {
        let mut p = self.clone();
        let mut k = 0;
        for a in &mut p.agents {
            let n = a.x0.len();
            if let Some(s) = x.get(k..k + n) {
                a.x0.copy_from_slice(s);
            }
            k += n;
        }
        p
    }

    /// The central closed loop: the central composition under `settings`, one explicit-Euler
    /// plant per agent (its own model and parameters, at the control rate).
    pub fn closed_loop(&self, settings: Settings) -> Result<ClosedLoop, String> {
        let c = self.central().map_err(|e| e.to_string())?;
        let handles: Vec<_> = self
            .agents
            .iter()
            .map(|a| c.handle(&a.name).map_err(|e| e.to_string()))
            .collect::<Result<_, _>>()?;
        let mut cl = ClosedLoop::new(c, settings).map_err(|e| e.to_string())?;
        for (a, h) in self.agents.iter().zip(handles) {
            let plant = Plant::new((a.make)(), &a.x0)
                .and_then(|p| p.with_params(&a.params))
                .map_err(|e| e.to_string())?;
            cl.add_plant(h, plant).map_err(|e| e.to_string())?;
        }
        Ok(cl)
    }

    /// The neighbours of `agent`: every agent it shares a coupling with that its local
    /// problem includes, in the order of the agents.
    pub fn neighbours(&self, agent: &str) -> Vec<&AgentSpec> {
        self.agents
            .iter()
            .filter(|a| {
                self.couplings.iter().any(|k| {
                    (k.i == agent && k.j == a.name)
                        || (k.j == agent && k.i == a.name && !k.acting_on_i_only)
                })
            })
            .collect()
    }

    /// Agent `agent`'s local problem, its neighbours' predictions of `stages` stages held
    /// stationary at their start states with zero controls.
    pub fn local(&self, agent: &str, stages: usize) -> Result<LocalProblem, LocalError> {
        let a = self
            .agent(agent)
            .ok_or_else(|| LocalError::UnknownAgent(agent.to_owned()))?;
        let mut lp = LocalProblem::new((a.make)(), &a.name, Some(a.params.clone()))?;
        for (make, p) in &a.constraints {
            lp.add_constraint(make(), None, Some(p.clone()))?;
        }
        for n in self.neighbours(agent) {
            let comp = (n.make)();
            let nu = comp.info().sides[0].controls.len();
            lp.add_neighbour(&n.name, comp.info(), stages, &n.x0, &vec![0.0; nu])?;
        }
        for k in &self.couplings {
            if k.i != agent && k.j != agent {
                continue;
            }
            lp.add_coupling(
                (k.make)(),
                &k.i,
                &k.j,
                CouplingOptions {
                    key: Some(k.key()),
                    params: Some(k.params.clone()),
                    acting_on_i_only: k.acting_on_i_only,
                },
            )?;
        }
        Ok(lp)
    }
}

/// For every entry of `local`'s stage vector, its entry in `central`'s (both built from the
/// same [`Problem`]), and the first entry of the own agent's states in `central`'s `x`.
/// `None` if a component of `local` is missing from `central`.
pub fn central_indices(local: &LocalProblem, central: &Composition) -> Option<(Vec<usize>, usize)> {
    let inner = local.composition();
    let nw = inner.dims().nw();
    let mut map = vec![usize::MAX; nw];
    for &h in inner.handles() {
        let Ok(Some(name)) = inner.name(h) else {
            continue;
        };
        let Ok(ch) = central.handle(name) else {
            continue;
        };
        let (a, b) = (inner.layout(h).ok()?, central.layout(ch).ok()?);
        for (ra, rb) in [(a.u, b.u), (a.eq, b.eq), (a.aux, b.aux)] {
            if ra.len() == rb.len() {
                for (ia, ib) in ra.zip(rb) {
                    map[ia] = ib;
                }
            }
        }
    }
    let own = central.handle(local.name()).ok()?;
    let x = central.layout(own).ok()?.x.start;
    let d = local.dims().nw();
    let out: Vec<usize> = (0..d)
        .map(|k| local.composition_index(k).map_or(usize::MAX, |i| map[i]))
        .collect();
    out.iter().all(|&i| i != usize::MAX).then_some((out, x))
}
