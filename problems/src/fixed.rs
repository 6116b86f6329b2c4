//! Fixed compositions (thesis §7.5.1): scenarios whose components are known at compile time,
//! fused into one OCP implementation to measure the cost of modularity.

use crate::models::{Hmdv, Rhmy};
use crate::terms::{
    CameraFacing, EndEffectorTracking, FormationDistance, InputLimitsAuxiliary, InputLimitsBarrier,
};

denmpc_macros::ocp! {
    /// Formation of two RHMY agents (7.20) with auxiliary-variable input limits and the
    /// formation distance coupling (7.18): the scenario of thesis §7.5.1.
    pub struct FormationFixed {
        agent a: Rhmy;
        agent b: Rhmy;
        constraint InputLimitsAuxiliary on a;
        constraint InputLimitsAuxiliary on b;
        coupling FormationDistance(a, b);
    }
}

denmpc_macros::ocp! {
    /// The cooperative manipulation of thesis §7.5.4: an HMDV MUAV tracking an end-effector
    /// target through its arm kinematics (6.8), an HMDV AR.Drone facing it (7.54), barrier
    /// input limits on both. Used to measure the cost of modularity with heavier kernels.
    pub struct CooperativeFixed {
        agent muav: Hmdv;
        agent ardrone: Hmdv;
        constraint EndEffectorTracking on muav;
        constraint InputLimitsBarrier on muav;
        constraint InputLimitsBarrier on ardrone;
        coupling CameraFacing(muav, ardrone);
    }
}
