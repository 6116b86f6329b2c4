//! A start that violates a state bound: each inequality method brings the state back within
//! the bound without runaway commands.

use denmpc::closed_loop::{ClosedLoop, StepStatus};
use denmpc::compose::{AddOptions, Composition};
use denmpc::sim::Plant;
use denmpc::solver::{Settings, Status};

denmpc_macros::agent! {
    /// An integrator driven to the origin.
    pub struct Integrator {
        state x;
        control u;
        stage_cost = sq(x) + 0.1 * sq(u);
        final_cost = sq(x);
        dynamics { x = u }
    }
}

denmpc_macros::constraint! {
    /// x <= 1 by auxiliary variables (defaults).
    pub struct BoundAux {
        state x;
        inequality bound: x <= 1, auxiliary(reward = 1e-3);
    }
}

denmpc_macros::constraint! {
    /// x <= 1 by the relaxed barrier (defaults).
    pub struct BoundBarrier {
        state x;
        inequality bound: x <= 1, barrier(weight = 1e-3);
    }
}

fn run(constraint: Box<dyn denmpc::Component>) -> (Vec<f64>, Vec<f64>, Vec<StepStatus>) {
    let mut c = Composition::new();
    let a = c
        .add_agent(Box::new(Integrator), AddOptions::named("a"))
        .unwrap();
    c.add_constraint(constraint, a, AddOptions::default())
        .unwrap();
    let s = Settings {
        zeta: 10.0,
        dt: 0.01,
        horizon: 1.0,
        stages: 10,
        ..Settings::default()
    };
    let mut cl = ClosedLoop::new(c, s).unwrap();
    cl.add_plant(a, Plant::new(Box::new(Integrator), &[5.0]).unwrap())
        .unwrap();
    cl.run(20.0).unwrap();
    let r = cl.record();
    let x = (0..r.len()).map(|k| r.x_at(k).unwrap()[0]).collect();
    let u = (0..r.len()).map(|k| r.u_at(k).unwrap()[0]).collect();
    (x, u, r.status().to_vec())
}

/// `bound`: the largest command allowed, as a multiple of the first (the zero-horizon solve's).
fn check(name: &str, bound: f64, (x, u, status): (Vec<f64>, Vec<f64>, Vec<StepStatus>)) {
    let recovered = status
        .iter()
        .filter(|s| matches!(s, StepStatus::Solved(Status::Recovered { .. })))
        .count();
    let failed = status
        .iter()
        .filter(|s| {
            matches!(
                s,
                StepStatus::Refused(_)
                    | StepStatus::Solved(Status::Recovered {
                        reinitialized: false,
                        ..
                    })
            )
        })
        .count();
    assert!(
        recovered <= 1 && failed == 0,
        "{name}: {recovered} recoveries, {failed} failed"
    );
    let u_max = u.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(
        u_max <= bound * u[0].abs(),
        "{name}: commands stay within {bound} x the first one ({u_max} vs {})",
        u[0]
    );
    let back = x
        .iter()
        .position(|&v| v <= 1.0)
        .expect("back within the bound");
    assert!(
        back as f64 * 0.01 < 2.0,
        "{name}: within the bound after {back} steps"
    );
    assert!(x[back..].iter().all(|&v| v <= 1.0), "{name}: stays within");
    assert!(
        x.last().unwrap().abs() < 1e-2,
        "{name}: settles at the origin"
    );
}

#[test]
fn auxiliary_variables_recover_from_an_infeasible_start() {
    // The multiplier grows from its start; the first updates overshoot while it catches up.
    check("auxiliary", 5.0, run(Box::new(BoundAux)));
}

#[test]
fn the_relaxed_barrier_recovers_from_an_infeasible_start() {
    // The relaxed piece is a quadratic penalty whose pull grows with the violation: larger
    // commands at first, still bounded, and an overshoot of the stiff piece.
    check("barrier", 5.0, run(Box::new(BoundBarrier)));
}
