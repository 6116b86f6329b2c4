//! Robot scenarios: which agents (model, parameters, standard constraints) a controller may
//! run, which couplings join every pair of active agents, and the solver settings. Built from
//! the models and terms of `denmpc-problems` with the thesis's parametrisations, and turned
//! into a [`RobotProblem`] of `denmpc-ros` ([`RobotScenario::problem`]) and its simulated
//! robots ([`RobotScenario::sim_robots`]): the scenarios are one user of the library.
//!
//! Components are named so that events can address them: an agent by its name (`uav1`), its
//! constraint by `agent/constraint` (`uav1/input_limits`), a coupling by `coupling/i/j` with
//! `i` before `j` in the configured agent order (`collision_avoidance/uav1/uav2`). Every one
//! of them is joinable: adding an agent brings its constraints and its couplings to every
//! agent present.

use core::fmt;
use std::sync::Arc;

use denmpc::Component;
use denmpc::compose::{AddOptions, Composition};
use denmpc::event::Event;
use denmpc::sim::{Integrator, Plant};
use denmpc::solver::Settings;
use denmpc_problems::models::{Hmdv, Rhmy};
use denmpc_problems::terms::{CollisionAvoidancePair, FormationDistance, InputLimitsBarrier};
use denmpc_ros::robot_sim::{SimRobot, start_state};
use denmpc_ros::{EstimatorConfig, Joinable, Robot, RobotProblem, TwistMap, VelocityEstimator};

/// A component of a scenario: name, constructor, parameter vector.
#[derive(Clone)]
pub struct Template {
    /// Name (the last part of the component's path).
    pub name: String,
    /// Makes the component.
    pub make: fn() -> Box<dyn Component>,
    /// Its whole parameter vector.
    pub params: Vec<f64>,
}

impl fmt::Debug for Template {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Template")
            .field("name", &self.name)
            .field("component", &(self.make)().info().name)
            .finish_non_exhaustive()
    }
}

/// An agent the controller knows.
#[derive(Clone, Debug)]
pub struct AgentSpec {
    /// Its model, name and parameters.
    pub model: Template,
    /// In the problem from the start (otherwise it joins by an event).
    pub active: bool,
    /// Constraints that come with the agent.
    pub constraints: Vec<Template>,
    /// Where the simulated robot starts: `x, y, z, yaw`.
    pub start: [f64; 4],
}

impl AgentSpec {
    /// The agent's name.
    pub fn name(&self) -> &str {
        &self.model.name
    }
}

/// A robot scenario.
#[derive(Clone, Debug)]
pub struct RobotScenario {
    /// Identifier (`--scenario`).
    pub id: &'static str,
    /// One line.
    pub title: &'static str,
    /// Solver settings; `dt` is the control interval.
    pub settings: Settings,
    /// Every agent that may take part, in a fixed order (at most 64).
    pub agents: Vec<AgentSpec>,
    /// Couplings added between every pair of active agents.
    pub couplings: Vec<Template>,
}

/// The scenarios: `(id, title)`.
pub const SCENARIOS: [(&str, &str); 4] = [
    (
        "pose-ardrone",
        "one AR.Drone 2.0, HMDV (3.49), pose tracking with |u| <= 1 (thesis §5.3.1)",
    ),
    (
        "pose-dji",
        "one DJI M100, HMDV (3.55), pose tracking with |u| <= 1 (thesis §5.3.2)",
    ),
    (
        "formation",
        "RHMY (3.29) agents uav1, uav2 with pairwise collision avoidance; uav3 joins by event (thesis §7.5.3)",
    ),
    (
        "formation-hmdv",
        "two AR.Drone 2.0 HMDV agents keeping 1 m (7.18) while uav1 tracks its target (thesis §7.5.1)",
    ),
];

/// A scenario setup error.
#[derive(Clone, Debug, PartialEq)]
pub struct ScenarioError(pub String);

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ScenarioError {}

fn err(e: impl fmt::Display) -> ScenarioError {
    ScenarioError(e.to_string())
}

/// A template with the parameter vector `base` (default: the component's defaults) and
/// named `overrides`.
fn template_from(
    name: &str,
    make: fn() -> Box<dyn Component>,
    base: Option<&[f64]>,
    overrides: &[(&str, &[f64])],
) -> Result<Template, ScenarioError> {
    let info = make().info();
    let params = base.unwrap_or(info.default_params);
    if params.len() != info.default_params.len() {
        return Err(err(format!(
            "{}: {} parameters given",
            info.name,
            params.len()
        )));
    }
    let mut params = params.to_vec();
    for (n, v) in overrides {
        let p = info.param(n).filter(|p| p.len == v.len()).ok_or_else(|| {
            err(format!(
                "{} has no parameter `{n}` of length {}",
                info.name,
                v.len()
            ))
        })?;
        params[p.offset..p.offset + p.len].copy_from_slice(v);
    }
    Ok(Template {
        name: name.to_owned(),
        make,
        params,
    })
}

fn template(
    name: &str,
    make: fn() -> Box<dyn Component>,
    overrides: &[(&str, &[f64])],
) -> Result<Template, ScenarioError> {
    template_from(name, make, None, overrides)
}

fn hmdv() -> Box<dyn Component> {
    Box::new(Hmdv)
}
fn rhmy() -> Box<dyn Component> {
    Box::new(Rhmy)
}
fn input_limits() -> Box<dyn Component> {
    Box::new(InputLimitsBarrier)
}
fn collision_avoidance() -> Box<dyn Component> {
    Box::new(CollisionAvoidancePair)
}
fn formation_distance() -> Box<dyn Component> {
    Box::new(FormationDistance)
}

/// The pose-tracking settings (5.20)-(5.21).
fn pose_settings() -> Settings {
    Settings {
        zeta: 1.0,
        alpha: 1.0,
        dt: 0.01,
        horizon: 1.0,
        stages: 10,
        fd_step: 1e-3,
        rtol: 1e-8,
        kmax: 10,
        ..Settings::default()
    }
}

/// Q (5.24): position and direction vector.
const Q_POSE: [f64; 9] = [1.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0];

fn pose(
    model: &[f64],
    weight_u: [f64; 4],
    names: &[String],
) -> Result<Vec<AgentSpec>, ScenarioError> {
    names
        .iter()
        .enumerate()
        .map(|(k, n)| {
            Ok(AgentSpec {
                model: template_from(
                    n,
                    hmdv,
                    Some(model),
                    &[("weight_x", &Q_POSE), ("weight_u", &weight_u)],
                )?,
                active: true,
                constraints: vec![template("input_limits", input_limits, &[])?],
                start: [1.5 * k as f64, 0.0, 1.5, 0.0],
            })
        })
        .collect()
}

/// The scenario `id` with the agents `names` (default: the scenario's own); `active` names
/// the agents in the problem from the start (default: the scenario's choice).
pub fn build(
    id: &str,
    names: Option<&[String]>,
    active: Option<&[String]>,
) -> Result<RobotScenario, ScenarioError> {
    let own = |d: &[&str]| -> Vec<String> {
        names.map_or_else(
            || d.iter().map(|s| (*s).to_owned()).collect(),
            <[_]>::to_vec,
        )
    };
    let title = SCENARIOS
        .iter()
        .find(|(i, _)| *i == id)
        .map(|(_, t)| *t)
        .ok_or_else(|| {
            let ids: Vec<&str> = SCENARIOS.iter().map(|(i, _)| *i).collect();
            ScenarioError(format!(
                "unknown scenario `{id}` (one of: {})",
                ids.join(", ")
            ))
        })?;
    let mut s = match id {
        "pose-ardrone" => RobotScenario {
            id: "pose-ardrone",
            title,
            settings: pose_settings(),
            agents: pose(&Hmdv::DEFAULT_PARAMS, [1.0; 4], &own(&["uav"]))?,
            couplings: Vec::new(),
        },
        "pose-dji" => RobotScenario {
            id: "pose-dji",
            title,
            settings: pose_settings(),
            agents: pose(
                &Hmdv::PARAMS_DJI_M100,
                [10.0, 10.0, 10.0, 1.0],
                &own(&["uav"]),
            )?,
            couplings: Vec::new(),
        },
        "formation" => formation(title, &own(&["uav1", "uav2", "uav3"]))?,
        "formation-hmdv" => formation_hmdv(title, &own(&["uav1", "uav2"]))?,
        _ => unreachable!("listed in SCENARIOS"),
    };
    if let Some(active) = active {
        for a in active {
            if !s.agents.iter().any(|g| g.name() == a) {
                return Err(ScenarioError(format!("--active names unknown agent `{a}`")));
            }
        }
        for g in &mut s.agents {
            g.active = active.iter().any(|a| a == g.name());
        }
    }
    s.problem(EstimatorConfig::default())?;
    Ok(s)
}

/// §7.5.3: the RHMY parameters (3.29) with Q (7.48), R (7.49), the CA coupling (7.45) with
/// (7.50), input limits by the relaxed barrier, the settings (7.51)-(7.52). The first two
/// agents start active, the others join by event.
fn formation(title: &'static str, names: &[String]) -> Result<RobotScenario, ScenarioError> {
    const START: [[f64; 4]; 3] = [
        [0.0, -0.6, 2.0, 0.0],
        [0.0, 0.6, 2.0, 0.0],
        [2.4, 1.0, 2.0, 0.0],
    ];
    let agents = names
        .iter()
        .enumerate()
        .map(|(k, n)| {
            Ok(AgentSpec {
                model: template(
                    n,
                    rhmy,
                    &[
                        ("weight_x", &[2.0, 2.0, 8.0, 3.0, 10.5, 10.5]),
                        ("weight_u", &[5.5, 5.5, 3.0, 3.1]),
                        ("x_des", &[0.0, 0.0, 2.0, 0.0, 0.0, 0.0]),
                    ],
                )?,
                active: k < 2,
                constraints: vec![template("input_limits", input_limits, &[])?],
                start: START
                    .get(k)
                    .copied()
                    .unwrap_or_else(|| [2.4 + 1.5 * (k - 2) as f64, -1.0, 2.0, 0.0]),
            })
        })
        .collect::<Result<Vec<_>, ScenarioError>>()?;
    Ok(RobotScenario {
        id: "formation",
        title,
        settings: denmpc_problems::scenarios::runtime_formation_settings(),
        agents,
        couplings: vec![template(
            "collision_avoidance",
            collision_avoidance,
            &[("d_min", &[1.5]), ("kappa_h", &[4.0]), ("kappa_a", &[2.0])],
        )?],
    })
}

/// §7.5.1 with HMDV agents: uav1 tracks its pose (Q (5.24)), the others only height and
/// attitude; the formation coupling (7.18) keeps 1 m; input limits by the relaxed barrier.
fn formation_hmdv(title: &'static str, names: &[String]) -> Result<RobotScenario, ScenarioError> {
    let mut agents = pose(&Hmdv::DEFAULT_PARAMS, [1.0; 4], names)?;
    for a in agents.iter_mut().skip(1) {
        a.model.params = template(
            a.name(),
            hmdv,
            &[("weight_x", &[0.0, 0.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0])],
        )?
        .params;
    }
    for (k, a) in agents.iter_mut().enumerate() {
        a.start = [0.0, k as f64, 1.5, 0.0];
    }
    Ok(RobotScenario {
        id: "formation-hmdv",
        title,
        settings: Settings {
            dt: 0.02,
            kmax: 20,
            ..pose_settings()
        },
        agents,
        couplings: vec![template(
            "formation_distance",
            formation_distance,
            &[("q_d", &[10.0]), ("d_des", &[1.0])],
        )?],
    })
}

/// A resolved component path.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Path {
    /// Agent `k`.
    Agent(usize),
    /// Constraint `c` of agent `k`.
    Constraint(usize, usize),
    /// Coupling template `c` between agents `i < j`.
    Coupling(usize, usize, usize),
}

impl Path {
    /// The component's name in the composition.
    fn name(self, s: &RobotScenario) -> String {
        match self {
            Self::Agent(k) => s.agents[k].name().to_owned(),
            Self::Constraint(k, c) => {
                format!("{}/{}", s.agents[k].name(), s.agents[k].constraints[c].name)
            }
            Self::Coupling(c, i, j) => format!(
                "{}/{}/{}",
                s.couplings[c].name,
                s.agents[i].name(),
                s.agents[j].name()
            ),
        }
    }

    /// The event that adds the component alone.
    fn add_event(self, s: &RobotScenario) -> Event {
        let name = self.name(s);
        match self {
            Self::Agent(k) => {
                let m = &s.agents[k].model;
                Event::AddAgent {
                    component: (m.make)(),
                    options: AddOptions::named(name).with_params(m.params.clone()),
                }
            }
            Self::Constraint(k, c) => {
                let t = &s.agents[k].constraints[c];
                Event::AddConstraint {
                    component: (t.make)(),
                    agent: s.agents[k].name().into(),
                    options: AddOptions::named(name).with_params(t.params.clone()),
                }
            }
            Self::Coupling(c, i, j) => {
                let t = &s.couplings[c];
                Event::AddCoupling {
                    component: (t.make)(),
                    i: s.agents[i].name().into(),
                    j: s.agents[j].name().into(),
                    options: AddOptions::named(name).with_params(t.params.clone()),
                }
            }
        }
    }

    /// The events of joining: an agent with its constraints and its couplings to every agent
    /// present in `c`; a constraint or coupling alone.
    fn join_events(self, s: &RobotScenario, c: &Composition) -> Vec<Event> {
        let mut out = vec![self.add_event(s)];
        if let Self::Agent(k) = self {
            out.extend(
                (0..s.agents[k].constraints.len()).map(|i| Self::Constraint(k, i).add_event(s)),
            );
            for t in 0..s.couplings.len() {
                for (j, other) in s.agents.iter().enumerate() {
                    if j != k && c.handle(other.name()).is_ok() {
                        out.push(Self::Coupling(t, k.min(j), k.max(j)).add_event(s));
                    }
                }
            }
        }
        out
    }

    /// Every path: agents, their constraints, every coupling of every pair.
    fn all(s: &RobotScenario) -> Vec<Self> {
        let n = s.agents.len();
        let mut out: Vec<Self> = (0..n).map(Self::Agent).collect();
        for (k, a) in s.agents.iter().enumerate() {
            out.extend((0..a.constraints.len()).map(|c| Self::Constraint(k, c)));
        }
        for c in 0..s.couplings.len() {
            for i in 0..n {
                out.extend((i + 1..n).map(|j| Self::Coupling(c, i, j)));
            }
        }
        out
    }
}

impl RobotScenario {
    /// The index of the agent named `name`.
    pub fn agent_index(&self, name: &str) -> Option<usize> {
        self.agents.iter().position(|a| a.name() == name)
    }

    /// The scenario as a problem of the robot interface: the active agents composed as if
    /// each had joined in turn (with its constraints and its couplings to those before it),
    /// one robot per agent (the velocity estimator of `estimator`, the hover models'
    /// velocity references, targets into `x_des`), every component joinable.
    pub fn problem(&self, estimator: EstimatorConfig) -> Result<RobotProblem, ScenarioError> {
        let estimator = VelocityEstimator::new(estimator)
            .ok_or_else(|| ScenarioError("invalid estimator settings".into()))?;
        let shared = Arc::new(self.clone());
        let mut composition = Composition::new();
        for (k, a) in self.agents.iter().enumerate() {
            if a.active {
                for e in Path::Agent(k).join_events(self, &composition) {
                    composition.apply(e).map_err(err)?;
                }
            }
        }
        let robots = self
            .agents
            .iter()
            .map(|a| Robot::new(a.name(), estimator.clone(), TwistMap::velocity_references()))
            .collect();
        let joinable = Path::all(self).into_iter().map(|p| {
            let s = Arc::clone(&shared);
            Joinable::new(&p.name(self), move |c: &Composition| p.join_events(&s, c))
        });
        let problem = RobotProblem::new(composition, self.settings, robots).with_joinable(joinable);
        problem.validate().map_err(err)?;
        Ok(problem)
    }

    /// The simulated robots: every agent's model with its parameters, RK4, at its start
    /// pose, driven by the velocity references.
    pub fn sim_robots(&self) -> Result<Vec<SimRobot>, String> {
        self.agents
            .iter()
            .map(|a| {
                let component = (a.model.make)();
                let x0 = start_state(component.info(), a.start, &[]);
                let direction = ["ox", "oy"]
                    .iter()
                    .all(|n| component.info().sides[0].states.contains(n));
                let mut plant = Plant::new(component, &x0)
                    .and_then(|p| p.with_params(&a.model.params))
                    .map_err(|e| format!("{}: {e}", a.name()))?
                    .with_integrator(Integrator::Rk4);
                if direction {
                    plant = plant
                        .normalize(&["ox", "oy"])
                        .map_err(|e| format!("{}: {e}", a.name()))?;
                }
                SimRobot::new(a.name(), plant, &TwistMap::velocity_references(), &[])
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_scenario_builds_and_validates() {
        for (id, _) in SCENARIOS {
            let s = build(id, None, None).unwrap();
            assert_eq!(s.id, id);
            assert!(s.agents.iter().any(|a| a.active));
        }
    }

    #[test]
    fn agent_names_and_active_set_can_be_chosen() {
        let names = ["a1".to_owned(), "a2".to_owned()];
        let s = build("formation", Some(&names), Some(&names[1..])).unwrap();
        assert_eq!(s.agents[0].name(), "a1");
        assert!(!s.agents[0].active && s.agents[1].active);
        assert!(build("formation", Some(&names), Some(&["zz".to_owned()])).is_err());
        assert!(build("formation", Some(&["bad/name".to_owned()]), None).is_err());
        assert!(build("nope", None, None).is_err());
    }

    #[test]
    fn paths_name_components_and_agents_join_with_their_couplings() {
        let s = build("formation", None, None).unwrap();
        let p = s.problem(EstimatorConfig::default()).unwrap();
        // uav1, uav2 with their input limits, the coupling of the pair.
        assert_eq!(p.composition.len(), 5);
        assert!(
            p.composition
                .handle("collision_avoidance/uav1/uav2")
                .is_ok()
        );
        let paths: Vec<&str> = p.joinable.iter().map(|j| j.path.as_str()).collect();
        // 3 agents, 3 constraints, 3 pairs.
        assert_eq!(paths.len(), 9);
        assert!(paths.contains(&"uav3/input_limits"));
        assert!(paths.contains(&"collision_avoidance/uav1/uav3"));
        let uav3 = &p.joinable[2];
        assert_eq!(uav3.path, "uav3");
        let names: Vec<String> = (uav3.events)(&p.composition)
            .iter()
            .map(|e| match e {
                Event::AddAgent { options, .. }
                | Event::AddConstraint { options, .. }
                | Event::AddCoupling { options, .. } => options.name.clone().unwrap(),
                e => panic!("{e:?}"),
            })
            .collect();
        assert_eq!(
            names,
            [
                "uav3",
                "uav3/input_limits",
                "collision_avoidance/uav1/uav3",
                "collision_avoidance/uav2/uav3"
            ]
        );
        assert_eq!(s.sim_robots().unwrap().len(), 3);
    }

    #[test]
    fn pose_scenarios_carry_the_model_parameters() {
        let s = build("pose-dji", None, None).unwrap();
        assert_eq!(s.agents[0].model.params[..8], Hmdv::PARAMS_DJI_M100[..8]);
        assert_ne!(Hmdv::PARAMS_DJI_M100[..8], Hmdv::DEFAULT_PARAMS[..8]);
    }

    #[test]
    fn simulated_robots_start_at_their_pose_and_fly_their_commands() {
        let s = build("formation", None, None).unwrap();
        let mut r = s.sim_robots().unwrap().remove(2);
        assert_eq!(r.pose(), ([2.4, 1.0, 2.0], 0.0));
        for k in 0..100 {
            r.step(k as f64 * 0.01, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0], 0.01)
                .unwrap();
        }
        let (p, _) = r.pose();
        assert!(p[0] > 2.4 + 0.3, "{p:?}");
        assert!(r.twist()[0] > 0.5);
        let s = build("pose-ardrone", None, None).unwrap();
        let mut r = s.sim_robots().unwrap().remove(0);
        for k in 0..100 {
            r.step(k as f64 * 0.01, [0.0, 0.0, 0.0, 0.0, 0.0, 1.0], 0.01)
                .unwrap();
        }
        assert!(r.pose().1 > 0.5);
        assert!(r.step(1.0, [f64::NAN; 6], 0.01).is_err());
    }
}
