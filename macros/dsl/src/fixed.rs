//! The `ocp!` macro: a fixed composition of components known at compile time, emitted as one
//! struct implementing `denmpc::Ocp` (thesis §7.5.1, "explicit implementation without
//! modularisation"). It calls the components' kernels directly with constant offsets and
//! constant name bindings, in the layout and order of the modular `Composition` built from the
//! same declarations (`Name::modular()`), so that both give the same numbers and the cost of
//! modularity can be measured.
//!
//! ```text
//! denmpc_macros::ocp! {
//!     /// Two RHMY agents keeping a distance (thesis §7.5.1).
//!     pub struct Formation {
//!         agent a: Rhmy;
//!         agent b: Rhmy;
//!         constraint InputLimitsAuxiliary on a;
//!         coupling FormationDistance(a, b);
//!     }
//! }
//! ```

use proc_macro2::{Group, Span, TokenStream, TokenTree};
use quote::{format_ident, quote, quote_spanned};
use syn::parse::discouraged::Speculative;
use syn::parse::{Parse, ParseStream};
use syn::punctuated::Punctuated;
use syn::{Attribute, Ident, Path, Token, Visibility, braced, parenthesized};

use crate::ast::doc_text;
use crate::lower::ident_name;
use crate::stage;

mod kw {
    syn::custom_keyword!(agent);
    syn::custom_keyword!(constraint);
    syn::custom_keyword!(coupling);
    syn::custom_keyword!(on);
}

/// What an entry of a fixed composition is.
#[derive(Clone, Copy, PartialEq, Eq)]
enum EntryKind {
    Agent,
    Constraint,
    Coupling,
}

/// One declared component.
struct Entry {
    kind: EntryKind,
    /// The component type.
    ty: Path,
    /// Agent entries: their own name; constraints: the agent; couplings: `i`, `j`.
    agents: Vec<Ident>,
    keyword: Span,
}

/// A parsed `ocp!` definition.
pub struct FixedDef {
    attrs: Vec<Attribute>,
    vis: Visibility,
    name: Ident,
    entries: Vec<Entry>,
    /// Malformed entries, each skipped to its `;`.
    syntax: Option<syn::Error>,
}

impl Parse for Entry {
    fn parse(body: ParseStream) -> syn::Result<Self> {
        let keyword = body.span();
        let la = body.lookahead1();
        let entry = if la.peek(kw::agent) {
            body.parse::<kw::agent>()?;
            let agent: Ident = body.parse()?;
            body.parse::<Token![:]>()?;
            let ty = body.parse()?;
            Entry {
                kind: EntryKind::Agent,
                ty,
                agents: vec![agent],
                keyword,
            }
        } else if la.peek(kw::constraint) {
            body.parse::<kw::constraint>()?;
            let ty = body.parse()?;
            body.parse::<kw::on>()?;
            let agent = body.parse()?;
            Entry {
                kind: EntryKind::Constraint,
                ty,
                agents: vec![agent],
                keyword,
            }
        } else if la.peek(kw::coupling) {
            body.parse::<kw::coupling>()?;
            let ty = body.parse()?;
            let args;
            parenthesized!(args in body);
            let agents = Punctuated::<Ident, Token![,]>::parse_terminated(&args)?;
            Entry {
                kind: EntryKind::Coupling,
                ty,
                agents: agents.into_iter().collect(),
                keyword,
            }
        } else {
            return Err(la.error());
        };
        body.parse::<Token![;]>()?;
        Ok(entry)
    }
}

impl Parse for FixedDef {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        let attrs = input.call(Attribute::parse_outer)?;
        let vis = input.parse()?;
        input.parse::<Token![struct]>()?;
        let name = input.parse()?;
        let mut entries = Vec::new();
        let mut syntax: Option<syn::Error> = None;
        let mut record = |e: syn::Error| match &mut syntax {
            Some(first) => first.combine(e),
            None => syntax = Some(e),
        };
        if !input.peek(syn::token::Brace) {
            record(input.error(
                "expected `{ .. }` with the entries after the name (a composition has no \
                 generic parameters)",
            ));
            while !input.is_empty() && !input.peek(syn::token::Brace) {
                input.parse::<TokenTree>()?;
            }
            if input.is_empty() {
                return Ok(FixedDef {
                    attrs,
                    vis,
                    name,
                    entries,
                    syntax,
                });
            }
        }
        let body;
        braced!(body in input);
        while !body.is_empty() {
            let fork = body.fork();
            match fork.parse::<Entry>() {
                Ok(entry) => {
                    body.advance_to(&fork);
                    entries.push(entry);
                }
                Err(e) => {
                    record(e);
                    // Skip the malformed entry: past its `;`.
                    while !body.is_empty() {
                        if body.peek(Token![;]) {
                            body.parse::<Token![;]>()?;
                            break;
                        }
                        body.parse::<TokenTree>()?;
                    }
                }
            }
        }
        if !input.is_empty() {
            record(input.error("expected one composition per macro invocation"));
        }
        Ok(FixedDef {
            attrs,
            vis,
            name,
            entries,
            syntax,
        })
    }
}

fn type_label(ty: &Path) -> String {
    let last = ty
        .segments
        .last()
        .map(|s| ident_name(&s.ident))
        .unwrap_or_default();
    let mut out = String::new();
    for (k, ch) in last.chars().enumerate() {
        if ch.is_uppercase() && k > 0 {
            out.push('_');
        }
        out.push(ch.to_ascii_uppercase());
    }
    out
}

/// Expands an `ocp!` invocation. Errors become `compile_error!`s at the offending tokens,
/// followed by the composition of the entries that passed, so that the rest of the program
/// compiles against the type without follow-on errors.
pub fn expand(input: TokenStream) -> TokenStream {
    let def: FixedDef = match syn::parse2(input) {
        Ok(d) => d,
        Err(e) => return e.to_compile_error(),
    };
    let mut errors: Option<syn::Error> = None;
    let (entries, labels) = check(&def, &mut errors);
    // After a syntax error, the checks could only report what the skipped entry lacks.
    let syntax = def.syntax.clone().map(|e| {
        let construct = format!("ocp `{}`", ident_name(&def.name));
        let mut out: Option<syn::Error> = None;
        for err in e {
            let prefixed = syn::Error::new(err.span(), format!("{construct}: {err}"));
            match &mut out {
                Some(o) => o.combine(prefixed),
                None => out = Some(prefixed),
            }
        }
        out.unwrap_or_else(|| syn::Error::new(Span::call_site(), construct))
    });
    let err = match syntax.or(errors) {
        Some(e) => e.to_compile_error(),
        None => TokenStream::new(),
    };
    let items = emit(&def, &entries, &labels);
    quote!(#err #items)
}

/// The entries that pass the checks, with their labels (the suffix of their constants); every
/// other entry is reported in `errors` and left out.
fn check<'d>(def: &'d FixedDef, errors: &mut Option<syn::Error>) -> (Vec<&'d Entry>, Vec<String>) {
    let construct = format!("ocp `{}`", ident_name(&def.name));
    let mut err = |span: Span, msg: String| {
        let e = syn::Error::new(span, format!("{construct}: {msg}"));
        match errors {
            Some(first) => first.combine(e),
            None => *errors = Some(e),
        }
    };
    let mut agents: Vec<String> = Vec::new();
    // Agents left out for a reported mistake: entries naming them are left out silently.
    let mut refused: Vec<String> = Vec::new();
    let mut entries = Vec::new();
    // Label, what declared it (for messages).
    let mut labels: Vec<(String, String)> = Vec::new();
    for e in &def.entries {
        let ty = &e.ty;
        let ty_name = quote!(#ty).to_string().replace(' ', "");
        let (label, what) = match e.kind {
            EntryKind::Agent => {
                let a = ident_name(&e.agents[0]);
                if agents.contains(&a) {
                    err(e.agents[0].span(), format!("agent `{a}` is declared twice"));
                    continue;
                }
                agents.push(a.clone());
                (a.to_uppercase(), format!("agent `{a}`"))
            }
            EntryKind::Constraint | EntryKind::Coupling => {
                let want = if e.kind == EntryKind::Coupling { 2 } else { 1 };
                if e.agents.len() != want {
                    err(
                        e.keyword,
                        format!(
                            "a {} names {want} agent(s), found {}",
                            if want == 2 { "coupling" } else { "constraint" },
                            e.agents.len()
                        ),
                    );
                    continue;
                }
                let names: Vec<String> = e.agents.iter().map(ident_name).collect();
                if names.iter().any(|a| refused.contains(a)) {
                    continue;
                }
                if let Some(k) = names.iter().position(|a| !agents.contains(a)) {
                    err(
                        e.agents[k].span(),
                        format!("`{}` is not an agent declared before this line", names[k]),
                    );
                    continue;
                }
                if want == 2 && names[0] == names[1] {
                    err(
                        e.agents[1].span(),
                        "a coupling joins two different agents".into(),
                    );
                    continue;
                }
                let upper: Vec<String> = names.iter().map(|a| a.to_uppercase()).collect();
                let label = format!(
                    "{}_{}{}",
                    type_label(&e.ty),
                    if want == 1 { "ON_" } else { "" },
                    upper.join("_")
                );
                let what = if want == 1 {
                    format!("constraint `{ty_name}` on `{}`", names[0])
                } else {
                    format!("coupling `{ty_name}({}, {})`", names[0], names[1])
                };
                (label, what)
            }
        };
        if syn::parse_str::<Ident>(&format!("P_{label}")).is_err() {
            err(
                e.keyword,
                format!(
                    "the constants of {what} would be named `P_{label}`, which is not a Rust identifier"
                ),
            );
            if e.kind == EntryKind::Agent
                && let Some(a) = agents.pop()
            {
                refused.push(a);
            }
            continue;
        }
        if let Some((_, prev)) = labels.iter().find(|(l, _)| *l == label) {
            let msg = if *prev == what {
                format!("{what} is declared twice")
            } else {
                format!(
                    "the constants of {what} (`P_{label}`, ..) are those of {prev}, declared \
                     before; rename an agent"
                )
            };
            let span = match e.kind {
                EntryKind::Agent => e.agents[0].span(),
                _ => e.keyword,
            };
            err(span, msg);
            if e.kind == EntryKind::Agent
                && let Some(a) = agents.pop()
            {
                refused.push(a);
            }
            continue;
        }
        labels.push((label, what));
        entries.push(e);
    }
    if agents.is_empty() && def.syntax.is_none() {
        err(def.name.span(), "declares no agent".into());
    }
    (entries, labels.into_iter().map(|(l, _)| l).collect())
}

/// `tokens` with every span replaced by `span`. The code of one entry is spanned at its type,
/// so that a type of the wrong kind, which fails every use of its trait, gives one error there
/// (rustc reports identical errors at one place once) rather than one per constant and kernel.
fn respan(tokens: TokenStream, span: Span) -> TokenStream {
    tokens
        .into_iter()
        .map(|mut tt| {
            if let TokenTree::Group(g) = &tt {
                let mut ng = Group::new(g.delimiter(), respan(g.stream(), span));
                ng.set_span(span);
                tt = TokenTree::Group(ng);
            } else {
                tt.set_span(span);
            }
            tt
        })
        .collect()
}

/// The span errors about an entry's type point at: its last path segment (the type's name).
fn type_span(ty: &Path) -> Span {
    ty.segments
        .last()
        .map_or_else(Span::call_site, |s| s.ident.span())
}

/// How the per-entry code names an entry's kernels and sizes: through the trait of its kind
/// (`t`, spanned at its type), sizes as the trait's constants.
fn entry_site(e: &Entry, t: &TokenStream, naux: &Ident) -> stage::Site {
    use stage::Size;
    let size = |name: String| {
        let c = format_ident!("{}", name);
        Size::Path(quote!(#t::#c))
    };
    let sfx: &[&str] = match e.kind {
        EntryKind::Coupling => &["_I", "_J"],
        EntryKind::Agent | EntryKind::Constraint => &[""],
    };
    stage::Site {
        path: t.clone(),
        agent: e.kind == EntryKind::Agent,
        sides: sfx
            .iter()
            .map(|s| (size(format!("NX{s}")), size(format!("NU{s}"))))
            .collect(),
        np: size("NP".into()),
        neq: size("NEQ".into()),
        nin: size("NIN".into()),
        naux: quote!(Self::#naux),
        rows: stage::Rows::Constant,
    }
}

/// Where an entry's entries are in a fixed composition: constants of the composition (`Self::X_A`,
/// `Self::EQ_C`, ...); the sides of a constraint or coupling through the constant maps of their
/// bindings (`Self::BIND_X_C_0`).
struct ConstOffsets {
    p: Ident,
    /// An agent's own first state and control (`None` for constraints and couplings, whose
    /// sides are reached through `sides`).
    x: Option<Ident>,
    u: Option<Ident>,
    eq: Ident,
    aux: Ident,
    /// Per side: the agent's first state and control, the maps of the side's states and
    /// controls into the agent's.
    sides: Vec<[Ident; 4]>,
}

impl stage::Offsets for ConstOffsets {
    fn params(&self) -> TokenStream {
        let p = &self.p;
        quote!(Self::#p)
    }
    fn own_states(&self) -> TokenStream {
        match &self.x {
            Some(x) => quote!(Self::#x),
            None => quote!(::core::compile_error!(
                "internal error of denmpc-dsl: no own states"
            )),
        }
    }
    fn own_controls(&self) -> TokenStream {
        match &self.u {
            Some(u) => quote!(Self::#u),
            None => quote!(::core::compile_error!(
                "internal error of denmpc-dsl: no own controls"
            )),
        }
    }
    fn equalities(&self) -> TokenStream {
        let eq = &self.eq;
        quote!(Self::#eq)
    }
    fn aux(&self) -> TokenStream {
        let aux = &self.aux;
        quote!(Self::#aux)
    }
    fn gather_states(&self, k: usize, n: &TokenStream, src: &TokenStream) -> TokenStream {
        let [x, _, bx, _] = &self.sides[k];
        quote!(::denmpc::fixed::gather::<#n>(#src, Self::#x, &Self::#bx))
    }
    fn gather_controls(&self, k: usize, n: &TokenStream, src: &TokenStream) -> TokenStream {
        let [_, u, _, bu] = &self.sides[k];
        quote!(::denmpc::fixed::gather::<#n>(#src, Self::#u, &Self::#bu))
    }
    fn scatter_states(&self, k: usize, g: &TokenStream, dst: &TokenStream) -> TokenStream {
        let [x, _, bx, _] = &self.sides[k];
        quote!(::denmpc::fixed::scatter(#g, Self::#x, &Self::#bx, #dst);)
    }
    fn scatter_controls(&self, k: usize, g: &TokenStream, dst: &TokenStream) -> TokenStream {
        let [_, u, _, bu] = &self.sides[k];
        quote!(::denmpc::fixed::scatter(#g, Self::#u, &Self::#bu, #dst);)
    }
}

fn emit(def: &FixedDef, entries: &[&Entry], labels: &[String]) -> TokenStream {
    let name = &def.name;
    let vis = &def.vis;
    let doc = doc_text(&def.attrs);
    let docs: TokenStream = doc
        .lines()
        .map(|l| {
            let l = format!(" {l}");
            quote!(#[doc = #l])
        })
        .collect();
    let id = |prefix: &str, label: &str| format_ident!("{}_{}", prefix, label);
    // The trait of an entry's kind, spanned at its type (see `respan`).
    let kind_trait = |e: &Entry| match e.kind {
        EntryKind::Agent => quote!(::denmpc::fixed::FixedAgent),
        EntryKind::Constraint => quote!(::denmpc::fixed::FixedConstraint),
        EntryKind::Coupling => quote!(::denmpc::fixed::FixedCoupling),
    };
    let as_kind = |e: &Entry| {
        let (ty, tr) = (&e.ty, kind_trait(e));
        respan(quote!(<#ty as #tr>), type_span(&e.ty))
    };

    let mut consts = TokenStream::new();
    // Free constants are always evaluated: they force the binding checks below.
    let mut checks = TokenStream::new();
    let (mut p_prev, mut x_prev, mut u_prev, mut eq_prev, mut aux_prev) =
        (quote!(0), quote!(0), quote!(0), quote!(0), quote!(0));
    for (e, label) in entries.iter().zip(labels) {
        let t = as_kind(e);
        let span = type_span(&e.ty);
        let (p, eq, aux, naux) = (
            id("P", label),
            id("EQ", label),
            id("AUX", label),
            id("NAUX", label),
        );
        let what = label.to_lowercase();
        let (dp, deq, daux) = (
            format!(" First parameter of `{what}` in `params`."),
            format!(" First equality multiplier of `{what}` in a stage vector."),
            format!(" First aux variable of `{what}` in a stage vector."),
        );
        // The entry's sizes as constants of the composition: the next entry's offsets name
        // only these, never this entry's type (so its errors stay at this type).
        let (np_l, neq_l) = (id("NP", label), id("NEQ", label));
        consts.extend(respan(
            quote! {
                const #np_l: usize = #t::NP;
                const #neq_l: usize = #t::NEQ;
                #[doc = #dp]
                pub const #p: usize = #p_prev;
                #[doc = #deq]
                pub const #eq: usize = Self::NU + #eq_prev;
                const #naux: usize = ::denmpc::fixed::aux_len(&#t::INFO);
                #[doc = #daux]
                pub const #aux: usize = Self::NU + Self::NEQ + #aux_prev;
            },
            span,
        ));
        p_prev = quote!(Self::#p + Self::#np_l);
        eq_prev = quote!(#eq_prev + Self::#neq_l);
        aux_prev = quote!(#aux_prev + Self::#naux);
        if e.kind == EntryKind::Agent {
            let (x, u) = (id("X", label), id("U", label));
            let (sx, su) = (id("STATES_OF", label), id("CONTROLS_OF", label));
            let (dx, du) = (
                format!(" First state of agent `{what}` in the global state."),
                format!(" First control of agent `{what}` in a stage vector."),
            );
            let (nx_l, nu_l) = (id("NX", label), id("NU", label));
            consts.extend(respan(
                quote! {
                    const #nx_l: usize = #t::NX;
                    const #nu_l: usize = #t::NU;
                    #[doc = #dx]
                    pub const #x: usize = #x_prev;
                    #[doc = #du]
                    pub const #u: usize = #u_prev;
                    const #sx: &'static [&'static str] = #t::STATES;
                    const #su: &'static [&'static str] = #t::CONTROLS;
                },
                span,
            ));
            x_prev = quote!(Self::#x + Self::#nx_l);
            u_prev = quote!(Self::#u + Self::#nu_l);
        } else {
            // Name bindings of each side, checked at compile time (a failed binding panics at
            // the entry's keyword).
            for (k, a) in e.agents.iter().enumerate() {
                let agent_label = ident_name(a).to_uppercase();
                let (sx, su) = (
                    id("STATES_OF", &agent_label),
                    id("CONTROLS_OF", &agent_label),
                );
                let coupling = e.kind == EntryKind::Coupling;
                let sfx = if coupling { ["_I", "_J"][k] } else { "" };
                let (states, controls) = (
                    format_ident!("STATES{}", sfx),
                    format_ident!("CONTROLS{}", sfx),
                );
                let (nx, nu) = (format_ident!("NX{}", sfx), format_ident!("NU{}", sfx));
                let (bx, bu) = (
                    id("BIND_X", &format!("{label}_{k}")),
                    id("BIND_U", &format!("{label}_{k}")),
                );
                let ty = &e.ty;
                let ty_name = quote!(#ty).to_string().replace(' ', "");
                let what = if coupling {
                    format!("coupling `{ty_name}` side {}", ["i", "j"][k])
                } else {
                    format!("constraint `{ty_name}`")
                };
                let agent_ty = entries
                    .iter()
                    .find(|x| {
                        x.kind == EntryKind::Agent && ident_name(&x.agents[0]) == ident_name(a)
                    })
                    .map(|x| {
                        let ty = &x.ty;
                        quote!(#ty).to_string().replace(' ', "")
                    })
                    .unwrap_or_default();
                let a = ident_name(a);
                let name_str = ident_name(name);
                let mx = format!(
                    "ocp `{name_str}`: {what} reads a state that agent `{a}` ({agent_ty}) does not have"
                );
                let mu = format!(
                    "ocp `{name_str}`: {what} reads a control that agent `{a}` ({agent_ty}) does not have"
                );
                checks.extend(quote!(let _ = #name::#bx; let _ = #name::#bu;));
                let (tnx, tnu, tst, tct) = (
                    respan(quote!(#t::#nx), span),
                    respan(quote!(#t::#nu), span),
                    respan(quote!(#t::#states), span),
                    respan(quote!(#t::#controls), span),
                );
                consts.extend(quote_spanned! {e.keyword=>
                    const #bx: [usize; #tnx] =
                        match ::denmpc::fixed::bind::<{ #tnx }>(#tst, Self::#sx) {
                            ::core::option::Option::Some(m) => m,
                            ::core::option::Option::None => panic!(#mx),
                        };
                    const #bu: [usize; #tnu] =
                        match ::denmpc::fixed::bind::<{ #tnu }>(#tct, Self::#su) {
                            ::core::option::Option::Some(m) => m,
                            ::core::option::Option::None => panic!(#mu),
                        };
                });
            }
        }
    }
    let sum = |item: &str, only_agents: bool| -> TokenStream {
        let item = format_ident!("{}", item);
        let terms: Vec<TokenStream> = entries
            .iter()
            .filter(|e| !only_agents || e.kind == EntryKind::Agent)
            .map(|e| {
                let t = as_kind(e);
                respan(quote!(#t::#item), type_span(&e.ty))
            })
            .collect();
        quote!(0 #(+ #terms)*)
    };
    let nx = sum("NX", true);
    let nu = sum("NU", true);
    let neq = sum("NEQ", false);
    let np = sum("NP", false);
    let naux_terms: Vec<Ident> = labels.iter().map(|l| id("NAUX", l)).collect();

    // Per-entry code of each Ocp method, spanned at the entry's type.
    let mut dynamics = TokenStream::new();
    let mut final_costate = TokenStream::new();
    let mut stage = TokenStream::new();
    let mut init_aux = TokenStream::new();
    let mut project = TokenStream::new();
    let mut guess = TokenStream::new();
    let mut modular = TokenStream::new();
    let mut defaults = TokenStream::new();
    let buffers = stage::Buffers {
        t: quote!(t),
        x: quote!(x),
        w: quote!(w),
        params: quote!(&self.params),
    };
    let stage_outputs = stage::StageBuffers {
        aux_target: quote!(aux_target),
        lambda_next: quote!(lambda_next),
        dhdx: quote!(dhdx),
        residual: quote!(residual),
    };
    for (e, label) in entries.iter().zip(labels) {
        let t = as_kind(e);
        let span = type_span(&e.ty);
        let (p, eq, aux, naux) = (
            id("P", label),
            id("EQ", label),
            id("AUX", label),
            id("NAUX", label),
        );
        let params = quote!(arr::<{ #t::NP }>(&self.params, Self::#p)?);
        let handle = format_ident!("h_{}", label.to_lowercase());
        let label_str = label.to_lowercase();
        let opts = quote! {
            ::denmpc::compose::AddOptions::named(#label_str)
                .with_params(self.params[Self::#p..Self::#p + #t::NP].to_vec())
        };
        defaults.extend(respan(
            quote!(params[Self::#p..Self::#p + #t::NP].copy_from_slice(#t::DEFAULT_PARAMS);),
            span,
        ));
        project.extend(respan(
            quote! {
                ::denmpc::fixed::project(&#t::INFO, #params, w.get_mut(Self::#aux..Self::#aux + Self::#naux)?);
            },
            span,
        ));
        match e.kind {
            EntryKind::Agent => {
                let (x, u) = (id("X", label), id("U", label));
                let agent_name = ident_name(&e.agents[0]);
                modular.extend(respan(
                    quote! {
                        let #handle = c.add_agent(
                            #t::boxed(),
                            ::denmpc::compose::AddOptions::named(#agent_name)
                                .with_params(self.params[Self::#p..Self::#p + #t::NP].to_vec()),
                        )?;
                    },
                    span,
                ));
                let site = entry_site(e, &t, &naux);
                let offsets = ConstOffsets {
                    p: p.clone(),
                    x: Some(x.clone()),
                    u: Some(u.clone()),
                    eq: eq.clone(),
                    aux: aux.clone(),
                    sides: Vec::new(),
                };
                let dx = stage::dynamics(&site, &offsets, &buffers, &quote!(dx), None);
                dynamics.extend(respan(dx, span));
                let fg = stage::final_gradient(&site, &offsets, &buffers, &quote!(lambda));
                final_costate.extend(respan(quote!({ #fg }), span));
                let st = stage::stage(&site, &offsets, &buffers, &stage_outputs, None);
                stage.extend(respan(quote!({ #st }), span));
                let (inputs, _) = stage::residual_inputs(&site, &offsets, &buffers);
                init_aux.extend(respan(
                    quote! {
                        if Self::#naux > 0 {
                            #inputs
                            ::denmpc::fixed::init_aux(&#t::INFO, p, &cin, w.get_mut(Self::#aux..Self::#aux + Self::#naux)?);
                        }
                    },
                    span,
                ));
                guess.extend(respan(
                    quote! {
                        if let ::core::option::Option::Some((off, len)) = ::denmpc::fixed::param(&#t::INFO, "u_des")
                            && len == #t::NU
                        {
                            let src = self.params.get(Self::#p + off..Self::#p + off + len)?;
                            w.get_mut(Self::#u..Self::#u + len)?.copy_from_slice(src);
                        }
                    },
                    span,
                ));
            }
            EntryKind::Constraint | EntryKind::Coupling => {
                let coupling = e.kind == EntryKind::Coupling;
                let sides: Vec<(Ident, Ident, Ident, Ident, Ident, Ident)> = e
                    .agents
                    .iter()
                    .enumerate()
                    .map(|(k, a)| {
                        let al = ident_name(a).to_uppercase();
                        let sfx = if coupling { ["_I", "_J"][k] } else { "" };
                        (
                            id("X", &al),
                            id("U", &al),
                            id("BIND_X", &format!("{label}_{k}")),
                            id("BIND_U", &format!("{label}_{k}")),
                            format_ident!("NX{}", sfx),
                            format_ident!("NU{}", sfx),
                        )
                    })
                    .collect();
                let handles: Vec<Ident> = e
                    .agents
                    .iter()
                    .map(|a| format_ident!("h_{}", ident_name(a).to_uppercase().to_lowercase()))
                    .collect();
                let add = if coupling {
                    let (hi, hj) = (&handles[0], &handles[1]);
                    quote!(c.add_coupling(#t::boxed(), #hi, #hj, #opts)?;)
                } else {
                    let ha = &handles[0];
                    quote!(c.add_constraint(#t::boxed(), #ha, #opts)?;)
                };
                modular.extend(respan(add, span));
                let site = entry_site(e, &t, &naux);
                let offsets = ConstOffsets {
                    p: p.clone(),
                    x: None,
                    u: None,
                    eq: eq.clone(),
                    aux: aux.clone(),
                    sides: sides
                        .iter()
                        .map(|(x, u, bx, bu, _, _)| [x.clone(), u.clone(), bx.clone(), bu.clone()])
                        .collect(),
                };
                let fg = stage::final_gradient(&site, &offsets, &buffers, &quote!(lambda));
                final_costate.extend(respan(quote!({ #fg }), span));
                let st = stage::stage(&site, &offsets, &buffers, &stage_outputs, None);
                stage.extend(respan(quote!({ #st }), span));
                let (inputs, _) = stage::residual_inputs(&site, &offsets, &buffers);
                init_aux.extend(respan(
                    quote! {
                        if Self::#naux > 0 {
                            #inputs
                            ::denmpc::fixed::init_aux(&#t::INFO, p, &cin, w.get_mut(Self::#aux..Self::#aux + Self::#naux)?);
                        }
                    },
                    span,
                ));
            }
        }
    }
    // The types of entries left out for a mistake, named once so that their imports stay used
    // (no warning on top of the error).
    let left_out = def
        .entries
        .iter()
        .filter(|e| !entries.iter().any(|x| std::ptr::eq(*x, *e)))
        .map(|e| {
            let ty = &e.ty;
            quote!(let _ = ::core::marker::PhantomData::<#ty>;)
        });
    checks.extend(left_out);
    let agent_names: Vec<String> = entries
        .iter()
        .filter(|e| e.kind == EntryKind::Agent)
        .map(|e| ident_name(&e.agents[0]))
        .collect();

    quote! {
        #docs
        #[derive(Clone, Debug, PartialEq)]
        #vis struct #name {
            /// Parameters of all components, in declaration order (offsets `P_*`).
            pub params: [f64; #name::NP],
        }

        impl ::core::default::Default for #name {
            fn default() -> Self {
                let mut params = [0.0; Self::NP];
                #defaults
                Self { params }
            }
        }

        #[allow(clippy::all, dead_code, non_upper_case_globals)]
        impl #name {
            /// Global state dimension.
            pub const NX: usize = #nx;
            /// Global control dimension.
            pub const NU: usize = #nu;
            /// Equality multipliers.
            pub const NEQ: usize = #neq;
            /// Aux stage variables of the inequality methods.
            pub const NAUX: usize = 0 #(+ Self::#naux_terms)*;
            /// Parameters of all components.
            pub const NP: usize = #np;
            /// Agent names, in declaration (state) order.
            pub const AGENTS: &'static [&'static str] = &[#(#agent_names),*];
            #consts

            /// The modular composition of the same components in the same order and with the
            /// same parameters: the same layout and the same numbers, through dynamic dispatch.
            #[allow(unused_variables)]
            pub fn modular(&self) -> ::core::result::Result<::denmpc::compose::Composition, ::denmpc::compose::ComposeError> {
                let mut c = ::denmpc::compose::Composition::new();
                #modular
                ::core::result::Result::Ok(c)
            }

            fn dynamics_impl(&self, t: f64, x: &[f64], w: &[f64], dx: &mut [f64]) -> ::core::option::Option<()> {
                use ::denmpc::fixed::{arr, arr_mut};
                dx.fill(0.0);
                #dynamics
                ::core::option::Option::Some(())
            }

            fn final_costate_impl(&self, t: f64, x: &[f64], lambda: &mut [f64]) -> ::core::option::Option<()> {
                use ::denmpc::fixed::{arr, arr_mut};
                lambda.fill(0.0);
                #final_costate
                ::core::option::Option::Some(())
            }

            fn stage_impl(
                &self, t: f64, x: &[f64], w: &[f64], aux_target: ::core::option::Option<&[f64]>,
                lambda_next: &[f64], dhdx: &mut [f64], residual: &mut [f64],
            ) -> ::core::option::Option<()> {
                use ::denmpc::fixed::{arr, arr_mut};
                dhdx.fill(0.0);
                residual.fill(0.0);
                #stage
                ::core::option::Option::Some(())
            }

            fn init_aux_impl(&self, t: f64, x: &[f64], w: &mut [f64]) -> ::core::option::Option<()> {
                use ::denmpc::fixed::{arr, arr_mut};
                #init_aux
                ::core::option::Option::Some(())
            }

            fn project_impl(&self, w: &mut [f64]) -> ::core::option::Option<()> {
                use ::denmpc::fixed::arr;
                #project
                ::core::option::Option::Some(())
            }

            fn initial_guess_impl(&self, w: &mut [f64]) -> ::core::option::Option<()> {
                w.get_mut(..Self::NU + Self::NEQ)?.fill(0.0);
                #guess
                ::core::option::Option::Some(())
            }
        }

        const _: () = { #checks };

        impl ::denmpc::Ocp for #name {
            fn dims(&self) -> ::denmpc::OcpDims {
                ::denmpc::OcpDims { nx: Self::NX, nu: Self::NU, neq: Self::NEQ, naux: Self::NAUX }
            }
            fn dynamics(&mut self, t: f64, x: &[f64], w: &[f64], dx: &mut [f64]) {
                if self.dynamics_impl(t, x, w, dx).is_none() {
                    dx.fill(f64::NAN);
                }
            }
            fn final_costate(&mut self, t: f64, x: &[f64], lambda: &mut [f64]) {
                if self.final_costate_impl(t, x, lambda).is_none() {
                    lambda.fill(f64::NAN);
                }
            }
            fn stage(
                &mut self, t: f64, x: &[f64], w: &[f64], aux_target: ::core::option::Option<&[f64]>,
                lambda_next: &[f64], dhdx: &mut [f64], residual: &mut [f64],
            ) {
                if aux_target.is_some_and(|z| z.len() != w.len())
                    || self.stage_impl(t, x, w, aux_target, lambda_next, dhdx, residual).is_none()
                {
                    dhdx.fill(f64::NAN);
                    residual.fill(f64::NAN);
                }
            }
            fn init_aux(&mut self, t: f64, x: &[f64], w: &mut [f64]) {
                if self.init_aux_impl(t, x, w).is_none() {
                    w.fill(f64::NAN);
                }
            }
            fn project(&self, w: &mut [f64]) {
                if self.project_impl(w).is_none() {
                    w.fill(f64::NAN);
                }
            }
            fn initial_guess(&self, w: &mut [f64]) {
                if self.initial_guess_impl(w).is_none() {
                    w.fill(f64::NAN);
                }
            }
        }
    }
}
