//! Membership: which couplings an agent keeps with the agents it sees (coupling rules), and
//! what it assumes about a neighbour that went silent.
//!
//! A [`CouplingRule`] says which coupling binds which pair of agent types (the thesis's "a
//! collision-avoidance coupling between every pair of active agents"), optionally only within
//! a radius. Both agents of a pair apply the same rules and must agree on the coupling's
//! sides: side `i` is the agent of the rule's first type, and between agents of the same type
//! the one whose name sorts first. A join adds the couplings (with a warm start of the
//! solver, [`crate::agent::Agent::join`]), a leave removes them.
//!
//! A neighbour whose latest prediction is older than [`Staleness::stale_after`] is still used
//! but flagged stale; past [`Staleness::hold`] it is treated as standing at its last
//! predicted position ([`denmpc::local::Prediction::hold_at`]) so that it is still avoided,
//! until its liveliness token disappears and it is removed.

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
    /// Couple only while the horizontal-and-vertical distance of the positions `x, y, z` is
    /// below this (added below it, removed above 1.1 times it).
    pub radius: Option<f64>,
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

impl CouplingRule {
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
    /// flagged stale [s].
    pub stale_after: f64,
    /// Age beyond which the neighbour is held stationary at its last predicted position [s].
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
