//! The denmpc problem DSL as procedural macros. Every macro is a three-line shell: parse,
//! expand with [`denmpc_dsl`], report errors as compile errors pointing at the offending token.
//! The language is documented in the `denmpc_dsl` crate.

use proc_macro::TokenStream;

/// Defines an agent: states, controls, parameters, dynamics, costs and constraints.
/// See the `denmpc_dsl` crate documentation for the language.
#[proc_macro]
pub fn agent(input: TokenStream) -> TokenStream {
    denmpc_dsl::expand(denmpc_dsl::Kind::Agent, input.into()).into()
}

/// Defines a constraint: extra costs and constraints on one agent, bound to it by state and
/// control names.
#[proc_macro]
pub fn constraint(input: TokenStream) -> TokenStream {
    denmpc_dsl::expand(denmpc_dsl::Kind::Constraint, input.into()).into()
}

/// Defines a coupling: costs and constraints over two agents `i` and `j`, bound by names.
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
