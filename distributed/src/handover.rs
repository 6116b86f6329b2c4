//! The handover of predictions between the I/O threads and the control loop, without a lock
//! on the loop's side and without allocation on either side after set-up.
//!
//! - [`Inbox`] (I/O side, one per neighbour): parses a payload, checks it against what the
//!   local problem expects of that sender (name, agent type, dimensions, the multiplier
//!   sections it needs) and that it is newer than the last accepted one (epoch, sequence),
//!   then stores it in the neighbour's [`SeqSlice`]. A rejected payload is counted and its
//!   reason kept; nothing else changes.
//! - [`Mailbox`] (loop side): takes the latest stored prediction into the local problem's
//!   [`Prediction`] if a new one is there; a read that overlaps a write is simply retried at
//!   the next interval (the loop never waits).
//!
//! [`SeqSlice`] is the runtime's sequence lock (`denmpc::seqlock`, the robot interface's too)
//! with a length chosen at run time: a prediction's size depends on the sender's horizon and
//! the couplings.

use std::sync::Arc;

use denmpc::local::Prediction;
pub use denmpc::seqlock::SeqSlice;

use crate::payload::{Limits, PayloadError, parse};

/// Words of a prediction in a [`SeqSlice`]: stamp, interval, states, controls, multipliers.
fn words_of(p: &Prediction) -> usize {
    2 + p.states().len() + p.controls().len() + p.multipliers().len()
}

fn store(p: &Prediction, slot: &SeqSlice) -> u64 {
    let head = [p.stamp(), p.dtau()];
    slot.write(
        head.into_iter()
            .chain(p.states().iter().copied())
            .chain(p.controls().iter().copied())
            .chain(p.multipliers().iter().copied()),
    )
}

/// Counters of an [`Inbox`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct InboxStats {
    /// Payloads accepted.
    pub accepted: u64,
    /// Payloads rejected.
    pub rejected: u64,
    /// The reason of the last rejection.
    pub last_error: Option<PayloadError>,
}

/// The I/O side of one neighbour (module documentation).
#[derive(Debug)]
pub struct Inbox {
    name: String,
    agent_type: String,
    staging: Prediction,
    last: Option<(u64, u64)>,
    slot: Arc<SeqSlice>,
    limits: Limits,
    stats: InboxStats,
}

impl Inbox {
    /// An inbox for sender `name` of agent type `agent_type`, shaped like `template` (the
    /// prediction the local problem holds for it: dimensions and needed sections), and the
    /// loop's [`Mailbox`] reading from it.
    pub fn new(name: &str, agent_type: &str, template: &Prediction) -> (Inbox, Mailbox) {
        let staging = template.clone();
        let slot = Arc::new(SeqSlice::new(words_of(&staging)));
        let mailbox = Mailbox {
            slot: Arc::clone(&slot),
            scratch: vec![0.0; words_of(&staging)],
            seen: 0,
        };
        (
            Inbox {
                name: name.to_owned(),
                agent_type: agent_type.to_owned(),
                staging,
                last: None,
                slot,
                limits: Limits::default(),
                stats: InboxStats::default(),
            },
            mailbox,
        )
    }

    /// Takes over the replay state (the last accepted epoch and sequence) and the counters of
    /// `replaced`, the inbox of the same sender this one replaces when the local problem
    /// changed shape: a payload older than one already accepted stays rejected across the
    /// change. Another sender's inbox is ignored.
    pub fn succeed(&mut self, replaced: &Inbox) {
        if replaced.name == self.name {
            self.last = replaced.last;
            self.stats = replaced.stats.clone();
        }
    }

    /// The sender's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Counters and the last rejection reason.
    pub fn stats(&self) -> &InboxStats {
        &self.stats
    }

    /// Takes one payload: parsed, checked and stored for the loop, or rejected (counted, the
    /// reason returned and kept; nothing stored). Does not allocate (except to keep the
    /// reason of a rejection).
    pub fn accept(&mut self, bytes: &[u8]) -> Result<(), PayloadError> {
        let r = self.try_accept(bytes);
        match &r {
            Ok(()) => self.stats.accepted += 1,
            Err(e) => {
                self.stats.rejected += 1;
                self.stats.last_error = Some(e.clone());
            }
        }
        r
    }

    fn try_accept(&mut self, bytes: &[u8]) -> Result<(), PayloadError> {
        let p = parse(bytes, &self.limits)?;
        if p.name != self.name {
            return Err(PayloadError::Mismatch {
                what: "sender",
                expected: self.name.clone(),
                found: p.name.to_owned(),
            });
        }
        if p.agent_type != self.agent_type {
            return Err(PayloadError::Mismatch {
                what: "agent type",
                expected: self.agent_type.clone(),
                found: p.agent_type.to_owned(),
            });
        }
        let id = (p.epoch, p.seq);
        if let Some(last) = self.last
            && id <= last
        {
            return Err(PayloadError::Stale { received: id, last });
        }
        p.write_into(&mut self.staging)?;
        self.last = Some(id);
        store(&self.staging, &self.slot);
        Ok(())
    }
}

/// The loop side of one neighbour (module documentation).
#[derive(Debug)]
pub struct Mailbox {
    slot: Arc<SeqSlice>,
    scratch: Vec<f64>,
    seen: u64,
}

impl Mailbox {
    /// If a prediction newer than the last one taken is stored and can be read consistently,
    /// copies it into `p` (shaped like the inbox's template) and returns true. Never waits,
    /// never allocates.
    pub fn take_into(&mut self, p: &mut Prediction) -> bool {
        let v = self.slot.version();
        if v == self.seen || self.scratch.len() != words_of(p) {
            return false;
        }
        let Some(v) = self.slot.try_read(&mut self.scratch) else {
            return false;
        };
        let (nx, nu) = (p.states().len(), p.controls().len());
        let (stamp, dtau) = (self.scratch[0], self.scratch[1]);
        let (x, u, m) = p.buffers_mut();
        let s = &self.scratch[2..];
        x.copy_from_slice(&s[..nx]);
        u.copy_from_slice(&s[nx..nx + nu]);
        m.copy_from_slice(&s[nx + nu..]);
        p.commit(stamp, dtau);
        self.seen = v;
        true
    }

    /// Version of the last prediction taken (0: none yet).
    pub fn seen(&self) -> u64 {
        self.seen
    }
}
