//! One agent of a distributed run: its controller ([`Agent`]) and its exchange over zenoh
//! ([`Exchange`]), stepped once per control interval.

use denmpc::ComponentInfo;
use denmpc::local::{LocalProblem, Prediction};

use crate::agent::{Agent, FreshnessCount};
use crate::transport::{Exchange, Membership, Reshaped};

/// The local problem's neighbours in join order with the prediction it holds of each and its
/// agent type: what [`Exchange::reshape`] fits the inboxes to.
fn neighbours_of(local: &LocalProblem) -> impl Iterator<Item = (&str, &Prediction, &str)> {
    local.neighbours().filter_map(|n| {
        Some((
            n,
            local.prediction(n)?,
            local.neighbour_type(n).map(|i| i.name)?,
        ))
    })
}

/// What one interval did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Interval {
    /// New neighbour predictions taken.
    pub received: usize,
    /// Membership events applied (joins, leaves, radius crossings).
    pub events: usize,
    /// Payloads rejected since the last interval.
    pub rejected: usize,
    /// Stale and held neighbours.
    pub freshness: FreshnessCount,
    /// The solver's `||F||` on entry.
    pub f_norm: f64,
    /// The update's wall time \[s\].
    pub update_s: f64,
}

/// An agent with its exchange.
pub struct Node {
    /// The controller.
    pub agent: Agent,
    /// The exchange.
    pub exchange: Exchange,
    /// Agent types a joining neighbour may have.
    types: Vec<&'static ComponentInfo>,
    /// The last membership events, for logs (bounded).
    pub log: Vec<String>,
    /// Payloads rejected so far, and the last one's sender and reason.
    pub rejected: u64,
    /// The last rejection.
    pub last_rejected: Option<(String, crate::payload::PayloadError)>,
}

impl Node {
    /// The node of `agent` on `exchange`, accepting neighbours of the agent types `types`.
    pub fn new(agent: Agent, exchange: Exchange, types: Vec<&'static ComponentInfo>) -> Self {
        Self {
            agent,
            exchange,
            types,
            log: Vec::new(),
            rejected: 0,
            last_rejected: None,
        }
    }

    fn note(&mut self, s: String) {
        if self.log.len() >= 1000 {
            self.log.remove(0);
        }
        self.log.push(s);
    }

    /// Fits the exchange's inboxes and outgoing seqlock to the local problem's neighbours and
    /// publication after a change of its layout ([`Exchange::reshape`]: what still fits is
    /// kept). [`Node::interval`] calls it after every event; call it after changing
    /// [`Node::agent`]'s neighbours or couplings directly. Allocates (an event).
    pub fn reshape(&mut self) -> Reshaped {
        let local = self.agent.local();
        self.exchange
            .reshape(neighbours_of(local), self.agent.publication())
    }

    /// [`Node::reshape`] rebuilding every inbox, as before inboxes were kept (the benchmark's
    /// comparison only).
    #[doc(hidden)]
    pub fn reshape_rebuilding_every_inbox(&mut self) -> Reshaped {
        let local = self.agent.local();
        self.exchange
            .reshape_rebuilding_every_inbox(neighbours_of(local), self.agent.publication())
    }

    /// One control interval at time `t` with the measured own state `x`: membership events
    /// (join, leave: couplings by the rules, warm start), the neighbours' newest predictions,
    /// freshness, radius rules, the update, the publication. Without events it neither
    /// allocates, locks nor waits.
    pub fn interval(&mut self, t: f64, x: &[f64]) -> Result<Interval, String> {
        let mut out = Interval::default();
        while let Some(m) = self.exchange.poll() {
            match m {
                Membership::Join {
                    name,
                    agent_type,
                    stages,
                    x0,
                } => {
                    let Some(info) = self.types.iter().copied().find(|i| i.name == agent_type)
                    else {
                        self.note(format!("join {name}: unknown agent type {agent_type}"));
                        continue;
                    };
                    match self.agent.join(t, x, &name, info, stages, &x0) {
                        Ok(c) => self.note(format!("join {name}: {:?}", c.couplings)),
                        Err(e) => self.note(format!("join {name} refused: {e}")),
                    }
                    let _ = self.reshape();
                    out.events += 1;
                }
                Membership::Leave { name } => {
                    if self.agent.local().has_neighbour(&name) {
                        match self.agent.leave(t, x, &name) {
                            Ok(c) => self.note(format!("leave {name}: {:?}", c.couplings)),
                            Err(e) => self.note(format!("leave {name} refused: {e}")),
                        }
                        let _ = self.reshape();
                        out.events += 1;
                    }
                }
                Membership::Rejected { from, error } => {
                    // Kept as it came (moved, not formatted): a flood of bad payloads must
                    // not make the loop allocate.
                    out.rejected += 1;
                    self.rejected += 1;
                    self.last_rejected = Some((from, error));
                }
            }
        }
        match self.agent.apply_radius(t, x) {
            Ok(0) => {}
            Ok(n) => {
                out.events += n;
                let _ = self.reshape();
            }
            Err(e) => self.note(format!("radius rule: {e}")),
        }
        out.received = self.exchange.take(self.agent.local_mut());
        out.freshness = self.agent.refresh(t);
        let info = self.agent.step(t, x).map_err(|e| e.to_string())?;
        out.f_norm = info.f_norm;
        out.update_s = info.elapsed.as_secs_f64();
        self.exchange.publish(self.agent.publication());
        Ok(out)
    }
}
