//! The thesis's robot scenarios on the robot interface `denmpc-ros`: the models and terms of
//! `denmpc-problems` with the thesis's parametrisations, as [`denmpc_ros::RobotProblem`]s and
//! simulated robots, and the two processes built on them: `denmpc-ros` (the controller) and
//! `denmpc-ros-sim` (simulated robots on the same topics).
#![warn(missing_docs)]

pub mod cli;
pub mod scenario;
