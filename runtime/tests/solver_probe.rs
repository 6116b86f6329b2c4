//! `Solver::probe_residuals`, the measurement aid of the `fd-accuracy` bench target: the
//! forward-difference directional derivative the GMRES operator uses converges at order one
//! to the central-difference reference, and probing leaves the solver unchanged.

mod solver_common;

use denmpc::solver::Derivatives;
use denmpc::{Ocp, Settings, Shooting, Solver};
use solver_common::{Pendulum, euler_step};

fn settled(shooting: Shooting) -> (Pendulum, Solver, Vec<f64>, f64) {
    let mut ocp = Pendulum::default();
    let settings = Settings {
        zeta: 10.0,
        shooting,
        ..Settings::default()
    };
    let mut solver = Solver::new(ocp.dims(), settings).unwrap();
    let mut x = vec![0.0, 0.0];
    solver.initialize(&mut ocp, 0.0, &x).unwrap();
    let dt = settings.dt;
    let steps = 50;
    for i in 0..steps {
        let t = i as f64 * dt;
        solver.update(&mut ocp, t, &x).unwrap();
        x = euler_step(&mut ocp, t, &x, solver.control(), dt);
    }
    (ocp, solver, x, steps as f64 * dt)
}

/// A unit vector with entries of both signs (a fixed sequence, no RNG needed).
fn direction(n: usize) -> Vec<f64> {
    let v: Vec<f64> = (0..n).map(|k| ((k * 7 + 3) % 11) as f64 - 5.0).collect();
    let norm = v.iter().map(|e| e * e).sum::<f64>().sqrt();
    v.iter().map(|e| e / norm).collect()
}

fn relative_error(a: &[f64], reference: &[f64]) -> f64 {
    let diff: f64 = a
        .iter()
        .zip(reference)
        .map(|(a, r)| (a - r).powi(2))
        .sum::<f64>()
        .sqrt();
    diff / reference.iter().map(|r| r * r).sum::<f64>().sqrt()
}

fn quotient(a: &[f64], b: &[f64], step: f64) -> Vec<f64> {
    a.iter().zip(b).map(|(a, b)| (a - b) / step).collect()
}

#[test]
fn forward_differences_converge_at_order_one_to_the_central_reference() {
    for shooting in [Shooting::Multiple, Shooting::Single] {
        let (mut ocp, solver, x, t) = settled(shooting);
        let v = direction(solver.gmres_dimension());
        let e = 1e-3;
        let steps = [0.0, 1e-1, 1e-2, 1e-3, e, -e, e / 2.0, -e / 2.0];
        let f = solver.probe_residuals(&mut ocp, t, &x, &v, &steps).unwrap();
        // Richardson extrapolation of central differences: error O(e^4).
        let d1 = quotient(&f[4], &f[5], 2.0 * e);
        let d2 = quotient(&f[6], &f[7], e);
        let reference: Vec<f64> = d1
            .iter()
            .zip(&d2)
            .map(|(a, b)| (4.0 * b - a) / 3.0)
            .collect();
        let errors: Vec<f64> = (1..4)
            .map(|k| relative_error(&quotient(&f[k], &f[0], steps[k]), &reference))
            .collect();
        println!("{shooting:?}: relative errors at h = 1e-1, 1e-2, 1e-3: {errors:?}");
        // The pendulum's residual is nearly affine along U (measured 4.5e-11 at 1e-3).
        assert!(errors[2] < 1e-8, "{errors:?}");
        for pair in errors.windows(2) {
            let ratio = pair[0] / pair[1];
            assert!((5.0..20.0).contains(&ratio), "order one: {errors:?}");
        }
    }
}

#[test]
fn probing_leaves_the_solver_unchanged_and_checks_its_inputs() {
    let (mut ocp, solver, x, t) = settled(Shooting::Multiple);
    let before = (solver.stage_vectors().to_vec(), solver.states().to_vec());
    let v = direction(solver.gmres_dimension());
    let f = solver.probe_residuals(&mut ocp, t, &x, &v, &[0.0]).unwrap();
    assert_eq!(f[0].len(), solver.gmres_dimension());
    assert_eq!(
        before,
        (solver.stage_vectors().to_vec(), solver.states().to_vec())
    );
    assert!(
        solver
            .probe_residuals(&mut ocp, t, &x, &v[1..], &[0.0])
            .is_err()
    );
    assert!(
        solver
            .probe_residuals(&mut ocp, t, &[f64::NAN, 0.0], &v, &[0.0])
            .is_err()
    );
    // The probe at 0 is the residual the next update starts from, shifted by h: finite.
    assert!(f[0].iter().all(|e| e.is_finite()));
}

#[test]
fn exact_derivatives_fall_back_to_forward_differences_without_jvp_methods() {
    // The hand-written pendulum has no `*_jvp` methods: `Derivatives::Exact` must run the
    // same updates as forward differences, bit for bit, and the exact probe says so.
    for shooting in [Shooting::Multiple, Shooting::Single] {
        let (mut ocp, solver, x, t) = settled(shooting);
        let v = direction(solver.gmres_dimension());
        assert_eq!(solver.probe_directional(&mut ocp, t, &x, &v).unwrap(), None);
        let run = |derivatives| {
            let mut ocp = Pendulum::default();
            let settings = Settings {
                zeta: 10.0,
                shooting,
                derivatives,
                ..Settings::default()
            };
            let mut solver = Solver::new(ocp.dims(), settings).unwrap();
            let mut x = vec![0.0, 0.0];
            solver.initialize(&mut ocp, 0.0, &x).unwrap();
            for i in 0..50 {
                let t = i as f64 * settings.dt;
                solver.update(&mut ocp, t, &x).unwrap();
                x = euler_step(&mut ocp, t, &x, solver.control(), settings.dt);
            }
            (x, solver.stage_vectors().to_vec())
        };
        assert_eq!(
            run(Derivatives::ForwardDifference),
            run(Derivatives::Exact),
            "{shooting:?}"
        );
    }
}
