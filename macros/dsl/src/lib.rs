//! The denmpc problem DSL: parsing ([`ast`]), validation and lowering into the symbolic engine
//! ([`model`], [`lower`]) and expansion into Rust items ([`expand`]). The proc-macro crate
//! `denmpc-macros` is a thin shell over [`expand()`]; the `generated/` refresher and the unit
//! tests call it directly.
//!
//! # The language
//!
//! One macro invocation defines one component, a unit struct implementing
//! `denmpc::component::Component`:
//!
//! ```text
//! denmpc_macros::agent! {
//!     /// Hover model with direction vector (3.40), AR.Drone 2.0 parameters (3.49).
//!     pub struct Hmdv {
//!         state x, y, z, ox, oy, vx, vy, vz, wpsi;
//!         control ux, uy, uz, uw;
//!         param ax = -0.6, bx = 1.2, ay = -0.6, by = 1.2, az = -1.9, bz = 2.1,
//!               apsi = -5, bpsi = 9;
//!         param q = [1, 1, 1, 1, 1, 0, 0, 0, 0], r = [1, 1, 1, 1];
//!         param x_des = [0, 0, 0, 1, 0, 0, 0, 0, 0], u_des = [0; 4];
//!         dynamics {
//!             x = vx * ox - vy * oy,   y = vx * oy + vy * ox,   z = vz,
//!             ox = -oy * wpsi,         oy = ox * wpsi,
//!             vx = ax * vx + bx * ux,  vy = ay * vy + by * uy,
//!             vz = az * vz + bz * uz,  wpsi = apsi * wpsi + bpsi * uw,
//!         }
//!         stage_cost = quad(states - x_des, q) + quad(controls - u_des, r);
//!         inequality input_limits: controls * controls <= 1, barrier(weight = 1e-3);
//!     }
//! }
//! ```
//!
//! - `state`, `control`: named scalars; `states`, `controls` are the whole vectors; `t` is time.
//! - `param name = default`: a runtime parameter (scalar or vector, by its default), changeable
//!   by events without recompiling.
//! - `let name = expr;` binds an intermediate value (scalar, vector `[a, b]`, matrix
//!   `[[a, b], [c, d]]`) or a function `let rot = |a| [[cos(a), -sin(a)], [sin(a), cos(a)]];`.
//! - `dynamics { state = expr, .. }` (one equation per state) or `dynamics = [..];`.
//! - `stage_cost = expr;` (may repeat: terms add up), `final_cost = expr;` (states only).
//! - `equality name: a == b;`, `inequality name: a <= b, method(options);` where method is
//!   `barrier(weight, delta)`, `auxiliary(reward, nu_min)` or `sigmoid(kappa_h, kappa_a)`; the
//!   options become parameters `name.option`.
//! - Operators `+ - * /` act on scalars, elementwise on vectors (with scalar broadcasting),
//!   `*` multiplies matrices and matrix-vector; `v[k]`, `v[a..b]`, `m[r][c]` index with literals.
//! - Functions: sin cos tan tanh exp ln sqrt abs atan2 sig pow sq dot norm norm2 quad sum cross
//!   transpose, also as methods (`x.sin()`, `x.powi(2)`).
//! - A coupling declares its two agents by the names it reads, `agent i { state x, y, z; }`,
//!   and uses them as `i.x`, `i.states`; `#[acts_on(i)]` on a term (or the coupling) makes it
//!   act on the first agent only (thesis §7.2).
//! - Names: a raw identifier names what it spells (`state r#type;` is the state `type`, with
//!   the constant `STATE_TYPE`). Two names that give the same generated constant (`x` and `X`,
//!   a parameter `lim_weight` beside option `weight` of inequality `lim`) are refused.
//! - Constants must be finite: a constant part of an expression that evaluates to inf or NaN
//!   (`ln(0)`, `1 / 0`), a division by the constant 0, a `pow` exponent beyond ±1024 and a
//!   repeat count above 4096 are errors.
#![warn(missing_docs)]

pub mod ast;
pub mod expand;
pub mod fixed;
pub mod lower;
pub mod model;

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
        let Some(last) = m.mac.path.segments.last() else {
            continue;
        };
        let kind = match last.ident.to_string().as_str() {
            "agent" => Kind::Agent,
            "constraint" => Kind::Constraint,
            "coupling" => Kind::Coupling,
            "ocp" => {
                out.extend(fixed::expand(m.mac.tokens.clone()));
                continue;
            }
            _ => continue,
        };
        out.extend(expand(kind, m.mac.tokens.clone()));
    }
    Ok(denmpc_codegen::pretty(out))
}
