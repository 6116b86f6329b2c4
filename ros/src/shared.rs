//! What the ROS I/O threads and the control loop share: per agent the latest measurement,
//! target and command, and the latest update's status, each in a [`SeqLock`]; counters as
//! plain atomics. Nothing here locks or allocates after [`Shared::new`].
//!
//! Times are nanoseconds on one monotonic clock ([`Shared::now_ns`], since the process made
//! its `Shared`): the age of a measurement is taken from when it *arrived*, not from its
//! header stamp, so that staleness does not depend on the robot's clock being synchronised
//! with the controller's.

use std::sync::OnceLock;
use std::sync::atomic::AtomicU64;
use std::thread::Thread;
use std::time::Instant;

use crate::measure::MAX_VALUES;
use crate::seqlock::SeqLock;
use crate::stamp::Stamp;

/// Attempts of a seqlock read before the loop treats the slot as busy this update.
pub const READ_ATTEMPTS: usize = 16;

/// What a command slot holds besides the twist.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CommandMode {
    /// The agent is not in the problem: publish one zero command when it leaves, then none.
    Inactive = 0,
    /// In the problem, the controller waits (no measurement yet, or not initialised): zero.
    Waiting = 1,
    /// The controller's control.
    Control = 2,
    /// The safe command (zero twist: stop, or hover for the hover models' velocity references)
    /// after a measurement timeout or a refused update.
    Safe = 3,
}

impl CommandMode {
    fn from_word(w: f64) -> Self {
        match w as u8 {
            1 => Self::Waiting,
            2 => Self::Control,
            3 => Self::Safe,
            _ => Self::Inactive,
        }
    }
}

/// A measurement as the loop reads it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement {
    /// The mapping's values (its first `names().len()` entries; the rest zero).
    pub values: [f64; MAX_VALUES],
    /// Header stamp in nanoseconds.
    pub stamp_ns: i64,
    /// Arrival on the [`Shared::now_ns`] clock.
    pub received_ns: u64,
    /// Slot version (number of measurements so far).
    pub version: u64,
}

/// The slots of one agent.
#[derive(Debug, Default)]
pub struct AgentSlots {
    /// `[stamp_ns, received_ns, values (MAX_VALUES)]`.
    measurement: SeqLock<{ 2 + MAX_VALUES }>,
    /// `[x, y, z, yaw]`.
    target: SeqLock<4>,
    /// `[linear x, y, z, angular x, y, z, mode]`.
    command: SeqLock<7>,
    /// Measurements rejected so far (bad values, out-of-order stamps).
    pub rejected: AtomicU64,
}

impl AgentSlots {
    /// Hands over the values of a message stamped `stamp` that arrived at `received_ns`
    /// (I/O side; at most [`MAX_VALUES`] values, the rest are dropped).
    pub fn post_measurement(&self, stamp: Stamp, values: &[f64], received_ns: u64) {
        let mut w = [0u64; 2 + MAX_VALUES];
        w[0] = stamp.as_nanos() as u64;
        w[1] = received_ns;
        for (d, v) in w[2..].iter_mut().zip(values) {
            *d = v.to_bits();
        }
        self.measurement.write(&w);
    }

    /// The latest measurement (`None`: none yet, or the slot was busy for every attempt).
    pub fn measurement(&self) -> Option<Measurement> {
        let (w, version) = self.measurement.read(READ_ATTEMPTS)?;
        (version > 0).then(|| Measurement {
            values: core::array::from_fn(|k| f64::from_bits(w[2 + k])),
            stamp_ns: w[0] as i64,
            received_ns: w[1],
            version,
        })
    }

    /// Number of measurements handed over so far.
    pub fn measurement_version(&self) -> u64 {
        self.measurement.version()
    }

    /// Hands over a target pose (I/O side).
    pub fn post_target(&self, position: [f64; 3], yaw: f64) {
        let [x, y, z] = position;
        self.target.write_f64(&[x, y, z, yaw]);
    }

    /// The latest target `([x, y, z, yaw], version)`, version 0 if none yet.
    pub fn target(&self) -> Option<([f64; 4], u64)> {
        self.target.read_f64(READ_ATTEMPTS)
    }

    /// Sets the command: the twist fields in [`crate::robot::TWIST_FIELDS`] order (loop
    /// side).
    pub fn post_command(&self, twist: [f64; 6], mode: CommandMode) {
        let mut w = [0.0; 7];
        w[..6].copy_from_slice(&twist);
        w[6] = mode as u8 as f64;
        self.command.write_f64(&w);
    }

    /// The latest command and its mode (publisher side).
    pub fn command(&self) -> Option<([f64; 6], CommandMode)> {
        let (w, _) = self.command.read_f64(READ_ATTEMPTS)?;
        let mut twist = [0.0; 6];
        twist.copy_from_slice(&w[..6]);
        Some((twist, CommandMode::from_word(w[6])))
    }
}

/// The outcome of an update, as published.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// No agent is in the problem.
    Idle = 0,
    /// Waiting for a first measurement of every active agent.
    Waiting = 1,
    /// GMRES met its tolerance.
    Converged = 2,
    /// GMRES stopped at `kmax`.
    MaxIterations = 3,
    /// GMRES happy breakdown.
    Breakdown = 4,
    /// The solver rolled back (and re-initialised) inside the update.
    Recovered = 5,
    /// The update was refused (see the log); safe commands were sent.
    Refused = 6,
}

impl Outcome {
    /// The status word.
    pub fn name(self) -> &'static str {
        match self {
            Self::Idle => "idle",
            Self::Waiting => "waiting",
            Self::Converged => "converged",
            Self::MaxIterations => "max_iterations",
            Self::Breakdown => "breakdown",
            Self::Recovered => "recovered",
            Self::Refused => "refused",
        }
    }

    fn from_word(w: u64) -> Self {
        match w {
            1 => Self::Waiting,
            2 => Self::Converged,
            3 => Self::MaxIterations,
            4 => Self::Breakdown,
            5 => Self::Recovered,
            6 => Self::Refused,
            _ => Self::Idle,
        }
    }
}

/// The status of one control update. Robot sets are bit masks over the problem's robots.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Status {
    /// Updates so far (this one included).
    pub update: u64,
    /// Controller time (s) (monotonic, since start).
    pub t: f64,
    /// Outcome.
    pub outcome: Option<Outcome>,
    /// `||F||` on entry (NaN if none).
    pub f_norm: f64,
    /// `||G||` on entry (NaN if none).
    pub g_norm: f64,
    /// GMRES iterations.
    pub gmres_iterations: u64,
    /// Wall time of the solver update (s) (0 if none).
    pub update_time: f64,
    /// Robots in the problem.
    pub active: u64,
    /// Active robots whose last measurement is older than the stale limit.
    pub stale: u64,
    /// Active robots past the timeout (safe command).
    pub timed_out: u64,
    /// Active robots never measured.
    pub missing: u64,
    /// Events applied so far.
    pub events_applied: u64,
    /// Events refused so far.
    pub events_refused: u64,
    /// Control intervals overrun so far.
    pub overruns: u64,
    /// Solver (re-)initialisations so far.
    pub initializations: u64,
    /// Seqlock reads that found the slot busy so far.
    pub busy_reads: u64,
}

const STATUS_WORDS: usize = 16;

impl Status {
    fn to_words(self) -> [u64; STATUS_WORDS] {
        [
            self.update,
            self.t.to_bits(),
            self.outcome.map_or(0, |o| o as u64),
            self.f_norm.to_bits(),
            self.g_norm.to_bits(),
            self.gmres_iterations,
            self.update_time.to_bits(),
            self.active,
            self.stale,
            self.timed_out,
            self.missing,
            self.events_applied,
            self.events_refused,
            self.overruns,
            self.initializations,
            self.busy_reads,
        ]
    }

    fn from_words(w: [u64; STATUS_WORDS]) -> Self {
        Self {
            update: w[0],
            t: f64::from_bits(w[1]),
            outcome: Some(Outcome::from_word(w[2])),
            f_norm: f64::from_bits(w[3]),
            g_norm: f64::from_bits(w[4]),
            gmres_iterations: w[5],
            update_time: f64::from_bits(w[6]),
            active: w[7],
            stale: w[8],
            timed_out: w[9],
            missing: w[10],
            events_applied: w[11],
            events_refused: w[12],
            overruns: w[13],
            initializations: w[14],
            busy_reads: w[15],
        }
    }
}

/// Everything shared, for the problem's robots in their order.
#[derive(Debug)]
pub struct Shared {
    epoch: Instant,
    agents: Vec<AgentSlots>,
    status: SeqLock<STATUS_WORDS>,
    publisher: OnceLock<Thread>,
}

impl Shared {
    /// Slots for `n` robots; the clock starts now.
    pub fn new(n: usize) -> Self {
        Self {
            epoch: Instant::now(),
            agents: (0..n).map(|_| AgentSlots::default()).collect(),
            status: SeqLock::new(),
            publisher: OnceLock::new(),
        }
    }

    /// Nanoseconds since [`Shared::new`] on the monotonic clock.
    pub fn now_ns(&self) -> u64 {
        u64::try_from(self.epoch.elapsed().as_nanos()).unwrap_or(u64::MAX)
    }

    /// `instant` on the [`Shared::now_ns`] clock.
    pub fn ns_at(&self, instant: Instant) -> u64 {
        u64::try_from(instant.saturating_duration_since(self.epoch).as_nanos()).unwrap_or(u64::MAX)
    }

    /// The slots of robot `k`.
    pub fn agent(&self, k: usize) -> &AgentSlots {
        &self.agents[k]
    }

    /// Number of robots.
    pub fn len(&self) -> usize {
        self.agents.len()
    }

    /// No robots.
    pub fn is_empty(&self) -> bool {
        self.agents.is_empty()
    }

    /// Publishes an update's status (loop side) and wakes the publisher thread.
    pub fn post_status(&self, status: &Status) {
        self.status.write(&status.to_words());
        if let Some(t) = self.publisher.get() {
            // A futex wake when the publisher is parked: no lock, no allocation.
            t.unpark();
        }
    }

    /// The latest status and its version (publisher side); version 0 before the first update.
    pub fn status(&self) -> Option<(Status, u64)> {
        let (w, v) = self.status.read(READ_ATTEMPTS)?;
        Some((Status::from_words(w), v))
    }

    /// Registers the thread that [`Shared::post_status`] wakes (once).
    pub fn set_publisher(&self, thread: Thread) {
        let _ = self.publisher.set(thread);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn measurement_command_and_status_round_trip() {
        let s = Shared::new(2);
        let a = s.agent(1);
        assert_eq!(a.measurement(), None);
        let stamp = Stamp::new(1_700_000_000, 5).unwrap();
        let values = [1.0, 2.0, 3.0, 0.5, -0.1];
        a.post_measurement(stamp, &values, 42);
        let m = a.measurement().unwrap();
        assert_eq!(m.values[..5], values);
        assert_eq!(m.values[5..], [0.0; MAX_VALUES - 5]);
        assert_eq!(m.stamp_ns, stamp.as_nanos());
        assert_eq!((m.received_ns, m.version), (42, 1));
        let twist = [0.1, -0.2, 0.3, 0.0, 0.0, -0.4];
        a.post_command(twist, CommandMode::Safe);
        assert_eq!(a.command(), Some((twist, CommandMode::Safe)));
        assert_eq!(a.target(), Some(([0.0; 4], 0)));
        a.post_target([1.0, 2.0, 3.0], 0.25);
        assert_eq!(a.target(), Some(([1.0, 2.0, 3.0, 0.25], 1)));
        let status = Status {
            update: 7,
            t: 1.25,
            outcome: Some(Outcome::Recovered),
            f_norm: 1e-3,
            active: 0b11,
            stale: 0b10,
            ..Status::default()
        };
        s.post_status(&status);
        assert_eq!(s.status(), Some((status, 1)));
    }
}
