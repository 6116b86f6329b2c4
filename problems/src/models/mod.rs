//! Prediction models of thesis chapter 3, each an agent with the quadratic tracking cost (5.16)
//! `(x - x_des)^T Q (x - x_des) + (u - u_des)^T R (u - u_des)` (diagonal Q = `q`, R = `r`).
//! Every model parameter, weight and target is a runtime parameter; the thesis's identified
//! parameter sets are `param_set`s (constants `PARAMS_<SET>` on each type).

mod cartpole;
mod hover;
mod physical;

pub use cartpole::{CartPole, ForceLimit, ForceLimitAuxiliary, ForceLimitBarrier};
pub use hover::{Hmdv, Hmy, Rhmdv, Rhmy};
pub use physical::{PhysicalEuler, PhysicalQuat};
