//! The exchange over zenoh: one session per agent, its liveliness token, the predictions of
//! the group in and its own out, through I/O threads that the control loop never waits for.
//!
//! Key expressions (under the group name):
//! - `denmpc/<group>/<agent>/prediction`: the agent's prediction ([`crate::payload`]);
//! - `denmpc/<group>/<agent>/alive`: its liveliness token; appearing is a join, disappearing a
//!   leave.
//!
//! Threads and handover:
//! - zenoh's own threads run the subscriber callbacks. The prediction callback hands each
//!   payload of a known neighbour to its [`Inbox`] (parse, checks, store in the neighbour's
//!   seqlock); the first valid payload of a live sender that is not a neighbour yet becomes a
//!   [`Membership::Join`] (it carries the agent type, the horizon and the position the
//!   receiver needs to set the neighbour up); a rejected payload is counted and reported.
//!   The liveliness callback turns a disappearing token into [`Membership::Leave`].
//! - the publisher thread sleeps until the loop has stored a new own prediction in the
//!   outgoing seqlock and unparked it, then encodes and puts it.
//! - the control loop ([`Exchange::poll`], [`Exchange::take`], [`Exchange::publish`]) only
//!   reads and writes seqlocks, polls channels without waiting, and unparks a thread. It never
//!   locks, never allocates between events and never touches the network.

use std::collections::{HashMap, HashSet};
use std::fmt;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, Sender, SyncSender, channel, sync_channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{SystemTime, UNIX_EPOCH};

use denmpc::local::{LocalProblem, Prediction, Section};
use zenoh::Wait;
use zenoh::sample::SampleKind;

use crate::handover::{Inbox, Mailbox, SeqSlice};
use crate::payload::{Limits, PayloadError, encode, parse};

/// The zenoh session's role and endpoints.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Endpoints {
    /// `peer` (default), `client` (through a router) or `router`.
    pub mode: String,
    /// Endpoints to connect to (`tcp/127.0.0.1:7447`).
    pub connect: Vec<String>,
    /// Endpoints to listen on.
    pub listen: Vec<String>,
    /// Multicast scouting (off by default: tests and launchers give endpoints).
    pub multicast: bool,
    /// Link lease \[ms\] (zenoh's default 10 s): how long a peer that stopped answering (a
    /// killed process) keeps its liveliness token in the others' view.
    pub lease_ms: Option<u64>,
}

impl Default for Endpoints {
    fn default() -> Self {
        Self {
            mode: "peer".into(),
            connect: Vec::new(),
            listen: Vec::new(),
            multicast: false,
            lease_ms: None,
        }
    }
}

fn json_list(v: &[String]) -> String {
    let items: Vec<String> = v.iter().map(|s| format!("{s:?}")).collect();
    format!("[{}]", items.join(","))
}

/// Opens a zenoh session with these endpoints.
pub fn open(e: &Endpoints) -> Result<zenoh::Session, String> {
    let mut c = zenoh::Config::default();
    let set = |c: &mut zenoh::Config, k: &str, v: &str| {
        c.insert_json5(k, v)
            .map_err(|err| format!("zenoh config {k} = {v}: {err}"))
    };
    set(&mut c, "mode", &format!("{:?}", e.mode))?;
    set(&mut c, "connect/endpoints", &json_list(&e.connect))?;
    set(&mut c, "listen/endpoints", &json_list(&e.listen))?;
    set(
        &mut c,
        "scouting/multicast/enabled",
        if e.multicast { "true" } else { "false" },
    )?;
    if let Some(ms) = e.lease_ms {
        set(&mut c, "transport/link/tx/lease", &ms.to_string())?;
    }
    zenoh::open(c)
        .wait()
        .map_err(|err| format!("zenoh open: {err}"))
}

/// Key of an agent's prediction.
pub fn prediction_key(group: &str, agent: &str) -> String {
    format!("denmpc/{group}/{agent}/prediction")
}

/// Key of an agent's liveliness token.
pub fn alive_key(group: &str, agent: &str) -> String {
    format!("denmpc/{group}/{agent}/alive")
}

/// The agent name in `denmpc/<group>/<agent>/<topic>`, if the key has that shape.
fn agent_of<'a>(key: &'a str, group: &str, topic: &str) -> Option<&'a str> {
    let rest = key
        .strip_prefix("denmpc/")?
        .strip_prefix(group)?
        .strip_prefix('/')?;
    let name = rest.strip_suffix(topic)?.strip_suffix('/')?;
    (!name.is_empty() && !name.contains('/')).then_some(name)
}

/// Seconds on the group's clock: the system clock (assumed synchronised across hosts, by NTP
/// or PTP) minus a fixed origin, so that times keep their precision in an `f64`.
pub fn group_time() -> f64 {
    const ORIGIN: f64 = 1.7e9;
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64() - ORIGIN)
}

/// A membership change or a report, from the I/O threads to the loop.
#[derive(Clone, Debug, PartialEq)]
pub enum Membership {
    /// A live agent sent its first valid prediction.
    Join {
        /// Its name.
        name: String,
        /// Its agent type name.
        agent_type: String,
        /// Stages of its predictions.
        stages: usize,
        /// Its predicted state at the stamp (node 0).
        x0: Vec<f64>,
    },
    /// Its liveliness token disappeared.
    Leave {
        /// Its name.
        name: String,
    },
    /// A payload was rejected.
    Rejected {
        /// Sender as named by the key.
        from: String,
        /// Why.
        error: PayloadError,
    },
}

impl fmt::Display for Membership {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Join {
                name, agent_type, ..
            } => write!(f, "join {name} ({agent_type})"),
            Self::Leave { name } => write!(f, "leave {name}"),
            Self::Rejected { from, error } => write!(f, "rejected from {from}: {error}"),
        }
    }
}

/// Counters shared with the I/O threads.
#[derive(Debug, Default)]
pub struct Counters {
    /// Payloads received on the group's prediction keys (own excluded).
    pub received: AtomicU64,
    /// Payloads accepted into an inbox.
    pub accepted: AtomicU64,
    /// Payloads rejected.
    pub rejected: AtomicU64,
    /// Own predictions put.
    pub sent: AtomicU64,
    /// Bytes of the last own prediction.
    pub last_bytes: AtomicU64,
}

/// What the prediction callback keeps (I/O threads only; the loop never takes this lock).
struct Registry {
    inboxes: HashMap<String, Inbox>,
    alive: HashSet<String>,
    announced: HashSet<String>,
    registrations: Receiver<Registration>,
}

enum Registration {
    Add(Box<Inbox>),
    Remove(String),
}

/// The outgoing own prediction: shape and seqlock, replaced at events.
struct Outgoing {
    template: Prediction,
    slot: Arc<SeqSlice>,
}

/// The shape of a prediction that an inbox or the outgoing seqlock is built for: dimensions,
/// stages and multiplier sections. A reshape keeps what still fits.
#[derive(Clone, Debug, PartialEq, Eq)]
struct Layout {
    nx: usize,
    nu: usize,
    stages: usize,
    sections: Vec<Section>,
}

impl Layout {
    fn of(p: &Prediction) -> Self {
        Self {
            nx: p.nx(),
            nu: p.nu(),
            stages: p.stages(),
            sections: p.sections().to_vec(),
        }
    }

    /// Whether `p` has this layout (compares, never allocates).
    fn fits(&self, p: &Prediction) -> bool {
        self.nx == p.nx()
            && self.nu == p.nu()
            && self.stages == p.stages()
            && self.sections == p.sections()
    }
}

/// The loop's side of one neighbour: the mailbox of its inbox and the layout both were built
/// for.
struct Neighbour {
    name: String,
    layout: Layout,
    mailbox: Mailbox,
}

/// What [`Exchange::reshape`] did with the inboxes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Reshaped {
    /// Inboxes kept as they were (neighbours that stay with the same layout).
    pub kept: usize,
    /// Inboxes built: new neighbours, and staying ones whose layout changed (those keep their
    /// replay state, [`Inbox::succeed`]).
    pub built: usize,
    /// Inboxes dropped (neighbours that left).
    pub dropped: usize,
    /// Whether the outgoing seqlock was rebuilt (the own prediction's layout changed).
    pub outgoing_rebuilt: bool,
}

/// One agent's exchange (module documentation).
pub struct Exchange {
    name: String,
    agent_type: String,
    session: zenoh::Session,
    _token: zenoh::liveliness::LivelinessToken,
    _predictions: zenoh::pubsub::Subscriber<()>,
    _liveliness: zenoh::pubsub::Subscriber<()>,
    events: Receiver<Membership>,
    register: Sender<Registration>,
    neighbours: Vec<Neighbour>,
    /// The previous event's list, empty, kept for its capacity: a reshape that keeps every
    /// inbox allocates nothing.
    spare: Vec<Neighbour>,
    out_slot: Arc<SeqSlice>,
    out_layout: Layout,
    out_shape: Sender<Outgoing>,
    publisher: Option<JoinHandle<()>>,
    stop: Arc<AtomicBool>,
    counters: Arc<Counters>,
}

/// Words of a prediction in a seqlock: stamp, interval, states, controls, multipliers.
fn words(p: &Prediction) -> usize {
    2 + p.states().len() + p.controls().len() + p.multipliers().len()
}

impl Exchange {
    /// Joins group `group` as agent `name` of type `agent_type` on `session`: declares the
    /// token, subscribes to the group's predictions and tokens, starts the publisher thread
    /// for predictions shaped like `publication`.
    pub fn new(
        session: zenoh::Session,
        group: &str,
        name: &str,
        agent_type: &str,
        publication: &Prediction,
    ) -> Result<Self, String> {
        let z = |e: zenoh::Error| e.to_string();
        let counters = Arc::new(Counters::default());
        let (events_tx, events) = sync_channel::<Membership>(256);
        let (register, registrations) = channel::<Registration>();
        let registry = Arc::new(Mutex::new(Registry {
            inboxes: HashMap::new(),
            alive: HashSet::new(),
            announced: HashSet::new(),
            registrations,
        }));

        let limits = Limits::default();
        let (reg, tx, cnt, g, me) = (
            Arc::clone(&registry),
            events_tx.clone(),
            Arc::clone(&counters),
            group.to_owned(),
            name.to_owned(),
        );
        let predictions = session
            .declare_subscriber(format!("denmpc/{group}/*/prediction"))
            .callback(move |sample| {
                let key = sample.key_expr().as_str();
                let Some(from) = agent_of(key, &g, "prediction") else {
                    return;
                };
                if from == me {
                    return;
                }
                cnt.received.fetch_add(1, Ordering::Relaxed);
                let bytes = sample.payload().to_bytes();
                let mut r = reg.lock().unwrap_or_else(|e| e.into_inner());
                on_prediction(&mut r, from, &bytes, &limits, &tx, &cnt);
            })
            .wait()
            .map_err(z)?;

        let (reg, tx, g, me) = (
            Arc::clone(&registry),
            events_tx,
            group.to_owned(),
            name.to_owned(),
        );
        let liveliness = session
            .liveliness()
            .declare_subscriber(format!("denmpc/{group}/*/alive"))
            .history(true)
            .callback(move |sample| {
                let Some(who) = agent_of(sample.key_expr().as_str(), &g, "alive") else {
                    return;
                };
                if who == me {
                    return;
                }
                let mut r = reg.lock().unwrap_or_else(|e| e.into_inner());
                match sample.kind() {
                    SampleKind::Put => {
                        r.alive.insert(who.to_owned());
                    }
                    SampleKind::Delete => {
                        r.alive.remove(who);
                        r.announced.remove(who);
                        r.inboxes.remove(who);
                        let _ = tx.try_send(Membership::Leave {
                            name: who.to_owned(),
                        });
                    }
                }
            })
            .wait()
            .map_err(z)?;
        let token = session
            .liveliness()
            .declare_token(alive_key(group, name))
            .wait()
            .map_err(z)?;

        let out_slot = Arc::new(SeqSlice::new(words(publication)));
        let (out_shape, shapes) = channel::<Outgoing>();
        let stop = Arc::new(AtomicBool::new(false));
        let publisher = {
            let key = prediction_key(group, name);
            let pubr = session.declare_publisher(key).wait().map_err(z)?;
            let mut out = Outgoing {
                template: publication.clone(),
                slot: Arc::clone(&out_slot),
            };
            let (stop, cnt, me, ty) = (
                Arc::clone(&stop),
                Arc::clone(&counters),
                name.to_owned(),
                agent_type.to_owned(),
            );
            let epoch = SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map_or(0, |d| d.as_nanos() as u64);
            std::thread::Builder::new()
                .name(format!("denmpc-publish-{name}"))
                .spawn(move || {
                    let mut seq = 0u64;
                    let mut seen = 0u64;
                    let mut scratch = vec![0.0; words(&out.template)];
                    let mut bytes = Vec::new();
                    while !stop.load(Ordering::Relaxed) {
                        std::thread::park_timeout(std::time::Duration::from_millis(100));
                        while let Ok(o) = shapes.try_recv() {
                            scratch.resize(words(&o.template), 0.0);
                            out = o;
                            seen = 0;
                        }
                        let v = out.slot.version();
                        if v == seen {
                            continue;
                        }
                        let Some(v) = out.slot.try_read(&mut scratch) else {
                            continue;
                        };
                        seen = v;
                        let t = &mut out.template;
                        let (nx, nu) = (t.states().len(), t.controls().len());
                        let (x, u, m) = t.buffers_mut();
                        x.copy_from_slice(&scratch[2..2 + nx]);
                        u.copy_from_slice(&scratch[2 + nx..2 + nx + nu]);
                        m.copy_from_slice(&scratch[2 + nx + nu..]);
                        t.commit(scratch[0], scratch[1]);
                        seq += 1;
                        encode(&me, &ty, epoch, seq, t, &mut bytes);
                        if pubr.put(bytes.as_slice()).wait().is_ok() {
                            cnt.sent.fetch_add(1, Ordering::Relaxed);
                            cnt.last_bytes.store(bytes.len() as u64, Ordering::Relaxed);
                        }
                    }
                })
                .map_err(|e| e.to_string())?
        };
        Ok(Self {
            name: name.to_owned(),
            agent_type: agent_type.to_owned(),
            session,
            _token: token,
            _predictions: predictions,
            _liveliness: liveliness,
            events,
            register,
            neighbours: Vec::new(),
            spare: Vec::new(),
            out_slot,
            out_layout: Layout::of(publication),
            out_shape,
            publisher: Some(publisher),
            stop,
            counters,
        })
    }

    /// The agent's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The agent's type name.
    pub fn agent_type(&self) -> &str {
        &self.agent_type
    }

    /// The counters.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// The zenoh session.
    pub fn session(&self) -> &zenoh::Session {
        &self.session
    }

    /// The next membership event or report, if any (never waits, never allocates).
    pub fn poll(&mut self) -> Option<Membership> {
        self.events.try_recv().ok()
    }

    /// After a membership event: fits the inboxes to `neighbours` (name, the prediction the
    /// local problem holds for it, its agent type; in the local problem's join order) and the
    /// outgoing seqlock to `publication`. The inbox of a neighbour that stays with the same
    /// layout is kept as it is (its stored prediction, its replay state, what the loop has
    /// taken of it); only new neighbours and those whose layout changed get a new one, only
    /// those that left lose theirs. Allocates (an event).
    pub fn reshape<'a>(
        &mut self,
        neighbours: impl Iterator<Item = (&'a str, &'a Prediction, &'a str)>,
        publication: &Prediction,
    ) -> Reshaped {
        self.refit(neighbours, publication, true)
    }

    /// [`Exchange::reshape`] as it was before inboxes were kept: every inbox and the outgoing
    /// seqlock rebuilt at every event. Only for the benchmark's before/after comparison
    /// (`denmpc-distributed-bench reshape`).
    #[doc(hidden)]
    pub fn reshape_rebuilding_every_inbox<'a>(
        &mut self,
        neighbours: impl Iterator<Item = (&'a str, &'a Prediction, &'a str)>,
        publication: &Prediction,
    ) -> Reshaped {
        self.refit(neighbours, publication, false)
    }

    fn refit<'a>(
        &mut self,
        neighbours: impl Iterator<Item = (&'a str, &'a Prediction, &'a str)>,
        publication: &Prediction,
        keep_fitting: bool,
    ) -> Reshaped {
        let mut out = Reshaped::default();
        let mut before = std::mem::replace(&mut self.neighbours, std::mem::take(&mut self.spare));
        // Both lists are in join order: reversed, the next staying neighbour is usually the
        // last one (found and taken in constant time).
        before.reverse();
        for (name, template, ty) in neighbours {
            let staying = match before.last() {
                Some(n) if n.name == name => Some(before.len() - 1),
                _ => before.iter().position(|n| n.name == name),
            };
            if let Some(k) = staying
                && keep_fitting
                && before[k].layout.fits(template)
            {
                self.neighbours.push(before.remove(k));
                out.kept += 1;
                continue;
            }
            if let Some(k) = staying {
                // Replaced below: the registry's entry is overwritten, not removed.
                before.remove(k);
            }
            let (inbox, mailbox) = Inbox::new(name, ty, template);
            let _ = self.register.send(Registration::Add(Box::new(inbox)));
            self.neighbours.push(Neighbour {
                name: name.to_owned(),
                layout: Layout::of(template),
                mailbox,
            });
            out.built += 1;
        }
        for left in before.drain(..) {
            let _ = self.register.send(Registration::Remove(left.name));
            out.dropped += 1;
        }
        self.spare = before;
        if !keep_fitting || !self.out_layout.fits(publication) {
            let slot = Arc::new(SeqSlice::new(words(publication)));
            self.out_slot = Arc::clone(&slot);
            self.out_layout = Layout::of(publication);
            let _ = self.out_shape.send(Outgoing {
                template: publication.clone(),
                slot,
            });
            out.outgoing_rebuilt = true;
        }
        out
    }

    /// The seqlock version of the last prediction the loop took of neighbour `name` (0: none
    /// since its inbox was built), or `None` if it has no inbox.
    pub fn taken_version(&self, name: &str) -> Option<u64> {
        self.neighbours
            .iter()
            .find(|n| n.name == name)
            .map(|n| n.mailbox.seen())
    }

    /// Copies every neighbour's newest accepted prediction into the local problem's
    /// prediction of it (neighbours in the order given to [`Exchange::reshape`], the local
    /// problem's join order); returns how many were new. Never waits, never allocates.
    pub fn take(&mut self, local: &mut LocalProblem) -> usize {
        let mut n = 0;
        for (k, nb) in self.neighbours.iter_mut().enumerate() {
            if let Some(p) = local.prediction_at_mut(k)
                && nb.mailbox.take_into(p)
            {
                n += 1;
            }
        }
        n
    }

    /// Hands the own prediction to the publisher thread (seqlock write and unpark).
    pub fn publish(&self, p: &Prediction) {
        if words(p) != self.out_slot.len() {
            return;
        }
        let head = [p.stamp(), p.dtau()];
        self.out_slot.write(
            head.into_iter()
                .chain(p.states().iter().copied())
                .chain(p.controls().iter().copied())
                .chain(p.multipliers().iter().copied()),
        );
        if let Some(h) = &self.publisher {
            h.thread().unpark();
        }
    }
}

impl Drop for Exchange {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.publisher.take() {
            h.thread().unpark();
            let _ = h.join();
        }
    }
}

/// The prediction callback's work for one payload of `from`.
fn on_prediction(
    r: &mut Registry,
    from: &str,
    bytes: &[u8],
    limits: &Limits,
    events: &SyncSender<Membership>,
    cnt: &Counters,
) {
    while let Ok(reg) = r.registrations.try_recv() {
        match reg {
            Registration::Add(mut inbox) => {
                // A reshape replaces the inbox of a staying neighbour whose layout changed:
                // keep its replay state.
                if let Some(replaced) = r.inboxes.get(inbox.name()) {
                    inbox.succeed(replaced);
                }
                r.inboxes.insert(inbox.name().to_owned(), *inbox);
            }
            Registration::Remove(n) => {
                r.inboxes.remove(&n);
            }
        }
    }
    let reject = |error: PayloadError| {
        cnt.rejected.fetch_add(1, Ordering::Relaxed);
        let _ = events.try_send(Membership::Rejected {
            from: from.to_owned(),
            error,
        });
    };
    if let Some(inbox) = r.inboxes.get_mut(from) {
        match inbox.accept(bytes) {
            Ok(()) => {
                cnt.accepted.fetch_add(1, Ordering::Relaxed);
            }
            Err(e) => reject(e),
        }
        return;
    }
    if !r.alive.contains(from) || r.announced.contains(from) {
        return;
    }
    match parse(bytes, limits) {
        Ok(p) if p.name == from => {
            let mut x0 = vec![0.0; p.nx];
            let mut pred = Prediction::new(p.nx, p.nu, p.stages, vec![]);
            if p.write_into(&mut pred).is_ok() {
                x0.copy_from_slice(&pred.states()[..p.nx]);
                r.announced.insert(from.to_owned());
                let _ = events.try_send(Membership::Join {
                    name: from.to_owned(),
                    agent_type: p.agent_type.to_owned(),
                    stages: p.stages,
                    x0,
                });
            }
        }
        Ok(p) => reject(PayloadError::Mismatch {
            what: "sender",
            expected: from.to_owned(),
            found: p.name.to_owned(),
        }),
        Err(e) => reject(e),
    }
}
