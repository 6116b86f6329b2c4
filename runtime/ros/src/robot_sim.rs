//! The simulated robots of `denmpc-ros-sim`: one [`Plant`] per scenario agent (its model and
//! parameters from `denmpc-problems`, RK4), driven by the latest `cmd_vel`, publishing its
//! pose (and, if asked, odometry) with wall-clock stamps, as a motion-capture system and a
//! real vehicle would. Like the AR.Drone's own watchdog, a command older than
//! [`SimConfig::cmd_timeout`] is replaced by zero (hover).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use denmpc::sim::{Integrator, Plant};
use roslibrust::{Publish, TopicProvider};

use crate::scenario::{AgentSpec, RobotScenario};
use crate::seqlock::SeqLock;
use crate::stamp::Stamp;
use crate::transport::{Backend, Log, Topics, topic};

/// Simulation settings.
#[derive(Clone, Debug, PartialEq)]
pub struct SimConfig {
    /// Steps and pose messages per second.
    pub rate: f64,
    /// Age [s] after which a command counts as absent (zero).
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
    plant: Plant,
    position: [usize; 3],
    yaw: Option<usize>,
    direction: Option<(usize, usize)>,
    velocity: [Option<usize>; 4],
}

impl SimRobot {
    /// The robot of `spec` at its start pose (zero velocities).
    pub fn new(spec: &AgentSpec) -> Result<Self, String> {
        let component = (spec.model.make)();
        let states = component.info().sides[0].states;
        let at = |n: &str| states.iter().position(|s| *s == n);
        let [x, y, z, yaw] = spec.start;
        let mut x0 = vec![0.0; states.len()];
        for (name, v) in [
            ("x", x),
            ("y", y),
            ("z", z),
            ("yaw", yaw),
            ("ox", yaw.cos()),
            ("oy", yaw.sin()),
        ] {
            if let Some(k) = at(name) {
                x0[k] = v;
            }
        }
        let position = match (at("x"), at("y"), at("z")) {
            (Some(a), Some(b), Some(c)) => [a, b, c],
            _ => {
                return Err(format!(
                    "{}: the model has no position x, y, z",
                    spec.name()
                ));
            }
        };
        let direction = at("ox").zip(at("oy"));
        let mut plant = Plant::new(component, &x0)
            .and_then(|p| p.with_params(&spec.model.params))
            .map_err(|e| format!("{}: {e}", spec.name()))?
            .with_integrator(Integrator::Rk4);
        if direction.is_some() {
            plant = plant
                .normalize(&["ox", "oy"])
                .map_err(|e| format!("{}: {e}", spec.name()))?;
        }
        Ok(Self {
            plant,
            position,
            yaw: at("yaw"),
            direction,
            velocity: [at("vx"), at("vy"), at("vz"), at("wyaw")],
        })
    }

    /// Integrates over `[t, t + dt]` with the velocity references `u`; a non-finite command
    /// is refused and the robot stays as it is.
    pub fn step(&mut self, t: f64, u: [f64; 4], dt: f64) -> Result<(), String> {
        if !u.iter().all(|v| v.is_finite()) {
            return Err(format!("non-finite command {u:?}"));
        }
        self.plant.step(t, &u, dt).map_err(|e| e.to_string())
    }

    /// Position and yaw.
    pub fn pose(&self) -> ([f64; 3], f64) {
        let x = self.plant.state();
        let yaw = match (self.yaw, self.direction) {
            (Some(k), _) => x[k],
            (None, Some((a, b))) => x[b].atan2(x[a]),
            (None, None) => 0.0,
        };
        (self.position.map(|k| x[k]), yaw)
    }

    /// Body twist `(vx, vy, vz, yaw rate)`; zero where the model has no such state.
    pub fn twist(&self) -> [f64; 4] {
        let x = self.plant.state();
        self.velocity.map(|k| k.map_or(0.0, |k| x[k]))
    }
}

/// Runs the simulated robots of `scenario` until `stop` is set or `duration` has passed:
/// subscribes every agent's `cmd_vel`, steps the plants at [`SimConfig::rate`], publishes
/// the poses. Call from a plain thread; `rt` runs the subscriptions.
pub fn run<B: Backend, P: TopicProvider>(
    rt: &tokio::runtime::Runtime,
    node: &P,
    scenario: &RobotScenario,
    topics: &Topics,
    config: &SimConfig,
    log: &Log,
    stop: &AtomicBool,
    duration: Option<Duration>,
) -> Result<(), String> {
    let mut robots = scenario
        .agents
        .iter()
        .map(SimRobot::new)
        .collect::<Result<Vec<_>, _>>()?;
    let epoch = Instant::now();
    let ns = move || u64::try_from(epoch.elapsed().as_nanos()).unwrap_or(u64::MAX);
    // Per agent: the latest command [ux, uy, uz, uw, arrival in ns].
    let commands: Arc<Vec<SeqLock<5>>> =
        Arc::new(scenario.agents.iter().map(|_| SeqLock::new()).collect());
    let (poses, odometry) = rt.block_on(async {
        let mut poses = Vec::new();
        let mut odometry = Vec::new();
        for (k, a) in scenario.agents.iter().enumerate() {
            let t = topic(&topics.cmd_vel, a.name());
            let sub = node
                .subscribe::<B::Twist>(t.as_str())
                .await
                .map_err(|e| format!("{t}: {e}"))?;
            let cmds = Arc::clone(&commands);
            crate::transport::forward(sub, t, log.clone(), move |m: B::Twist| {
                let [a, b, c, d] = B::twist_in(&m);
                cmds[k].write_f64(&[a, b, c, d, ns() as f64]);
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
                Some((w, v)) if v > 0 && now.saturating_sub(w[4] as u64) <= timeout_ns => {
                    [w[0], w[1], w[2], w[3]]
                }
                _ => [0.0; 4],
            };
            if let Err(e) = robot.step(t, u, dt) {
                let _ = log.send(format!("{}: step refused: {e}", scenario.agents[i].name()));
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
                    let child = format!("{}/base_link", scenario.agents[i].name());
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::build;

    #[test]
    fn robots_start_at_their_pose_and_fly_their_commands() {
        let s = build("formation", None, None).unwrap();
        let mut r = SimRobot::new(&s.agents[2]).unwrap();
        assert_eq!(r.pose(), ([2.4, 1.0, 2.0], 0.0));
        for k in 0..100 {
            r.step(k as f64 * 0.01, [1.0, 0.0, 0.0, 0.0], 0.01).unwrap();
        }
        let (p, _) = r.pose();
        assert!(p[0] > 2.4 + 0.3, "{p:?}");
        assert!(r.twist()[0] > 0.5);
        let s = build("pose-ardrone", None, None).unwrap();
        let mut r = SimRobot::new(&s.agents[0]).unwrap();
        for k in 0..100 {
            r.step(k as f64 * 0.01, [0.0, 0.0, 0.0, 1.0], 0.01).unwrap();
        }
        assert!(r.pose().1 > 0.5);
        assert!(r.step(1.0, [f64::NAN; 4], 0.01).is_err());
    }
}
