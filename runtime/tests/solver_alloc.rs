//! Architecture invariant: `Solver::initialize` and `Solver::update` never allocate, also not
//! on error, rollback and re-initialisation paths.

mod solver_common;

use denmpc::alloc_counter::{CountingAllocator, allocations};
use denmpc::solver::Failure;
use denmpc::{Ocp, Settings, Shooting, Solver, Status, UpdateError};
use solver_common::Pendulum;

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

/// Explicit-Euler plant without allocation.
fn plant(ocp: &mut Pendulum, x: &mut [f64; 2], u: f64, dt: f64) {
    let w = [u, 0.0, 0.0];
    let mut dx = [0.0; 2];
    let poison = std::mem::replace(&mut ocp.poison, false);
    ocp.dynamics(0.0, x, &w, &mut dx);
    ocp.poison = poison;
    x[0] += dt * dx[0];
    x[1] += dt * dx[1];
}

fn run(shooting: Shooting, steps: u32) {
    let mut ocp = Pendulum {
        bound: Some(1.2),
        ..Pendulum::default()
    };
    let settings = Settings {
        zeta: 10.0,
        alpha: 1.0,
        dt: 0.01,
        kmax: 10,
        shooting,
        ..Settings::default()
    };
    let mut solver = Solver::new(ocp.dims(), settings).unwrap();
    let mut x = [0.0, 0.0];
    let dt = settings.dt;
    // Counters only: formatting or pushing would allocate.
    let (mut recovered, mut reinit, mut failed_reinit, mut refused) = (0u32, 0u32, 0u32, 0u32);

    let before = allocations();
    solver.initialize(&mut ocp, 0.0, &x).unwrap();
    let (nan_at, poison_at, bad_at) = (steps * 3 / 10, steps / 2, steps * 7 / 10);
    for k in 0..steps {
        let t = f64::from(k) * dt;
        // Failure injection: a NaN in one stage evaluation (re-initialisation succeeds), a
        // poisoned model for three updates (re-initialisation fails too), a bad measurement.
        if k == nan_at {
            ocp.nan_in_calls = ocp.stage_calls + 5..ocp.stage_calls + 6;
        }
        ocp.poison = (poison_at..poison_at + 3).contains(&k);
        let bad = [f64::NAN, 0.0];
        let measured = if k == bad_at { &bad } else { &x };
        match solver.update(&mut ocp, t, measured) {
            Ok(info) => {
                if let Status::Recovered {
                    cause,
                    reinitialized,
                } = info.status
                {
                    recovered += 1;
                    assert!(
                        matches!(cause, Failure::NonFiniteResidual | Failure::NonFiniteStep),
                        "{cause:?} at {k}"
                    );
                    if reinitialized {
                        reinit += 1;
                    } else {
                        failed_reinit += 1;
                    }
                }
            }
            Err(UpdateError::NonFiniteMeasurement) => refused += 1,
            Err(_) => panic!("unexpected error"),
        }
        let u = solver.control()[0];
        plant(&mut ocp, &mut x, u, dt);
    }
    let after = allocations();
    assert_eq!(after - before, 0, "allocations in the control loop");
    assert_eq!(refused, 1);
    assert_eq!(reinit, 1, "one-off NaN: rollback and re-initialisation");
    assert_eq!(
        failed_reinit, 3,
        "poisoned model: rollback, re-initialisation fails too"
    );
    assert_eq!(recovered, 4);
    // Still converged afterwards.
    assert!(solver.f_norm() < 1e-6, "{}", solver.f_norm());
    assert!(x.iter().all(|v| v.is_finite()));
}

#[test]
fn no_allocation_in_10000_updates_with_failures() {
    run(Shooting::Multiple, 10_000);
    run(Shooting::Single, 3_000);
}
