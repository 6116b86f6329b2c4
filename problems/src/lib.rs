//! The thesis's models, cost terms, couplings and scenarios, written in the denmpc DSL.
#![warn(missing_docs)]

pub mod fixed;
pub mod models;
pub mod report;
pub mod scenarios;
pub mod terms;
