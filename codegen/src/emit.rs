//! Scheduling and Rust emission of bundles of functions.
//!
//! A [`Function`] names its arguments (whole variable vectors, emitted as `&[f64; N]`, scalars as
//! `f64`), its outputs (written `out[k] = ..` or accumulated `out[k] += ..` into `&mut [f64; N]`)
//! and an optional scalar return value. Emission schedules exactly the nodes its outputs reach
//! (dead-code elimination), in id order (a topological order), binds every node used more than
//! once to a temporary `let tK` (common subexpressions, shared across all outputs of the
//! function) and inlines the rest. Temporaries are numbered in schedule order, so names are
//! stable under unrelated changes elsewhere in the graph.
//!
//! Architecture invariant: emitted code is straight-line `f64` arithmetic on fixed-size arrays
//! with constant indices: no heap allocation, no loops, no panicking path (an out-of-range
//! constant index is a compile error, not a run-time panic), no dependency on this crate.

use std::collections::{BTreeMap, HashMap};
use std::fmt;

use proc_macro2::{Literal, Span, TokenStream};
use quote::{format_ident, quote};

use crate::graph::{Func, Graph, Id, Node, VectorId};

/// One output array of a [`Function`].
#[derive(Clone, Debug)]
pub struct Output {
    /// Argument name of the output array.
    pub name: String,
    /// One expression per entry.
    pub values: Vec<Id>,
    /// `out[k] += value` instead of `out[k] = value` (zeros are then skipped).
    pub accumulate: bool,
}

/// A function to emit: arguments, outputs and an optional scalar return value.
#[derive(Clone, Debug, Default)]
pub struct Function {
    /// Rust name of the function.
    pub name: String,
    /// Doc comment lines.
    pub doc: Vec<String>,
    /// Input vectors, in argument order. Every vector the outputs read must be listed; listed
    /// vectors that are not read are emitted with a leading underscore.
    pub args: Vec<VectorId>,
    /// Output arrays, after the inputs in argument order.
    pub outputs: Vec<Output>,
    /// Scalar return value.
    pub returns: Option<Id>,
}

impl Function {
    /// A function with the given name and input vectors and no outputs yet.
    pub fn new(name: impl Into<String>, args: &[VectorId]) -> Self {
        Function {
            name: name.into(),
            args: args.to_vec(),
            ..Function::default()
        }
    }
    /// Adds a doc line.
    pub fn doc(mut self, line: impl Into<String>) -> Self {
        self.doc.push(line.into());
        self
    }
    /// Adds an output array written with `=`.
    pub fn output(mut self, name: impl Into<String>, values: Vec<Id>) -> Self {
        self.outputs.push(Output {
            name: name.into(),
            values,
            accumulate: false,
        });
        self
    }
    /// Adds an output array accumulated with `+=`.
    pub fn accumulate(mut self, name: impl Into<String>, values: Vec<Id>) -> Self {
        self.outputs.push(Output {
            name: name.into(),
            values,
            accumulate: true,
        });
        self
    }
    /// Sets the scalar return value.
    pub fn returns(mut self, value: Id) -> Self {
        self.returns = Some(value);
        self
    }
    pub(crate) fn roots(&self) -> Vec<Id> {
        self.outputs
            .iter()
            .flat_map(|o| o.values.iter().copied())
            .chain(self.returns)
            .collect()
    }
}

/// Why a function cannot be emitted.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum EmitError {
    /// The outputs read a vector that is not an argument.
    MissingArgument {
        /// The function.
        function: String,
        /// The vector.
        vector: String,
    },
    /// Two arguments or outputs share a name.
    DuplicateName {
        /// The function.
        function: String,
        /// The name.
        name: String,
    },
    /// An argument or output is named like a temporary (`t` and digits).
    ReservedName {
        /// The function.
        function: String,
        /// The name.
        name: String,
    },
}

impl fmt::Display for EmitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EmitError::MissingArgument { function, vector } => write!(
                f,
                "function `{function}` reads vector `{vector}`, which is not one of its arguments"
            ),
            EmitError::DuplicateName { function, name } => {
                write!(f, "function `{function}` has two arguments named `{name}`")
            }
            EmitError::ReservedName { function, name } => write!(
                f,
                "function `{function}`: argument name `{name}` is reserved for temporaries"
            ),
        }
    }
}

impl std::error::Error for EmitError {}

/// Operation counts of an emitted function.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct OpCounts {
    /// Additions and subtractions (including `+=` into outputs).
    pub add: usize,
    /// Multiplications (`x.powi(n)` counts as its square-and-multiply chain).
    pub mul: usize,
    /// Divisions (guarded divisions included).
    pub div: usize,
    /// Negations.
    pub neg: usize,
    /// Calls of sqrt, exp, ln, sin, cos, tan, tanh, atan2, powf (the logistic function counts
    /// as one exp plus one addition and one division).
    pub transcendental: usize,
    /// Comparisons and selections: abs, sign, guards of guarded divisions.
    pub other: usize,
}

impl OpCounts {
    /// All operations, each weighted 1.
    pub fn total(&self) -> usize {
        self.add + self.mul + self.div + self.neg + self.transcendental + self.other
    }
}

impl std::ops::Add for OpCounts {
    type Output = OpCounts;
    fn add(self, o: OpCounts) -> OpCounts {
        OpCounts {
            add: self.add + o.add,
            mul: self.mul + o.mul,
            div: self.div + o.div,
            neg: self.neg + o.neg,
            transcendental: self.transcendental + o.transcendental,
            other: self.other + o.other,
        }
    }
}

impl fmt::Display for OpCounts {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} ops ({} add, {} mul, {} div, {} neg, {} transc, {} other)",
            self.total(),
            self.add,
            self.mul,
            self.div,
            self.neg,
            self.transcendental,
            self.other
        )
    }
}

/// Multiplications of `x.powi(n)` by square-and-multiply (plus one division for `n < 0`).
fn powi_cost(n: i32) -> (usize, usize) {
    let m = n.unsigned_abs();
    let muls = (31 - m.leading_zeros()) as usize + m.count_ones() as usize - 1;
    (muls, usize::from(n < 0))
}

fn node_cost(node: Node) -> OpCounts {
    let mut c = OpCounts::default();
    match node {
        Node::Const(_) | Node::Var(_) => {}
        Node::Add(..) | Node::Sub(..) => c.add = 1,
        Node::Mul(..) => c.mul = 1,
        Node::Div(..) => c.div = 1,
        Node::SafeDiv(..) => {
            c.div = 1;
            c.other = 1;
        }
        Node::Neg(_) => c.neg = 1,
        Node::Powi(_, n) => (c.mul, c.div) = powi_cost(n),
        Node::Powf(..) | Node::Atan2(..) => c.transcendental = 1,
        Node::Func(f, _) => match f {
            Func::Abs | Func::Sign => c.other = 1,
            Func::Logistic => {
                c.transcendental = 1;
                c.add = 1;
                c.div = 1;
                c.neg = 1;
            }
            _ => c.transcendental = 1,
        },
    }
    c
}

/// The emission plan of one function: which nodes are computed and which get temporaries.
struct Schedule {
    /// Non-leaf nodes the outputs reach, ascending.
    nodes: Vec<Id>,
    /// Nodes bound to a temporary, with its number.
    temps: HashMap<Id, usize>,
}

/// Operator precedence of an emitted expression, loosest first.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Prec {
    /// An `if` expression: parenthesised everywhere except as a whole statement.
    Branch,
    Sum,
    Product,
    Unary,
    Atom,
}

struct Emitter<'g> {
    graph: &'g Graph,
    schedule: Schedule,
    /// Whether the emitted expression of a node has type `f64` by itself, see [`Graph::typed`].
    typed: HashMap<Id, bool>,
}

impl Graph {
    fn schedule(&self, f: &Function) -> Schedule {
        let nodes: Vec<Id> = self
            .reachable(&f.roots())
            .into_iter()
            .filter(|&id| !matches!(self.node(id), Node::Const(_) | Node::Var(_)))
            .collect();
        let mut uses: HashMap<Id, usize> = HashMap::new();
        for &id in &nodes {
            for a in self.node(id).operands() {
                *uses.entry(a).or_default() += 1;
            }
            // Operands the emitted text reads twice: the divisor of a guarded division (test and
            // quotient) and the argument of sign (two tests). They need a temporary too.
            match self.node(id) {
                Node::SafeDiv(_, b) | Node::Func(Func::Sign, b) => {
                    *uses.entry(b).or_default() += 1;
                }
                _ => {}
            }
        }
        for r in f.roots() {
            *uses.entry(r).or_default() += 1;
        }
        let mut temps = HashMap::new();
        for &id in &nodes {
            if uses.get(&id).copied().unwrap_or(0) >= 2 {
                let k = temps.len();
                temps.insert(id, k);
            }
        }
        Schedule { nodes, temps }
    }

    /// Whether the emitted expression of each node reachable from `roots` has type `f64` by
    /// itself. Literals, sign's `if` of literals and arithmetic of only those have type `{float}`
    /// until the context fixes it, and no method can be called on them (E0689), so they are
    /// emitted as `f64::sqrt(x)` instead of `x.sqrt()`.
    fn typed(&self, roots: &[Id]) -> HashMap<Id, bool> {
        let mut typed = HashMap::new();
        for id in self.reachable(roots) {
            let t = match self.node(id) {
                Node::Const(_) | Node::Func(Func::Sign, _) => false,
                Node::Var(_)
                | Node::Powi(..)
                | Node::Powf(..)
                | Node::Func(..)
                | Node::Atan2(..) => true,
                Node::Neg(a) => typed[&a],
                Node::Add(a, b)
                | Node::Sub(a, b)
                | Node::Mul(a, b)
                | Node::Div(a, b)
                | Node::SafeDiv(a, b) => typed[&a] || typed[&b],
            };
            typed.insert(id, t);
        }
        typed
    }

    /// Operation counts of `f` as emitted (each scheduled node once, plus `+=` into outputs).
    pub fn op_counts(&self, f: &Function) -> OpCounts {
        let s = self.schedule(f);
        let mut c = s.nodes.iter().fold(OpCounts::default(), |acc, &id| {
            acc + node_cost(self.node(id))
        });
        for o in f.outputs.iter().filter(|o| o.accumulate) {
            c.add += o.values.iter().filter(|&&v| !self.is_const(v, 0.0)).count();
        }
        c
    }

    /// Vectors read by the outputs of `f`.
    fn vectors_read(&self, f: &Function) -> BTreeMap<VectorId, ()> {
        self.reachable(&f.roots())
            .into_iter()
            .filter_map(|id| match self.node(id) {
                Node::Var(v) => Some((v.vector, ())),
                _ => None,
            })
            .collect()
    }

    /// Emits one function as a Rust item.
    pub fn emit_function(&self, f: &Function) -> Result<TokenStream, EmitError> {
        let read = self.vectors_read(f);
        if let Some((&v, _)) = read.iter().find(|(v, _)| !f.args.contains(v)) {
            return Err(EmitError::MissingArgument {
                function: f.name.clone(),
                vector: self.vector_info(v).name.clone(),
            });
        }
        let mut names: Vec<&str> = f
            .args
            .iter()
            .map(|&v| self.vector_info(v).name.as_str())
            .collect();
        names.extend(f.outputs.iter().map(|o| o.name.as_str()));
        for (i, n) in names.iter().enumerate() {
            if names[..i].contains(n) {
                return Err(EmitError::DuplicateName {
                    function: f.name.clone(),
                    name: n.to_string(),
                });
            }
            if is_temporary_name(n) {
                return Err(EmitError::ReservedName {
                    function: f.name.clone(),
                    name: n.to_string(),
                });
            }
        }

        let emitter = Emitter {
            graph: self,
            schedule: self.schedule(f),
            typed: self.typed(&f.roots()),
        };
        let mut params = Vec::new();
        for &v in &f.args {
            let info = self.vector_info(v);
            let used = read.contains_key(&v);
            let name = if used {
                format_ident!("{}", info.name)
            } else {
                format_ident!("_{}", info.name)
            };
            let len = Literal::usize_unsuffixed(info.len as usize);
            params.push(if info.scalar {
                quote!(#name: f64)
            } else {
                quote!(#name: &[f64; #len])
            });
        }
        for o in &f.outputs {
            let writes = o
                .values
                .iter()
                .any(|&v| !(o.accumulate && self.is_const(v, 0.0)));
            let name = if writes {
                format_ident!("{}", o.name)
            } else {
                format_ident!("_{}", o.name)
            };
            let len = Literal::usize_unsuffixed(o.values.len());
            params.push(quote!(#name: &mut [f64; #len]));
        }

        let mut body = Vec::new();
        for &id in &emitter.schedule.nodes {
            if let Some(&k) = emitter.schedule.temps.get(&id) {
                let t = format_ident!("t{}", k);
                let e = emitter.node_expr(id).0;
                body.push(quote!(let #t = #e;));
            }
        }
        for o in &f.outputs {
            let name = format_ident!("{}", o.name);
            for (k, &v) in o.values.iter().enumerate() {
                let k = Literal::usize_unsuffixed(k);
                if o.accumulate {
                    if !self.is_const(v, 0.0) {
                        let e = emitter.expr(v, Prec::Branch);
                        body.push(quote!(#name[#k] += #e;));
                    }
                } else {
                    let e = emitter.expr(v, Prec::Branch);
                    body.push(quote!(#name[#k] = #e;));
                }
            }
        }
        let ret_ty = f.returns.map(|_| quote!(-> f64));
        let ret = f.returns.map(|r| emitter.expr(r, Prec::Branch));
        let fname = format_ident!("{}", f.name);
        let docs = f.doc.iter().map(|d| {
            let d = format!(" {d}");
            quote!(#[doc = #d])
        });
        Ok(quote! {
            #(#docs)*
            #[inline]
            #[allow(clippy::approx_constant, clippy::excessive_precision, clippy::neg_multiply)]
            pub fn #fname(#(#params),*) #ret_ty {
                #(#body)*
                #ret
            }
        })
    }

    /// Emits several functions; see [`Graph::emit_function`].
    pub fn emit_functions(&self, fs: &[Function]) -> Result<TokenStream, EmitError> {
        let mut out = TokenStream::new();
        for f in fs {
            out.extend(self.emit_function(f)?);
        }
        Ok(out)
    }
}

impl Emitter<'_> {
    /// The expression for `id` in a context that needs at least precedence `min`.
    fn expr(&self, id: Id, min: Prec) -> TokenStream {
        if let Some(&k) = self.schedule.temps.get(&id) {
            let t = format_ident!("t{}", k);
            return quote!(#t);
        }
        let (tokens, prec) = self.node_expr(id);
        if prec < min {
            quote!((#tokens))
        } else {
            tokens
        }
    }

    /// The method call `x.m(args)`, or `f64::m(x, args)` where `x` has no concrete type.
    fn method(&self, receiver: Id, m: &str, args: TokenStream) -> TokenStream {
        let m = proc_macro2::Ident::new(m, Span::call_site());
        if self.typed[&receiver] {
            let x = self.expr(receiver, Prec::Atom);
            quote!(#x.#m(#args))
        } else {
            let x = self.expr(receiver, Prec::Branch);
            let comma = (!args.is_empty()).then(|| quote!(,));
            quote!(f64::#m(#x #comma #args))
        }
    }

    fn literal(value: f64) -> (TokenStream, Prec) {
        let lit = Literal::f64_unsuffixed(value.abs());
        if value.is_sign_negative() && value != 0.0 {
            (quote!(-#lit), Prec::Unary)
        } else {
            (quote!(#lit), Prec::Atom)
        }
    }

    /// The expression computing node `id` from its operands (ignoring its own temporary).
    fn node_expr(&self, id: Id) -> (TokenStream, Prec) {
        let g = self.graph;
        let e = |a: Id, p: Prec| self.expr(a, p);
        match g.node(id) {
            Node::Const(c) => Self::literal(c.get()),
            Node::Var(v) => {
                let info = g.vector_info(v.vector);
                let name = format_ident!("{}", info.name);
                if info.scalar {
                    (quote!(#name), Prec::Atom)
                } else {
                    let k = Literal::usize_unsuffixed(v.index as usize);
                    (quote!(#name[#k]), Prec::Atom)
                }
            }
            Node::Add(a, b) => {
                // A leading negative constant reads better as a trailing subtraction.
                if let Some(c) = g.as_const(a)
                    && c < 0.0
                {
                    let x = e(b, Prec::Sum);
                    let lit = Literal::f64_unsuffixed(-c);
                    return (quote!(#x - #lit), Prec::Sum);
                }
                let (x, y) = (e(a, Prec::Sum), e(b, Prec::Product));
                (quote!(#x + #y), Prec::Sum)
            }
            Node::Sub(a, b) => {
                let (x, y) = (e(a, Prec::Sum), e(b, Prec::Product));
                (quote!(#x - #y), Prec::Sum)
            }
            Node::Mul(a, b) => {
                let (x, y) = (e(a, Prec::Product), e(b, Prec::Unary));
                (quote!(#x * #y), Prec::Product)
            }
            Node::Div(a, b) => {
                let (x, y) = (e(a, Prec::Product), e(b, Prec::Unary));
                (quote!(#x / #y), Prec::Product)
            }
            Node::Neg(a) => {
                let x = e(a, Prec::Unary);
                (quote!(-#x), Prec::Unary)
            }
            Node::Powi(a, n) => {
                let n = Literal::i32_unsuffixed(n);
                (self.method(a, "powi", quote!(#n)), Prec::Atom)
            }
            Node::Powf(a, p) => {
                let p = Self::literal(p.get()).0;
                (self.method(a, "powf", p), Prec::Atom)
            }
            Node::Atan2(y, x) => {
                let x = e(x, Prec::Sum);
                (self.method(y, "atan2", x), Prec::Atom)
            }
            Node::SafeDiv(a, b) => {
                let (x, y) = (e(a, Prec::Product), e(b, Prec::Unary));
                // Guarded quotient: 0 where the divisor is 0 (see `crate::diff`).
                (quote!(if #y == 0.0 { 0.0 } else { #x / #y }), Prec::Branch)
            }
            Node::Func(f, a) => match f {
                Func::Sign => {
                    let y = e(a, Prec::Unary);
                    (
                        quote!(if #y > 0.0 { 1.0 } else if #y < 0.0 { -1.0 } else { 0.0 }),
                        Prec::Branch,
                    )
                }
                Func::Logistic => {
                    let exp = match g.node(a) {
                        Node::Neg(z) => self.method(z, "exp", TokenStream::new()),
                        _ if self.typed[&a] => {
                            let y = e(a, Prec::Unary);
                            quote!((-#y).exp())
                        }
                        _ => {
                            let y = e(a, Prec::Unary);
                            quote!(f64::exp(-#y))
                        }
                    };
                    (quote!(1.0 / (1.0 + #exp)), Prec::Product)
                }
                _ => {
                    let m = self.method(a, f.name(), TokenStream::new());
                    (m, Prec::Atom)
                }
            },
        }
    }
}

/// Temporaries are `t0`, `t1`, ...: argument names of that form would be shadowed.
fn is_temporary_name(name: &str) -> bool {
    name.strip_prefix('t')
        .is_some_and(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()))
}

/// Formats emitted items with prettyplease (for committed files, snapshots and demos).
///
/// # Panics
/// If `tokens` is not a sequence of Rust items, which emission never produces.
pub fn pretty(tokens: TokenStream) -> String {
    let file: syn::File = syn::parse2(tokens).expect("emitted code parses as Rust items");
    prettyplease::unparse(&file)
}
