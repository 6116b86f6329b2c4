//! ROS I/O, generic over roslibrust's [`TopicProvider`] so that ROS 1 ([`ros1`]) and ROS 2
//! (`ros2`, feature `ros2`) share it.
//!
//! Threads: the subscriptions run as tasks on a tokio runtime of their own (worker threads
//! separate from the control loop); each pose subscription owns its robot's copy of the
//! mapping (e.g. the [`VelocityEstimator`](crate::estimator::VelocityEstimator)), so that
//! every pose enters the difference quotient, whatever the control rate, and posts the values
//! into the robot's seqlock. Commands, computation time,
//! status and log lines are published by one publisher thread, which the control loop wakes
//! after every update ([`Shared::post_status`]) and which publishes the latest values (an
//! update it missed is superseded, not queued).
//!
//! Topics (patterns with `{agent}`, see [`Topics`]):
//!
//! | topic | type | direction |
//! | --- | --- | --- |
//! | `/{agent}/pose` | `geometry_msgs/PoseStamped` | in: measured pose (through the robot's mapping) |
//! | `/{agent}/odom` (with [`Topics::odometry`]) | `nav_msgs/Odometry` | in: pose and body twist |
//! | `/{agent}/desiredpose` | `geometry_msgs/PoseStamped` | in: target pose |
//! | `/{agent}/cmd_vel` | `geometry_msgs/Twist` | out: the robot's [`TwistMap`](crate::robot::TwistMap) |
//! | `/denmpc/computation_time` | `std_msgs/Float32` | out: solver update time (s), per update |
//! | `/denmpc/status` | `std_msgs/String` | out: `key=value` status, per update |
//! | `/denmpc/log` | `std_msgs/String` | out: events applied/refused, rejected input, timeouts |
//! | `/denmpc/event` | `std_msgs/String` | in: `add`/`remove`/`set` commands ([`crate::command`]) |
//! | `/denmpc/active/<path>` | `std_msgs/Bool` | in: `true` adds, `false` removes a joinable component |

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, mpsc};
use std::time::Duration;

use roslibrust::{Publish, RosMessageType, Subscribe, TopicProvider};

use crate::command::{RequestSender, bool_request, parse_command};
use crate::estimator::{Rejected, yaw_of};
use crate::measure::{MAX_VALUES, Measure, PoseInput};
use crate::robot::{RobotProblem, Roster};
use crate::shared::{CommandMode, Shared, Status};
use crate::stamp::Stamp;

#[macro_use]
mod messages;
pub mod ros1;
#[cfg(feature = "ros2")]
pub mod ros2;

/// Message types and conversions of one ROS version.
pub trait Backend: Send + Sync + 'static {
    /// `geometry_msgs/PoseStamped`.
    type PoseStamped: RosMessageType;
    /// `nav_msgs/Odometry`.
    type Odometry: RosMessageType;
    /// `geometry_msgs/Twist`.
    type Twist: RosMessageType;
    /// `std_msgs/Bool`.
    type Bool: RosMessageType;
    /// `std_msgs/Float32`.
    type Float32: RosMessageType;
    /// `std_msgs/String`.
    type Text: RosMessageType;

    /// A pose message.
    fn pose_in(m: &Self::PoseStamped) -> RawPose;
    /// An odometry message: the pose and the body twist (linear x, y, z, angular x, y, z).
    fn odometry_in(m: &Self::Odometry) -> (RawPose, [f64; 6]);
    /// `(linear.x, linear.y, linear.z, angular.x, angular.y, angular.z)`.
    fn twist_in(m: &Self::Twist) -> [f64; 6];
    /// The value.
    fn bool_in(m: &Self::Bool) -> bool;
    /// The text.
    fn text_in(m: &Self::Text) -> String;
    /// A pose message of a yaw-only attitude.
    fn pose_out(stamp: Stamp, frame: &str, position: [f64; 3], yaw: f64) -> Self::PoseStamped;
    /// An odometry message of a yaw-only attitude and a body twist.
    fn odometry_out(
        stamp: Stamp,
        frame: &str,
        child: &str,
        position: [f64; 3],
        yaw: f64,
        twist: [f64; 6],
    ) -> Self::Odometry;
    /// `linear.x/y/z = u[0..3]`, `angular.x/y/z = u[3..6]`.
    fn twist_out(u: [f64; 6]) -> Self::Twist;
    /// The value.
    fn float32_out(v: f32) -> Self::Float32;
    /// The text.
    fn text_out(s: String) -> Self::Text;
}

/// A pose as received.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RawPose {
    /// The header stamp; `None` if its nanoseconds are `>= 1e9`.
    pub stamp: Option<Stamp>,
    /// Position.
    pub position: [f64; 3],
    /// Orientation quaternion `(x, y, z, w)`.
    pub orientation: [f64; 4],
}

impl RawPose {
    /// As a mapping's input, with odometry's `twist` (the stamp must be valid).
    pub fn input(&self, twist: Option<[f64; 6]>) -> Result<PoseInput, Rejected> {
        Ok(PoseInput {
            stamp: self.stamp.ok_or(Rejected::InvalidStamp)?,
            position: self.position,
            orientation: self.orientation,
            twist,
        })
    }

    /// As a target: finite position and the yaw of a valid quaternion (the stamp is not used).
    pub fn target(&self) -> Result<([f64; 3], f64), Rejected> {
        if !self
            .position
            .iter()
            .chain(&self.orientation)
            .all(|v| v.is_finite())
        {
            return Err(Rejected::NonFinite);
        }
        let yaw = yaw_of(self.orientation).ok_or(Rejected::BadQuaternion)?;
        Ok((self.position, yaw))
    }
}

/// Topic names: patterns in which `{agent}` stands for the agent's name; names without a
/// leading `/` are taken from the root.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Topics {
    /// Pose input.
    pub pose: String,
    /// Odometry input instead of the pose, if set.
    pub odometry: Option<String>,
    /// Target input.
    pub target: String,
    /// Command output.
    pub cmd_vel: String,
    /// Namespace of the controller's own topics.
    pub namespace: String,
}

impl Default for Topics {
    fn default() -> Self {
        Self {
            pose: "/{agent}/pose".into(),
            odometry: None,
            target: "/{agent}/desiredpose".into(),
            cmd_vel: "/{agent}/cmd_vel".into(),
            namespace: "/denmpc".into(),
        }
    }
}

/// `pattern` for `agent`, as a global name.
pub fn topic(pattern: &str, agent: &str) -> String {
    let t = pattern.replace("{agent}", agent);
    if t.starts_with('/') {
        t
    } else {
        format!("/{t}")
    }
}

impl Topics {
    /// A topic of the controller's namespace.
    pub fn own(&self, name: &str) -> String {
        format!(
            "{}/{name}",
            topic(&self.namespace, "").trim_end_matches('/')
        )
    }
}

/// Where reports go: the publisher thread prints them and publishes them on `log`.
pub type Log = mpsc::Sender<String>;

/// Counts rejections of one input and reports the first ten, then every hundredth.
#[derive(Debug, Default)]
struct Reporter {
    count: u64,
}

impl Reporter {
    fn report(&mut self, log: &Log, what: impl FnOnce() -> String) {
        self.count += 1;
        if self.count <= 10 || self.count.is_multiple_of(100) {
            let _ = log.send(format!("{} (rejected so far: {})", what(), self.count));
        }
    }
}

fn err(what: &str, e: impl core::fmt::Display) -> String {
    format!("{what}: {e}")
}

/// Runs `f` on every message of `sub` (on the current tokio runtime) until the process ends.
pub(crate) fn forward<T, S, F>(mut sub: S, topic: String, log: Log, mut f: F)
where
    T: RosMessageType,
    S: Subscribe<T> + Send + 'static,
    F: FnMut(T) + Send + 'static,
{
    tokio::spawn(async move {
        let mut errors = Reporter::default();
        let mut in_a_row = 0u32;
        loop {
            match sub.next().await {
                Ok(m) => {
                    in_a_row = 0;
                    f(m);
                }
                Err(e) => {
                    errors.report(&log, || format!("{topic}: receive error: {e}"));
                    in_a_row += 1;
                    if let Some(pause) = pause_after_errors(in_a_row) {
                        tokio::time::sleep(pause).await;
                    }
                }
            }
        }
    });
}

/// The pause after `in_a_row` consecutive receive errors. None after a single one: a lagged
/// receiver (this task fell behind a burst and the oldest messages were dropped) has the
/// retained ones ready, and pausing would let the queue overflow again, every time (a 50 ms
/// pause at 100 Hz overflowed roslibrust's 10-message queue by 5 on every retry, so the
/// controller never saw another pose). Repeated errors (a lost connection) pause, so that the
/// loop does not spin.
fn pause_after_errors(in_a_row: u32) -> Option<Duration> {
    (in_a_row >= 2).then_some(Duration::from_millis(50))
}

/// What the I/O side needs of one robot: its own copy of the mapping, and whether it takes
/// targets.
pub struct RobotInput {
    /// The mapping (a copy in its initial state).
    pub mapping: Box<dyn Measure>,
    /// Subscribe its target topic.
    pub target: bool,
}

impl RobotProblem {
    /// Per robot, what the subscriptions need.
    pub fn inputs(&self) -> Vec<RobotInput> {
        self.robots
            .iter()
            .map(|r| RobotInput {
                mapping: r.measure.boxed_clone(),
                target: r.target.is_some(),
            })
            .collect()
    }
}

/// Subscribes the controller's inputs: per robot (`inputs`, in `roster` order) its pose (or
/// odometry) and target, and the event topics. Call from within the tokio runtime that is to
/// run them.
pub async fn subscribe_controller<B: Backend, P: TopicProvider>(
    node: &P,
    roster: &Arc<Roster>,
    inputs: Vec<RobotInput>,
    topics: &Topics,
    shared: &Arc<Shared>,
    requests: &RequestSender,
    log: &Log,
) -> Result<(), String> {
    if inputs.len() != roster.robots.len() || shared.len() != inputs.len() {
        return Err("one input and one slot per robot".into());
    }
    for (k, input) in inputs.into_iter().enumerate() {
        let name = roster.robots[k].clone();
        let (shared_m, log_m) = (Arc::clone(shared), log.clone());
        let mut mapping = input.mapping;
        let n = mapping.names().len().min(MAX_VALUES);
        let mut rejected = Reporter::default();
        let mut measured = move |input: Result<PoseInput, Rejected>, t: &str| {
            let slots = shared_m.agent(k);
            let mut values = [0.0; MAX_VALUES];
            let result = input.and_then(|i| {
                let resynced = mapping.measure(&i, &mut values[..n])?;
                Ok((i.stamp, resynced))
            });
            match result {
                Ok((stamp, resynced)) => {
                    slots.post_measurement(stamp, &values[..n], shared_m.now_ns());
                    if resynced {
                        let _ =
                            log_m.send(format!("{t}: stamps restarted, estimator resynchronised"));
                    }
                }
                Err(r) => {
                    slots.rejected.fetch_add(1, Ordering::Relaxed);
                    rejected.report(&log_m, || format!("{t}: pose rejected: {r}"));
                }
            }
        };
        if let Some(pattern) = &topics.odometry {
            let t = topic(pattern, &name);
            let sub = node
                .subscribe::<B::Odometry>(t.as_str())
                .await
                .map_err(|e| err(&t, e))?;
            let tt = t.clone();
            forward(sub, t, log.clone(), move |m| {
                let (p, tw) = B::odometry_in(&m);
                measured(p.input(Some(tw)), &tt);
            });
        } else {
            let t = topic(&topics.pose, &name);
            let sub = node
                .subscribe::<B::PoseStamped>(t.as_str())
                .await
                .map_err(|e| err(&t, e))?;
            let tt = t.clone();
            forward(sub, t, log.clone(), move |m| {
                measured(B::pose_in(&m).input(None), &tt)
            });
        }

        if !input.target {
            continue;
        }
        let t = topic(&topics.target, &name);
        let sub = node
            .subscribe::<B::PoseStamped>(t.as_str())
            .await
            .map_err(|e| err(&t, e))?;
        let (shared_t, log_t, tt) = (Arc::clone(shared), log.clone(), t.clone());
        let mut rejected = Reporter::default();
        let mut last = [f64::NAN; 4];
        forward(
            sub,
            t,
            log.clone(),
            move |m: B::PoseStamped| match B::pose_in(&m).target() {
                Ok((p, yaw)) => {
                    shared_t.agent(k).post_target(p, yaw);
                    // Reported when it changes (a trajectory streamed at the control rate
                    // would flood the log otherwise).
                    let now = [p[0], p[1], p[2], yaw];
                    if now
                        .iter()
                        .zip(&last)
                        .any(|(a, b)| b.is_nan() || (a - b).abs() >= 1e-3)
                    {
                        last = now;
                        let _ = log_t.send(format!(
                            "{tt}: target ({:.3}, {:.3}, {:.3}) yaw {yaw:.3}",
                            p[0], p[1], p[2]
                        ));
                    }
                }
                Err(r) => rejected.report(&log_t, || format!("{tt}: target rejected: {r}")),
            },
        );
    }

    let t = topics.own("event");
    let sub = node
        .subscribe::<B::Text>(t.as_str())
        .await
        .map_err(|e| err(&t, e))?;
    let (r, tx, log_e) = (Arc::clone(roster), requests.clone(), log.clone());
    forward(sub, t, log.clone(), move |m: B::Text| {
        let text = B::text_in(&m);
        match parse_command(&r, &text) {
            Ok(e) => {
                let _ = tx.send(e);
            }
            Err(why) => {
                let _ = log_e.send(format!("event refused: `{text}`: {why}"));
            }
        }
    });
    for (k, path) in roster.joinable.iter().enumerate() {
        let t = topics.own(&format!("active/{path}"));
        let sub = node
            .subscribe::<B::Bool>(t.as_str())
            .await
            .map_err(|e| err(&t, e))?;
        let (r, tx) = (Arc::clone(roster), requests.clone());
        forward(sub, t, log.clone(), move |m: B::Bool| {
            let _ = tx.send(bool_request(&r, k, B::bool_in(&m)));
        });
    }
    Ok(())
}

/// The controller's publishers.
pub struct ControllerPublishers<B: Backend, P: TopicProvider> {
    cmd_vel: Vec<P::Publisher<B::Twist>>,
    computation_time: P::Publisher<B::Float32>,
    status: P::Publisher<B::Text>,
    log: P::Publisher<B::Text>,
}

/// Advertises the controller's outputs.
pub async fn advertise_controller<B: Backend, P: TopicProvider>(
    node: &P,
    roster: &Roster,
    topics: &Topics,
) -> Result<ControllerPublishers<B, P>, String> {
    let mut cmd_vel = Vec::new();
    for a in &roster.robots {
        let t = topic(&topics.cmd_vel, a);
        cmd_vel.push(node.advertise(t.as_str()).await.map_err(|e| err(&t, e))?);
    }
    let own = |n: &str| topics.own(n);
    let (ct, st, lg) = (own("computation_time"), own("status"), own("log"));
    Ok(ControllerPublishers {
        cmd_vel,
        computation_time: node.advertise(ct.as_str()).await.map_err(|e| err(&ct, e))?,
        status: node.advertise(st.as_str()).await.map_err(|e| err(&st, e))?,
        log: node.advertise(lg.as_str()).await.map_err(|e| err(&lg, e))?,
    })
}

/// The status text of `/denmpc/status`: `key=value` pairs separated by spaces.
pub fn status_text(roster: &Roster, st: &Status, shared: &Shared) -> String {
    let rejected: Vec<String> = (0..shared.len())
        .filter_map(|k| {
            let n = shared.agent(k).rejected.load(Ordering::Relaxed);
            (n > 0).then(|| format!("{}:{n}", roster.robots[k]))
        })
        .collect();
    format!(
        "update={} t={:.3} status={} f={:.3e} g={:.3e} gmres={} time_ms={:.3} agents={} stale={} \
         timeout={} missing={} rejected={} events_applied={} events_refused={} overruns={} inits={}",
        st.update,
        st.t,
        st.outcome.map_or("idle", |o| o.name()),
        st.f_norm,
        st.g_norm,
        st.gmres_iterations,
        st.update_time * 1e3,
        roster.names(st.active),
        roster.names(st.stale),
        roster.names(st.timed_out),
        roster.names(st.missing),
        if rejected.is_empty() {
            "-".into()
        } else {
            rejected.join(",")
        },
        st.events_applied,
        st.events_refused,
        st.overruns,
        st.initializations,
    )
}

/// The publisher thread: woken by the control loop, publishes every robot's command (one zero
/// command when a robot leaves the problem, none while it is out), the computation time, the
/// status and the log lines (also printed on stderr); reports timeouts as they begin and end.
/// Returns when `stop` is set.
pub fn publish_controller<B: Backend, P: TopicProvider>(
    rt: tokio::runtime::Handle,
    pubs: ControllerPublishers<B, P>,
    roster: Arc<Roster>,
    shared: Arc<Shared>,
    log: mpsc::Receiver<String>,
    stop: Arc<AtomicBool>,
) {
    let n = roster.robots.len();
    let mut last_version = 0;
    let mut last_mode = vec![CommandMode::Inactive; n];
    let mut last_timed_out = 0u64;
    let mut lines: Vec<String> = Vec::new();
    loop {
        let stopping = stop.load(Ordering::Relaxed);
        std::thread::park_timeout(Duration::from_millis(100));
        lines.extend(log.try_iter());
        let status = shared.status().filter(|(_, v)| *v != last_version);
        rt.block_on(async {
            if let Some((st, v)) = status {
                last_version = v;
                for k in 0..n {
                    let Some((u, mode)) = shared.agent(k).command() else {
                        continue;
                    };
                    let leaving = mode == CommandMode::Inactive && last_mode[k] != mode;
                    if mode != CommandMode::Inactive || leaving {
                        let _ = pubs.cmd_vel[k].publish(&B::twist_out(u)).await;
                    }
                    last_mode[k] = mode;
                }
                let _ = pubs
                    .computation_time
                    .publish(&B::float32_out(st.update_time as f32))
                    .await;
                let text = status_text(&roster, &st, &shared);
                let _ = pubs.status.publish(&B::text_out(text)).await;
                let started = st.timed_out & !last_timed_out;
                let ended = last_timed_out & !st.timed_out & st.active;
                if started != 0 {
                    lines.push(format!(
                        "measurement timeout of {}: safe command (zero twist)",
                        roster.names(started)
                    ));
                }
                if ended != 0 {
                    lines.push(format!(
                        "measurements of {} back: control resumed",
                        roster.names(ended)
                    ));
                }
                last_timed_out = st.timed_out;
            }
            for line in lines.drain(..) {
                eprintln!("denmpc-ros: {line}");
                let _ = pubs.log.publish(&B::text_out(line)).await;
            }
        });
        if stopping {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every conversion a backend offers, out and back in: catches a field mapped to the
    /// wrong place (the ROS 1 odometry path is not exercised end to end in CI).
    fn round_trip<B: Backend>() {
        let stamp = Stamp::new(1_700_000_123, 456_789).unwrap();
        let (position, yaw, twist) = ([1.5, -2.25, 3.0], 2.5, [0.1, -0.2, 0.3, 0.0, 0.0, -0.4]);
        let pose = B::pose_in(&B::pose_out(stamp, "world", position, yaw));
        assert_eq!(pose.stamp, Some(stamp));
        assert_eq!(pose.position, position);
        assert!((pose.target().unwrap().1 - yaw).abs() < 1e-12);
        let (odom, body) = B::odometry_in(&B::odometry_out(
            stamp,
            "world",
            "uav/base_link",
            position,
            yaw,
            twist,
        ));
        assert_eq!(odom.stamp, Some(stamp));
        assert_eq!(odom.position, position);
        assert!((odom.target().unwrap().1 - yaw).abs() < 1e-12);
        assert_eq!(body, twist);
        assert_eq!(B::twist_in(&B::twist_out(twist)), twist);
        assert_eq!(B::text_in(&B::text_out("add uav3".into())), "add uav3");
    }

    /// A subscriber over a bounded broadcast queue, as roslibrust's ROS 1 subscriber is:
    /// messages a slow receiver missed are dropped and reported as an error.
    struct Lossy(tokio::sync::broadcast::Receiver<u64>);

    type Float32 = <ros1::Ros1 as Backend>::Float32;

    impl Subscribe<Float32> for Lossy {
        async fn next(&mut self) -> roslibrust::Result<Float32> {
            match self.0.recv().await {
                Ok(v) => Ok(ros1::Ros1::float32_out(v as f32)),
                Err(_) => Err(roslibrust::Error::Disconnected),
            }
        }
    }

    /// After an overflow the forwarder reads on at once and keeps up with a 1 kHz stream; it
    /// used to pause 50 ms after every error, overflow the 10-message queue again, and never
    /// deliver another message.
    #[test]
    fn a_lagged_subscription_recovers() {
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_time()
            .build()
            .unwrap();
        let (tx, rx) = tokio::sync::broadcast::channel::<u64>(10);
        let (log, log_rx) = mpsc::channel();
        let received = Arc::new(std::sync::atomic::AtomicU64::new(0));
        // A burst before the forwarder starts: its first read reports the overflow.
        for k in 0..25 {
            let _ = tx.send(k);
        }
        rt.block_on(async {
            let r = Arc::clone(&received);
            forward(Lossy(rx), "/counter".into(), log, move |_| {
                r.fetch_add(1, Ordering::Relaxed);
            });
            for k in 25..1025 {
                let _ = tx.send(k);
                tokio::time::sleep(Duration::from_millis(1)).await;
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        });
        let n = received.load(Ordering::Relaxed);
        let reports: Vec<String> = log_rx.try_iter().collect();
        assert!(!reports.is_empty(), "the overflow is reported");
        assert!(
            n >= 500,
            "{n} of 1010 retained messages delivered; log {reports:?}"
        );
    }

    #[test]
    fn pauses_only_after_repeated_errors() {
        assert_eq!(pause_after_errors(1), None);
        assert!(pause_after_errors(2).is_some());
    }

    #[test]
    fn ros1_conversions_round_trip() {
        round_trip::<ros1::Ros1>();
    }

    #[cfg(feature = "ros2")]
    #[test]
    fn ros2_conversions_round_trip() {
        round_trip::<ros2::Ros2>();
    }
}
