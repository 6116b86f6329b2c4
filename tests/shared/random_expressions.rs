//! Deterministic random expressions, shared by `build.rs` (which emits their code) and
//! `tests/emitted_matches_eval.rs` (which regenerates the same graph and compares the compiled
//! code with the evaluator). Same seed, same generator, same graph: nothing is passed between
//! the two but this file.
#![allow(dead_code)]

use denmpc_codegen::{Func, Function, Graph, Id, VectorId};

/// Seed of the expressions.
pub const SEED: u64 = 0x00de_0e3c_2024_0612;
/// Number of expressions.
pub const COUNT: usize = 40;
/// Maximum depth of an expression tree.
const DEPTH: u32 = 5;
/// Number of variables: `x[0..3]`, `y[0..2]`, `t`, in that order in gradients.
pub const NVARS: usize = 6;

/// SplitMix64: a small, good, deterministic generator.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in `0..n`.
    pub fn below(&mut self, n: u64) -> u64 {
        self.next_u64() % n
    }
    /// Uniform in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }
    fn pick<T: Copy>(&mut self, items: &[T]) -> T {
        items[self.below(items.len() as u64) as usize]
    }
}

/// The generated expressions in one graph, with the functions to emit for each.
pub struct Expressions {
    pub graph: Graph,
    pub t: VectorId,
    pub x: VectorId,
    pub y: VectorId,
    /// `x[0..3]`, `y[0..2]`, `t`.
    pub vars: Vec<Id>,
    pub values: Vec<Id>,
    /// Gradient of each value with respect to `vars`.
    pub gradients: Vec<Vec<Id>>,
}

impl Expressions {
    /// Arguments of every emitted function, in order: `t: f64, x: &[f64; 3], y: &[f64; 2]`.
    pub fn args(&self) -> [VectorId; 3] {
        [self.t, self.x, self.y]
    }

    /// For expression `k`: `value_k` returns the value; `gradient_k` writes the gradient;
    /// `fused_k` accumulates the gradient into `grad` and returns the value (one bundle with
    /// shared temporaries).
    pub fn functions(&self, k: usize) -> [Function; 3] {
        let args = self.args();
        [
            Function::new(format!("value_{k}"), &args).returns(self.values[k]),
            Function::new(format!("gradient_{k}"), &args).output("out", self.gradients[k].clone()),
            Function::new(format!("fused_{k}"), &args)
                .accumulate("grad", self.gradients[k].clone())
                .returns(self.values[k]),
        ]
    }
}

struct Generator {
    g: Graph,
    rng: Rng,
    vars: Vec<Id>,
}

impl Generator {
    fn leaf(&mut self) -> Id {
        match self.rng.below(8) {
            0 => {
                // Arbitrary finite constants: emitted literals must round-trip exactly.
                let c = self
                    .rng
                    .pick(&[0.0, 1.0, -1.0, 2.0, 0.5, 0.1, 1e-7, -12345.678]);
                self.g.constant(c)
            }
            1 => {
                let c = self.rng.uniform(-3.0, 3.0);
                self.g.constant(c)
            }
            _ => {
                let k = self.rng.below(NVARS as u64) as usize;
                self.vars[k]
            }
        }
    }

    /// `0.5 + e^2`: keeps ln, sqrt and real powers in their domain most of the time.
    fn positive(&mut self, e: Id) -> Id {
        let half = self.g.constant(0.5);
        let e2 = self.g.powi(e, 2);
        self.g.add(half, e2)
    }

    fn expr(&mut self, depth: u32) -> Id {
        if depth == 0 || self.rng.below(6) == 0 {
            return self.leaf();
        }
        let d = depth - 1;
        let a = self.expr(d);
        match self.rng.below(17) {
            0 => {
                let b = self.expr(d);
                self.g.add(a, b)
            }
            1 => {
                let b = self.expr(d);
                self.g.sub(a, b)
            }
            2 => {
                let b = self.expr(d);
                self.g.mul(a, b)
            }
            3 => {
                let b = self.expr(d);
                self.g.div(a, b)
            }
            4 => {
                let b = self.expr(d);
                let b = self.positive(b);
                self.g.div(a, b)
            }
            5 => self.g.neg(a),
            6 => {
                let n = self.rng.pick(&[-2, -1, 2, 3, 4]);
                self.g.powi(a, n)
            }
            7 => {
                let e = self.rng.pick(&[0.5, 1.5, 2.5, -0.5, 0.3]);
                let a = self.positive(a);
                self.g.powf(a, e)
            }
            8 => {
                let f = self.rng.pick(&Func::ALL);
                self.g.func(f, a)
            }
            9 => {
                let f = self.rng.pick(&[Func::Sqrt, Func::Ln]);
                let a = self.positive(a);
                self.g.func(f, a)
            }
            10 => {
                let b = self.expr(d);
                self.g.atan2(a, b)
            }
            11 => {
                let b = self.expr(d);
                self.g.sig(a, b)
            }
            12 => {
                let b = self.expr(d);
                self.g.norm(&[a, b])
            }
            13 => {
                // The same operand twice, for the simplification rules.
                match self.rng.below(4) {
                    0 => self.g.sub(a, a),
                    1 => self.g.mul(a, a),
                    2 => self.g.add(a, a),
                    _ => self.g.div(a, a),
                }
            }
            14 => {
                let c = self.rng.pick(&[2.0, -3.0, 0.25]);
                let c = self.g.constant(c);
                let ca = self.g.mul(c, a);
                self.g.add(ca, a)
            }
            15 => {
                let t = self.g.tanh(a);
                self.g.exp(t)
            }
            _ => {
                let f = self
                    .rng
                    .pick(&[Func::Sin, Func::Cos, Func::Abs, Func::Logistic]);
                self.g.func(f, a)
            }
        }
    }
}

/// The [`COUNT`] expressions of [`SEED`] and their gradients.
pub fn generate() -> Expressions {
    let mut g = Graph::new();
    let t = g.scalar("t");
    let tv = g.find_vector("t").expect("declared");
    let x = g.vector("x", 3);
    let y = g.vector("y", 2);
    let mut vars = g.vars(x);
    vars.extend(g.vars(y));
    vars.push(t);
    let mut generator = Generator {
        g,
        rng: Rng::new(SEED),
        vars,
    };
    let values: Vec<Id> = (0..COUNT).map(|_| generator.expr(DEPTH)).collect();
    let Generator { mut g, vars, .. } = generator;
    let gradients = values.iter().map(|&v| g.gradient(v, &vars)).collect();
    Expressions {
        graph: g,
        t: tv,
        x,
        y,
        vars,
        values,
        gradients,
    }
}
