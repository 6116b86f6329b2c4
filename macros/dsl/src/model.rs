//! Validation: from the syntax tree of one component to its checked model, with every
//! expression lowered into one shared graph of the symbolic engine.

use std::collections::HashMap;
use std::rc::Rc;

use denmpc_codegen::{Graph, Id, VectorId};
use proc_macro2::Span;
use syn::spanned::Spanned;
use syn::{Attribute, BinOp, Expr, Ident, Visibility};

use crate::ast::{ComponentDef, DynamicsDef, ItemKind, LetPattern, MethodDef, NameDecl, doc_text};
use crate::lower::{Binding, Env, Errors, Lowerer, Origin, SideBinding, Value};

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
}

const RESERVED: &[(&str, &str)] = &[
    ("t", "time"),
    ("pi", "the constant pi"),
    ("states", "the state vector"),
    ("controls", "the control vector"),
];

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
        }
    }

    /// Registers a new name; reports duplicates and reserved names.
    fn declare(&mut self, ident: &Ident, origin: Origin) -> bool {
        let name = ident.to_string();
        if let Some((_, what)) = RESERVED.iter().find(|(r, _)| *r == name) {
            self.error(
                ident.span(),
                format!("`{name}` is reserved ({what}); choose another name"),
            );
            return false;
        }
        if let Some((prev, _)) = self.declared.get(&name) {
            let prev = prev.describe();
            self.error(
                ident.span(),
                format!("`{name}` is already declared as {prev}"),
            );
            return false;
        }
        self.declared.insert(name, (origin, ident.span()));
        true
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

/// Checks a component definition and lowers it. Returns `None` if any error was reported.
pub fn check(kind: Kind, def: &ComponentDef, errors: &mut Errors) -> Option<Model> {
    let construct = format!("{} `{}`", kind.word(), def.name);
    let mut c = Checker {
        kind,
        construct,
        errors,
        graph: Graph::new(),
        declared: HashMap::new(),
    };
    let component_acts_on = c.check_attrs(&def.attrs, kind == Kind::Coupling);

    // Pass 1: declarations.
    let mut own_states: Vec<&NameDecl> = Vec::new();
    let mut own_controls: Vec<&NameDecl> = Vec::new();
    let mut sides_decl = Vec::new();
    let mut param_decls = Vec::new();
    for item in &def.items {
        match &item.kind {
            ItemKind::States(names) | ItemKind::Controls(names) => {
                let is_state = matches!(item.kind, ItemKind::States(_));
                if kind == Kind::Coupling {
                    c.error(
                        item.keyword,
                        "a coupling declares states and controls per agent: \
                         `agent i { state x, y; }`",
                    );
                    continue;
                }
                for n in names {
                    let origin = if is_state {
                        Origin::State
                    } else {
                        Origin::Control
                    };
                    if c.declare(&n.name, origin) {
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
                    c.error(
                        item.keyword,
                        format!(
                            "`agent {} {{ .. }}` declares a side of a coupling; {}s declare \
                             `state` and `control` directly",
                            side.name,
                            kind.word()
                        ),
                    );
                    continue;
                }
                if sides_decl.len() == 2 {
                    c.error(side.name.span(), "a coupling has exactly two agents");
                    continue;
                }
                if c.declare(&side.name, Origin::Builtin) {
                    sides_decl.push(side);
                }
            }
            ItemKind::Params(ps) => {
                for p in ps {
                    if c.declare(&p.name, Origin::Param) {
                        param_decls.push(p);
                    }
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
        name: d.name.to_string(),
        doc: doc_text(&d.attrs),
        unit: d.unit.clone(),
    };
    if kind == Kind::Coupling {
        for (k, s) in sides_decl.iter().enumerate() {
            let suffix = if k == 0 { "i" } else { "j" };
            let mut states = Vec::new();
            let mut controls = Vec::new();
            let mut seen: Vec<String> = Vec::new();
            for n in s.states.iter().chain(&s.controls) {
                let name = n.name.to_string();
                if seen.contains(&name) {
                    c.error(
                        n.name.span(),
                        format!("agent `{}` declares `{name}` twice", s.name),
                    );
                }
                seen.push(name);
            }
            states.extend(s.states.iter().map(to_named));
            controls.extend(s.controls.iter().map(to_named));
            let x = c.graph.vector(&format!("x{suffix}"), states.len());
            let u = c.graph.vector(&format!("u{suffix}"), controls.len());
            sides.push(SideModel {
                name: s.name.to_string(),
                states,
                controls,
                x,
                u,
            });
        }
    } else {
        let x = c.graph.vector("x", own_states.len());
        let u = c.graph.vector("u", own_controls.len());
        sides.push(SideModel {
            name: def.name.to_string(),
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
    let pi = c.graph.constant(std::f64::consts::PI);
    const_env.insert(
        "pi".into(),
        Binding::Value(Value::Scalar(pi), Origin::Builtin),
    );
    let mut params = Vec::new();
    let mut defaults = Vec::new();
    for p in &param_decls {
        let what = format!("the default of parameter `{}`", p.name);
        let Ok(values) = c.lowerer().constant(&const_env, &p.default, &what) else {
            continue;
        };
        let is_vector = !matches!(
            c.lowerer().expr(&const_env, &p.default),
            Ok(Value::Scalar(_))
        );
        params.push((
            ParamModel {
                name: p.name.to_string(),
                offset: defaults.len(),
                len: values.len(),
                doc: doc_text(&p.attrs),
            },
            is_vector,
        ));
        defaults.extend(values);
    }
    // Method parameters follow the user's parameters.
    let mut methods: HashMap<String, Method> = HashMap::new();
    for item in &def.items {
        if let ItemKind::Inequality(name, _, m) = &item.kind
            && let Some(method) =
                method_params(&mut c, &const_env, name, m, &mut params, &mut defaults)
        {
            methods.insert(name.to_string(), method);
        }
    }
    let p = c.graph.vector("p", defaults.len());

    // Named parameter sets.
    let mut param_sets: Vec<(String, String, Vec<f64>)> = Vec::new();
    for item in &def.items {
        let ItemKind::ParamSet(set, values) = &item.kind else {
            continue;
        };
        if param_sets.iter().any(|(n, _, _)| set == n) {
            c.error(
                set.span(),
                format!("parameter set `{set}` is defined twice"),
            );
            continue;
        }
        let mut v = defaults.clone();
        let mut assigned: Vec<String> = Vec::new();
        for (name, value) in values {
            let key = name.to_string();
            let Some((pm, _)) = params.iter().find(|(p, _)| p.name == key) else {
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
            let (offset, len) = (pm.offset, pm.len);
            let what = format!("the value of `{key}` in parameter set `{set}`");
            let Ok(values) = c.lowerer().constant(&const_env, value, &what) else {
                continue;
            };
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
        param_sets.push((set.to_string(), doc_text(&item.attrs), v));
    }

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
    for (pm, is_vector) in &params {
        let entries: Vec<Id> = (pm.offset..pm.offset + pm.len)
            .map(|k| c.graph.var(p, k))
            .collect();
        let v = if *is_vector {
            Value::Vector(entries)
        } else {
            Value::Scalar(entries[0])
        };
        if !pm.name.contains('.') {
            env.insert(pm.name.clone(), Binding::Value(v, Origin::Param));
        }
    }
    if kind == Kind::Coupling {
        for s in &sides {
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
        env.insert(
            "states".into(),
            Binding::Value(Value::Vector(xs), Origin::Builtin),
        );
        env.insert(
            "controls".into(),
            Binding::Value(Value::Vector(us), Origin::Builtin),
        );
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
            Some(side) if sides.first().is_some_and(|s| *side == s.name) => true,
            Some(side) => {
                let names: Vec<&str> = sides.iter().map(|s| s.name.as_str()).collect();
                let msg = if sides.get(1).is_some_and(|s| *side == s.name) {
                    format!(
                        "`#[acts_on({side})]`: only the first agent (`{}`) can be the acting \
                         side; swap the agents' order",
                        names.first().unwrap_or(&"i")
                    )
                } else {
                    format!(
                        "`#[acts_on({side})]` names no agent of this coupling ({})",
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
                env.insert(name.to_string(), b);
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
                    env.insert(name.to_string(), b);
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
                dynamics = lower_dynamics(&mut c, &env, &sides[0], d, item.keyword);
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
                    c.error(
                        e.span(),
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
                let n = name.to_string();
                if block_names.contains(&n) {
                    c.error(name.span(), format!("constraint `{n}` is defined twice"));
                    continue;
                }
                block_names.push(n.clone());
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
    if !c.errors.is_empty() {
        return None;
    }
    Some(Model {
        kind,
        name: def.name.clone(),
        vis: def.vis.clone(),
        doc: doc_text(&def.attrs),
        graph: c.graph,
        t,
        p,
        sides,
        params: params.into_iter().map(|(p, _)| p).collect(),
        defaults,
        param_sets,
        dynamics: dynamics.unwrap_or_default(),
        stage_cost: stage,
        final_cost,
        equalities,
        inequalities,
    })
}

/// Appends the parameters of an inequality's method and returns the method with their offsets.
fn method_params(
    c: &mut Checker<'_>,
    const_env: &Env,
    ineq: &Ident,
    m: &MethodDef,
    params: &mut Vec<(ParamModel, bool)>,
    defaults: &mut Vec<f64>,
) -> Option<Method> {
    let method = m.name.to_string();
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
    let mut ok = true;
    for (name, value) in &m.options {
        let n = name.to_string();
        let Some(k) = options.iter().position(|(o, _)| *o == n) else {
            let valid: Vec<&str> = options.iter().map(|(o, _)| *o).collect();
            c.error(
                name.span(),
                format!(
                    "inequality `{ineq}`: `{method}` has no option `{n}` (options: {})",
                    valid.join(", ")
                ),
            );
            ok = false;
            continue;
        };
        if seen.contains(&n) {
            c.error(
                name.span(),
                format!("inequality `{ineq}`: option `{n}` given twice"),
            );
            ok = false;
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
                    ok = false;
                }
                values[k] = v[0];
            }
            Ok(_) => {
                c.error(
                    value.span(),
                    format!("inequality `{ineq}`: option `{n}` must be a scalar"),
                );
                ok = false;
            }
            Err(_) => ok = false,
        }
    }
    if !ok {
        return None;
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
) -> Option<Vec<Id>> {
    let n = side.states.len();
    match d {
        DynamicsDef::Vector(e) => {
            let rows = c.lowerer().rows(env, e, "`dynamics`").ok()?;
            if rows.len() != n {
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
                let key = name.to_string();
                let Some(k) = side.states.iter().position(|s| s.name == key) else {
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
