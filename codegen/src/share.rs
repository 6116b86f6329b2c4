//! Values one function computes and hands on to another evaluated at the same inputs.
//!
//! The solver calls an agent's dynamics and its stage kernel at the same `(t, x, u, p)` in every
//! sweep, and both compute the same sines, cosines and other calls of elementary functions
//! (hash-consing makes them the same nodes). [`Graph::share`] picks those calls, gives the
//! producing function an extra output `cache` that stores them, and rewrites the consuming
//! function to read them from an extra input vector instead of calling them again. Every other
//! node is rebuilt as it was (interned, not re-simplified), so the consumer evaluates the same
//! operations on the same values: its results are bit-identical to the original's.

use std::collections::HashMap;

use crate::emit::Function;
use crate::graph::{Func, Graph, Id, Node, VectorId};

/// The two functions of [`Graph::share`].
#[derive(Clone, Debug)]
pub struct Shared {
    /// The producer with the extra output `cache` (written with `=`).
    pub producer: Function,
    /// The consumer reading the cached values from the input vector `cache`, after its other
    /// arguments.
    pub consumer: Function,
    /// Number of cached values (the length of `cache`).
    pub len: usize,
    /// The cached nodes, in `cache` order (for [`Graph::read_cached`]).
    pub cached: Vec<Id>,
    /// The cache vector.
    pub cache: VectorId,
}

/// True for the nodes worth caching: calls of an elementary function costing far more than a
/// load (abs and sign are a few instructions, arithmetic one).
fn expensive(node: Node) -> bool {
    match node {
        Node::Func(f, _) => !matches!(f, Func::Abs | Func::Sign),
        Node::Powf(..) | Node::Atan2(..) => true,
        _ => false,
    }
}

impl Graph {
    /// The expensive calls (elementary functions, `powf`, `atan2`) that both `producer` and
    /// `consumer` compute, and the two functions rewritten to pass them through a vector named
    /// `cache_name` (declared here): `None` if they share none. Only the calls the rewritten
    /// consumer still reads are cached (a call used only inside another cached call is not).
    ///
    /// # Panics
    /// If `cache_name` is already declared (a code-generation-time error of the caller).
    pub fn share(
        &mut self,
        producer: &Function,
        consumer: &Function,
        cache_name: &str,
    ) -> Option<Shared> {
        let consumer_roots = consumer.roots();
        let mut in_producer = vec![false; self.len()];
        for id in self.reachable(&producer.roots()) {
            in_producer[id.index()] = true;
        }
        let candidate = |g: &Graph, id: Id| in_producer[id.index()] && expensive(g.node(id));
        // Walk the consumer from its roots, stopping at candidates: those reached are the
        // values it still needs once the candidates are read from the cache.
        let mut reached = vec![false; self.len()];
        let mut stack = consumer_roots.clone();
        let mut cached = Vec::new();
        while let Some(id) = stack.pop() {
            if std::mem::replace(&mut reached[id.index()], true) {
                continue;
            }
            if candidate(self, id) {
                cached.push(id);
            } else {
                stack.extend(self.node(id).operands());
            }
        }
        if cached.is_empty() {
            return None;
        }
        cached.sort();
        let cache = self.vector(cache_name, cached.len());
        let rewritten = self.read_cached(consumer, &cached, cache);
        let len = cached.len();
        let mut stored = producer.clone();
        stored.outputs.push(crate::emit::Output {
            name: cache_name.to_string(),
            values: cached.clone(),
            accumulate: false,
        });
        Some(Shared {
            producer: stored,
            consumer: rewritten,
            len,
            cached,
            cache,
        })
    }

    /// `consumer` rewritten to read the nodes `cached` from the vector `cache` (entry `k` is
    /// `cached[k]`, as [`Graph::share`] stores them) wherever it computes them, with `cache`
    /// as its last argument; every other node rebuilt as it was, so its results are
    /// bit-identical to the original's when `cache` holds those values. Also for a function
    /// that computes only some of them (the others are not read).
    pub fn read_cached(&mut self, consumer: &Function, cached: &[Id], cache: VectorId) -> Function {
        let consumer_roots = consumer.roots();
        let replace: HashMap<Id, Id> = cached
            .iter()
            .enumerate()
            .map(|(k, &id)| (id, self.var(cache, k)))
            .collect();
        let mut rebuilt: HashMap<Id, Id> = HashMap::new();
        for id in self.reachable(&consumer_roots) {
            let new = match replace.get(&id) {
                Some(&v) => v,
                None => {
                    let m = |a: Id| rebuilt.get(&a).copied().unwrap_or(a);
                    let node = match self.node(id) {
                        n @ (Node::Const(_) | Node::Var(_)) => n,
                        Node::Add(a, b) => Node::Add(m(a), m(b)),
                        Node::Sub(a, b) => Node::Sub(m(a), m(b)),
                        Node::Mul(a, b) => Node::Mul(m(a), m(b)),
                        Node::Div(a, b) => Node::Div(m(a), m(b)),
                        Node::Neg(a) => Node::Neg(m(a)),
                        Node::Powi(a, n) => Node::Powi(m(a), n),
                        Node::Powf(a, e) => Node::Powf(m(a), e),
                        Node::Func(f, a) => Node::Func(f, m(a)),
                        Node::Atan2(y, x) => Node::Atan2(m(y), m(x)),
                        Node::SafeDiv(a, b) => Node::SafeDiv(m(a), m(b)),
                    };
                    self.intern(node)
                }
            };
            rebuilt.insert(id, new);
        }
        let map = |v: &[Id]| -> Vec<Id> { v.iter().map(|id| rebuilt[id]).collect() };
        let mut rewritten = consumer.clone();
        rewritten.args.push(cache);
        for o in &mut rewritten.outputs {
            o.values = map(&o.values);
        }
        rewritten.returns = consumer.returns.map(|r| rebuilt[&r]);
        rewritten
    }
}
