//! Component traits: the contract between generated code and the runtime.
//!
//! A problem is composed of three kinds of component (thesis Table 7.1):
//! - an **agent** owns states `x` and controls `u`, dynamics `f`, costs and constraints;
//! - a **constraint** adds costs and constraints on one agent;
//! - a **coupling** adds costs and constraints over two agents `i` and `j`.
//!
//! Every component reads its agents through *sides*: named lists of the states and controls it
//! uses. An agent's single side is all of its states and controls; a constraint or coupling
//! names only what it needs (a collision-avoidance coupling names `x, y, z` on both sides), so
//! one coupling serves every agent type that has those names. The runtime binds sides to agents
//! by name when the component is added and gathers the named entries into contiguous buffers.
//!
//! The `denmpc-macros` crate generates implementations of [`Component`] from the DSL; hand
//! implementations are possible (tests do this). The trait is object safe: the runtime composes
//! `Box<dyn Component>` chosen at run time.
//!
//! Architecture invariant: every method here writes into caller buffers, never allocates, never
//! panics and never blocks. Buffer lengths are those announced by [`Component::info`]; the
//! runtime checks them once when the component is added.

/// What a component is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Kind {
    /// States, controls, dynamics, costs, constraints.
    Agent,
    /// Extra costs and constraints on one agent.
    Constraint,
    /// Costs and constraints over two agents.
    Coupling,
}

/// The states and controls a component reads from one agent, by name, in its own order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Side {
    /// Side name as written in the DSL (`i`, `j`, or the agent's own name).
    pub name: &'static str,
    /// State names, in the order of the component's state buffer for this side.
    pub states: &'static [&'static str],
    /// Control names, in the order of the component's control buffer for this side.
    pub controls: &'static [&'static str],
}

/// A runtime parameter (scalar or vector) in the component's parameter vector.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ParamInfo {
    /// Name as written in the DSL.
    pub name: &'static str,
    /// First entry in the parameter vector.
    pub offset: usize,
    /// Number of entries (1 for a scalar).
    pub len: usize,
    /// Doc comment from the DSL (may be empty).
    pub doc: &'static str,
}

/// How one block of inequality constraints `c(x, u) <= 0` is handled. The `usize` fields are
/// offsets of the method's parameters in the component's parameter vector, so that events can
/// change them at run time.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InequalityMethod {
    /// Relaxed primal barrier `weight * B(-c)` (algorithm.md §4).
    Barrier {
        /// Offset of the barrier weight `q`.
        weight: usize,
        /// Offset of the relaxation threshold `delta`.
        delta: usize,
    },
    /// Auxiliary variables: `c + nu^2 = 0` with multiplier `lambda_in` and reward `-r nu`.
    Auxiliary {
        /// Offset of the slack reward `r`.
        reward: usize,
        /// Offset of the lower bound `nu_min` the slack is clipped to after each update.
        nu_min: usize,
    },
    /// Soft constraint `kappa_h * sig(c, kappa_a)` (4.141).
    Sigmoid {
        /// Offset of the height `kappa_h`.
        kappa_h: usize,
        /// Offset of the steepness `kappa_a`.
        kappa_a: usize,
    },
}

/// A named block of constraint rows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConstraintBlock<M> {
    /// Name as written in the DSL.
    pub name: &'static str,
    /// First row in the component's residual vector.
    pub offset: usize,
    /// Number of rows.
    pub len: usize,
    /// The handling method (inequalities) or `()` (equalities).
    pub method: M,
}

/// Static description of a component type.
#[derive(Clone, Copy, Debug)]
pub struct ComponentInfo {
    /// Type name.
    pub name: &'static str,
    /// Doc comment from the DSL.
    pub doc: &'static str,
    /// Agent, constraint or coupling.
    pub kind: Kind,
    /// One side for agents and constraints, two (`i`, `j`) for couplings.
    pub sides: &'static [Side],
    /// Runtime parameters.
    pub params: &'static [ParamInfo],
    /// Default parameter vector (its length is the parameter count).
    pub default_params: &'static [f64],
    /// Equality constraint blocks; their rows sum to `n_eq`.
    pub equalities: &'static [ConstraintBlock<()>],
    /// Number of equality rows.
    pub n_eq: usize,
    /// Inequality constraint blocks; their rows sum to `n_in`.
    pub inequalities: &'static [ConstraintBlock<InequalityMethod>],
    /// Number of inequality rows.
    pub n_in: usize,
}

impl ComponentInfo {
    /// The side of index `k` (0 = `i`/own, 1 = `j`).
    pub fn side(&self, k: usize) -> Option<&'static Side> {
        self.sides.get(k)
    }
    /// Parameter by name.
    pub fn param(&self, name: &str) -> Option<&'static ParamInfo> {
        self.params.iter().find(|p| p.name == name)
    }
    /// Number of parameter entries.
    pub fn n_params(&self) -> usize {
        self.default_params.len()
    }
}

/// Inputs of a component at one point of the horizon. For single-sided components the second
/// side's slices are empty.
#[derive(Clone, Copy, Debug)]
pub struct Point<'a> {
    /// Time.
    pub t: f64,
    /// States per side, each in the side's declared order.
    pub x: [&'a [f64]; 2],
    /// Controls per side.
    pub u: [&'a [f64]; 2],
    /// The component's parameter vector.
    pub p: &'a [f64],
}

/// Multipliers of one stage for the fused gradient kernel.
#[derive(Clone, Copy, Debug)]
pub struct Multipliers<'a> {
    /// Costate of the agent's states (agents only; empty otherwise).
    pub lambda: &'a [f64],
    /// Multipliers of the equality rows (`n_eq`).
    pub mu: &'a [f64],
    /// Weights of the inequality rows (`n_in`), set by the inequality methods: the gradient
    /// kernel adds `(dc/dx)^T weight` and `(dc/du)^T weight`.
    pub weight: &'a [f64],
}

/// Gradient accumulators per side, `+=` semantics.
#[derive(Debug)]
pub struct Gradient<'a> {
    /// `dH/dx` per side, in the side's declared state order.
    pub dx: [&'a mut [f64]; 2],
    /// `dH/du` per side.
    pub du: [&'a mut [f64]; 2],
}

/// A component compiled from the DSL (or written by hand).
///
/// The stage Hamiltonian contribution of a component is
/// `H_c = L + lambda^T f + mu^T ceq + weight^T cin`; terms the DSL marks as acting on side `i`
/// only contribute nothing to side `j`'s gradients (thesis §7.2).
pub trait Component: Send + Sync {
    /// Static description: names, dimensions, parameters, constraint blocks.
    fn info(&self) -> &'static ComponentInfo;

    /// Agent dynamics `dx = f(t, x, u)`. Other kinds write nothing.
    fn dynamics(&self, at: &Point<'_>, dx: &mut [f64]);

    /// Constraint residuals `ceq` (length `n_eq`) and `cin` (length `n_in`).
    fn residuals(&self, at: &Point<'_>, ceq: &mut [f64], cin: &mut [f64]);

    /// Fused stage kernel: accumulates `dH_c/dx` and `dH_c/du` of every side.
    fn stage_gradient(&self, at: &Point<'_>, m: &Multipliers<'_>, out: Gradient<'_>);

    /// Accumulates `dV/dx` of every side (`u` and `t` of `at` as at the end of the horizon).
    fn final_gradient(&self, at: &Point<'_>, out: [&mut [f64]; 2]);

    /// Stage cost `L` (for reports and tests; not on the solver's hot path).
    fn stage_cost(&self, at: &Point<'_>) -> f64;

    /// Final cost `V`.
    fn final_cost(&self, at: &Point<'_>) -> f64;
}
