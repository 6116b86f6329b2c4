//! Membership: which couplings an agent keeps with the agents it sees (coupling rules), and
//! what it assumes about a neighbour that went silent.
//!
//! A [`CouplingRule`] says which coupling binds which pair of agent types (the thesis's "a
//! collision-avoidance coupling between every pair of active agents"), optionally only within
//! a radius of the positions (the states [`CouplingRule::position`] names, `x, y, z` by
//! default). Both agents of a pair apply the same rules and must agree on the coupling's
//! sides: side `i` is the agent of the rule's first type, and between agents of the same type
//! the one whose name sorts first. A join adds the couplings (with a warm start of the
//! solver, [`crate::agent::Agent::join`]), a leave removes them.
//!
//! A neighbour whose latest prediction is older than [`Staleness::stale_after`] is still used
//! but flagged stale; past [`Staleness::hold`] it is treated as standing at its last
//! predicted position ([`denmpc::local::Prediction::hold_at`]) so that it is still avoided,
//! until its liveliness token disappears and it is removed.

use std::fmt;

use denmpc::ComponentInfo;

use crate::problem::Make;

/// One coupling rule (module documentation).
#[derive(Clone, Debug)]
pub struct CouplingRule {
    /// The coupling.
    pub coupling: Make,
    /// Its whole parameter vector.
    pub params: Vec<f64>,
    /// Agent types of sides `i` and `j` (component type names, e.g. `"Rhmy"`), or `None`
    /// for every pair.
    pub types: Option<(&'static str, &'static str)>,
    /// Couple only while the distance of the positions ([`CouplingRule::position`]) is below
    /// this (added below it, removed above 1.1 times it); `None`: at any distance.
    pub radius: Option<f64>,
    /// The states whose Euclidean distance [`CouplingRule::radius`] measures, by name
    /// (default [`CouplingRule::XYZ`]; `&["x", "y"]` for a planar robot, `&["px", "py"]` for
    /// other names). Every agent type the rule applies to must have them all
    /// ([`CouplingRule::check`]); unused without a radius.
    pub position: &'static [&'static str],
    /// Every term acts on side `i` only: side `j` leaves it out of its problem.
    pub acting_on_i_only: bool,
}

/// An agent as the rules see it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Member<'a> {
    /// Name.
    pub name: &'a str,
    /// Agent type name.
    pub agent_type: &'a str,
}

/// Why a set of rules was refused ([`CouplingRule::check`]).
#[derive(Clone, Debug, PartialEq)]
pub enum RuleError {
    /// A radius rule applies to an agent type that lacks some of its position states.
    MissingPosition {
        /// The rule's coupling type.
        coupling: &'static str,
        /// The agent type.
        agent_type: &'static str,
        /// The rule's position states.
        position: &'static [&'static str],
        /// Those the agent type does not have.
        missing: Vec<&'static str>,
    },
    /// A radius that is not a positive finite number, or a radius rule without position
    /// states.
    Radius {
        /// The rule's coupling type.
        coupling: &'static str,
        /// The radius.
        radius: f64,
    },
}

impl fmt::Display for RuleError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::MissingPosition {
                coupling,
                agent_type,
                position,
                missing,
            } => write!(
                f,
                "the radius rule of {coupling} measures the distance of the states {} but agent \
                 type {agent_type} has no {}; name its position states in \
                 `CouplingRule::position`, or couple at any distance with `radius: None`",
                position.join(", "),
                missing.join(", ")
            ),
            Self::Radius { coupling, radius } => write!(
                f,
                "the radius rule of {coupling}: radius {radius} is not a positive finite \
                 distance between position states"
            ),
        }
    }
}

impl std::error::Error for RuleError {}

/// Indices of `names` among the own states of agent type `info`, in that order, or the first
/// name it lacks.
fn state_indices<'n>(
    info: &ComponentInfo,
    names: &'n [&'static str],
) -> impl Iterator<Item = Result<usize, &'static str>> + 'n {
    let states = info.sides.first().map_or(&[][..], |s| s.states);
    names
        .iter()
        .map(move |n| states.iter().position(|s| s == n).ok_or(*n))
}

impl CouplingRule {
    /// The default position states.
    pub const XYZ: &'static [&'static str] = &["x", "y", "z"];

    /// Whether the rule can bind an agent of type `agent_type` (to some other agent).
    pub fn applies_to(&self, agent_type: &str) -> bool {
        self.types
            .is_none_or(|(ti, tj)| ti == agent_type || tj == agent_type)
    }

    /// Whether a radius rule can measure the position of agent type `info` (it has every
    /// state of [`CouplingRule::position`]); a rule without radius or that never applies to
    /// that type always can. The error names the type and the states it lacks.
    pub fn check(&self, info: &ComponentInfo) -> Result<(), RuleError> {
        let Some(radius) = self.radius else {
            return Ok(());
        };
        let coupling = (self.coupling)().info().name;
        if !(radius > 0.0 && radius.is_finite()) || self.position.is_empty() {
            return Err(RuleError::Radius { coupling, radius });
        }
        if !self.applies_to(info.name) {
            return Ok(());
        }
        let missing: Vec<&'static str> = state_indices(info, self.position)
            .filter_map(Result::err)
            .collect();
        if missing.is_empty() {
            Ok(())
        } else {
            Err(RuleError::MissingPosition {
                coupling,
                agent_type: info.name,
                position: self.position,
                missing,
            })
        }
    }

    /// The distance of the positions of an agent of type `a` in state `xa` and one of type
    /// `b` in state `xb`, or `None` if a type lacks a position state (a rule that passed
    /// [`CouplingRule::check`] for both does not) or a state vector is too short. Never
    /// allocates.
    pub fn distance(
        &self,
        a: &ComponentInfo,
        xa: &[f64],
        b: &ComponentInfo,
        xb: &[f64],
    ) -> Option<f64> {
        let mut sum = 0.0;
        for (ka, kb) in state_indices(a, self.position).zip(state_indices(b, self.position)) {
            let d = xa.get(ka.ok()?)? - xb.get(kb.ok()?)?;
            sum += d * d;
        }
        Some(sum.sqrt())
    }

    /// `(i, j)` if the rule couples `a` and `b` (in that orientation), else `None`.
    pub fn sides<'a>(&self, a: Member<'a>, b: Member<'a>) -> Option<(Member<'a>, Member<'a>)> {
        let by_name = |a: Member<'a>, b: Member<'a>| if a.name <= b.name { (a, b) } else { (b, a) };
        match self.types {
            None => Some(by_name(a, b)),
            Some((ti, tj)) => {
                let ab = a.agent_type == ti && b.agent_type == tj;
                let ba = b.agent_type == ti && a.agent_type == tj;
                match (ab, ba) {
                    (true, true) => Some(by_name(a, b)),
                    (true, false) => Some((a, b)),
                    (false, true) => Some((b, a)),
                    (false, false) => None,
                }
            }
        }
    }

    /// Whether a coupling of this rule at `distance` should exist, given whether it exists
    /// now (hysteresis of 10 % on the radius).
    pub fn wanted(&self, distance: f64, exists: bool) -> bool {
        match self.radius {
            None => true,
            Some(r) if exists => distance <= 1.1 * r,
            Some(r) => distance < r,
        }
    }
}

/// When a neighbour counts as stale, and when as standing still.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Staleness {
    /// Age of the latest prediction (receiver's time minus its stamp) beyond which it is
    /// flagged stale \[s\].
    pub stale_after: f64,
    /// Age beyond which the neighbour is held stationary at its last predicted position \[s\].
    pub hold: f64,
}

impl Default for Staleness {
    fn default() -> Self {
        Self {
            stale_after: 0.1,
            hold: 0.5,
        }
    }
}

/// What the loop knows about one neighbour's freshness.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Freshness {
    /// Recent enough.
    #[default]
    Fresh,
    /// Older than `stale_after`: used, flagged.
    Stale,
    /// Older than `hold`: held stationary.
    Held,
}

impl Staleness {
    /// Freshness of a prediction of age `age`.
    pub fn classify(&self, age: f64) -> Freshness {
        if age > self.hold {
            Freshness::Held
        } else if age > self.stale_after {
            Freshness::Stale
        } else {
            Freshness::Fresh
        }
    }
}
