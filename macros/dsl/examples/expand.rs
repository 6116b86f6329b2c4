//! Prints the formatted expansion of the DSL components in a source file, e.g.
//! `cargo run -p denmpc-dsl --example expand -- problems/src/models/hover.rs`.

fn main() {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: expand <file.rs>");
        std::process::exit(2);
    };
    let source = match std::fs::read_to_string(&path) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("cannot read {path}: {e}");
            std::process::exit(1);
        }
    };
    match denmpc_dsl::expand_file(&source) {
        Ok(code) => println!("{code}"),
        Err(e) => {
            eprintln!("{path}: {e}");
            std::process::exit(1);
        }
    }
}
