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
//! by name when the component is added.
//!
//! Two calling conventions serve the composition's hot path:
//! - the *slice interface* ([`Component::stage_gradient`] and the other required methods): the
//!   runtime gathers each side's named entries into contiguous buffers per call; enough for
//!   hand-written components;
//! - the *bound kernels* ([`Component::stage_bound`], [`Component::dynamics_bound`],
//!   [`Component::final_gradient_bound`]), which the DSL generates: the component reads its
//!   inputs from, and adds its outputs to, the global buffers itself, at the positions of a
//!   [`Binding`] the runtime computes once per layout change. This is the code an `ocp!` fixed
//!   composition emits per component, with the offsets read at run time instead of being
//!   constants, and it makes the modular composition cost about what the fixed one does.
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
    /// The unit of each state (`"m"`, `"m/s"`; `""` where none was declared), as declared in
    /// the DSL (`state x [m], v [m/s];`): the same length as `states`, or empty when the
    /// component declares no units at all (hand-written components may).
    pub state_units: &'static [&'static str],
    /// The unit of each control, as `state_units`.
    pub control_units: &'static [&'static str],
}

impl Side {
    /// A side without units.
    pub const fn new(
        name: &'static str,
        states: &'static [&'static str],
        controls: &'static [&'static str],
    ) -> Self {
        Self {
            name,
            states,
            controls,
            state_units: &[],
            control_units: &[],
        }
    }

    /// The unit of state `k` (`""` if none is declared).
    pub fn state_unit(&self, k: usize) -> &'static str {
        self.state_units.get(k).copied().unwrap_or("")
    }

    /// The unit of control `k` (`""` if none is declared).
    pub fn control_unit(&self, k: usize) -> &'static str {
        self.control_units.get(k).copied().unwrap_or("")
    }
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
    /// Relaxed primal barrier `weight * B(-c)` (thesis (4.119), `denmpc::inequality::barrier`).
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
        /// The reward was left to the default (the DSL's `auxiliary()` without `reward`): a
        /// closed loop adapts it, with the default as its floor
        /// (`denmpc::inequality::AdaptiveReward`); a written reward stays as written.
        adapt_reward: bool,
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

/// A direction in the states and controls of every side: the tangent of a [`Point`] along
/// which the `*_jvp` kernels differentiate (time and parameters are held).
#[derive(Clone, Copy, Debug)]
pub struct Tangent<'a> {
    /// State directions per side.
    pub x: [&'a [f64]; 2],
    /// Control directions per side.
    pub u: [&'a [f64]; 2],
}

/// Gradient accumulators per side, `+=` semantics.
#[derive(Debug)]
pub struct Gradient<'a> {
    /// `dH/dx` per side, in the side's declared state order.
    pub dx: [&'a mut [f64]; 2],
    /// `dH/du` per side.
    pub du: [&'a mut [f64]; 2],
}

/// Where a component's inputs and outputs live in the composed problem's global vectors, for the
/// bound kernels ([`Component::stage_bound`] and siblings). The composition computes it at
/// every relayout, so a bound kernel reads its inputs from, and adds its outputs to, the global buffers without the
/// runtime building per-call slices: the same work an `ocp!` fixed composition does with
/// constant offsets.
///
/// Indices are global and checked by the accessors' users with `get`, so a wrong binding
/// shows up as a failed kernel (NaN outputs), never as a panic.
#[derive(Clone, Debug, Default)]
pub struct Binding {
    /// Per side: global index in `x` (and in `lambda`, `dH/dx`) of each of the side's states.
    pub(crate) x: [Vec<usize>; 2],
    /// Per side: index in the stage vector `w` (and in `F`) of each of the side's controls.
    pub(crate) u: [Vec<usize>; 2],
    /// First state and first control of an agent (its own side is always consecutive).
    pub(crate) own_x: usize,
    pub(crate) own_u: usize,
    /// First entry of the component's parameters in the composition's parameter vector.
    pub(crate) params: usize,
    /// First equality multiplier `mu` in `w` (and first `ceq` row of `F`).
    pub(crate) eq: usize,
    /// First aux variable in `w` (and first aux row of `F`).
    pub(crate) aux: usize,
}

impl Binding {
    /// First state of an agent in `x` (agents only).
    #[inline(always)]
    pub fn own_states(&self) -> usize {
        self.own_x
    }
    /// First control of an agent in `w` (agents only).
    #[inline(always)]
    pub fn own_controls(&self) -> usize {
        self.own_u
    }
    /// First entry of the component's parameters.
    #[inline(always)]
    pub fn params(&self) -> usize {
        self.params
    }
    /// First equality multiplier in `w`, and first `ceq` row of `F`.
    #[inline(always)]
    pub fn equalities(&self) -> usize {
        self.eq
    }
    /// The states of side `side` gathered from `x`, or `None` if the binding does not have
    /// `N` of them or an index is out of range.
    #[inline(always)]
    pub fn gather_states<const N: usize>(&self, side: usize, x: &[f64]) -> Option<[f64; N]> {
        gather(self.x.get(side)?, x)
    }
    /// The controls of side `side` gathered from `w`.
    #[inline(always)]
    pub fn gather_controls<const N: usize>(&self, side: usize, w: &[f64]) -> Option<[f64; N]> {
        gather(self.u.get(side)?, w)
    }
    /// `dst[index of state k of side] += g[k]` (into `dH/dx` or `lambda`).
    #[inline(always)]
    pub fn scatter_states<const N: usize>(&self, side: usize, g: &[f64; N], dst: &mut [f64]) {
        if let Some(idx) = self.x.get(side) {
            scatter_add(idx, g, dst);
        }
    }
    /// `dst[index of control k of side] += g[k]` (into `F`).
    #[inline(always)]
    pub fn scatter_controls<const N: usize>(&self, side: usize, g: &[f64; N], dst: &mut [f64]) {
        if let Some(idx) = self.u.get(side) {
            scatter_add(idx, g, dst);
        }
    }
    /// First aux variable of the component in `w` (and first aux row of `F`).
    #[inline(always)]
    pub fn aux(&self) -> usize {
        self.aux
    }
}

#[inline(always)]
fn gather<const N: usize>(idx: &[usize], src: &[f64]) -> Option<[f64; N]> {
    let idx: &[usize; N] = idx.try_into().ok()?;
    let mut out = [0.0; N];
    for (o, &i) in out.iter_mut().zip(idx) {
        *o = *src.get(i)?;
    }
    Some(out)
}

/// `dst[idx[k]] += g[k]`, skipping indices out of range (also the composition's generic
/// path, whose indices always are in range).
#[inline(always)]
pub(crate) fn scatter_add(idx: &[usize], g: &[f64], dst: &mut [f64]) {
    for (&v, &i) in g.iter().zip(idx) {
        if let Some(d) = dst.get_mut(i) {
            *d += v;
        }
    }
}

/// The global buffers of one [`crate::Ocp::stage`] call, handed to every bound kernel in turn.
#[derive(Debug)]
pub struct StageArgs<'a> {
    /// Time of the stage.
    pub t: f64,
    /// Global state.
    pub x: &'a [f64],
    /// Stage vector (controls, multipliers, aux variables).
    pub w: &'a [f64],
    /// Target residuals of the aux rows when the aux variables are condensed (stage-vector
    /// shaped, only the aux part is read), see [`crate::Ocp::stage`].
    pub aux_target: Option<&'a [f64]>,
    /// Costate of the next stage.
    pub lambda_next: &'a [f64],
    /// The composition's parameter vector.
    pub params: &'a [f64],
    /// `dH/dx` accumulator.
    pub dhdx: &'a mut [f64],
    /// Stage residual `F_l` accumulator (`dH/du`, `ceq`, aux rows; with `aux_target` the aux
    /// part receives the condensed aux values instead).
    pub residual: &'a mut [f64],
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

    /// True if the four `*_jvp` kernels below are implemented (the DSL generates them): the
    /// exact directional derivatives of the solver's GMRES operator
    /// ([`crate::solver::Derivatives::Exact`]) need them of every component.
    fn has_jvp(&self) -> bool {
        false
    }

    /// Directional derivative of the agent's dynamics along `dir`, written into `out`.
    fn dynamics_jvp(&self, at: &Point<'_>, dir: &Tangent<'_>, out: &mut [f64]) {
        let _ = (at, dir, out);
    }

    /// Directional derivatives of `ceq` and `cin` along `dir`, written.
    fn residuals_jvp(&self, at: &Point<'_>, dir: &Tangent<'_>, ceq: &mut [f64], cin: &mut [f64]) {
        let _ = (at, dir, ceq, cin);
    }

    /// Accumulates the directional derivative of [`Component::stage_gradient`]'s outputs
    /// along `dir` and the multiplier directions `dm`.
    fn stage_gradient_jvp(
        &self,
        at: &Point<'_>,
        m: &Multipliers<'_>,
        dir: &Tangent<'_>,
        dm: &Multipliers<'_>,
        out: Gradient<'_>,
    ) {
        let _ = (at, m, dir, dm, out);
    }

    /// [`Component::dynamics_jvp`] reading the values [`Component::dynamics_bound_caching`]
    /// stored into `cache` (length [`Component::stage_cache_len`]) at the same
    /// `(t, x, u, params)`, which the caller guarantees.
    fn dynamics_jvp_cached(
        &self,
        at: &Point<'_>,
        dir: &Tangent<'_>,
        out: &mut [f64],
        cache: &[f64],
    ) {
        let _ = cache;
        self.dynamics_jvp(at, dir, out);
    }

    /// [`Component::stage_gradient_jvp`] reading `cache` as
    /// [`Component::dynamics_jvp_cached`] does.
    fn stage_gradient_jvp_cached(
        &self,
        at: &Point<'_>,
        m: &Multipliers<'_>,
        dir: &Tangent<'_>,
        dm: &Multipliers<'_>,
        out: Gradient<'_>,
        cache: &[f64],
    ) {
        let _ = cache;
        self.stage_gradient_jvp(at, m, dir, dm, out);
    }

    /// Accumulates the directional derivative of [`Component::final_gradient`] along `dir`.
    fn final_gradient_jvp(&self, at: &Point<'_>, dir: &Tangent<'_>, out: [&mut [f64]; 2]) {
        let _ = (at, dir, out);
    }

    /// True if the `*_bound` kernels below are implemented (the DSL generates them). The
    /// composition asks once, when the component is added; otherwise it calls the methods
    /// above with per-call slices.
    fn has_bound_kernels(&self) -> bool {
        false
    }

    /// False if `dV/dx` is identically zero: the composition then skips
    /// [`Component::final_gradient`] (most constraints and couplings).
    fn has_final_gradient(&self) -> bool {
        true
    }

    /// The component's whole part of [`crate::Ocp::stage`] at binding `b`: residuals into the
    /// `ceq` rows of `F`, inequality weights and aux rows by the blocks' methods,
    /// then `dH/dx` and `dH/du` added into `a.dhdx` and the control rows of `a.residual`.
    /// Returns false if a buffer did not fit the binding (nothing sensible was written).
    fn stage_bound(&self, b: &Binding, a: &mut StageArgs<'_>) -> bool {
        let _ = (b, a);
        false
    }

    /// An agent's dynamics at binding `b` into its slice of the global `dx`.
    fn dynamics_bound(
        &self,
        b: &Binding,
        t: f64,
        x: &[f64],
        w: &[f64],
        params: &[f64],
        dx: &mut [f64],
    ) -> bool {
        let _ = (b, t, x, w, params, dx);
        false
    }

    /// Number of values [`Component::dynamics_bound_caching`] stores for
    /// [`Component::stage_bound_cached`] (the DSL counts the elementary-function calls the
    /// two kernels share); 0: the cached pair is the plain one.
    fn stage_cache_len(&self) -> usize {
        0
    }

    /// [`Component::dynamics_bound`], also storing into `cache` (length
    /// [`Component::stage_cache_len`]) the values its stage kernel needs at this point.
    #[allow(clippy::too_many_arguments)]
    fn dynamics_bound_caching(
        &self,
        b: &Binding,
        t: f64,
        x: &[f64],
        w: &[f64],
        params: &[f64],
        dx: &mut [f64],
        cache: &mut [f64],
    ) -> bool {
        let _ = cache;
        self.dynamics_bound(b, t, x, w, params, dx)
    }

    /// [`Component::stage_bound`] reading the values [`Component::dynamics_bound_caching`]
    /// stored into `cache`. Only valid at the `(t, x, u, params)` of that call: the caller
    /// guarantees it ([`crate::Ocp::stage_cached`]).
    fn stage_bound_cached(&self, b: &Binding, a: &mut StageArgs<'_>, cache: &[f64]) -> bool {
        let _ = cache;
        self.stage_bound(b, a)
    }

    /// `dV/dx` at binding `b` added into the global `lambda`.
    fn final_gradient_bound(
        &self,
        b: &Binding,
        t: f64,
        x: &[f64],
        params: &[f64],
        lambda: &mut [f64],
    ) -> bool {
        let _ = (b, t, x, params, lambda);
        false
    }
}
