//! Support for fixed compositions: the `ocp!` macro emits one struct implementing
//! [`crate::Ocp`] for a set of components known at compile time (thesis §7.5.1, "explicit
//! implementation without modularisation"). It calls the components' kernels directly, with
//! offsets and name bindings resolved as constants, and follows the same global layout and
//! summation order as [`crate::compose::Composition`] built in the same declaration order, so
//! that the two give the same numbers and their cost can be compared.
//!
//! The `const fn`s here run at compile time inside the generated code; a failed binding (a
//! coupling naming a state its agent lacks) stops compilation with a message naming both.

use crate::component::{Component, ComponentInfo, InequalityMethod};
use crate::inequality::Handler;

// The kernels of DSL components as `ocp!` calls them. `agent!`, `constraint!` and `coupling!`
// implement the trait of their kind, and `ocp!` reaches every constant and kernel of an entry
// through it, so that a type of the wrong kind (`agent a: String;`, a coupling declared as an
// agent) is one error at the type, not one per constant and kernel. The array types are the
// kernels' fixed-size arguments (`X = [f64; NX]`, ...), so that the calls are the same static,
// inlined calls as the inherent functions they forward to.

/// An agent defined with `agent!`, as `ocp!` uses it (`agent name: Type;`).
#[diagnostic::on_unimplemented(
    message = "`{Self}` is not an agent: `ocp!` takes `agent name: Type;` with a type defined by `agent!`",
    label = "not an `agent!` type"
)]
pub trait FixedAgent: Component + Default + 'static {
    /// States.
    const NX: usize;
    /// Controls.
    const NU: usize;
    /// Parameter entries.
    const NP: usize;
    /// Equality rows.
    const NEQ: usize;
    /// Inequality rows.
    const NIN: usize;
    /// Static description.
    const INFO: ComponentInfo;
    /// State names, in order.
    const STATES: &'static [&'static str];
    /// Control names, in order.
    const CONTROLS: &'static [&'static str];
    /// Default parameter vector.
    const DEFAULT_PARAMS: &'static [f64];
    /// `[f64; NX]`.
    type X;
    /// `[f64; NU]`.
    type U;
    /// `[f64; NP]`.
    type P;
    /// `[f64; NEQ]`.
    type Eq;
    /// `[f64; NIN]`.
    type In;
    /// Dynamics f.
    fn dynamics(t: f64, x: &Self::X, u: &Self::U, p: &Self::P, out: &mut Self::X);
    /// Fused ceq and cin.
    fn residuals(
        t: f64,
        x: &Self::X,
        u: &Self::U,
        p: &Self::P,
        ceq: &mut Self::Eq,
        cin: &mut Self::In,
    );
    /// Accumulates dH/dx and dH/du.
    fn stage_gradient(
        t: f64,
        x: &Self::X,
        u: &Self::U,
        p: &Self::P,
        lambda: &Self::X,
        mu: &Self::Eq,
        weight: &Self::In,
        dhdx: &mut Self::X,
        dhdu: &mut Self::U,
    );
    /// Accumulates dV/dx.
    fn final_gradient(t: f64, x: &Self::X, p: &Self::P, dvdx: &mut Self::X);
    /// The component for a run-time composition.
    fn boxed() -> Box<dyn Component> {
        Box::new(Self::default())
    }
}

/// A constraint defined with `constraint!`, as `ocp!` uses it (`constraint Type on agent;`).
#[diagnostic::on_unimplemented(
    message = "`{Self}` is not a constraint: `ocp!` takes `constraint Type on agent;` with a type defined by `constraint!`",
    label = "not a `constraint!` type"
)]
pub trait FixedConstraint: Component + Default + 'static {
    /// States it reads.
    const NX: usize;
    /// Controls it reads.
    const NU: usize;
    /// Parameter entries.
    const NP: usize;
    /// Equality rows.
    const NEQ: usize;
    /// Inequality rows.
    const NIN: usize;
    /// Static description.
    const INFO: ComponentInfo;
    /// Names of the states it reads, in order.
    const STATES: &'static [&'static str];
    /// Names of the controls it reads, in order.
    const CONTROLS: &'static [&'static str];
    /// Default parameter vector.
    const DEFAULT_PARAMS: &'static [f64];
    /// `[f64; NX]`.
    type X;
    /// `[f64; NU]`.
    type U;
    /// `[f64; NP]`.
    type P;
    /// `[f64; NEQ]`.
    type Eq;
    /// `[f64; NIN]`.
    type In;
    /// Fused ceq and cin.
    fn residuals(
        t: f64,
        x: &Self::X,
        u: &Self::U,
        p: &Self::P,
        ceq: &mut Self::Eq,
        cin: &mut Self::In,
    );
    /// Accumulates dH/dx and dH/du.
    fn stage_gradient(
        t: f64,
        x: &Self::X,
        u: &Self::U,
        p: &Self::P,
        mu: &Self::Eq,
        weight: &Self::In,
        dhdx: &mut Self::X,
        dhdu: &mut Self::U,
    );
    /// Accumulates dV/dx.
    fn final_gradient(t: f64, x: &Self::X, p: &Self::P, dvdx: &mut Self::X);
    /// The component for a run-time composition.
    fn boxed() -> Box<dyn Component> {
        Box::new(Self::default())
    }
}

/// A coupling defined with `coupling!`, as `ocp!` uses it (`coupling Type(a, b);`).
#[diagnostic::on_unimplemented(
    message = "`{Self}` is not a coupling: `ocp!` takes `coupling Type(a, b);` with a type defined by `coupling!`",
    label = "not a `coupling!` type"
)]
pub trait FixedCoupling: Component + Default + 'static {
    /// States it reads of agent i.
    const NX_I: usize;
    /// Controls it reads of agent i.
    const NU_I: usize;
    /// States it reads of agent j.
    const NX_J: usize;
    /// Controls it reads of agent j.
    const NU_J: usize;
    /// Parameter entries.
    const NP: usize;
    /// Equality rows.
    const NEQ: usize;
    /// Inequality rows.
    const NIN: usize;
    /// Static description.
    const INFO: ComponentInfo;
    /// Names of the states it reads of agent i.
    const STATES_I: &'static [&'static str];
    /// Names of the controls it reads of agent i.
    const CONTROLS_I: &'static [&'static str];
    /// Names of the states it reads of agent j.
    const STATES_J: &'static [&'static str];
    /// Names of the controls it reads of agent j.
    const CONTROLS_J: &'static [&'static str];
    /// Default parameter vector.
    const DEFAULT_PARAMS: &'static [f64];
    /// `[f64; NX_I]`.
    type XI;
    /// `[f64; NU_I]`.
    type UI;
    /// `[f64; NX_J]`.
    type XJ;
    /// `[f64; NU_J]`.
    type UJ;
    /// `[f64; NP]`.
    type P;
    /// `[f64; NEQ]`.
    type Eq;
    /// `[f64; NIN]`.
    type In;
    /// Fused ceq and cin.
    fn residuals(
        t: f64,
        xi: &Self::XI,
        ui: &Self::UI,
        xj: &Self::XJ,
        uj: &Self::UJ,
        p: &Self::P,
        ceq: &mut Self::Eq,
        cin: &mut Self::In,
    );
    /// Accumulates dH/dx and dH/du of both agents.
    fn stage_gradient(
        t: f64,
        xi: &Self::XI,
        ui: &Self::UI,
        xj: &Self::XJ,
        uj: &Self::UJ,
        p: &Self::P,
        mu: &Self::Eq,
        weight: &Self::In,
        dhdxi: &mut Self::XI,
        dhdui: &mut Self::UI,
        dhdxj: &mut Self::XJ,
        dhduj: &mut Self::UJ,
    );
    /// Accumulates dV/dx of both agents.
    fn final_gradient(
        t: f64,
        xi: &Self::XI,
        xj: &Self::XJ,
        p: &Self::P,
        dvdxi: &mut Self::XI,
        dvdxj: &mut Self::XJ,
    );
    /// The component for a run-time composition.
    fn boxed() -> Box<dyn Component> {
        Box::new(Self::default())
    }
}

/// Stage variables of inequality methods per row (`auxiliary`: nu and lambda_in).
pub const fn aux_per_row(method: &InequalityMethod) -> usize {
    match method {
        InequalityMethod::Auxiliary { .. } => 2,
        InequalityMethod::Barrier { .. } | InequalityMethod::Sigmoid { .. } => 0,
    }
}

/// Aux stage variables of a component: its share of the last part of `w`.
pub const fn aux_len(info: &ComponentInfo) -> usize {
    let mut n = 0;
    let mut k = 0;
    while k < info.inequalities.len() {
        let b = &info.inequalities[k];
        n += aux_per_row(&b.method) * b.len;
        k += 1;
    }
    n
}

const fn str_eq(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    let mut k = 0;
    while k < a.len() {
        if a[k] != b[k] {
            return false;
        }
        k += 1;
    }
    true
}

/// Position of `name` in `names`.
pub const fn position(names: &[&str], name: &str) -> Option<usize> {
    let mut k = 0;
    while k < names.len() {
        if str_eq(names[k], name) {
            return Some(k);
        }
        k += 1;
    }
    None
}

/// For each wanted name, its index among the agent's names: the gather map of one side, or
/// `None` if the agent lacks one of them (the generated code turns that into a compile error
/// naming the component, the side and the agent).
pub const fn bind<const N: usize>(wanted: &[&str], agent: &[&str]) -> Option<[usize; N]> {
    if wanted.len() != N {
        return None;
    }
    let mut out = [0; N];
    let mut k = 0;
    while k < N {
        match position(agent, wanted[k]) {
            Some(i) => out[k] = i,
            None => return None,
        }
        k += 1;
    }
    Some(out)
}

/// Offset and length of parameter `name`, if the component has it.
pub const fn param(info: &ComponentInfo, name: &str) -> Option<(usize, usize)> {
    let mut k = 0;
    while k < info.params.len() {
        let p = &info.params[k];
        if str_eq(p.name, name) {
            return Some((p.offset, p.len));
        }
        k += 1;
    }
    None
}

/// Weights and aux rows of every inequality block of a component (the per-component part of
/// the modular composition's stage loop): `cin` its residuals, `aux` its slice of `w`,
/// `target` its slice of the aux target (condensed aux variables, see [`crate::Ocp::stage`]),
/// `out` its slice of the aux part of `F`. Inline: the block list is a constant of the caller,
/// so the loop unrolls into its blocks.
#[inline]
pub fn inequalities(
    info: &ComponentInfo,
    p: &[f64],
    cin: &[f64],
    aux: &[f64],
    target: Option<&[f64]>,
    weight: &mut [f64],
    out: &mut [f64],
) {
    let mut a = 0;
    for b in info.inequalities {
        let h = Handler::resolve(&b.method, p);
        let n = h.method().aux_per_row() * b.len;
        let rows = b.offset..b.offset + b.len;
        let z = match target {
            Some(z) => match z.get(a..a + n) {
                Some(z) => Some(z),
                None => return,
            },
            None => None,
        };
        if let (Some(c), Some(w), Some(x), Some(r)) = (
            cin.get(rows.clone()),
            weight.get_mut(rows),
            aux.get(a..a + n),
            out.get_mut(a..a + n),
        ) {
            h.method().stage(c, x, z, w, r);
        }
        a += n;
    }
}

/// `target[range]` when there is a target: the slice a component hands to [`inequalities`];
/// `None` (not fitting) if the range is out of bounds.
#[inline]
pub fn window(target: Option<&[f64]>, range: core::ops::Range<usize>) -> Option<Option<&[f64]>> {
    match target {
        Some(z) => z.get(range).map(Some),
        None => Some(None),
    }
}

/// Closed-form start values of a component's aux variables from its residuals `cin`.
pub fn init_aux(info: &ComponentInfo, p: &[f64], cin: &[f64], aux: &mut [f64]) {
    let mut a = 0;
    for b in info.inequalities {
        let h = Handler::resolve(&b.method, p);
        let n = h.method().aux_per_row() * b.len;
        if let (Some(c), Some(x)) = (cin.get(b.offset..b.offset + b.len), aux.get_mut(a..a + n)) {
            h.method().init(c, x);
        }
        a += n;
    }
}

/// Projection of a component's aux variables after an update.
pub fn project(info: &ComponentInfo, p: &[f64], aux: &mut [f64]) {
    let mut a = 0;
    for b in info.inequalities {
        let h = Handler::resolve(&b.method, p);
        let n = h.method().aux_per_row() * b.len;
        if let Some(x) = aux.get_mut(a..a + n) {
            h.method().project(b.len, x);
        }
        a += n;
    }
}

/// `s[off..off + N]` as an array, or `None` if `s` is too short.
#[inline]
pub fn arr<const N: usize>(s: &[f64], off: usize) -> Option<&[f64; N]> {
    s.get(off..off + N).and_then(|s| s.try_into().ok())
}

/// `s[off..off + N]` as a mutable array, or `None` if `s` is too short.
#[inline]
pub fn arr_mut<const N: usize>(s: &mut [f64], off: usize) -> Option<&mut [f64; N]> {
    s.get_mut(off..off + N).and_then(|s| s.try_into().ok())
}

/// `out[k] = src[off + map[k]]`.
#[inline]
pub fn gather<const N: usize>(src: &[f64], off: usize, map: &[usize; N]) -> [f64; N] {
    let mut out = [0.0; N];
    for (o, &m) in out.iter_mut().zip(map) {
        *o = src.get(off + m).copied().unwrap_or(f64::NAN);
    }
    out
}

/// `dst[off + map[k]] += g[k]`.
#[inline]
pub fn scatter<const N: usize>(g: &[f64; N], off: usize, map: &[usize; N], dst: &mut [f64]) {
    for (&v, &m) in g.iter().zip(map) {
        if let Some(d) = dst.get_mut(off + m) {
            *d += v;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn binding_maps_names_to_indices() {
        const MAP: Option<[usize; 2]> = bind::<2>(&["z", "x"], &["x", "y", "z"]);
        assert_eq!(MAP, Some([2, 0]));
        assert_eq!(bind::<1>(&["w"], &["x"]), None);
        assert_eq!(position(&["a", "b"], "c"), None);
    }

    #[test]
    fn gather_and_scatter_are_inverse_on_the_map() {
        let src = [1.0, 2.0, 3.0, 4.0];
        let g = gather(&src, 1, &[2, 0]);
        assert_eq!(g, [4.0, 2.0]);
        let mut dst = [0.0; 4];
        scatter(&g, 1, &[2, 0], &mut dst);
        assert_eq!(dst, [0.0, 2.0, 0.0, 4.0]);
    }
}
