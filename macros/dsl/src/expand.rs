//! Expansion: from a checked [`Model`] to Rust items. Every atomic function of thesis Table 7.1
//! becomes an associated function of the component type, the fused kernels serve the runtime's
//! [`Component`](../../denmpc/component/trait.Component.html) implementation, and all of them
//! are emitted by the symbolic engine from one shared graph.

use denmpc_codegen::{Function, Graph, Id, VectorId};
use proc_macro2::{Literal, TokenStream};
use quote::{format_ident, quote};

use crate::model::{Kind, Method, Model};
use crate::stage;

/// The vectors every function of a component may take, in argument order.
struct Vectors {
    t: VectorId,
    /// Per side: (x, u).
    sides: Vec<(VectorId, VectorId)>,
    p: VectorId,
    lambda: Option<VectorId>,
    mu: VectorId,
    weight: VectorId,
    nu: VectorId,
    lambda_in: VectorId,
}

impl Vectors {
    fn stage(&self) -> Vec<VectorId> {
        let mut v = vec![self.t];
        for &(x, u) in &self.sides {
            v.push(x);
            v.push(u);
        }
        v.push(self.p);
        v
    }
    fn terminal(&self) -> Vec<VectorId> {
        let mut v = vec![self.t];
        v.extend(self.sides.iter().map(|s| s.0));
        v.push(self.p);
        v
    }
    fn with(&self, extra: &[VectorId]) -> Vec<VectorId> {
        let mut v = self.stage();
        v.extend_from_slice(extra);
        v
    }
}

fn side_suffix(kind: Kind, k: usize) -> &'static str {
    match (kind, k) {
        (Kind::Coupling, 0) => "i",
        (Kind::Coupling, _) => "j",
        _ => "",
    }
}

/// Sum of `weights[k] * rows[k]` over the rows of the blocks selected by `pick`.
fn weighted_rows(
    g: &mut Graph,
    blocks: &[crate::model::Block],
    weights: &[Id],
    pick: impl Fn(&crate::model::Block) -> bool,
) -> Id {
    let mut terms = Vec::new();
    for b in blocks.iter().filter(|b| pick(b)) {
        for (k, &r) in b.rows.iter().enumerate() {
            terms.push(g.mul(weights[b.offset + k], r));
        }
    }
    g.sum(&terms)
}

/// Every function of a component ([`functions`]).
struct Functions {
    /// The atomic functions of Table 7.1.
    atomic: Vec<Function>,
    /// The fused kernels of the runtime.
    fused: Vec<Function>,
    /// Whether `dV/dx` is not identically zero.
    has_final_gradient: bool,
    /// Values an agent's `dynamics_caching` stores for its `stage_gradient_cached` (0: none
    /// shared, neither is emitted).
    stage_cache: usize,
}

/// Builds every function of the component.
fn functions(model: &mut Model) -> Functions {
    let n_eq = model.n_eq();
    let n_in = model.n_in();
    let kind = model.kind;
    let g = &mut model.graph;
    let lambda =
        (model.kind == Kind::Agent).then(|| g.vector("lambda", model.sides[0].states.len()));
    let v = Vectors {
        t: model.t,
        sides: model.sides.iter().map(|s| (s.x, s.u)).collect(),
        p: model.p,
        lambda,
        mu: g.vector("mu", n_eq),
        weight: g.vector("weight", n_in),
        nu: g.vector("nu", n_in),
        lambda_in: g.vector("lambda_in", n_in),
    };
    let mu = g.vars(v.mu);
    let weight = g.vars(v.weight);
    let nu = g.vars(v.nu);
    let lambda_in = g.vars(v.lambda_in);
    let mut atomic = Vec::new();
    let mut fused = Vec::new();
    let stage = v.stage();
    let terminal = v.terminal();
    let n_sides = model.sides.len();
    let side_vars: Vec<(Vec<Id>, Vec<Id>)> = v
        .sides
        .iter()
        .map(|&(x, u)| (g.vars(x), g.vars(u)))
        .collect();
    // Terms acting on side i only are dropped from side j's gradients (thesis §7.2).
    let acting = |g: &mut Graph, c: crate::model::Cost, k: usize| {
        if k == 0 {
            g.add(c.both, c.i_only)
        } else {
            c.both
        }
    };

    // Costs.
    let l_total = g.add(model.stage_cost.both, model.stage_cost.i_only);
    atomic.push(
        Function::new("stage_cost", &stage)
            .doc("Stage cost L.")
            .returns(l_total),
    );
    for k in 0..n_sides {
        let s = side_suffix(kind, k);
        let l = acting(g, model.stage_cost, k);
        let (x, u) = &side_vars[k];
        let dx = g.gradient(l, x);
        let du = g.gradient(l, u);
        atomic.push(
            Function::new(format!("stage_cost_dx{s}"), &stage)
                .doc(format!("dL/dx{s}."))
                .output("out", dx),
        );
        atomic.push(
            Function::new(format!("stage_cost_du{s}"), &stage)
                .doc(format!("dL/du{s}."))
                .output("out", du),
        );
    }
    let v_total = g.add(model.final_cost.both, model.final_cost.i_only);
    atomic.push(
        Function::new("final_cost", &terminal)
            .doc("Final cost V.")
            .returns(v_total),
    );
    let mut final_grads = Vec::new();
    for k in 0..n_sides {
        let s = side_suffix(kind, k);
        let vk = acting(g, model.final_cost, k);
        let dx = g.gradient(vk, &side_vars[k].0);
        atomic.push(
            Function::new(format!("final_cost_dx{s}"), &terminal)
                .doc(format!("dV/dx{s}."))
                .output("out", dx.clone()),
        );
        final_grads.push(dx);
    }

    // Dynamics.
    let mut lambda_f = g.constant(0.0);
    if let Some(lv) = v.lambda {
        let lam = g.vars(lv);
        let f = model.dynamics.clone();
        atomic.push(
            Function::new("dynamics", &stage)
                .doc("Dynamics f.")
                .output("out", f.clone()),
        );
        lambda_f = g.dot(&lam, &f);
        let (x, u) = &side_vars[0];
        let fx = g.gradient(lambda_f, x);
        let fu = g.gradient(lambda_f, u);
        atomic.push(
            Function::new("dynamics_dx_t", &v.with(&[lv]))
                .doc("(df/dx)^T lambda, the gradient of lambda^T f.")
                .output("out", fx),
        );
        atomic.push(
            Function::new("dynamics_du_t", &v.with(&[lv]))
                .doc("(df/du)^T lambda.")
                .output("out", fu),
        );
    }

    // Equalities.
    let ceq: Vec<Id> = model
        .equalities
        .iter()
        .flat_map(|b| b.rows.iter().copied())
        .collect();
    let cin: Vec<Id> = model
        .inequalities
        .iter()
        .flat_map(|b| b.rows.iter().copied())
        .collect();
    let eq_both = weighted_rows(g, &model.equalities, &mu, |b| !b.i_only);
    let eq_i = weighted_rows(g, &model.equalities, &mu, |b| b.i_only);
    let in_both = weighted_rows(g, &model.inequalities, &weight, |b| !b.i_only);
    let in_i = weighted_rows(g, &model.inequalities, &weight, |b| b.i_only);
    // Residuals and transposed Jacobian products of the equality blocks (with mu) and the
    // inequality blocks (with lambda_in); rows acting on side i only are dropped for side j.
    let blocks = [
        (
            "eq",
            "ceq",
            "Equality residuals ceq (= 0).",
            &model.equalities,
            &ceq,
            v.mu,
            "mu",
        ),
        (
            "ineq",
            "cin",
            "Inequality residuals cin (<= 0).",
            &model.inequalities,
            &cin,
            v.lambda_in,
            "lambda_in",
        ),
    ];
    for (name, c, doc, list, rows, multiplier, m_name) in blocks {
        atomic.push(
            Function::new(name, &stage)
                .doc(doc)
                .output("out", rows.clone()),
        );
        let m = g.vars(multiplier);
        let both = weighted_rows(g, list, &m, |b| !b.i_only);
        let i_only = weighted_rows(g, list, &m, |b| b.i_only);
        for k in 0..n_sides {
            let s = side_suffix(kind, k);
            let h = if k == 0 { g.add(both, i_only) } else { both };
            let (x, u) = &side_vars[k];
            let dx = g.gradient(h, x);
            let du = g.gradient(h, u);
            atomic.push(
                Function::new(format!("{name}_dx{s}_t"), &v.with(&[multiplier]))
                    .doc(format!("(d{c}/dx{s})^T {m_name}."))
                    .output("out", dx),
            );
            atomic.push(
                Function::new(format!("{name}_du{s}_t"), &v.with(&[multiplier]))
                    .doc(format!("(d{c}/du{s})^T {m_name}."))
                    .output("out", du),
            );
        }
    }
    // Auxiliary-variable rows are c + nu^2 = 0; their slack derivative is 2 nu lambda_in.
    let mut aux_terms = Vec::new();
    for b in &model.inequalities {
        for k in 0..b.rows.len() {
            let r = b.offset + k;
            if matches!(b.method, Some(Method::Auxiliary { .. })) {
                let n2 = g.powi(nu[r], 2);
                aux_terms.push(g.mul(lambda_in[r], n2));
            }
        }
    }
    let aux = g.sum(&aux_terms);
    let dnu = g.gradient(aux, &nu);
    atomic.push(
            Function::new("ineq_dnu_t", &[v.nu, v.lambda_in])
                .doc("(dcin_aux/dnu)^T lambda_in with cin_aux = cin + nu^2 on auxiliary-variable rows (0 elsewhere).")
                .output("out", dnu),
        );

    // Fused kernels for the runtime.
    fused.push(
        Function::new("residuals", &stage)
            .doc("Fused ceq and cin.")
            .output("ceq", ceq.clone())
            .output("cin", cin.clone()),
    );
    let mut grad_args = stage.clone();
    grad_args.extend(v.lambda);
    grad_args.extend([v.mu, v.weight]);
    let mut stage_grads = Vec::new();
    let mut kernel = Function::new("stage_gradient", &grad_args).doc(
        "Fused stage kernel: accumulates dH/dx and dH/du of every side for \
         H = L + lambda^T f + mu^T ceq + weight^T cin.",
    );
    for k in 0..n_sides {
        let s = side_suffix(kind, k);
        let l = acting(g, model.stage_cost, k);
        let mut h = g.add(l, eq_both);
        h = g.add(h, in_both);
        if k == 0 {
            h = g.add(h, eq_i);
            h = g.add(h, in_i);
            h = g.add(h, lambda_f);
        }
        let (x, u) = &side_vars[k];
        let xu: Vec<Id> = x.iter().chain(u).copied().collect();
        let grad = g.gradient(h, &xu);
        let (dx, du) = grad.split_at(x.len());
        stage_grads.push((dx.to_vec(), du.to_vec()));
        kernel = kernel
            .accumulate(format!("dhdx{s}"), dx.to_vec())
            .accumulate(format!("dhdu{s}"), du.to_vec());
    }
    fused.push(kernel);
    let has_final_gradient = final_grads.iter().flatten().any(|&id| !g.is_const(id, 0.0));
    let mut fg = Function::new("final_gradient", &terminal).doc("Accumulates dV/dx of every side.");
    for (k, dx) in final_grads.iter().enumerate() {
        fg = fg.accumulate(format!("dvdx{}", side_suffix(kind, k)), dx.clone());
    }
    fused.push(fg);
    let jvp = Jvp {
        v: &v,
        side_vars: &side_vars,
        mu: &mu,
        weight: &weight,
    };
    fused.extend(jvp.kernels(
        g,
        kind,
        &model.dynamics,
        (&ceq, &cin),
        &stage_grads,
        &final_grads,
    ));
    // The solver evaluates an agent's stage kernel at the point of its dynamics: the calls
    // both make are computed once, in the dynamics, and read back.
    let mut stage_cache = 0;
    let dynamics = atomic.iter().find(|f| f.name == "dynamics");
    let kernel = fused.iter().find(|f| f.name == "stage_gradient");
    if let (Some(d), Some(k)) = (dynamics, kernel)
        && let Some(shared) = g.share(d, k, "cache")
    {
        stage_cache = shared.len;
        let mut producer = shared.producer;
        producer.name = "dynamics_caching".into();
        producer.doc = vec![
            "Dynamics f, and into `cache` the calls stage_gradient_cached reads at this point."
                .into(),
        ];
        let mut consumer = shared.consumer;
        consumer.name = "stage_gradient_cached".into();
        consumer.doc = vec![
            "stage_gradient with the calls it shares with the dynamics read from `cache`, \
             which dynamics_caching filled at the same (t, x, u, p)."
                .into(),
        ];
        fused.push(producer);
        fused.push(consumer);
        // The tangent kernels run at the point of a condensing that filled the cache: they
        // read the same calls instead of computing them again.
        for name in ["dynamics_jvp", "stage_gradient_jvp"] {
            if let Some(f) = fused.iter().find(|f| f.name == name).cloned() {
                let mut cached = g.read_cached(&f, &shared.cached, shared.cache);
                cached.name = format!("{name}_cached");
                cached.doc = vec![format!(
                    "{name} with the calls it shares with the dynamics read from `cache`, which \
                     dynamics_caching filled at the same (t, x, u, p)."
                )];
                fused.push(cached);
            }
        }
    }
    Functions {
        atomic,
        fused,
        has_final_gradient,
        stage_cache,
    }
}

/// The directional derivatives of the fused kernels (forward mode over the reverse sweep
/// that built them), for a GMRES operator without finite differences: along a tangent
/// `(dir_x, dir_u)` of every side and, for the stage kernel, of the multipliers
/// `(dir_lambda, dir_mu, dir_weight)`; time and parameters are held.
struct Jvp<'a> {
    v: &'a Vectors,
    side_vars: &'a [(Vec<Id>, Vec<Id>)],
    mu: &'a [Id],
    weight: &'a [Id],
}

impl Jvp<'_> {
    fn kernels(
        &self,
        g: &mut Graph,
        kind: Kind,
        dynamics: &[Id],
        (ceq, cin): (&[Id], &[Id]),
        stage_grads: &[(Vec<Id>, Vec<Id>)],
        final_grads: &[Vec<Id>],
    ) -> Vec<Function> {
        let v = self.v;
        // One tangent vector per primal input vector, named after it.
        let tangent = |g: &mut Graph, of: VectorId| {
            let info = g.vector_info(of).clone();
            let d = g.vector(&format!("dir_{}", info.name), info.len as usize);
            (d, g.vars(d))
        };
        let mut side_dirs = Vec::new();
        let (mut xu_wrt, mut xu_tan) = (Vec::new(), Vec::new());
        let (mut x_wrt, mut x_tan) = (Vec::new(), Vec::new());
        for (k, &(x, u)) in v.sides.iter().enumerate() {
            let (dx, dxv) = tangent(g, x);
            let (du, duv) = tangent(g, u);
            side_dirs.push((dx, du));
            let (xs, us) = &self.side_vars[k];
            xu_wrt.extend(xs.iter().chain(us).copied());
            xu_tan.extend(dxv.iter().chain(&duv).copied());
            x_wrt.extend(xs.iter().copied());
            x_tan.extend(dxv);
        }
        let stage_dirs: Vec<VectorId> = side_dirs.iter().flat_map(|&(x, u)| [x, u]).collect();
        let terminal_dirs: Vec<VectorId> = side_dirs.iter().map(|s| s.0).collect();
        let mut out = Vec::new();

        if v.lambda.is_some() {
            // An agent has one side: its (x, u) are all of `xu_wrt`.
            let (dx, du) = side_dirs[0];
            let f_dot = g.jvp(dynamics, &xu_wrt, &xu_tan);
            let mut args = v.stage();
            args.extend([dx, du]);
            out.push(
                Function::new("dynamics_jvp", &args)
                    .doc("Directional derivative of the dynamics f along (dir_x, dir_u).")
                    .output("out", f_dot),
            );
        }

        let ceq_dot = g.jvp(ceq, &xu_wrt, &xu_tan);
        let cin_dot = g.jvp(cin, &xu_wrt, &xu_tan);
        let mut args = v.stage();
        args.extend(&stage_dirs);
        out.push(
            Function::new("residuals_jvp", &args)
                .doc("Directional derivatives of ceq and cin along the sides' (dir_x, dir_u).")
                .output("ceq", ceq_dot)
                .output("cin", cin_dot),
        );

        let (mut wrt, mut tan) = (xu_wrt, xu_tan);
        let mut args = v.stage();
        args.extend(v.lambda);
        args.extend([v.mu, v.weight]);
        args.extend(&stage_dirs);
        if let Some(lv) = v.lambda {
            let (d, dv) = tangent(g, lv);
            wrt.extend(g.vars(lv));
            tan.extend(dv);
            args.push(d);
        }
        for (m, ids) in [(v.mu, self.mu), (v.weight, self.weight)] {
            let (d, dv) = tangent(g, m);
            wrt.extend(ids.iter().copied());
            tan.extend(dv);
            args.push(d);
        }
        let mut kernel = Function::new("stage_gradient_jvp", &args).doc(
            "Accumulates the directional derivatives of the fused stage kernel's dH/dx and \
             dH/du of every side along the sides' (dir_x, dir_u) and (dir_lambda, dir_mu, \
             dir_weight).",
        );
        for (k, (gx, gu)) in stage_grads.iter().enumerate() {
            let s = side_suffix(kind, k);
            let dx = g.jvp(gx, &wrt, &tan);
            let du = g.jvp(gu, &wrt, &tan);
            kernel = kernel
                .accumulate(format!("dhdx{s}"), dx)
                .accumulate(format!("dhdu{s}"), du);
        }
        out.push(kernel);

        let mut args = v.terminal();
        args.extend(&terminal_dirs);
        let mut fg = Function::new("final_gradient_jvp", &args)
            .doc("Accumulates the directional derivative of dV/dx of every side along dir_x.");
        for (k, dx) in final_grads.iter().enumerate() {
            let d = g.jvp(dx, &x_wrt, &x_tan);
            fg = fg.accumulate(format!("dvdx{}", side_suffix(kind, k)), d);
        }
        out.push(fg);
        out
    }
}

/// Slice-to-array conversions of a trait method, as one `let .. else` (the runtime checks the
/// lengths once when a component is added, so the fallback never runs).
#[derive(Default)]
struct Bindings {
    names: Vec<proc_macro2::Ident>,
    values: Vec<TokenStream>,
}

impl Bindings {
    fn input(&mut self, name: &proc_macro2::Ident, len: usize, src: TokenStream) {
        self.names.push(name.clone());
        let len = lit(len);
        self.values.push(quote!(<&[f64; #len]>::try_from(#src)));
    }
    fn output(&mut self, name: &proc_macro2::Ident, len: usize, src: TokenStream) {
        self.names.push(name.clone());
        let len = lit(len);
        self.values.push(quote!(<&mut [f64; #len]>::try_from(#src)));
    }
    fn let_else(&self, fallback: TokenStream) -> TokenStream {
        let (n, v) = (&self.names, &self.values);
        quote!(let (#(::core::result::Result::Ok(#n),)*) = (#(#v,)*) else { #fallback };)
    }
}

/// Doc attributes for `text`, one per line, each with the leading space rustdoc expects.
fn docs(text: &str) -> TokenStream {
    text.lines()
        .map(|l| {
            let l = format!(" {l}");
            quote!(#[doc = #l])
        })
        .collect()
}

/// A float literal, with a leading minus for negative values.
fn real(v: f64) -> TokenStream {
    let l = Literal::f64_unsuffixed(v.abs());
    if v < 0.0 { quote!(-#l) } else { quote!(#l) }
}

/// An unsuffixed integer literal (`9`, not `9usize`) for readable expansions.
fn lit(n: usize) -> Literal {
    Literal::usize_unsuffixed(n)
}

fn str_array(names: &[String]) -> TokenStream {
    quote!(&[#(#names),*])
}

/// The constant `PREFIX_NAME` of a declared name (`.` of method options as `_`). The checks
/// refused every name whose constant is not an identifier; one that slipped through gives no
/// constant rather than a panic.
fn const_ident(prefix: &str, name: &str) -> Option<proc_macro2::Ident> {
    syn::parse_str(&format!(
        "{prefix}_{}",
        name.replace('.', "_").to_uppercase()
    ))
    .ok()
}

/// Operation counts of every function `expand` generates for `model` (the atomic functions of
/// Table 7.1, then the fused kernels), by name, in emission order.
pub fn op_counts(mut model: Model) -> Vec<(String, denmpc_codegen::OpCounts)> {
    let Functions { atomic, fused, .. } = functions(&mut model);
    atomic
        .iter()
        .chain(&fused)
        .map(|f| (f.name.clone(), model.graph.op_counts(f)))
        .collect()
}

/// Expands a checked model into items.
pub fn expand(mut model: Model) -> TokenStream {
    let Functions {
        atomic,
        fused,
        has_final_gradient,
        stage_cache,
    } = functions(&mut model);
    let g = &model.graph;
    let mut fns = TokenStream::new();
    for f in atomic.iter().chain(&fused) {
        match g.emit_function(f) {
            Ok(ts) => fns.extend(ts),
            Err(e) => {
                let msg = format!("internal error of denmpc-dsl: {e}");
                return quote!(::core::compile_error!(#msg););
            }
        }
    }

    let name = &model.name;
    let vis = &model.vis;
    let doc = &model.doc;
    let kind = match model.kind {
        Kind::Agent => quote!(::denmpc::component::Kind::Agent),
        Kind::Constraint => quote!(::denmpc::component::Kind::Constraint),
        Kind::Coupling => quote!(::denmpc::component::Kind::Coupling),
    };
    let name_str = crate::lower::ident_name(name);
    let np = model.defaults.len();
    let n_eq = model.n_eq();
    let n_in = model.n_in();
    let (np_l, n_eq_l, n_in_l) = (lit(np), lit(n_eq), lit(n_in));
    let defaults = model.defaults.iter().map(|&d| real(d));

    let sides = model.sides.iter().map(|s| {
        let n = &s.name;
        let st = str_array(&s.states.iter().map(|x| x.name.clone()).collect::<Vec<_>>());
        let ct = str_array(
            &s.controls
                .iter()
                .map(|x| x.name.clone())
                .collect::<Vec<_>>(),
        );
        let su = str_array(&s.states.iter().map(|x| x.unit.clone()).collect::<Vec<_>>());
        let cu = str_array(
            &s.controls
                .iter()
                .map(|x| x.unit.clone())
                .collect::<Vec<_>>(),
        );
        quote!(::denmpc::component::Side {
            name: #n, states: #st, controls: #ct, state_units: #su, control_units: #cu,
        })
    });
    let params = model.params.iter().map(|p| {
        let (n, o, l, d) = (&p.name, lit(p.offset), lit(p.len), &p.doc);
        quote!(::denmpc::component::ParamInfo { name: #n, offset: #o, len: #l, doc: #d })
    });
    let eqs = model.equalities.iter().map(|b| {
        let (n, o, l) = (&b.name, lit(b.offset), lit(b.rows.len()));
        quote!(::denmpc::component::ConstraintBlock { name: #n, offset: #o, len: #l, method: () })
    });
    let ins = model.inequalities.iter().filter_map(|b| b.method.map(|m| (b, m))).map(|(b, m)| {
        let (n, o, l) = (&b.name, lit(b.offset), lit(b.rows.len()));
        let m = match m {
            Method::Barrier { weight, delta } => {
                let (weight, delta) = (lit(weight), lit(delta));
                quote!(::denmpc::component::InequalityMethod::Barrier { weight: #weight, delta: #delta })
            }
            Method::Auxiliary { reward, nu_min, adapt_reward } => {
                let (reward, nu_min) = (lit(reward), lit(nu_min));
                quote!(::denmpc::component::InequalityMethod::Auxiliary { reward: #reward, nu_min: #nu_min, adapt_reward: #adapt_reward })
            }
            Method::Sigmoid { kappa_h, kappa_a } => {
                let (kappa_h, kappa_a) = (lit(kappa_h), lit(kappa_a));
                quote!(::denmpc::component::InequalityMethod::Sigmoid { kappa_h: #kappa_h, kappa_a: #kappa_a })
            }
        };
        quote!(::denmpc::component::ConstraintBlock { name: #n, offset: #o, len: #l, method: #m })
    });

    // Dimension constants.
    let mut consts = TokenStream::new();
    for (k, s) in model.sides.iter().enumerate() {
        let sfx = side_suffix(model.kind, k).to_uppercase();
        let (nx, nu) = (lit(s.states.len()), lit(s.controls.len()));
        let nx_id = format_ident!("NX{}", sfx);
        let nu_id = format_ident!("NU{}", sfx);
        let states_id = format_ident!(
            "STATES{}",
            if sfx.is_empty() {
                String::new()
            } else {
                format!("_{sfx}")
            }
        );
        let controls_id = format_ident!(
            "CONTROLS{}",
            if sfx.is_empty() {
                String::new()
            } else {
                format!("_{sfx}")
            }
        );
        let sn: Vec<&String> = s.states.iter().map(|n| &n.name).collect();
        let cn: Vec<&String> = s.controls.iter().map(|n| &n.name).collect();
        let who = if sfx.is_empty() {
            String::new()
        } else {
            format!(" of agent `{}`", s.name)
        };
        let d1 = docs(&format!("Number of states{who}."));
        let d2 = docs(&format!("Number of controls{who}."));
        let d3 = docs(&format!("State names{who}, in order."));
        let d4 = docs(&format!("Control names{who}, in order."));
        consts.extend(quote! {
            #d1 pub const #nx_id: usize = #nx;
            #d2 pub const #nu_id: usize = #nu;
            #d3 pub const #states_id: [&'static str; #nx] = [#(#sn),*];
            #d4 pub const #controls_id: [&'static str; #nu] = [#(#cn),*];
        });
    }
    // Index constants of named states and controls (single-sided components), with their docs.
    if model.kind != Kind::Coupling {
        let side = &model.sides[0];
        for (prefix, names) in [("STATE", &side.states), ("CONTROL", &side.controls)] {
            for (k, n) in names.iter().enumerate() {
                let Some(id) = const_ident(prefix, &n.name) else {
                    continue;
                };
                let what = prefix.to_lowercase();
                let d = if n.doc.is_empty() {
                    format!("Index of {what} `{}`.", n.name)
                } else {
                    format!("Index of {what} `{}`: {}", n.name, n.doc)
                };
                let (d, k) = (docs(&d), lit(k));
                consts.extend(quote!(#d pub const #id: usize = #k;));
            }
        }
    }
    for p in &model.params {
        let Some(id) = const_ident("P", &p.name) else {
            continue;
        };
        let (a, b) = (lit(p.offset), lit(p.offset + p.len));
        let d = if p.doc.is_empty() {
            format!("Entries of parameter `{}` in the parameter vector.", p.name)
        } else {
            format!("Entries of parameter `{}`: {}", p.name, p.doc)
        };
        let d = docs(&d);
        consts.extend(quote!(#d pub const #id: ::core::ops::Range<usize> = #a..#b;));
    }

    for (set, doc, values) in &model.param_sets {
        let Some(id) = const_ident("PARAMS", set) else {
            continue;
        };
        let d = if doc.is_empty() {
            format!("Parameter set `{set}`.")
        } else {
            doc.clone()
        };
        let d = docs(&d);
        let vals = values.iter().map(|&v| real(v));
        consts.extend(quote!(#d pub const #id: [f64; #np_l] = [#(#vals),*];));
    }

    // The runtime trait, converting the runtime's slices to the kernels' fixed arrays.
    let side_dims: Vec<(usize, usize)> = model
        .sides
        .iter()
        .map(|s| (s.states.len(), s.controls.len()))
        .collect();
    let sides_x = |b: &mut Bindings, with_u: bool| {
        let mut args = Vec::new();
        for (k, &(nx, nu)) in side_dims.iter().enumerate() {
            let x = format_ident!("x{}", k);
            let kl = lit(k);
            b.input(&x, nx, quote!(at.x[#kl]));
            args.push(quote!(#x));
            if with_u {
                let u = format_ident!("u{}", k);
                b.input(&u, nu, quote!(at.u[#kl]));
                args.push(quote!(#u));
            }
        }
        b.input(&format_ident!("p"), np, quote!(at.p));
        args.push(quote!(p));
        args
    };
    let nx0 = side_dims[0].0;
    let dynamics_body = if model.kind == Kind::Agent {
        let mut b = Bindings::default();
        let args = sides_x(&mut b, true);
        b.output(&format_ident!("dx"), nx0, quote!(dx));
        let bind = b.let_else(quote!(return));
        quote!(#bind Self::dynamics(at.t, #(#args,)* dx);)
    } else {
        quote!(let _ = (at, dx);)
    };
    let residuals_body = {
        let mut b = Bindings::default();
        let args = sides_x(&mut b, true);
        b.output(&format_ident!("ceq"), n_eq, quote!(ceq));
        b.output(&format_ident!("cin"), n_in, quote!(cin));
        let bind = b.let_else(quote!(return));
        quote!(#bind Self::residuals(at.t, #(#args,)* ceq, cin);)
    };
    let (dxs, dus): (Vec<_>, Vec<_>) = (0..2usize)
        .map(|k| (format_ident!("dx{}", k), format_ident!("du{}", k)))
        .unzip();
    // Patterns binding the runtime's two side buffers; an absent second side is ignored.
    let pat = |names: &[proc_macro2::Ident]| -> Vec<TokenStream> {
        names
            .iter()
            .enumerate()
            .map(|(k, n)| {
                if k < side_dims.len() {
                    quote!(#n)
                } else {
                    quote!(_)
                }
            })
            .collect()
    };
    let (dx_pat, du_pat) = (pat(&dxs), pat(&dus));
    // The stage kernels' multipliers (`lambda` for agents, `mu`, `weight`) from `src`, the
    // arguments named with `prefix`.
    let multipliers = |b: &mut Bindings, args: &mut Vec<TokenStream>, prefix: &str, src| {
        let mut names = Vec::new();
        if model.kind == Kind::Agent {
            names.push(("lambda", nx0));
        }
        names.extend([("mu", n_eq), ("weight", n_in)]);
        for (name, len) in names {
            let arg = format_ident!("{prefix}{name}");
            let field = format_ident!("{name}");
            b.input(&arg, len, quote!(#src.#field));
            args.push(quote!(#arg));
        }
    };
    // The per-side `dx`, `du` accumulators.
    let gradient_outputs = |b: &mut Bindings, args: &mut Vec<TokenStream>| {
        for (k, &(nx, nu)) in side_dims.iter().enumerate() {
            let (dx, du) = (&dxs[k], &dus[k]);
            b.output(dx, nx, quote!(#dx));
            b.output(du, nu, quote!(#du));
            args.push(quote!(#dx));
            args.push(quote!(#du));
        }
    };
    let gradient_body = {
        let mut b = Bindings::default();
        let mut args = sides_x(&mut b, true);
        multipliers(&mut b, &mut args, "", quote!(m));
        gradient_outputs(&mut b, &mut args);
        let bind = b.let_else(quote!(return));
        quote! {
            let ::denmpc::component::Gradient { dx: [#(#dx_pat),*], du: [#(#du_pat),*] } = out;
            #bind
            Self::stage_gradient(at.t, #(#args),*);
        }
    };
    // The per-side `dV/dx` accumulators.
    let final_outputs = |b: &mut Bindings, args: &mut Vec<TokenStream>| {
        for (k, &(nx, _)) in side_dims.iter().enumerate() {
            let o = &dxs[k];
            b.output(o, nx, quote!(#o));
            args.push(quote!(#o));
        }
    };
    let final_gradient_body = {
        let mut b = Bindings::default();
        let mut args = sides_x(&mut b, false);
        final_outputs(&mut b, &mut args);
        let bind = b.let_else(quote!(return));
        quote! {
            let [#(#dx_pat),*] = out;
            #bind
            Self::final_gradient(at.t, #(#args),*);
        }
    };
    // The `*_jvp` trait methods: the primal inputs as above, then the directions.
    let sides_dir = |b: &mut Bindings, args: &mut Vec<TokenStream>, with_u: bool| {
        for (k, &(nx, nu)) in side_dims.iter().enumerate() {
            let kl = lit(k);
            let x = format_ident!("dir_x{}", k);
            b.input(&x, nx, quote!(dir.x[#kl]));
            args.push(quote!(#x));
            if with_u {
                let u = format_ident!("dir_u{}", k);
                b.input(&u, nu, quote!(dir.u[#kl]));
                args.push(quote!(#u));
            }
        }
    };
    // `cached`: the variant reading the stage cache, which the emitted kernel takes after
    // its other inputs, before its outputs.
    let cache_input = |b: &mut Bindings, args: &mut Vec<TokenStream>| {
        b.input(&format_ident!("cache"), stage_cache, quote!(cache));
        args.push(quote!(cache));
    };
    let dynamics_jvp_body = |cached: bool| {
        if model.kind != Kind::Agent {
            return quote!(let _ = (at, dir, out););
        }
        let mut b = Bindings::default();
        let mut args = sides_x(&mut b, true);
        sides_dir(&mut b, &mut args, true);
        if cached {
            cache_input(&mut b, &mut args);
        }
        b.output(&format_ident!("out"), nx0, quote!(out));
        let bind = b.let_else(quote!(return));
        let kernel = format_ident!("dynamics_jvp{}", if cached { "_cached" } else { "" });
        quote!(#bind Self::#kernel(at.t, #(#args,)* out);)
    };
    let residuals_jvp_body = {
        let mut b = Bindings::default();
        let mut args = sides_x(&mut b, true);
        sides_dir(&mut b, &mut args, true);
        b.output(&format_ident!("ceq"), n_eq, quote!(ceq));
        b.output(&format_ident!("cin"), n_in, quote!(cin));
        let bind = b.let_else(quote!(return));
        quote!(#bind Self::residuals_jvp(at.t, #(#args,)* ceq, cin);)
    };
    let gradient_jvp_body = |cached: bool| {
        let mut b = Bindings::default();
        let mut args = sides_x(&mut b, true);
        multipliers(&mut b, &mut args, "", quote!(m));
        sides_dir(&mut b, &mut args, true);
        multipliers(&mut b, &mut args, "dir_", quote!(dm));
        if cached {
            cache_input(&mut b, &mut args);
        }
        gradient_outputs(&mut b, &mut args);
        let bind = b.let_else(quote!(return));
        let kernel = format_ident!("stage_gradient_jvp{}", if cached { "_cached" } else { "" });
        quote! {
            let ::denmpc::component::Gradient { dx: [#(#dx_pat),*], du: [#(#du_pat),*] } = out;
            #bind
            Self::#kernel(at.t, #(#args),*);
        }
    };
    // With a stage cache, the two tangent kernels that read it.
    let cached_jvp = if stage_cache > 0 {
        let (dynamics, gradient) = (dynamics_jvp_body(true), gradient_jvp_body(true));
        quote! {
            fn dynamics_jvp_cached(
                &self,
                at: &::denmpc::component::Point<'_>,
                dir: &::denmpc::component::Tangent<'_>,
                out: &mut [f64],
                cache: &[f64],
            ) {
                #dynamics
            }
            fn stage_gradient_jvp_cached(
                &self,
                at: &::denmpc::component::Point<'_>,
                m: &::denmpc::component::Multipliers<'_>,
                dir: &::denmpc::component::Tangent<'_>,
                dm: &::denmpc::component::Multipliers<'_>,
                out: ::denmpc::component::Gradient<'_>,
                cache: &[f64],
            ) {
                #gradient
            }
        }
    } else {
        TokenStream::new()
    };
    let (dynamics_jvp_body, gradient_jvp_body) =
        (dynamics_jvp_body(false), gradient_jvp_body(false));
    let final_gradient_jvp_body = {
        let mut b = Bindings::default();
        let mut args = sides_x(&mut b, false);
        sides_dir(&mut b, &mut args, false);
        final_outputs(&mut b, &mut args);
        let bind = b.let_else(quote!(return));
        quote! {
            let [#(#dx_pat),*] = out;
            #bind
            Self::final_gradient_jvp(at.t, #(#args),*);
        }
    };
    let stage_cost_body = {
        let mut b = Bindings::default();
        let args = sides_x(&mut b, true);
        let bind = b.let_else(quote!(return f64::NAN));
        quote!(#bind Self::stage_cost(at.t, #(#args),*))
    };
    let final_cost_body = {
        let mut b = Bindings::default();
        let args = sides_x(&mut b, false);
        let bind = b.let_else(quote!(return f64::NAN));
        quote!(#bind Self::final_cost(at.t, #(#args),*))
    };

    let bound = bound_kernels(name, model.kind, &side_dims, np, n_eq, n_in, stage_cache);
    let stage_cache_l = lit(stage_cache);
    let fixed = fixed_kind_impl(name, model.kind, &side_dims, np, n_eq, n_in);

    let type_doc = docs(doc);
    quote! {
        #type_doc
        #[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
        #vis struct #name;

        #[allow(clippy::all)]
        impl #name {
            #consts
            /// Number of parameter entries.
            pub const NP: usize = #np_l;
            /// Number of equality rows.
            pub const NEQ: usize = #n_eq_l;
            /// Number of inequality rows.
            pub const NIN: usize = #n_in_l;
            /// Number of values the dynamics leave for the stage kernel at the same point
            /// (`dynamics_caching`, `stage_gradient_cached`; 0: none).
            pub const STAGE_CACHE: usize = #stage_cache_l;
            /// Default parameter vector.
            pub const DEFAULT_PARAMS: [f64; #np_l] = [#(#defaults),*];
            /// Static description for the runtime.
            pub const INFO: ::denmpc::component::ComponentInfo = ::denmpc::component::ComponentInfo {
                name: #name_str,
                doc: #doc,
                kind: #kind,
                sides: &[#(#sides),*],
                params: &[#(#params),*],
                default_params: &Self::DEFAULT_PARAMS,
                equalities: &[#(#eqs),*],
                n_eq: #n_eq_l,
                inequalities: &[#(#ins),*],
                n_in: #n_in_l,
            };
            #fns
        }

        impl ::denmpc::component::Component for #name {
            fn info(&self) -> &'static ::denmpc::component::ComponentInfo {
                static INFO: ::denmpc::component::ComponentInfo = #name::INFO;
                &INFO
            }
            fn dynamics(&self, at: &::denmpc::component::Point<'_>, dx: &mut [f64]) {
                #dynamics_body
            }
            fn residuals(&self, at: &::denmpc::component::Point<'_>, ceq: &mut [f64], cin: &mut [f64]) {
                #residuals_body
            }
            fn stage_gradient(
                &self,
                at: &::denmpc::component::Point<'_>,
                m: &::denmpc::component::Multipliers<'_>,
                out: ::denmpc::component::Gradient<'_>,
            ) {
                #gradient_body
            }
            fn final_gradient(&self, at: &::denmpc::component::Point<'_>, out: [&mut [f64]; 2]) {
                #final_gradient_body
            }
            fn stage_cost(&self, at: &::denmpc::component::Point<'_>) -> f64 {
                #stage_cost_body
            }
            fn final_cost(&self, at: &::denmpc::component::Point<'_>) -> f64 {
                #final_cost_body
            }
            fn has_final_gradient(&self) -> bool {
                #has_final_gradient
            }
            fn has_jvp(&self) -> bool {
                true
            }
            fn dynamics_jvp(
                &self,
                at: &::denmpc::component::Point<'_>,
                dir: &::denmpc::component::Tangent<'_>,
                out: &mut [f64],
            ) {
                #dynamics_jvp_body
            }
            fn residuals_jvp(
                &self,
                at: &::denmpc::component::Point<'_>,
                dir: &::denmpc::component::Tangent<'_>,
                ceq: &mut [f64],
                cin: &mut [f64],
            ) {
                #residuals_jvp_body
            }
            fn stage_gradient_jvp(
                &self,
                at: &::denmpc::component::Point<'_>,
                m: &::denmpc::component::Multipliers<'_>,
                dir: &::denmpc::component::Tangent<'_>,
                dm: &::denmpc::component::Multipliers<'_>,
                out: ::denmpc::component::Gradient<'_>,
            ) {
                #gradient_jvp_body
            }
            fn final_gradient_jvp(
                &self,
                at: &::denmpc::component::Point<'_>,
                dir: &::denmpc::component::Tangent<'_>,
                out: [&mut [f64]; 2],
            ) {
                #final_gradient_jvp_body
            }
            #cached_jvp
            #bound
        }

        #fixed
    }
}

/// The implementation of the `denmpc::fixed` trait of the component's kind, through which
/// `ocp!` reaches its constants and kernels (forwarding to the inherent items).
fn fixed_kind_impl(
    name: &proc_macro2::Ident,
    kind: Kind,
    side_dims: &[(usize, usize)],
    np: usize,
    n_eq: usize,
    n_in: usize,
) -> TokenStream {
    let (np, neq, nin) = (lit(np), lit(n_eq), lit(n_in));
    let common = quote! {
        const NP: usize = #np;
        const NEQ: usize = #neq;
        const NIN: usize = #nin;
        const INFO: ::denmpc::component::ComponentInfo = #name::INFO;
        const DEFAULT_PARAMS: &'static [f64] = &#name::DEFAULT_PARAMS;
        type P = [f64; #np];
        type Eq = [f64; #neq];
        type In = [f64; #nin];
    };
    let one_side = || {
        let (nx, nu) = (lit(side_dims[0].0), lit(side_dims[0].1));
        quote! {
            const NX: usize = #nx;
            const NU: usize = #nu;
            const STATES: &'static [&'static str] = &#name::STATES;
            const CONTROLS: &'static [&'static str] = &#name::CONTROLS;
            type X = [f64; #nx];
            type U = [f64; #nu];
            #[inline]
            fn residuals(t: f64, x: &Self::X, u: &Self::U, p: &Self::P, ceq: &mut Self::Eq, cin: &mut Self::In) {
                #name::residuals(t, x, u, p, ceq, cin)
            }
            #[inline]
            fn final_gradient(t: f64, x: &Self::X, p: &Self::P, dvdx: &mut Self::X) {
                #name::final_gradient(t, x, p, dvdx)
            }
        }
    };
    match kind {
        Kind::Agent => {
            let side = one_side();
            quote! {
                #[allow(clippy::all)]
                impl ::denmpc::fixed::FixedAgent for #name {
                    #common
                    #side
                    #[inline]
                    fn dynamics(t: f64, x: &Self::X, u: &Self::U, p: &Self::P, out: &mut Self::X) {
                        #name::dynamics(t, x, u, p, out)
                    }
                    #[inline]
                    fn stage_gradient(
                        t: f64, x: &Self::X, u: &Self::U, p: &Self::P, lambda: &Self::X,
                        mu: &Self::Eq, weight: &Self::In, dhdx: &mut Self::X, dhdu: &mut Self::U,
                    ) {
                        #name::stage_gradient(t, x, u, p, lambda, mu, weight, dhdx, dhdu)
                    }
                }
            }
        }
        Kind::Constraint => {
            let side = one_side();
            quote! {
                #[allow(clippy::all)]
                impl ::denmpc::fixed::FixedConstraint for #name {
                    #common
                    #side
                    #[inline]
                    fn stage_gradient(
                        t: f64, x: &Self::X, u: &Self::U, p: &Self::P, mu: &Self::Eq,
                        weight: &Self::In, dhdx: &mut Self::X, dhdu: &mut Self::U,
                    ) {
                        #name::stage_gradient(t, x, u, p, mu, weight, dhdx, dhdu)
                    }
                }
            }
        }
        Kind::Coupling => {
            let dim = |k: usize| {
                side_dims
                    .get(k)
                    .map_or((lit(0), lit(0)), |&(x, u)| (lit(x), lit(u)))
            };
            let ((nxi, nui), (nxj, nuj)) = (dim(0), dim(1));
            quote! {
                #[allow(clippy::all)]
                impl ::denmpc::fixed::FixedCoupling for #name {
                    #common
                    const NX_I: usize = #nxi;
                    const NU_I: usize = #nui;
                    const NX_J: usize = #nxj;
                    const NU_J: usize = #nuj;
                    const STATES_I: &'static [&'static str] = &#name::STATES_I;
                    const CONTROLS_I: &'static [&'static str] = &#name::CONTROLS_I;
                    const STATES_J: &'static [&'static str] = &#name::STATES_J;
                    const CONTROLS_J: &'static [&'static str] = &#name::CONTROLS_J;
                    type XI = [f64; #nxi];
                    type UI = [f64; #nui];
                    type XJ = [f64; #nxj];
                    type UJ = [f64; #nuj];
                    #[inline]
                    fn residuals(
                        t: f64, xi: &Self::XI, ui: &Self::UI, xj: &Self::XJ, uj: &Self::UJ,
                        p: &Self::P, ceq: &mut Self::Eq, cin: &mut Self::In,
                    ) {
                        #name::residuals(t, xi, ui, xj, uj, p, ceq, cin)
                    }
                    #[inline]
                    fn stage_gradient(
                        t: f64, xi: &Self::XI, ui: &Self::UI, xj: &Self::XJ, uj: &Self::UJ,
                        p: &Self::P, mu: &Self::Eq, weight: &Self::In, dhdxi: &mut Self::XI,
                        dhdui: &mut Self::UI, dhdxj: &mut Self::XJ, dhduj: &mut Self::UJ,
                    ) {
                        #name::stage_gradient(t, xi, ui, xj, uj, p, mu, weight, dhdxi, dhdui, dhdxj, dhduj)
                    }
                    #[inline]
                    fn final_gradient(
                        t: f64, xi: &Self::XI, xj: &Self::XJ, p: &Self::P, dvdxi: &mut Self::XI,
                        dvdxj: &mut Self::XJ,
                    ) {
                        #name::final_gradient(t, xi, xj, p, dvdxi, dvdxj)
                    }
                }
            }
        }
    }
}

/// Where a generated component's entries are for its bound kernels: read from the `Binding`
/// `b` the composition resolved.
struct BindingOffsets;

impl stage::Offsets for BindingOffsets {
    fn params(&self) -> TokenStream {
        quote!(b.params())
    }
    fn own_states(&self) -> TokenStream {
        quote!(b.own_states())
    }
    fn own_controls(&self) -> TokenStream {
        quote!(b.own_controls())
    }
    fn equalities(&self) -> TokenStream {
        quote!(b.equalities())
    }
    fn aux(&self) -> TokenStream {
        quote!(b.aux())
    }
    fn gather_states(&self, k: usize, n: &TokenStream, src: &TokenStream) -> TokenStream {
        let k = lit(k);
        quote!(b.gather_states::<#n>(#k, #src)?)
    }
    fn gather_controls(&self, k: usize, n: &TokenStream, src: &TokenStream) -> TokenStream {
        let k = lit(k);
        quote!(b.gather_controls::<#n>(#k, #src)?)
    }
    fn scatter_states(&self, k: usize, g: &TokenStream, dst: &TokenStream) -> TokenStream {
        let k = lit(k);
        quote!(b.scatter_states(#k, #g, #dst);)
    }
    fn scatter_controls(&self, k: usize, g: &TokenStream, dst: &TokenStream) -> TokenStream {
        let k = lit(k);
        quote!(b.scatter_controls(#k, #g, #dst);)
    }
}

/// The bound kernels of the runtime trait (`has_bound_kernels`, `stage_bound`,
/// `dynamics_bound`, `final_gradient_bound`): the code an `ocp!` fixed composition emits per
/// component ([`stage`], the one emitter of both), with the offsets read from the composition's
/// `Binding` instead of constants. Agents read and write their own consecutive slices in place;
/// constraints and couplings gather each side into arrays and scatter-add their gradients, in
/// the fixed composition's order of operations (so the two give the same numbers). With a
/// `stage_cache`, also the cached pair (`dynamics_bound_caching`, `stage_bound_cached`).
#[allow(clippy::too_many_arguments)]
fn bound_kernels(
    name: &proc_macro2::Ident,
    kind: Kind,
    side_dims: &[(usize, usize)],
    np: usize,
    n_eq: usize,
    n_in: usize,
    stage_cache: usize,
) -> TokenStream {
    use stage::{Buffers, Cache, Rows, Site, Size, StageBuffers};
    let agent = kind == Kind::Agent;
    let site = Site {
        path: quote!(#name),
        agent,
        sides: side_dims
            .iter()
            .map(|&(nx, nu)| (Size::Lit(nx), Size::Lit(nu)))
            .collect(),
        np: Size::Lit(np),
        neq: Size::Lit(n_eq),
        nin: Size::Lit(n_in),
        naux: quote!(NAUX),
        rows: Rows::Known(n_eq + n_in > 0),
    };
    let naux = if n_eq + n_in > 0 {
        quote!(const NAUX: usize = ::denmpc::fixed::aux_len(&#name::INFO);)
    } else {
        TokenStream::new()
    };
    let stage_buffers = Buffers {
        t: quote!(a.t),
        x: quote!(x),
        w: quote!(w),
        params: quote!(a.params),
    };
    let stage_outputs = StageBuffers {
        aux_target: quote!(a.aux_target),
        lambda_next: quote!(a.lambda_next),
        dhdx: quote!(a.dhdx),
        residual: quote!(a.residual),
    };
    let buffers = Buffers {
        t: quote!(t),
        x: quote!(x),
        w: quote!(w),
        params: quote!(params),
    };
    let final_gradient = stage::final_gradient(&site, &BindingOffsets, &buffers, &quote!(lambda));
    // The bound methods' shape, plain and cached alike: the slices read as arrays inside a
    // closure that yields None where one does not fit. `cache_param` ends with its comma.
    let stage_method = |method: TokenStream, cache_param: TokenStream, stage: TokenStream| {
        quote! {
            fn #method(
                &self,
                b: &::denmpc::component::Binding,
                a: &mut ::denmpc::component::StageArgs<'_>,
                #cache_param
            ) -> bool {
                use ::denmpc::fixed::{arr, arr_mut};
                let mut run = || -> ::core::option::Option<()> {
                    let (x, w) = (a.x, a.w);
                    #naux
                    #stage
                    ::core::option::Option::Some(())
                };
                run().is_some()
            }
        }
    };
    let dynamics_method = |method: TokenStream, cache_param: TokenStream, dynamics: TokenStream| {
        quote! {
            fn #method(
                &self,
                b: &::denmpc::component::Binding,
                t: f64,
                x: &[f64],
                w: &[f64],
                params: &[f64],
                dx: &mut [f64],
                #cache_param
            ) -> bool {
                use ::denmpc::fixed::{arr, arr_mut};
                let mut run = || -> ::core::option::Option<()> {
                    #dynamics
                    ::core::option::Option::Some(())
                };
                run().is_some()
            }
        }
    };
    let stage = stage_method(
        quote!(stage_bound),
        TokenStream::new(),
        stage::stage(&site, &BindingOffsets, &stage_buffers, &stage_outputs, None),
    );
    let cache = Cache {
        buffer: quote!(cache),
        len: stage_cache,
    };
    let cached = if agent && stage_cache > 0 {
        let len = lit(stage_cache);
        let stage_len = quote! {
            fn stage_cache_len(&self) -> usize {
                #len
            }
        };
        let stage = stage_method(
            quote!(stage_bound_cached),
            quote!(cache: &[f64],),
            stage::stage(
                &site,
                &BindingOffsets,
                &stage_buffers,
                &stage_outputs,
                Some(&cache),
            ),
        );
        let dynamics = dynamics_method(
            quote!(dynamics_bound_caching),
            quote!(cache: &mut [f64],),
            stage::dynamics(&site, &BindingOffsets, &buffers, &quote!(dx), Some(&cache)),
        );
        quote!(#stage_len #stage #dynamics)
    } else {
        TokenStream::new()
    };
    let dynamics = if agent {
        dynamics_method(
            quote!(dynamics_bound),
            TokenStream::new(),
            stage::dynamics(&site, &BindingOffsets, &buffers, &quote!(dx), None),
        )
    } else {
        TokenStream::new()
    };
    quote! {
        fn has_bound_kernels(&self) -> bool {
            true
        }
        #stage
        #dynamics
        #cached
        fn final_gradient_bound(
            &self,
            b: &::denmpc::component::Binding,
            t: f64,
            x: &[f64],
            params: &[f64],
            lambda: &mut [f64],
        ) -> bool {
            use ::denmpc::fixed::{arr, arr_mut};
            let mut run = || -> ::core::option::Option<()> {
                #final_gradient
                ::core::option::Option::Some(())
            };
            run().is_some()
        }
    }
}
