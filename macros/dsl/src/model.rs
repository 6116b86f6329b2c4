//! Validation: from the syntax tree of one component to its checked model, with every
//! expression lowered into one shared graph of the symbolic engine.

use std::collections::{HashMap, HashSet};
use std::rc::Rc;

use denmpc_codegen::{Graph, Id, VectorId};
use proc_macro2::Span;
use syn::spanned::Spanned;
use syn::{Attribute, BinOp, Expr, Ident, Visibility};

use crate::ast::{ComponentDef, DynamicsDef, ItemKind, LetPattern, MethodDef, NameDecl, doc_text};
use crate::lower::{
    Binding, Env, Errors, Lowerer, Origin, RESERVED, SideBinding, Value, ident_name,
};

/// The kind of component a macro defines.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// `agent!`
    Agent,
    /// `constraint!`
    Constraint,
    /// `coupling!`
    Coupling,
}

impl Kind {
    /// The DSL word.
    pub fn word(self) -> &'static str {
        match self {
            Kind::Agent => "agent",
            Kind::Constraint => "constraint",
            Kind::Coupling => "coupling",
        }
    }

    /// The kind of component a macro invocation at `path` defines (`agent!`,
    /// `denmpc_macros::coupling!`: by the path's last segment); `None` for any other macro.
    pub fn of_macro(path: &syn::Path) -> Option<Kind> {
        let last = path.segments.last()?;
        [Kind::Agent, Kind::Constraint, Kind::Coupling]
            .into_iter()
            .find(|k| last.ident == k.word())
    }
}

/// A declared name with its doc comment.
#[derive(Clone, Debug)]
pub struct Named {
    /// The name.
    pub name: String,
    /// Its doc comment.
    pub doc: String,
    /// Its unit (`""` if none was declared).
    pub unit: String,
}

/// One side of a component: the states and controls it reads from one agent.
pub struct SideModel {
    /// Side name (`i`, `j`, or the component's own name for single-sided components).
    pub name: String,
    /// States in buffer order.
    pub states: Vec<Named>,
    /// Controls in buffer order.
    pub controls: Vec<Named>,
    /// The state vector in the graph.
    pub x: VectorId,
    /// The control vector in the graph.
    pub u: VectorId,
}

/// A runtime parameter.
pub struct ParamModel {
    /// Name (method parameters are `inequality.option`).
    pub name: String,
    /// First entry.
    pub offset: usize,
    /// Entries.
    pub len: usize,
    /// Doc comment.
    pub doc: String,
}

/// Inequality handling with the offsets of its parameters.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// Relaxed barrier: weight, delta.
    Barrier {
        /// Offset of `weight`.
        weight: usize,
        /// Offset of `delta`.
        delta: usize,
    },
    /// Auxiliary variables: reward, nu_min.
    Auxiliary {
        /// Offset of `reward`.
        reward: usize,
        /// Offset of `nu_min`.
        nu_min: usize,
        /// No `reward` was written: the closed loop adapts it (from the default as floor).
        adapt_reward: bool,
    },
    /// Sigmoid: kappa_h, kappa_a.
    Sigmoid {
        /// Offset of `kappa_h`.
        kappa_h: usize,
        /// Offset of `kappa_a`.
        kappa_a: usize,
    },
}

/// A named block of constraint rows.
pub struct Block {
    /// Name.
    pub name: String,
    /// First row.
    pub offset: usize,
    /// Residual expressions (`= 0` or `<= 0`).
    pub rows: Vec<Id>,
    /// True if the block acts on side `i` only.
    pub i_only: bool,
    /// Handling (inequalities only).
    pub method: Option<Method>,
}

/// A cost split into the part acting on both sides and the part acting on side `i` only.
#[derive(Clone, Copy)]
pub struct Cost {
    /// Terms acting on every side.
    pub both: Id,
    /// Terms acting on side `i` only (couplings).
    pub i_only: Id,
}

/// The checked model of one component.
pub struct Model {
    /// Agent, constraint or coupling.
    pub kind: Kind,
    /// Type name.
    pub name: Ident,
    /// Visibility.
    pub vis: Visibility,
    /// Doc comment.
    pub doc: String,
    /// The shared graph.
    pub graph: Graph,
    /// Time.
    pub t: VectorId,
    /// Parameter vector.
    pub p: VectorId,
    /// One side (agents, constraints) or two (couplings).
    pub sides: Vec<SideModel>,
    /// Parameters in layout order.
    pub params: Vec<ParamModel>,
    /// Default parameter vector.
    pub defaults: Vec<f64>,
    /// Named parameter sets: the defaults with some values replaced.
    pub param_sets: Vec<(String, String, Vec<f64>)>,
    /// Dynamics (agents).
    pub dynamics: Vec<Id>,
    /// Stage cost L.
    pub stage_cost: Cost,
    /// Final cost V.
    pub final_cost: Cost,
    /// Equality blocks.
    pub equalities: Vec<Block>,
    /// Inequality blocks.
    pub inequalities: Vec<Block>,
}

impl Model {
    /// Number of equality rows.
    pub fn n_eq(&self) -> usize {
        self.equalities.iter().map(|b| b.rows.len()).sum()
    }
    /// Number of inequality rows.
    pub fn n_in(&self) -> usize {
        self.inequalities.iter().map(|b| b.rows.len()).sum()
    }
    /// The same interface (sides, parameters, blocks and their sizes) with every expression
    /// 0: the stub a definition with errors expands to. The program does not compile anyway, so
    /// its functions' values do not matter, and zeros make the stub cheap to emit and compile.
    pub fn zeroed(mut self) -> Model {
        let zero = self.graph.constant(0.0);
        self.dynamics.iter_mut().for_each(|r| *r = zero);
        for b in self.equalities.iter_mut().chain(&mut self.inequalities) {
            b.rows.iter_mut().for_each(|r| *r = zero);
        }
        let none = Cost {
            both: zero,
            i_only: zero,
        };
        self.stage_cost = none;
        self.final_cost = none;
        self
    }
}

/// Options of each inequality method: (name, default), in parameter order.
fn method_options(method: &str) -> Option<&'static [(&'static str, f64)]> {
    match method {
        // delta: the barrier is exact for -c >= delta; with weight q it holds the constraint
        // against cost gradients up to about 2 q / delta (runtime/src/inequality/barrier.rs).
        "barrier" => Some(&[("weight", 1e-3), ("delta", 1e-3)]),
        "auxiliary" => Some(&[("reward", 1e-3), ("nu_min", 1e-3)]),
        "sigmoid" => Some(&[("kappa_h", 1.0), ("kappa_a", 10.0)]),
        _ => None,
    }
}

struct Checker<'a> {
    kind: Kind,
    construct: String,
    errors: &'a mut Errors,
    graph: Graph,
    /// Every declared name with what it is and where.
    declared: HashMap<String, (Origin, Span)>,
    /// Names whose declaration was refused: their uses are skipped without a further error.
    refused: HashSet<String>,
    /// The generated constants (`STATE_X`, `P_K`, `PARAMS_FAST`) with what each names.
    constants: HashMap<String, String>,
    /// The agents of a coupling, by name.
    sides: Vec<String>,
    /// Constant subexpressions, memoised by the lowerer.
    constant: HashMap<Id, bool>,
}

impl Checker<'_> {
    fn error(&mut self, span: Span, message: impl std::fmt::Display) {
        let m = format!("{}: {message}", self.construct);
        self.errors.push(span, m);
    }

    fn lowerer(&mut self) -> Lowerer<'_> {
        Lowerer {
            graph: &mut self.graph,
            construct: self.construct.clone(),
            errors: self.errors,
            sides: &self.sides,
            constant: &mut self.constant,
        }
    }

    /// Registers a new name; reports duplicates and reserved names. A refused name is
    /// remembered, so that its uses add no further error.
    fn declare(&mut self, ident: &Ident, origin: Origin) -> bool {
        let name = ident_name(ident);
        if let Some((_, what)) = RESERVED.iter().find(|(r, _)| *r == name) {
            self.error(
                ident.span(),
                format!("`{name}` is reserved ({what}); choose another name"),
            );
            self.refused.insert(name);
            return false;
        }
        if let Some(&(prev, _)) = self.declared.get(&name) {
            let msg = if prev == Origin::Side && origin == Origin::Side {
                format!(
                    "agent `{name}` is declared twice; the two agents of a coupling have \
                     different names"
                )
            } else {
                format!("`{name}` is already declared as {}", prev.describe())
            };
            self.error(ident.span(), msg);
            return false;
        }
        self.declared.insert(name, (origin, ident.span()));
        true
    }

    /// Claims the generated constant `prefix_NAME` for `what` (e.g. "state `x`"), or reports
    /// that another name already gives it (names that differ only in case, a parameter
    /// `lim_weight` beside option `weight` of inequality `lim`). Returns false if refused.
    fn claim(&mut self, prefix: &str, name: &str, what: &str, span: Span) -> bool {
        let constant = format!("{prefix}_{}", name.replace('.', "_").to_uppercase());
        if syn::parse_str::<Ident>(&constant).is_err() {
            self.error(
                span,
                format!(
                    "{what} would give the constant `{constant}`, which is not a Rust \
                     identifier; choose another name"
                ),
            );
            return false;
        }
        if let Some(prev) = self.constants.get(&constant) {
            let prev = prev.clone();
            self.error(
                span,
                format!(
                    "{what} gives the constant `{constant}`, which {prev} already gives; \
                     rename one of them"
                ),
            );
            return false;
        }
        self.constants.insert(constant, what.to_string());
        true
    }

    /// Declares a name and claims its constant; a refused name poisons its uses.
    fn declare_with_constant(
        &mut self,
        ident: &Ident,
        origin: Origin,
        prefix: Option<&str>,
    ) -> bool {
        if !self.declare(ident, origin) {
            return false;
        }
        let name = ident_name(ident);
        let Some(prefix) = prefix else {
            return true;
        };
        let what = format!("{} `{name}`", origin.describe().trim_start_matches("a "));
        if self.claim(prefix, &name, &what, ident.span()) {
            return true;
        }
        self.refused.insert(name);
        false
    }

    fn check_attrs(&mut self, attrs: &[Attribute], allow_acts_on: bool) -> Option<Ident> {
        let mut acts_on = None;
        for a in attrs {
            if a.path().is_ident("doc") {
                continue;
            }
            if a.path().is_ident("acts_on") {
                if !allow_acts_on {
                    let what = if self.kind == Kind::Coupling {
                        "on costs, equalities and inequalities"
                    } else {
                        "in couplings"
                    };
                    self.error(a.span(), format!("`#[acts_on(..)]` is only allowed {what}"));
                    continue;
                }
                match a.parse_args::<Ident>() {
                    Ok(side) => acts_on = Some(side),
                    Err(_) => self.error(a.span(), "expected `#[acts_on(i)]` naming one agent"),
                }
                continue;
            }
            self.error(
                a.span(),
                "unknown attribute; only doc comments and `#[acts_on(..)]` are allowed",
            );
        }
        acts_on
    }
}

/// Checks a component definition and lowers it into a model. Every mistake is recorded in
/// `errors`; the model is returned in any case, with what failed left out or zero (a failed
/// default is 0, a failed dynamics row 0, a failed term absent), so that the type expanded from
/// it has the interface the definition declares and the rest of the program compiles against
/// it without follow-on errors.
pub fn check(kind: Kind, def: &ComponentDef, errors: &mut Errors) -> Model {
    let construct = format!("{} `{}`", kind.word(), ident_name(&def.name));
    let mut c = Checker {
        kind,
        construct,
        errors,
        graph: Graph::new(),
        declared: HashMap::new(),
        refused: HashSet::new(),
        constants: HashMap::new(),
        sides: Vec::new(),
        constant: HashMap::new(),
    };
    let component_acts_on = c.check_attrs(&def.attrs, kind == Kind::Coupling);

    // Pass 1: declarations, and the constants they generate, in source order.
    let mut own_states: Vec<&NameDecl> = Vec::new();
    let mut own_controls: Vec<&NameDecl> = Vec::new();
    let mut sides_decl = Vec::new();
    let mut param_decls = Vec::new();
    // Inequalities whose option constants collide: dropped without a further error.
    let mut refused_blocks: HashSet<String> = HashSet::new();
    let mut block_seen: HashSet<String> = HashSet::new();
    let mut set_seen: HashSet<String> = HashSet::new();
    let mut wrong_kind_seen = false;
    for item in &def.items {
        match &item.kind {
            ItemKind::States(names) | ItemKind::Controls(names) => {
                let is_state = matches!(item.kind, ItemKind::States(_));
                if kind == Kind::Coupling {
                    // One mistake (the wrong kind of definition): reported at its first item.
                    if !std::mem::replace(&mut wrong_kind_seen, true) {
                        c.error(
                            item.keyword,
                            "a coupling declares states and controls per agent: \
                             `agent i { state x, y; }`",
                        );
                    }
                    c.refused.extend(names.iter().map(|n| ident_name(&n.name)));
                    continue;
                }
                for n in names {
                    let (origin, prefix) = if is_state {
                        (Origin::State, "STATE")
                    } else {
                        (Origin::Control, "CONTROL")
                    };
                    if c.declare_with_constant(&n.name, origin, Some(prefix)) {
                        if is_state {
                            own_states.push(n);
                        } else {
                            own_controls.push(n);
                        }
                    }
                }
            }
            ItemKind::Side(side) => {
                if kind != Kind::Coupling {
                    if !std::mem::replace(&mut wrong_kind_seen, true) {
                        c.error(
                            item.keyword,
                            format!(
                                "`agent {} {{ .. }}` declares a side of a coupling; {}s declare \
                                 `state` and `control` directly",
                                ident_name(&side.name),
                                kind.word()
                            ),
                        );
                    }
                    c.refused.insert(ident_name(&side.name));
                    continue;
                }
                if sides_decl.len() == 2 {
                    c.error(side.name.span(), "a coupling has exactly two agents");
                    c.refused.insert(ident_name(&side.name));
                    continue;
                }
                if c.declare(&side.name, Origin::Side) {
                    sides_decl.push(side);
                }
            }
            ItemKind::Params(ps) => {
                for p in ps {
                    if c.declare_with_constant(&p.name, Origin::Param, Some("P")) {
                        param_decls.push(p);
                    }
                }
            }
            ItemKind::Inequality(name, _, m) => {
                let n = ident_name(name);
                if !block_seen.insert(n.clone()) {
                    continue; // reported as defined twice in pass 2
                }
                let Some(options) = method_options(&ident_name(&m.name)) else {
                    continue; // reported with the method
                };
                for (o, _) in options {
                    let span = m
                        .options
                        .iter()
                        .find(|(k, _)| ident_name(k) == *o)
                        .map_or(name.span(), |(k, _)| k.span());
                    let what = format!("option `{o}` of inequality `{n}`");
                    if !c.claim("P", &format!("{n}.{o}"), &what, span) {
                        refused_blocks.insert(n.clone());
                        break;
                    }
                }
            }
            ItemKind::Equality(name, _) => {
                block_seen.insert(ident_name(name));
            }
            ItemKind::ParamSet(set, _) => {
                let n = ident_name(set);
                if set_seen.insert(n.clone()) {
                    c.claim("PARAMS", &n, &format!("parameter set `{n}`"), set.span());
                }
            }
            _ => {}
        }
    }
    if kind == Kind::Coupling && sides_decl.len() != 2 && c.errors.is_empty() {
        let found = sides_decl.len();
        c.error(
            def.name.span(),
            format!("a coupling needs exactly two agents (`agent i {{ .. }}` and `agent j {{ .. }}`), found {found}"),
        );
    }
    if kind == Kind::Agent && own_states.is_empty() && c.errors.is_empty() {
        c.error(def.name.span(), "an agent needs at least one `state`");
    }

    // Vectors of the graph.
    let t_id = c.graph.scalar("t");
    let t = match c.graph.node(t_id) {
        denmpc_codegen::Node::Var(v) => v.vector,
        _ => unreachable!("a scalar is a variable"),
    };
    let mut sides = Vec::new();
    let to_named = |d: &NameDecl| Named {
        name: ident_name(&d.name),
        doc: doc_text(&d.attrs),
        unit: d.unit.clone(),
    };
    if kind == Kind::Coupling {
        for (k, s) in sides_decl.iter().enumerate() {
            let suffix = if k == 0 { "i" } else { "j" };
            let mut states = Vec::new();
            let mut controls = Vec::new();
            let mut seen: Vec<String> = Vec::new();
            for (n, is_state) in s
                .states
                .iter()
                .map(|n| (n, true))
                .chain(s.controls.iter().map(|n| (n, false)))
            {
                let name = ident_name(&n.name);
                if seen.contains(&name) {
                    c.error(
                        n.name.span(),
                        format!("agent `{}` declares `{name}` twice", ident_name(&s.name)),
                    );
                    continue;
                }
                seen.push(name);
                if is_state {
                    states.push(to_named(n));
                } else {
                    controls.push(to_named(n));
                }
            }
            let x = c.graph.vector(&format!("x{suffix}"), states.len());
            let u = c.graph.vector(&format!("u{suffix}"), controls.len());
            sides.push(SideModel {
                name: ident_name(&s.name),
                states,
                controls,
                x,
                u,
            });
        }
        // A coupling without two agents still expands with two sides (no follow-on errors).
        for (k, fallback) in ["i", "j"].into_iter().enumerate().skip(sides.len()) {
            let suffix = if k == 0 { "i" } else { "j" };
            let x = c.graph.vector(&format!("x{suffix}"), 0);
            let u = c.graph.vector(&format!("u{suffix}"), 0);
            sides.push(SideModel {
                name: fallback.to_string(),
                states: Vec::new(),
                controls: Vec::new(),
                x,
                u,
            });
        }
        c.sides = sides_decl.iter().map(|s| ident_name(&s.name)).collect();
    } else {
        let x = c.graph.vector("x", own_states.len());
        let u = c.graph.vector("u", own_controls.len());
        sides.push(SideModel {
            name: ident_name(&def.name),
            states: own_states.iter().map(|d| to_named(d)).collect(),
            controls: own_controls.iter().map(|d| to_named(d)).collect(),
            x,
            u,
        });
    }

    // Parameter defaults and method options, evaluated as constants.
    let mut const_env: Env = c
        .declared
        .iter()
        .map(|(n, (o, _))| (n.clone(), Binding::NotConstant(*o)))
        .collect();
    for n in ["t", "states", "controls"] {
        const_env.insert(n.into(), Binding::NotConstant(Origin::Builtin));
    }
    for n in &c.refused {
        const_env.insert(n.clone(), Binding::Poisoned);
    }
    let pi = c.graph.constant(std::f64::consts::PI);
    const_env.insert(
        "pi".into(),
        Binding::Value(Value::Scalar(pi), Origin::Builtin),
    );
    // (model, is a vector, default evaluated): a failed default is a scalar 0 whose uses are
    // skipped.
    let mut params: Vec<(ParamModel, bool, bool)> = Vec::new();
    let mut defaults = Vec::new();
    for p in &param_decls {
        let name = ident_name(&p.name);
        let what = format!("the default of parameter `{name}`");
        let (values, is_vector, ok) = match c.lowerer().constant(&const_env, &p.default, &what) {
            Ok(v) if v.is_empty() => {
                c.error(
                    p.default.span(),
                    format!(
                        "parameter `{name}` has no entries; a parameter is a number or a \
                         vector of at least one"
                    ),
                );
                (vec![0.0], false, false)
            }
            Ok(v) => {
                let is_vector = !matches!(
                    c.lowerer().expr(&const_env, &p.default),
                    Ok(Value::Scalar(_))
                );
                (v, is_vector, true)
            }
            Err(_) => (vec![0.0], false, false),
        };
        params.push((
            ParamModel {
                name,
                offset: defaults.len(),
                len: values.len(),
                doc: doc_text(&p.attrs),
            },
            is_vector,
            ok,
        ));
        defaults.extend(values);
    }
    // Method parameters follow the user's parameters.
    let mut methods: HashMap<String, Method> = HashMap::new();
    let mut method_seen: HashSet<String> = HashSet::new();
    for item in &def.items {
        if let ItemKind::Inequality(name, _, m) = &item.kind {
            let n = ident_name(name);
            if refused_blocks.contains(&n) || !method_seen.insert(n.clone()) {
                continue;
            }
            if let Some(method) =
                method_params(&mut c, &const_env, name, m, &mut params, &mut defaults)
            {
                methods.insert(n, method);
            }
        }
    }
    let p = c.graph.vector("p", defaults.len());

    // Named parameter sets.
    let mut param_sets: Vec<(String, String, Vec<f64>)> = Vec::new();
    for item in &def.items {
        let ItemKind::ParamSet(set_ident, values) = &item.kind else {
            continue;
        };
        let set = ident_name(set_ident);
        if param_sets.iter().any(|(n, _, _)| set == *n) {
            c.error(
                set_ident.span(),
                format!("parameter set `{set}` is defined twice"),
            );
            continue;
        }
        let mut v = defaults.clone();
        let mut assigned: Vec<String> = Vec::new();
        for (name, value) in values {
            let key = ident_name(name);
            let Some((pm, _, ok)) = params.iter().find(|(p, _, _)| p.name == key) else {
                if c.refused.contains(&key) {
                    continue;
                }
                let what = c.declared.get(&key).map(|(o, _)| o.describe());
                let msg = match what {
                    Some(what) => {
                        format!("parameter set `{set}`: `{key}` is {what}, not a parameter")
                    }
                    None => format!("parameter set `{set}`: unknown parameter `{key}`"),
                };
                c.error(name.span(), msg);
                continue;
            };
            if assigned.contains(&key) {
                c.error(
                    name.span(),
                    format!("parameter set `{set}`: `{key}` is set twice"),
                );
                continue;
            }
            assigned.push(key.clone());
            let (offset, len, ok) = (pm.offset, pm.len, *ok);
            let what = format!("the value of `{key}` in parameter set `{set}`");
            let Ok(values) = c.lowerer().constant(&const_env, value, &what) else {
                continue;
            };
            if !ok {
                continue; // the length of a failed default is unknown
            }
            if values.len() != len {
                c.error(
                    value.span(),
                    format!(
                        "parameter set `{set}`: `{key}` has {len} entries, this value has {}",
                        values.len()
                    ),
                );
                continue;
            }
            v[offset..offset + len].copy_from_slice(&values);
        }
        param_sets.push((set, doc_text(&item.attrs), v));
    }
    // A set whose constant name was refused is not emitted (its name collides).
    param_sets.retain(|(n, _, _)| {
        c.constants
            .get(&format!("PARAMS_{}", n.to_uppercase()))
            .is_some_and(|w| *w == format!("parameter set `{n}`"))
    });

    // The environment of expressions.
    let mut env = Env::new();
    env.insert(
        "pi".into(),
        Binding::Value(Value::Scalar(pi), Origin::Builtin),
    );
    let t_node = c.graph.var(t, 0);
    env.insert(
        "t".into(),
        Binding::Value(Value::Scalar(t_node), Origin::Builtin),
    );
    for (pm, is_vector, ok) in &params {
        if pm.name.contains('.') {
            continue;
        }
        if !ok {
            env.insert(pm.name.clone(), Binding::Poisoned);
            continue;
        }
        let entries: Vec<Id> = (pm.offset..pm.offset + pm.len)
            .map(|k| c.graph.var(p, k))
            .collect();
        let v = if *is_vector {
            Value::Vector(entries)
        } else {
            Value::Scalar(entries[0])
        };
        env.insert(pm.name.clone(), Binding::Value(v, Origin::Param));
    }
    if kind == Kind::Coupling {
        for s in sides.iter().take(sides_decl.len()) {
            let xs = c.graph.vars(s.x);
            let us = c.graph.vars(s.u);
            let binding = SideBinding {
                name: s.name.clone(),
                states: s.states.iter().map(|n| n.name.clone()).zip(xs).collect(),
                controls: s.controls.iter().map(|n| n.name.clone()).zip(us).collect(),
            };
            env.insert(s.name.clone(), Binding::Side(Rc::new(binding)));
        }
    } else {
        let s = &sides[0];
        let xs = c.graph.vars(s.x);
        let us = c.graph.vars(s.u);
        env.insert(
            "states".into(),
            Binding::Value(Value::Vector(xs.clone()), Origin::Builtin),
        );
        env.insert(
            "controls".into(),
            Binding::Value(Value::Vector(us.clone()), Origin::Builtin),
        );
        for (n, &id) in s.states.iter().zip(&xs) {
            env.insert(
                n.name.clone(),
                Binding::Value(Value::Scalar(id), Origin::State),
            );
        }
        for (n, &id) in s.controls.iter().zip(&us) {
            env.insert(
                n.name.clone(),
                Binding::Value(Value::Scalar(id), Origin::Control),
            );
        }
    }
    // A refused declaration (a reserved or colliding name) makes its uses silent, even where
    // the name is a built-in (`state states;` then `states` means that state, not the vector).
    for n in &c.refused {
        env.insert(n.clone(), Binding::Poisoned);
    }

    // Pass 2: definitions, in source order.
    let zero = c.graph.constant(0.0);
    let mut stage = Cost {
        both: zero,
        i_only: zero,
    };
    let mut final_cost = Cost {
        both: zero,
        i_only: zero,
    };
    let mut final_seen: Option<Span> = None;
    let mut dynamics: Option<Vec<Id>> = None;
    let mut dynamics_seen = false;
    let mut equalities = Vec::new();
    let mut inequalities = Vec::new();
    let mut block_names: Vec<String> = Vec::new();
    let mut n_eq = 0;
    let mut n_in = 0;
    for item in &def.items {
        let allow = kind == Kind::Coupling
            && matches!(
                item.kind,
                ItemKind::StageCost(_)
                    | ItemKind::FinalCost(_)
                    | ItemKind::Equality(..)
                    | ItemKind::Inequality(..)
            );
        let acts_on = c
            .check_attrs(&item.attrs, allow)
            .or(component_acts_on.clone());
        let i_only = match &acts_on {
            None => false,
            Some(side)
                if sides_decl
                    .first()
                    .is_some_and(|s| ident_name(side) == ident_name(&s.name)) =>
            {
                true
            }
            Some(side) => {
                let side_name = ident_name(side);
                let names: Vec<&str> = c.sides.iter().map(String::as_str).collect();
                let msg = if names.get(1).is_some_and(|s| side_name == *s) {
                    format!(
                        "`#[acts_on({side_name})]`: only the first agent (`{}`) can be the acting \
                         side; swap the agents' order",
                        names.first().unwrap_or(&"i")
                    )
                } else {
                    format!(
                        "`#[acts_on({side_name})]` names no agent of this coupling ({})",
                        names.join(", ")
                    )
                };
                c.error(side.span(), msg);
                false
            }
        };
        match &item.kind {
            ItemKind::Let(LetPattern::Name(name), value) => {
                if !c.declare(name, Origin::Let) {
                    continue;
                }
                let b = match c.lowerer().let_value(&env, value) {
                    Ok(v) => Binding::Value(v, Origin::Let),
                    Err(_) => Binding::Poisoned,
                };
                env.insert(ident_name(name), b);
            }
            ItemKind::Let(LetPattern::Tuple(names), value) => {
                let declared: Vec<bool> = names.iter().map(|n| c.declare(n, Origin::Let)).collect();
                let values = destructure(&mut c, &env, names.len(), value);
                for (k, name) in names.iter().enumerate() {
                    if !declared[k] {
                        continue;
                    }
                    let b = match &values {
                        Some(v) => Binding::Value(v[k].clone(), Origin::Let),
                        None => Binding::Poisoned,
                    };
                    env.insert(ident_name(name), b);
                }
            }
            ItemKind::Dynamics(d) => {
                if kind != Kind::Agent {
                    c.error(
                        item.keyword,
                        format!(
                            "a {} has no dynamics; dynamics belong to an agent",
                            kind.word()
                        ),
                    );
                    continue;
                }
                if dynamics_seen {
                    c.error(item.keyword, "`dynamics` is defined twice");
                    continue;
                }
                dynamics_seen = true;
                // Split over two blocks, neither block is missing an equation: only the
                // second block is the mistake.
                let complete = def
                    .items
                    .iter()
                    .filter(|i| matches!(i.kind, ItemKind::Dynamics(_)))
                    .count()
                    == 1;
                dynamics = lower_dynamics(&mut c, &env, &sides[0], d, item.keyword, complete);
            }
            ItemKind::StageCost(e) | ItemKind::FinalCost(e) => {
                let is_final = matches!(item.kind, ItemKind::FinalCost(_));
                let what = if is_final { "final_cost" } else { "stage_cost" };
                if is_final {
                    if let Some(_prev) = final_seen {
                        c.error(
                            item.keyword,
                            "`final_cost` is defined twice; add the terms in one expression",
                        );
                        continue;
                    }
                    final_seen = Some(item.keyword);
                }
                let Ok(v) = c.lowerer().scalar(&env, e, &format!("`{what}`")) else {
                    continue;
                };
                if is_final && let Some(ctrl) = control_dependency(&c.graph, v, &sides) {
                    let span = control_span(&mut c, &env, e, &sides);
                    c.error(
                        span,
                        format!("`final_cost` depends on control `{ctrl}`; V may only depend on states, parameters and t"),
                    );
                    continue;
                }
                let target = if is_final {
                    &mut final_cost
                } else {
                    &mut stage
                };
                if i_only {
                    target.i_only = c.graph.add(target.i_only, v);
                } else {
                    target.both = c.graph.add(target.both, v);
                }
            }
            ItemKind::Equality(name, e) | ItemKind::Inequality(name, e, _) => {
                let is_eq = matches!(item.kind, ItemKind::Equality(..));
                let label = if is_eq { "equality" } else { "inequality" };
                let n = ident_name(name);
                if block_names.contains(&n) {
                    c.error(name.span(), format!("constraint `{n}` is defined twice"));
                    continue;
                }
                block_names.push(n.clone());
                if refused_blocks.contains(&n) {
                    continue; // its option constants collide (reported in pass 1)
                }
                let Some(rows) = lower_constraint(&mut c, &env, e, is_eq, label, &n) else {
                    continue;
                };
                if rows.is_empty() {
                    c.error(e.span(), format!("{label} `{n}` has no rows"));
                    continue;
                }
                let len = rows.len();
                if is_eq {
                    equalities.push(Block {
                        name: n,
                        offset: n_eq,
                        rows,
                        i_only,
                        method: None,
                    });
                    n_eq += len;
                } else {
                    let Some(&method) = methods.get(&n) else {
                        continue; // its method was reported in pass 1
                    };
                    inequalities.push(Block {
                        name: n,
                        offset: n_in,
                        rows,
                        i_only,
                        method: Some(method),
                    });
                    n_in += len;
                }
            }
            _ => {}
        }
    }
    if kind == Kind::Agent && !dynamics_seen && !own_states.is_empty() {
        c.error(
            def.name.span(),
            "an agent needs `dynamics { .. }` defining the derivative of every state",
        );
    }
    if kind != Kind::Agent
        && c.errors.is_empty()
        && c.graph.is_const(stage.both, 0.0)
        && c.graph.is_const(stage.i_only, 0.0)
        && final_seen.is_none()
        && equalities.is_empty()
        && inequalities.is_empty()
    {
        c.error(def.name.span(), "defines no cost and no constraint");
    }
    let nx = sides[0].states.len();
    let dynamics = match dynamics {
        Some(rows) if rows.len() == nx => rows,
        _ if kind == Kind::Agent => vec![zero; nx],
        _ => Vec::new(),
    };
    Model {
        kind,
        name: def.name.clone(),
        vis: def.vis.clone(),
        doc: doc_text(&def.attrs),
        graph: c.graph,
        t,
        p,
        sides,
        params: params.into_iter().map(|(p, _, _)| p).collect(),
        defaults,
        param_sets,
        dynamics,
        stage_cost: stage,
        final_cost,
        equalities,
        inequalities,
    }
}

/// Appends the parameters of an inequality's method and returns the method with their offsets.
/// A failed option is reported and takes its default (the parameter exists either way); an
/// unknown method gives `None`.
fn method_params(
    c: &mut Checker<'_>,
    const_env: &Env,
    ineq: &Ident,
    m: &MethodDef,
    params: &mut Vec<(ParamModel, bool, bool)>,
    defaults: &mut Vec<f64>,
) -> Option<Method> {
    let ineq = ident_name(ineq);
    let method = ident_name(&m.name);
    let Some(options) = method_options(&method) else {
        c.error(
            m.name.span(),
            format!(
                "inequality `{ineq}`: unknown handling `{method}`; use `barrier(weight, delta)`, \
                 `auxiliary(reward, nu_min)` or `sigmoid(kappa_h, kappa_a)`"
            ),
        );
        return None;
    };
    let mut values: Vec<f64> = options.iter().map(|(_, d)| *d).collect();
    let mut seen: Vec<String> = Vec::new();
    for (name, value) in &m.options {
        let n = ident_name(name);
        let Some(k) = options.iter().position(|(o, _)| *o == n) else {
            let valid: Vec<&str> = options.iter().map(|(o, _)| *o).collect();
            c.error(
                name.span(),
                format!(
                    "inequality `{ineq}`: `{method}` has no option `{n}` (options: {})",
                    valid.join(", ")
                ),
            );
            continue;
        };
        if seen.contains(&n) {
            c.error(
                name.span(),
                format!("inequality `{ineq}`: option `{n}` given twice"),
            );
            continue;
        }
        seen.push(n.clone());
        match c
            .lowerer()
            .constant(const_env, value, &format!("option `{n}`"))
        {
            Ok(v) if v.len() == 1 => {
                // Written so that NaN (never produced by constant folding) also fails.
                if v[0].partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
                    c.error(
                        value.span(),
                        format!("inequality `{ineq}`: option `{n}` must be positive"),
                    );
                } else {
                    values[k] = v[0];
                }
            }
            Ok(_) => {
                c.error(
                    value.span(),
                    format!("inequality `{ineq}`: option `{n}` must be a scalar"),
                );
            }
            Err(_) => {}
        }
    }
    let base = defaults.len();
    for ((o, _), v) in options.iter().zip(&values) {
        params.push((
            ParamModel {
                name: format!("{ineq}.{o}"),
                offset: defaults.len(),
                len: 1,
                doc: format!("`{method}` option `{o}` of inequality `{ineq}`"),
            },
            false,
            true,
        ));
        defaults.push(*v);
    }
    Some(match method.as_str() {
        "barrier" => Method::Barrier {
            weight: base,
            delta: base + 1,
        },
        "auxiliary" => Method::Auxiliary {
            reward: base,
            nu_min: base + 1,
            adapt_reward: !seen.iter().any(|n| n == "reward"),
        },
        _ => Method::Sigmoid {
            kappa_h: base,
            kappa_a: base + 1,
        },
    })
}

fn lower_dynamics(
    c: &mut Checker<'_>,
    env: &Env,
    side: &SideModel,
    d: &DynamicsDef,
    keyword: Span,
    complete: bool,
) -> Option<Vec<Id>> {
    let n = side.states.len();
    match d {
        DynamicsDef::Vector(e) => {
            let rows = c.lowerer().rows(env, e, "`dynamics`").ok()?;
            if rows.len() != n && complete {
                c.error(
                    e.span(),
                    format!(
                        "`dynamics` has {} entries but the agent has {n} states",
                        rows.len()
                    ),
                );
                return None;
            }
            Some(rows)
        }
        DynamicsDef::Named(eqs) => {
            let mut rows: Vec<Option<Id>> = vec![None; n];
            let mut failed = false;
            for (name, e) in eqs {
                let key = ident_name(name);
                let Some(k) = side.states.iter().position(|s| s.name == key) else {
                    if c.refused.contains(&key) {
                        failed = true; // its declaration was refused and reported
                        continue;
                    }
                    let msg = match c.declared.get(&key) {
                        Some((origin, _)) => format!(
                            "`{key}` is {}, not a state; `dynamics` defines the derivative of each state",
                            origin.describe()
                        ),
                        None => format!("`dynamics`: unknown state `{key}`"),
                    };
                    c.error(name.span(), msg);
                    failed = true;
                    continue;
                };
                if rows[k].is_some() {
                    c.error(
                        name.span(),
                        format!("`dynamics`: state `{key}` has two equations"),
                    );
                    failed = true;
                    continue;
                }
                match c
                    .lowerer()
                    .scalar(env, e, &format!("the derivative of `{key}`"))
                {
                    Ok(v) => rows[k] = Some(v),
                    Err(_) => failed = true,
                }
            }
            if failed {
                return None;
            }
            let missing: Vec<&str> = side
                .states
                .iter()
                .zip(&rows)
                .filter(|(_, r)| r.is_none())
                .map(|(s, _)| s.name.as_str())
                .collect();
            if !missing.is_empty() {
                if !complete {
                    return None;
                }
                c.error(
                    keyword,
                    format!(
                        "`dynamics` has {} equation{} but the agent has {n} states: no equation for `{}`",
                        n - missing.len(),
                        if n - missing.len() == 1 { "" } else { "s" },
                        missing.join("`, `")
                    ),
                );
                return None;
            }
            Some(rows.into_iter().flatten().collect())
        }
    }
}

/// Lowers `a == b` (equality) or `a <= b` / `a >= b` (inequality) to residual rows.
fn lower_constraint(
    c: &mut Checker<'_>,
    env: &Env,
    e: &Expr,
    is_eq: bool,
    label: &str,
    name: &str,
) -> Option<Vec<Id>> {
    let Expr::Binary(b) = e else {
        let form = if is_eq {
            "`a == b`"
        } else {
            "`a <= b` or `a >= b`"
        };
        c.error(
            e.span(),
            format!("{label} `{name}` must have the form {form}"),
        );
        return None;
    };
    let flip = match (&b.op, is_eq) {
        (BinOp::Eq(_), true) | (BinOp::Le(_), false) => false,
        (BinOp::Ge(_), false) => true,
        (BinOp::Lt(_) | BinOp::Gt(_), false) => {
            c.error(
                b.op.span(),
                format!("inequality `{name}`: strict comparisons are not distinguished; write `<=` or `>=`"),
            );
            return None;
        }
        _ => {
            let form = if is_eq {
                "`a == b`"
            } else {
                "`a <= b` or `a >= b`"
            };
            c.error(
                b.op.span(),
                format!("{label} `{name}` must have the form {form}"),
            );
            return None;
        }
    };
    let what = format!("each side of {label} `{name}`");
    let l = c.lowerer().expr(env, &b.left);
    let r = c.lowerer().expr(env, &b.right);
    let (l, r) = (l.ok()?, r.ok()?);
    let rows = |v: Value| match v {
        Value::Scalar(s) => Some(vec![s]),
        Value::Vector(v) => Some(v),
        _ => None,
    };
    let (Some(mut lr), Some(mut rr)) = (rows(l), rows(r)) else {
        c.error(e.span(), format!("{what} must be a scalar or a vector"));
        return None;
    };
    if lr.len() == 1 && rr.len() > 1 {
        lr = vec![lr[0]; rr.len()];
    }
    if rr.len() == 1 && lr.len() > 1 {
        rr = vec![rr[0]; lr.len()];
    }
    if lr.len() != rr.len() {
        c.error(
            b.op.span(),
            format!(
                "{label} `{name}` compares vectors of lengths {} and {}",
                lr.len(),
                rr.len()
            ),
        );
        return None;
    }
    let g = &mut c.graph;
    Some(
        lr.into_iter()
            .zip(rr)
            .map(|(a, b)| if flip { g.sub(b, a) } else { g.sub(a, b) })
            .collect(),
    )
}

fn control_dependency(g: &Graph, v: Id, sides: &[SideModel]) -> Option<String> {
    for s in sides {
        if g.depends_on(v, s.u) {
            let vars = g.reachable(&[v]);
            for id in vars {
                if let denmpc_codegen::Node::Var(var) = g.node(id)
                    && var.vector == s.u
                {
                    return s.controls.get(var.index as usize).map(|n| n.name.clone());
                }
            }
        }
    }
    None
}

/// The smallest part of `e` that depends on a control (the control itself, or the `let` name
/// or call that brings it in), for an error marked where the control enters.
fn control_span(c: &mut Checker<'_>, env: &Env, e: &Expr, sides: &[SideModel]) -> Span {
    let depends = |c: &mut Checker<'_>, sub: &Expr| -> bool {
        let mut sink = Errors::default();
        let mut l = Lowerer {
            graph: &mut c.graph,
            construct: String::new(),
            errors: &mut sink,
            sides: &c.sides,
            constant: &mut c.constant,
        };
        let ids = match l.expr(env, sub) {
            Ok(Value::Scalar(s)) => vec![s],
            Ok(Value::Vector(v)) => v,
            Ok(Value::Matrix(m)) => m.into_iter().flatten().collect(),
            _ => Vec::new(),
        };
        ids.iter()
            .any(|&id| sides.iter().any(|s| c.graph.depends_on(id, s.u)))
    };
    let mut cur = e;
    'descend: loop {
        let children: Vec<&Expr> = match cur {
            Expr::Paren(p) => vec![&p.expr],
            Expr::Group(g) => vec![&g.expr],
            Expr::Unary(u) => vec![&u.expr],
            Expr::Binary(b) => vec![&b.left, &b.right],
            Expr::Array(a) => a.elems.iter().collect(),
            Expr::Repeat(r) => vec![&r.expr],
            Expr::Index(i) => vec![&i.expr],
            Expr::Call(call) => call.args.iter().collect(),
            Expr::MethodCall(m) => std::iter::once(&*m.receiver).chain(&m.args).collect(),
            _ => Vec::new(),
        };
        for child in children {
            if depends(c, child) {
                cur = child;
                continue 'descend;
            }
        }
        return cur.span();
    }
}

/// The values of `let (a, b, ..) = value;`: a tuple of as many expressions, or a vector of as
/// many entries.
fn destructure(c: &mut Checker<'_>, env: &Env, n: usize, value: &Expr) -> Option<Vec<Value>> {
    if let Expr::Tuple(t) = value {
        if t.elems.len() != n {
            c.error(
                value.span(),
                format!(
                    "`let` binds {n} names but the tuple has {} values",
                    t.elems.len()
                ),
            );
            return None;
        }
        let mut out = Vec::new();
        let mut failed = false;
        for e in &t.elems {
            match c.lowerer().expr(env, e) {
                Ok(v) => out.push(v),
                Err(_) => failed = true,
            }
        }
        return (!failed).then_some(out);
    }
    match c.lowerer().expr(env, value).ok()? {
        Value::Vector(v) if v.len() == n => Some(v.into_iter().map(Value::Scalar).collect()),
        other => {
            let shape = other.shape();
            c.error(
                value.span(),
                format!("`let` binds {n} names but the value is {shape}; use a tuple or a vector of length {n}"),
            );
            None
        }
    }
}
