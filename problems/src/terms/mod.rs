//! Cost terms, potentials and constraints on one agent (thesis chapters 5 and 6), and couplings
//! between two agents (chapter 7). Each binds to any agent with the state and control names it
//! declares.

mod couplings;
mod limits;
mod manipulator;
mod potentials;

pub use couplings::{CameraFacing, CollisionAvoidancePair, FormationDistance, SensorConePair};
pub use couplings::{MaxDistancePair, MinDistancePair};
pub use limits::{InputLimitsAuxiliary, InputLimitsBarrier, InputLimitsSigmoid};
pub use manipulator::{ArmGeometry, EndEffectorTracking, HeadingToObject};
pub use manipulator::{end_effector_position, pitch_ik};
pub use potentials::{MaxDistance, MinDistance, ObstacleAvoidance, SensorCone};
pub use potentials::{sensor_frame, tracking_angle};
