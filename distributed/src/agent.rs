//! One agent's real-time controller in a distributed run: its local problem, its own
//! continuation solver, and its published prediction.

use denmpc::local::{CouplingOptions, LocalProblem, Prediction};
use denmpc::solver::{AdoptInfo, InitError};
use denmpc::{ComponentInfo, Ocp, Settings, Solver, UpdateError, UpdateInfo};

use crate::membership::{CouplingRule, Freshness, Member, RuleError, Staleness};

/// What the agent tracks of one neighbour besides its prediction.
#[derive(Clone, Debug)]
struct Tracked {
    name: String,
    agent_type: &'static str,
    info: &'static ComponentInfo,
    /// `Prediction::received` when last looked at, and the stamp of that prediction.
    seen: u64,
    stamp: f64,
    freshness: Freshness,
}

/// Report of [`Agent::join`] and [`Agent::leave`].
#[derive(Clone, Debug)]
pub struct MembershipChange {
    /// Keys of the couplings added or removed.
    pub couplings: Vec<String>,
    /// The solver's warm start.
    pub adopt: AdoptInfo,
}

/// Freshness counts of [`Agent::refresh`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FreshnessCount {
    /// Neighbours flagged stale.
    pub stale: usize,
    /// Neighbours held stationary.
    pub held: usize,
}

/// An agent's controller (spec: one control interval = read the neighbours' latest
/// predictions, one CMSC/GMRES update of the local problem, publish the new prediction).
/// The neighbours' predictions are written into the local problem by whoever receives them
/// ([`Agent::local_mut`], [`LocalProblem::prediction_mut`]) between steps.
pub struct Agent {
    local: LocalProblem,
    solver: Solver,
    agent_type: &'static str,
    info: &'static ComponentInfo,
    rules: Vec<CouplingRule>,
    /// Per rule the coupling's type name (its key's first part), looked up once.
    rule_types: Vec<&'static str>,
    /// Neighbours no coupling binds are parked ([`LocalProblem::park_neighbour`]).
    park_uncoupled: bool,
    staleness: Staleness,
    tracked: Vec<Tracked>,
    nb_x: Vec<f64>,
    publication: Prediction,
    /// A stage vector holding the applied control, for the model prediction of `x_0`.
    w: Vec<f64>,
    dx: Vec<f64>,
    x_next: Vec<f64>,
}

impl Agent {
    /// The controller of `local` with solver `settings`, its neighbours and couplings as
    /// given (membership changes by [`Agent::join`] and [`Agent::leave`] follow `rules`).
    pub fn new(local: LocalProblem, settings: Settings) -> Result<Self, String> {
        let d = local.dims();
        let solver = Solver::new(d, settings).map_err(|e| e.to_string())?;
        let info = local
            .composition()
            .info(local.own())
            .map_err(|e| e.to_string())?;
        let tracked = local
            .neighbours()
            .filter_map(|n| {
                let info = local.neighbour_type(n)?;
                Some(Tracked {
                    name: n.to_owned(),
                    agent_type: info.name,
                    info,
                    seen: 0,
                    stamp: f64::NEG_INFINITY,
                    freshness: Freshness::Fresh,
                })
            })
            .collect();
        Ok(Self {
            agent_type: info.name,
            info,
            rules: Vec::new(),
            rule_types: Vec::new(),
            park_uncoupled: true,
            staleness: Staleness::default(),
            tracked,
            nb_x: Vec::new(),
            publication: local.new_publication(settings.stages),
            w: vec![0.0; d.nw()],
            dx: vec![0.0; d.nx],
            x_next: vec![0.0; d.nx],
            local,
            solver,
        })
    }

    /// Zero-horizon initialisation at `(t0, x0)` and the first publication (stamped `t0`).
    pub fn initialize(&mut self, t0: f64, x0: &[f64]) -> Result<(), InitError> {
        self.solver.initialize(&mut self.local, t0, x0)?;
        let dtau = self.solver.horizon_length(t0) / self.solver.settings().stages as f64;
        self.local.write_prediction(
            t0,
            dtau,
            x0,
            self.solver.states(),
            self.solver.stage_vectors(),
            &mut self.publication,
        );
        Ok(())
    }

    /// One control interval at time `t` with the own measured state `x`: the update (the
    /// control to apply is then [`Agent::control`]), then the prediction of `U(t + dt)`
    /// stamped `t + dt` with `x_0 = x + dt f(x, u)` (explicit Euler of the model), where `dt`
    /// is the interval the update used. Never allocates.
    pub fn step(&mut self, t: f64, x: &[f64]) -> Result<UpdateInfo, UpdateError> {
        let info = self.solver.update(&mut self.local, t, x)?;
        let dt = info.dt;
        let nu = self.local.dims().nu;
        self.w[..nu].copy_from_slice(self.solver.control());
        self.local.dynamics(t, x, &self.w, &mut self.dx);
        for ((n, xv), v) in self.x_next.iter_mut().zip(x).zip(&self.dx) {
            *n = xv + dt * v;
        }
        let n = self.solver.settings().stages as f64;
        let dtau = self.solver.horizon_length(t + dt) / n;
        self.local.write_prediction(
            t + dt,
            dtau,
            &self.x_next,
            self.solver.states(),
            self.solver.stage_vectors(),
            &mut self.publication,
        );
        Ok(info)
    }

    /// The coupling rules applied by [`Agent::join`] and [`Agent::apply_radius`]. Refused
    /// (the rules unchanged) if a radius rule that applies to this agent's type cannot
    /// measure its position ([`CouplingRule::check`]); a joining neighbour's type is checked
    /// at its join.
    pub fn set_rules(&mut self, rules: Vec<CouplingRule>) -> Result<(), RuleError> {
        for rule in &rules {
            rule.check(self.info)?;
        }
        self.rule_types = rules.iter().map(|r| (r.coupling)().info().name).collect();
        self.rules = rules;
        Ok(())
    }

    /// Whether a neighbour left without couplings by the rules (joined beyond every radius,
    /// or whose last coupling [`Agent::apply_radius`] removed) is parked: its placeholder
    /// out of the local problem, its prediction kept (default true). With false every
    /// neighbour stays in the problem (the comparison in the benchmark).
    pub fn set_park_uncoupled(&mut self, park: bool) {
        self.park_uncoupled = park;
    }

    /// Parks neighbour `name` if that is on and no coupling binds it (an event).
    fn park_if_uncoupled(&mut self, name: &str) -> Result<(), String> {
        if self.park_uncoupled && !self.local.is_coupled_with(name) && !self.local.is_parked(name) {
            self.local.park_neighbour(name).map_err(|e| e.to_string())?;
        }
        Ok(())
    }

    /// The staleness thresholds of [`Agent::refresh`].
    pub fn set_staleness(&mut self, s: Staleness) {
        self.staleness = s;
    }

    /// Adds neighbour `name` of agent type `info` whose predictions have `stages` stages,
    /// starting stationary at `x_neighbour`, with the couplings the rules give (within their
    /// radius of the own state `x`), and carries the solution over (warm start at `(t, x)`).
    /// Allocates (an event).
    pub fn join(
        &mut self,
        t: f64,
        x: &[f64],
        name: &str,
        info: &'static ComponentInfo,
        stages: usize,
        x_neighbour: &[f64],
    ) -> Result<MembershipChange, String> {
        let nu = info.sides.first().map_or(0, |s| s.controls.len());
        let me_name = self.local.name().to_owned();
        let me = Member {
            name: &me_name,
            agent_type: self.agent_type,
        };
        let other = Member {
            name,
            agent_type: info.name,
        };
        // A radius rule that binds this pair but cannot measure the neighbour's position
        // refuses the join (before anything changes) rather than coupling at any distance.
        for rule in self.rules.iter().filter(|r| r.sides(me, other).is_some()) {
            rule.check(info).map_err(|e| format!("{name}: {e}"))?;
        }
        self.solver
            .prepare_events(&mut self.local, t, x)
            .map_err(|e| e.to_string())?;
        let before = self.local.snapshot();
        self.local
            .add_neighbour(name, info, stages, x_neighbour, &vec![0.0; nu])
            .map_err(|e| e.to_string())?;
        let mut added = Vec::new();
        for rule in &self.rules {
            let Some((i, j)) = rule.sides(me, other) else {
                continue;
            };
            // Checked above: every radius rule measures both positions.
            let near = rule
                .distance(self.info, x, info, x_neighbour)
                .unwrap_or(f64::INFINITY);
            if !rule.wanted(near, false) {
                continue;
            }
            let (i, j) = (i.name.to_owned(), j.name.to_owned());
            let r = self.local.add_coupling(
                (rule.coupling)(),
                &i,
                &j,
                CouplingOptions {
                    key: None,
                    params: Some(rule.params.clone()),
                    acting_on_i_only: rule.acting_on_i_only,
                },
            );
            match r {
                Ok(Some(_)) => added.push(self.local.couplings().last().unwrap_or("").to_owned()),
                Ok(None) => {}
                Err(e) => {
                    let _ = self.local.remove_neighbour(name);
                    return Err(e.to_string());
                }
            }
        }
        self.park_if_uncoupled(name)?;
        let map = before.map_to(&self.local.snapshot());
        let adopt = self
            .solver
            .adopt_layout(&mut self.local, &map, t, x)
            .map_err(|e| e.to_string())?;
        self.tracked.push(Tracked {
            name: name.to_owned(),
            agent_type: info.name,
            info,
            seen: 0,
            stamp: t,
            freshness: Freshness::Fresh,
        });
        self.refit_publication();
        Ok(MembershipChange {
            couplings: added,
            adopt,
        })
    }

    /// Removes neighbour `name` with its couplings and carries the solution over.
    pub fn leave(&mut self, t: f64, x: &[f64], name: &str) -> Result<MembershipChange, String> {
        self.solver
            .prepare_events(&mut self.local, t, x)
            .map_err(|e| e.to_string())?;
        let before = self.local.snapshot();
        let couplings: Vec<String> = self.local.couplings().map(str::to_owned).collect();
        self.local
            .remove_neighbour(name)
            .map_err(|e| e.to_string())?;
        let removed = couplings
            .into_iter()
            .filter(|k| !self.local.couplings().any(|c| c == k))
            .collect();
        let map = before.map_to(&self.local.snapshot());
        let adopt = self
            .solver
            .adopt_layout(&mut self.local, &map, t, x)
            .map_err(|e| e.to_string())?;
        self.tracked.retain(|n| n.name != name);
        self.refit_publication();
        Ok(MembershipChange {
            couplings: removed,
            adopt,
        })
    }

    fn refit_publication(&mut self) {
        if !self.local.publication_fits(&self.publication) {
            let stages = self.solver.settings().stages;
            self.publication = self.local.new_publication(stages);
        }
    }

    /// Looks at every neighbour's prediction at time `t`: a newly received one makes it
    /// fresh; one older than the staleness thresholds is flagged, or held stationary at its
    /// position at `t` (once, when it crosses `hold`). Never allocates.
    pub fn refresh(&mut self, t: f64) -> FreshnessCount {
        let mut count = FreshnessCount::default();
        for (k, n) in self.tracked.iter_mut().enumerate() {
            let Some(p) = self.local.prediction_at_mut(k) else {
                continue;
            };
            if p.received() != n.seen {
                n.seen = p.received();
                n.stamp = p.stamp();
            }
            let f = self.staleness.classify(t - n.stamp);
            if f == Freshness::Held && n.freshness != Freshness::Held {
                p.hold_at(t);
            }
            n.freshness = f;
            match f {
                Freshness::Fresh => {}
                Freshness::Stale => count.stale += 1,
                Freshness::Held => count.held += 1,
            }
        }
        count
    }

    /// Freshness of neighbour `name` at the last [`Agent::refresh`].
    pub fn freshness(&self, name: &str) -> Option<Freshness> {
        self.tracked
            .iter()
            .find(|n| n.name == name)
            .map(|n| n.freshness)
    }

    /// Adds and removes couplings of radius rules whose neighbour crossed the radius
    /// (measured between the own state `x` and the neighbour's prediction at `t`), parks a
    /// neighbour whose last coupling went and puts it back with its first new one
    /// ([`Agent::set_park_uncoupled`]); an event when something changes (then it
    /// allocates), otherwise free (no allocation). Returns the number of couplings changed.
    pub fn apply_radius(&mut self, t: f64, x: &[f64]) -> Result<usize, String> {
        if self.rules.iter().all(|r| r.radius.is_none()) {
            return Ok(0);
        }
        // (rule, tracked neighbour, add); allocates only on the first change.
        let mut changes: Vec<(usize, usize, bool)> = Vec::new();
        let me_name = self.local.name();
        for (k, n) in self.tracked.iter().enumerate() {
            let Some(p) = self.local.prediction(&n.name) else {
                continue;
            };
            self.nb_x.resize(p.nx(), 0.0);
            p.sample_states(t, &mut self.nb_x);
            let me = Member {
                name: me_name,
                agent_type: self.agent_type,
            };
            let other = Member {
                name: &n.name,
                agent_type: n.agent_type,
            };
            for (r, rule) in self.rules.iter().enumerate() {
                if rule.radius.is_none() {
                    continue;
                }
                // Both types were checked (set_rules, join): the distance exists.
                let Some(d) = rule.distance(self.info, x, n.info, &self.nb_x) else {
                    continue;
                };
                let Some((i, j)) = rule.sides(me, other) else {
                    continue;
                };
                // Side j's problem leaves such a coupling out (`add_coupling` gives None):
                // it never exists there, and wanting it is no change.
                if rule.acting_on_i_only && j.name == me_name {
                    continue;
                }
                let ty = self.rule_types[r];
                let exists = self
                    .local
                    .couplings()
                    .any(|c| denmpc::local::is_coupling_key(c, ty, i.name, j.name));
                if rule.wanted(d, exists) != exists {
                    changes.push((r, k, !exists));
                }
            }
        }
        if changes.is_empty() {
            return Ok(0);
        }
        self.solver
            .prepare_events(&mut self.local, t, x)
            .map_err(|e| e.to_string())?;
        let before = self.local.snapshot();
        let me_name = self.local.name().to_owned();
        for &(r, k, add) in &changes {
            let rule = &self.rules[r];
            let n = &self.tracked[k];
            let me = Member {
                name: &me_name,
                agent_type: self.agent_type,
            };
            let other = Member {
                name: &n.name,
                agent_type: n.agent_type,
            };
            let Some((i, j)) = rule.sides(me, other) else {
                continue;
            };
            if add {
                self.local
                    .add_coupling(
                        (rule.coupling)(),
                        i.name,
                        j.name,
                        CouplingOptions {
                            key: None,
                            params: Some(rule.params.clone()),
                            acting_on_i_only: rule.acting_on_i_only,
                        },
                    )
                    .map_err(|e| e.to_string())?;
            } else {
                let key = denmpc::local::coupling_key(self.rule_types[r], i.name, j.name);
                self.local
                    .remove_coupling(&key)
                    .map_err(|e| e.to_string())?;
            }
        }
        for &(_, k, add) in &changes {
            if !add {
                let name = self.tracked[k].name.clone();
                self.park_if_uncoupled(&name)?;
            }
        }
        let map = before.map_to(&self.local.snapshot());
        self.solver
            .adopt_layout(&mut self.local, &map, t, x)
            .map_err(|e| e.to_string())?;
        self.refit_publication();
        Ok(changes.len())
    }

    /// The control to apply until the next step.
    pub fn control(&self) -> &[f64] {
        self.solver.control()
    }

    /// The latest own prediction.
    pub fn publication(&self) -> &Prediction {
        &self.publication
    }

    /// The local problem.
    pub fn local(&self) -> &LocalProblem {
        &self.local
    }

    /// The local problem, to write neighbours' predictions into.
    pub fn local_mut(&mut self) -> &mut LocalProblem {
        &mut self.local
    }

    /// The solver.
    pub fn solver(&self) -> &Solver {
        &self.solver
    }
}
