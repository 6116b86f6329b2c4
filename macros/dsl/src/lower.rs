//! Lowering DSL expressions (syn expressions) to nodes of the symbolic engine, with shape
//! checking (scalars, vectors, matrices) and name resolution.
//!
//! Errors are reported once, at the offending token, into [`Errors`]; the failing expression
//! then yields [`Reported`] and everything built on it is silently skipped, so one mistake gives
//! one error, not a cascade.

use std::cell::Cell;
use std::collections::HashMap;
use std::rc::Rc;

use denmpc_codegen::{Graph, Id};
use proc_macro2::Span;
use syn::ext::IdentExt;
use syn::spanned::Spanned;
use syn::{BinOp, Expr, Ident, Lit, UnOp};

/// The name an identifier declares or refers to: raw identifiers (`r#type`) name `type`, as in
/// Rust. Names are data of the component (strings in its `ComponentInfo`, upper-case constants
/// like `STATE_TYPE`), so the `r#` is spelling, not part of the name.
pub fn ident_name(ident: &Ident) -> String {
    ident.unraw().to_string()
}

/// Names with a meaning of their own: what each is.
pub const RESERVED: &[(&str, &str)] = &[
    ("t", "time"),
    ("pi", "the constant pi"),
    ("states", "the state vector"),
    ("controls", "the control vector"),
];

/// The largest repeat count `[a; n]` and the largest `pow` exponent magnitude: beyond them an
/// expression is a mistake (a vector longer than any robot's state, a power that overflows
/// `f64` already at |a| = 2).
pub const MAX_REPEAT: usize = 4096;
/// See [`MAX_REPEAT`].
pub const MAX_EXPONENT: f64 = 1024.0;

/// The method options of the inequality handlings, which are runtime parameters named
/// `inequality.option`, never values in expressions.
const OPTION_NAMES: &[&str] = &["weight", "delta", "reward", "nu_min", "kappa_h", "kappa_a"];

/// The errors of one macro invocation.
#[derive(Default)]
pub struct Errors {
    list: Vec<syn::Error>,
}

impl Errors {
    /// Records an error at `span`.
    pub fn push(&mut self, span: Span, message: impl std::fmt::Display) {
        self.list.push(syn::Error::new(span, message));
    }
    /// Records an error marking all of `tokens` (an expression from its first to its last
    /// token).
    pub fn push_spanned(&mut self, tokens: &dyn quote::ToTokens, message: impl std::fmt::Display) {
        self.list.push(syn::Error::new_spanned(tokens, message));
    }
    /// True if nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }
    /// All errors combined into one (each keeps its own span).
    pub fn into_error(self) -> Option<syn::Error> {
        let mut it = self.list.into_iter();
        let mut first = it.next()?;
        for e in it {
            first.combine(e);
        }
        Some(first)
    }
    /// The messages, for unit tests.
    pub fn messages(&self) -> Vec<String> {
        self.list.iter().map(|e| e.to_string()).collect()
    }
}

/// Marker: the error was already reported.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Reported;

/// Result of lowering.
pub type Lowered<T> = Result<T, Reported>;

/// The value of an expression.
#[derive(Clone)]
pub enum Value {
    /// A scalar.
    Scalar(Id),
    /// A column vector.
    Vector(Vec<Id>),
    /// A matrix, row major.
    Matrix(Vec<Vec<Id>>),
    /// A closure `|a, b| expr` bound by `let`.
    Closure(Rc<Closure>),
}

impl Value {
    /// Human-readable shape for error messages.
    pub fn shape(&self) -> String {
        match self {
            Value::Scalar(_) => "a scalar".into(),
            Value::Vector(v) => format!("a vector of length {}", v.len()),
            Value::Matrix(m) => {
                format!("a {}x{} matrix", m.len(), m.first().map_or(0, |r| r.len()))
            }
            Value::Closure(_) => "a function".into(),
        }
    }
}

/// A closure defined with `let name = |a, b| expr;`, expanded inline at each call.
pub struct Closure {
    /// Parameter names.
    pub params: Vec<Ident>,
    /// Body.
    pub body: Expr,
    /// Names visible where it was defined.
    pub env: Env,
    /// Set when a call failed inside the body: the mistake is reported at the first call only.
    pub failed: Cell<bool>,
}

/// What a name refers to.
#[derive(Clone)]
pub enum Binding {
    /// A value, with what kind of name it is.
    Value(Value, Origin),
    /// The binding's definition failed; uses are skipped without a further error.
    Poisoned,
    /// A coupling side `i` or `j`: `i.x` reads state `x` of that agent.
    Side(Rc<SideBinding>),
    /// A declared name that cannot appear in a constant (parameter defaults, options).
    NotConstant(Origin),
}

/// The kind of a named value, for messages and assignment rules.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Origin {
    /// A state.
    State,
    /// A control.
    Control,
    /// A runtime parameter.
    Param,
    /// A `let` binding.
    Let,
    /// A built-in (`t`, `pi`, `states`, `controls`).
    Builtin,
    /// An agent of a coupling (`agent i { .. }`).
    Side,
}

impl Origin {
    /// Article and noun, e.g. "a parameter".
    pub fn describe(self) -> &'static str {
        match self {
            Origin::State => "a state",
            Origin::Control => "a control",
            Origin::Param => "a parameter",
            Origin::Let => "a `let` binding",
            Origin::Builtin => "a built-in name",
            Origin::Side => "an agent of this coupling",
        }
    }
}

/// The names a coupling side exposes.
pub struct SideBinding {
    /// Side name.
    pub name: String,
    /// `(name, node)` of each declared state.
    pub states: Vec<(String, Id)>,
    /// `(name, node)` of each declared control.
    pub controls: Vec<(String, Id)>,
}

/// Names in scope.
pub type Env = HashMap<String, Binding>;

/// Built-in functions: name, arity (None = variable), description.
const BUILTINS: &[(&str, &str)] = &[
    ("sin", "sin(a)"),
    ("cos", "cos(a)"),
    ("tan", "tan(a)"),
    ("tanh", "tanh(a)"),
    ("exp", "exp(a)"),
    ("ln", "ln(a)"),
    ("sqrt", "sqrt(a)"),
    ("abs", "abs(a)"),
    ("atan2", "atan2(y, x)"),
    ("sig", "sig(c, a) = 1 / (1 + exp(-a c))"),
    ("pow", "pow(a, e) with a constant exponent e"),
    ("sq", "sq(a) = a * a"),
    ("dot", "dot(a, b)"),
    ("norm", "norm(v), the Euclidean norm"),
    ("norm2", "norm2(v), the squared Euclidean norm"),
    ("quad", "quad(v, w) = sum_k w_k v_k^2"),
    ("sum", "sum(v)"),
    ("cross", "cross(a, b) of 3-vectors"),
    ("transpose", "transpose(m)"),
];

/// Functions users may expect that have no derivative (or a useless one) on purpose.
const NOT_DIFFERENTIABLE: &[&str] = &[
    "floor", "ceil", "round", "trunc", "fract", "min", "max", "clamp", "signum", "sign", "step",
    "rem", "modulo",
];

/// Lowers expressions of one component into a graph.
pub struct Lowerer<'a> {
    /// The graph all functions of the component share.
    pub graph: &'a mut Graph,
    /// The construct for messages, e.g. "agent `Hmdv`".
    pub construct: String,
    /// Collected errors.
    pub errors: &'a mut Errors,
    /// The agents of a coupling by name (empty in agents and constraints), for messages.
    pub sides: &'a [String],
    /// Whether a node depends on no variable, memoised over the component's lowering.
    pub constant: &'a mut HashMap<Id, bool>,
}

impl Lowerer<'_> {
    /// Reports an error at `span` prefixed with the construct, and returns [`Reported`].
    pub fn error<T>(&mut self, span: Span, message: impl std::fmt::Display) -> Lowered<T> {
        let msg = format!("{}: {message}", self.construct);
        self.errors.push(span, msg);
        Err(Reported)
    }

    /// Like [`Lowerer::error`], marking all of `tokens`.
    pub fn error_spanned<T>(
        &mut self,
        tokens: &dyn quote::ToTokens,
        message: impl std::fmt::Display,
    ) -> Lowered<T> {
        let msg = format!("{}: {message}", self.construct);
        self.errors.push_spanned(tokens, msg);
        Err(Reported)
    }

    /// Lowers `e` and requires a scalar.
    pub fn scalar(&mut self, env: &Env, e: &Expr, what: &str) -> Lowered<Id> {
        match self.expr(env, e)? {
            Value::Scalar(s) => Ok(s),
            v => self.error(
                e.span(),
                format!("{what} must be a scalar, but this is {}", v.shape()),
            ),
        }
    }

    /// Lowers `e` to a list of scalars: a scalar gives one, a vector its entries.
    pub fn rows(&mut self, env: &Env, e: &Expr, what: &str) -> Lowered<Vec<Id>> {
        match self.expr(env, e)? {
            Value::Scalar(s) => Ok(vec![s]),
            Value::Vector(v) => Ok(v),
            v => self.error(
                e.span(),
                format!(
                    "{what} must be a scalar or a vector, but this is {}",
                    v.shape()
                ),
            ),
        }
    }

    /// Lowers an expression. A constant part that evaluates to a non-finite number is an error at
    /// the smallest expression that makes it (reported once: the enclosing ones see
    /// [`Reported`]); a finite constant the engine left unfolded becomes its number.
    pub fn expr(&mut self, env: &Env, e: &Expr) -> Lowered<Value> {
        let v = self.expr_unchecked(env, e)?;
        let mut fin = |ids: Vec<Id>| -> Lowered<Vec<Id>> {
            ids.into_iter().map(|id| self.finite(e, id)).collect()
        };
        Ok(match v {
            Value::Scalar(id) => Value::Scalar(fin(vec![id])?[0]),
            Value::Vector(ids) => Value::Vector(fin(ids)?),
            Value::Matrix(rows) => {
                let mut out = Vec::with_capacity(rows.len());
                for r in rows {
                    out.push(fin(r)?);
                }
                Value::Matrix(out)
            }
            c @ Value::Closure(_) => c,
        })
    }

    /// `id`, or its number if it is a constant the engine did not fold; an error if that number
    /// is not finite.
    fn finite(&mut self, e: &Expr, id: Id) -> Lowered<Id> {
        if self.graph.as_const(id).is_some() || !self.is_constant(id) {
            return Ok(id);
        }
        let v = self.graph.eval_f64(id, &[]);
        if v.is_finite() {
            return Ok(self.graph.constant(v));
        }
        self.error_spanned(
            e,
            format!("this constant expression evaluates to {v}; constants must be finite numbers"),
        )
    }

    /// True if `id` depends on no variable (memoised; operands before nodes).
    fn is_constant(&mut self, id: Id) -> bool {
        if let Some(&c) = self.constant.get(&id) {
            return c;
        }
        let mut stack = vec![id];
        while let Some(&top) = stack.last() {
            if self.constant.contains_key(&top) {
                stack.pop();
                continue;
            }
            let node = self.graph.node(top);
            let pending: Vec<Id> = node
                .operands()
                .filter(|a| !self.constant.contains_key(a))
                .collect();
            if pending.is_empty() {
                let c = !matches!(node, denmpc_codegen::Node::Var(_))
                    && node.operands().all(|a| self.constant[&a]);
                self.constant.insert(top, c);
                stack.pop();
            } else {
                stack.extend(pending);
            }
        }
        self.constant[&id]
    }

    fn expr_unchecked(&mut self, env: &Env, e: &Expr) -> Lowered<Value> {
        match e {
            Expr::Lit(l) => self.literal(&l.lit),
            Expr::Paren(p) => self.expr(env, &p.expr),
            Expr::Group(g) => self.expr(env, &g.expr),
            Expr::Path(p) => {
                let Some(ident) = p.path.get_ident() else {
                    return self.error(p.span(), "expected a simple name");
                };
                self.name(env, ident)
            }
            Expr::Unary(u) => match u.op {
                UnOp::Neg(_) => {
                    let v = self.expr(env, &u.expr)?;
                    self.map(v, u.span(), |g, x| g.neg(x))
                }
                _ => self.error(u.span(), "only unary minus is supported"),
            },
            Expr::Binary(b) => {
                let op_span = b.op.span();
                match b.op {
                    BinOp::BitXor(_) => {
                        return self.error(
                            op_span,
                            "`^` is bitwise XOR in Rust and binds looser than `*`; \
                             write `pow(a, 2)`, `sq(a)` or `a.powi(2)`",
                        );
                    }
                    BinOp::Lt(_)
                    | BinOp::Le(_)
                    | BinOp::Gt(_)
                    | BinOp::Ge(_)
                    | BinOp::Eq(_)
                    | BinOp::Ne(_) => {
                        return self.error(
                            op_span,
                            "comparisons are only allowed as the top level of an \
                             `equality` (`a == b`) or `inequality` (`a <= b`)",
                        );
                    }
                    _ => {}
                }
                let l = self.expr(env, &b.left);
                let r = self.expr(env, &b.right);
                let (l, r) = (l?, r?);
                // A constant quotient is checked as a constant (it evaluates to inf or NaN).
                let constant_numerator = match &l {
                    Value::Scalar(a) => self.is_constant(*a),
                    Value::Vector(a) => a.iter().all(|&a| self.is_constant(a)),
                    _ => false,
                };
                if matches!(b.op, BinOp::Div(_)) && !constant_numerator {
                    let zero = match &r {
                        Value::Scalar(d) => self.graph.is_const(*d, 0.0),
                        Value::Vector(ds) => ds.iter().any(|&d| self.graph.is_const(d, 0.0)),
                        _ => false,
                    };
                    if zero {
                        return self.error_spanned(
                            &b.right,
                            "division by zero: this divisor is the constant 0",
                        );
                    }
                }
                self.binary(&b.op, l, r, op_span)
            }
            Expr::Array(a) => {
                let mut items = Vec::new();
                let mut failed = false;
                for el in &a.elems {
                    match self.expr(env, el) {
                        Ok(v) => items.push((v, el.span())),
                        Err(_) => failed = true,
                    }
                }
                if failed {
                    return Err(Reported);
                }
                self.array(items, a.span())
            }
            Expr::Repeat(r) => {
                let v = self.scalar(env, &r.expr, "the repeated element")?;
                let n = match &*r.len {
                    Expr::Lit(syn::ExprLit {
                        lit: Lit::Int(i), ..
                    }) => i.base10_parse::<usize>().ok(),
                    _ => None,
                };
                match n {
                    Some(n) if n <= MAX_REPEAT => Ok(Value::Vector(vec![v; n])),
                    Some(n) => self.error(
                        r.len.span(),
                        format!("the repeat count {n} is larger than {MAX_REPEAT}"),
                    ),
                    None => self.error(r.len.span(), "the repeat count must be an integer literal"),
                }
            }
            Expr::Index(ix) => {
                let base = self.expr(env, &ix.expr)?;
                self.index(base, &ix.index)
            }
            Expr::Field(f) => self.field(env, f),
            Expr::Call(c) => {
                let Expr::Path(p) = &*c.func else {
                    return self.error(c.func.span(), "expected a function name");
                };
                let Some(name) = p.path.get_ident() else {
                    return self.error(p.span(), "expected a simple function name");
                };
                let args: Vec<&Expr> = c.args.iter().collect();
                self.call(env, name, &args, c.span(), None)
            }
            Expr::MethodCall(m) => {
                let mut args: Vec<&Expr> = vec![&m.receiver];
                args.extend(m.args.iter());
                let method = ident_name(&m.method);
                // Rust spellings of the engine's functions.
                let name = match method.as_str() {
                    "powi" | "powf" => "pow",
                    "norm_squared" => "norm2",
                    other => other,
                };
                let ident = Ident::new(name, m.method.span());
                self.call(env, &ident, &args, m.span(), Some(&method))
            }
            Expr::Closure(c) => self.error(
                c.span(),
                "closures may only be bound with `let name = |a, b| ..;`",
            ),
            Expr::If(_) | Expr::Match(_) => self.error(
                e.span(),
                "conditionals are not differentiable; use `sig(c, a)` for a smooth switch",
            ),
            _ => self.error(e.span(), "this kind of expression is not supported here"),
        }
    }

    fn literal(&mut self, lit: &Lit) -> Lowered<Value> {
        let v = match lit {
            Lit::Int(i) => i.base10_parse::<f64>().ok(),
            Lit::Float(f) => f.base10_parse::<f64>().ok(),
            _ => None,
        };
        match v {
            Some(v) if v.is_finite() => Ok(Value::Scalar(self.graph.constant(v))),
            _ => self.error(lit.span(), "expected a finite number"),
        }
    }

    fn name(&mut self, env: &Env, ident: &Ident) -> Lowered<Value> {
        let key = ident_name(ident);
        match env.get(&key) {
            Some(Binding::Value(v, _)) => Ok(v.clone()),
            Some(Binding::Poisoned) => Err(Reported),
            Some(Binding::NotConstant(origin)) => {
                let what = match RESERVED.iter().find(|(r, _)| *r == key) {
                    Some((_, what)) if *origin == Origin::Builtin => format!("reserved ({what})"),
                    _ => origin.describe().to_string(),
                };
                self.error(
                    ident.span(),
                    format!(
                        "`{key}` is {what} and cannot appear in a constant (parameter defaults \
                         and method options are numbers)"
                    ),
                )
            }
            Some(Binding::Side(s)) => self.error(
                ident.span(),
                format!(
                    "`{}` is an agent of this coupling; use its states like `{}.{}`",
                    s.name,
                    s.name,
                    s.states.first().map_or("x", |(n, _)| n.as_str())
                ),
            ),
            None if BUILTINS.iter().any(|(b, _)| *b == key) => self.error(
                ident.span(),
                format!("`{key}` is a function; call it like `{key}(..)`"),
            ),
            None => {
                let mut known: Vec<&String> = env
                    .iter()
                    .filter(|(_, b)| matches!(b, Binding::Value(..)))
                    .map(|(n, _)| n)
                    .collect();
                known.sort();
                let hint = closest(&key, known.iter().map(|s| s.as_str()))
                    .map(|c| format!("; did you mean `{c}`?"))
                    .unwrap_or_default();
                self.error(ident.span(), format!("unknown name `{key}`{hint}"))
            }
        }
    }

    fn field(&mut self, env: &Env, f: &syn::ExprField) -> Lowered<Value> {
        let Expr::Path(p) = &*f.base else {
            return self.error(f.base.span(), "expected an agent name before `.`");
        };
        let Some(base) = p.path.get_ident() else {
            return self.error(p.span(), "expected an agent name before `.`");
        };
        let member = match &f.member {
            syn::Member::Named(n) => n.clone(),
            syn::Member::Unnamed(u) => {
                return self.error(u.span(), "expected a state or control name");
            }
        };
        let base_name = ident_name(base);
        let m = ident_name(&member);
        let side = match env.get(&base_name) {
            Some(Binding::Side(s)) => s.clone(),
            Some(Binding::Poisoned) => return Err(Reported),
            Some(Binding::NotConstant(Origin::Side)) => {
                return self.error(
                    f.span(),
                    format!(
                        "`{base_name}.{m}` is a state of an agent and cannot appear in a \
                         constant (parameter defaults and method options are numbers)"
                    ),
                );
            }
            _ if self.sides.is_empty() => {
                let why = if OPTION_NAMES.contains(&m.as_str()) {
                    format!(
                        "inequality options like `{base_name}.{m}` are runtime parameters, not \
                         values in expressions"
                    )
                } else {
                    "states, controls and parameters are used by their names".to_string()
                };
                return self.error_spanned(
                    f,
                    format!(
                        "`{base_name}.{m}` is no value here: `.` reads a state or control of an \
                         agent of a coupling (`i.x`); {why}"
                    ),
                );
            }
            _ => {
                let agents = self
                    .sides
                    .iter()
                    .map(|s| format!("`{s}`"))
                    .collect::<Vec<_>>()
                    .join(" and ");
                return self.error(
                    base.span(),
                    format!(
                        "`{base_name}` is not an agent of this coupling (its agents are {agents})"
                    ),
                );
            }
        };
        if let Some((_, id)) = side
            .states
            .iter()
            .chain(&side.controls)
            .find(|(n, _)| *n == m)
        {
            return Ok(Value::Scalar(*id));
        }
        match m.as_str() {
            "states" => Ok(Value::Vector(side.states.iter().map(|s| s.1).collect())),
            "controls" => Ok(Value::Vector(side.controls.iter().map(|s| s.1).collect())),
            _ => {
                let declared: Vec<&str> = side
                    .states
                    .iter()
                    .chain(&side.controls)
                    .map(|(n, _)| n.as_str())
                    .collect();
                self.error(
                    member.span(),
                    format!(
                        "agent `{}` has no state or control `{m}` (declared: {})",
                        side.name,
                        if declared.is_empty() {
                            "none".to_string()
                        } else {
                            declared.join(", ")
                        }
                    ),
                )
            }
        }
    }

    /// Applies `f` to a scalar, or elementwise to a vector or matrix.
    fn map(&mut self, v: Value, span: Span, f: impl Fn(&mut Graph, Id) -> Id) -> Lowered<Value> {
        let g = &mut *self.graph;
        Ok(match v {
            Value::Scalar(s) => Value::Scalar(f(g, s)),
            Value::Vector(xs) => Value::Vector(xs.into_iter().map(|x| f(g, x)).collect()),
            Value::Matrix(m) => Value::Matrix(
                m.into_iter()
                    .map(|r| r.into_iter().map(|x| f(g, x)).collect())
                    .collect(),
            ),
            Value::Closure(_) => return self.error(span, "a function cannot be used as a value"),
        })
    }

    fn array(&mut self, items: Vec<(Value, Span)>, span: Span) -> Lowered<Value> {
        if items.is_empty() {
            return Ok(Value::Vector(Vec::new()));
        }
        if items.iter().all(|(v, _)| matches!(v, Value::Scalar(_))) {
            return Ok(Value::Vector(
                items
                    .into_iter()
                    .map(|(v, _)| match v {
                        Value::Scalar(s) => s,
                        _ => unreachable!("checked above"),
                    })
                    .collect(),
            ));
        }
        let mut rows = Vec::new();
        let mut width = None;
        for (v, s) in items {
            match v {
                Value::Vector(r) => {
                    if *width.get_or_insert(r.len()) != r.len() {
                        return self.error(
                            s,
                            format!(
                                "matrix rows must have equal length: this row has {} entries, \
                                 the first has {}",
                                r.len(),
                                width.unwrap_or(0)
                            ),
                        );
                    }
                    rows.push(r);
                }
                other => {
                    return self.error(
                        s,
                        format!(
                            "an array holds scalars (a vector) or vectors of one length (the \
                             rows of a matrix); this entry is {} among vectors",
                            other.shape()
                        ),
                    );
                }
            }
        }
        let _ = span;
        Ok(Value::Matrix(rows))
    }

    fn index(&mut self, base: Value, index: &Expr) -> Lowered<Value> {
        let int = |e: &Expr| match e {
            Expr::Lit(syn::ExprLit {
                lit: Lit::Int(i), ..
            }) => i.base10_parse::<usize>().ok(),
            _ => None,
        };
        let len = match &base {
            Value::Vector(v) => v.len(),
            Value::Matrix(m) => m.len(),
            other => {
                let shape = other.shape();
                return self.error(index.span(), format!("cannot index {shape}"));
            }
        };
        let pick = |k: usize| match &base {
            Value::Vector(v) => Value::Scalar(v[k]),
            Value::Matrix(m) => Value::Vector(m[k].clone()),
            _ => unreachable!("checked above"),
        };
        match index {
            Expr::Range(r) => {
                let start = match &r.start {
                    Some(s) => int(s),
                    None => Some(0),
                };
                let end = match (&r.end, &r.limits) {
                    (Some(e), syn::RangeLimits::HalfOpen(_)) => int(e),
                    (Some(e), syn::RangeLimits::Closed(_)) => int(e).map(|k| k + 1),
                    (None, _) => Some(len),
                };
                match (start, end) {
                    (Some(a), Some(b)) if a <= b && b <= len => match &base {
                        Value::Vector(v) => Ok(Value::Vector(v[a..b].to_vec())),
                        Value::Matrix(m) => Ok(Value::Matrix(m[a..b].to_vec())),
                        _ => unreachable!("checked above"),
                    },
                    (Some(_), Some(_)) => {
                        self.error(r.span(), format!("range out of bounds for length {len}"))
                    }
                    _ => self.error(r.span(), "range bounds must be integer literals"),
                }
            }
            _ => match int(index) {
                Some(k) if k < len => Ok(pick(k)),
                Some(k) => self.error(
                    index.span(),
                    format!("index {k} out of bounds for length {len}"),
                ),
                None => self.error(index.span(), "indices must be integer literals"),
            },
        }
    }

    fn binary(&mut self, op: &BinOp, l: Value, r: Value, span: Span) -> Lowered<Value> {
        #[derive(Clone, Copy)]
        enum Op {
            Add,
            Sub,
            Mul,
            Div,
        }
        let op = match op {
            BinOp::Add(_) => Op::Add,
            BinOp::Sub(_) => Op::Sub,
            BinOp::Mul(_) => Op::Mul,
            BinOp::Div(_) => Op::Div,
            BinOp::Rem(_) => {
                return self.error(span, "`%` is not differentiable and not supported");
            }
            _ => return self.error(span, "this operator is not supported"),
        };
        let apply = |g: &mut Graph, a: Id, b: Id| match op {
            Op::Add => g.add(a, b),
            Op::Sub => g.sub(a, b),
            Op::Mul => g.mul(a, b),
            Op::Div => g.div(a, b),
        };
        let sym = match op {
            Op::Add => "+",
            Op::Sub => "-",
            Op::Mul => "*",
            Op::Div => "/",
        };
        let g = &mut *self.graph;
        match (l, r) {
            (Value::Closure(_), _) | (_, Value::Closure(_)) => {
                self.error(span, "a function cannot be used as a value; call it")
            }
            (Value::Scalar(a), Value::Scalar(b)) => Ok(Value::Scalar(apply(g, a, b))),
            (Value::Scalar(a), Value::Vector(v)) => Ok(Value::Vector(
                v.into_iter().map(|b| apply(g, a, b)).collect(),
            )),
            (Value::Vector(v), Value::Scalar(b)) => Ok(Value::Vector(
                v.into_iter().map(|a| apply(g, a, b)).collect(),
            )),
            (Value::Vector(a), Value::Vector(b)) => {
                if a.len() != b.len() {
                    return self.error(
                        span,
                        format!(
                            "`{sym}` of vectors of different lengths ({} and {})",
                            a.len(),
                            b.len()
                        ),
                    );
                }
                Ok(Value::Vector(
                    a.into_iter().zip(b).map(|(a, b)| apply(g, a, b)).collect(),
                ))
            }
            (Value::Scalar(a), Value::Matrix(m)) if matches!(op, Op::Mul) => Ok(Value::Matrix(
                m.into_iter()
                    .map(|r| r.into_iter().map(|b| g.mul(a, b)).collect())
                    .collect(),
            )),
            (Value::Matrix(m), Value::Scalar(b)) if matches!(op, Op::Mul | Op::Div) => {
                Ok(Value::Matrix(
                    m.into_iter()
                        .map(|r| r.into_iter().map(|a| apply(g, a, b)).collect())
                        .collect(),
                ))
            }
            (Value::Matrix(a), Value::Matrix(b)) => match op {
                Op::Add | Op::Sub => {
                    let same =
                        a.len() == b.len() && a.first().map(Vec::len) == b.first().map(Vec::len);
                    if !same {
                        let (sa, sb) = (Value::Matrix(a).shape(), Value::Matrix(b).shape());
                        return self.error(span, format!("`{sym}` of {sa} and {sb}"));
                    }
                    Ok(Value::Matrix(
                        a.into_iter()
                            .zip(b)
                            .map(|(ra, rb)| {
                                ra.into_iter()
                                    .zip(rb)
                                    .map(|(x, y)| apply(g, x, y))
                                    .collect()
                            })
                            .collect(),
                    ))
                }
                Op::Mul => {
                    let inner = a.first().map_or(0, Vec::len);
                    if inner != b.len() {
                        let (sa, sb) = (Value::Matrix(a).shape(), Value::Matrix(b).shape());
                        return self.error(span, format!("cannot multiply {sa} by {sb}"));
                    }
                    let cols = b.first().map_or(0, Vec::len);
                    let mut out = Vec::with_capacity(a.len());
                    for row in &a {
                        let mut r = Vec::with_capacity(cols);
                        for c in 0..cols {
                            let col: Vec<Id> = b.iter().map(|br| br[c]).collect();
                            r.push(g.dot(row, &col));
                        }
                        out.push(r);
                    }
                    Ok(Value::Matrix(out))
                }
                Op::Div => self.error(span, "matrix division is not supported"),
            },
            (Value::Matrix(m), Value::Vector(v)) if matches!(op, Op::Mul) => {
                if m.first().map_or(0, Vec::len) != v.len() {
                    let sm = Value::Matrix(m).shape();
                    return self.error(
                        span,
                        format!("cannot multiply {sm} by a vector of length {}", v.len()),
                    );
                }
                Ok(Value::Vector(m.iter().map(|row| g.dot(row, &v)).collect()))
            }
            (l, r) => {
                let (sl, sr) = (l.shape(), r.shape());
                self.error(span, format!("`{sym}` is not defined for {sl} and {sr}"))
            }
        }
    }

    /// A call of a closure or built-in function; `method` is the spelling of a method call
    /// (`x.powi(2)`: `powi`, with `x` the first of `args`), for messages.
    fn call(
        &mut self,
        env: &Env,
        name: &Ident,
        args: &[&Expr],
        span: Span,
        method: Option<&str>,
    ) -> Lowered<Value> {
        let key = ident_name(name);
        if let Some(Binding::Value(Value::Closure(c), _)) = env.get(&key) {
            let c = c.clone();
            return self.call_closure(env, name, &c, args, span);
        }
        if let Some(Binding::Poisoned) = env.get(&key) {
            return Err(Reported);
        }
        if NOT_DIFFERENTIABLE.contains(&key.as_str()) {
            return self.error(
                name.span(),
                format!(
                    "`{key}` cannot be differentiated; use a smooth form \
                     (e.g. `sig(c, a)` for a switch, `sqrt(sq(a) + eps)` for `abs`)"
                ),
            );
        }
        let Some((_, usage)) = BUILTINS.iter().find(|(b, _)| *b == key) else {
            let known: Vec<&str> = BUILTINS.iter().map(|(b, _)| *b).collect();
            let hint = closest(&key, known.iter().copied())
                .map(|c| format!("; did you mean `{c}`?"))
                .unwrap_or_default();
            return self.error(name.span(), format!("unknown function `{key}`{hint}"));
        };
        let arity = match key.as_str() {
            "atan2" | "sig" | "pow" | "dot" | "quad" | "cross" => 2,
            _ => 1,
        };
        if args.len() != arity {
            let plural = |n: usize| if n == 1 { "" } else { "s" };
            let msg = match method {
                Some(m) => format!(
                    "`.{m}(..)` takes {} argument{} besides its receiver, found {}: {usage}",
                    arity - 1,
                    plural(arity - 1),
                    args.len() - 1
                ),
                None => format!(
                    "`{key}` takes {arity} argument{}, found {}: {usage}",
                    plural(arity),
                    args.len()
                ),
            };
            return self.error(span, msg);
        }
        if key == "pow" {
            let base = self.expr(env, args[0])?;
            let exponent = self.scalar(env, args[1], "the exponent")?;
            let Some(e) = self.graph.as_const(exponent) else {
                return self.error(args[1].span(), "the exponent of `pow` must be a constant");
            };
            if e.abs() > MAX_EXPONENT {
                return self.error(
                    args[1].span(),
                    format!(
                        "the exponent of `pow` is {e:e}; its magnitude must be at most \
                         {MAX_EXPONENT} (a larger power overflows already at |a| = 2)"
                    ),
                );
            }
            return self.map(base, span, |g, x| g.powf(x, e));
        }
        let mut values = Vec::new();
        let mut failed = false;
        for a in args {
            match self.expr(env, a) {
                Ok(v) => values.push(v),
                Err(_) => failed = true,
            }
        }
        if failed {
            return Err(Reported);
        }
        let g = &mut *self.graph;
        let unary = |f: fn(&mut Graph, Id) -> Id| f;
        let f = match key.as_str() {
            "sin" => Some(unary(Graph::sin)),
            "cos" => Some(unary(Graph::cos)),
            "tan" => Some(unary(Graph::tan)),
            "tanh" => Some(unary(Graph::tanh)),
            "exp" => Some(unary(Graph::exp)),
            "ln" => Some(unary(Graph::ln)),
            "sqrt" => Some(unary(Graph::sqrt)),
            "abs" => Some(unary(Graph::abs)),
            "sq" => Some(unary(|g, x| g.powi(x, 2))),
            _ => None,
        };
        if let Some(f) = f {
            let v = values.pop().unwrap_or(Value::Vector(Vec::new()));
            return self.map(v, span, f);
        }
        let mut it = values.into_iter();
        let a = it.next();
        let b = it.next();
        match (key.as_str(), a, b) {
            ("atan2", Some(Value::Scalar(y)), Some(Value::Scalar(x))) => {
                Ok(Value::Scalar(g.atan2(y, x)))
            }
            ("sig", Some(c), Some(Value::Scalar(k))) => self.map(c, span, |g, c| g.sig(c, k)),
            ("dot", Some(Value::Vector(a)), Some(Value::Vector(b))) if a.len() == b.len() => {
                Ok(Value::Scalar(g.dot(&a, &b)))
            }
            ("quad", Some(Value::Vector(v)), Some(w)) => {
                let terms: Vec<Id> = match w {
                    Value::Vector(w) if w.len() == v.len() => v
                        .iter()
                        .zip(&w)
                        .map(|(&x, &w)| {
                            let x2 = g.powi(x, 2);
                            g.mul(w, x2)
                        })
                        .collect(),
                    Value::Scalar(w) => v
                        .iter()
                        .map(|&x| {
                            let x2 = g.powi(x, 2);
                            g.mul(w, x2)
                        })
                        .collect(),
                    other => {
                        let so = other.shape();
                        return self.error(
                            span,
                            format!(
                                "`quad(v, w)` needs weights w of the length of v ({}) or a \
                                 scalar, found {so}",
                                v.len()
                            ),
                        );
                    }
                };
                Ok(Value::Scalar(g.sum(&terms)))
            }
            ("norm", Some(Value::Vector(v)), None) => Ok(Value::Scalar(g.norm(&v))),
            ("norm2", Some(Value::Vector(v)), None) => Ok(Value::Scalar(g.dot(&v, &v))),
            ("sum", Some(Value::Vector(v)), None) => Ok(Value::Scalar(g.sum(&v))),
            ("cross", Some(Value::Vector(a)), Some(Value::Vector(b)))
                if a.len() == 3 && b.len() == 3 =>
            {
                let c = |g: &mut Graph, i: usize, j: usize| {
                    let p = g.mul(a[i], b[j]);
                    let q = g.mul(a[j], b[i]);
                    g.sub(p, q)
                };
                Ok(Value::Vector(vec![c(g, 1, 2), c(g, 2, 0), c(g, 0, 1)]))
            }
            ("transpose", Some(Value::Matrix(m)), None) => {
                let cols = m.first().map_or(0, Vec::len);
                Ok(Value::Matrix(
                    (0..cols)
                        .map(|c| m.iter().map(|r| r[c]).collect())
                        .collect(),
                ))
            }
            (_, a, b) => {
                let shapes: Vec<String> = [a, b].into_iter().flatten().map(|v| v.shape()).collect();
                self.error(
                    span,
                    format!("`{key}` cannot take {}: {usage}", shapes.join(" and ")),
                )
            }
        }
    }

    fn call_closure(
        &mut self,
        env: &Env,
        name: &Ident,
        c: &Closure,
        args: &[&Expr],
        span: Span,
    ) -> Lowered<Value> {
        if args.len() != c.params.len() {
            return self.error(
                span,
                format!(
                    "`{name}` takes {} argument{}, found {}",
                    c.params.len(),
                    if c.params.len() == 1 { "" } else { "s" },
                    args.len()
                ),
            );
        }
        let mut inner = c.env.clone();
        let mut failed = false;
        for (p, a) in c.params.iter().zip(args) {
            match self.expr(env, a) {
                Ok(v) => {
                    inner.insert(ident_name(p), Binding::Value(v, Origin::Let));
                }
                Err(_) => failed = true,
            }
        }
        if failed || c.failed.get() {
            return Err(Reported);
        }
        let v = self.expr(&inner, &c.body);
        if v.is_err() {
            // Reported at the first call; later calls would repeat it at the same tokens.
            c.failed.set(true);
        }
        v
    }

    /// Lowers the right-hand side of `let name = ..`: a closure or a value.
    pub fn let_value(&mut self, env: &Env, e: &Expr) -> Lowered<Value> {
        if let Expr::Closure(c) = e {
            let mut params = Vec::new();
            for input in &c.inputs {
                match input {
                    syn::Pat::Ident(p) => params.push(p.ident.clone()),
                    other => {
                        return self.error(other.span(), "closure parameters must be plain names");
                    }
                }
            }
            return Ok(Value::Closure(Rc::new(Closure {
                params,
                body: (*c.body).clone(),
                env: env.clone(),
                failed: Cell::new(false),
            })));
        }
        self.expr(env, e)
    }

    /// Lowers a constant expression (parameter defaults, method options) to numbers.
    pub fn constant(&mut self, env: &Env, e: &Expr, what: &str) -> Lowered<Vec<f64>> {
        let rows = self.rows(env, e, what)?;
        let mut out = Vec::with_capacity(rows.len());
        for id in rows {
            match self.graph.as_const(id) {
                Some(c) => out.push(c),
                None => {
                    return self.error(e.span(), format!("{what} must be a constant number"));
                }
            }
        }
        Ok(out)
    }
}

/// The candidate closest to `name` by edit distance, if reasonably close.
fn closest<'a>(name: &str, candidates: impl Iterator<Item = &'a str>) -> Option<&'a str> {
    let mut best: Option<(usize, &str)> = None;
    for c in candidates {
        let d = edit_distance(name, c);
        if d <= (name.len().max(2) / 3).max(1) && best.is_none_or(|(bd, _)| d < bd) {
            best = Some((d, c));
        }
    }
    best.map(|(_, c)| c)
}

fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1];
        for (j, &cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != cb);
            cur.push(sub.min(prev[j + 1] + 1).min(cur[j] + 1));
        }
        prev = cur;
    }
    prev[b.len()]
}
