//! The in-house symbolic engine of denmpc.
//!
//! It turns the expressions of an optimal control problem into fast, allocation-free,
//! trustworthy Rust for the atomic functions of the thesis's Table 7.1:
//!
//! 1. [`graph`]: an expression DAG in an arena with hash-consing (equal subexpressions are one
//!    node), variables grouped in named vectors.
//! 2. [`build`]: canonicalising simplification while building (constant folding, identities,
//!    merged coefficients and powers), deterministic.
//! 3. [`diff`]: reverse-mode differentiation (gradients and transposed Jacobian products
//!    `(df/dx)^T lambda` as the gradient of `lambda^T f`), forward mode for directional
//!    derivatives, safe derivatives at non-smooth points.
//! 4. [`emit`]: scheduling (dead-code elimination, shared temporaries across all outputs of a
//!    function) and emission of straight-line Rust, with operation counts.
//! 5. [`share`]: values one function computes and another evaluated at the same inputs reads
//!    back instead of recomputing them (an agent's dynamics and its stage kernel).
//! 6. [`eval`]: a reference interpreter, generic over the number type, for tests and oracles.
//!
//! Architecture invariant: this crate knows nothing of the DSL syntax; it is driven through
//! [`Graph`] by `denmpc-dsl` (and by tests). Nothing here is linked into a controller.
//!
//! ```
//! use denmpc_codegen::{Function, Graph};
//!
//! let mut g = Graph::new();
//! let x = g.vector("x", 2);
//! let (x0, x1) = (g.var(x, 0), g.var(x, 1));
//! let s = g.sin(x0);
//! let f = g.mul(s, x1); // f = sin(x0) x1
//! let grad = g.gradient(f, &[x0, x1]);
//! assert_eq!(g.sexpr(grad[0]).to_string(), "(* x[1] (cos x[0]))");
//! let func = Function::new("grad_f", &[x]).output("out", grad);
//! let code = denmpc_codegen::pretty(g.emit_function(&func).unwrap());
//! assert!(code.contains("out[0] = x[1] * x[0].cos();"));
//! ```
#![warn(missing_docs)]

pub mod build;
pub mod diff;
pub mod emit;
pub mod eval;
pub mod graph;
pub mod share;

pub use emit::{EmitError, Function, OpCounts, Output, pretty};
pub use eval::Number;
pub use graph::{Func, Graph, Id, Node, Var, VectorId};
pub use share::Shared;
