//! `denmpc-ros`: a robot scenario's controller on live ROS topics (see the README, "Running on
//! robots (ROS)"). The control loop runs on the main thread; the ROS I/O on a tokio runtime
//! and one publisher thread (`denmpc_ros::node::run`).

use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use clap::Parser;
use roslibrust::TopicProvider;

use denmpc_ros::node::{self, NodeOptions, io_runtime, stop_on_signals};
use denmpc_ros::transport::{self, Backend};
use denmpc_ros::{ControllerConfig, EstimatorConfig, RobotProblem};
use denmpc_ros_scenarios::cli::{Common, Transport};

/// Runs a denmpc controller against ROS topics.
#[derive(Parser, Debug)]
#[command(name = "denmpc-ros", version)]
struct Cli {
    #[command(flatten)]
    common: Common,
    /// Control interval [s] (default: the scenario's).
    #[arg(long)]
    dt: Option<f64>,
    /// Age [s] past which a measurement is flagged stale.
    #[arg(long, default_value_t = 0.1)]
    stale_after: f64,
    /// Age [s] past which an agent gets the safe command (zero velocity).
    #[arg(long, default_value_t = 0.5)]
    timeout: f64,
    /// Moving-average window N of the velocity estimate (3.47).
    #[arg(long, default_value_t = 10)]
    window: usize,
    /// Longest pose interval [s] over which a velocity is estimated.
    #[arg(long, default_value_t = 0.5)]
    max_gap: f64,
    /// ROS node name.
    #[arg(long, default_value = "/denmpc_controller")]
    node_name: String,
}

fn run<B: Backend, P: TopicProvider + 'static>(
    rt: &tokio::runtime::Runtime,
    node: &P,
    problem: RobotProblem,
    options: &NodeOptions,
    stop: &Arc<AtomicBool>,
) -> Result<(), String> {
    let st = node::run::<B, P>(rt, node, problem, options, stop)?;
    eprintln!(
        "denmpc-ros: stopped after {} updates ({} overruns, {} events applied, {} refused)",
        st.update, st.overruns, st.events_applied, st.events_refused
    );
    Ok(())
}

fn main_inner() -> Result<(), String> {
    let cli = Cli::parse();
    if cli.common.listed() {
        return Ok(());
    }
    let mut scenario = cli.common.scenario()?;
    if let Some(dt) = cli.dt {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(format!("--dt must be positive, got {dt}"));
        }
        scenario.settings.dt = dt;
    }
    let problem = scenario
        .problem(EstimatorConfig {
            window: cli.window,
            max_gap: cli.max_gap,
            ..EstimatorConfig::default()
        })
        .map_err(|e| e.to_string())?;
    let options = NodeOptions {
        topics: cli.common.topics(),
        controller: ControllerConfig {
            stale_after: cli.stale_after,
            timeout: cli.timeout,
        },
        duration: cli.common.duration()?,
    };
    let active: Vec<&str> = scenario
        .agents
        .iter()
        .filter(|a| a.active)
        .map(|a| a.name())
        .collect();
    eprintln!(
        "denmpc-ros: scenario {} ({}), active agents {}, control interval {} s",
        scenario.id,
        scenario.title,
        active.join(","),
        scenario.settings.dt
    );
    let rt = io_runtime()?;
    let stop = stop_on_signals(&rt);
    match cli.common.transport {
        Transport::Ros1 => {
            let master = cli.common.master();
            let node = rt.block_on(transport::ros1::connect(&master, &cli.node_name))?;
            run::<transport::ros1::Ros1, _>(&rt, &node, problem, &options, &stop)
        }
        #[cfg(feature = "ros2")]
        Transport::Ros2 => {
            let n = transport::ros2::connect(&rt, &cli.common.zenoh(), &cli.node_name)?;
            run::<transport::ros2::Ros2, _>(&rt, &n.node, problem, &options, &stop)
        }
        #[cfg(not(feature = "ros2"))]
        Transport::Ros2 => Err("built without ROS 2: cargo build --features ros2".into()),
    }
}

fn main() -> ExitCode {
    match main_inner() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("denmpc-ros: {e}");
            ExitCode::FAILURE
        }
    }
}
