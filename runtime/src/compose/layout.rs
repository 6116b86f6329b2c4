//! Layout remapping across structural changes (thesis §7.4): which entry of the old global
//! `x` and `w` each new entry came from, so that the solver can carry the staying components'
//! parts of `U`, `Udot` and `X` (states and costates share the `x` layout) over to the new
//! layout and initialise only the new entries.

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

    /// The current layout and its relayout count, from the last event's snapshot after if
    /// nothing relaid out since.
    pub(crate) fn take_layout_after_event(&mut self) -> (u64, LayoutSnapshot) {
        let snapshot = match self.layout_after_event.take() {
            Some((n, s)) if n == self.relayouts => s,
            _ => self.snapshot(),
        };
        (self.relayouts, snapshot)
    }

    /// Keeps `snapshot`, taken after `relayouts` relayouts, for the next event.
    pub(crate) fn keep_layout_after_event(&mut self, relayouts: u64, snapshot: LayoutSnapshot) {
        self.layout_after_event = Some((relayouts, snapshot));
    }

    /// The map from `before` to the current layout, whose snapshot is kept for the next event.
    pub(crate) fn map_from(&mut self, before: &LayoutSnapshot) -> LayoutMap {
        let after = self.snapshot();
        let map = LayoutMap::between(before, &after);
        self.keep_layout_after_event(self.relayouts, after);
        map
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
        let mut x = vec![None; new.dims.nx];
        let mut w = vec![None; new.dims.nw()];
        // The staying components keep their relative order (a removal retains, an addition
        // appends), so one pass over both lists in step matches them; a component not ahead in
        // `old` is searched behind (an added one, or snapshots of another history).
        let mut ahead = 0;
        for (h, l) in &new.entries {
            let o = match old.entries[ahead..].iter().position(|(k, _)| k == h) {
                Some(p) => {
                    ahead += p + 1;
                    &old.entries[ahead - 1].1
                }
                None => match old.entries[..ahead].iter().find(|(k, _)| k == h) {
                    Some((_, o)) => o,
                    None => continue,
                },
            };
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

#[cfg(test)]
mod tests {
    use super::*;

    fn handle(index: u32) -> Handle {
        Handle {
            index,
            generation: 0,
        }
    }

    /// An agent with `nx` states and `nu` controls at the given offsets.
    fn agent(x: usize, nx: usize, u: usize, nu: usize) -> ComponentLayout {
        ComponentLayout {
            x: x..x + nx,
            u: u..u + nu,
            ..ComponentLayout::default()
        }
    }

    fn snapshot(nx: usize, nu: usize, entries: Vec<(Handle, ComponentLayout)>) -> LayoutSnapshot {
        LayoutSnapshot {
            dims: OcpDims {
                nx,
                nu,
                neq: 0,
                naux: 0,
            },
            entries,
        }
    }

    #[test]
    fn matches_by_handle_in_any_order() {
        let (a, b, c, d) = (handle(0), handle(1), handle(2), handle(3));
        let old = snapshot(
            5,
            3,
            vec![
                (a, agent(0, 2, 0, 1)),
                (b, agent(2, 1, 1, 1)),
                (c, agent(3, 2, 2, 1)),
            ],
        );
        // `a` removed, `d` added in front, `c` before `b`: the pass in step misses `b`.
        let new = snapshot(
            5,
            3,
            vec![
                (d, agent(0, 2, 0, 1)),
                (c, agent(2, 2, 1, 1)),
                (b, agent(4, 1, 2, 1)),
            ],
        );
        let map = LayoutMap::between(&old, &new);
        assert_eq!(map.x, [None, None, Some(3), Some(4), Some(2)]);
        assert_eq!(map.w, [None, Some(2), Some(1)]);
        assert!(LayoutMap::between(&new, &new).is_identity());
    }
}
