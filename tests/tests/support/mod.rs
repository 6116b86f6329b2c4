//! Shared by the workspace tests: the DSL sources of every component in `problems/`, test
//! randomness and the comparison of two compositions' outputs.
#![allow(dead_code)]

use denmpc_dsl::Kind;
use proc_macro2::TokenStream;

/// The problem sources that define components, embedded at compile time.
pub const SOURCES: [&str; 6] = [
    include_str!("../../../problems/src/models/physical.rs"),
    include_str!("../../../problems/src/models/hover.rs"),
    include_str!("../../../problems/src/terms/limits.rs"),
    include_str!("../../../problems/src/terms/potentials.rs"),
    include_str!("../../../problems/src/terms/couplings.rs"),
    include_str!("../../../problems/src/terms/manipulator.rs"),
];

/// The kind and macro input of the component called `name`.
pub fn component_source(name: &str) -> (Kind, TokenStream) {
    for src in SOURCES {
        let file = syn::parse_file(src).expect("problem sources parse");
        for item in file.items {
            let syn::Item::Macro(m) = item else { continue };
            let Some(kind) = Kind::of_macro(&m.mac.path) else {
                continue;
            };
            let def: denmpc_dsl::ast::ComponentDef =
                syn::parse2(m.mac.tokens.clone()).expect("component parses");
            if def.name == name {
                return (kind, m.mac.tokens);
            }
        }
    }
    panic!("component {name} not found in problems/");
}

/// The checked model of the component called `name`.
pub fn model(name: &str) -> denmpc_dsl::model::Model {
    let (kind, tokens) = component_source(name);
    denmpc_dsl::check_source(kind, &tokens.to_string()).expect("problem components are valid")
}

/// xorshift64: deterministic, dependency-free test randomness, uniform in [-1, 1).
pub struct Rng(pub u64);

impl Rng {
    pub fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
    pub fn vec(&mut self, n: usize) -> Vec<f64> {
        (0..n).map(|_| self.next()).collect()
    }
}

/// `a` and `b` (produced by the two sides `names`) agree to `rtol`, relative above 1 (`rtol`
/// 0: exactly).
pub fn assert_close(what: &str, names: [&str; 2], rtol: f64, a: &[f64], b: &[f64]) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        let tol = rtol * x.abs().max(y.abs()).max(1.0);
        assert!(
            (x - y).abs() <= tol,
            "{what}[{k}]: {} {x}, {} {y}",
            names[0],
            names[1]
        );
    }
}
