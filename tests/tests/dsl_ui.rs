//! Compile-fail tests of the DSL: one mistake per file under `tests/ui/<category>/`, each with
//! the exact compiler output in its `.stderr`. Refresh after an intended change of a message
//! with `TRYBUILD=overwrite cargo test -p denmpc-tests --test dsl_ui`, then review the diff.

#[test]
fn dsl_mistakes_are_compile_errors_at_the_offending_token() {
    let t = trybuild::TestCases::new();
    t.compile_fail("ui/*/*.rs");
}
