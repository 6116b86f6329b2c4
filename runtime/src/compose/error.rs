//! Errors of the composition and of events.

use std::fmt;

use super::Handle;
use crate::component::Kind;

/// A component as errors name it: by the name it was given at add time
/// ([`super::AddOptions::named`]), else by its type and handle. Boxed, so that errors stay
/// small on the paths that return them.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Who(Box<WhoData>);

/// What a [`Who`] holds (its fields are reached through `Deref`: `who.name`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WhoData {
    /// Type name of the component (`Rhmy`).
    pub component: &'static str,
    /// The name given at add time (`uav1`), if any.
    pub name: Option<String>,
    /// Its handle, once it is in a composition.
    pub handle: Option<Handle>,
}

impl std::ops::Deref for Who {
    type Target = WhoData;
    fn deref(&self) -> &WhoData {
        &self.0
    }
}

impl Who {
    /// A component of type `component`, with its given name and handle if it has them.
    pub fn new(component: &'static str, name: Option<String>, handle: Option<Handle>) -> Self {
        Self(Box::new(WhoData {
            component,
            name,
            handle,
        }))
    }

    /// A component of type `component` not (yet) in a composition.
    pub fn of_type(component: &'static str, name: Option<&str>) -> Self {
        Self::new(component, name.map(str::to_owned), None)
    }
}

impl fmt::Display for Who {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (&self.name, self.handle) {
            (Some(n), _) => write!(f, "`{n}` ({})", self.component),
            (None, Some(h)) => write!(f, "`{}` {h}", self.component),
            (None, None) => write!(f, "`{}`", self.component),
        }
    }
}

/// `, did you mean `x`?` or nothing.
pub(crate) struct Suggest<'a>(pub(crate) &'a Option<String>);

impl fmt::Display for Suggest<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(s) => write!(f, "; did you mean `{s}`?"),
            None => Ok(()),
        }
    }
}

/// Whether a name that could not be bound is a state or a control.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Var {
    /// A state name.
    State,
    /// A control name.
    Control,
}

impl fmt::Display for Var {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Var::State => "state",
            Var::Control => "control",
        })
    }
}

/// An operation on a [`super::Composition`] that was refused. The composition is unchanged.
#[derive(Clone, Debug, PartialEq)]
pub enum ComposeError {
    /// The handle names no live component (never issued, or its component was removed).
    UnknownHandle(Handle),
    /// No component has this user-chosen name.
    UnknownName {
        /// The name asked for.
        name: String,
        /// The closest name in use, if one is close.
        suggestion: Option<String>,
    },
    /// An agent has no state or control of this name.
    UnknownVar {
        /// The agent.
        agent: Who,
        /// State or control.
        var: Var,
        /// The name asked for.
        name: String,
        /// The closest name the agent has, if one is close.
        suggestion: Option<String>,
    },
    /// A component of the wrong kind was passed to `add_agent`, `add_constraint` or
    /// `add_coupling`.
    WrongKind {
        /// The component.
        component: Who,
        /// The kind the operation needs.
        expected: Kind,
        /// The component's kind.
        found: Kind,
    },
    /// An operation that needs an agent (attaching, state lookup) was given another kind.
    NotAnAgent {
        /// The component given.
        component: Who,
        /// Its kind.
        kind: Kind,
    },
    /// A coupling was attached with `i == j`.
    SelfCoupling {
        /// The coupling.
        component: Who,
        /// The agent given twice.
        agent: Who,
    },
    /// A side names a state or control the bound agent does not have.
    MissingName {
        /// The constraint or coupling.
        component: Who,
        /// Side name (`i`, `j`, ...).
        side: &'static str,
        /// State or control.
        var: Var,
        /// The missing name.
        name: &'static str,
        /// The agent the side was bound to.
        agent: Who,
    },
    /// A parameter vector (or one parameter, if named) has the wrong length.
    ParamLength {
        /// The component.
        component: Who,
        /// The parameter, or `None` for the whole vector.
        param: Option<&'static str>,
        /// Required length.
        expected: usize,
        /// Given length.
        found: usize,
    },
    /// The component has no parameter of this name.
    UnknownParam {
        /// The component.
        component: Who,
        /// The name asked for.
        name: String,
        /// The closest parameter name, if one is close.
        suggestion: Option<String>,
    },
    /// A parameter value is NaN or infinite.
    NonFiniteParam {
        /// The component.
        component: Who,
        /// Entry of the component's parameter vector.
        index: usize,
    },
    /// Parameters of an inequality method out of their domain (e.g. `delta <= 0`).
    InvalidMethodParam {
        /// The component.
        component: Who,
        /// Inequality block name.
        block: &'static str,
        /// What is wrong.
        reason: &'static str,
    },
    /// A control vector for an agent has the wrong length.
    ControlLength {
        /// The agent.
        component: Who,
        /// The agent's control count.
        expected: usize,
        /// Given length.
        found: usize,
    },
    /// A control value is NaN or infinite.
    NonFiniteControl {
        /// The agent.
        component: Who,
        /// Entry of the control vector.
        index: usize,
    },
    /// The user-chosen name is already taken.
    DuplicateName(String),
    /// The component's static description is inconsistent (a bug in generated or hand code).
    InvalidInfo {
        /// The component.
        component: Who,
        /// What is inconsistent.
        reason: String,
    },
}

impl fmt::Display for ComposeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::UnknownHandle(h) => write!(f, "no component with handle {h}"),
            Self::UnknownName { name, suggestion } => {
                write!(f, "no component named `{name}`{}", Suggest(suggestion))
            }
            Self::UnknownVar {
                agent,
                var,
                name,
                suggestion,
            } => write!(
                f,
                "agent {agent} has no {var} `{name}`{}",
                Suggest(suggestion)
            ),
            Self::WrongKind {
                component,
                expected,
                found,
            } => write!(
                f,
                "{component} is a {found:?}, but a {expected:?} is required here"
            ),
            Self::NotAnAgent { component, kind } => {
                write!(f, "{component} is a {kind:?}, not an agent")
            }
            Self::SelfCoupling { component, agent } => {
                write!(
                    f,
                    "coupling {component} attached to agent {agent} on both sides"
                )
            }
            Self::MissingName {
                component,
                side,
                var,
                name,
                agent,
            } => write!(
                f,
                "{component} side `{side}` needs {var} `{name}`, which agent {agent} does not have"
            ),
            Self::ParamLength {
                component,
                param,
                expected,
                found,
            } => match param {
                Some(p) => write!(
                    f,
                    "parameter `{p}` of {component} has {expected} entries, {found} given"
                ),
                None => write!(
                    f,
                    "{component} has {expected} parameter entries, {found} given"
                ),
            },
            Self::UnknownParam {
                component,
                name,
                suggestion,
            } => {
                write!(
                    f,
                    "{component} has no parameter `{name}`{}",
                    Suggest(suggestion)
                )
            }
            Self::NonFiniteParam { component, index } => {
                write!(f, "parameter entry {index} of {component} is not finite")
            }
            Self::InvalidMethodParam {
                component,
                block,
                reason,
            } => write!(f, "inequality `{block}` of {component}: {reason}"),
            Self::ControlLength {
                component,
                expected,
                found,
            } => write!(
                f,
                "agent {component} has {expected} controls, {found} given"
            ),
            Self::NonFiniteControl { component, index } => {
                write!(
                    f,
                    "control entry {index} for agent {component} is not finite"
                )
            }
            Self::DuplicateName(n) => write!(f, "the name `{n}` is already taken"),
            Self::InvalidInfo { component, reason } => {
                write!(
                    f,
                    "inconsistent component description of {component}: {reason}"
                )
            }
        }
    }
}

impl std::error::Error for ComposeError {}

/// The candidate closest to `name` by edit distance, if it is close enough to be a typo: at
/// most one edit for names of up to four characters, two up to eight, three beyond (a
/// transposition counts as one edit). Ties go to the first candidate.
pub fn closest<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let limit = match name.chars().count() {
        0..=4 => 1,
        5..=8 => 2,
        _ => 3,
    };
    let mut best: Option<(usize, &str)> = None;
    for c in candidates {
        if c == name {
            continue;
        }
        let d = edit_distance(name, c);
        if d <= limit && best.is_none_or(|(b, _)| d < b) {
            best = Some((d, c));
        }
    }
    best.map(|(_, c)| c)
}

/// Optimal string alignment distance: insertions, deletions, substitutions and transpositions
/// of adjacent characters, each one edit.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let (a, b): (Vec<char>, Vec<char>) = (a.chars().collect(), b.chars().collect());
    let w = b.len() + 1;
    let mut d = vec![0usize; (a.len() + 1) * w];
    for i in 0..=a.len() {
        d[i * w] = i;
    }
    for j in 0..=b.len() {
        d[j] = j;
    }
    for i in 1..=a.len() {
        for j in 1..=b.len() {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            let mut v = (d[(i - 1) * w + j] + 1)
                .min(d[i * w + j - 1] + 1)
                .min(d[(i - 1) * w + j - 1] + cost);
            if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                v = v.min(d[(i - 2) * w + j - 2] + 1);
            }
            d[i * w + j] = v;
        }
    }
    d[a.len() * w + b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edit_distances() {
        assert_eq!(edit_distance("x_des", "x_des"), 0);
        assert_eq!(edit_distance("x_dse", "x_des"), 1);
        assert_eq!(edit_distance("weight", "wieght"), 1);
        assert_eq!(edit_distance("uav", "uav12"), 2);
        assert_eq!(edit_distance("", "abc"), 3);
    }

    #[test]
    fn closest_names() {
        let params = ["weight_x", "weight_u", "x_des", "u_des"];
        assert_eq!(closest("x_dse", params), Some("x_des"));
        assert_eq!(closest("weight_y", params), Some("weight_x"));
        assert_eq!(closest("speed", params), None);
        assert_eq!(closest("uav3", ["uav1", "uav2"]), Some("uav1"));
        assert_eq!(closest("obstacle", ["uav1"]), None);
    }
}
