//! denmpc runtime: composes a multi-agent optimal control problem from compiled components,
//! solves it every control interval with CMSC/GMRES (or C/GMRES), applies events while running,
//! and simulates plants. It never allocates, blocks or panics inside a control update.
//!
//! The method is that of J. Dentler's thesis (DENMPC, Univ. Luxembourg 2018), chapters 4 and 7;
//! the user guide (`docs/` in the repository: the solver and its settings, constraints,
//! composition and events) explains how to use it.
#![warn(missing_docs)]

pub mod alloc_counter;
pub mod closed_loop;
pub mod component;
pub mod compose;
pub mod event;
pub mod fixed;
pub mod inequality;
pub mod local;
pub mod num;
pub mod ocp;
pub mod seqlock;
pub mod sim;
pub mod solver;

pub use closed_loop::{ClosedLoop, LoopEvent};
pub use component::{Component, ComponentInfo, Kind};
pub use compose::{AddOptions, ComposeError, Composition, Handle, LayoutMap, ParamIndex};
pub use event::{ComponentRef, Event};
pub use ocp::{Focus, Ocp, OcpDims};
pub use sim::{Integrator, Plant};
pub use solver::{Settings, Shooting, Solver, Status, UpdateError, UpdateInfo};
