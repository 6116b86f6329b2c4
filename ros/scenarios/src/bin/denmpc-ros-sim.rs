//! `denmpc-ros-sim`: the simulated robots of a robot scenario on ROS topics: each agent's
//! model (from denmpc-problems) driven by its `cmd_vel`, publishing its pose
//! (`denmpc_ros::robot_sim`).

use std::process::ExitCode;
use std::sync::mpsc;

use clap::Parser;
use roslibrust::TopicProvider;

use denmpc_ros::node::{io_runtime, stop_on_signals};
use denmpc_ros::robot_sim::{self, SimConfig};
use denmpc_ros::transport::{self, Backend};
use denmpc_ros_scenarios::cli::{Common, Transport};
use denmpc_ros_scenarios::scenario::RobotScenario;

/// Simulated robots speaking the controller's topics.
#[derive(Parser, Debug)]
#[command(name = "denmpc-ros-sim", version)]
struct Cli {
    #[command(flatten)]
    common: Common,
    /// Simulation steps (and pose messages) per second.
    #[arg(long, default_value_t = 100.0)]
    rate: f64,
    /// Age [s] after which a command counts as absent (the robot hovers).
    #[arg(long, default_value_t = 0.5)]
    cmd_timeout: f64,
    /// Start poses `agent=x,y,z,yaw`, repeatable (default: the scenario's).
    #[arg(long)]
    start: Vec<String>,
    /// ROS node name.
    #[arg(long, default_value = "/denmpc_sim")]
    node_name: String,
}

fn run<B: Backend, P: TopicProvider>(
    rt: &tokio::runtime::Runtime,
    node: &P,
    cli: &Cli,
    scenario: &RobotScenario,
    stop: &std::sync::atomic::AtomicBool,
) -> Result<(), String> {
    let (log_tx, log_rx) = mpsc::channel::<String>();
    std::thread::spawn(move || {
        for line in log_rx {
            eprintln!("denmpc-ros-sim: {line}");
        }
    });
    let config = SimConfig {
        rate: cli.rate,
        cmd_timeout: cli.cmd_timeout,
        odometry: cli.common.odometry_topic.is_some(),
        ..SimConfig::default()
    };
    let names: Vec<&str> = scenario.agents.iter().map(|a| a.name()).collect();
    eprintln!(
        "denmpc-ros-sim: scenario {}, robots {}, {} Hz",
        scenario.id,
        names.join(","),
        cli.rate
    );
    robot_sim::run::<B, P>(
        rt,
        node,
        scenario.sim_robots()?,
        &cli.common.topics(),
        &config,
        &log_tx,
        stop,
        cli.common.duration()?,
    )
}

fn main_inner() -> Result<(), String> {
    let cli = Cli::parse();
    if cli.common.listed() {
        return Ok(());
    }
    if !(cli.rate.is_finite() && cli.rate > 0.0) {
        return Err(format!("--rate must be positive, got {}", cli.rate));
    }
    let mut scenario = cli.common.scenario()?;
    for s in &cli.start {
        let (name, pose) = s
            .split_once('=')
            .ok_or_else(|| format!("--start {s}: expected agent=x,y,z,yaw"))?;
        let v: Vec<f64> = pose
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| format!("--start {s}: {e}"))?;
        let k = scenario
            .agent_index(name)
            .ok_or_else(|| format!("--start {s}: unknown agent `{name}`"))?;
        scenario.agents[k].start = v
            .try_into()
            .map_err(|_| format!("--start {s}: four numbers x,y,z,yaw"))?;
    }
    let rt = io_runtime()?;
    let stop = stop_on_signals(&rt);
    match cli.common.transport {
        Transport::Ros1 => {
            let node = rt.block_on(transport::ros1::connect(
                &cli.common.master(),
                &cli.node_name,
            ))?;
            run::<transport::ros1::Ros1, _>(&rt, &node, &cli, &scenario, &stop)
        }
        #[cfg(feature = "ros2")]
        Transport::Ros2 => {
            let n = transport::ros2::connect(&rt, &cli.common.zenoh(), &cli.node_name)?;
            run::<transport::ros2::Ros2, _>(&rt, &n.node, &cli, &scenario, &stop)
        }
        #[cfg(not(feature = "ros2"))]
        Transport::Ros2 => Err("built without ROS 2: cargo build --features ros2".into()),
    }
}

fn main() -> ExitCode {
    match main_inner() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("denmpc-ros-sim: {e}");
            ExitCode::FAILURE
        }
    }
}
