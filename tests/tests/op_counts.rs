//! Operation counts of every function the DSL generates for the components of `problems/`
//! (`denmpc_dsl::expand::op_counts`, deterministic), snapshotted so that a change of any count
//! shows in review; the same table as
//! `cargo run -p denmpc-dsl --example op_counts -- problems/src/models/*.rs problems/src/terms/*.rs`
//! (zero rows left out here).

mod support;

use denmpc_dsl::Kind;

/// `support::SOURCES` and the cart-pole.
fn sources() -> Vec<&'static str> {
    let mut s = support::SOURCES.to_vec();
    s.push(include_str!("../../problems/src/models/cartpole.rs"));
    s
}

/// `(component, function, ops)` of every generated function with at least one operation.
fn rows() -> Vec<(String, String, usize)> {
    let mut rows = Vec::new();
    for src in sources() {
        let file = syn::parse_file(src).expect("problem sources parse");
        for item in file.items {
            let syn::Item::Macro(m) = item else { continue };
            let Some(kind) = Kind::of_macro(&m.mac.path) else {
                continue;
            };
            let model = denmpc_dsl::check_source(kind, &m.mac.tokens.to_string())
                .expect("problem components are valid");
            let name = denmpc_dsl::lower::ident_name(&model.name);
            for (f, c) in denmpc_dsl::expand::op_counts(model) {
                if c.total() > 0 {
                    rows.push((name.clone(), f, c.total()));
                }
            }
        }
    }
    rows
}

#[test]
fn op_count_table() {
    let rows = rows();
    let mut table = String::from("| component | function | ops |\n|---|---|---:|\n");
    for (c, f, n) in &rows {
        table.push_str(&format!("| {c} | {f} | {n} |\n"));
    }
    // The MUAV end-effector cost gradient ((6.8) with (6.10)): CasADi 3.8's reverse sweep of the
    // same function takes 202 operations; the constant factors folded in the reverse sweep bring
    // ours below it (227 before).
    let muav = rows
        .iter()
        .find(|(c, f, _)| c == "EndEffectorTracking" && f == "stage_cost_dx")
        .expect("EndEffectorTracking::stage_cost_dx");
    assert!(muav.2 <= 202, "{table}");
    insta::assert_snapshot!("op_count_table", table);
}
