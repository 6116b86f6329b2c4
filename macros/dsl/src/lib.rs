//! The denmpc problem DSL: parsing ([`ast`]), validation and lowering into the symbolic engine
//! ([`model`], [`lower`]) and expansion into Rust items ([`expand`](mod@expand)). The proc-macro crate
//! `denmpc-macros` is a thin shell over [`expand()`]; the `generated/` refresher and the unit
//! tests call it directly.
//!
//! The language reference is the crate documentation of `denmpc-macros` (`docs/language.md`).
#![warn(missing_docs)]

pub mod ast;
pub mod expand;
pub mod fixed;
pub mod lower;
pub mod model;
mod stage;

pub use model::Kind;
use proc_macro2::TokenStream;
use quote::quote;

/// Parses, checks and expands one component definition. Errors become `compile_error!`s at the
/// offending tokens, followed by a stub: the type with the interface its declarations describe
/// ([`model::check`], [`model::Model::zeroed`]), so that a mistake gives one error and the rest
/// of the program, which uses the type, none. After a syntax error only the syntax errors are reported: the items that
/// did not parse are missing, and what the checks would say about that is no mistake of its
/// own.
pub fn expand(kind: Kind, input: TokenStream) -> TokenStream {
    let parsed = syn::parse::Parser::parse2(ast::parse_recovering, input.clone());
    let (def, syntax) = match parsed {
        Ok(d) => d,
        Err(e) => return name_construct(kind, input, e).to_compile_error(),
    };
    let mut errors = lower::Errors::default();
    let model = model::check(kind, &def, &mut errors);
    let err = match syntax {
        Some(e) => Some(name_construct(kind, input, e)),
        None => errors.into_error(),
    };
    match err {
        None => expand::expand(model),
        Some(e) => {
            let (e, items) = (e.to_compile_error(), expand::expand(model.zeroed()));
            quote!(#e #items)
        }
    }
}

/// Prefixes syntax errors with the construct (`agent `Robot`: ..`) when the header parses.
fn name_construct(kind: Kind, input: TokenStream, e: syn::Error) -> syn::Error {
    let header = |s: syn::parse::ParseStream| -> syn::Result<syn::Ident> {
        s.call(syn::Attribute::parse_outer)?;
        s.parse::<syn::Visibility>()?;
        s.parse::<syn::Token![struct]>()?;
        let name = s.parse()?;
        s.parse::<proc_macro2::TokenStream>()?;
        Ok(name)
    };
    let Ok(name) = syn::parse::Parser::parse2(header, input) else {
        return e;
    };
    let mut out: Option<syn::Error> = None;
    for err in e {
        let prefixed = syn::Error::new(err.span(), format!("{} `{name}`: {err}", kind.word()));
        match &mut out {
            Some(o) => o.combine(prefixed),
            None => out = Some(prefixed),
        }
    }
    out.unwrap_or_else(|| syn::Error::new(proc_macro2::Span::call_site(), "invalid input"))
}

/// Checks a component definition given as source text and returns its error messages (empty
/// when valid). For unit tests of the language without a compiler.
pub fn check_source(kind: Kind, source: &str) -> Result<model::Model, Vec<String>> {
    let def: ast::ComponentDef = syn::parse_str(source).map_err(|e| vec![e.to_string()])?;
    let mut errors = lower::Errors::default();
    let model = model::check(kind, &def, &mut errors);
    if errors.is_empty() {
        Ok(model)
    } else {
        Err(errors.messages())
    }
}

/// Expands every DSL macro invocation at the top level of a Rust source file (`agent!`,
/// `constraint!`, `coupling!` by the last segment of their path) and returns the formatted
/// expansion, for the committed `generated/` files.
pub fn expand_file(source: &str) -> syn::Result<String> {
    let file = syn::parse_file(source)?;
    let mut out = TokenStream::new();
    for item in &file.items {
        let syn::Item::Macro(m) = item else { continue };
        if let Some(kind) = Kind::of_macro(&m.mac.path) {
            out.extend(expand(kind, m.mac.tokens.clone()));
        } else if m.mac.path.segments.last().is_some_and(|s| s.ident == "ocp") {
            out.extend(fixed::expand(m.mac.tokens.clone()));
        }
    }
    Ok(denmpc_codegen::pretty(out))
}
