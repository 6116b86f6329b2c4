//! Errors of the composition and of events.

use std::fmt;

use super::Handle;
use crate::component::Kind;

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
    UnknownName(String),
    /// A component of the wrong kind was passed to `add_agent`, `add_constraint` or
    /// `add_coupling`.
    WrongKind {
        /// Component type name.
        component: &'static str,
        /// The kind the operation needs.
        expected: Kind,
        /// The component's kind.
        found: Kind,
    },
    /// An operation that needs an agent (attaching, state lookup) was given another kind.
    NotAnAgent {
        /// The handle given.
        handle: Handle,
        /// Its kind.
        kind: Kind,
    },
    /// A coupling was attached with `i == j`.
    SelfCoupling {
        /// Coupling type name.
        component: &'static str,
        /// The agent given twice.
        agent: Handle,
    },
    /// A side names a state or control the bound agent does not have.
    MissingName {
        /// Component type name.
        component: &'static str,
        /// Side name (`i`, `j`, ...).
        side: &'static str,
        /// State or control.
        var: Var,
        /// The missing name.
        name: &'static str,
        /// Type name of the agent the side was bound to.
        agent: &'static str,
    },
    /// A parameter vector (or one parameter, if named) has the wrong length.
    ParamLength {
        /// Component type name.
        component: &'static str,
        /// The parameter, or `None` for the whole vector.
        param: Option<&'static str>,
        /// Required length.
        expected: usize,
        /// Given length.
        found: usize,
    },
    /// The component has no parameter of this name.
    UnknownParam {
        /// Component type name.
        component: &'static str,
        /// The name asked for.
        name: String,
    },
    /// A parameter value is NaN or infinite.
    NonFiniteParam {
        /// Component type name.
        component: &'static str,
        /// Entry of the component's parameter vector.
        index: usize,
    },
    /// Parameters of an inequality method out of their domain (e.g. `delta <= 0`).
    InvalidMethodParam {
        /// Component type name.
        component: &'static str,
        /// Inequality block name.
        block: &'static str,
        /// What is wrong.
        reason: &'static str,
    },
    /// A control vector for an agent has the wrong length.
    ControlLength {
        /// Agent type name.
        component: &'static str,
        /// The agent's control count.
        expected: usize,
        /// Given length.
        found: usize,
    },
    /// A control value is NaN or infinite.
    NonFiniteControl {
        /// Agent type name.
        component: &'static str,
        /// Entry of the control vector.
        index: usize,
    },
    /// The user-chosen name is already taken.
    DuplicateName(String),
    /// The component's static description is inconsistent (a bug in generated or hand code).
    InvalidInfo {
        /// Component type name.
        component: &'static str,
        /// What is inconsistent.
        reason: String,
    },
}

impl fmt::Display for ComposeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::UnknownHandle(h) => write!(f, "no component with handle {h}"),
            Self::UnknownName(n) => write!(f, "no component named `{n}`"),
            Self::WrongKind {
                component,
                expected,
                found,
            } => write!(
                f,
                "`{component}` is a {found:?}, but a {expected:?} is required here"
            ),
            Self::NotAnAgent { handle, kind } => {
                write!(f, "component {handle} is a {kind:?}, not an agent")
            }
            Self::SelfCoupling { component, agent } => {
                write!(
                    f,
                    "coupling `{component}` attached to agent {agent} on both sides"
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
                "`{component}` side `{side}` needs {var} `{name}`, which agent `{agent}` does not have"
            ),
            Self::ParamLength {
                component,
                param,
                expected,
                found,
            } => match param {
                Some(p) => write!(
                    f,
                    "parameter `{p}` of `{component}` has {expected} entries, {found} given"
                ),
                None => write!(
                    f,
                    "`{component}` has {expected} parameter entries, {found} given"
                ),
            },
            Self::UnknownParam { component, name } => {
                write!(f, "`{component}` has no parameter `{name}`")
            }
            Self::NonFiniteParam { component, index } => {
                write!(f, "parameter entry {index} of `{component}` is not finite")
            }
            Self::InvalidMethodParam {
                component,
                block,
                reason,
            } => write!(f, "inequality `{block}` of `{component}`: {reason}"),
            Self::ControlLength {
                component,
                expected,
                found,
            } => write!(
                f,
                "agent `{component}` has {expected} controls, {found} given"
            ),
            Self::NonFiniteControl { component, index } => {
                write!(
                    f,
                    "control entry {index} for agent `{component}` is not finite"
                )
            }
            Self::DuplicateName(n) => write!(f, "the name `{n}` is already taken"),
            Self::InvalidInfo { component, reason } => {
                write!(
                    f,
                    "inconsistent component description of `{component}`: {reason}"
                )
            }
        }
    }
}

impl std::error::Error for ComposeError {}
