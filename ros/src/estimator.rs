//! Vehicle states from pose measurements (thesis §3.7.1, (3.46)-(3.48)).
//!
//! A motion-capture system gives the pose only; the hover models also need the velocities in
//! the vehicle frame V1. Per accepted pose `k`:
//!
//! 1. (3.46) the difference quotient of the global position and yaw over the stamps,
//!    `(p[k] - p[k-1]) / (t[k] - t[k-1])` (the yaw difference wrapped to `(-pi, pi]`, so a
//!    turn through +-pi is a small step, not 2 pi);
//! 2. (3.47) the moving average of the last `N` quotients (thesis: `N = 10`);
//! 3. (3.48) the averaged global velocity rotated into V1 by the current yaw,
//!    `v_V1 = R(yaw[k])^T v_G`; `vz` and the yaw rate are unchanged.
//!
//! Choices where the thesis is silent: the intervals come from the message stamps in exact
//! nanoseconds ([`Stamp`]); a stamp not after the last accepted one is rejected (out of
//! order or duplicate, the quotient would be meaningless), as is a non-finite pose or a
//! quaternion of (near) zero norm; after [`EstimatorConfig::resync_after`] rejections for
//! order in a row the estimator restarts from the new stream (a restarted publisher, or one
//! bogus future stamp, must not lock the agent out for good); a gap longer than
//! [`EstimatorConfig::max_gap`] empties the average (a quotient over a gap is no velocity);
//! before the first quotient the velocities are zero. With odometry the measured twist
//! (vehicle frame, REP 105 `child_frame_id`) replaces the estimate.
//!
//! The yaw is also given unwrapped (continuous through +-pi), which models with a yaw state
//! (HMY, RHMY) need; models with a direction vector use `(cos yaw, sin yaw)`.

use core::f64::consts::{PI, TAU};
use core::fmt;

use crate::stamp::Stamp;

/// Names of the entries of [`VehicleState::to_array`], matched against model state names.
pub const STATE_NAMES: [&str; 10] = ["x", "y", "z", "yaw", "ox", "oy", "vx", "vy", "vz", "wyaw"];

/// Longest moving-average window.
pub const MAX_WINDOW: usize = 64;

/// Estimator parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EstimatorConfig {
    /// Moving-average window `N` of (3.47), `1..=MAX_WINDOW` (thesis: 10).
    pub window: usize,
    /// Longest stamp interval (s) over which a difference quotient is still taken.
    pub max_gap: f64,
    /// Consecutive out-of-order rejections after which the estimator restarts.
    pub resync_after: u32,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        Self {
            window: 10,
            max_gap: 0.5,
            resync_after: 10,
        }
    }
}

/// A measured pose: stamp, global position, orientation quaternion `(x, y, z, w)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseSample {
    /// Header stamp.
    pub stamp: Stamp,
    /// Global position `(x, y, z)` (m).
    pub position: [f64; 3],
    /// Orientation quaternion `(x, y, z, w)`, need not be normalised.
    pub orientation: [f64; 4],
}

/// The estimated vehicle state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct VehicleState {
    /// Stamp of the pose it was estimated from.
    pub stamp: Stamp,
    /// Global position (m).
    pub position: [f64; 3],
    /// Yaw (rad), unwrapped (continuous over the stream).
    pub yaw: f64,
    /// Velocities in the vehicle frame V1 `(vx, vy, vz)` (m/s).
    pub velocity: [f64; 3],
    /// Yaw rate (rad/s).
    pub yaw_rate: f64,
}

impl VehicleState {
    /// `[x, y, z, yaw, ox, oy, vx, vy, vz, wyaw]`, see [`STATE_NAMES`].
    pub fn to_array(&self) -> [f64; 10] {
        let [x, y, z] = self.position;
        let [vx, vy, vz] = self.velocity;
        let (s, c) = self.yaw.sin_cos();
        [x, y, z, self.yaw, c, s, vx, vy, vz, self.yaw_rate]
    }
}

/// Why a pose was not used.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Rejected {
    /// A position, quaternion or twist entry is NaN or infinite.
    NonFinite,
    /// The orientation quaternion has (near) zero norm.
    BadQuaternion,
    /// The stamp is zero (the publisher set none).
    Unstamped,
    /// The stamp's nanoseconds are `>= 1e9`.
    InvalidStamp,
    /// The stamp is not after the last accepted one.
    OutOfOrder {
        /// Stamp of the rejected pose.
        stamp: Stamp,
        /// Stamp of the last accepted pose.
        last: Stamp,
    },
}

impl fmt::Display for Rejected {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NonFinite => f.write_str("non-finite pose or twist"),
            Self::BadQuaternion => f.write_str("orientation quaternion of zero norm"),
            Self::Unstamped => f.write_str("zero stamp (set header.stamp)"),
            Self::InvalidStamp => f.write_str("stamp nanoseconds >= 1e9"),
            Self::OutOfOrder { stamp, last } => {
                write!(f, "stamp {stamp} not after the last accepted {last}")
            }
        }
    }
}

/// Yaw of a quaternion `(x, y, z, w)` (rotation about z of the ZYX Euler angles), or `None`
/// for a (near) zero or non-finite one.
pub fn yaw_of(q: [f64; 4]) -> Option<f64> {
    let [x, y, z, w] = q;
    let n2 = x * x + y * y + z * z + w * w;
    if !(n2.is_finite() && n2 > 1e-12) {
        return None;
    }
    // The atan2 form is invariant to the quaternion's scale, so no normalisation is needed.
    Some((2.0 * (w * z + x * y)).atan2(w * w + x * x - y * y - z * z))
}

/// The quaternion `(x, y, z, w)` of a pure yaw rotation.
pub fn quaternion_of_yaw(yaw: f64) -> [f64; 4] {
    let (s, c) = (0.5 * yaw).sin_cos();
    [0.0, 0.0, s, c]
}

/// `a` wrapped to `(-pi, pi]`.
pub fn wrap_angle(a: f64) -> f64 {
    let w = a - TAU * (a / TAU).round();
    if w <= -PI { w + TAU } else { w }
}

/// What an accepted pose gave.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// The vehicle state.
    pub state: VehicleState,
    /// The estimator restarted on this pose (after repeated out-of-order stamps).
    pub resynced: bool,
}

#[derive(Clone, Copy, Debug)]
struct Last {
    stamp: Stamp,
    position: [f64; 3],
    yaw_wrapped: f64,
}

/// The estimator of one agent (fixed memory, no allocation after [`VelocityEstimator::new`]).
#[derive(Clone, Debug)]
pub struct VelocityEstimator {
    config: EstimatorConfig,
    last: Option<Last>,
    yaw: f64,
    /// Global-frame quotients `(vx, vy, vz, yaw rate)`, a ring of `config.window` entries.
    ring: [[f64; 4]; MAX_WINDOW],
    len: usize,
    head: usize,
    out_of_order: u32,
}

impl Default for VelocityEstimator {
    /// The thesis's estimator: `N = 10` ([`EstimatorConfig::default`]).
    fn default() -> Self {
        Self::new(EstimatorConfig::default()).expect("the default configuration is valid")
    }
}

impl VelocityEstimator {
    /// An estimator; `None` if the window is not in `1..=MAX_WINDOW`, `max_gap` not positive
    /// or `resync_after` zero.
    pub fn new(config: EstimatorConfig) -> Option<Self> {
        let ok = (1..=MAX_WINDOW).contains(&config.window)
            && config.max_gap > 0.0
            && config.resync_after > 0;
        ok.then_some(Self {
            config,
            last: None,
            yaw: 0.0,
            ring: [[0.0; 4]; MAX_WINDOW],
            len: 0,
            head: 0,
            out_of_order: 0,
        })
    }

    /// Forgets the stream: the next pose starts afresh.
    pub fn reset(&mut self) {
        self.last = None;
        self.len = 0;
        self.head = 0;
        self.out_of_order = 0;
    }

    /// Uses one pose; `twist` (vehicle frame `vx, vy, vz, yaw rate`, from odometry) replaces
    /// the estimated velocities. A rejected pose leaves the estimator as it was (except for
    /// the count of out-of-order stamps in a row).
    pub fn update(
        &mut self,
        pose: &PoseSample,
        twist: Option<[f64; 4]>,
    ) -> Result<Estimate, Rejected> {
        let finite = pose
            .position
            .iter()
            .chain(&pose.orientation)
            .all(|v| v.is_finite())
            && twist.is_none_or(|t| t.iter().all(|v| v.is_finite()));
        if !finite {
            return Err(Rejected::NonFinite);
        }
        let yaw = yaw_of(pose.orientation).ok_or(Rejected::BadQuaternion)?;
        if pose.stamp.is_zero() {
            return Err(Rejected::Unstamped);
        }
        let mut resynced = false;
        if let Some(last) = self.last
            && pose.stamp <= last.stamp
        {
            self.out_of_order += 1;
            if self.out_of_order < self.config.resync_after {
                return Err(Rejected::OutOfOrder {
                    stamp: pose.stamp,
                    last: last.stamp,
                });
            }
            self.reset();
            resynced = true;
        }
        self.out_of_order = 0;
        match self.last {
            None => self.yaw = yaw,
            Some(last) => {
                let dt = pose.stamp.seconds_since(last.stamp);
                let dyaw = wrap_angle(yaw - last.yaw_wrapped);
                self.yaw += dyaw;
                if dt > self.config.max_gap {
                    self.len = 0;
                } else {
                    let p = pose.position;
                    let q = last.position;
                    self.push([
                        (p[0] - q[0]) / dt,
                        (p[1] - q[1]) / dt,
                        (p[2] - q[2]) / dt,
                        dyaw / dt,
                    ]);
                }
            }
        }
        self.last = Some(Last {
            stamp: pose.stamp,
            position: pose.position,
            yaw_wrapped: yaw,
        });
        let [vx, vy, vz, wyaw] = match twist {
            Some(t) => t,
            None => {
                let g = self.mean();
                // (3.48): global to V1 is R(yaw)^T.
                let (s, c) = yaw.sin_cos();
                [c * g[0] + s * g[1], -s * g[0] + c * g[1], g[2], g[3]]
            }
        };
        Ok(Estimate {
            state: VehicleState {
                stamp: pose.stamp,
                position: pose.position,
                yaw: self.yaw,
                velocity: [vx, vy, vz],
                yaw_rate: wyaw,
            },
            resynced,
        })
    }

    fn push(&mut self, q: [f64; 4]) {
        let n = self.config.window;
        self.ring[self.head] = q;
        self.head = (self.head + 1) % n;
        self.len = (self.len + 1).min(n);
    }

    /// (3.47) over the quotients held (zero before the first).
    fn mean(&self) -> [f64; 4] {
        if self.len == 0 {
            return [0.0; 4];
        }
        let n = self.config.window;
        let mut s = [0.0; 4];
        // The `len` newest entries, ending just before `head`.
        for k in 0..self.len {
            let q = &self.ring[(self.head + n - 1 - k) % n];
            for (a, b) in s.iter_mut().zip(q) {
                *a += b;
            }
        }
        s.map(|v| v / self.len as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(t_ns: i64, p: [f64; 3], yaw: f64) -> PoseSample {
        PoseSample {
            stamp: Stamp::from_nanos(t_ns),
            position: p,
            orientation: quaternion_of_yaw(yaw),
        }
    }

    fn estimator(window: usize) -> VelocityEstimator {
        VelocityEstimator::new(EstimatorConfig {
            window,
            ..EstimatorConfig::default()
        })
        .unwrap()
    }

    const T0: i64 = 1_700_000_000_000_000_000;

    #[test]
    fn yaw_of_a_quaternion_and_back() {
        for yaw in [-3.0, -1.0, 0.0, 0.5, 3.1] {
            let q = quaternion_of_yaw(yaw);
            assert!((yaw_of(q).unwrap() - yaw).abs() < 1e-12);
            // Scale-invariant.
            assert!((yaw_of(q.map(|v| 3.0 * v)).unwrap() - yaw).abs() < 1e-12);
        }
        assert_eq!(yaw_of([0.0; 4]), None);
        assert_eq!(yaw_of([f64::NAN, 0.0, 0.0, 1.0]), None);
    }

    #[test]
    fn wrap_angle_lands_in_minus_pi_to_pi() {
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-0.5 - 4.0 * PI) + 0.5).abs() < 1e-12);
    }

    #[test]
    fn constant_global_velocity_is_rotated_into_the_vehicle_frame() {
        // Flying along global +y at 0.8 m/s with yaw pi/2: forward in V1.
        let mut e = estimator(10);
        let yaw = core::f64::consts::FRAC_PI_2;
        let mut last = None;
        for k in 0..30 {
            let t = k as f64 / 240.0;
            let s = pose(T0 + (t * 1e9) as i64, [1.0, 0.8 * t, 1.5 + 0.1 * t], yaw);
            last = Some(e.update(&s, None).unwrap().state);
        }
        let st = last.unwrap();
        assert!((st.velocity[0] - 0.8).abs() < 1e-5, "{st:?}");
        assert!(st.velocity[1].abs() < 1e-5);
        assert!((st.velocity[2] - 0.1).abs() < 1e-5);
        assert!(st.yaw_rate.abs() < 1e-9);
        let a = st.to_array();
        assert!((a[4]).abs() < 1e-12 && (a[5] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn the_average_runs_over_the_last_n_quotients() {
        let mut e = estimator(4);
        let mut x = 0.0;
        let mut t = T0;
        e.update(&pose(t, [x, 0.0, 0.0], 0.0), None).unwrap();
        // Quotients 1, 2, ..., 6 m/s at 10 ms intervals.
        let mut out = Vec::new();
        for v in 1..=6 {
            t += 10_000_000;
            x += v as f64 * 0.01;
            out.push(
                e.update(&pose(t, [x, 0.0, 0.0], 0.0), None)
                    .unwrap()
                    .state
                    .velocity[0],
            );
        }
        let expect = [1.0, 1.5, 2.0, 2.5, 3.5, 4.5];
        for (a, b) in out.iter().zip(expect) {
            assert!((a - b).abs() < 1e-9, "{out:?}");
        }
    }

    #[test]
    fn yaw_rate_through_plus_minus_pi_and_unwrapped_yaw() {
        let mut e = estimator(1);
        let w = 2.0; // rad/s
        let mut st = None;
        for k in 0..200 {
            let t = k as f64 * 0.01;
            let yaw = wrap_angle(3.0 + w * t);
            st = Some(
                e.update(&pose(T0 + k * 10_000_000, [0.0; 3], yaw), None)
                    .unwrap(),
            );
            assert!((st.unwrap().state.yaw_rate - if k == 0 { 0.0 } else { w }).abs() < 1e-6);
        }
        // Unwrapped: 3 + 2 * 1.99, past pi without a jump.
        assert!((st.unwrap().state.yaw - (3.0 + w * 1.99)).abs() < 1e-6);
    }

    #[test]
    fn out_of_order_duplicate_and_bad_poses_are_rejected_and_change_nothing() {
        let mut e = estimator(10);
        e.update(&pose(T0, [0.0; 3], 0.0), None).unwrap();
        let a = e
            .update(&pose(T0 + 10_000_000, [0.01, 0.0, 0.0], 0.0), None)
            .unwrap();
        assert!(matches!(
            e.update(&pose(T0 + 5_000_000, [5.0, 0.0, 0.0], 0.0), None),
            Err(Rejected::OutOfOrder { .. })
        ));
        assert!(matches!(
            e.update(&pose(T0 + 10_000_000, [5.0, 0.0, 0.0], 0.0), None),
            Err(Rejected::OutOfOrder { .. })
        ));
        let mut nan = pose(T0 + 20_000_000, [f64::NAN, 0.0, 0.0], 0.0);
        assert_eq!(e.update(&nan, None), Err(Rejected::NonFinite));
        nan.position[0] = 0.0;
        nan.orientation = [0.0; 4];
        assert_eq!(e.update(&nan, None), Err(Rejected::BadQuaternion));
        assert_eq!(
            e.update(&pose(0, [0.0; 3], 0.0), None),
            Err(Rejected::Unstamped)
        );
        // The stream goes on as if nothing had come.
        let b = e
            .update(&pose(T0 + 20_000_000, [0.02, 0.0, 0.0], 0.0), None)
            .unwrap();
        assert!((a.state.velocity[0] - 1.0).abs() < 1e-9);
        assert!((b.state.velocity[0] - 1.0).abs() < 1e-9);
    }

    #[test]
    fn a_restarted_stream_is_taken_after_resync_after_rejections() {
        let mut e = VelocityEstimator::new(EstimatorConfig {
            resync_after: 3,
            ..EstimatorConfig::default()
        })
        .unwrap();
        e.update(&pose(T0, [0.0; 3], 0.0), None).unwrap();
        // A publisher restarted with an older clock.
        let old = 1_000_000_000;
        assert!(e.update(&pose(old, [1.0, 0.0, 0.0], 0.0), None).is_err());
        assert!(
            e.update(&pose(old + 10_000_000, [1.0, 0.0, 0.0], 0.0), None)
                .is_err()
        );
        let r = e
            .update(&pose(old + 20_000_000, [1.0, 0.0, 0.0], 0.0), None)
            .unwrap();
        assert!(r.resynced);
        assert_eq!(r.state.velocity, [0.0; 3]);
        let r = e
            .update(&pose(old + 30_000_000, [1.01, 0.0, 0.0], 0.0), None)
            .unwrap();
        assert!(!r.resynced);
        assert!((r.state.velocity[0] - 1.0).abs() < 1e-9);
    }

    #[test]
    fn a_gap_empties_the_average_and_odometry_twist_replaces_the_estimate() {
        let mut e = estimator(10);
        e.update(&pose(T0, [0.0; 3], 0.0), None).unwrap();
        e.update(&pose(T0 + 10_000_000, [0.01, 0.0, 0.0], 0.0), None)
            .unwrap();
        // 2 s later, 5 m further: no 2.5 m/s quotient.
        let r = e
            .update(&pose(T0 + 2_010_000_000, [5.01, 0.0, 0.0], 0.0), None)
            .unwrap();
        assert_eq!(r.state.velocity, [0.0; 3]);
        let tw = [0.3, -0.2, 0.1, 0.05];
        let r = e
            .update(&pose(T0 + 2_020_000_000, [5.0, 0.0, 0.0], 0.0), Some(tw))
            .unwrap();
        assert_eq!(r.state.velocity, [0.3, -0.2, 0.1]);
        assert_eq!(r.state.yaw_rate, 0.05);
        let bad = [f64::INFINITY, 0.0, 0.0, 0.0];
        let p = pose(T0 + 2_030_000_000, [5.0, 0.0, 0.0], 0.0);
        assert_eq!(e.update(&p, Some(bad)), Err(Rejected::NonFinite));
    }

    #[test]
    fn invalid_configurations_are_refused() {
        let c = EstimatorConfig::default();
        assert!(VelocityEstimator::new(EstimatorConfig { window: 0, ..c }).is_none());
        assert!(VelocityEstimator::new(EstimatorConfig { window: 65, ..c }).is_none());
        assert!(VelocityEstimator::new(EstimatorConfig { max_gap: 0.0, ..c }).is_none());
    }
}
