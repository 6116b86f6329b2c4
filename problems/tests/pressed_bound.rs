//! A hard input bound by auxiliary variables pressed with a multiplier above
//! `reward / (2 nu_min)` (50 here), the largest one the former fixed slack clip `nu >= nu_min`
//! let the method reach with its conditions met: with the slack floor that follows the
//! multiplier, the continuation stays converged at the bound (`||F||` small while the bound is
//! active) and the bound holds as written.
//!
//! Not with the DSL's default reward (1e-3): on this problem it diverges from the first
//! updates (multipliers above 1e7), as on the cart-pole swing-up; see "Choosing the reward" in
//! docs/constraints.md and BENCHMARKS.md, "Bounds without tuning".

use denmpc::closed_loop::ClosedLoop;
use denmpc::compose::{AddOptions, Composition};
use denmpc::sim::Plant;
use denmpc::solver::Settings;

denmpc_macros::agent! {
    /// An integrator driven hard to the origin from 5: the bound |u| <= 1 is active for about
    /// four seconds.
    pub struct Integrator {
        state x;
        control u;
        stage_cost = 10 * sq(x) + 1 * sq(u);
        final_cost = 10 * sq(x);
        dynamics { x = u }
    }
}

denmpc_macros::constraint! {
    /// |u| <= 1 by auxiliary variables, reward 0.1, nu_min at its default 1e-3.
    pub struct InputBound {
        control u;
        inequality bound: sq(u) <= 1, auxiliary(reward = 0.1);
    }
}

/// Tolerances of the check: the bound's largest violation (in units of `u`) and `||F||` while
/// the bound is pressed beyond the former cap, and at the end.
const MAX_VIOLATION: f64 = 1e-3;
const MAX_F_NORM_AT_BOUND: f64 = 1e-3;
/// `reward / (2 nu_min)`: the former fixed clip held `||F||` at or above
/// `2 nu_min lambda - reward` beyond it.
const FORMER_CAP: f64 = 0.1 / 2e-3;

#[test]
fn auxiliary_bound_holds_when_pressed_beyond_the_former_cap() {
    let mut c = Composition::new();
    let a = c
        .add_agent(Box::new(Integrator), AddOptions::named("a"))
        .unwrap();
    c.add_constraint(Box::new(InputBound), a, AddOptions::default())
        .unwrap();
    let s = Settings {
        zeta: 100.0,
        dt: 0.01,
        horizon: 1.0,
        stages: 10,
        kmax: 5,
        ..Settings::default()
    };
    let mut cl = ClosedLoop::new(c, s).unwrap();
    cl.add_plant(a, Plant::new(Box::new(Integrator), &[5.0]).unwrap())
        .unwrap();
    cl.start().unwrap();
    // Steps whose stage-0 multiplier is beyond the former cap, and ||F|| over them.
    let (mut beyond, mut f_beyond) = (0, 0.0f64);
    let (mut violation, mut f_max) = (0.0f64, 0.0f64);
    for _ in 0..600 {
        let rep = cl.step();
        let w = cl.solver().stage_vectors();
        let (u, lambda) = (cl.solver().control()[0], w[2]);
        violation = violation.max(u.abs() - 1.0);
        f_max = f_max.max(rep.f_norm);
        if lambda > FORMER_CAP {
            beyond += 1;
            f_beyond = f_beyond.max(rep.f_norm);
        }
    }
    let r = cl.record();
    let (x_end, f_end) = (r.x_at(r.len() - 1).unwrap()[0], r.f_norm()[r.len() - 1]);
    eprintln!(
        "steps beyond the former cap {beyond}, ||F|| there {f_beyond:.3e}, largest ||F|| \
         {f_max:.3e}, violation {violation:.3e}, final x {x_end:.4}, final ||F|| {f_end:.3e}"
    );
    assert!(beyond > 50, "{beyond}");
    assert!(f_beyond < MAX_F_NORM_AT_BOUND, "{f_beyond}");
    assert!(violation < MAX_VIOLATION, "{violation}");
    assert!(x_end.abs() < 0.05, "{x_end}");
    assert!(f_end < MAX_F_NORM_AT_BOUND, "{f_end}");
}
