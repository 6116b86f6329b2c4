//! Fixed compositions (thesis §7.5.1): scenarios whose components are known at compile time,
//! fused into one OCP implementation to measure the cost of modularity.

use crate::models::Rhmy;
use crate::terms::{FormationDistance, InputLimitsAuxiliary};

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
