//! Events from topics: component paths, the `std_msgs/Bool` event topics (DENMPC's style:
//! `true` adds, `false` removes) and the text commands of the `std_msgs/String` event topic,
//! turned into [`denmpc::Event`]s for the runtime's event queue.
//!
//! A component path names a component of the scenario ([`crate::scenario`]):
//!
//! | path | component |
//! | --- | --- |
//! | `uav3` | the agent (with it come its standard constraints and its couplings to every active agent) |
//! | `uav3/input_limits` | a constraint of the agent |
//! | `collision_avoidance/uav1/uav3` | a coupling of two agents (either order) |
//!
//! Text commands: `add <path>`, `remove <path>`, `set <path> <parameter> <value>...`
//! (e.g. `set uav1 weight_u 2 2 2 1`). A path that the scenario does not know is refused here
//! and reported; one it knows but the problem does not hold (removing an inactive agent) is
//! refused by the composition and reported by the control loop.

use denmpc::compose::AddOptions;
use denmpc::event::Event;

use crate::scenario::RobotScenario;

/// A resolved component path.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Path {
    /// Agent `k` of the scenario.
    Agent(usize),
    /// Constraint `c` of agent `k`.
    Constraint(usize, usize),
    /// Coupling template `c` between agents `i < j`.
    Coupling(usize, usize, usize),
}

impl Path {
    /// Resolves `text`; `None` if the scenario has no such component.
    pub fn parse(s: &RobotScenario, text: &str) -> Option<Self> {
        let parts: Vec<&str> = text.trim_matches('/').split('/').collect();
        match parts[..] {
            [a] => s.agent_index(a).map(Self::Agent),
            [a, c] => {
                let k = s.agent_index(a)?;
                let c = s.agents[k].constraints.iter().position(|t| t.name == c)?;
                Some(Self::Constraint(k, c))
            }
            [c, a, b] => {
                let c = s.couplings.iter().position(|t| t.name == c)?;
                let (i, j) = (s.agent_index(a)?, s.agent_index(b)?);
                (i != j).then(|| Self::Coupling(c, i.min(j), i.max(j)))
            }
            _ => None,
        }
    }

    /// The component's name in the composition.
    pub fn name(self, s: &RobotScenario) -> String {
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

    /// The event that adds the component.
    pub fn add_event(self, s: &RobotScenario) -> Event {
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

    /// The event that removes the component.
    pub fn remove_event(self, s: &RobotScenario) -> Event {
        Event::Remove {
            target: self.name(s).into(),
        }
    }

    /// Every path that has a Bool event topic: agents, their constraints, every coupling of
    /// every pair.
    pub fn all(s: &RobotScenario) -> Vec<Self> {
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

/// The event of a Bool event topic: `true` adds the component, `false` removes it.
pub fn bool_event(s: &RobotScenario, path: Path, value: bool) -> Event {
    if value {
        path.add_event(s)
    } else {
        path.remove_event(s)
    }
}

/// Parses a text command (see the [module documentation](self)); the error says why it was
/// refused.
pub fn parse_command(s: &RobotScenario, text: &str) -> Result<Event, String> {
    let mut words = text.split_whitespace();
    let verb = words.next().ok_or("empty command")?;
    let path_text = words
        .next()
        .ok_or_else(|| format!("`{verb}` needs a component path"))?;
    let path = Path::parse(s, path_text)
        .ok_or_else(|| format!("unknown component `{path_text}` in scenario {}", s.id))?;
    let rest: Vec<&str> = words.collect();
    match verb {
        "add" | "remove" if !rest.is_empty() => {
            Err(format!("`{verb} {path_text}` takes nothing more"))
        }
        "add" => Ok(path.add_event(s)),
        "remove" => Ok(path.remove_event(s)),
        "set" => {
            let (name, values) = rest
                .split_first()
                .ok_or("`set` needs a parameter name and values")?;
            let values = values
                .iter()
                .map(|v| {
                    v.parse::<f64>()
                        .map_err(|_| format!("`{v}` is not a number"))
                })
                .collect::<Result<Vec<f64>, String>>()?;
            if values.is_empty() {
                return Err(format!("`set {path_text} {name}` needs values"));
            }
            Ok(Event::SetParam {
                target: path.name(s).into(),
                name: (*name).to_owned(),
                values,
            })
        }
        _ => Err(format!("unknown command `{verb}` (add, remove, set)")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::build;
    use denmpc::ComponentRef;

    #[test]
    fn paths_resolve_and_name_components() {
        let s = build("formation", None, None).unwrap();
        assert_eq!(Path::parse(&s, "uav3"), Some(Path::Agent(2)));
        let p = Path::parse(&s, "/uav1/input_limits").unwrap();
        assert_eq!(p.name(&s), "uav1/input_limits");
        let c = Path::parse(&s, "collision_avoidance/uav3/uav1").unwrap();
        assert_eq!(c, Path::Coupling(0, 0, 2));
        assert_eq!(c.name(&s), "collision_avoidance/uav1/uav3");
        for bad in [
            "ghost",
            "uav1/nope",
            "collision_avoidance/uav1/uav1",
            "a/b/c/d",
            "",
        ] {
            assert_eq!(Path::parse(&s, bad), None, "{bad}");
        }
        // 3 agents, 3 constraints, 3 pairs.
        assert_eq!(Path::all(&s).len(), 9);
    }

    #[test]
    fn commands_become_events_or_reasons() {
        let s = build("formation", None, None).unwrap();
        match parse_command(&s, "add uav3").unwrap() {
            Event::AddAgent { options, .. } => assert_eq!(options.name.as_deref(), Some("uav3")),
            e => panic!("{e:?}"),
        }
        match parse_command(&s, "remove collision_avoidance/uav2/uav1").unwrap() {
            Event::Remove { target } => {
                assert_eq!(target, ComponentRef::from("collision_avoidance/uav1/uav2"))
            }
            e => panic!("{e:?}"),
        }
        match parse_command(&s, "set uav1 weight_u 2 2 2 1").unwrap() {
            Event::SetParam { name, values, .. } => {
                assert_eq!(
                    (name.as_str(), values),
                    ("weight_u", vec![2.0, 2.0, 2.0, 1.0])
                )
            }
            e => panic!("{e:?}"),
        }
        for (cmd, why) in [
            ("add ghost", "unknown component `ghost`"),
            ("fly uav1", "unknown command"),
            ("set uav1 weight_u", "needs values"),
            ("set uav1 weight_u x", "not a number"),
            ("add uav1 extra", "takes nothing more"),
            ("", "empty"),
        ] {
            let e = parse_command(&s, cmd).unwrap_err();
            assert!(e.contains(why), "{cmd}: {e}");
        }
        assert!(matches!(
            bool_event(&s, Path::Agent(2), false),
            Event::Remove { .. }
        ));
    }
}
