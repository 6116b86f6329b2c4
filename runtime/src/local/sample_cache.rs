//! Neighbour values sampled at recent evaluation times.
//!
//! Within one control update the solver evaluates the local problem many times (every GMRES
//! iteration sweeps the horizon) but only at a few distinct times: the stage times of the
//! grid, and the same shifted by the forward-difference step. Re-sampling every neighbour's
//! prediction at every evaluation cost about as much as all couplings together (32 agents,
//! all pairs); the values depend only on the time and the predictions, so they are kept per
//! time and copied back. Any change of a prediction or of the layout clears the cache.

use core::ops::Range;

/// Slots of sampled values, one time each, replaced round robin.
#[derive(Debug, Default)]
pub(super) struct SampleCache {
    /// Where the kept values lie in the vectors loaded into and stored from, adjacent
    /// ranges merged (set by [`SampleCache::reset`], so the control loop walks a slice).
    runs: Vec<Range<usize>>,
    /// The largest end of `runs`: the shortest vector they fit.
    end: usize,
    width: usize,
    /// The time of each slot (NaN: empty; compared bit for bit).
    times: Vec<f64>,
    /// `times.len()` blocks of `width` values.
    values: Vec<f64>,
    next: usize,
}

impl SampleCache {
    /// `slots` empty slots of the values in `ranges` (allocates: setup and events only).
    pub(super) fn reset(&mut self, slots: usize, ranges: impl Iterator<Item = Range<usize>>) {
        self.runs.clear();
        self.runs.extend(coalesced(ranges));
        self.width = self.runs.iter().map(|r| r.len()).sum();
        self.end = self.runs.iter().map(|r| r.end).max().unwrap_or(0);
        self.times.clear();
        self.times.resize(slots, f64::NAN);
        self.values.clear();
        self.values.resize(slots * self.width, 0.0);
        self.next = 0;
    }

    /// Empties every slot (no allocation).
    pub(super) fn clear(&mut self) {
        self.times.fill(f64::NAN);
    }

    /// Copies the values kept for time `t` into the ranges of `out`; false (nothing written)
    /// if `t` is not kept or `out` is shorter than the ranges.
    pub(super) fn load(&self, t: f64, out: &mut [f64]) -> bool {
        if self.end > out.len() {
            return false;
        }
        let Some(k) = self.times.iter().position(|s| s.to_bits() == t.to_bits()) else {
            return false;
        };
        let mut at = k * self.width;
        for r in &self.runs {
            let n = r.len();
            out[r.clone()].copy_from_slice(&self.values[at..at + n]);
            at += n;
        }
        true
    }

    /// Keeps the values in the ranges of `from` for time `t`, in the next slot (nothing if
    /// `from` is shorter than the ranges).
    pub(super) fn store(&mut self, t: f64, from: &[f64]) {
        if self.times.is_empty() || t.is_nan() || self.end > from.len() {
            return;
        }
        let k = self.next;
        self.next = (k + 1) % self.times.len();
        let mut at = k * self.width;
        for r in &self.runs {
            let n = r.len();
            self.values[at..at + n].copy_from_slice(&from[r.clone()]);
            at += n;
        }
        self.times[k] = t;
    }
}

/// `ranges` with adjacent ones merged (`a..b`, `b..c` into `a..c`), in order: the
/// neighbours' states (and controls) lie side by side, so a block is one copy, not one per
/// neighbour.
fn coalesced(ranges: impl Iterator<Item = Range<usize>>) -> impl Iterator<Item = Range<usize>> {
    let mut ranges = ranges.peekable();
    core::iter::from_fn(move || {
        let mut run = ranges.next()?;
        while let Some(next) = ranges.next_if(|r| r.start == run.end) {
            run.end = next.end;
        }
        Some(run)
    })
}

#[cfg(test)]
mod tests {
    use super::SampleCache;

    #[test]
    fn keeps_values_per_time_and_forgets_on_clear() {
        let mut c = SampleCache::default();
        c.reset(2, [0..1, 3..5].into_iter());
        let from = [1.0, 2.0, 3.0, 4.0, 5.0];
        c.store(0.5, &from);
        let mut out = [0.0; 5];
        assert!(!c.load(0.25, &mut out));
        assert!(c.load(0.5, &mut out));
        assert_eq!(out, [1.0, 0.0, 0.0, 4.0, 5.0]);
        // Round robin: two more times evict 0.5.
        c.store(0.75, &from);
        c.store(1.0, &[6.0, 0.0, 0.0, 7.0, 8.0]);
        assert!(!c.load(0.5, &mut out));
        assert!(c.load(1.0, &mut out));
        assert_eq!(out, [6.0, 0.0, 0.0, 7.0, 8.0]);
        c.clear();
        assert!(!c.load(1.0, &mut out));
    }

    #[test]
    fn adjacent_ranges_are_one() {
        let runs: Vec<_> =
            super::coalesced([0..2, 2..5, 7..8, 8..8, 8..9, 3..4].into_iter()).collect();
        assert_eq!(runs, [0..5, 7..9, 3..4]);
    }

    #[test]
    fn vectors_shorter_than_the_ranges_are_neither_kept_nor_written() {
        let mut c = SampleCache::default();
        c.reset(1, core::iter::once(0..3));
        c.store(0.0, &[1.0, 2.0]);
        assert!(!c.load(0.0, &mut [0.0; 3]));
        c.store(0.0, &[1.0, 2.0, 3.0]);
        let mut short = [9.0; 2];
        assert!(!c.load(0.0, &mut short));
        assert_eq!(short, [9.0; 2]);
    }
}
