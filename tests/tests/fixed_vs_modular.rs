//! The fixed composition emitted by `ocp!` and the modular composition of the same components
//! give the same numbers: every Ocp function at random points (bit for bit), and whole closed-loop
//! trajectories under CMSC/GMRES (thesis §7.5.1: "modular and monolithic trajectories
//! identical").

use denmpc::{Ocp, Settings, Solver};
use denmpc_problems::fixed::{CooperativeFixed, FormationFixed};

mod support;
use support::{Rng, assert_close};

/// The two sides compared, for the failure messages.
const NAMES: [&str; 2] = ["fixed", "modular"];
/// Exact: the modular composition runs the components' bound kernels, which are the fixed
/// composition's per-component code with the offsets read at run time, in the same order.
const RTOL: f64 = 0.0;

#[test]
fn every_ocp_function_agrees_at_random_points() {
    let mut fixed = FormationFixed::default();
    let mut modular = fixed.modular().expect("same components compose");
    agree_at_random_points(&mut fixed, &mut modular);
    let mut fixed = CooperativeFixed::default();
    let mut modular = fixed.modular().expect("same components compose");
    agree_at_random_points(&mut fixed, &mut modular);
}

fn agree_at_random_points(fixed: &mut impl Ocp, modular: &mut impl Ocp) {
    let d = fixed.dims();
    assert_eq!(d, modular.dims(), "same layout");
    let mut rng = Rng(0x1234_5678_9abc_def1);
    for _ in 0..200 {
        let t = rng.next();
        let x = rng.vec(d.nx);
        let mut w = rng.vec(d.nw());
        // Slacks of auxiliary rows are positive on the physical branch.
        for v in &mut w[d.nu + d.neq..] {
            *v = v.abs() + 0.1;
        }
        let lam = rng.vec(d.nx);
        let (mut a, mut b) = (vec![0.0; d.nx], vec![0.0; d.nx]);
        fixed.dynamics(t, &x, &w, &mut a);
        modular.dynamics(t, &x, &w, &mut b);
        assert_close("dynamics", NAMES, RTOL, &a, &b);
        fixed.final_costate(t, &x, &mut a);
        modular.final_costate(t, &x, &mut b);
        assert_close("final_costate", NAMES, RTOL, &a, &b);
        let (mut ra, mut rb) = (vec![0.0; d.nw()], vec![0.0; d.nw()]);
        fixed.stage(t, &x, &w, None, &lam, &mut a, &mut ra);
        modular.stage(t, &x, &w, None, &lam, &mut b, &mut rb);
        assert_close("stage dH/dx", NAMES, RTOL, &a, &b);
        assert_close("stage F", NAMES, RTOL, &ra, &rb);
        let target = rng.vec(d.nw());
        fixed.stage(t, &x, &w, Some(&target), &lam, &mut a, &mut ra);
        modular.stage(t, &x, &w, Some(&target), &lam, &mut b, &mut rb);
        assert_close("condensed stage dH/dx", NAMES, RTOL, &a, &b);
        assert_close("condensed stage F", NAMES, RTOL, &ra, &rb);
        let (mut wa, mut wb) = (w.clone(), w.clone());
        fixed.init_aux(t, &x, &mut wa);
        modular.init_aux(t, &x, &mut wb);
        assert_close("init_aux", NAMES, RTOL, &wa, &wb);
        for v in wa.iter_mut().chain(wb.iter_mut()) {
            *v = -v.abs();
        }
        fixed.project(&mut wa);
        modular.project(&mut wb);
        assert_close("project", NAMES, RTOL, &wa, &wb);
        fixed.initial_guess(&mut wa);
        modular.initial_guess(&mut wb);
        assert_close("initial_guess", NAMES, RTOL, &wa, &wb);
    }
}

/// formation-modular's settings (zeta 1, alpha 1, dt 0.1, T 1, N 10, h 1e-3, rtol 1e-8, kmax 30).
fn settings() -> Settings {
    denmpc_problems::scenarios::formation_modular_settings()
}

/// Closed loop with the prediction model as plant (explicit Euler at the controller rate).
fn run<O: Ocp>(ocp: &mut O, steps: usize) -> Vec<f64> {
    let d = ocp.dims();
    let mut solver = Solver::new(d, settings()).expect("valid settings");
    let mut x = vec![0.0; d.nx];
    x[6 + 1] = 1.0; // agent b starts at y = 1
    solver.initialize(ocp, 0.0, &x).expect("initialises");
    let mut trajectory = Vec::new();
    let mut dx = vec![0.0; d.nx];
    let mut w = vec![0.0; d.nw()];
    for k in 0..steps {
        let t = k as f64 * 0.1;
        solver.update(ocp, t, &x).expect("update");
        w[..d.nu].copy_from_slice(solver.control());
        ocp.dynamics(t, &x, &w, &mut dx);
        for (xi, di) in x.iter_mut().zip(&dx) {
            *xi += 0.1 * di;
        }
        trajectory.extend_from_slice(&x);
        trajectory.extend_from_slice(solver.control());
    }
    trajectory
}

#[test]
fn closed_loop_trajectories_are_identical() {
    let mut fixed = FormationFixed::default();
    // Agent a: Q1 = diag(1,1,2,1,0,0), target (1, 0, ..); agent b: Q2 = diag(0,0,2,1,0,0); R = 10 I.
    let pa = FormationFixed::P_A;
    let pb = FormationFixed::P_B;
    use denmpc_problems::models::Rhmy;
    let set = |params: &mut [f64], base: usize, range: std::ops::Range<usize>, v: &[f64]| {
        params[base + range.start..base + range.end].copy_from_slice(v);
    };
    for base in [pa, pb] {
        set(&mut fixed.params, base, 0..Rhmy::NP, &Rhmy::PARAMS_SET_7_20);
        set(&mut fixed.params, base, Rhmy::P_WEIGHT_U, &[10.0; 4]);
    }
    set(
        &mut fixed.params,
        pa,
        Rhmy::P_WEIGHT_X,
        &[1.0, 1.0, 2.0, 1.0, 0.0, 0.0],
    );
    set(
        &mut fixed.params,
        pb,
        Rhmy::P_WEIGHT_X,
        &[0.0, 0.0, 2.0, 1.0, 0.0, 0.0],
    );
    set(
        &mut fixed.params,
        pa,
        Rhmy::P_X_DES,
        &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    );
    let mut modular = fixed.modular().expect("composes");
    let a = run(&mut fixed, 150);
    let b = run(&mut modular, 150);
    let max_rel = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs() / x.abs().max(y.abs()).max(1e-3))
        .fold(0.0, f64::max);
    assert!(
        max_rel <= 1e-12,
        "trajectories differ by {max_rel:e} (relative)"
    );
    // And the run did something: agent a moved towards x = 1.
    let last_xa = a[a.len() - (12 + 8)];
    assert!(last_xa > 0.5, "agent a reached x = {last_xa}");
}
