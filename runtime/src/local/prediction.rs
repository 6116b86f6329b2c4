//! A neighbour's prediction and its re-sampling onto the local grid.

use std::fmt;

/// One coupling's multipliers in a [`Prediction`]: `width` entries per stage (the coupling's
/// equality multipliers, then its aux variables, as the owner's stage vector has them), at
/// columns `offset..offset + width` of the prediction's multiplier rows.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Section {
    /// The coupling's key (its component name, the same on both sides).
    pub key: String,
    /// First column in the multiplier rows.
    pub offset: usize,
    /// Entries per stage.
    pub width: usize,
}

/// A prediction of one agent over its horizon: the stamp `t0` (sender's clock), its stage
/// interval `dtau` and stage count `N`, the states `x_0 .. x_N`, the controls `u_0 .. u_{N-1}`
/// and, per stage, the multipliers of the coupling rows the agent owns ([`Section`]s).
///
/// The same type serves both directions: an agent fills its own prediction for publishing
/// ([`super::LocalProblem::write_prediction`]); a receiver keeps one per neighbour, with the
/// sections it needs from that neighbour, filled by [`Prediction::receive`] (or by the
/// exchange layer's decoder) and read by the local problem at any absolute time through the
/// `sample_*` methods. All buffers are sized at construction; nothing here allocates after it.
#[derive(Clone, Debug, PartialEq)]
pub struct Prediction {
    stamp: f64,
    dtau: f64,
    stages: usize,
    nx: usize,
    nu: usize,
    nm: usize,
    x: Vec<f64>,
    u: Vec<f64>,
    m: Vec<f64>,
    sections: Vec<Section>,
    /// Number of values received since construction (0: only the initial hold).
    received: u64,
}

/// Why [`Prediction::receive`] or [`Prediction::set`] refused its input. The prediction is
/// unchanged.
#[derive(Clone, Debug, PartialEq)]
pub enum PredictionError {
    /// States, controls or stage count differ from what the receiver expects.
    Dimensions {
        /// Which quantity.
        what: &'static str,
        /// Expected value.
        expected: usize,
        /// Value found.
        found: usize,
    },
    /// A multiplier section the receiver needs is absent.
    MissingSection(String),
    /// A NaN or an infinity (stamp, `dtau`, or a value).
    NonFinite(&'static str),
    /// `dtau` negative.
    NegativeInterval,
}

impl fmt::Display for PredictionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Dimensions {
                what,
                expected,
                found,
            } => write!(f, "{what}: {found}, expected {expected}"),
            Self::MissingSection(k) => write!(f, "no multipliers for coupling `{k}`"),
            Self::NonFinite(what) => write!(f, "non-finite {what}"),
            Self::NegativeInterval => f.write_str("negative stage interval"),
        }
    }
}

impl std::error::Error for PredictionError {}

/// Position on a grid of `stages` intervals of length `dtau` starting at `stamp`: `(l, frac)`
/// with `l + frac` the fractional node index clamped to `[0, stages]`. Within a relative
/// `1e-9` of a node the position snaps to it, so that a receiver on the sender's grid reads
/// exactly the sender's nodes and stages (piecewise-constant controls would otherwise pick
/// the previous stage when `t + l dtau` rounds below the node).
#[inline]
fn position(stamp: f64, dtau: f64, stages: usize, t: f64) -> (usize, f64) {
    let n = stages as f64;
    let s = (t - stamp) / dtau;
    // dtau = 0 (a horizon still at zero length) or a NaN time: every node is the last.
    if s.is_nan() || s <= 0.0 {
        return if dtau > 0.0 { (0, 0.0) } else { (stages, 0.0) };
    }
    if s >= n {
        return (stages, 0.0);
    }
    let r = s.round();
    if (s - r).abs() <= 1e-9 * r.max(1.0) {
        return (r as usize, 0.0);
    }
    let l = s.floor();
    (l as usize, s - l)
}

/// Relaxation factors of [`Prediction::receive_relaxed`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Relaxation {
    /// Weight of the received states and controls.
    pub states: f64,
    /// Weight of the received multipliers.
    pub multipliers: f64,
}

impl Relaxation {
    /// The received values as they are (plain Jacobi).
    pub const NONE: Relaxation = Relaxation {
        states: 1.0,
        multipliers: 1.0,
    };
}

impl Prediction {
    /// A prediction of `stages` stages with `nx` states and `nu` controls per node and the
    /// multiplier `sections` (widths summed per stage), held at zero until the first value.
    pub fn new(nx: usize, nu: usize, stages: usize, sections: Vec<Section>) -> Self {
        let nm = sections
            .iter()
            .map(|s| s.offset + s.width)
            .max()
            .unwrap_or(0);
        Self {
            stamp: 0.0,
            dtau: 0.0,
            stages,
            nx,
            nu,
            nm,
            x: vec![0.0; (stages + 1) * nx],
            u: vec![0.0; stages * nu],
            m: vec![0.0; stages * nm],
            sections,
            received: 0,
        }
    }

    /// Stamp `t0` of node 0 (sender's clock).
    pub fn stamp(&self) -> f64 {
        self.stamp
    }
    /// Stage interval.
    pub fn dtau(&self) -> f64 {
        self.dtau
    }
    /// Number of stages `N`.
    pub fn stages(&self) -> usize {
        self.stages
    }
    /// States per node.
    pub fn nx(&self) -> usize {
        self.nx
    }
    /// Controls per stage.
    pub fn nu(&self) -> usize {
        self.nu
    }
    /// Multiplier entries per stage.
    pub fn nm(&self) -> usize {
        self.nm
    }
    /// The multiplier sections.
    pub fn sections(&self) -> &[Section] {
        &self.sections
    }
    /// States `x_0 .. x_N`, node after node.
    pub fn states(&self) -> &[f64] {
        &self.x
    }
    /// Controls `u_0 .. u_{N-1}`, stage after stage.
    pub fn controls(&self) -> &[f64] {
        &self.u
    }
    /// Multipliers, `nm` per stage.
    pub fn multipliers(&self) -> &[f64] {
        &self.m
    }
    /// Values received (or set) since construction.
    pub fn received(&self) -> u64 {
        self.received
    }

    /// Mutable buffers for a writer that fills them in place (the agent publishing its own
    /// prediction, a decoder); call [`Prediction::commit`] afterwards.
    pub fn buffers_mut(&mut self) -> (&mut [f64], &mut [f64], &mut [f64]) {
        (&mut self.x, &mut self.u, &mut self.m)
    }

    /// Sets stamp and interval after the buffers were written in place.
    pub fn commit(&mut self, stamp: f64, dtau: f64) {
        self.stamp = stamp;
        self.dtau = dtau;
        self.received += 1;
    }

    /// Copies a whole prediction given as slices (lengths as announced, finite values), or
    /// refuses it without a change.
    pub fn set(
        &mut self,
        stamp: f64,
        dtau: f64,
        x: &[f64],
        u: &[f64],
        m: &[f64],
    ) -> Result<(), PredictionError> {
        check_grid(stamp, dtau)?;
        for (what, got, want) in [
            ("states", x.len(), self.x.len()),
            ("controls", u.len(), self.u.len()),
            ("multipliers", m.len(), self.m.len()),
        ] {
            if got != want {
                return Err(PredictionError::Dimensions {
                    what,
                    expected: want,
                    found: got,
                });
            }
        }
        check_finite(x, u, m)?;
        self.x.copy_from_slice(x);
        self.u.copy_from_slice(u);
        self.m.copy_from_slice(m);
        self.commit(stamp, dtau);
        Ok(())
    }

    /// Takes the sender's prediction `from`: its states and controls, and from its sections
    /// the columns of every section this prediction lists (matched by key). Everything is
    /// checked first (dimensions, every needed section present with the right width, finite
    /// values); on an error nothing changes.
    pub fn receive(&mut self, from: &Prediction) -> Result<(), PredictionError> {
        self.receive_relaxed(from, Relaxation::NONE)
    }

    /// [`Prediction::receive`] with relaxation: every state and control becomes
    /// `old + theta.states (received - old)`, every multiplier
    /// `old + theta.multipliers (received - old)` (1: the received values exactly); the stamp
    /// and interval are the received ones. The remedy for a Jacobi exchange that oscillates on
    /// a strongly coupled problem; meaningful between predictions on the same grid (the
    /// fixed-time iteration).
    pub fn receive_relaxed(
        &mut self,
        from: &Prediction,
        theta: Relaxation,
    ) -> Result<(), PredictionError> {
        check_grid(from.stamp, from.dtau)?;
        for (what, got, want) in [
            ("states per node", from.nx, self.nx),
            ("controls per stage", from.nu, self.nu),
            ("stages", from.stages, self.stages),
        ] {
            if got != want {
                return Err(PredictionError::Dimensions {
                    what,
                    expected: want,
                    found: got,
                });
            }
        }
        for s in &self.sections {
            let theirs = from
                .sections
                .iter()
                .find(|f| f.key == s.key)
                .ok_or_else(|| PredictionError::MissingSection(s.key.clone()))?;
            if theirs.width != s.width {
                return Err(PredictionError::Dimensions {
                    what: "multipliers of a coupling",
                    expected: s.width,
                    found: theirs.width,
                });
            }
        }
        check_finite(&from.x, &from.u, &from.m)?;
        if !(theta.states.is_finite() && theta.multipliers.is_finite()) {
            return Err(PredictionError::NonFinite("relaxation factor"));
        }
        let take = |dst: &mut [f64], src: &[f64], theta: f64| {
            if theta == 1.0 {
                dst.copy_from_slice(src);
            } else {
                for (d, s) in dst.iter_mut().zip(src) {
                    *d += theta * (s - *d);
                }
            }
        };
        take(&mut self.x, &from.x, theta.states);
        take(&mut self.u, &from.u, theta.states);
        for s in &self.sections {
            let Some(theirs) = from.sections.iter().find(|f| f.key == s.key) else {
                continue;
            };
            for l in 0..self.stages {
                let src = &from.m[l * from.nm + theirs.offset..][..s.width];
                let dst = &mut self.m[l * self.nm + s.offset..][..s.width];
                take(dst, src, theta.multipliers);
            }
        }
        self.commit(from.stamp, from.dtau);
        Ok(())
    }

    /// Replaces the prediction by a constant one: every node, stage and multiplier held at
    /// its value at absolute time `t` (a neighbour that went silent is treated as standing
    /// where it was last predicted to be). The stamp becomes `t`.
    pub fn hold_at(&mut self, t: f64) {
        let (l, frac) = position(self.stamp, self.dtau, self.stages, t);
        let nx = self.nx;
        for k in 0..nx {
            let v = self.node_value(l, frac, k);
            for node in 0..=self.stages {
                self.x[node * nx + k] = v;
            }
        }
        let (stages, s) = (self.stages, l.min(self.stages.saturating_sub(1)));
        for (buf, w) in [(&mut self.u, self.nu), (&mut self.m, self.nm)] {
            if stages == 0 {
                continue;
            }
            for k in 0..w {
                let v = buf[s * w + k];
                for st in 0..stages {
                    buf[st * w + k] = v;
                }
            }
        }
        self.stamp = t;
    }

    /// Sets a constant prediction: states `x` at every node, controls `u` at every stage,
    /// multipliers zero (the initial assumption about a neighbour before it has sent anything).
    pub fn stationary(&mut self, t: f64, x: &[f64], u: &[f64]) -> Result<(), PredictionError> {
        if x.len() != self.nx || u.len() != self.nu {
            return Err(PredictionError::Dimensions {
                what: "stationary states or controls",
                expected: self.nx + self.nu,
                found: x.len() + u.len(),
            });
        }
        check_finite(x, u, &[])?;
        if !t.is_finite() {
            return Err(PredictionError::NonFinite("stamp"));
        }
        for node in self.x.chunks_exact_mut(self.nx.max(1)) {
            node.copy_from_slice(&x[..node.len()]);
        }
        if self.nu > 0 {
            for st in self.u.chunks_exact_mut(self.nu) {
                st.copy_from_slice(u);
            }
        }
        self.m.fill(0.0);
        self.stamp = t;
        self.dtau = 0.0;
        Ok(())
    }

    #[inline]
    fn node_value(&self, l: usize, frac: f64, k: usize) -> f64 {
        let a = self.x[l * self.nx + k];
        if frac == 0.0 {
            a
        } else {
            let b = self.x[(l + 1) * self.nx + k];
            a + frac * (b - a)
        }
    }

    /// States at absolute time `t` (receiver's clock, assumed synchronised): linear between
    /// the sender's nodes, the first node before the stamp, the last beyond the horizon.
    /// Writes `out.len().min(nx)` entries.
    #[inline]
    pub fn sample_states(&self, t: f64, out: &mut [f64]) {
        self.sample_states_at(self.locate(t), out);
    }

    /// Stage index whose piecewise-constant controls and multipliers hold at `t` (the last
    /// stage beyond the horizon), or `None` without stages.
    #[inline]
    pub fn stage_at(&self, t: f64) -> Option<usize> {
        self.locate(t).stage(self.stages)
    }

    /// Controls at `t`, piecewise constant (zeros without stages).
    #[inline]
    pub fn sample_controls(&self, t: f64, out: &mut [f64]) {
        self.sample_controls_at(self.locate(t), out);
    }

    /// Columns `offset..offset + out.len()` of the multipliers at `t`, piecewise constant.
    #[inline]
    pub fn sample_multipliers(&self, t: f64, offset: usize, out: &mut [f64]) {
        self.sample_multipliers_at(self.locate(t), offset, out);
    }

    /// Where `t` falls on this prediction's grid (what the samplers compute first).
    #[inline]
    pub(crate) fn locate(&self, t: f64) -> GridPosition {
        let (node, frac) = position(self.stamp, self.dtau, self.stages, t);
        GridPosition { node, frac }
    }

    /// The grid [`Prediction::locate`] reads, bit for bit: predictions with equal keys place
    /// every time at the same [`GridPosition`].
    #[inline]
    pub(crate) fn grid_key(&self) -> GridKey {
        (self.stamp.to_bits(), self.dtau.to_bits(), self.stages)
    }

    /// [`Prediction::sample_states`] at a located time.
    #[inline]
    pub(crate) fn sample_states_at(&self, at: GridPosition, out: &mut [f64]) {
        // Node slices and one pass each (the per-entry `node_value` indexes and branches per
        // value: this runs for every neighbour at every sampled time).
        let nx = self.nx;
        let n = out.len().min(nx);
        let Some(a) = self.x.get(at.node * nx..at.node * nx + n) else {
            return;
        };
        if at.frac == 0.0 {
            out[..n].copy_from_slice(a);
        } else if let Some(b) = self.x.get((at.node + 1) * nx..(at.node + 1) * nx + n) {
            for ((o, &a), &b) in out.iter_mut().zip(a).zip(b) {
                *o = a + at.frac * (b - a);
            }
        }
    }

    /// [`Prediction::sample_controls`] at a located time.
    #[inline]
    pub(crate) fn sample_controls_at(&self, at: GridPosition, out: &mut [f64]) {
        match at.stage(self.stages) {
            Some(s) => {
                for (o, v) in out.iter_mut().zip(&self.u[s * self.nu..(s + 1) * self.nu]) {
                    *o = *v;
                }
            }
            None => out.fill(0.0),
        }
    }

    /// [`Prediction::sample_multipliers`] at a located time.
    #[inline]
    pub(crate) fn sample_multipliers_at(&self, at: GridPosition, offset: usize, out: &mut [f64]) {
        match at.stage(self.stages) {
            Some(s) => {
                let row = &self.m[s * self.nm..(s + 1) * self.nm];
                for (o, v) in out.iter_mut().zip(row.iter().skip(offset)) {
                    *o = *v;
                }
            }
            None => out.fill(0.0),
        }
    }
}

/// A time's place on a prediction's grid: node `node` and the fraction towards the next.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct GridPosition {
    node: usize,
    frac: f64,
}

impl GridPosition {
    /// The stage whose piecewise-constant values hold here (the last beyond the horizon), or
    /// `None` without stages.
    #[inline]
    fn stage(self, stages: usize) -> Option<usize> {
        (stages > 0).then(|| self.node.min(stages - 1))
    }
}

/// Stamp and interval bits and stage count of a prediction's grid ([`Prediction::grid_key`]).
pub(crate) type GridKey = (u64, u64, usize);

fn check_grid(stamp: f64, dtau: f64) -> Result<(), PredictionError> {
    if !stamp.is_finite() {
        return Err(PredictionError::NonFinite("stamp"));
    }
    if !dtau.is_finite() {
        return Err(PredictionError::NonFinite("stage interval"));
    }
    if dtau < 0.0 {
        return Err(PredictionError::NegativeInterval);
    }
    Ok(())
}

fn check_finite(x: &[f64], u: &[f64], m: &[f64]) -> Result<(), PredictionError> {
    for (what, v) in [("state", x), ("control", u), ("multiplier", m)] {
        if !v.iter().all(|e| e.is_finite()) {
            return Err(PredictionError::NonFinite(what));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp() -> Prediction {
        // 2 states, 1 control, 3 stages of 0.5 s from t = 10.
        let mut p = Prediction::new(
            2,
            1,
            3,
            vec![Section {
                key: "c".into(),
                offset: 0,
                width: 1,
            }],
        );
        let x = [0.0, 0.0, 1.0, 10.0, 2.0, 20.0, 3.0, 30.0];
        p.set(10.0, 0.5, &x, &[5.0, 6.0, 7.0], &[-1.0, -2.0, -3.0])
            .unwrap();
        p
    }

    #[test]
    fn same_grid_is_the_identity() {
        let p = ramp();
        let mut x = [0.0; 2];
        let mut u = [0.0; 1];
        let mut m = [0.0; 1];
        for l in 0..3 {
            let t = 10.0 + l as f64 * 0.5;
            p.sample_states(t, &mut x);
            p.sample_controls(t, &mut u);
            p.sample_multipliers(t, 0, &mut m);
            assert_eq!(x, [l as f64, 10.0 * l as f64]);
            assert_eq!(u[0], 5.0 + l as f64);
            assert_eq!(m[0], -1.0 - l as f64);
        }
        // Node times computed as t0 + l * dtau with an awkward t0 still hit the nodes.
        let mut q = ramp();
        let t0 = 0.1 + 0.2;
        q.set(
            t0,
            0.1,
            q.states().to_vec().as_slice(),
            &[5.0, 6.0, 7.0],
            &[1.0, 2.0, 3.0],
        )
        .unwrap();
        for l in 0..3 {
            q.sample_controls(t0 + l as f64 * 0.1, &mut u);
            assert_eq!(u[0], 5.0 + l as f64, "stage {l}");
        }
    }

    #[test]
    fn between_nodes_linear_states_constant_controls_and_hold_outside() {
        let p = ramp();
        let mut x = [0.0; 2];
        let mut u = [0.0; 1];
        p.sample_states(10.25, &mut x);
        assert!((x[0] - 0.5).abs() < 1e-15 && (x[1] - 5.0).abs() < 1e-14);
        p.sample_controls(10.49, &mut u);
        assert_eq!(u[0], 5.0);
        p.sample_controls(10.51, &mut u);
        assert_eq!(u[0], 6.0);
        // Beyond the horizon: the last node and the last stage.
        p.sample_states(20.0, &mut x);
        assert_eq!(x, [3.0, 30.0]);
        p.sample_controls(20.0, &mut u);
        assert_eq!(u[0], 7.0);
        // Before the stamp (a sender's clock ahead of ours): the first.
        p.sample_states(9.0, &mut x);
        assert_eq!(x, [0.0, 0.0]);
        p.sample_controls(9.0, &mut u);
        assert_eq!(u[0], 5.0);
    }

    #[test]
    fn hold_freezes_the_value_at_that_time() {
        let mut p = ramp();
        p.hold_at(10.75);
        let mut x = [0.0; 2];
        let mut u = [0.0; 1];
        for t in [0.0, 10.75, 11.0, 100.0] {
            p.sample_states(t, &mut x);
            p.sample_controls(t, &mut u);
            assert!((x[0] - 1.5).abs() < 1e-15 && (x[1] - 15.0).abs() < 1e-14);
            assert_eq!(u[0], 6.0);
        }
    }

    #[test]
    fn refused_input_changes_nothing() {
        let mut p = ramp();
        let before = p.clone();
        let x = [0.0; 8];
        assert!(p.set(f64::NAN, 0.5, &x, &[0.0; 3], &[0.0; 3]).is_err());
        assert!(p.set(0.0, -0.5, &x, &[0.0; 3], &[0.0; 3]).is_err());
        assert!(p.set(0.0, 0.5, &x[..6], &[0.0; 3], &[0.0; 3]).is_err());
        let mut bad = x;
        bad[3] = f64::INFINITY;
        assert!(p.set(0.0, 0.5, &bad, &[0.0; 3], &[0.0; 3]).is_err());
        // A sender without the needed section, or of another stage count.
        let other = Prediction::new(2, 1, 3, vec![]);
        assert_eq!(
            p.receive(&other),
            Err(PredictionError::MissingSection("c".into()))
        );
        let longer = Prediction::new(2, 1, 4, before.sections.clone());
        assert!(matches!(
            p.receive(&longer),
            Err(PredictionError::Dimensions { what: "stages", .. })
        ));
        assert_eq!(p, before);
    }

    #[test]
    fn receive_picks_the_sections_by_key() {
        let mut sender = Prediction::new(
            1,
            0,
            2,
            vec![
                Section {
                    key: "a".into(),
                    offset: 0,
                    width: 2,
                },
                Section {
                    key: "b".into(),
                    offset: 2,
                    width: 1,
                },
            ],
        );
        sender
            .set(
                0.0,
                1.0,
                &[0.0, 1.0, 2.0],
                &[],
                &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
            )
            .unwrap();
        let mut me = Prediction::new(
            1,
            0,
            2,
            vec![Section {
                key: "b".into(),
                offset: 0,
                width: 1,
            }],
        );
        me.receive(&sender).unwrap();
        assert_eq!(me.multipliers(), &[3.0, 6.0]);
        assert_eq!(me.states(), &[0.0, 1.0, 2.0]);
    }
}
