//! Bad inputs and failing OCPs: errors without state change, rollback and recovery, no panic.

mod solver_common;

use denmpc::solver::{Failure, InitError, SettingsError};
use denmpc::{Ocp, OcpDims, Settings, Shooting, Solver, Status, UpdateError};
use solver_common::{Pendulum, euler_step};

/// Everything observable of the solver, to prove "unchanged".
fn snapshot(s: &Solver) -> Vec<Vec<f64>> {
    vec![
        s.stage_vectors().to_vec(),
        s.stage_rates().to_vec(),
        s.states().to_vec(),
        s.costates().to_vec(),
        s.control().to_vec(),
        vec![s.f_norm(), s.time_origin()],
    ]
}

fn settled(k: usize) -> (Pendulum, Solver, Vec<f64>, f64) {
    let mut ocp = Pendulum::default();
    let settings = Settings {
        zeta: 10.0,
        ..Settings::default()
    };
    let mut solver = Solver::new(ocp.dims(), settings).unwrap();
    let mut x = vec![0.0, 0.0];
    solver.initialize(&mut ocp, 0.0, &x).unwrap();
    let dt = settings.dt;
    for i in 0..k {
        let t = i as f64 * dt;
        solver.update(&mut ocp, t, &x).unwrap();
        x = euler_step(&mut ocp, t, &x, solver.control(), dt);
    }
    (ocp, solver, x, k as f64 * dt)
}

#[test]
fn non_finite_measurement_is_refused_and_state_kept() {
    let (mut ocp, mut solver, x, t) = settled(50);
    let before = snapshot(&solver);
    for bad in [
        [f64::NAN, 0.0],
        [0.0, f64::INFINITY],
        [f64::NEG_INFINITY, 1.0],
    ] {
        assert_eq!(
            solver.update(&mut ocp, t, &bad),
            Err(UpdateError::NonFiniteMeasurement)
        );
        assert_eq!(snapshot(&solver), before);
    }
    for bad_t in [f64::NAN, f64::INFINITY] {
        assert_eq!(
            solver.update(&mut ocp, bad_t, &x),
            Err(UpdateError::NonFiniteMeasurement)
        );
        assert_eq!(snapshot(&solver), before);
    }
    // The next good update works normally.
    let info = solver.update(&mut ocp, t, &x).unwrap();
    assert!(matches!(
        info.status,
        Status::Converged | Status::MaxIterations | Status::Breakdown
    ));
    assert!(
        (info.dt - 0.01).abs() < 1e-12,
        "real interval since the last accepted update"
    );
    assert!(info.f_norm < 1e-3, "{info:?}");
}

#[test]
fn wrong_dimensions_and_times_are_refused() {
    let (mut ocp, mut solver, x, t) = settled(10);
    let before = snapshot(&solver);
    assert_eq!(
        solver.update(&mut ocp, t, &[0.0; 3]),
        Err(UpdateError::DimensionMismatch {
            what: "x0",
            expected: 2,
            found: 3
        })
    );
    assert!(matches!(
        solver.update(&mut ocp, t, &[]),
        Err(UpdateError::DimensionMismatch { found: 0, .. })
    ));
    // The OCP changed its dimensions (an event) without the solver being rebuilt.
    let mut other = Pendulum {
        bound: Some(1.0),
        ..Pendulum::default()
    };
    assert!(matches!(
        solver.update(&mut other, t, &x),
        Err(UpdateError::OcpDimsChanged { .. })
    ));
    // Time must advance past the previous update.
    assert!(matches!(
        solver.update(&mut ocp, t - 1.0, &x),
        Err(UpdateError::TimeNotIncreasing { .. })
    ));
    assert_eq!(snapshot(&solver), before);
    assert!(solver.update(&mut ocp, t, &x).is_ok());
    let before = snapshot(&solver);
    assert_eq!(
        solver.update(&mut ocp, t, &x),
        Err(UpdateError::TimeNotIncreasing { t, previous: t })
    );
    assert_eq!(snapshot(&solver), before);
    // Display impls exist and say something.
    let e = UpdateError::DimensionMismatch {
        what: "x0",
        expected: 2,
        found: 3,
    };
    assert_eq!(e.to_string(), "`x0` has length 3, expected 2");
}

#[test]
fn update_before_initialize_and_bad_initialize() {
    let mut ocp = Pendulum::default();
    let mut solver = Solver::new(ocp.dims(), Settings::default()).unwrap();
    assert_eq!(
        solver.update(&mut ocp, 0.0, &[0.0, 0.0]),
        Err(UpdateError::NotInitialized)
    );
    assert_eq!(
        solver.initialize(&mut ocp, 0.0, &[f64::NAN, 0.0]),
        Err(InitError::NonFiniteMeasurement)
    );
    assert!(matches!(
        solver.initialize(&mut ocp, 0.0, &[0.0]),
        Err(InitError::DimensionMismatch { .. })
    ));
    ocp.poison = true;
    assert_eq!(
        solver.initialize(&mut ocp, 0.0, &[0.0, 0.0]),
        Err(InitError::NonFiniteResidual)
    );
    assert!(!solver.is_initialized());
    ocp.poison = false;
    let info = solver.initialize(&mut ocp, 0.0, &[0.0, 0.0]).unwrap();
    assert!(info.converged);
    assert!(solver.is_initialized());
}

#[test]
fn invalid_settings_are_refused() {
    let dims = OcpDims {
        nx: 2,
        nu: 1,
        neq: 0,
        naux: 0,
    };
    let bad = Settings {
        fd_step: 0.0,
        ..Settings::default()
    };
    assert_eq!(
        Solver::new(dims, bad).err(),
        Some(SettingsError::NotPositive {
            field: "fd_step",
            value: 0.0
        })
    );
    let edge = Settings {
        zeta: 10.0,
        dt: 0.2,
        ..Settings::default()
    };
    let s = Solver::new(dims, edge).unwrap();
    assert_eq!(s.warnings().len(), 1);
}

#[test]
fn initialisation_is_consistent() {
    // Zero horizon at t0 (alpha > 0): every w_l = w, x_l = x0, lambda_l = dV/dx(x0), G = 0.
    let mut ocp = Pendulum {
        bound: Some(1.2),
        ..Pendulum::default()
    };
    let mut solver = Solver::new(ocp.dims(), Settings::default()).unwrap();
    let x0 = [0.3, -0.1];
    let info = solver.initialize(&mut ocp, 2.0, &x0).unwrap();
    assert!(info.converged && info.residual < 1e-10, "{info:?}");
    assert_eq!(solver.horizon_length(2.0), 0.0);
    let w0 = solver.stage_vector(0).unwrap().to_vec();
    assert!(solver.stage_vector(10).is_none());
    for l in 0..10 {
        assert_eq!(solver.stage_vector(l).unwrap(), &w0[..]);
        assert_eq!(&solver.states()[2 * l..2 * l + 2], &x0);
    }
    let mut lam = [0.0; 2];
    ocp.final_costate(2.0, &x0, &mut lam);
    assert_eq!(&solver.costates()[..2], &lam);
    // F_0 = 0 with aux in closed form: 2 r u + lambda_2 + 2 lambda_in u = 0.
    let (u, nu, lin) = (w0[0], w0[1], w0[2]);
    assert!((2.0 * 0.5 * u + lam[1] + 2.0 * lin * u).abs() < 1e-10);
    assert!((nu - (1.44 - u * u).sqrt()).abs() < 1e-12 && (2.0 * lin * nu - 1e-3).abs() < 1e-15);
    assert_eq!(solver.control(), &[u]);
    // First update: nominal dt, then the real interval.
    let info = solver.update(&mut ocp, 2.0, &x0).unwrap();
    assert_eq!(info.dt, 0.01);
    assert_eq!(info.g_norm, 0.0);
    let info = solver.update(&mut ocp, 2.03, &x0).unwrap();
    assert!((info.dt - 0.03).abs() < 1e-12);
    let t = 2.03;
    assert!((solver.horizon_length(t) - (1.0 - (-0.03f64).exp())).abs() < 1e-12);
}

#[test]
fn nan_inside_the_ocp_rolls_back_and_reinitialises() {
    let (mut ocp, mut solver, x, t) = settled(100);
    // One NaN in a stage evaluation during the next update (inside GMRES).
    ocp.nan_in_calls = ocp.stage_calls + 25..ocp.stage_calls + 26;
    let info = solver.update(&mut ocp, t, &x).unwrap();
    assert_eq!(
        info.status,
        Status::Recovered {
            cause: Failure::NonFiniteStep,
            reinitialized: true
        }
    );
    assert!(info.f_norm.is_finite());
    // Re-initialised: horizon clock restarted at t, all stages equal, control from it.
    assert_eq!(solver.time_origin(), t);
    let w0 = solver.stage_vector(0).unwrap().to_vec();
    assert!(solver.stage_vectors().chunks(1).all(|w| w == &w0[..]));
    assert_eq!(solver.control(), &w0[..1]);
    assert!(solver.stage_rates().iter().all(|&v| v == 0.0));
    // And the loop carries on and converges again.
    let mut x = x;
    let dt = 0.01;
    for k in 1..400 {
        let tk = t + k as f64 * dt;
        x = euler_step(&mut ocp, tk, &x, solver.control(), dt);
        let info = solver.update(&mut ocp, tk, &x).unwrap();
        assert!(!matches!(info.status, Status::Recovered { .. }), "{info:?}");
    }
    assert!(solver.f_norm() < 1e-6, "{}", solver.f_norm());
}

#[test]
fn persistent_nan_keeps_last_good_solution() {
    let (mut ocp, mut solver, x, t) = settled(100);
    let before = snapshot(&solver);
    ocp.poison = true;
    let info = solver.update(&mut ocp, t, &x).unwrap();
    assert_eq!(
        info.status,
        Status::Recovered {
            cause: Failure::NonFiniteResidual,
            reinitialized: false
        }
    );
    // Rolled back: U, Udot, X are those on entry; the control is u_0 of U on entry.
    let after = snapshot(&solver);
    assert_eq!(after[..4], before[..4]);
    assert_eq!(solver.control(), &before[0][..1]);
    ocp.poison = false;
    let info = solver.update(&mut ocp, t + 0.01, &x).unwrap();
    assert!(!matches!(info.status, Status::Recovered { .. }));
}

#[test]
fn divergence_threshold_triggers_recovery() {
    let mut ocp = Pendulum::default();
    // Single shooting: a measurement jump shows in F directly. (With multiple shooting it
    // shows in G first, which the continuation lets decay like exp(-zeta t) by design.)
    let settings = Settings {
        zeta: 10.0,
        max_residual: 50.0,
        shooting: Shooting::Single,
        ..Settings::default()
    };
    let mut solver = Solver::new(ocp.dims(), settings).unwrap();
    let x = [0.0, 0.0];
    solver.initialize(&mut ocp, 0.0, &x).unwrap();
    for k in 0..200 {
        solver.update(&mut ocp, k as f64 * 0.01, &x).unwrap();
    }
    // A measurement jump makes ||F|| of the held solution explode.
    let far = [1e3, -1e3];
    let info = solver.update(&mut ocp, 2.0, &far).unwrap();
    assert_eq!(
        info.status,
        Status::Recovered {
            cause: Failure::ResidualTooLarge,
            reinitialized: true
        }
    );
    assert!(info.f_norm <= 50.0, "{info:?}");
}

#[test]
fn implausible_states_are_refused_by_the_guard() {
    let (mut ocp, mut solver, _, t) = settled(50);
    let before = snapshot(&solver);
    for big in [1e20, -1e154] {
        let err = solver.update(&mut ocp, t, &[0.0, big]).unwrap_err();
        assert_eq!(
            err,
            UpdateError::ImplausibleState {
                index: 1,
                value: big,
                limit: 1e12
            }
        );
        assert!(err.to_string().contains("e20") || err.to_string().contains("e154"));
        assert_eq!(snapshot(&solver), before);
    }
}

#[test]
fn without_the_guard_a_huge_state_is_caught_at_the_update_it_arrives() {
    // max_state off: the continuity residual of the first node makes the update recover at
    // once instead of advancing U from the absurd state.
    let mut ocp = Pendulum::default();
    let settings = Settings {
        zeta: 10.0,
        max_state: f64::INFINITY,
        ..Settings::default()
    };
    let mut solver = Solver::new(ocp.dims(), settings).unwrap();
    solver.initialize(&mut ocp, 0.0, &[0.0, 0.0]).unwrap();
    solver.update(&mut ocp, 0.0, &[0.0, 0.0]).unwrap();
    let info = solver.update(&mut ocp, 0.01, &[0.0, 1e20]).unwrap();
    assert!(
        matches!(
            info.status,
            Status::Recovered {
                cause: Failure::ResidualTooLarge | Failure::NonFiniteResidual,
                ..
            }
        ),
        "{info:?}"
    );
}

#[test]
fn a_jump_in_time_beyond_the_horizon_reinitialises() {
    let (mut ocp, mut solver, x, t) = settled(50);
    let horizon = solver.settings().horizon;
    let later = t + 1e6;
    let info = solver.update(&mut ocp, later, &x).unwrap();
    assert_eq!(
        info.status,
        Status::Recovered {
            cause: Failure::IntervalTooLong,
            reinitialized: true
        }
    );
    assert_eq!(solver.time_origin(), later, "horizon clock restarted");
    assert!(solver.stage_vectors().iter().all(|v| v.is_finite()));
    // The next update is a normal one; a gap just under the horizon is stepped as usual.
    let info = solver.update(&mut ocp, later + 0.01, &x).unwrap();
    assert!(!matches!(info.status, Status::Recovered { .. }), "{info:?}");
    let info = solver
        .update(&mut ocp, later + 0.01 + 0.9 * horizon, &x)
        .unwrap();
    assert!(
        !matches!(
            info.status,
            Status::Recovered {
                cause: Failure::IntervalTooLong,
                ..
            }
        ),
        "{info:?}"
    );
}

#[test]
fn a_start_time_f64_cannot_resolve_is_refused_readably() {
    let mut ocp = Pendulum::default();
    let mut solver = Solver::new(ocp.dims(), Settings::default()).unwrap();
    let err = solver.initialize(&mut ocp, 1e300, &[0.0, 0.0]).unwrap_err();
    assert_eq!(
        err,
        InitError::TimeResolution {
            t0: 1e300,
            dt: 0.01
        }
    );
    let text = err.to_string();
    assert!(text.contains("1e300") && text.len() < 200, "{text}");
    assert!(!solver.is_initialized());
    // Long runs from an ordinary origin keep advancing: a year of 10 ms updates is resolvable.
    let year = 3.2e7;
    solver.initialize(&mut ocp, year, &[0.0, 0.0]).unwrap();
    solver.update(&mut ocp, year, &[0.0, 0.0]).unwrap();
    solver.update(&mut ocp, year + 0.01, &[0.0, 0.0]).unwrap();
    // A time that does not advance is reported with readable numbers.
    let text = UpdateError::TimeNotIncreasing {
        t: 1e300,
        previous: 1e300,
    }
    .to_string();
    assert_eq!(text, "time 1e300 does not advance past 1e300");
}

#[test]
fn guard_settings_are_validated() {
    for (s, field) in [
        (
            Settings {
                max_state: 0.0,
                ..Settings::default()
            },
            "max_state",
        ),
        (
            Settings {
                max_interval: Some(-1.0),
                ..Settings::default()
            },
            "max_interval",
        ),
    ] {
        assert!(matches!(
            s.validate(),
            Err(SettingsError::NotPositive { field: f, .. }) if f == field
        ));
    }
    let off = Settings {
        max_state: f64::INFINITY,
        max_interval: Some(f64::INFINITY),
        ..Settings::default()
    };
    assert_eq!(off.validate(), Ok(vec![]));
}
