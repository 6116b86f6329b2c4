//! The continuation against an independent Newton solve of the same discretised conditions,
//! and C/GMRES against CMSC/GMRES.

mod solver_common;

use denmpc::{Ocp, Settings, Shooting, Solver, Status};
use solver_common::{
    Lq, Pendulum, condensed_residual, euler_step, max_abs, max_abs_diff, newton_oracle,
};

/// Closed loop with the explicit-Euler model as plant, stepped at the controller rate with
/// `control()`. Returns the solver, the state the held `U(t + dt)` belongs to, its time, and
/// the reported `||F||` and `||G||` of every update.
fn closed_loop<O: Ocp>(
    ocp: &mut O,
    settings: Settings,
    x0: &[f64],
    steps: usize,
) -> (Solver, Vec<f64>, f64, Vec<(f64, f64)>) {
    let mut solver = Solver::new(ocp.dims(), settings).unwrap();
    let mut x = x0.to_vec();
    let init = solver.initialize(ocp, 0.0, &x).unwrap();
    assert!(init.converged, "{init:?}");
    let dt = settings.dt;
    let mut norms = Vec::with_capacity(steps);
    for k in 0..steps {
        let t = k as f64 * dt;
        let info = solver.update(ocp, t, &x).unwrap();
        assert!(!matches!(info.status, Status::Recovered { .. }), "{info:?}");
        norms.push((info.f_norm, info.g_norm));
        let mut w = vec![0.0; ocp.dims().nw()];
        w[..ocp.dims().nu].copy_from_slice(solver.control());
        x = euler_step(ocp, t, &x, &w, dt);
    }
    (solver, x, steps as f64 * dt, norms)
}

fn lq_settings(shooting: Shooting) -> Settings {
    Settings {
        zeta: 10.0,
        alpha: 0.0,
        horizon: 1.0,
        stages: 10,
        dt: 0.01,
        kmax: 30, // = N nw: GMRES solves exactly
        rtol: 1e-13,
        shooting,
        ..Settings::default()
    }
}

/// For a linear-quadratic OCP the difference quotients are exact, so with an exact GMRES solve
/// every update maps `F -> (1 - zeta dt) F` and `G -> (1 - zeta dt) G` exactly (the explicit
/// step is exact for the linear residual dynamics `dF/dt = -zeta F`). After settling, U is the
/// exact solution of the discretised conditions at the current state.
fn lq_case(shooting: Shooting) {
    let mut ocp = Lq::default();
    let s = lq_settings(shooting);
    let (solver, x, t, norms) = closed_loop(&mut ocp, s, &[0.0, 0.5], 300);
    let rate = 1.0 - s.zeta * s.dt;
    let mut checked = 0;
    for pair in norms.windows(2) {
        let ((f0, g0), (f1, g1)) = (pair[0], pair[1]);
        // Below ~1e-5 roundoff (~1e-14 absolute) starts to show in the ratio.
        if f0 > 1e-5 {
            assert!(
                (f1 / f0 - rate).abs() < 1e-6,
                "||F|| ratio {} != {rate} at {f0} (step {checked})",
                f1 / f0
            );
            checked += 1;
        }
        assert!(g0 < 1e-10 && g1 < 1e-10, "G must stay zero: {g0} {g1}");
    }
    assert!(checked > 100, "only {checked} ratios checked");
    assert!(norms.last().unwrap().0 < 1e-9, "{:?}", norms.last());

    let u = solver.stage_vectors();
    let (oracle, residual) = newton_oracle(&mut ocp, t, s.horizon, s.stages, &x, u);
    assert!(residual < 1e-10, "oracle residual {residual}");
    let err = max_abs_diff(u, &oracle) / max_abs(&oracle);
    assert!(
        err < 1e-6,
        "relative difference to the Newton solution {err}"
    );
    // The held U really solves the conditions at x (independent condensing, not the solver's).
    let f = condensed_residual(&mut ocp, t, s.horizon, s.stages, &x, u);
    assert!(max_abs(&f) < 1e-8, "{f:?}");
    // Predicted trajectory = forward simulation of U from x.
    if shooting == Shooting::Multiple {
        let nw = ocp.dims().nw();
        let mut xs = x.clone();
        for l in 0..s.stages {
            xs = euler_step(
                &mut ocp,
                t,
                &xs,
                &u[l * nw..(l + 1) * nw],
                s.horizon / s.stages as f64,
            );
            let got = &solver.states()[l * 2..(l + 1) * 2];
            assert!(
                max_abs_diff(got, &xs) < 1e-8,
                "stage {l}: {got:?} vs {xs:?}"
            );
        }
    }
}

#[test]
fn lq_multiple_shooting_matches_newton() {
    lq_case(Shooting::Multiple);
}

#[test]
fn lq_single_shooting_matches_newton() {
    lq_case(Shooting::Single);
}

fn pendulum_settings(shooting: Shooting) -> Settings {
    Settings {
        zeta: 10.0,
        alpha: 1.0,
        horizon: 1.0,
        stages: 10,
        dt: 0.01,
        kmax: 10,
        rtol: 1e-10,
        shooting,
        ..Settings::default()
    }
}

/// Nonlinear dynamics, growing horizon, and an input bound |u| <= 0.8 by the auxiliary-variable
/// method, active at the closed-loop equilibrium (theta ~ 0.41, u ~ 0.8).
#[test]
fn bounded_pendulum_settles_on_the_newton_solution() {
    for shooting in [Shooting::Multiple, Shooting::Single] {
        let mut ocp = Pendulum {
            bound: Some(0.8),
            b: 1.5,
            q: [2.0, 1.0],
            ..Pendulum::default()
        };
        // kmax = N nw: with only 10 of 30 Krylov directions GMRES stagnates on the badly
        // scaled aux rows and the residual decays far slower than exp(-zeta t).
        let s = Settings {
            kmax: 30,
            ..pendulum_settings(shooting)
        };
        let (solver, x, t, norms) = closed_loop(&mut ocp, s, &[0.0, 0.0], 1500);
        let u = solver.stage_vectors();
        let horizon = solver.horizon_length(t);
        let (oracle, residual) = newton_oracle(&mut ocp, t, horizon, s.stages, &x, u);
        assert!(residual < 1e-10, "oracle residual {residual}");
        let err = max_abs_diff(u, &oracle) / max_abs(&oracle);
        assert!(err < 1e-6, "{shooting:?}: relative difference {err}");
        assert!(norms.last().unwrap().0 < 1e-7, "{:?}", norms.last());
        // The bound is respected on the physical branch (nu >= nu_min, lambda_in > 0) and
        // nearly active at the first stage.
        for w in u.chunks_exact(3) {
            assert!(w[0].abs() <= 0.8 && w[1] >= 1e-3 && w[2] > 0.0, "{w:?}");
        }
        assert!(u[0] > 0.79, "bound should be nearly active: {}", u[0]);
    }
}

/// C/GMRES and CMSC/GMRES settle on the same closed-loop equilibrium and the same U.
#[test]
fn single_and_multiple_shooting_agree_when_settled() {
    let mut results = Vec::new();
    for shooting in [Shooting::Single, Shooting::Multiple] {
        let mut ocp = Pendulum::default();
        let (solver, x, _, _) =
            closed_loop(&mut ocp, pendulum_settings(shooting), &[0.0, 0.0], 1500);
        results.push((solver.stage_vectors().to_vec(), x, solver.states().to_vec()));
    }
    let (u_single, x_single, states_single) = &results[0];
    let (u_multi, x_multi, states_multi) = &results[1];
    assert!(
        max_abs_diff(x_single, x_multi) < 1e-7,
        "{x_single:?} {x_multi:?}"
    );
    let err = max_abs_diff(u_single, u_multi) / max_abs(u_multi);
    assert!(err < 1e-6, "relative U difference {err}");
    // Single shooting's trajectory is S(U(t), 0, x(t)); multiple shooting's is X(t + dt). At
    // the equilibrium both are the same trajectory.
    assert!(max_abs_diff(states_single, states_multi) < 1e-6);
    // The equilibrium is not trivial: theta between 0 and the target 1.
    assert!(x_multi[0] > 0.3 && x_multi[0] < 1.0, "{x_multi:?}");
}
