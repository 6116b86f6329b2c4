//! Modular composition of a multi-agent OCP at run time (thesis §7.3-7.4, Listing 7.1;
//! algorithm.md §1, §5).
//!
//! A [`Composition`] is a registry of components — agents, constraints (attached to one agent)
//! and couplings (attached to an ordered pair of agents `(i, j)`) — addressed by stable
//! [`Handle`]s, and it implements [`crate::Ocp`] by summing the components' atomic functions:
//!
//! ```text
//! H(x, w, lambda) = sum_c [ L_c + lambda_c^T f_c + mu_c^T ceq_c + sum_k h_k(cin_c,k, aux_k) ]
//! F_l = dH/dw = [ dH/du ; ceq ; dH/d(aux) ],    dH/dx,    lambda_N = sum_c dV_c/dx
//! ```
//!
//! where `lambda_c^T f_c` exists for agents only and `h_k` is the Hamiltonian term of the
//! inequality method of row `k` ([`crate::inequality`]).
//!
//! **Global layout.** Components are kept in insertion order (removal keeps the relative order
//! of the others); every global vector is laid out in that order:
//! - `x` (and the costate `lambda`): the states of all agents, agent after agent;
//! - `w = [u, mu, aux]`: the controls of all agents, then the equality multipliers of every
//!   component that has equality rows, then the aux variables of every inequality block whose
//!   method has some ([`ComponentLayout`] gives each component's ranges);
//! - parameters: the parameter vectors of all components, in one block.
//!
//! **Binding.** When a constraint or coupling is added, each of its sides is bound to an agent
//! by name: every state and control name the side lists is looked up in the agent's own side,
//! giving a gather map from the component's side buffer to the agent's entries. At run time the
//! composition gathers `x` and `u` of each side into preallocated scratch, calls the component,
//! and scatter-adds its side gradients back. Agents read and write their own contiguous slices
//! directly.
//!
//! Architecture invariants: [`crate::Ocp`] methods neither allocate nor panic (scratch is sized
//! when the structure changes); every refused operation returns a [`ComposeError`] and leaves
//! the composition unchanged; a removed handle never names another component (generational
//! indices).

mod error;
mod layout;
mod stage;

pub use error::{ComposeError, Var};
pub use layout::{LayoutMap, LayoutSnapshot};
pub use stage::Violation;

use std::fmt;
use std::ops::Range;

use crate::component::{Binding, BlockPlan, Component, ComponentInfo, Kind};
use crate::inequality::{self, Handler};
use crate::ocp::OcpDims;

/// Stable address of a component in a [`Composition`]: a slot index and the slot's generation,
/// so that a handle of a removed component never aliases a component added later.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Handle {
    index: u32,
    generation: u32,
}

impl fmt::Display for Handle {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "#{}.{}", self.index, self.generation)
    }
}

/// A named parameter of one component resolved to its place ([`Composition::param_index`]),
/// so that the control loop can change it without a name lookup or allocation
/// ([`Composition::set_param_at`]). Stays valid while the component lives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ParamIndex {
    handle: Handle,
    name: &'static str,
    offset: usize,
    len: usize,
}

impl ParamIndex {
    /// The component.
    pub fn handle(&self) -> Handle {
        self.handle
    }
    /// The parameter's name.
    pub fn name(&self) -> &'static str {
        self.name
    }
    /// Number of entries.
    pub fn len(&self) -> usize {
        self.len
    }
    /// Whether the parameter has no entries.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// Options when adding a component.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AddOptions {
    /// A user-chosen unique name (e.g. `"uav3"`), by which events can address the component.
    pub name: Option<String>,
    /// The whole parameter vector instead of the component's defaults.
    pub params: Option<Vec<f64>>,
}

impl AddOptions {
    /// Options with a name.
    pub fn named(name: impl Into<String>) -> Self {
        Self {
            name: Some(name.into()),
            params: None,
        }
    }

    /// These options with a parameter vector.
    pub fn with_params(mut self, params: Vec<f64>) -> Self {
        self.params = Some(params);
        self
    }
}

/// Where a component's entries sit in the global vectors. Ranges of components that have no
/// such entries are empty.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct ComponentLayout {
    /// States in the global `x` (agents only).
    pub x: Range<usize>,
    /// Controls in `w` (agents only).
    pub u: Range<usize>,
    /// Equality multipliers in `w` (and their rows `ceq` in `F_l`).
    pub eq: Range<usize>,
    /// Aux variables in `w` (and their rows in `F_l`).
    pub aux: Range<usize>,
    /// Parameters in the composition's parameter block.
    pub params: Range<usize>,
}

struct Entry {
    component: Box<dyn Component>,
    info: &'static ComponentInfo,
    name: Option<String>,
    /// Agents bound to the sides (`None` for an agent's own side and unused sides).
    agents: [Option<Handle>; 2],
    /// Side `s` entry `k` is entry `x_local[s][k]` of the bound agent's states.
    x_local: [Vec<usize>; 2],
    /// Side `s` entry `k` is entry `u_local[s][k]` of the bound agent's controls.
    u_local: [Vec<usize>; 2],
    layout: ComponentLayout,
    /// Global offsets of the bound agents' states (in `x`) and controls (in `w`).
    side_x: [usize; 2],
    side_u: [usize; 2],
    /// True if every side's names are consecutive entries of its agent (e.g. `x, y, z` of
    /// an agent whose first states are `x, y, z`): the component then reads and accumulates
    /// into the global slices directly instead of gathering and scattering.
    contiguous: bool,
    /// For contiguous components: the global ranges of each side's states (in `x`) and
    /// controls (in `w`), set by every relayout.
    direct: Option<Direct>,
    /// Global positions of the component's inputs and outputs and its resolved inequality
    /// blocks, refreshed after every relayout and parameter change.
    binding: Binding,
    /// The component has bound kernels ([`Component::has_bound_kernels`]).
    bound: bool,
    /// The component has a final-cost gradient ([`Component::has_final_gradient`]).
    has_final_gradient: bool,
}

impl Entry {
    /// Re-resolves the inequality methods' parameters from `params` (the whole block) and
    /// the aux ranges from the layout.
    fn refresh_blocks(&mut self, params: &[f64]) {
        let p = &params[self.layout.params.clone()];
        let blocks = &mut self.binding.blocks;
        blocks.clear();
        let mut a = self.layout.aux.start;
        for b in self.info.inequalities {
            let handler = Handler::resolve(&b.method, p);
            let n = handler.method().aux_per_row() * b.len;
            blocks.push(BlockPlan {
                name: b.name,
                rows: (b.offset, b.offset + b.len),
                aux: (a, a + n),
                handler,
            });
            a += n;
        }
    }
}

/// Global ranges of a contiguous component's sides.
#[derive(Clone, Debug, Default)]
pub(crate) struct Direct {
    pub(crate) x: [Range<usize>; 2],
    pub(crate) u: [Range<usize>; 2],
}

/// True if `local` is `k, k + 1, k + 2, ...`.
fn consecutive(local: &[usize]) -> bool {
    local.windows(2).all(|w| w[1] == w[0] + 1)
}

impl Entry {
    fn kind(&self) -> Kind {
        self.info.kind
    }

    /// Number of sides in use (1 or 2).
    fn n_sides(&self) -> usize {
        self.info.sides.len().min(2)
    }
}

struct Slot {
    generation: u32,
    entry: Option<Entry>,
}

/// Scratch buffers for one component call, sized to the largest component.
#[derive(Default)]
struct Scratch {
    x: [Vec<f64>; 2],
    u: [Vec<f64>; 2],
    gx: [Vec<f64>; 2],
    gu: [Vec<f64>; 2],
    ceq: Vec<f64>,
    cin: Vec<f64>,
    weight: Vec<f64>,
    f: Vec<f64>,
}

/// A multi-agent OCP composed at run time from components; implements [`crate::Ocp`]. See the
/// [module documentation](self) for the layout.
#[derive(Default)]
pub struct Composition {
    slots: Vec<Slot>,
    free: Vec<u32>,
    /// Live components in insertion order: the order of every global layout.
    order: Vec<Handle>,
    /// Slot indices of `order`, for the loops of the Ocp methods.
    active: Vec<usize>,
    /// The agents of `active` (for the dynamics) and the components with a final-cost
    /// gradient (for the terminal costate), in the same order.
    active_agents: Vec<usize>,
    active_final: Vec<usize>,
    params: Vec<f64>,
    dims: OcpDims,
    scratch: Scratch,
}

impl fmt::Debug for Composition {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut l = f.debug_list();
        for e in self.entries() {
            l.entry(&format_args!(
                "{:?} {} {:?} {:?}",
                e.kind(),
                e.info.name,
                e.name,
                e.layout
            ));
        }
        l.finish()
    }
}

/// Number of aux variables of a component (all its inequality blocks).
fn n_aux(info: &ComponentInfo) -> usize {
    info.inequalities
        .iter()
        .map(|b| inequality::aux_per_row(&b.method) * b.len)
        .sum()
}

/// Checks that the rows of `blocks` tile `0..n` without overlap.
fn check_rows(
    what: &str,
    n: usize,
    blocks: impl Iterator<Item = (usize, usize)>,
) -> Result<(), String> {
    let mut seen = vec![false; n];
    for (offset, len) in blocks {
        let rows = seen
            .get_mut(offset..offset.saturating_add(len))
            .ok_or_else(|| format!("{what} block at {offset}+{len} exceeds {n} rows"))?;
        if rows.iter().any(|&s| s) {
            return Err(format!("{what} blocks overlap at row {offset}"));
        }
        rows.fill(true);
    }
    if seen.iter().any(|&s| !s) {
        return Err(format!("{what} blocks do not cover all {n} rows"));
    }
    Ok(())
}

/// Consistency of a component's static description.
fn check_info(info: &ComponentInfo) -> Result<(), String> {
    let want = match info.kind {
        Kind::Agent | Kind::Constraint => 1,
        Kind::Coupling => 2,
    };
    if info.sides.len() != want {
        return Err(format!(
            "a {:?} needs {want} side(s), found {}",
            info.kind,
            info.sides.len()
        ));
    }
    if info.kind == Kind::Agent {
        let s = &info.sides[0];
        for names in [s.states, s.controls] {
            for (k, n) in names.iter().enumerate() {
                if names[..k].contains(n) {
                    return Err(format!("agent name `{n}` appears twice"));
                }
            }
        }
    }
    let np = info.n_params();
    for (k, p) in info.params.iter().enumerate() {
        if p.offset.checked_add(p.len).is_none_or(|end| end > np) {
            return Err(format!("parameter `{}` exceeds the {np} entries", p.name));
        }
        if info.params[..k].iter().any(|q| q.name == p.name) {
            return Err(format!("parameter `{}` appears twice", p.name));
        }
    }
    check_rows(
        "equality",
        info.n_eq,
        info.equalities.iter().map(|b| (b.offset, b.len)),
    )?;
    check_rows(
        "inequality",
        info.n_in,
        info.inequalities.iter().map(|b| (b.offset, b.len)),
    )?;
    for b in info.inequalities {
        if inequality::param_offsets(&b.method)
            .iter()
            .any(|&o| o >= np)
        {
            return Err(format!(
                "method parameters of inequality `{}` exceed the {np} entries",
                b.name
            ));
        }
    }
    Ok(())
}

/// Checks a whole parameter vector of a component: finite entries, valid method parameters.
fn check_params(info: &'static ComponentInfo, p: &[f64]) -> Result<(), ComposeError> {
    if p.len() != info.n_params() {
        return Err(ComposeError::ParamLength {
            component: info.name,
            param: None,
            expected: info.n_params(),
            found: p.len(),
        });
    }
    if let Some(index) = p.iter().position(|v| !v.is_finite()) {
        return Err(ComposeError::NonFiniteParam {
            component: info.name,
            index,
        });
    }
    for b in info.inequalities {
        Handler::resolve(&b.method, p)
            .method()
            .validate()
            .map_err(|reason| ComposeError::InvalidMethodParam {
                component: info.name,
                block: b.name,
                reason,
            })?;
    }
    Ok(())
}

fn live(slots: &mut [Slot], i: usize) -> Option<&mut Entry> {
    slots.get_mut(i).and_then(|s| s.entry.as_mut())
}

impl Composition {
    /// An empty composition.
    pub fn new() -> Self {
        Self::default()
    }

    // ---- queries ------------------------------------------------------------------------

    fn entry(&self, h: Handle) -> Result<&Entry, ComposeError> {
        self.slots
            .get(h.index as usize)
            .filter(|s| s.generation == h.generation)
            .and_then(|s| s.entry.as_ref())
            .ok_or(ComposeError::UnknownHandle(h))
    }

    fn entries(&self) -> impl Iterator<Item = &Entry> {
        self.active
            .iter()
            .filter_map(|&i| self.slots.get(i).and_then(|s| s.entry.as_ref()))
    }

    fn agent(&self, h: Handle) -> Result<&Entry, ComposeError> {
        let e = self.entry(h)?;
        match e.kind() {
            Kind::Agent => Ok(e),
            kind => Err(ComposeError::NotAnAgent { handle: h, kind }),
        }
    }

    /// Live components in the global order (insertion order).
    pub fn handles(&self) -> &[Handle] {
        &self.order
    }

    /// Live agents in the global order.
    pub fn agents(&self) -> impl Iterator<Item = Handle> + '_ {
        self.order
            .iter()
            .copied()
            .filter(|&h| self.kind(h) == Ok(Kind::Agent))
    }

    /// Number of live components.
    pub fn len(&self) -> usize {
        self.order.len()
    }

    /// No components.
    pub fn is_empty(&self) -> bool {
        self.order.is_empty()
    }

    /// Whether `h` names a live component.
    pub fn contains(&self, h: Handle) -> bool {
        self.entry(h).is_ok()
    }

    /// The component's kind.
    pub fn kind(&self, h: Handle) -> Result<Kind, ComposeError> {
        Ok(self.entry(h)?.kind())
    }

    /// The component's static description.
    pub fn info(&self, h: Handle) -> Result<&'static ComponentInfo, ComposeError> {
        Ok(self.entry(h)?.info)
    }

    /// The component's user-chosen name, if any.
    pub fn name(&self, h: Handle) -> Result<Option<&str>, ComposeError> {
        Ok(self.entry(h)?.name.as_deref())
    }

    /// The component with this user-chosen name.
    pub fn handle(&self, name: &str) -> Result<Handle, ComposeError> {
        self.order
            .iter()
            .copied()
            .find(|&h| self.entry(h).is_ok_and(|e| e.name.as_deref() == Some(name)))
            .ok_or_else(|| ComposeError::UnknownName(name.to_owned()))
    }

    /// The agents a constraint (`[Some(a), None]`) or coupling (`[Some(i), Some(j)]`) is
    /// attached to; `[None, None]` for an agent.
    pub fn attached(&self, h: Handle) -> Result<[Option<Handle>; 2], ComposeError> {
        Ok(self.entry(h)?.agents)
    }

    /// Where the component's entries sit in the global vectors.
    pub fn layout(&self, h: Handle) -> Result<ComponentLayout, ComposeError> {
        Ok(self.entry(h)?.layout.clone())
    }

    /// Index in the global `x` of the agent's state `name`.
    pub fn state_index(&self, agent: Handle, name: &str) -> Result<usize, ComposeError> {
        let e = self.agent(agent)?;
        let k = e.info.sides[0].states.iter().position(|&n| n == name);
        k.map(|k| e.layout.x.start + k)
            .ok_or_else(|| ComposeError::UnknownName(name.to_owned()))
    }

    /// Index in `w` of the agent's control `name`.
    pub fn control_index(&self, agent: Handle, name: &str) -> Result<usize, ComposeError> {
        let e = self.agent(agent)?;
        let k = e.info.sides[0].controls.iter().position(|&n| n == name);
        k.map(|k| e.layout.u.start + k)
            .ok_or_else(|| ComposeError::UnknownName(name.to_owned()))
    }

    /// The whole parameter block (all components in the global order).
    pub fn all_params(&self) -> &[f64] {
        &self.params
    }

    /// The component's parameter vector.
    pub fn params(&self, h: Handle) -> Result<&[f64], ComposeError> {
        let r = self.entry(h)?.layout.params.clone();
        Ok(&self.params[r])
    }

    /// One named parameter of the component.
    pub fn param(&self, h: Handle, name: &str) -> Result<&[f64], ComposeError> {
        let e = self.entry(h)?;
        let p = e
            .info
            .param(name)
            .ok_or_else(|| ComposeError::UnknownParam {
                component: e.info.name,
                name: name.to_owned(),
            })?;
        let start = e.layout.params.start + p.offset;
        Ok(&self.params[start..start + p.len])
    }

    // ---- parameter changes --------------------------------------------------------------

    /// Sets one named parameter (length must match; values must be finite; inequality method
    /// parameters must stay valid).
    pub fn set_param(&mut self, h: Handle, name: &str, values: &[f64]) -> Result<(), ComposeError> {
        let e = self.entry(h)?;
        let info = e.info;
        let p = info.param(name).ok_or_else(|| ComposeError::UnknownParam {
            component: info.name,
            name: name.to_owned(),
        })?;
        if values.len() != p.len {
            return Err(ComposeError::ParamLength {
                component: info.name,
                param: Some(p.name),
                expected: p.len,
                found: values.len(),
            });
        }
        let range = e.layout.params.clone();
        let mut trial = self.params[range.clone()].to_vec();
        trial[p.offset..p.offset + p.len].copy_from_slice(values);
        check_params(info, &trial)?;
        self.params[range].copy_from_slice(&trial);
        self.refresh(h);
        Ok(())
    }

    /// Re-resolves the cached inequality handlers of `h` after its parameters changed.
    fn refresh(&mut self, h: Handle) {
        let Self { slots, params, .. } = self;
        if let Some(e) = slots
            .get_mut(h.index as usize)
            .filter(|s| s.generation == h.generation)
            .and_then(|s| s.entry.as_mut())
        {
            e.refresh_blocks(params);
        }
    }

    /// Resolves a named parameter once, for [`Composition::set_param_at`] in the control loop.
    pub fn param_index(&self, h: Handle, name: &str) -> Result<ParamIndex, ComposeError> {
        let info = self.entry(h)?.info;
        let p = info.param(name).ok_or_else(|| ComposeError::UnknownParam {
            component: info.name,
            name: name.to_owned(),
        })?;
        Ok(ParamIndex {
            handle: h,
            name: p.name,
            offset: p.offset,
            len: p.len,
        })
    }

    /// The values of a resolved parameter (an error if its component was removed).
    pub fn param_at(&self, i: ParamIndex) -> Result<&[f64], ComposeError> {
        let start = self.entry(i.handle)?.layout.params.start + i.offset;
        Ok(&self.params[start..start + i.len])
    }

    /// Sets a resolved parameter without allocating (the per-step path of outer loops, e.g.
    /// target position control). Same checks as [`Composition::set_param`]: length, finite
    /// values, valid inequality method parameters; on error nothing changes.
    pub fn set_param_at(&mut self, i: ParamIndex, values: &[f64]) -> Result<(), ComposeError> {
        let e = self.entry(i.handle)?;
        let info = e.info;
        if values.len() != i.len {
            return Err(ComposeError::ParamLength {
                component: info.name,
                param: Some(i.name),
                expected: i.len,
                found: values.len(),
            });
        }
        if let Some(k) = values.iter().position(|v| !v.is_finite()) {
            return Err(ComposeError::NonFiniteParam {
                component: info.name,
                index: i.offset + k,
            });
        }
        let range = e.layout.params.clone();
        let p = &mut self.params[range];
        let target = i.offset..i.offset + i.len;
        for b in info.inequalities {
            let offs = inequality::param_offsets(&b.method);
            if !offs.iter().any(|o| target.contains(o)) {
                continue;
            }
            // Validate with the new values of this block's parameters, then restore them:
            // a method has two parameters, so no buffer is needed.
            let old = offs.map(|o| p[o]);
            for o in offs {
                if target.contains(&o) {
                    p[o] = values[o - i.offset];
                }
            }
            let valid = Handler::resolve(&b.method, p).method().validate();
            for (o, v) in offs.into_iter().zip(old) {
                p[o] = v;
            }
            valid.map_err(|reason| ComposeError::InvalidMethodParam {
                component: info.name,
                block: b.name,
                reason,
            })?;
        }
        p[target].copy_from_slice(values);
        self.refresh(i.handle);
        Ok(())
    }

    /// Replaces the component's whole parameter vector.
    pub fn set_params(&mut self, h: Handle, values: &[f64]) -> Result<(), ComposeError> {
        let e = self.entry(h)?;
        check_params(e.info, values)?;
        let range = e.layout.params.clone();
        self.params[range].copy_from_slice(values);
        self.refresh(h);
        Ok(())
    }

    // ---- structure ----------------------------------------------------------------------

    /// Adds an agent; its states and controls are appended to the global `x` and `u`.
    pub fn add_agent(
        &mut self,
        component: Box<dyn Component>,
        options: AddOptions,
    ) -> Result<Handle, ComposeError> {
        self.add(component, Kind::Agent, [None, None], options)
    }

    /// Adds a constraint on `agent`.
    pub fn add_constraint(
        &mut self,
        component: Box<dyn Component>,
        agent: Handle,
        options: AddOptions,
    ) -> Result<Handle, ComposeError> {
        self.add(component, Kind::Constraint, [Some(agent), None], options)
    }

    /// Adds a coupling over the ordered pair `(i, j)`: side 0 binds to `i`, side 1 to `j`.
    pub fn add_coupling(
        &mut self,
        component: Box<dyn Component>,
        i: Handle,
        j: Handle,
        options: AddOptions,
    ) -> Result<Handle, ComposeError> {
        self.add(component, Kind::Coupling, [Some(i), Some(j)], options)
    }

    /// Validates everything first, then mutates: a refused add leaves `self` unchanged.
    fn add(
        &mut self,
        component: Box<dyn Component>,
        kind: Kind,
        agents: [Option<Handle>; 2],
        options: AddOptions,
    ) -> Result<Handle, ComposeError> {
        let info = component.info();
        if info.kind != kind {
            return Err(ComposeError::WrongKind {
                component: info.name,
                expected: kind,
                found: info.kind,
            });
        }
        check_info(info).map_err(|reason| ComposeError::InvalidInfo {
            component: info.name,
            reason,
        })?;
        let params = options
            .params
            .unwrap_or_else(|| info.default_params.to_vec());
        check_params(info, &params)?;
        if let Some(n) = &options.name
            && self.handle(n).is_ok()
        {
            return Err(ComposeError::DuplicateName(n.clone()));
        }
        if let [Some(i), Some(j)] = agents
            && i == j
        {
            return Err(ComposeError::SelfCoupling {
                component: info.name,
                agent: i,
            });
        }
        let mut x_local: [Vec<usize>; 2] = Default::default();
        let mut u_local: [Vec<usize>; 2] = Default::default();
        for (s, side) in info.sides.iter().enumerate().take(2) {
            let own = match agents[s] {
                // An agent's own side is its layout: identity maps.
                None => side,
                Some(a) => &self.agent(a)?.info.sides[0],
            };
            let agent_name = match agents[s] {
                None => info.name,
                Some(a) => self.agent(a)?.info.name,
            };
            for (var, names, all, out) in [
                (Var::State, side.states, own.states, &mut x_local[s]),
                (Var::Control, side.controls, own.controls, &mut u_local[s]),
            ] {
                for &name in names {
                    let k =
                        all.iter()
                            .position(|&n| n == name)
                            .ok_or(ComposeError::MissingName {
                                component: info.name,
                                side: side.name,
                                var,
                                name,
                                agent: agent_name,
                            })?;
                    out.push(k);
                }
            }
        }

        // Validated: from here on nothing fails.
        let contiguous = x_local.iter().chain(&u_local).all(|l| consecutive(l));
        let start = self.params.len();
        self.params.extend_from_slice(&params);
        let binding = Binding {
            x: [0, 1].map(|k| Vec::with_capacity(x_local[k].len())),
            u: [0, 1].map(|k| Vec::with_capacity(u_local[k].len())),
            blocks: Vec::with_capacity(info.inequalities.len()),
            ..Binding::default()
        };
        let (bound, has_final_gradient) = (
            component.has_bound_kernels(),
            component.has_final_gradient(),
        );
        let entry = Entry {
            component,
            info,
            name: options.name,
            agents,
            x_local,
            u_local,
            layout: ComponentLayout {
                params: start..start + params.len(),
                ..ComponentLayout::default()
            },
            side_x: [0; 2],
            side_u: [0; 2],
            contiguous,
            direct: None,
            binding,
            bound,
            has_final_gradient,
        };
        let h = self.insert(entry);
        self.order.push(h);
        self.relayout();
        Ok(h)
    }

    fn insert(&mut self, entry: Entry) -> Handle {
        if let Some(index) = self.free.pop() {
            let slot = &mut self.slots[index as usize];
            slot.entry = Some(entry);
            return Handle {
                index,
                generation: slot.generation,
            };
        }
        let index = u32::try_from(self.slots.len()).expect("more than 2^32 components");
        self.slots.push(Slot {
            generation: 0,
            entry: Some(entry),
        });
        Handle {
            index,
            generation: 0,
        }
    }

    /// Removes a component; removing an agent also removes its constraints and couplings.
    /// Returns every removed handle (the given one first).
    pub fn remove(&mut self, h: Handle) -> Result<Vec<Handle>, ComposeError> {
        self.entry(h)?;
        let mut removed = vec![h];
        removed.extend(
            self.order
                .iter()
                .copied()
                .filter(|&c| self.entry(c).is_ok_and(|e| e.agents.contains(&Some(h)))),
        );
        for &r in &removed {
            let slot = &mut self.slots[r.index as usize];
            slot.entry = None;
            // A slot whose generation would wrap is retired, so no handle is ever reissued.
            if let Some(g) = slot.generation.checked_add(1) {
                slot.generation = g;
                self.free.push(r.index);
            }
        }
        self.order.retain(|c| !removed.contains(c));
        self.relayout();
        Ok(removed)
    }

    /// Recomputes every offset, compacts the parameter block and resizes the scratch.
    fn relayout(&mut self) {
        self.active = self.order.iter().map(|h| h.index as usize).collect();
        let slots = &mut self.slots;

        let (mut nx, mut nu) = (0, 0);
        for &i in &self.active {
            let Some(e) = live(slots, i) else { continue };
            if e.kind() == Kind::Agent {
                let side = &e.info.sides[0];
                e.layout.x = nx..nx + side.states.len();
                e.layout.u = nu..nu + side.controls.len();
                nx += side.states.len();
                nu += side.controls.len();
            } else {
                e.layout.x = 0..0;
                e.layout.u = 0..0;
            }
        }
        let mut next = nu;
        for &i in &self.active {
            let Some(e) = live(slots, i) else { continue };
            e.layout.eq = next..next + e.info.n_eq;
            next += e.info.n_eq;
        }
        let neq = next - nu;
        for &i in &self.active {
            let Some(e) = live(slots, i) else { continue };
            let n = n_aux(e.info);
            e.layout.aux = next..next + n;
            next += n;
        }
        let naux = next - nu - neq;

        let mut params = Vec::with_capacity(self.params.len());
        // Largest side states (0, 1), side controls (2, 3), n_eq (4), n_in (5).
        let mut scratch_len = [0usize; 6];
        for &i in &self.active {
            let mut side_x = [0; 2];
            let mut side_u = [0; 2];
            if let Some(e) = slots[i].entry.as_ref() {
                for s in 0..e.n_sides() {
                    let agent = match e.agents[s] {
                        None => Some(e),
                        Some(a) => slots.get(a.index as usize).and_then(|s| s.entry.as_ref()),
                    };
                    if let Some(a) = agent {
                        side_x[s] = a.layout.x.start;
                        side_u[s] = a.layout.u.start;
                    }
                }
            }
            let Some(e) = live(slots, i) else { continue };
            e.side_x = side_x;
            e.side_u = side_u;
            e.direct = e.contiguous.then(|| {
                let range = |off: usize, local: &[usize]| {
                    let start = off + local.first().copied().unwrap_or(0);
                    start..start + local.len()
                };
                Direct {
                    x: [0, 1].map(|s| range(side_x[s], &e.x_local[s])),
                    u: [0, 1].map(|s| range(side_u[s], &e.u_local[s])),
                }
            });
            let r = e.layout.params.clone();
            let start = params.len();
            params.extend_from_slice(&self.params[r.clone()]);
            e.layout.params = start..start + r.len();
            let b = &mut e.binding;
            for s in 0..2 {
                b.x[s].clear();
                b.x[s].extend(e.x_local[s].iter().map(|&k| side_x[s] + k));
                b.u[s].clear();
                b.u[s].extend(e.u_local[s].iter().map(|&k| side_u[s] + k));
            }
            (b.own_x, b.own_u) = (e.layout.x.start, e.layout.u.start);
            (b.params, b.eq, b.aux) =
                (e.layout.params.start, e.layout.eq.start, e.layout.aux.start);
            for s in 0..e.n_sides() {
                scratch_len[s] = scratch_len[s].max(e.info.sides[s].states.len());
                scratch_len[2 + s] = scratch_len[2 + s].max(e.info.sides[s].controls.len());
            }
            scratch_len[4] = scratch_len[4].max(e.info.n_eq);
            scratch_len[5] = scratch_len[5].max(e.info.n_in);
        }
        self.params = params;
        self.dims = OcpDims { nx, nu, neq, naux };
        let entry = |i: &usize| slots[*i].entry.as_ref();
        self.active_agents = (self.active.iter())
            .filter(|i| entry(i).is_some_and(|e| e.kind() == Kind::Agent))
            .copied()
            .collect();
        self.active_final = (self.active.iter())
            .filter(|i| entry(i).is_some_and(|e| e.has_final_gradient))
            .copied()
            .collect();
        for &i in &self.active {
            if let Some(e) = self.slots.get_mut(i).and_then(|s| s.entry.as_mut()) {
                e.refresh_blocks(&self.params);
            }
        }

        let sc = &mut self.scratch;
        for s in 0..2 {
            for (buf, n) in [
                (&mut sc.x[s], scratch_len[s]),
                (&mut sc.gx[s], scratch_len[s]),
                (&mut sc.u[s], scratch_len[2 + s]),
                (&mut sc.gu[s], scratch_len[2 + s]),
            ] {
                buf.clear();
                buf.resize(n, 0.0);
            }
        }
        for (buf, n) in [
            (&mut sc.ceq, scratch_len[4]),
            (&mut sc.cin, scratch_len[5]),
            (&mut sc.weight, scratch_len[5]),
            (&mut sc.f, scratch_len[0]),
        ] {
            buf.clear();
            buf.resize(n, 0.0);
        }
    }
}
