//! Distributed DENMPC: every agent runs its own CMSC/GMRES loop on its *local problem*
//! ([`denmpc::local`]), with its neighbours read from their predictions, and the agents
//! exchange those predictions.
//!
//! - [`problem`]: a multi-agent problem described once and built as the central composition
//!   or as any agent's local problem, with the same component names;
//! - [`fixed_time`]: the optimality conditions at a frozen time solved exactly by Newton, the
//!   reference for comparisons;
//! - [`jacobi`]: the exchange at a frozen time in one process (direct copies), compared with
//!   the central solution round by round;
//! - [`curvature`]: whether a central solution is a minimum or a saddle point of the cost,
//!   and the rates of the linearised exchange there;
//! - [`scenarios`]: the problems of the comparisons (runtime-formation, formation-modular,
//!   the scaling swarm);
//! - [`compare`]: closed loops central and distributed (direct copies) side by side;
//!   `threaded` (feature `zenoh`): the distributed one with an agent per thread, each with
//!   its own zenoh session (what `denmpc distributed` runs).
#![warn(missing_docs)]

pub mod agent;
pub mod compare;
pub mod curvature;
pub mod fixed_time;
pub mod handover;
pub mod jacobi;
pub mod membership;
#[cfg(feature = "zenoh")]
pub mod node;
pub mod payload;
pub mod problem;
pub mod scenarios;
#[cfg(feature = "zenoh")]
pub mod threaded;
#[cfg(feature = "zenoh")]
pub mod transport;

/// The user guide's page on running one's own robots distributed (`docs/distributed.md`),
/// included so that `cargo test --doc` compiles and runs its examples.
#[cfg(doctest)]
#[doc = include_str!("../docs/distributed.md")]
mod guide {}
