//! The closed-loop cost of a run: the stage cost of the composition along the recorded states
//! and applied controls, recomputed after the run like the constraint values
//! ([`crate::constraints`]).

use denmpc::closed_loop::ClosedLoop;

use crate::constraints::{views, walk_points};

/// `sum_c L_c(t_k, x_k, u_k)` at every recorded step `k`, over the components of `cl` that
/// existed at that step: those in the composition at the end and those removed by events
/// (their stage costs only: inequality methods' penalty terms and the terminal cost are not
/// part of it). Parameters per step where tracked, the current ones (for a removed component:
/// those at its removal) otherwise. NaN at steps where an input of one of them is missing.
pub fn stage_costs(cl: &ClosedLoop) -> Vec<f64> {
    let r = cl.record();
    let mut total = vec![0.0; r.len()];
    for v in views(cl) {
        walk_points(r, &v, |k, at| match at {
            Some(at) => total[k] += v.component.stage_cost(at),
            None => total[k] = f64::NAN,
        });
    }
    total
}

/// The integral of [`stage_costs`] over the steps `from..to` (rectangle rule with the loop's
/// `dt`: each step's control is held over its interval); NaN if any of them is NaN.
pub fn closed_loop_cost(cl: &ClosedLoop, from: usize, to: usize) -> f64 {
    let dt = cl.solver().settings().dt;
    let costs = stage_costs(cl);
    let to = to.min(costs.len());
    costs
        .get(from..to)
        .map_or(f64::NAN, |c| c.iter().sum::<f64>() * dt)
}
