//! Local problems of distributed DENMPC: one agent's part of a multi-agent OCP, with its
//! neighbours read from their predictions.
//!
//! In the central problem every agent is a decision variable. In agent `i`'s **local problem**
//! `i` is the only one: its agent component, its constraints, and every coupling that involves
//! `i`, where the other agent `j` is *data*: its predicted states and controls over the
//! horizon (a [`Prediction`]), re-sampled at the absolute time of each stage. Because the
//! agents' dynamics are uncoupled and the couplings enter in full, the local optimality
//! conditions are exactly the central rows of `i`'s variables evaluated at the neighbours'
//! predictions, so a fixed point of the exchange of predictions is the central solution.
//!
//! **How.** A [`LocalProblem`] holds an ordinary [`Composition`] in which each neighbour is a
//! *placeholder agent*: a component with the neighbour type's state and control names but no
//! dynamics, costs or constraints ([`placeholder`]). Couplings bind to it by name exactly as to
//! a real agent, so the generated components run unchanged. The composition's vectors are
//! `x = [x_i, x_neighbours]` and `w = [u_i, u_neighbours, mu.., aux..]`; the local problem
//! implements [`Ocp`] on `i`'s entries only, and on every call at stage time `t` it
//! 1. copies `i`'s entries into the composition's vectors,
//! 2. writes every neighbour's states and controls at `t` into the placeholder's entries
//!    (linear between the sender's nodes, piecewise-constant controls, held beyond its
//!    horizon: [`Prediction::sample_states`]),
//! 3. writes the multipliers of the coupling rows the neighbour owns into those rows'
//!    entries, piecewise constant,
//! 4. calls the composition and returns `i`'s rows; the neighbours' rows (their gradients,
//!    the rows they own) are discarded.
//!
//! The composition is *focused* on `i`'s entries ([`Ocp::set_focus`]): it calls only the
//! components that write them (the own agent, its constraints, its couplings), never the
//! placeholders, whose zero dynamics and empty stages nobody reads. The neighbours on one
//! grid (predictions made at the same instant with the same interval, as in a synchronous
//! swarm) share one located position per sampled time.
//!
//! The solver and its condensing see an ordinary [`Ocp`] of `i`'s size.
//!
//! **Parked neighbours.** A neighbour no coupling binds (beyond every coupling radius) adds
//! nothing to `i`'s rows but would still be sampled and called at every stage;
//! [`LocalProblem::park_neighbour`] takes its placeholder out of the composition and keeps
//! its prediction (still written by the exchange, in the same join order), and adding a
//! coupling with it puts the placeholder back, so the per-stage work follows the couplings,
//! not the swarm.
//!
//! **Multipliers of coupling rows** (equality rows, inequality rows by auxiliary variables) have
//! one owner, side `i` of the coupling as written: the owner has the rows and their
//! multipliers and slacks among its unknowns and publishes them
//! ([`LocalProblem::write_prediction`]); the other side reads them from the owner's
//! prediction, so that its kernel adds `(dc/d(x_j, u_j))^T mu_owner` as a known term, and does
//! not solve the rows. (Two free multipliers for one row would admit non-central fixed points.)
//! **Couplings acting on side `i` only** contribute nothing to side `j`'s gradients (the
//! generated kernel drops them), so including one in `j`'s problem changes no row of `j`;
//! [`CouplingOptions::acting_on_i_only`] leaves it out of `j`'s problem altogether, as it
//! costs evaluations for nothing.
//!
//! Nothing here allocates after set-up or an event: every buffer is sized by
//! [`LocalProblem`]'s structural methods; the [`Ocp`] methods copy and call.

mod prediction;
mod sample_cache;

use prediction::{GridKey, GridPosition};
pub use prediction::{Prediction, PredictionError, Relaxation, Section};
use sample_cache::SampleCache;

use std::cell::RefCell;
use std::collections::HashMap;
use std::fmt;
use std::ops::Range;
use std::sync::{Mutex, OnceLock};

use crate::component::{
    Binding, Component, ComponentInfo, Gradient, Kind, Multipliers, Point, StageArgs,
};
use crate::compose::{AddOptions, ComposeError, Composition, Handle, LayoutMap, LayoutSnapshot};
use crate::ocp::{Focus, Ocp, OcpDims};

/// Why a structural operation of a [`LocalProblem`] was refused. The problem is unchanged.
#[derive(Clone, Debug, PartialEq)]
pub enum LocalError {
    /// The composition refused it.
    Compose(ComposeError),
    /// No neighbour (or own agent) of this name.
    UnknownAgent(String),
    /// A neighbour of this name exists already (or it is the own agent's name).
    DuplicateAgent(String),
    /// A neighbour still bound by a coupling cannot be parked.
    Coupled(String),
    /// A coupling must involve the own agent and one neighbour.
    NotLocal {
        /// Side `i` as given.
        i: String,
        /// Side `j` as given.
        j: String,
    },
    /// The initial (stationary) prediction of a neighbour was refused.
    Prediction(PredictionError),
    /// A component of the wrong kind.
    WrongKind {
        /// What was expected.
        expected: Kind,
        /// What was given.
        found: Kind,
    },
}

impl fmt::Display for LocalError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Compose(e) => write!(f, "{e}"),
            Self::UnknownAgent(n) => write!(f, "no agent `{n}` in the local problem"),
            Self::DuplicateAgent(n) => write!(f, "agent `{n}` is already in the local problem"),
            Self::Coupled(n) => write!(f, "neighbour `{n}` is still coupled: not parked"),
            Self::NotLocal { i, j } => write!(
                f,
                "coupling ({i}, {j}) must join the own agent and one neighbour"
            ),
            Self::Prediction(e) => write!(f, "initial prediction: {e}"),
            Self::WrongKind { expected, found } => {
                write!(f, "expected a {expected:?} component, found a {found:?}")
            }
        }
    }
}

impl std::error::Error for LocalError {}

impl From<ComposeError> for LocalError {
    fn from(e: ComposeError) -> Self {
        Self::Compose(e)
    }
}

/// Options of [`LocalProblem::add_coupling`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CouplingOptions {
    /// The coupling's key, the same in both agents' problems and in the central one (default
    /// `"<Type>/<i>/<j>"`): multipliers travel under it.
    pub key: Option<String>,
    /// The whole parameter vector instead of the component's defaults.
    pub params: Option<Vec<f64>>,
    /// Every term acts on side `i` only (`#[acts_on(i)]` on the whole coupling): side `j`'s
    /// problem does not include it (the call returns `Ok(None)` there).
    pub acting_on_i_only: bool,
}

/// The default key of a coupling of type `component` over `(i, j)`.
pub fn coupling_key(component: &str, i: &str, j: &str) -> String {
    format!("{component}/{i}/{j}")
}

/// Whether `key` is [`coupling_key`]`(component, i, j)`, without building it (no allocation:
/// for checks that run every control interval).
pub fn is_coupling_key(key: &str, component: &str, i: &str, j: &str) -> bool {
    key.strip_prefix(component)
        .and_then(|r| r.strip_prefix('/'))
        .and_then(|r| r.strip_prefix(i))
        .and_then(|r| r.strip_prefix('/'))
        == Some(j)
}

/// The default key of a constraint of type `component` on `agent`.
pub fn constraint_key(component: &str, agent: &str) -> String {
    format!("{component}/{agent}")
}

struct Neighbour {
    name: String,
    info: &'static ComponentInfo,
    /// The placeholder in the composition; `None` while parked
    /// ([`LocalProblem::park_neighbour`]): no coupling with it, nothing sampled or called.
    handle: Option<Handle>,
    prediction: Prediction,
    /// The placeholder's states in the composition's `x` and controls in its `w`.
    x: Range<usize>,
    u: Range<usize>,
}

struct LocalCoupling {
    key: String,
    handle: Handle,
    neighbour: String,
    /// The own agent is side `i`: it owns the rows.
    owned: bool,
    /// Equality multipliers and aux variables in the composition's `w`.
    eq: Range<usize>,
    aux: Range<usize>,
}

/// A row-multiplier copy from a neighbour's prediction: columns `column..` of neighbour
/// `neighbour`'s multipliers into the composition's `w[eq]` then `w[aux]`.
#[derive(Clone, Debug)]
struct ForeignRows {
    neighbour: usize,
    column: usize,
    eq: Range<usize>,
    aux: Range<usize>,
}

/// Scratch vectors of the composition's size.
#[derive(Default)]
struct Full {
    x: Vec<f64>,
    w: Vec<f64>,
    lambda: Vec<f64>,
    dx: Vec<f64>,
    dhdx: Vec<f64>,
    residual: Vec<f64>,
    /// Aux targets in the composition's layout: the own rows' from the solver, NaN (evaluate,
    /// the values are the neighbour's) on the rows neighbours own.
    aux_target: Vec<f64>,
}

/// One agent's local problem (see the [module documentation](self)); implements [`Ocp`].
pub struct LocalProblem {
    inner: Composition,
    name: String,
    own: Handle,
    nx: usize,
    nu: usize,
    neighbours: Vec<Neighbour>,
    couplings: Vec<LocalCoupling>,
    /// Local stage vector entry `k` is entry `w_map[k]` of the composition's `w`.
    w_map: Vec<usize>,
    foreign: Vec<ForeignRows>,
    /// Per owned coupling with rows: its key and the local `w` entries of its multipliers
    /// (equality then aux), the section it publishes.
    published: Vec<(String, Vec<usize>)>,
    dims: OcpDims,
    full: Full,
    /// The neighbours' states at recent evaluation times ([`sample_cache`]).
    states_cache: SampleCache,
    /// The neighbours' controls and the multipliers of the rows they own, likewise.
    stage_cache: SampleCache,
    /// For the `&self` methods of [`Ocp`] (`project`, `initial_guess`).
    w_scratch: RefCell<Vec<f64>>,
}

/// Slots of the sample caches: the distinct evaluation times of one update are the horizon's
/// nodes and the same shifted by the forward-difference step, `2 (N + 1)`; 64 covers
/// `N <= 31`. With longer horizons the caches miss and every evaluation samples (as without
/// them).
const SAMPLE_SLOTS: usize = 64;

impl fmt::Debug for LocalProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("LocalProblem")
            .field("agent", &self.name)
            .field("dims", &self.dims)
            .field(
                "neighbours",
                &self.neighbours.iter().map(|n| &n.name).collect::<Vec<_>>(),
            )
            .field(
                "couplings",
                &self.couplings.iter().map(|c| &c.key).collect::<Vec<_>>(),
            )
            .finish()
    }
}

/// The layout of a [`LocalProblem`] at one moment, for [`LocalSnapshot::map_to`].
#[derive(Clone, Debug)]
pub struct LocalSnapshot {
    inner: LayoutSnapshot,
    w_map: Vec<usize>,
    dims: OcpDims,
}

impl LocalSnapshot {
    /// The map of the local stage vectors from this layout to `new` (what
    /// [`crate::Solver::adopt_layout`] takes): staying entries by component, new ones `None`.
    pub fn map_to(&self, new: &LocalSnapshot) -> LayoutMap {
        let inner = LayoutMap::between(&self.inner, &new.inner);
        let mut old_local = vec![None; self.inner.dims().nw()];
        for (k, &i) in self.w_map.iter().enumerate() {
            old_local[i] = Some(k);
        }
        let w = new
            .w_map
            .iter()
            .map(|&i| inner.w[i].and_then(|o| old_local.get(o).copied()).flatten())
            .collect();
        LayoutMap {
            old: self.dims,
            new: new.dims,
            // The own agent's states are the first entries and never move.
            x: (0..new.dims.nx).map(|k| inner.x[k]).collect(),
            w,
        }
    }

    /// Dimensions of the local problem at the snapshot.
    pub fn dims(&self) -> OcpDims {
        self.dims
    }
}

impl LocalProblem {
    /// The local problem of agent `name` of type `agent` (parameter vector `params`, or the
    /// type's defaults), without neighbours yet.
    pub fn new(
        agent: Box<dyn Component>,
        name: &str,
        params: Option<Vec<f64>>,
    ) -> Result<Self, LocalError> {
        let kind = agent.info().kind;
        if kind != Kind::Agent {
            return Err(LocalError::WrongKind {
                expected: Kind::Agent,
                found: kind,
            });
        }
        let mut inner = Composition::new();
        let options = AddOptions {
            name: Some(name.to_owned()),
            params,
        };
        let own = inner.add_agent(agent, options)?;
        let mut p = Self {
            inner,
            name: name.to_owned(),
            own,
            nx: 0,
            nu: 0,
            neighbours: Vec::new(),
            couplings: Vec::new(),
            w_map: Vec::new(),
            foreign: Vec::new(),
            published: Vec::new(),
            dims: OcpDims::default(),
            full: Full::default(),
            states_cache: SampleCache::default(),
            stage_cache: SampleCache::default(),
            w_scratch: RefCell::new(Vec::new()),
        };
        p.replan();
        Ok(p)
    }

    /// The own agent's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The composition inside (own agent, placeholders, constraints, couplings), read-only:
    /// component names, layouts and parameters for reports. Its [`Ocp`] vectors are the
    /// composition's, not the local ones.
    pub fn composition(&self) -> &Composition {
        &self.inner
    }

    /// Handle of the own agent in [`LocalProblem::composition`].
    pub fn own(&self) -> Handle {
        self.own
    }

    /// Names of the neighbours, in the order they joined (parked ones included: the
    /// exchange writes their predictions by this order).
    pub fn neighbours(&self) -> impl Iterator<Item = &str> {
        self.neighbours.iter().map(|n| n.name.as_str())
    }

    /// Keys of the couplings in this problem.
    pub fn couplings(&self) -> impl Iterator<Item = &str> {
        self.couplings.iter().map(|c| c.key.as_str())
    }

    /// Whether `name` is a neighbour.
    pub fn has_neighbour(&self, name: &str) -> bool {
        self.neighbour_index(name).is_some()
    }

    fn neighbour_index(&self, name: &str) -> Option<usize> {
        self.neighbours.iter().position(|n| n.name == name)
    }

    /// The prediction held for neighbour `name`.
    pub fn prediction(&self, name: &str) -> Option<&Prediction> {
        self.neighbour_index(name)
            .map(|k| &self.neighbours[k].prediction)
    }

    /// The prediction held for neighbour `name`, to be written by the exchange (or by
    /// [`Prediction::receive`]). Does not allocate.
    pub fn prediction_mut(&mut self, name: &str) -> Option<&mut Prediction> {
        let k = self.neighbour_index(name)?;
        self.forget_samples();
        Some(&mut self.neighbours[k].prediction)
    }

    /// The prediction of neighbour number `k` (join order), for loops without name lookups.
    pub fn prediction_at_mut(&mut self, k: usize) -> Option<&mut Prediction> {
        self.forget_samples();
        self.neighbours.get_mut(k).map(|n| &mut n.prediction)
    }

    /// Empties the sample caches: a prediction may change.
    fn forget_samples(&mut self) {
        self.states_cache.clear();
        self.stage_cache.clear();
    }

    /// Neighbour number `k`'s name.
    pub fn neighbour_name(&self, k: usize) -> Option<&str> {
        self.neighbours.get(k).map(|n| n.name.as_str())
    }

    /// Adds a constraint on the own agent; its key (component name) is `key` or
    /// `"<Type>/<agent>"`.
    pub fn add_constraint(
        &mut self,
        component: Box<dyn Component>,
        key: Option<String>,
        params: Option<Vec<f64>>,
    ) -> Result<Handle, LocalError> {
        let key = key.unwrap_or_else(|| constraint_key(component.info().name, &self.name));
        let h = self.inner.add_constraint(
            component,
            self.own,
            AddOptions {
                name: Some(key),
                params,
            },
        )?;
        self.replan();
        Ok(h)
    }

    /// Adds neighbour `name` of agent type `agent` (its [`ComponentInfo`], e.g. `Rhmy.info()`),
    /// whose predictions have `stages` stages. It starts stationary at the states `x` and
    /// controls `u` (e.g. its last known measurement and zero) until its first prediction.
    pub fn add_neighbour(
        &mut self,
        name: &str,
        agent: &'static ComponentInfo,
        stages: usize,
        x: &[f64],
        u: &[f64],
    ) -> Result<(), LocalError> {
        if agent.kind != Kind::Agent {
            return Err(LocalError::WrongKind {
                expected: Kind::Agent,
                found: agent.kind,
            });
        }
        if name == self.name || self.has_neighbour(name) {
            return Err(LocalError::DuplicateAgent(name.to_owned()));
        }
        let side = agent.sides.first().ok_or(LocalError::WrongKind {
            expected: Kind::Agent,
            found: agent.kind,
        })?;
        let mut prediction =
            Prediction::new(side.states.len(), side.controls.len(), stages, vec![]);
        prediction
            .stationary(0.0, x, u)
            .map_err(LocalError::Prediction)?;
        let handle = self
            .inner
            .add_agent(Box::new(placeholder(agent)), AddOptions::named(name))?;
        self.neighbours.push(Neighbour {
            name: name.to_owned(),
            info: agent,
            handle: Some(handle),
            prediction,
            x: 0..0,
            u: 0..0,
        });
        self.replan();
        Ok(())
    }

    /// The agent type of neighbour `name`.
    pub fn neighbour_type(&self, name: &str) -> Option<&'static ComponentInfo> {
        self.neighbour_index(name).map(|k| self.neighbours[k].info)
    }

    /// Removes neighbour `name` and every coupling with it.
    pub fn remove_neighbour(&mut self, name: &str) -> Result<(), LocalError> {
        let k = self
            .neighbour_index(name)
            .ok_or_else(|| LocalError::UnknownAgent(name.to_owned()))?;
        if let Some(h) = self.neighbours[k].handle {
            self.inner.remove(h)?;
        }
        self.neighbours.remove(k);
        self.couplings.retain(|c| c.neighbour != name);
        self.replan();
        Ok(())
    }

    /// Takes neighbour `name`'s placeholder out of the composition while no coupling binds
    /// it (a neighbour beyond every coupling radius): its prediction is kept and still
    /// written by the exchange ([`LocalProblem::prediction_at_mut`], join order unchanged),
    /// but no longer sampled nor called at any stage. [`LocalProblem::add_coupling`] puts
    /// the placeholder back. Allocates (an event); parking a parked neighbour is a no-op.
    pub fn park_neighbour(&mut self, name: &str) -> Result<(), LocalError> {
        let k = self
            .neighbour_index(name)
            .ok_or_else(|| LocalError::UnknownAgent(name.to_owned()))?;
        let Some(h) = self.neighbours[k].handle else {
            return Ok(());
        };
        if self.couplings.iter().any(|c| c.neighbour == name) {
            return Err(LocalError::Coupled(name.to_owned()));
        }
        self.inner.remove(h)?;
        self.neighbours[k].handle = None;
        self.replan();
        Ok(())
    }

    /// Whether neighbour `name` is parked ([`LocalProblem::park_neighbour`]).
    pub fn is_parked(&self, name: &str) -> bool {
        self.neighbour_index(name)
            .is_some_and(|k| self.neighbours[k].handle.is_none())
    }

    /// How many neighbours have a placeholder in the composition (are not parked).
    pub fn placed_neighbours(&self) -> usize {
        self.neighbours
            .iter()
            .filter(|n| n.handle.is_some())
            .count()
    }

    /// Whether a coupling with neighbour `name` is in the problem (no allocation).
    pub fn is_coupled_with(&self, name: &str) -> bool {
        self.couplings.iter().any(|c| c.neighbour == name)
    }

    /// Puts parked neighbour `k`'s placeholder back into the composition (the caller
    /// replans).
    fn place(&mut self, k: usize) -> Result<Handle, LocalError> {
        let n = &self.neighbours[k];
        let h = self
            .inner
            .add_agent(Box::new(placeholder(n.info)), AddOptions::named(&n.name))?;
        self.neighbours[k].handle = Some(h);
        Ok(h)
    }

    /// Adds a coupling over the ordered pair `(i, j)` as the central problem has it: one of
    /// them is the own agent, the other a neighbour. Returns its handle in the composition, or
    /// `None` if it is left out ([`CouplingOptions::acting_on_i_only`] and the own agent is
    /// `j`).
    pub fn add_coupling(
        &mut self,
        component: Box<dyn Component>,
        i: &str,
        j: &str,
        options: CouplingOptions,
    ) -> Result<Option<Handle>, LocalError> {
        let info = component.info();
        if info.kind != Kind::Coupling {
            return Err(LocalError::WrongKind {
                expected: Kind::Coupling,
                found: info.kind,
            });
        }
        let (owned, other) = if i == self.name && j != self.name {
            (true, j)
        } else if j == self.name && i != self.name {
            (false, i)
        } else {
            return Err(LocalError::NotLocal {
                i: i.to_owned(),
                j: j.to_owned(),
            });
        };
        let k = self
            .neighbour_index(other)
            .ok_or_else(|| LocalError::UnknownAgent(other.to_owned()))?;
        if !owned && options.acting_on_i_only {
            return Ok(None);
        }
        let key = options.key.unwrap_or_else(|| coupling_key(info.name, i, j));
        let nb = match self.neighbours[k].handle {
            Some(h) => h,
            None => self.place(k)?,
        };
        let (hi, hj) = if owned {
            (self.own, nb)
        } else {
            (nb, self.own)
        };
        let add = AddOptions {
            name: Some(key.clone()),
            params: options.params,
        };
        let handle = self.inner.add_coupling(component, hi, hj, add)?;
        self.couplings.push(LocalCoupling {
            key,
            handle,
            neighbour: other.to_owned(),
            owned,
            eq: 0..0,
            aux: 0..0,
        });
        self.replan();
        Ok(Some(handle))
    }

    /// Removes the coupling of key `key`.
    pub fn remove_coupling(&mut self, key: &str) -> Result<(), LocalError> {
        let k = self
            .couplings
            .iter()
            .position(|c| c.key == key)
            .ok_or_else(|| {
                LocalError::Compose(ComposeError::UnknownName {
                    name: key.to_owned(),
                    suggestion: None,
                })
            })?;
        self.inner.remove(self.couplings[k].handle)?;
        self.couplings.remove(k);
        self.replan();
        Ok(())
    }

    /// Removes a constraint of the own agent by key.
    pub fn remove_constraint(&mut self, key: &str) -> Result<(), LocalError> {
        let h = self.inner.handle(key)?;
        if self.inner.kind(h)? != Kind::Constraint {
            return Err(LocalError::WrongKind {
                expected: Kind::Constraint,
                found: self.inner.kind(h)?,
            });
        }
        self.inner.remove(h)?;
        self.replan();
        Ok(())
    }

    /// Sets a parameter of a component of the problem by its name (own agent, constraint key,
    /// coupling key), as [`Composition::set_param`].
    pub fn set_param(&mut self, component: &str, param: &str, v: &[f64]) -> Result<(), LocalError> {
        let h = self.inner.handle(component)?;
        if self.neighbours.iter().any(|n| n.handle == Some(h)) {
            return Err(LocalError::UnknownAgent(component.to_owned()));
        }
        self.inner.set_param(h, param, v)?;
        Ok(())
    }

    /// The current layout, for [`LocalSnapshot::map_to`] after structural changes.
    pub fn snapshot(&self) -> LocalSnapshot {
        LocalSnapshot {
            inner: self.inner.snapshot(),
            w_map: self.w_map.clone(),
            dims: self.dims,
        }
    }

    /// Entry of the composition's `w` for local stage-vector entry `k`.
    pub fn composition_index(&self, k: usize) -> Option<usize> {
        self.w_map.get(k).copied()
    }

    /// A prediction buffer for this agent's own publication: its states and controls and one
    /// [`Section`] per owned coupling with rows, for `stages` stages. Re-create it after
    /// structural changes ([`LocalProblem::publication_fits`]).
    pub fn new_publication(&self, stages: usize) -> Prediction {
        let mut offset = 0;
        let sections = self
            .published
            .iter()
            .map(|(key, idx)| {
                let s = Section {
                    key: key.clone(),
                    offset,
                    width: idx.len(),
                };
                offset += idx.len();
                s
            })
            .collect();
        Prediction::new(self.nx, self.nu, stages, sections)
    }

    /// Whether `p` has the shape [`LocalProblem::new_publication`] would give now.
    pub fn publication_fits(&self, p: &Prediction) -> bool {
        p.nx() == self.nx
            && p.nu() == self.nu
            && p.sections().len() == self.published.len()
            && p.sections()
                .iter()
                .zip(&self.published)
                .all(|(s, (k, idx))| s.key == *k && s.width == idx.len())
    }

    /// Writes this agent's prediction into `out` (from [`LocalProblem::new_publication`]):
    /// stamp `stamp` of node 0, interval `dtau`, states `x0` then `states` (`x_1 .. x_N`,
    /// `N nx`), controls and owned multipliers from the stage vectors `stage_vectors`
    /// (`N nw` in this problem's layout). Returns false (and leaves `out` alone) if a length
    /// does not fit. Does not allocate.
    pub fn write_prediction(
        &self,
        stamp: f64,
        dtau: f64,
        x0: &[f64],
        states: &[f64],
        stage_vectors: &[f64],
        out: &mut Prediction,
    ) -> bool {
        let (nx, nw, n) = (self.nx, self.dims.nw(), out.stages());
        if !self.publication_fits(out)
            || x0.len() != nx
            || states.len() != n * nx
            || stage_vectors.len() != n * nw
        {
            return false;
        }
        let nm = out.nm();
        let nu = self.nu;
        let (px, pu, pm) = out.buffers_mut();
        px[..nx].copy_from_slice(x0);
        px[nx..].copy_from_slice(states);
        for (l, w) in stage_vectors.chunks_exact(nw.max(1)).enumerate().take(n) {
            pu[l * nu..(l + 1) * nu].copy_from_slice(&w[..nu]);
            let mut c = 0;
            for (_, idx) in &self.published {
                for &k in idx {
                    pm[l * nm + c] = w[k];
                    c += 1;
                }
            }
        }
        out.commit(stamp, dtau);
        true
    }

    /// Recomputes the local layout and every copy plan after a structural change, and resizes
    /// the buffers (allocates; events may).
    fn replan(&mut self) {
        let c = &self.inner;
        let own = c.layout(self.own).unwrap_or_default();
        self.nx = own.x.len();
        self.nu = own.u.len();
        for n in &mut self.neighbours {
            let l = n.handle.and_then(|h| c.layout(h).ok()).unwrap_or_default();
            n.x = l.x;
            n.u = l.u;
        }
        let owned_handle = |h: Handle| -> bool {
            h == self.own
                || c.kind(h) == Ok(Kind::Constraint)
                || self.couplings.iter().any(|k| k.handle == h && k.owned)
        };
        let mut w_map: Vec<usize> = own.u.clone().collect();
        let (mut neq, mut naux) = (0, 0);
        for &h in c.handles() {
            if owned_handle(h) {
                let l = c.layout(h).unwrap_or_default();
                neq += l.eq.len();
                w_map.extend(l.eq);
            }
        }
        for &h in c.handles() {
            if owned_handle(h) {
                let l = c.layout(h).unwrap_or_default();
                naux += l.aux.len();
                w_map.extend(l.aux);
            }
        }
        for k in &mut self.couplings {
            let l = c.layout(k.handle).unwrap_or_default();
            k.eq = l.eq;
            k.aux = l.aux;
        }
        let mut inverse = HashMap::new();
        for (k, &i) in w_map.iter().enumerate() {
            inverse.insert(i, k);
        }
        self.published = self
            .couplings
            .iter()
            .filter(|k| k.owned && (!k.eq.is_empty() || !k.aux.is_empty()))
            .map(|k| {
                let idx = k.eq.clone().chain(k.aux.clone());
                (
                    k.key.clone(),
                    idx.filter_map(|i| inverse.get(&i).copied()).collect(),
                )
            })
            .collect();
        // The rows each neighbour owns, as sections of the prediction held for it.
        self.foreign.clear();
        for (n, nb) in self.neighbours.iter_mut().enumerate() {
            let mut sections = Vec::new();
            let mut column = 0;
            for k in self
                .couplings
                .iter()
                .filter(|k| !k.owned && k.neighbour == nb.name)
            {
                let width = k.eq.len() + k.aux.len();
                if width == 0 {
                    continue;
                }
                self.foreign.push(ForeignRows {
                    neighbour: n,
                    column,
                    eq: k.eq.clone(),
                    aux: k.aux.clone(),
                });
                sections.push(Section {
                    key: k.key.clone(),
                    offset: column,
                    width,
                });
                column += width;
            }
            if nb.prediction.sections() != sections.as_slice() {
                // Keep the states and controls received so far; multipliers start at zero.
                let old = &nb.prediction;
                let mut p = Prediction::new(old.nx(), old.nu(), old.stages(), sections);
                let (x, u, _) = p.buffers_mut();
                x.copy_from_slice(old.states());
                u.copy_from_slice(old.controls());
                p.commit(old.stamp(), old.dtau());
                nb.prediction = p;
            }
        }
        self.w_map = w_map;
        self.dims = OcpDims {
            nx: self.nx,
            nu: self.nu,
            neq,
            naux,
        };
        let d = c.dims();
        let f = &mut self.full;
        for (buf, n) in [
            (&mut f.x, d.nx),
            (&mut f.lambda, d.nx),
            (&mut f.dx, d.nx),
            (&mut f.dhdx, d.nx),
            (&mut f.w, d.nw()),
            (&mut f.residual, d.nw()),
        ] {
            buf.clear();
            buf.resize(n, 0.0);
        }
        f.aux_target.clear();
        f.aux_target.resize(d.nw(), f64::NAN);
        self.states_cache
            .reset(SAMPLE_SLOTS, neighbour_states(&self.neighbours));
        self.stage_cache.reset(
            SAMPLE_SLOTS,
            neighbour_stage(&self.neighbours, &self.foreign),
        );
        let mut s = self.w_scratch.borrow_mut();
        s.clear();
        s.resize(d.nw(), 0.0);
        drop(s);
        // Only the own entries are read back: the inner composition evaluates only the
        // components that write them (not the placeholders' zero dynamics and empty stages).
        let own_states: Vec<usize> = (0..self.nx).collect();
        self.inner.set_focus(Some(Focus {
            w: &self.w_map,
            x: &own_states,
        }));
    }

    /// Whether the local vectors have the announced lengths.
    fn fits(&self, x: &[f64], w: Option<&[f64]>) -> bool {
        x.len() == self.nx && w.is_none_or(|w| w.len() == self.dims.nw())
    }

    /// Own states into the composition's `x`, the neighbours' states at `t` into their
    /// placeholders' entries.
    fn fill_states(&mut self, t: f64, x: &[f64]) {
        let f = &mut self.full;
        f.x[..self.nx].copy_from_slice(x);
        if self.states_cache.load(t, &mut f.x) {
            return;
        }
        let mut grid = SharedGrid::default();
        for n in placed(&self.neighbours) {
            let at = grid.locate(&n.prediction, t);
            n.prediction.sample_states_at(at, &mut f.x[n.x.clone()]);
        }
        self.states_cache.store(t, &f.x);
    }

    /// Local `w` into the composition's `w`; the neighbours' controls and the multipliers of
    /// the rows they own at `t`.
    fn fill_stage(&mut self, t: f64, w: &[f64]) {
        let f = &mut self.full;
        for (&i, &v) in self.w_map.iter().zip(w) {
            f.w[i] = v;
        }
        if self.stage_cache.load(t, &mut f.w) {
            return;
        }
        let mut grid = SharedGrid::default();
        for n in placed(&self.neighbours) {
            let at = grid.locate(&n.prediction, t);
            n.prediction.sample_controls_at(at, &mut f.w[n.u.clone()]);
        }
        for r in &self.foreign {
            let p = &self.neighbours[r.neighbour].prediction;
            let at = grid.locate(p, t);
            p.sample_multipliers_at(at, r.column, &mut f.w[r.eq.clone()]);
            p.sample_multipliers_at(at, r.column + r.eq.len(), &mut f.w[r.aux.clone()]);
        }
        self.stage_cache.store(t, &f.w);
    }
}

/// The last grid a time was located on: the neighbours' predictions are usually made at the
/// same instant with the same interval, so one position serves them all (bit for bit the one
/// each would compute).
#[derive(Default)]
struct SharedGrid {
    last: Option<(GridKey, GridPosition)>,
}

impl SharedGrid {
    fn locate(&mut self, p: &Prediction, t: f64) -> GridPosition {
        let key = p.grid_key();
        match self.last {
            Some((k, at)) if k == key => at,
            _ => {
                let at = p.locate(t);
                self.last = Some((key, at));
                at
            }
        }
    }
}

/// Where the neighbours' states lie in the composition's `x`, in the order the states cache
/// keeps them.
fn neighbour_states(neighbours: &[Neighbour]) -> impl Iterator<Item = Range<usize>> + '_ {
    placed(neighbours).map(|n| n.x.clone())
}

/// The neighbours with a placeholder (not parked): the only ones sampled.
fn placed(neighbours: &[Neighbour]) -> impl Iterator<Item = &Neighbour> {
    neighbours.iter().filter(|n| n.handle.is_some())
}

/// Where the neighbours' controls and the multipliers of the rows they own lie in the
/// composition's `w`, in the order the stage cache keeps them.
fn neighbour_stage<'a>(
    neighbours: &'a [Neighbour],
    foreign: &'a [ForeignRows],
) -> impl Iterator<Item = Range<usize>> + 'a {
    let rows = foreign.iter().flat_map(|r| [r.eq.clone(), r.aux.clone()]);
    placed(neighbours).map(|n| n.u.clone()).chain(rows)
}

impl Ocp for LocalProblem {
    fn dims(&self) -> OcpDims {
        self.dims
    }

    /// The own agent's dynamics (the placeholders' are zero and not read).
    fn dynamics(&mut self, t: f64, x: &[f64], w: &[f64], dx: &mut [f64]) {
        if !self.fits(x, Some(w)) || dx.len() != self.nx {
            dx.fill(f64::NAN);
            return;
        }
        let f = &mut self.full;
        f.x[..self.nx].copy_from_slice(x);
        f.w[..self.nu].copy_from_slice(&w[..self.nu]);
        self.inner.dynamics(t, &f.x, &f.w, &mut f.dx);
        dx.copy_from_slice(&f.dx[..self.nx]);
    }

    fn final_costate(&mut self, t: f64, x: &[f64], lambda: &mut [f64]) {
        if !self.fits(x, None) || lambda.len() != self.nx {
            lambda.fill(f64::NAN);
            return;
        }
        self.fill_states(t, x);
        let f = &mut self.full;
        self.inner.final_costate(t, &f.x, &mut f.lambda);
        lambda.copy_from_slice(&f.lambda[..self.nx]);
    }

    fn stage(
        &mut self,
        t: f64,
        x: &[f64],
        w: &[f64],
        aux_target: Option<&[f64]>,
        lambda_next: &[f64],
        dhdx: &mut [f64],
        residual: &mut [f64],
    ) {
        if !self.fits(x, Some(w))
            || aux_target.is_some_and(|z| z.len() != self.dims.nw())
            || lambda_next.len() != self.nx
            || dhdx.len() != self.nx
            || residual.len() != self.dims.nw()
        {
            dhdx.fill(f64::NAN);
            residual.fill(f64::NAN);
            return;
        }
        self.fill_states(t, x);
        self.fill_stage(t, w);
        let f = &mut self.full;
        // The placeholders' costates stay zero: no component reads them.
        f.lambda[..self.nx].copy_from_slice(lambda_next);
        let target = match aux_target {
            Some(z) => {
                // Own entries only: the neighbours' rows keep their NaN (evaluated).
                for (&i, &v) in self.w_map.iter().zip(z) {
                    f.aux_target[i] = v;
                }
                Some(&f.aux_target[..])
            }
            None => None,
        };
        self.inner.stage(
            t,
            &f.x,
            &f.w,
            target,
            &f.lambda,
            &mut f.dhdx,
            &mut f.residual,
        );
        dhdx.copy_from_slice(&f.dhdx[..self.nx]);
        for (r, &i) in residual.iter_mut().zip(&self.w_map) {
            *r = f.residual[i];
        }
    }

    fn init_aux(&mut self, t: f64, x: &[f64], w: &mut [f64]) {
        if !self.fits(x, Some(w)) {
            w.fill(f64::NAN);
            return;
        }
        self.fill_states(t, x);
        self.fill_stage(t, w);
        let f = &mut self.full;
        self.inner.init_aux(t, &f.x, &mut f.w);
        let aux = self.nu + self.dims.neq;
        for (v, &i) in w.iter_mut().zip(&self.w_map).skip(aux) {
            *v = f.w[i];
        }
    }

    fn project(&self, w: &mut [f64]) {
        let Ok(mut full) = self.w_scratch.try_borrow_mut() else {
            w.fill(f64::NAN);
            return;
        };
        if w.len() != self.dims.nw() || full.len() != self.inner.dims().nw() {
            w.fill(f64::NAN);
            return;
        }
        for (&i, &v) in self.w_map.iter().zip(w.iter()) {
            full[i] = v;
        }
        self.inner.project(&mut full);
        for (v, &i) in w.iter_mut().zip(&self.w_map) {
            *v = full[i];
        }
    }

    fn initial_guess(&self, w: &mut [f64]) {
        let Ok(mut full) = self.w_scratch.try_borrow_mut() else {
            w.fill(f64::NAN);
            return;
        };
        if w.len() != self.dims.nw() || full.len() != self.inner.dims().nw() {
            w.fill(f64::NAN);
            return;
        }
        for (&i, &v) in self.w_map.iter().zip(w.iter()) {
            full[i] = v;
        }
        self.inner.initial_guess(&mut full);
        for (v, &i) in w.iter_mut().zip(&self.w_map) {
            *v = full[i];
        }
    }
}

// ---- placeholder agents --------------------------------------------------------------------

/// The component standing for a neighbour in a local problem: the agent type's state and
/// control names (so that couplings bind to it as to the agent), and nothing else: no
/// parameters, no constraints, zero dynamics, no cost. Its entries are overwritten with the
/// neighbour's prediction before every call; the local problem's focus leaves it uncalled.
pub fn placeholder(agent: &'static ComponentInfo) -> impl Component {
    Placeholder {
        info: placeholder_info(agent),
    }
}

struct Placeholder {
    info: &'static ComponentInfo,
}

/// One description per agent type, made once and kept for the process's life (the
/// composition takes `&'static` descriptions; a registry keeps a join-leave churn from
/// leaking one per join). Locks only while adding a neighbour, never in the control loop.
fn placeholder_info(agent: &'static ComponentInfo) -> &'static ComponentInfo {
    static INFOS: OnceLock<Mutex<Vec<(usize, &'static ComponentInfo)>>> = OnceLock::new();
    let key = agent as *const ComponentInfo as usize;
    let mut infos = INFOS
        .get_or_init(|| Mutex::new(Vec::new()))
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    if let Some(&(_, i)) = infos.iter().find(|(k, _)| *k == key) {
        return i;
    }
    let info: &'static ComponentInfo = Box::leak(Box::new(ComponentInfo {
        name: agent.name,
        doc: "placeholder of a neighbour in a local problem",
        kind: Kind::Agent,
        sides: &agent.sides[..agent.sides.len().min(1)],
        params: &[],
        default_params: &[],
        equalities: &[],
        n_eq: 0,
        inequalities: &[],
        n_in: 0,
    }));
    infos.push((key, info));
    info
}

impl Component for Placeholder {
    fn info(&self) -> &'static ComponentInfo {
        self.info
    }
    fn dynamics(&self, _: &Point<'_>, dx: &mut [f64]) {
        dx.fill(0.0);
    }
    fn residuals(&self, _: &Point<'_>, _: &mut [f64], _: &mut [f64]) {}
    fn stage_gradient(&self, _: &Point<'_>, _: &Multipliers<'_>, _: Gradient<'_>) {}
    fn final_gradient(&self, _: &Point<'_>, _: [&mut [f64]; 2]) {}
    fn stage_cost(&self, _: &Point<'_>) -> f64 {
        0.0
    }
    fn final_cost(&self, _: &Point<'_>) -> f64 {
        0.0
    }
    fn has_bound_kernels(&self) -> bool {
        true
    }
    fn has_final_gradient(&self) -> bool {
        false
    }
    fn stage_bound(&self, _: &Binding, _: &mut StageArgs<'_>) -> bool {
        true
    }
    fn dynamics_bound(
        &self,
        b: &Binding,
        _: f64,
        _: &[f64],
        _: &[f64],
        _: &[f64],
        dx: &mut [f64],
    ) -> bool {
        let n = self.info.sides.first().map_or(0, |s| s.states.len());
        match dx.get_mut(b.own_states()..b.own_states() + n) {
            Some(d) => {
                d.fill(0.0);
                true
            }
            None => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{Prediction, SharedGrid, coupling_key, is_coupling_key};

    #[test]
    fn coupling_keys_are_recognised_without_being_built() {
        let key = coupling_key("CollisionAvoidance", "uav1", "uav2");
        assert!(is_coupling_key(&key, "CollisionAvoidance", "uav1", "uav2"));
        for (c, i, j) in [
            ("CollisionAvoidance", "uav2", "uav1"),
            ("CollisionAvoidance", "uav1", "uav"),
            ("CollisionAvoidance", "uav", "1/uav2"),
            ("Collision", "Avoidance", "uav1/uav2"),
            ("FormationDistance", "uav1", "uav2"),
        ] {
            assert!(!is_coupling_key(&key, c, i, j), "{c} {i} {j}");
        }
    }

    fn line(stamp: f64, dtau: f64, slope: f64) -> Prediction {
        let mut p = Prediction::new(1, 1, 4, vec![]);
        let x: Vec<f64> = (0..5).map(|l| slope * l as f64).collect();
        p.set(stamp, dtau, &x, &[1.0, 2.0, 3.0, 4.0], &[]).unwrap();
        p
    }

    #[test]
    fn a_shared_grid_samples_as_each_prediction_alone() {
        // Two on one grid, one on another, then the first grid again.
        let ps = [
            line(1.0, 0.25, 1.0),
            line(1.0, 0.25, 2.0),
            line(1.1, 0.3, 3.0),
            line(1.0, 0.25, 4.0),
        ];
        for t in [0.5, 1.0, 1.3, 1.55, 1.75, 2.2, 9.0] {
            let mut grid = SharedGrid::default();
            for p in &ps {
                let at = grid.locate(p, t);
                let (mut shared, mut alone) = ([0.0], [0.0]);
                p.sample_states_at(at, &mut shared);
                p.sample_states(t, &mut alone);
                assert_eq!(shared[0].to_bits(), alone[0].to_bits(), "t {t}");
                p.sample_controls_at(at, &mut shared);
                p.sample_controls(t, &mut alone);
                assert_eq!(shared, alone, "t {t}");
            }
        }
    }
}
