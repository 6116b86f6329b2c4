//! Workspace-level tests of denmpc: checks that need more than one crate, or code compiled from
//! generated sources. The library itself is empty; see `tests/` (the test targets), `build.rs`
//! (which emits code with `denmpc-codegen` into `$OUT_DIR`) and `ui/` (DSL compile-fail cases).
