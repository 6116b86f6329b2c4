//! Prints the operation counts of every function the DSL generates for the components defined
//! in the given source files (`agent!`, `constraint!`, `coupling!` items), as a Markdown table:
//! `cargo run -p denmpc-dsl --example op_counts -- problems/src/models/*.rs problems/src/terms/*.rs`.
//!
//! The counts are those of `denmpc_codegen::Graph::op_counts` (each scheduled operation once,
//! `powi` as its square-and-multiply chain), deterministic: no timing.

use denmpc_dsl::Kind;

fn main() {
    let paths: Vec<String> = std::env::args().skip(1).collect();
    if paths.is_empty() {
        eprintln!("usage: op_counts <file.rs>...");
        std::process::exit(2);
    }
    println!("| component | function | ops | add | mul | div | neg | transc | other |");
    println!("|---|---|---:|---:|---:|---:|---:|---:|---:|");
    for path in paths {
        let source = std::fs::read_to_string(&path).unwrap_or_else(|e| {
            eprintln!("cannot read {path}: {e}");
            std::process::exit(1);
        });
        let file = syn::parse_file(&source).unwrap_or_else(|e| {
            eprintln!("{path}: {e}");
            std::process::exit(1);
        });
        for item in file.items {
            let syn::Item::Macro(m) = item else { continue };
            let Some(kind) = Kind::of_macro(&m.mac.path) else {
                continue;
            };
            let model = match denmpc_dsl::check_source(kind, &m.mac.tokens.to_string()) {
                Ok(model) => model,
                Err(errors) => {
                    eprintln!("{path}: {}", errors.join("; "));
                    std::process::exit(1);
                }
            };
            let name = denmpc_dsl::lower::ident_name(&model.name);
            for (f, c) in denmpc_dsl::expand::op_counts(model) {
                println!(
                    "| {name} | {f} | {} | {} | {} | {} | {} | {} | {} |",
                    c.total(),
                    c.add,
                    c.mul,
                    c.div,
                    c.neg,
                    c.transcendental,
                    c.other
                );
            }
        }
    }
}
