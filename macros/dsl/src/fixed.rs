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

use proc_macro2::{Span, TokenStream};
use quote::{format_ident, quote, quote_spanned};
use syn::parse::{Parse, ParseStream};
use syn::punctuated::Punctuated;
use syn::{Attribute, Ident, Path, Token, Visibility, braced, parenthesized};

use crate::ast::doc_text;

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
}

impl Parse for FixedDef {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        let attrs = input.call(Attribute::parse_outer)?;
        let vis = input.parse()?;
        input.parse::<Token![struct]>()?;
        let name = input.parse()?;
        let body;
        braced!(body in input);
        let mut entries = Vec::new();
        while !body.is_empty() {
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
            entries.push(entry);
        }
        Ok(FixedDef {
            attrs,
            vis,
            name,
            entries,
        })
    }
}

fn type_label(ty: &Path) -> String {
    let last = ty
        .segments
        .last()
        .map(|s| s.ident.to_string())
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

/// Expands an `ocp!` invocation.
pub fn expand(input: TokenStream) -> TokenStream {
    let def: FixedDef = match syn::parse2(input) {
        Ok(d) => d,
        Err(e) => return e.to_compile_error(),
    };
    match check_and_expand(&def) {
        Ok(ts) => ts,
        Err(e) => {
            let (vis, name) = (&def.vis, &def.name);
            let e = e.to_compile_error();
            quote!(#e #vis struct #name;)
        }
    }
}

fn check_and_expand(def: &FixedDef) -> syn::Result<TokenStream> {
    let construct = format!("ocp `{}`", def.name);
    let err = |span: Span, msg: String| syn::Error::new(span, format!("{construct}: {msg}"));
    // Agents by name, with their types.
    let mut agents: Vec<(Ident, Path)> = Vec::new();
    let mut labels: Vec<String> = Vec::new();
    for e in &def.entries {
        let label = match e.kind {
            EntryKind::Agent => {
                let a = &e.agents[0];
                if agents.iter().any(|(n, _)| n == a) {
                    return Err(err(a.span(), format!("agent `{a}` is declared twice")));
                }
                agents.push((a.clone(), e.ty.clone()));
                a.to_string().to_uppercase()
            }
            EntryKind::Constraint | EntryKind::Coupling => {
                let want = if e.kind == EntryKind::Coupling { 2 } else { 1 };
                if e.agents.len() != want {
                    return Err(err(
                        e.keyword,
                        format!(
                            "a {} names {want} agent(s), found {}",
                            if want == 2 { "coupling" } else { "constraint" },
                            e.agents.len()
                        ),
                    ));
                }
                for a in &e.agents {
                    if !agents.iter().any(|(n, _)| n == a) {
                        return Err(err(
                            a.span(),
                            format!("`{a}` is not an agent declared before this line"),
                        ));
                    }
                }
                if want == 2 && e.agents[0] == e.agents[1] {
                    return Err(err(
                        e.agents[1].span(),
                        "a coupling joins two different agents".into(),
                    ));
                }
                let names: Vec<String> = e
                    .agents
                    .iter()
                    .map(|a| a.to_string().to_uppercase())
                    .collect();
                format!(
                    "{}_{}{}",
                    type_label(&e.ty),
                    if want == 1 { "ON_" } else { "" },
                    names.join("_")
                )
            }
        };
        if labels.contains(&label) {
            return Err(err(
                e.keyword,
                format!("this component is declared twice ({label})"),
            ));
        }
        labels.push(label);
    }
    if agents.is_empty() {
        return Err(err(def.name.span(), "declares no agent".into()));
    }
    Ok(emit(def, &agents, &labels))
}

fn emit(def: &FixedDef, agents: &[(Ident, Path)], labels: &[String]) -> TokenStream {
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
    let agent_ty = |a: &Ident| agents.iter().find(|(n, _)| n == a).map(|(_, t)| t.clone());
    let id = |prefix: &str, label: &str| format_ident!("{}_{}", prefix, label);

    let mut consts = TokenStream::new();
    // Free constants are always evaluated: they force the binding checks below.
    let mut checks = TokenStream::new();
    let (mut p_prev, mut x_prev, mut u_prev, mut eq_prev, mut aux_prev) =
        (quote!(0), quote!(0), quote!(0), quote!(0), quote!(0));
    for (e, label) in def.entries.iter().zip(labels) {
        let ty = &e.ty;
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
        consts.extend(quote! {
            #[doc = #dp]
            pub const #p: usize = #p_prev;
            #[doc = #deq]
            pub const #eq: usize = Self::NU + #eq_prev;
            const #naux: usize = ::denmpc::fixed::aux_len(&<#ty>::INFO);
            #[doc = #daux]
            pub const #aux: usize = Self::NU + Self::NEQ + #aux_prev;
        });
        p_prev = quote!(Self::#p + <#ty>::NP);
        eq_prev = quote!(#eq_prev + <#ty>::NEQ);
        aux_prev = quote!(#aux_prev + Self::#naux);
        if e.kind == EntryKind::Agent {
            let (x, u) = (id("X", label), id("U", label));
            let (dx, du) = (
                format!(" First state of agent `{what}` in the global state."),
                format!(" First control of agent `{what}` in a stage vector."),
            );
            consts.extend(quote! {
                #[doc = #dx]
                pub const #x: usize = #x_prev;
                #[doc = #du]
                pub const #u: usize = #u_prev;
            });
            x_prev = quote!(Self::#x + <#ty>::NX);
            u_prev = quote!(Self::#u + <#ty>::NU);
        } else {
            // Name bindings of each side, checked at compile time.
            for (k, a) in e.agents.iter().enumerate() {
                let aty = agent_ty(a).expect("checked");
                let sfx = if e.kind == EntryKind::Coupling {
                    ["_I", "_J"][k]
                } else {
                    ""
                };
                let n_sfx = if e.kind == EntryKind::Coupling {
                    ["I", "J"][k]
                } else {
                    ""
                };
                let (states, controls) = (
                    format_ident!("STATES{}", sfx),
                    format_ident!("CONTROLS{}", sfx),
                );
                let (nx, nu) = (format_ident!("NX{}", n_sfx), format_ident!("NU{}", n_sfx));
                let (bx, bu) = (
                    id("BIND_X", &format!("{label}_{k}")),
                    id("BIND_U", &format!("{label}_{k}")),
                );
                let ty_name = quote!(#ty).to_string().replace(' ', "");
                let what = if e.kind == EntryKind::Coupling {
                    format!("coupling `{ty_name}` side {}", ["i", "j"][k])
                } else {
                    format!("constraint `{ty_name}`")
                };
                let agent_name = quote!(#aty).to_string().replace(' ', "");
                let mx = format!(
                    "ocp `{name}`: {what} reads a state that agent `{a}` ({agent_name}) does not have"
                );
                let mu = format!(
                    "ocp `{name}`: {what} reads a control that agent `{a}` ({agent_name}) does not have"
                );
                checks.extend(quote!(let _ = #name::#bx; let _ = #name::#bu;));
                consts.extend(quote_spanned! {e.keyword=>
                    const #bx: [usize; <#ty>::#nx] =
                        match ::denmpc::fixed::bind::<{ <#ty>::#nx }>(&<#ty>::#states, &<#aty>::STATES) {
                            ::core::option::Option::Some(m) => m,
                            ::core::option::Option::None => panic!(#mx),
                        };
                    const #bu: [usize; <#ty>::#nu] =
                        match ::denmpc::fixed::bind::<{ <#ty>::#nu }>(&<#ty>::#controls, &<#aty>::CONTROLS) {
                            ::core::option::Option::Some(m) => m,
                            ::core::option::Option::None => panic!(#mu),
                        };
                });
            }
        }
    }
    let sum = |f: &dyn Fn(&Path) -> TokenStream, only_agents: bool| -> TokenStream {
        let terms: Vec<TokenStream> = def
            .entries
            .iter()
            .filter(|e| !only_agents || e.kind == EntryKind::Agent)
            .map(|e| f(&e.ty))
            .collect();
        quote!(0 #(+ #terms)*)
    };
    let nx = sum(&|t| quote!(<#t>::NX), true);
    let nu = sum(&|t| quote!(<#t>::NU), true);
    let neq = sum(&|t| quote!(<#t>::NEQ), false);
    let np = sum(&|t| quote!(<#t>::NP), false);
    let naux_terms: Vec<Ident> = labels.iter().map(|l| id("NAUX", l)).collect();

    // Per-entry code of each Ocp method.
    let mut dynamics = TokenStream::new();
    let mut final_costate = TokenStream::new();
    let mut stage = TokenStream::new();
    let mut init_aux = TokenStream::new();
    let mut project = TokenStream::new();
    let mut guess = TokenStream::new();
    let mut modular = TokenStream::new();
    for (e, label) in def.entries.iter().zip(labels) {
        let ty = &e.ty;
        let (p, eq, aux, naux) = (
            id("P", label),
            id("EQ", label),
            id("AUX", label),
            id("NAUX", label),
        );
        let params = quote!(arr::<{ <#ty>::NP }>(&self.params, Self::#p)?);
        let handle = format_ident!("h_{}", label.to_lowercase());
        let label_str = label.to_lowercase();
        let opts = quote! {
            ::denmpc::compose::AddOptions::named(#label_str)
                .with_params(self.params[Self::#p..Self::#p + <#ty>::NP].to_vec())
        };
        project.extend(quote! {
            ::denmpc::fixed::project(&<#ty>::INFO, #params, w.get_mut(Self::#aux..Self::#aux + Self::#naux)?);
        });
        match e.kind {
            EntryKind::Agent => {
                let (x, u) = (id("X", label), id("U", label));
                let xs = quote!(arr::<{ <#ty>::NX }>(x, Self::#x)?);
                let us = quote!(arr::<{ <#ty>::NU }>(w, Self::#u)?);
                let agent_name = e.agents[0].to_string();
                modular.extend(quote! {
                    let #handle = c.add_agent(
                        ::std::boxed::Box::new(<#ty as ::core::default::Default>::default()),
                        ::denmpc::compose::AddOptions::named(#agent_name)
                            .with_params(self.params[Self::#p..Self::#p + <#ty>::NP].to_vec()),
                    )?;
                });
                dynamics.extend(quote! {
                    <#ty>::dynamics(t, #xs, #us, #params, arr_mut::<{ <#ty>::NX }>(dx, Self::#x)?);
                });
                final_costate.extend(quote! {
                    <#ty>::final_gradient(t, #xs, #params, arr_mut::<{ <#ty>::NX }>(lambda, Self::#x)?);
                });
                stage.extend(quote! {
                    {
                        let p = #params;
                        let (xs, us) = (#xs, #us);
                        let mut ceq = [0.0; <#ty>::NEQ];
                        let mut cin = [0.0; <#ty>::NIN];
                        let mut weight = [0.0; <#ty>::NIN];
                        <#ty>::residuals(t, xs, us, p, &mut ceq, &mut cin);
                        arr_mut::<{ <#ty>::NEQ }>(residual, Self::#eq)?.copy_from_slice(&ceq);
                        // Constant condition: components without inequality rows skip the call.
                        if <#ty>::NIN > 0 {
                            ::denmpc::fixed::inequalities(
                                &<#ty>::INFO, p, &cin,
                                w.get(Self::#aux..Self::#aux + Self::#naux)?,
                                ::denmpc::fixed::window(
                                    aux_target, Self::#aux..Self::#aux + Self::#naux,
                                )?,
                                &mut weight,
                                residual.get_mut(Self::#aux..Self::#aux + Self::#naux)?,
                            );
                        }
                        <#ty>::stage_gradient(
                            t, xs, us, p,
                            arr::<{ <#ty>::NX }>(lambda_next, Self::#x)?,
                            arr::<{ <#ty>::NEQ }>(w, Self::#eq)?,
                            &weight,
                            arr_mut::<{ <#ty>::NX }>(dhdx, Self::#x)?,
                            arr_mut::<{ <#ty>::NU }>(residual, Self::#u)?,
                        );
                    }
                });
                init_aux.extend(quote! {
                    if Self::#naux > 0 {
                        let p = #params;
                        let mut ceq = [0.0; <#ty>::NEQ];
                        let mut cin = [0.0; <#ty>::NIN];
                        <#ty>::residuals(t, #xs, #us, p, &mut ceq, &mut cin);
                        ::denmpc::fixed::init_aux(&<#ty>::INFO, p, &cin, w.get_mut(Self::#aux..Self::#aux + Self::#naux)?);
                    }
                });
                guess.extend(quote! {
                    if let ::core::option::Option::Some((off, len)) = ::denmpc::fixed::param(&<#ty>::INFO, "u_des")
                        && len == <#ty>::NU
                    {
                        let src = self.params.get(Self::#p + off..Self::#p + off + len)?;
                        w.get_mut(Self::#u..Self::#u + len)?.copy_from_slice(src);
                    }
                });
            }
            EntryKind::Constraint | EntryKind::Coupling => {
                let coupling = e.kind == EntryKind::Coupling;
                let sides: Vec<(Ident, Ident, Ident, Ident, Ident, Ident)> = e
                    .agents
                    .iter()
                    .enumerate()
                    .map(|(k, a)| {
                        let al = a.to_string().to_uppercase();
                        let n_sfx = if coupling { ["I", "J"][k] } else { "" };
                        (
                            id("X", &al),
                            id("U", &al),
                            id("BIND_X", &format!("{label}_{k}")),
                            id("BIND_U", &format!("{label}_{k}")),
                            format_ident!("NX{}", n_sfx),
                            format_ident!("NU{}", n_sfx),
                        )
                    })
                    .collect();
                let mut gathers = TokenStream::new();
                let mut xgathers = TokenStream::new();
                let mut args = Vec::new();
                let mut xargs = Vec::new();
                let mut grads = TokenStream::new();
                let mut gargs = Vec::new();
                let mut fgrads = TokenStream::new();
                let mut fgargs = Vec::new();
                let mut scatters = TokenStream::new();
                let mut fscatters = TokenStream::new();
                for (k, (x, u, bx, bu, nx, nu)) in sides.iter().enumerate() {
                    let (xv, uv) = (format_ident!("x{}", k), format_ident!("u{}", k));
                    let (gx, gu) = (format_ident!("gx{}", k), format_ident!("gu{}", k));
                    let gx_ = quote!(let #xv = ::denmpc::fixed::gather::<{ <#ty>::#nx }>(x, Self::#x, &Self::#bx););
                    xgathers.extend(gx_.clone());
                    gathers.extend(quote! {
                        #gx_
                        let #uv = ::denmpc::fixed::gather::<{ <#ty>::#nu }>(w, Self::#u, &Self::#bu);
                    });
                    args.push(quote!(&#xv));
                    args.push(quote!(&#uv));
                    xargs.push(quote!(&#xv));
                    grads.extend(quote! {
                        let mut #gx = [0.0; <#ty>::#nx];
                        let mut #gu = [0.0; <#ty>::#nu];
                    });
                    gargs.push(quote!(&mut #gx));
                    gargs.push(quote!(&mut #gu));
                    fgrads.extend(quote!(let mut #gx = [0.0; <#ty>::#nx];));
                    fgargs.push(quote!(&mut #gx));
                    scatters.extend(quote! {
                        ::denmpc::fixed::scatter(&#gx, Self::#x, &Self::#bx, dhdx);
                        ::denmpc::fixed::scatter(&#gu, Self::#u, &Self::#bu, residual);
                    });
                    fscatters.extend(quote! {
                        ::denmpc::fixed::scatter(&#gx, Self::#x, &Self::#bx, lambda);
                    });
                }
                let handles: Vec<Ident> = e
                    .agents
                    .iter()
                    .map(|a| format_ident!("h_{}", a.to_string().to_uppercase().to_lowercase()))
                    .collect();
                let add = if coupling {
                    let (hi, hj) = (&handles[0], &handles[1]);
                    quote!(c.add_coupling(::std::boxed::Box::new(<#ty as ::core::default::Default>::default()), #hi, #hj, #opts)?;)
                } else {
                    let ha = &handles[0];
                    quote!(c.add_constraint(::std::boxed::Box::new(<#ty as ::core::default::Default>::default()), #ha, #opts)?;)
                };
                modular.extend(add);
                final_costate.extend(quote! {
                    {
                        #xgathers
                        #fgrads
                        <#ty>::final_gradient(t, #(#xargs,)* #params, #(#fgargs),*);
                        #fscatters
                    }
                });
                stage.extend(quote! {
                    {
                        let p = #params;
                        #gathers
                        let mut ceq = [0.0; <#ty>::NEQ];
                        let mut cin = [0.0; <#ty>::NIN];
                        let mut weight = [0.0; <#ty>::NIN];
                        <#ty>::residuals(t, #(#args,)* p, &mut ceq, &mut cin);
                        arr_mut::<{ <#ty>::NEQ }>(residual, Self::#eq)?.copy_from_slice(&ceq);
                        // Constant condition: components without inequality rows skip the call.
                        if <#ty>::NIN > 0 {
                            ::denmpc::fixed::inequalities(
                                &<#ty>::INFO, p, &cin,
                                w.get(Self::#aux..Self::#aux + Self::#naux)?,
                                ::denmpc::fixed::window(
                                    aux_target, Self::#aux..Self::#aux + Self::#naux,
                                )?,
                                &mut weight,
                                residual.get_mut(Self::#aux..Self::#aux + Self::#naux)?,
                            );
                        }
                        #grads
                        <#ty>::stage_gradient(
                            t, #(#args,)* p,
                            arr::<{ <#ty>::NEQ }>(w, Self::#eq)?,
                            &weight,
                            #(#gargs),*
                        );
                        #scatters
                    }
                });
                init_aux.extend(quote! {
                    if Self::#naux > 0 {
                        let p = #params;
                        #gathers
                        let mut ceq = [0.0; <#ty>::NEQ];
                        let mut cin = [0.0; <#ty>::NIN];
                        <#ty>::residuals(t, #(#args,)* p, &mut ceq, &mut cin);
                        ::denmpc::fixed::init_aux(&<#ty>::INFO, p, &cin, w.get_mut(Self::#aux..Self::#aux + Self::#naux)?);
                    }
                });
            }
        }
    }
    let agent_names: Vec<String> = agents.iter().map(|(a, _)| a.to_string()).collect();
    let defaults = def.entries.iter().zip(labels).map(|(e, l)| {
        let ty = &e.ty;
        let p = id("P", l);
        quote!(params[Self::#p..Self::#p + <#ty>::NP].copy_from_slice(&<#ty>::DEFAULT_PARAMS);)
    });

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
                #(#defaults)*
                Self { params }
            }
        }

        #[allow(clippy::all, non_upper_case_globals)]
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
