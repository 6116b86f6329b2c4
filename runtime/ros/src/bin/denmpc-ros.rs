//! `denmpc-ros`: a robot scenario's controller on live ROS topics (see the README, "Running on
//! robots (ROS)"). The control loop runs on the main thread; the ROS I/O on a tokio runtime
//! and one publisher thread.

use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, mpsc};

use clap::Parser;
use roslibrust::TopicProvider;

use denmpc_ros::cli::{Common, Transport, io_runtime, stop_on_signals};
use denmpc_ros::controller::{Controller, ControllerConfig};
use denmpc_ros::estimator::EstimatorConfig;
use denmpc_ros::scenario::RobotScenario;
use denmpc_ros::shared::Shared;
use denmpc_ros::transport::{self, Backend, Topics};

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

struct Setup {
    scenario: Arc<RobotScenario>,
    topics: Topics,
    shared: Arc<Shared>,
    config: ControllerConfig,
    estimator: EstimatorConfig,
    duration: Option<std::time::Duration>,
}

fn run<B: Backend, P: TopicProvider + 'static>(
    rt: &tokio::runtime::Runtime,
    node: &P,
    s: Setup,
    stop: &Arc<AtomicBool>,
) -> Result<(), String> {
    let (events_tx, events_rx) = denmpc::event::channel();
    let (log_tx, log_rx) = mpsc::channel();
    let pubs = rt.block_on(transport::advertise_controller::<B, P>(
        node,
        &s.scenario,
        &s.topics,
    ))?;
    rt.block_on(transport::subscribe_controller::<B, P>(
        node,
        &s.scenario,
        &s.topics,
        &s.shared,
        &events_tx,
        s.estimator,
        &log_tx,
    ))?;
    let mut controller = Controller::new(
        Arc::clone(&s.scenario),
        Arc::clone(&s.shared),
        s.config,
        events_rx,
        Some(log_tx),
    )?;
    let publisher = {
        let (h, sc, sh, st) = (
            rt.handle().clone(),
            Arc::clone(&s.scenario),
            Arc::clone(&s.shared),
            Arc::clone(stop),
        );
        std::thread::Builder::new()
            .name("denmpc-ros-publish".into())
            .spawn(move || transport::publish_controller::<B, P>(h, pubs, sc, sh, log_rx, st))
            .map_err(|e| format!("starting the publisher thread: {e}"))?
    };
    s.shared.set_publisher(publisher.thread().clone());
    let active: Vec<&str> = s
        .scenario
        .agents
        .iter()
        .filter(|a| a.active)
        .map(|a| a.name())
        .collect();
    eprintln!(
        "denmpc-ros: scenario {} ({}), active agents {}, control interval {} s",
        s.scenario.id,
        s.scenario.title,
        active.join(","),
        s.scenario.settings.dt
    );
    controller.run(stop, s.duration);
    stop.store(true, Ordering::Relaxed);
    publisher.thread().unpark();
    let _ = publisher.join();
    let st = controller.status();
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
    let setup = Setup {
        shared: Arc::new(Shared::new(scenario.agents.len())),
        scenario: Arc::new(scenario),
        topics: cli.common.topics(),
        config: ControllerConfig {
            stale_after: cli.stale_after,
            timeout: cli.timeout,
        },
        estimator: EstimatorConfig {
            window: cli.window,
            max_gap: cli.max_gap,
            ..EstimatorConfig::default()
        },
        duration: cli.common.duration()?,
    };
    let rt = io_runtime()?;
    let stop = stop_on_signals(&rt);
    match cli.common.transport {
        Transport::Ros1 => {
            let master = cli.common.master();
            let node = rt.block_on(transport::ros1::connect(&master, &cli.node_name))?;
            run::<transport::ros1::Ros1, _>(&rt, &node, setup, &stop)
        }
        #[cfg(feature = "ros2")]
        Transport::Ros2 => {
            let n = transport::ros2::connect(&rt, &cli.common.zenoh(), &cli.node_name)?;
            run::<transport::ros2::Ros2, _>(&rt, &n.node, setup, &stop)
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
