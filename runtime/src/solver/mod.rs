//! Continuation NMPC solvers: CMSC/GMRES (multiple shooting, default) and C/GMRES (single
//! shooting), thesis §4.3.
//!
//! - [`Settings`]: the parameters (zeta, alpha, T_f, N, h, rtol, kmax, dt, shooting).
//! - [`Solver`]: zero-horizon initialisation, then one continuation step per control interval.
//! - [`gmres`]: the matrix-free GMRES it uses, usable on its own.
//!
//! Events: [`Solver::prepare_events`] and [`Solver::adopt_layout`] carry the solution of the
//! staying components over to a new layout.
//!
//! Architecture invariant: after [`Solver::new`] nothing allocates except
//! [`Solver::adopt_layout`] / [`Solver::carry_layout`] (structural events): every buffer,
//! including those of the GMRES workspace and of the Newton solve used for
//! (re-)initialisation, is sized from the [`crate::OcpDims`] and the settings.

mod condensing;
mod continuation;
mod events;
pub mod gmres;
mod init;
mod settings;

pub use condensing::Sweep;
pub(crate) use condensing::{StageFns, per_stage_cache, stage_cache, stage_cache_mut};
pub use continuation::{Failure, InitError, Solver, Status, UpdateError, UpdateInfo};
pub use events::{AdoptError, AdoptInfo, EventFallback, NewtonInfo, PreEventInfo};
pub use gmres::{Gmres, GmresError, GmresInfo, GmresParams, GmresStatus, LinearOperator};
pub use init::{InitInfo, InitialGuess};
pub use settings::{
    Derivatives, EventPolish, EventRestart, EventStart, Settings, SettingsError, Shooting, Warning,
};
