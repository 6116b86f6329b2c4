//! What a controller runs: your composition and solver settings ([`RobotProblem`]), the robots
//! that have topics ([`Robot`]: a measurement mapping, the command's twist fields, the target
//! parameter), and the components events may add while it runs ([`Joinable`]).
//!
//! A robot is an agent of the composition by name. It may be absent at the start and join
//! later (its topics exist from the start); the controller binds it whenever the layout
//! changes: every state of its agent to the mapping's value of the same name, the mapped
//! controls to twist fields, its target parameter to the mapping's target values.

use core::fmt;
use std::sync::Arc;

use denmpc::compose::Composition;
use denmpc::event::Event;
use denmpc::solver::Settings;

use crate::measure::{MAX_VALUES, Measure};

/// The fields of `geometry_msgs/Twist`, in the order of [`TwistMap`]'s entries.
pub const TWIST_FIELDS: [&str; 6] = [
    "linear.x",
    "linear.y",
    "linear.z",
    "angular.x",
    "angular.y",
    "angular.z",
];

/// Which control of the agent goes into which field of its `geometry_msgs/Twist` command
/// (fields without a control are zero). The simulated robots read it the other way round.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct TwistMap {
    /// Per entry of [`TWIST_FIELDS`], the control's name.
    pub fields: [Option<String>; 6],
}

impl TwistMap {
    /// Nothing mapped.
    pub fn new() -> Self {
        Self::default()
    }

    fn set(mut self, k: usize, control: &str) -> Self {
        self.fields[k] = Some(control.to_owned());
        self
    }

    /// `linear.x` = `control`.
    pub fn linear_x(self, control: &str) -> Self {
        self.set(0, control)
    }
    /// `linear.y` = `control`.
    pub fn linear_y(self, control: &str) -> Self {
        self.set(1, control)
    }
    /// `linear.z` = `control`.
    pub fn linear_z(self, control: &str) -> Self {
        self.set(2, control)
    }
    /// `angular.x` = `control`.
    pub fn angular_x(self, control: &str) -> Self {
        self.set(3, control)
    }
    /// `angular.y` = `control`.
    pub fn angular_y(self, control: &str) -> Self {
        self.set(4, control)
    }
    /// `angular.z` = `control`.
    pub fn angular_z(self, control: &str) -> Self {
        self.set(5, control)
    }

    /// The velocity references of the hover models (AR.Drone 2.0, DJI M100 drivers):
    /// `linear.x, y, z` = `ux, uy, uz`, `angular.z` = `uw`.
    pub fn velocity_references() -> Self {
        Self::new()
            .linear_x("ux")
            .linear_y("uy")
            .linear_z("uz")
            .angular_z("uw")
    }
}

/// Where a robot's target pose goes: a parameter of its agent, each entry the mapping's
/// target value of a given name (see [`crate::measure::Measure::target`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Target {
    /// The parameter.
    pub param: String,
    /// The value names of its entries; `None`: the agent's state names (a parameter like
    /// `x_des` of the state's length).
    pub entries: Option<Vec<String>>,
}

impl Target {
    /// A parameter with one entry per state, in state order (`x_des` of the models in this
    /// project).
    pub fn states(param: &str) -> Self {
        Self {
            param: param.to_owned(),
            entries: None,
        }
    }

    /// A parameter whose entries are the values `names`, e.g. `goal` = `["x", "y"]`.
    pub fn entries(param: &str, names: &[&str]) -> Self {
        Self {
            param: param.to_owned(),
            entries: Some(names.iter().map(|n| (*n).to_owned()).collect()),
        }
    }
}

/// One robot: an agent of the composition (by name) with its topics.
pub struct Robot {
    /// The agent's name in the composition, and `{agent}` in the topic patterns.
    pub name: String,
    /// Its measurement mapping.
    pub measure: Box<dyn Measure>,
    /// Its command.
    pub command: TwistMap,
    /// Its target parameter (`None`: target topics are ignored).
    pub target: Option<Target>,
}

impl fmt::Debug for Robot {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Robot")
            .field("name", &self.name)
            .field("measures", &self.measure.names())
            .field("command", &self.command)
            .field("target", &self.target)
            .finish()
    }
}

impl Robot {
    /// The agent named `name`, measured by `measure`, commanded through `command`; targets
    /// go to its `x_des` ([`Target::states`]).
    pub fn new(name: &str, measure: impl Measure + 'static, command: TwistMap) -> Self {
        Self {
            name: name.to_owned(),
            measure: Box::new(measure),
            command,
            target: Some(Target::states("x_des")),
        }
    }

    /// Another target parameter, or none.
    pub fn with_target(mut self, target: Option<Target>) -> Self {
        self.target = target;
        self
    }
}

/// Makes a [`Joinable`]'s events from the composition as it is.
pub type MakeEvents = dyn Fn(&Composition) -> Vec<Event> + Send + Sync;

/// Events for one component that may be added while the controller runs: `add <path>` on the
/// event topic and `true` on `<namespace>/active/<path>` apply them; `false` there (and
/// `remove <path>`) removes the component named `path`.
///
/// The events are made in the control loop's event phase from the composition as it is then
/// (so that an agent can bring couplings to the agents present); they are applied in order,
/// and if the first is refused the others are skipped.
#[derive(Clone)]
pub struct Joinable {
    /// The name of the component it adds (the first event's).
    pub path: String,
    /// Makes the events.
    pub events: Arc<MakeEvents>,
}

impl fmt::Debug for Joinable {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Joinable")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

impl Joinable {
    /// Events for `path`.
    pub fn new(
        path: &str,
        events: impl Fn(&Composition) -> Vec<Event> + Send + Sync + 'static,
    ) -> Self {
        Self {
            path: path.to_owned(),
            events: Arc::new(events),
        }
    }
}

/// Everything a controller runs.
#[derive(Debug)]
pub struct RobotProblem {
    /// The composed problem at the start. Every agent in it is a robot's (robots may be
    /// absent until they join).
    pub composition: Composition,
    /// Solver settings; [`Settings::dt`] is the control interval.
    pub settings: Settings,
    /// The robots, in a fixed order (at most 64).
    pub robots: Vec<Robot>,
    /// What events may add.
    pub joinable: Vec<Joinable>,
}

/// A problem the ROS interface cannot run, with the reason.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ProblemError(pub String);

impl fmt::Display for ProblemError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ProblemError {}

impl RobotProblem {
    /// A problem without joinable components.
    pub fn new(composition: Composition, settings: Settings, robots: Vec<Robot>) -> Self {
        Self {
            composition,
            settings,
            robots,
            joinable: Vec::new(),
        }
    }

    /// Adds joinable components.
    pub fn with_joinable(mut self, joinable: impl IntoIterator<Item = Joinable>) -> Self {
        self.joinable.extend(joinable);
        self
    }

    /// The names others need while the controller runs (topics, status, event parsing).
    pub fn roster(&self) -> Arc<Roster> {
        Arc::new(Roster {
            robots: self.robots.iter().map(|r| r.name.clone()).collect(),
            joinable: self.joinable.iter().map(|j| j.path.clone()).collect(),
        })
    }

    /// Checks what does not depend on the layout: 1 to 64 robots with distinct names that
    /// are valid ROS name tokens, mappings of at most [`MAX_VALUES`] values, distinct
    /// joinable paths. (Each robot's binding to its agent is checked when the controller
    /// starts and whenever it joins.)
    pub fn validate(&self) -> Result<(), ProblemError> {
        let e = |m: String| Err(ProblemError(m));
        if self.robots.is_empty() || self.robots.len() > 64 {
            return e(format!(
                "between 1 and 64 robots, got {}",
                self.robots.len()
            ));
        }
        for (k, r) in self.robots.iter().enumerate() {
            let n = &r.name;
            let valid = n.starts_with(|c: char| c.is_ascii_alphabetic())
                && n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
            if !valid {
                return e(format!(
                    "robot name `{n}`: letters, digits and `_`, starting with a letter"
                ));
            }
            if self.robots[..k].iter().any(|b| &b.name == n) {
                return e(format!("robot `{n}` named twice"));
            }
            let names = r.measure.names();
            if names.len() > MAX_VALUES {
                return e(format!(
                    "robot `{n}`: its mapping gives {} values, at most {MAX_VALUES}",
                    names.len()
                ));
            }
        }
        for (k, j) in self.joinable.iter().enumerate() {
            if self.joinable[..k].iter().any(|o| o.path == j.path) {
                return e(format!("joinable `{}` given twice", j.path));
            }
        }
        Ok(())
    }
}

/// The robots' names and the joinable paths, shared by the I/O threads.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Roster {
    /// Robot names, in order.
    pub robots: Vec<String>,
    /// Joinable paths, in order.
    pub joinable: Vec<String>,
}

impl Roster {
    /// The index of robot `name`.
    pub fn robot(&self, name: &str) -> Option<usize> {
        self.robots.iter().position(|r| r == name)
    }

    /// The robots of a bit mask, comma-separated (`-` for none).
    pub fn names(&self, mask: u64) -> String {
        let v: Vec<&str> = self
            .robots
            .iter()
            .enumerate()
            .filter(|(k, _)| mask & (1 << k) != 0)
            .map(|(_, a)| a.as_str())
            .collect();
        if v.is_empty() {
            "-".into()
        } else {
            v.join(",")
        }
    }
}
