//! The same problem on ROS 1 topics (`cargo run --release --features ros --bin unicycle-ros`):
//!
//! - `unicycle-ros controller [SECONDS]`: the controller: poses in on `/r1/pose`, `/r2/pose`
//!   (`geometry_msgs/PoseStamped`), commands out on `/r1/cmd_vel`, `/r2/cmd_vel`
//!   (`geometry_msgs/Twist`: `linear.x` = v, `angular.z` = w), targets in on
//!   `/r1/desiredpose`, `/r2/desiredpose`;
//! - `unicycle-ros sim [SECONDS]`: two simulated unicycles speaking those topics.
//!
//! Both use `$ROS_MASTER_URI` (default `http://127.0.0.1:11311`) and stop on Ctrl-C.

use std::sync::mpsc;
use std::time::Duration;

use denmpc::Plant;
use denmpc_ros::node::{self, NodeOptions};
use denmpc_ros::robot_sim::{self, SimConfig, SimRobot};
use denmpc_ros::transport::ros1::{self, Ros1};
use denmpc_ros::{MeasureExt, Robot, RobotProblem, Topics, TwistMap, VelocityEstimator};
use unicycle::{ROBOTS, Unicycle, problem, settings};

/// `v` drives forward, `w` turns.
fn twist() -> TwistMap {
    TwistMap::new().linear_x("v").angular_z("w")
}

fn controller(duration: Option<Duration>) -> Result<(), String> {
    let (ocp, _) = problem().map_err(|e| e.to_string())?;
    // Poses give x, y, yaw; the model calls its heading theta.
    let measure = || VelocityEstimator::default().renamed(&[("yaw", "theta")]);
    let robots = ROBOTS
        .iter()
        .map(|(name, _, _)| Robot::new(name, measure(), twist()))
        .collect();
    let problem = RobotProblem::new(ocp, settings(), robots);
    let options = NodeOptions {
        duration,
        ..NodeOptions::default()
    };
    let st = node::run_ros1(
        problem,
        &node::master_uri(),
        "/unicycle_controller",
        &options,
    )?;
    eprintln!(
        "stopped after {} updates ({} overruns)",
        st.update, st.overruns
    );
    Ok(())
}

fn sim(duration: Option<Duration>) -> Result<(), String> {
    let robots = ROBOTS
        .iter()
        .map(|(name, start, _)| {
            let plant = Plant::new(Box::new(Unicycle), start).map_err(|e| e.to_string())?;
            SimRobot::new(name, plant, &twist(), &[("yaw", "theta")])
        })
        .collect::<Result<Vec<_>, _>>()?;
    let rt = node::io_runtime()?;
    let stop = node::stop_on_signals(&rt);
    let n = rt.block_on(ros1::connect(&node::master_uri(), "/unicycle_sim"))?;
    let (log, lines) = mpsc::channel::<String>();
    std::thread::spawn(move || lines.iter().for_each(|l| eprintln!("sim: {l}")));
    let config = SimConfig::default();
    robot_sim::run::<Ros1, _>(
        &rt,
        &n,
        robots,
        &Topics::default(),
        &config,
        &log,
        &stop,
        duration,
    )
}

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let duration = match args.get(1) {
        Some(s) => Some(Duration::from_secs_f64(
            s.parse().map_err(|_| "SECONDS: a number")?,
        )),
        None => None,
    };
    match args.first().map(String::as_str) {
        Some("controller") => controller(duration),
        Some("sim") => sim(duration),
        _ => Err("usage: unicycle-ros controller|sim [SECONDS]".into()),
    }
}
