//! The closed-loop cost of a run: the stage cost of the composition along the recorded states
//! and applied controls, recomputed after the run like the constraint values
//! ([`crate::constraints`]).

use denmpc::closed_loop::ClosedLoop;
use denmpc::component::Point;

use crate::constraints::{label, params_over_time, side_agents, side_series};

/// `sum_c L_c(t_k, x_k, u_k)` over the components still in the composition of `cl`, at every
/// recorded step `k` (their stage costs only: inequality methods' penalty terms and the
/// terminal cost are not part of it). Parameters per step where tracked, the current ones
/// otherwise. NaN at steps where an input of one of them is missing (its agent absent): the
/// cost of the final composition is defined where all of its agents were present.
pub fn stage_costs(cl: &ClosedLoop) -> Vec<f64> {
    let (c, r) = (cl.composition(), cl.record());
    let mut total = vec![0.0; r.len()];
    let mut buf: Vec<[Vec<f64>; 2]> = vec![[Vec::new(), Vec::new()]; 2];
    for &h in c.handles() {
        let (Ok(info), Ok(component)) = (c.info(h), c.component(h)) else {
            continue;
        };
        let agents = side_agents(c, h);
        if agents.len() != info.sides.len() {
            continue;
        }
        let inputs: Vec<[Vec<Vec<f64>>; 2]> = info
            .sides
            .iter()
            .zip(&agents)
            .map(|(s, &a)| side_series(r, &label(c, a), s.states, s.controls))
            .collect();
        let params = params_over_time(cl, h);
        for (k, sum) in total.iter_mut().enumerate() {
            for (s, side) in inputs.iter().enumerate() {
                for v in 0..2 {
                    buf[s][v].clear();
                    buf[s][v].extend(side[v].iter().map(|series| series[k]));
                }
            }
            if buf.iter().flatten().flatten().any(|v| !v.is_finite()) {
                *sum = f64::NAN;
                continue;
            }
            let at = Point {
                t: r.time()[k],
                x: [&buf[0][0], &buf[1][0]],
                u: [&buf[0][1], &buf[1][1]],
                p: &params[k],
            };
            *sum += component.stage_cost(&at);
        }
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
