//! Robot scenarios: which agents (model, parameters, standard constraints) a controller may
//! run, which couplings join every pair of active agents, and the solver settings. Built from
//! the models and terms of `denmpc-problems` with the thesis's parametrisations.
//!
//! Components are named so that events can address them (see [`crate::command`]): an agent by
//! its name (`uav1`), its constraint by `agent/constraint` (`uav1/input_limits`), a coupling
//! by `coupling/i/j` with `i` before `j` in the configured agent order
//! (`collision_avoidance/uav1/uav2`).

use core::fmt;

use denmpc::Component;
use denmpc::solver::Settings;
use denmpc_problems::models::{Hmdv, Rhmy};
use denmpc_problems::terms::{CollisionAvoidancePair, FormationDistance, InputLimitsBarrier};

use crate::estimator::STATE_NAMES;

/// Control names the ROS interface maps onto `geometry_msgs/Twist`, in the order
/// `linear.x, linear.y, linear.z, angular.z` (the AR.Drone and DJI velocity references).
pub const CONTROL_NAMES: [&str; 4] = ["ux", "uy", "uz", "uw"];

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
    s.validate()?;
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
        settings: Settings {
            zeta: 10.0,
            alpha: 2.0,
            dt: 0.01,
            horizon: 3.0,
            stages: 10,
            fd_step: 1e-3,
            rtol: 0.1,
            kmax: 6,
            ..Settings::default()
        },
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

impl RobotScenario {
    /// The index of the agent named `name`.
    pub fn agent_index(&self, name: &str) -> Option<usize> {
        self.agents.iter().position(|a| a.name() == name)
    }

    /// Checks what the ROS interface relies on: at most 64 agents with distinct names that are
    /// valid ROS name tokens, every model state one of [`STATE_NAMES`], the controls
    /// [`CONTROL_NAMES`].
    pub fn validate(&self) -> Result<(), ScenarioError> {
        if self.agents.is_empty() || self.agents.len() > 64 {
            return Err(ScenarioError("between 1 and 64 agents".into()));
        }
        for (k, a) in self.agents.iter().enumerate() {
            let n = a.name();
            let valid = n.starts_with(|c: char| c.is_ascii_alphabetic())
                && n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
            if !valid {
                return Err(ScenarioError(format!(
                    "agent name `{n}`: letters, digits and `_`, starting with a letter"
                )));
            }
            if self.agents[..k].iter().any(|b| b.name() == n) {
                return Err(ScenarioError(format!("agent `{n}` named twice")));
            }
            let info = (a.model.make)().info();
            let side = &info.sides[0];
            if let Some(s) = side.states.iter().find(|s| !STATE_NAMES.contains(s)) {
                return Err(ScenarioError(format!(
                    "model {} of `{n}`: state `{s}` is not measured by the ROS interface",
                    info.name
                )));
            }
            if side.controls != CONTROL_NAMES {
                return Err(ScenarioError(format!(
                    "model {} of `{n}`: controls must be {CONTROL_NAMES:?}",
                    info.name
                )));
            }
        }
        Ok(())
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
    fn pose_scenarios_carry_the_model_parameters() {
        let s = build("pose-dji", None, None).unwrap();
        assert_eq!(s.agents[0].model.params[..8], Hmdv::PARAMS_DJI_M100[..8]);
        assert_ne!(Hmdv::PARAMS_DJI_M100[..8], Hmdv::DEFAULT_PARAMS[..8]);
    }
}
