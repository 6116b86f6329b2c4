//! The expression DAG: a hash-consed arena of nodes.
//!
//! Architecture invariant: children are created before their parents, so a node's [`Id`] is
//! greater than the ids of its operands. Increasing id order is a topological order (used by the
//! evaluator, forward differentiation and emission), decreasing id order a reverse one (used by
//! reverse-mode differentiation).
//!
//! Architecture invariant: structurally equal nodes are one node. Every node goes through
//! `Graph::intern`, which looks it up in a memo table first; common-subexpression elimination
//! is therefore a property of the graph, not a pass.

use std::collections::HashMap;
use std::fmt;

/// Index of a node in its [`Graph`].
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Debug)]
pub struct Id(pub(crate) u32);

impl Id {
    /// Position of the node in the arena.
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// Index of a variable vector (states, controls, costates, multipliers, parameters, ...).
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Debug)]
pub struct VectorId(pub(crate) u16);

impl VectorId {
    /// Position of the vector in declaration order.
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// One entry of a variable vector.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Debug)]
pub struct Var {
    /// The vector this variable belongs to.
    pub vector: VectorId,
    /// Its position in the vector.
    pub index: u32,
}

/// A finite `f64` stored by its bits so that nodes can be hashed; `-0.0` is stored as `0.0`.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
pub struct Real(u64);

impl Real {
    /// Canonical representation of a finite value. Returns `None` for NaN and infinities, which
    /// never enter a graph.
    pub fn new(value: f64) -> Option<Self> {
        if !value.is_finite() {
            return None;
        }
        let value = if value == 0.0 { 0.0 } else { value };
        Some(Real(value.to_bits()))
    }
    /// The value.
    pub fn get(self) -> f64 {
        f64::from_bits(self.0)
    }
}

/// Elementary functions of one argument.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Debug)]
pub enum Func {
    /// Square root. Its derivative is taken as 0 where the root is 0 (see [`crate::diff`]).
    Sqrt,
    /// Natural exponential.
    Exp,
    /// Natural logarithm.
    Ln,
    /// Sine.
    Sin,
    /// Cosine.
    Cos,
    /// Tangent.
    Tan,
    /// Hyperbolic tangent.
    Tanh,
    /// Absolute value; derivative `sign(x)`, i.e. 0 at 0.
    Abs,
    /// Sign: -1, 0 or 1 (0 at 0, unlike `f64::signum`). Derivative 0.
    Sign,
    /// The logistic function `1 / (1 + exp(-x))`; `sig(c, a)` of the thesis is `logistic(a c)`.
    Logistic,
}

impl Func {
    /// All functions, for tests and random expression generators.
    pub const ALL: [Func; 10] = [
        Func::Sqrt,
        Func::Exp,
        Func::Ln,
        Func::Sin,
        Func::Cos,
        Func::Tan,
        Func::Tanh,
        Func::Abs,
        Func::Sign,
        Func::Logistic,
    ];

    /// Short name used in S-expressions and emitted code.
    pub fn name(self) -> &'static str {
        match self {
            Func::Sqrt => "sqrt",
            Func::Exp => "exp",
            Func::Ln => "ln",
            Func::Sin => "sin",
            Func::Cos => "cos",
            Func::Tan => "tan",
            Func::Tanh => "tanh",
            Func::Abs => "abs",
            Func::Sign => "sign",
            Func::Logistic => "logistic",
        }
    }

    /// Evaluates the function in `f64`.
    pub fn apply(self, x: f64) -> f64 {
        match self {
            Func::Sqrt => x.sqrt(),
            Func::Exp => x.exp(),
            Func::Ln => x.ln(),
            Func::Sin => x.sin(),
            Func::Cos => x.cos(),
            Func::Tan => x.tan(),
            Func::Tanh => x.tanh(),
            Func::Abs => x.abs(),
            Func::Sign => sign(x),
            Func::Logistic => logistic(x),
        }
    }
}

/// Sign with `sign(0) = 0` (and NaN for NaN).
pub fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        x * 0.0
    }
}

/// `1 / (1 + exp(-x))`, finite for every finite `x`.
pub fn logistic(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

/// `a / b`, but 0 where `b == 0`. Only derivative rules create it (see [`crate::diff`]).
pub fn safe_div(a: f64, b: f64) -> f64 {
    if b == 0.0 { 0.0 } else { a / b }
}

/// A node of the DAG. Operands are ids of earlier nodes.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
pub enum Node {
    /// A finite constant.
    Const(Real),
    /// An entry of a variable vector.
    Var(Var),
    /// `a + b`, operands in canonical order (constant first, then by id).
    Add(Id, Id),
    /// `a - b`.
    Sub(Id, Id),
    /// `a * b`, operands in canonical order (constant first, then by id).
    Mul(Id, Id),
    /// `a / b`.
    Div(Id, Id),
    /// `-a`.
    Neg(Id),
    /// `a` to an integer power other than 0 and 1.
    Powi(Id, i32),
    /// `a` to a constant real, non-integer power.
    Powf(Id, Real),
    /// An elementary function.
    Func(Func, Id),
    /// `atan2(y, x)`, the angle of the point `(x, y)`.
    Atan2(Id, Id),
    /// `a / b`, or 0 where `b == 0`.
    SafeDiv(Id, Id),
}

impl Node {
    /// The operands, in order.
    pub fn operands(&self) -> Operands {
        match *self {
            Node::Const(_) | Node::Var(_) => Operands::None,
            Node::Neg(a) | Node::Powi(a, _) | Node::Powf(a, _) | Node::Func(_, a) => {
                Operands::One(a)
            }
            Node::Add(a, b)
            | Node::Sub(a, b)
            | Node::Mul(a, b)
            | Node::Div(a, b)
            | Node::Atan2(a, b)
            | Node::SafeDiv(a, b) => Operands::Two(a, b),
        }
    }
}

/// The operands of a [`Node`], iterable without allocation.
#[derive(Clone, Copy, Debug)]
pub enum Operands {
    /// A leaf.
    None,
    /// A unary node.
    One(Id),
    /// A binary node.
    Two(Id, Id),
}

impl Iterator for Operands {
    type Item = Id;
    fn next(&mut self) -> Option<Id> {
        match *self {
            Operands::None => None,
            Operands::One(a) => {
                *self = Operands::None;
                Some(a)
            }
            Operands::Two(a, b) => {
                *self = Operands::One(b);
                Some(a)
            }
        }
    }
}

/// A named variable vector.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct VectorInfo {
    /// Name, used as argument name in emitted code (`x`, `u`, `lambda`, ...).
    pub name: String,
    /// Number of entries.
    pub len: u32,
    /// A scalar is emitted as `name: f64` instead of `name: &[f64; 1]`.
    pub scalar: bool,
}

/// The expression arena.
#[derive(Clone, Default)]
pub struct Graph {
    pub(crate) nodes: Vec<Node>,
    memo: HashMap<Node, Id>,
    pub(crate) vectors: Vec<VectorInfo>,
}

impl Graph {
    /// An empty graph.
    pub fn new() -> Self {
        Self::default()
    }

    /// Declares a variable vector of `len` entries. Names must be unique Rust identifiers.
    ///
    /// # Panics
    /// If the name is already declared (a programming error of the caller at code-generation
    /// time, never at run time of generated code).
    pub fn vector(&mut self, name: &str, len: usize) -> VectorId {
        self.declare(name, len, false)
    }

    /// Declares a scalar variable (e.g. time `t`), emitted as `name: f64`.
    pub fn scalar(&mut self, name: &str) -> Id {
        let v = self.declare(name, 1, true);
        self.var(v, 0)
    }

    fn declare(&mut self, name: &str, len: usize, scalar: bool) -> VectorId {
        assert!(
            self.vectors.iter().all(|v| v.name != name),
            "vector `{name}` declared twice"
        );
        let id = VectorId(u16::try_from(self.vectors.len()).expect("at most 65535 vectors"));
        self.vectors.push(VectorInfo {
            name: name.to_string(),
            len: u32::try_from(len).expect("vector too long"),
            scalar,
        });
        id
    }

    /// The declared vectors, in declaration order.
    pub fn vectors(&self) -> &[VectorInfo] {
        &self.vectors
    }

    /// Information on one vector.
    pub fn vector_info(&self, v: VectorId) -> &VectorInfo {
        &self.vectors[v.index()]
    }

    /// The vector called `name`, if declared.
    pub fn find_vector(&self, name: &str) -> Option<VectorId> {
        self.vectors
            .iter()
            .position(|v| v.name == name)
            .map(|i| VectorId(i as u16))
    }

    /// Entry `index` of vector `v`.
    ///
    /// # Panics
    /// If `index` is out of range (a code-generation-time programming error).
    pub fn var(&mut self, v: VectorId, index: usize) -> Id {
        let len = self.vectors[v.index()].len as usize;
        assert!(
            index < len,
            "index {index} out of range for vector of {len}"
        );
        self.intern(Node::Var(Var {
            vector: v,
            index: index as u32,
        }))
    }

    /// All entries of vector `v`.
    pub fn vars(&mut self, v: VectorId) -> Vec<Id> {
        (0..self.vectors[v.index()].len as usize)
            .map(|i| self.var(v, i))
            .collect()
    }

    /// The node behind an id.
    pub fn node(&self, id: Id) -> Node {
        self.nodes[id.index()]
    }

    /// Number of nodes in the arena.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// True if the arena holds no node.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// The value of a constant node.
    pub fn as_const(&self, id: Id) -> Option<f64> {
        match self.node(id) {
            Node::Const(c) => Some(c.get()),
            _ => None,
        }
    }

    /// True if `id` is the constant `value`.
    pub fn is_const(&self, id: Id, value: f64) -> bool {
        self.as_const(id) == Some(value)
    }

    /// Adds a node without simplification, or returns the existing equal node.
    pub(crate) fn intern(&mut self, node: Node) -> Id {
        if let Some(&id) = self.memo.get(&node) {
            return id;
        }
        debug_assert!(node.operands().all(|a| a.index() < self.nodes.len()));
        let id = Id(u32::try_from(self.nodes.len()).expect("graph too large"));
        self.nodes.push(node);
        self.memo.insert(node, id);
        id
    }

    /// A constant. Non-finite values are an error of the caller.
    ///
    /// # Panics
    /// If `value` is NaN or infinite.
    pub fn constant(&mut self, value: f64) -> Id {
        let real = Real::new(value).unwrap_or_else(|| panic!("non-finite constant {value}"));
        self.intern(Node::Const(real))
    }

    /// Displays the expression rooted at `id` as an S-expression, e.g. `(+ x[0] (* 2 u[1]))`.
    pub fn sexpr(&self, id: Id) -> SExpr<'_> {
        SExpr { graph: self, id }
    }

    /// Nodes reachable from `roots`, as a sorted list of ids (a topological order).
    pub fn reachable(&self, roots: &[Id]) -> Vec<Id> {
        let mut seen = vec![false; self.nodes.len()];
        let mut stack: Vec<Id> = roots.to_vec();
        while let Some(id) = stack.pop() {
            if std::mem::replace(&mut seen[id.index()], true) {
                continue;
            }
            stack.extend(self.node(id).operands());
        }
        seen.iter()
            .enumerate()
            .filter(|&(_, &s)| s)
            .map(|(i, _)| Id(i as u32))
            .collect()
    }

    /// True if the expression rooted at `id` reads any entry of vector `v`.
    pub fn depends_on(&self, id: Id, v: VectorId) -> bool {
        self.reachable(&[id])
            .into_iter()
            .any(|n| matches!(self.node(n), Node::Var(var) if var.vector == v))
    }
}

/// S-expression view of a node, see [`Graph::sexpr`].
pub struct SExpr<'a> {
    graph: &'a Graph,
    id: Id,
}

impl fmt::Display for SExpr<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let g = self.graph;
        let sub = |id| SExpr { graph: g, id };
        match g.node(self.id) {
            Node::Const(c) => write!(f, "{}", c.get()),
            Node::Var(v) => {
                let info = g.vector_info(v.vector);
                if info.scalar {
                    write!(f, "{}", info.name)
                } else {
                    write!(f, "{}[{}]", info.name, v.index)
                }
            }
            Node::Add(a, b) => write!(f, "(+ {} {})", sub(a), sub(b)),
            Node::Sub(a, b) => write!(f, "(- {} {})", sub(a), sub(b)),
            Node::Mul(a, b) => write!(f, "(* {} {})", sub(a), sub(b)),
            Node::Div(a, b) => write!(f, "(/ {} {})", sub(a), sub(b)),
            Node::Neg(a) => write!(f, "(neg {})", sub(a)),
            Node::Powi(a, n) => write!(f, "(powi {} {n})", sub(a)),
            Node::Powf(a, e) => write!(f, "(powf {} {})", sub(a), e.get()),
            Node::Func(func, a) => write!(f, "({} {})", func.name(), sub(a)),
            Node::Atan2(y, x) => write!(f, "(atan2 {} {})", sub(y), sub(x)),
            Node::SafeDiv(a, b) => write!(f, "(safe/ {} {})", sub(a), sub(b)),
        }
    }
}
