//! What the `denmpc` command reports beyond the generic report of every closed loop (which is
//! [`denmpc_report`]): the scenario's summary and check text ([`summary`]), its derived series
//! as CSV files ([`csv`]) and plots ([`plot`]), and the benchmark measurements with their
//! table or JSON lines ([`mod@bench`]).
//!
//! The binary (`src/bin/denmpc.rs`) only parses arguments and calls into this module, so that
//! everything it prints or writes can be reused and tested as a library.

pub mod bench;
pub mod csv;
pub mod events;
pub mod fd_accuracy;
pub mod glue;
pub mod plot;
pub mod summary;

pub use denmpc_report::{file_stem, stats, unique_stem};
