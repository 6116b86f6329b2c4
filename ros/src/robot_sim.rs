//! Simulated robots: one [`Plant`] per robot (your agent's model, or the scenarios' from
//! `denmpc-problems`), driven by the latest `cmd_vel` (the robot's [`TwistMap`] read the other
//! way round: each mapped control gets its twist field, the others zero), publishing its pose
//! (and, if asked, odometry) with wall-clock stamps, as a motion-capture system and a real
//! vehicle would. Like the AR.Drone's own watchdog, a command older than
//! [`SimConfig::cmd_timeout`] is replaced by zero.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use denmpc::ComponentInfo;
use denmpc::sim::Plant;
use roslibrust::{Publish, TopicProvider};

use crate::robot::{TWIST_FIELDS, TwistMap};
use crate::seqlock::SeqLock;
use crate::stamp::Stamp;
use crate::transport::{Backend, Log, Topics, topic};
/// Simulation settings.
#[derive(Clone, Debug, PartialEq)]
pub struct SimConfig {
    /// Steps and pose messages per second.
    pub rate: f64,
    /// Age (s) after which a command counts as absent (zero).
    pub cmd_timeout: f64,
    /// Publish `nav_msgs/Odometry` on [`Topics::odometry`] too.
    pub odometry: bool,
    /// `header.frame_id` of the poses.
    pub frame: String,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            rate: 100.0,
            cmd_timeout: 0.5,
            odometry: false,
            frame: "world".into(),
        }
    }
}

/// One simulated robot.
#[derive(Debug)]
pub struct SimRobot {
    name: String,
    plant: Plant,
    position: [Option<usize>; 3],
    yaw: Option<usize>,
    direction: Option<(usize, usize)>,
    /// Plant states giving the odometry twist: `vx, vy, vz` and the yaw rate `wyaw`.
    velocity: [Option<usize>; 4],
    /// Per twist field the plant's control it drives.
    controls: [Option<usize>; 6],
    u: Vec<f64>,
}

/// The pose quantities a simulated robot reads from its plant, by their standard names.
const POSE_NAMES: [&str; 10] = ["x", "y", "z", "yaw", "ox", "oy", "vx", "vy", "vz", "wyaw"];

fn model_name<'a>(standard: &'a str, names: &[(&'a str, &'a str)]) -> &'a str {
    names
        .iter()
        .find(|(s, _)| *s == standard)
        .map_or(standard, |(_, m)| m)
}

/// A model's state with the pose `x, y, z, yaw` set (the yaw also as the direction vector
/// `ox, oy` if the model has one), everything else zero. `names` renames the standard
/// quantities to the model's states: `(standard, model)` pairs such as `("yaw", "theta")`.
pub fn start_state(info: &ComponentInfo, pose: [f64; 4], names: &[(&str, &str)]) -> Vec<f64> {
    let states = info.sides[0].states;
    let [x, y, z, yaw] = pose;
    let mut x0 = vec![0.0; states.len()];
    for (n, v) in [
        ("x", x),
        ("y", y),
        ("z", z),
        ("yaw", yaw),
        ("ox", yaw.cos()),
        ("oy", yaw.sin()),
    ] {
        let n = model_name(n, names);
        if let Some(k) = states.iter().position(|s| *s == n) {
            x0[k] = v;
        }
    }
    x0
}

impl SimRobot {
    /// Robot `name`: `plant`, driven by the twist fields of `command`. Its pose is read from
    /// the plant's states `x`, `y` (required), `z` (zero if absent) and `yaw` or the direction
    /// vector `ox, oy`; the odometry twist from `vx, vy, vz, wyaw` (zero where absent).
    /// `names` renames these standard quantities to the model's states, as
    /// [`crate::measure::MeasureExt::renamed`] does for the controller's mapping.
    pub fn new(
        name: &str,
        plant: Plant,
        command: &TwistMap,
        names: &[(&str, &str)],
    ) -> Result<Self, String> {
        let info = plant.info();
        let states = info.sides[0].states;
        let controls = info.sides[0].controls;
        let at = |n: &str| {
            let n = model_name(n, names);
            states.iter().position(|s| *s == n)
        };
        let [x, y, z, yaw, ox, oy, vx, vy, vz, wyaw] = POSE_NAMES.map(at);
        if x.is_none() || y.is_none() {
            return Err(format!(
                "{name}: the model {} has no position states `{}`, `{}` (states: {})",
                info.name,
                model_name("x", names),
                model_name("y", names),
                states.join(", ")
            ));
        }
        let mut driven = [None; 6];
        for (k, c) in command.fields.iter().enumerate() {
            if let Some(c) = c {
                driven[k] = Some(controls.iter().position(|n| n == c).ok_or_else(|| {
                    format!(
                        "{name}: {}: the model {} has no control `{c}`",
                        TWIST_FIELDS[k], info.name
                    )
                })?);
            }
        }
        Ok(Self {
            name: name.to_owned(),
            u: vec![0.0; controls.len()],
            plant,
            position: [x, y, z],
            yaw,
            direction: ox.zip(oy),
            velocity: [vx, vy, vz, wyaw],
            controls: driven,
        })
    }

    /// Its name (`{agent}` in the topics).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The plant.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// Integrates over `[t, t + dt]` with the command `twist` (fields in [`TWIST_FIELDS`]
    /// order); a non-finite command is refused and the robot stays as it is.
    pub fn step(&mut self, t: f64, twist: [f64; 6], dt: f64) -> Result<(), String> {
        if !twist.iter().all(|v| v.is_finite()) {
            return Err(format!("non-finite command {twist:?}"));
        }
        self.u.fill(0.0);
        for (v, c) in twist.iter().zip(&self.controls) {
            if let Some(c) = c {
                self.u[*c] = *v;
            }
        }
        self.plant.step(t, &self.u, dt).map_err(|e| e.to_string())
    }

    /// Position and yaw.
    pub fn pose(&self) -> ([f64; 3], f64) {
        let x = self.plant.state();
        let yaw = match (self.yaw, self.direction) {
            (Some(k), _) => x[k],
            (None, Some((a, b))) => x[b].atan2(x[a]),
            (None, None) => 0.0,
        };
        (self.position.map(|k| k.map_or(0.0, |k| x[k])), yaw)
    }

    /// Body twist `(vx, vy, vz, 0, 0, yaw rate)`; zero where the model has no such state.
    pub fn twist(&self) -> [f64; 6] {
        let x = self.plant.state();
        let [a, b, c, d] = self.velocity.map(|k| k.map_or(0.0, |k| x[k]));
        [a, b, c, 0.0, 0.0, d]
    }
}

/// Runs the simulated `robots` until `stop` is set or `duration` has passed:
/// subscribes every agent's `cmd_vel`, steps the plants at [`SimConfig::rate`], publishes
/// the poses. Call from a plain thread; `rt` runs the subscriptions.
pub fn run<B: Backend, P: TopicProvider>(
    rt: &tokio::runtime::Runtime,
    node: &P,
    mut robots: Vec<SimRobot>,
    topics: &Topics,
    config: &SimConfig,
    log: &Log,
    stop: &AtomicBool,
    duration: Option<Duration>,
) -> Result<(), String> {
    let epoch = Instant::now();
    let ns = move || u64::try_from(epoch.elapsed().as_nanos()).unwrap_or(u64::MAX);
    // Per robot: the latest command [twist (6), arrival in ns].
    let commands: Arc<Vec<SeqLock<7>>> = Arc::new(robots.iter().map(|_| SeqLock::new()).collect());
    let (poses, odometry) = rt.block_on(async {
        let mut poses = Vec::new();
        let mut odometry = Vec::new();
        for (k, a) in robots.iter().enumerate() {
            let t = topic(&topics.cmd_vel, a.name());
            let sub = node
                .subscribe::<B::Twist>(t.as_str())
                .await
                .map_err(|e| format!("{t}: {e}"))?;
            let cmds = Arc::clone(&commands);
            crate::transport::forward(sub, t, log.clone(), move |m: B::Twist| {
                let mut w = [0.0; 7];
                w[..6].copy_from_slice(&B::twist_in(&m));
                w[6] = ns() as f64;
                cmds[k].write_f64(&w);
            });
            let t = topic(&topics.pose, a.name());
            poses.push(
                node.advertise::<B::PoseStamped>(t.as_str())
                    .await
                    .map_err(|e| format!("{t}: {e}"))?,
            );
            if config.odometry {
                let pattern = topics.odometry.as_deref().unwrap_or("/{agent}/odom");
                let t = topic(pattern, a.name());
                odometry.push(
                    node.advertise::<B::Odometry>(t.as_str())
                        .await
                        .map_err(|e| format!("{t}: {e}"))?,
                );
            }
        }
        Ok::<_, String>((poses, odometry))
    })?;

    let dt = 1.0 / config.rate;
    let period = Duration::from_secs_f64(dt);
    let timeout_ns = (config.cmd_timeout * 1e9) as u64;
    let start = Instant::now();
    let mut next = start;
    let mut k = 0u64;
    while !stop.load(Ordering::Relaxed) && duration.is_none_or(|d| start.elapsed() < d) {
        let t = k as f64 * dt;
        let now = ns();
        for (i, robot) in robots.iter_mut().enumerate() {
            let u = match commands[i].read_f64(16) {
                Some((w, v)) if v > 0 && now.saturating_sub(w[6] as u64) <= timeout_ns => {
                    [w[0], w[1], w[2], w[3], w[4], w[5]]
                }
                _ => [0.0; 6],
            };
            if let Err(e) = robot.step(t, u, dt) {
                let _ = log.send(format!("{}: step refused: {e}", robot.name()));
            }
        }
        let stamp = Stamp::now();
        rt.block_on(async {
            for (i, robot) in robots.iter().enumerate() {
                let (p, yaw) = robot.pose();
                let _ = poses[i]
                    .publish(&B::pose_out(stamp, &config.frame, p, yaw))
                    .await;
                if let Some(o) = odometry.get(i) {
                    let child = format!("{}/base_link", robot.name());
                    let m = B::odometry_out(stamp, &config.frame, &child, p, yaw, robot.twist());
                    let _ = o.publish(&m).await;
                }
            }
        });
        k += 1;
        next += period;
        let after = Instant::now();
        if after < next {
            std::thread::sleep(next - after);
        } else {
            next = after;
        }
    }
    Ok(())
}
