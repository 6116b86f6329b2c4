//! benchmark-physical (thesis §4.4): closed loop of the physical-euler quadrotor (3.14) under
//! CMSC/GMRES, compared with independent reference tables (rows below, computed outside this
//! code base).
//!
//! Loop: `initialize(0, x0)`, then for k = 0, 1, ..: `update(t_k, x(t_k))`, apply
//! `control()` (u_0 of U(t_k)) over [t_k, t_k + dt] with an explicit-Euler plant step.
//! A row "t" of the tables is: measured x(t), the control applied from t, ||F|| of that update.

mod solver_common;

use denmpc::{Ocp, Settings, Shooting, Solver, Status};
use solver_common::{QUAD_X0, Quadrotor};

/// One recorded instant.
#[derive(Clone, Debug)]
struct Row {
    t: f64,
    x: [f64; 12],
    u: [f64; 4],
    f_norm: f64,
    status: Status,
}

/// Table 4.3 (CMSC/GMRES column) and §4.4.
fn settings(dt: f64) -> Settings {
    Settings {
        zeta: 10.0,
        alpha: 1.5,
        horizon: 2.0,
        stages: 20,
        fd_step: 1e-3,
        rtol: 1e-5,
        atol: 0.0,
        kmax: 5,
        dt,
        shooting: Shooting::Multiple,
        ..Settings::default()
    }
}

fn run(dt: f64, t_end: f64) -> Vec<Row> {
    let mut ocp = Quadrotor::default();
    let mut solver = Solver::new(ocp.dims(), settings(dt)).unwrap();
    assert!(
        solver.warnings().is_empty(),
        "zeta dt = 1 is the edge, not past it"
    );
    let mut x = QUAD_X0;
    let init = solver.initialize(&mut ocp, 0.0, &x).unwrap();
    assert!(init.converged, "{init:?}");
    // The zero-horizon solution without terminal cost is u_des.
    assert_eq!(solver.control(), &[9.81, 0.0, 0.0, 0.0]);
    let steps = (t_end / dt).round() as usize;
    let mut rows = Vec::with_capacity(steps + 1);
    for k in 0..=steps {
        let t = k as f64 * dt;
        let info = solver.update(&mut ocp, t, &x).unwrap();
        let mut u = [0.0; 4];
        u.copy_from_slice(solver.control());
        rows.push(Row {
            t,
            x,
            u,
            f_norm: info.f_norm,
            status: info.status,
        });
        let mut dx = [0.0; 12];
        ocp.f(&x, &u, &mut dx);
        for i in 0..12 {
            x[i] += dt * dx[i];
        }
    }
    rows
}

/// (t, x, y, z, yaw, u, ||F||) of a reference table row.
type RefRow = (f64, [f64; 3], f64, [f64; 4], f64);

const REF_DT_01: [RefRow; 5] = [
    (
        0.5,
        [1.000000, -1.000000, 0.708172],
        1.349659,
        [11.29130, -0.60996, -7.60573, -2.72345],
        1.944,
    ),
    (
        1.0,
        [0.798883, -0.705163, 0.059675],
        0.382710,
        [9.71029, 0.42596, 1.63912, 1.01908],
        0.9424,
    ),
    (
        2.0,
        [-0.329577, 0.272348, -0.008258],
        -0.107100,
        [8.94783, 1.37460, -0.06498, -0.06532],
        0.2803,
    ),
    (
        5.0,
        [0.006925, -0.011091, -0.000907],
        -0.000163,
        [9.82217, -0.03430, 0.03469, -0.00026],
        5.775e-3,
    ),
    (
        10.0,
        [-0.000003, 0.000021, -0.000000],
        -0.000000,
        [9.81000, -0.00008, -0.00024, -0.00000],
        1.111e-5,
    ),
];

const REF_DT_001: [RefRow; 4] = [
    (
        0.5,
        [0.991265, -0.992161, 0.610136],
        1.192903,
        [12.18959, 3.39020, -1.06250, -0.49601],
        3.426e-2,
    ),
    (
        1.0,
        [0.628961, -0.638676, 0.156660],
        0.407930,
        [10.62461, 0.71337, -0.16940, 0.92068],
        1.103e-2,
    ),
    (
        2.0,
        [-0.074520, 0.182394, -0.013235],
        -0.062876,
        [9.78064, -0.18039, 0.01128, 0.17871],
        3.979e-3,
    ),
    (
        5.0,
        [-0.000735, 0.001304, -0.000003],
        0.000494,
        [9.81018, 0.02100, 0.01178, 0.00088],
        1.498e-5,
    ),
];

/// Tolerances: states `x_tol` abs, controls `u_tol` abs, ||F|| within the factor range.
fn compare(rows: &[Row], reference: &[RefRow], x_tol: f64, u_tol: f64, f_range: (f64, f64)) {
    for &(t, pos, yaw, u, f_norm) in reference {
        let row = rows
            .iter()
            .find(|r| (r.t - t).abs() < 1e-9)
            .unwrap_or_else(|| panic!("no row at t = {t}"));
        let got = [row.x[0], row.x[1], row.x[2], row.x[8]];
        let want = [pos[0], pos[1], pos[2], yaw];
        for i in 0..4 {
            assert!(
                (got[i] - want[i]).abs() <= x_tol,
                "t {t}: state {i} = {} vs reference {} ({row:?})",
                got[i],
                want[i]
            );
        }
        for i in 0..4 {
            assert!(
                (row.u[i] - u[i]).abs() <= u_tol,
                "t {t}: u[{i}] = {} vs reference {} ({row:?})",
                row.u[i],
                u[i]
            );
        }
        let ratio = row.f_norm / f_norm;
        assert!(
            ratio >= f_range.0 && ratio <= f_range.1,
            "t {t}: ||F|| = {} vs reference {f_norm}",
            row.f_norm
        );
    }
}

#[test]
fn thesis_settings_dt_0_1_match_reference() {
    let rows = run(0.1, 10.0);
    // Up to t = 5 the tables are reproduced to every printed digit (checked: |diff| < 1e-6 in
    // x and 1e-5 in u); the tolerances below leave room for libm and FMA differences.
    compare(&rows[..=50], &REF_DT_01[..4], 1e-5, 1e-4, (0.99, 1.01));
    // At t = 10 the closed loop at zeta dt = 1 amplifies roundoff: perturbing x0 by 1e-15
    // moves ||F|| there between 1.0e-5 and 1.2e-5 and the thrust by 1e-5.
    compare(&rows, &REF_DT_01[4..], 1e-5, 5e-5, (0.5, 2.0));
    // Converged to the origin without recoveries.
    assert!(
        rows.iter()
            .all(|r| !matches!(r.status, Status::Recovered { .. }))
    );
    let last = rows.last().unwrap();
    assert!(last.x.iter().all(|v| v.abs() < 1e-4), "{last:?}");
}

#[test]
fn dt_0_01_matches_reference() {
    let rows = run(0.01, 5.0);
    compare(&rows, &REF_DT_001, 1e-5, 1e-4, (0.99, 1.01));
    assert!(
        rows.iter()
            .all(|r| !matches!(r.status, Status::Recovered { .. }))
    );
}

#[test]
fn hand_derivatives_match_central_differences() {
    let q = Quadrotor::default();
    let x = [
        0.3, -0.2, 0.5, 0.1, -0.4, 0.2, 0.3, -0.25, 1.1, 0.2, -0.3, 0.4,
    ];
    let u = [10.5, 0.3, -0.2, 0.1];
    let lambda = [
        0.5, -1.0, 0.7, 0.2, -0.3, 0.9, -0.6, 0.4, 0.8, -0.2, 0.1, 0.3,
    ];
    let mut ocp = q.clone();
    let mut w = [0.0; 4];
    w.copy_from_slice(&u);
    let (mut gx, mut gu) = ([0.0; 12], [0.0; 4]);
    ocp.stage(0.0, &x, &w, None, &lambda, &mut gx, &mut gu);
    let e = 1e-6;
    for i in 0..12 {
        let (mut xp, mut xm) = (x, x);
        xp[i] += e;
        xm[i] -= e;
        let fd = (q.hamiltonian(&xp, &u, &lambda) - q.hamiltonian(&xm, &u, &lambda)) / (2.0 * e);
        assert!(
            (fd - gx[i]).abs() < 1e-7 * (1.0 + fd.abs()),
            "dH/dx[{i}] {} vs {fd}",
            gx[i]
        );
    }
    for i in 0..4 {
        let (mut up, mut um) = (u, u);
        up[i] += e;
        um[i] -= e;
        let fd = (q.hamiltonian(&x, &up, &lambda) - q.hamiltonian(&x, &um, &lambda)) / (2.0 * e);
        assert!(
            (fd - gu[i]).abs() < 1e-7 * (1.0 + fd.abs()),
            "dH/du[{i}] {} vs {fd}",
            gu[i]
        );
    }
}
