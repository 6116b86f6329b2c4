//! Prediction models of thesis chapter 3.

pub mod hmdv;
