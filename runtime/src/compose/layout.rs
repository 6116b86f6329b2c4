//! Layout remapping across structural changes (thesis §7.4): which entry of the old global
//! `x` and `w` each new entry came from, so that the solver can carry the staying components'
//! parts of `U`, `Udot` and `X` (states and costates share the `x` layout) over to the new
//! layout and initialise only the new entries.

use std::collections::HashMap;

use super::{ComponentLayout, Composition, Handle};
use crate::ocp::OcpDims;

/// The layout of every component at one moment, taken with [`Composition::snapshot`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LayoutSnapshot {
    dims: OcpDims,
    entries: Vec<(Handle, ComponentLayout)>,
}

impl LayoutSnapshot {
    /// Dimensions at the time of the snapshot.
    pub fn dims(&self) -> OcpDims {
        self.dims
    }

    /// Each live component with its layout, in the global order.
    pub fn entries(&self) -> &[(Handle, ComponentLayout)] {
        &self.entries
    }
}

impl Composition {
    /// The current layout, to be compared with a later one by [`LayoutMap::between`].
    pub fn snapshot(&self) -> LayoutSnapshot {
        LayoutSnapshot {
            dims: self.dims,
            entries: self
                .order
                .iter()
                .filter_map(|&h| self.entry(h).ok().map(|e| (h, e.layout.clone())))
                .collect(),
        }
    }
}

/// For every entry of the new global `x` and `w`, the index in the old layout it came from, or
/// `None` if it belongs to a component added since. A component's own layout never changes
/// shape, so a staying component's entries map one to one.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LayoutMap {
    /// Dimensions before.
    pub old: OcpDims,
    /// Dimensions after.
    pub new: OcpDims,
    /// `x[k]` (and `lambda[k]`) of the new layout is `x[self.x[k]]` of the old one.
    pub x: Vec<Option<usize>>,
    /// `w[k]` (and `F_l[k]`, `Udot` stage entry `k`) of the new layout is `w[self.w[k]]` of the
    /// old one.
    pub w: Vec<Option<usize>>,
}

impl LayoutMap {
    /// The map from layout `old` to layout `new`, matching components by handle.
    pub fn between(old: &LayoutSnapshot, new: &LayoutSnapshot) -> Self {
        let before: HashMap<Handle, &ComponentLayout> =
            old.entries.iter().map(|(h, l)| (*h, l)).collect();
        let mut x = vec![None; new.dims.nx];
        let mut w = vec![None; new.dims.nw()];
        for (h, l) in &new.entries {
            let Some(o) = before.get(h) else { continue };
            for (d, s) in l.x.clone().zip(o.x.clone()) {
                x[d] = Some(s);
            }
            for (dst, src) in [(&l.u, &o.u), (&l.eq, &o.eq), (&l.aux, &o.aux)] {
                for (d, s) in dst.clone().zip(src.clone()) {
                    w[d] = Some(s);
                }
            }
        }
        Self {
            old: old.dims,
            new: new.dims,
            x,
            w,
        }
    }

    /// The map of an unchanged layout.
    pub fn identity(dims: OcpDims) -> Self {
        Self {
            old: dims,
            new: dims,
            x: (0..dims.nx).map(Some).collect(),
            w: (0..dims.nw()).map(Some).collect(),
        }
    }

    /// Whether nothing moved, appeared or disappeared.
    pub fn is_identity(&self) -> bool {
        self.old == self.new
            && self.x.iter().enumerate().all(|(k, &o)| o == Some(k))
            && self.w.iter().enumerate().all(|(k, &o)| o == Some(k))
    }

    /// The map of `self` followed by `next` (several events applied before one update).
    pub fn then(&self, next: &LayoutMap) -> LayoutMap {
        let via = |a: &[Option<usize>], b: &[Option<usize>]| -> Vec<Option<usize>> {
            b.iter()
                .map(|&k| k.and_then(|k| a.get(k).copied().flatten()))
                .collect()
        };
        LayoutMap {
            old: self.old,
            new: next.new,
            x: via(&self.x, &next.x),
            w: via(&self.w, &next.w),
        }
    }

    /// `new[k] = old[x[k]]`, or `fill` for new entries. Lengths: `old` has `self.old.nx`
    /// entries per node, `new` `self.new.nx`; both may hold several nodes back to back
    /// (e.g. the states of all stages), which are mapped node by node.
    pub fn carry_x(&self, old: &[f64], new: &mut [f64], fill: f64) {
        carry(&self.x, self.old.nx, old, new, fill);
    }

    /// `new[k] = old[w[k]]`, or `fill` for new entries, node by node as [`LayoutMap::carry_x`]
    /// (e.g. all stages of `U` or `Udot`).
    pub fn carry_w(&self, old: &[f64], new: &mut [f64], fill: f64) {
        carry(&self.w, self.old.nw(), old, new, fill);
    }
}

fn carry(map: &[Option<usize>], n_old: usize, old: &[f64], new: &mut [f64], fill: f64) {
    let n_new = map.len();
    if n_new == 0 {
        return;
    }
    for (l, node) in new.chunks_mut(n_new).enumerate() {
        let src = old.get(l * n_old..(l + 1) * n_old).unwrap_or(&[]);
        for (v, &k) in node.iter_mut().zip(map) {
            *v = k.and_then(|k| src.get(k).copied()).unwrap_or(fill);
        }
    }
}
