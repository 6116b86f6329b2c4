//! Running a controller node: [`run`] wires a [`RobotProblem`] to a ROS node (subscriptions,
//! publishers, the control loop on the calling thread) and returns when it stops;
//! [`run_ros1`] (and `run_ros2` with the `ros2` feature) also make the I/O runtime, connect
//! and stop on SIGINT or SIGTERM.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use roslibrust::TopicProvider;

use crate::command::requests;
use crate::controller::{Controller, ControllerConfig};
use crate::robot::RobotProblem;
use crate::shared::{Shared, Status};
use crate::transport::{self, Backend, Topics};

/// How a controller node runs.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NodeOptions {
    /// Topic names.
    pub topics: Topics,
    /// Measurement timeouts.
    pub controller: ControllerConfig,
    /// Stop after this long (`None`: until the stop flag is set).
    pub duration: Option<Duration>,
}

/// Runs `problem` on `node` until `stop` is set or the duration has passed; the control loop
/// runs on the calling thread, the subscriptions on `rt`, the publishers on a thread of
/// their own. Returns the last status (its counters cover the whole run).
pub fn run<B: Backend, P: TopicProvider + 'static>(
    rt: &tokio::runtime::Runtime,
    node: &P,
    problem: RobotProblem,
    options: &NodeOptions,
    stop: &Arc<AtomicBool>,
) -> Result<Status, String> {
    let roster = problem.roster();
    let inputs = problem.inputs();
    let shared = Arc::new(Shared::new(roster.robots.len()));
    let (requests_tx, requests_rx) = requests();
    let (log_tx, log_rx) = mpsc::channel();
    let mut controller = Controller::new(
        problem,
        Arc::clone(&shared),
        options.controller,
        requests_rx,
        Some(log_tx.clone()),
    )
    .map_err(|e| e.to_string())?;
    let pubs = rt.block_on(transport::advertise_controller::<B, P>(
        node,
        &roster,
        &options.topics,
    ))?;
    rt.block_on(transport::subscribe_controller::<B, P>(
        node,
        &roster,
        inputs,
        &options.topics,
        &shared,
        &requests_tx,
        &log_tx,
    ))?;
    drop(log_tx);
    let publisher = {
        let (h, r, sh, st) = (
            rt.handle().clone(),
            Arc::clone(&roster),
            Arc::clone(&shared),
            Arc::clone(stop),
        );
        std::thread::Builder::new()
            .name("denmpc-ros-publish".into())
            .spawn(move || transport::publish_controller::<B, P>(h, pubs, r, sh, log_rx, st))
            .map_err(|e| format!("starting the publisher thread: {e}"))?
    };
    shared.set_publisher(publisher.thread().clone());
    controller.run(stop, options.duration);
    stop.store(true, Ordering::Relaxed);
    publisher.thread().unpark();
    let _ = publisher.join();
    Ok(*controller.status())
}

/// A tokio runtime of two worker threads for the ROS I/O.
pub fn io_runtime() -> Result<tokio::runtime::Runtime, String> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .thread_name("denmpc-ros-io")
        .enable_all()
        .build()
        .map_err(|e| format!("starting the I/O runtime: {e}"))
}

/// A flag set on SIGINT or SIGTERM (so that nodes unregister from the master on exit).
pub fn stop_on_signals(rt: &tokio::runtime::Runtime) -> Arc<AtomicBool> {
    let stop = Arc::new(AtomicBool::new(false));
    let s = Arc::clone(&stop);
    rt.spawn(async move {
        let term = async {
            #[cfg(unix)]
            if let Ok(mut t) =
                tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
            {
                t.recv().await;
                return;
            }
            std::future::pending::<()>().await;
        };
        tokio::select! {
            _ = tokio::signal::ctrl_c() => {}
            () = term => {}
        }
        s.store(true, Ordering::Relaxed);
    });
    stop
}

/// [`run`] on ROS 1: connects to the master at `master_uri` as node `name` (e.g.
/// `/my_controller`), stops on SIGINT or SIGTERM.
pub fn run_ros1(
    problem: RobotProblem,
    master_uri: &str,
    name: &str,
    options: &NodeOptions,
) -> Result<Status, String> {
    let rt = io_runtime()?;
    let stop = stop_on_signals(&rt);
    let node = rt.block_on(transport::ros1::connect(master_uri, name))?;
    run::<transport::ros1::Ros1, _>(&rt, &node, problem, options, &stop)
}

/// [`run`] on ROS 2 over rmw_zenoh: node `name` on the Zenoh session of `zenoh`, stops on
/// SIGINT or SIGTERM.
#[cfg(feature = "ros2")]
pub fn run_ros2(
    problem: RobotProblem,
    zenoh: &transport::ros2::ZenohOptions,
    name: &str,
    options: &NodeOptions,
) -> Result<Status, String> {
    let rt = io_runtime()?;
    let stop = stop_on_signals(&rt);
    let n = transport::ros2::connect(&rt, zenoh, name)?;
    run::<transport::ros2::Ros2, _>(&rt, &n.node, problem, options, &stop)
}

/// The ROS 1 master URI of the environment: `$ROS_MASTER_URI`, else
/// `http://127.0.0.1:11311`.
pub fn master_uri() -> String {
    std::env::var("ROS_MASTER_URI").unwrap_or_else(|_| "http://127.0.0.1:11311".into())
}
