//! The denmpc problem language as procedural macros (each a three-line shell over
//! `denmpc-dsl`: parse, expand, report errors at the offending token). This page is the
//! language reference (`docs/language.md` in the source package).
#![doc = include_str!("../docs/language.md")]

use proc_macro::TokenStream;

/// Defines an agent: states, controls, parameters, dynamics, costs and constraints (see the
/// [crate documentation](crate) for the language).
#[proc_macro]
pub fn agent(input: TokenStream) -> TokenStream {
    denmpc_dsl::expand(denmpc_dsl::Kind::Agent, input.into()).into()
}

/// Defines a constraint: extra costs and constraints on one agent, bound to it by state and
/// control names (see the [crate documentation](crate)).
#[proc_macro]
pub fn constraint(input: TokenStream) -> TokenStream {
    denmpc_dsl::expand(denmpc_dsl::Kind::Constraint, input.into()).into()
}

/// Defines a coupling: costs and constraints over two agents `i` and `j`, bound by names (see
/// the [crate documentation](crate)).
#[proc_macro]
pub fn coupling(input: TokenStream) -> TokenStream {
    denmpc_dsl::expand(denmpc_dsl::Kind::Coupling, input.into()).into()
}

/// Defines a fixed composition: agents, constraints and couplings known at compile time, fused
/// into one `denmpc::Ocp` implementation with constant offsets (thesis §7.5.1). Its `modular()`
/// builds the equivalent run-time composition for comparison.
#[proc_macro]
pub fn ocp(input: TokenStream) -> TokenStream {
    denmpc_dsl::fixed::expand(input.into()).into()
}

// The rest of the user documentation: not part of this crate's API, included so that
// `cargo test --doc` compiles and runs every example in it (they need the macros and the
// runtime, which this crate has as a dev-dependency).
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
mod readme {}
#[cfg(doctest)]
#[doc = include_str!("../docs/solver.md")]
mod solver_guide {}
#[cfg(doctest)]
#[doc = include_str!("../docs/constraints.md")]
mod constraints_guide {}
#[cfg(doctest)]
#[doc = include_str!("../docs/composition.md")]
mod composition_guide {}
