//! Measurement mappings: how a robot's pose (or odometry) messages become its agent's states,
//! and how a target pose becomes values by the same names.
//!
//! A mapping ([`Measure`]) names the values it produces ([`Measure::names`]); the controller
//! binds every state of the robot's agent to the value of the same name (a state no value
//! feeds is a set-up error that names it). One mapping is ready: the
//! [`VelocityEstimator`](crate::estimator::VelocityEstimator) (thesis (3.46)-(3.48)), which gives position, yaw, direction vector
//! and vehicle-frame velocities from poses alone, or takes the velocities from odometry.
//! [`MeasureExt::renamed`] gives its values the names of your model's states (a unicycle's
//! `theta` for `yaw`); for anything else implement [`Measure`].
//!
//! ```
//! use denmpc_ros::{Measure, MeasureExt, VelocityEstimator};
//!
//! let m = VelocityEstimator::default().renamed(&[("yaw", "theta"), ("vx", "v")]);
//! assert_eq!(m.names()[..4], ["x", "y", "z", "theta"]);
//! assert_eq!(m.names()[6], "v");
//! ```

use crate::estimator::{Rejected, wrap_angle};
use crate::stamp::Stamp;

/// Most values one mapping may produce (the size of an agent's measurement slot).
pub const MAX_VALUES: usize = 16;

/// A pose or odometry message as a mapping sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseInput {
    /// Header stamp.
    pub stamp: Stamp,
    /// Global position `(x, y, z)`.
    pub position: [f64; 3],
    /// Orientation quaternion `(x, y, z, w)`, not necessarily normalised.
    pub orientation: [f64; 4],
    /// Odometry only: the body twist `(linear x, y, z, angular x, y, z)` in the child frame.
    pub twist: Option<[f64; 6]>,
}

/// A target pose: position and yaw (the stamp of a target message is not used).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TargetPose {
    /// Global position.
    pub position: [f64; 3],
    /// Yaw (rad).
    pub yaw: f64,
}

/// How a robot's messages become values named after its agent's states.
///
/// [`Measure::measure`] runs on the I/O thread of the robot's subscription, once per message;
/// [`Measure::target`] and [`Measure::hold`] run in the control loop and must not allocate.
/// The control loop and the I/O thread each hold their own copy ([`Measure::boxed_clone`]).
pub trait Measure: Send {
    /// Names of the values, in the order [`Measure::measure`] writes them (at most
    /// [`MAX_VALUES`]); matched against the agent's state names.
    fn names(&self) -> Vec<String>;

    /// One message into `out` (`names().len()` values). A rejected message is reported and
    /// leaves the last measurement in place. `Ok(true)` says the mapping restarted its stream
    /// on this message (reported once).
    fn measure(&mut self, input: &PoseInput, out: &mut [f64]) -> Result<bool, Rejected>;

    /// A target pose as values by the same names (entries the pose does not determine, such
    /// as velocities, zero). `measured` is the latest measurement (`None` before the first),
    /// e.g. to choose the yaw nearest the measured one.
    fn target(&self, target: &TargetPose, measured: Option<&[f64]>, out: &mut [f64]);

    /// The pose to hold before the first target arrives, from the first measurement (`None`:
    /// keep the target parameter's default).
    fn hold(&self, measured: &[f64]) -> Option<TargetPose> {
        let _ = measured;
        None
    }

    /// A copy in its initial state, for another thread.
    fn boxed_clone(&self) -> Box<dyn Measure>;
}

/// Renaming for any [`Measure`].
pub trait MeasureExt: Measure + Sized + 'static {
    /// The same mapping with some values renamed: `(old, new)` pairs, e.g.
    /// `[("yaw", "theta")]`. A name not among [`Measure::names`] is ignored.
    fn renamed(self, pairs: &[(&str, &str)]) -> Renamed {
        let names = self
            .names()
            .into_iter()
            .map(|n| {
                pairs
                    .iter()
                    .find(|(old, _)| *old == n)
                    .map_or(n, |(_, new)| (*new).to_owned())
            })
            .collect();
        Renamed {
            inner: Box::new(self),
            names,
        }
    }
}

impl<M: Measure + Sized + 'static> MeasureExt for M {}

/// A mapping with renamed values ([`MeasureExt::renamed`]).
pub struct Renamed {
    inner: Box<dyn Measure>,
    names: Vec<String>,
}

impl core::fmt::Debug for Renamed {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Renamed")
            .field("names", &self.names)
            .finish_non_exhaustive()
    }
}

impl Measure for Renamed {
    fn names(&self) -> Vec<String> {
        self.names.clone()
    }
    fn measure(&mut self, input: &PoseInput, out: &mut [f64]) -> Result<bool, Rejected> {
        self.inner.measure(input, out)
    }
    fn target(&self, target: &TargetPose, measured: Option<&[f64]>, out: &mut [f64]) {
        self.inner.target(target, measured, out);
    }
    fn hold(&self, measured: &[f64]) -> Option<TargetPose> {
        self.inner.hold(measured)
    }
    fn boxed_clone(&self) -> Box<dyn Measure> {
        Box::new(Renamed {
            inner: self.inner.boxed_clone(),
            names: self.names.clone(),
        })
    }
}

/// The estimator's values, in [`crate::estimator::STATE_NAMES`] order:
/// `x, y, z, yaw, ox, oy, vx, vy, vz, wyaw`.
const YAW: usize = 3;

impl Measure for crate::estimator::VelocityEstimator {
    fn names(&self) -> Vec<String> {
        crate::estimator::STATE_NAMES
            .iter()
            .map(|s| (*s).to_owned())
            .collect()
    }

    fn measure(&mut self, input: &PoseInput, out: &mut [f64]) -> Result<bool, Rejected> {
        let sample = crate::estimator::PoseSample {
            stamp: input.stamp,
            position: input.position,
            orientation: input.orientation,
        };
        let twist = input.twist.map(|t| [t[0], t[1], t[2], t[5]]);
        let e = self.update(&sample, twist)?;
        for (o, v) in out.iter_mut().zip(e.state.to_array()) {
            *o = v;
        }
        Ok(e.resynced)
    }

    /// Position, the yaw nearest the measured (unwrapped) one (no full turn for a model whose
    /// yaw has wound up past +-pi), its direction vector, zero velocities.
    fn target(&self, target: &TargetPose, measured: Option<&[f64]>, out: &mut [f64]) {
        let yaw = match measured.and_then(|m| m.get(YAW)) {
            Some(&now) if now.is_finite() => now + wrap_angle(target.yaw - now),
            _ => target.yaw,
        };
        let (s, c) = yaw.sin_cos();
        let [x, y, z] = target.position;
        let values = [x, y, z, yaw, c, s, 0.0, 0.0, 0.0, 0.0];
        for (o, v) in out.iter_mut().zip(values) {
            *o = v;
        }
    }

    fn hold(&self, measured: &[f64]) -> Option<TargetPose> {
        match measured {
            [x, y, z, yaw, ..] => Some(TargetPose {
                position: [*x, *y, *z],
                yaw: *yaw,
            }),
            _ => None,
        }
    }

    fn boxed_clone(&self) -> Box<dyn Measure> {
        let mut c = self.clone();
        c.reset();
        Box::new(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimator::{VelocityEstimator, quaternion_of_yaw};

    fn input(t_ns: i64, x: f64, yaw: f64) -> PoseInput {
        PoseInput {
            stamp: Stamp::from_nanos(1_700_000_000_000_000_000 + t_ns),
            position: [x, 0.0, 1.0],
            orientation: quaternion_of_yaw(yaw),
            twist: None,
        }
    }

    #[test]
    fn the_estimator_as_a_mapping_measures_and_targets_by_name() {
        let mut m = VelocityEstimator::default().renamed(&[("yaw", "theta")]);
        assert_eq!(m.names().len(), 10);
        assert_eq!(m.names()[3], "theta");
        let mut out = [0.0; 10];
        m.measure(&input(0, 0.0, 3.0), &mut out).unwrap();
        // A turn through pi: the measured yaw is unwrapped past it.
        m.measure(&input(10_000_000, 0.01, -3.0), &mut out).unwrap();
        assert!((out[3] - (2.0 * core::f64::consts::PI - 3.0)).abs() < 1e-12);
        assert!((out[6] - 1.0 * (out[3]).cos()).abs() < 1e-9, "{out:?}");
        // A target at yaw -3 is taken near the measured 3.28, not a full turn away.
        let mut t = [f64::NAN; 10];
        let pose = TargetPose {
            position: [1.0, 2.0, 3.0],
            yaw: -3.0,
        };
        m.target(&pose, Some(&out), &mut t);
        assert_eq!(t[..3], [1.0, 2.0, 3.0]);
        assert!((t[3] - out[3]).abs() < 1e-12);
        assert_eq!(t[6..], [0.0; 4]);
        let held = m.hold(&out).unwrap();
        assert_eq!(held.position, [0.01, 0.0, 1.0]);
        // The copy starts afresh: its first pose gives zero velocity.
        let mut c = m.boxed_clone();
        c.measure(&input(20_000_000, 5.0, 0.0), &mut out).unwrap();
        assert_eq!(out[6..9], [0.0; 3]);
    }

    #[test]
    fn odometry_twist_replaces_the_estimate() {
        let mut m = VelocityEstimator::default();
        let mut out = [0.0; 10];
        let mut i = input(0, 0.0, 0.0);
        i.twist = Some([0.5, -0.1, 0.2, 9.0, 9.0, 0.3]);
        m.measure(&i, &mut out).unwrap();
        assert_eq!(out[6..], [0.5, -0.1, 0.2, 0.3]);
        i.twist = Some([f64::NAN; 6]);
        i.stamp = Stamp::from_nanos(i.stamp.as_nanos() + 1);
        assert_eq!(m.measure(&i, &mut out), Err(Rejected::NonFinite));
    }
}
