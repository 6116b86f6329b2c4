//! Command-line options shared by `denmpc-ros` and `denmpc-ros-sim`.

use clap::{Args, ValueEnum};
use denmpc_ros::Topics;

use crate::scenario::{RobotScenario, SCENARIOS, build};

/// Which ROS.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Transport {
    /// ROS 1: XML-RPC to the master of `--master`, TCPROS to the peers.
    Ros1,
    /// ROS 2 over rmw_zenoh (needs the `ros2` cargo feature).
    Ros2,
}

/// Scenario, topics and transport.
#[derive(Args, Clone, Debug)]
pub struct Common {
    /// Robot scenario (see --list).
    #[arg(long, default_value = "pose-ardrone")]
    pub scenario: String,
    /// List the scenarios and exit.
    #[arg(long)]
    pub list: bool,
    /// Agent names, comma-separated, replacing the scenario's (same number or fewer).
    #[arg(long, value_delimiter = ',')]
    pub agents: Option<Vec<String>>,
    /// Agents in the problem from the start, comma-separated (default: the scenario's).
    #[arg(long, value_delimiter = ',')]
    pub active: Option<Vec<String>>,
    /// ROS version.
    #[arg(long, value_enum, default_value = "ros1")]
    pub transport: Transport,
    /// ROS 1 master URI (default: $ROS_MASTER_URI, else http://127.0.0.1:11311).
    #[arg(long)]
    pub master: Option<String>,
    /// ROS 2 (Zenoh): endpoint to connect to, repeatable (default: the router
    /// tcp/localhost:7447).
    #[arg(long)]
    pub zenoh_connect: Vec<String>,
    /// ROS 2 (Zenoh): endpoint to listen on, repeatable.
    #[arg(long)]
    pub zenoh_listen: Vec<String>,
    /// Pose input topic; `{agent}` is replaced by the agent name.
    #[arg(long, default_value = "/{agent}/pose")]
    pub pose_topic: String,
    /// Use nav_msgs/Odometry (pose and body twist) on this topic instead of the pose topic
    /// (controller); also publish odometry there (simulator).
    #[arg(long)]
    pub odometry_topic: Option<String>,
    /// Target pose topic.
    #[arg(long, default_value = "/{agent}/desiredpose")]
    pub target_topic: String,
    /// Velocity command topic.
    #[arg(long, default_value = "/{agent}/cmd_vel")]
    pub cmd_topic: String,
    /// Namespace of the controller's status, computation-time, log and event topics.
    #[arg(long, default_value = "/denmpc")]
    pub namespace: String,
    /// Stop after this many seconds (default: run until SIGINT or SIGTERM).
    #[arg(long)]
    pub duration: Option<f64>,
}

impl Common {
    /// Prints the scenarios if `--list` was given; returns whether it did.
    pub fn listed(&self) -> bool {
        if self.list {
            for (id, title) in SCENARIOS {
                println!("{id:16} {title}");
            }
        }
        self.list
    }

    /// The scenario.
    pub fn scenario(&self) -> Result<RobotScenario, String> {
        build(
            &self.scenario,
            self.agents.as_deref(),
            self.active.as_deref(),
        )
        .map_err(|e| e.to_string())
    }

    /// The topic names.
    pub fn topics(&self) -> Topics {
        Topics {
            pose: self.pose_topic.clone(),
            odometry: self.odometry_topic.clone(),
            target: self.target_topic.clone(),
            cmd_vel: self.cmd_topic.clone(),
            namespace: self.namespace.clone(),
        }
    }

    /// The ROS 1 master URI.
    pub fn master(&self) -> String {
        self.master
            .clone()
            .unwrap_or_else(denmpc_ros::node::master_uri)
    }

    /// `--duration` as a duration; an error if negative or not finite.
    pub fn duration(&self) -> Result<Option<std::time::Duration>, String> {
        self.duration
            .map(|d| {
                std::time::Duration::try_from_secs_f64(d).map_err(|e| format!("--duration: {e}"))
            })
            .transpose()
    }

    /// The Zenoh options.
    #[cfg(feature = "ros2")]
    pub fn zenoh(&self) -> denmpc_ros::transport::ros2::ZenohOptions {
        denmpc_ros::transport::ros2::ZenohOptions {
            connect: self.zenoh_connect.clone(),
            listen: self.zenoh_listen.clone(),
            domain_id: 0,
        }
    }
}
