//! Starting the solver from a guess of the user's: controls for every stage, a whole control
//! trajectory, per-agent controls in a composition, and `init_max_iterations = 0`.

mod common;
mod solver_common;

use common::{InputLimit, Method, PM_DEFAULTS, PointMass};
use denmpc::compose::{AddOptions, ComposeError, Composition};
use denmpc::solver::{InitError, InitialGuess};
use denmpc::{Ocp, Settings, Solver};
use solver_common::{Lq, Pendulum};

fn settings(init_max_iterations: usize) -> Settings {
    Settings {
        init_max_iterations,
        ..Settings::fixed_horizon(1.0, 8, 0.01)
    }
}

#[test]
fn zero_iterations_use_the_controls_as_they_are() {
    let mut ocp = Lq::default();
    let mut s = Solver::new(ocp.dims(), settings(0)).unwrap();
    let info = s
        .initialize_with(
            &mut ocp,
            0.0,
            &[0.0, 0.0],
            InitialGuess::Controls(&[0.3, -0.2]),
        )
        .unwrap();
    assert_eq!(info.iterations, 0);
    let nw = ocp.dims().nw();
    for w in s.stage_vectors().chunks_exact(nw) {
        assert_eq!(&w[..2], &[0.3, -0.2]);
        assert_eq!(w[2], 0.0, "multiplier starts at zero");
    }
    assert_eq!(s.control(), &[0.3, -0.2]);
    // With iterations, the same start converges to the zero-horizon solution instead.
    let mut refined = Solver::new(ocp.dims(), settings(50)).unwrap();
    let info = refined
        .initialize_with(
            &mut ocp,
            0.0,
            &[0.0, 0.0],
            InitialGuess::Controls(&[0.3, -0.2]),
        )
        .unwrap();
    assert!(info.converged && info.iterations > 0, "{info:?}");
    assert_ne!(&refined.stage_vectors()[..2], &[0.3, -0.2]);
}

#[test]
fn a_trajectory_is_used_stage_by_stage_with_aux_in_closed_form() {
    let mut ocp = Pendulum {
        bound: Some(1.5),
        ..Pendulum::default()
    };
    let n = 8;
    let traj: Vec<f64> = (0..n).map(|l| 0.1 * l as f64 - 0.3).collect();
    let mut s = Solver::new(ocp.dims(), settings(50)).unwrap();
    s.initialize_with(&mut ocp, 0.0, &[0.2, 0.0], InitialGuess::Trajectory(&traj))
        .unwrap();
    let nw = ocp.dims().nw();
    for (l, w) in s.stage_vectors().chunks_exact(nw).enumerate() {
        assert_eq!(w[0], traj[l], "stage {l}");
        // nu = sqrt(umax^2 - u^2), lambda_in = r / (2 nu): the closed-form start.
        let nu = (1.5f64 * 1.5 - traj[l] * traj[l]).sqrt();
        assert!((w[1] - nu).abs() < 1e-12, "stage {l}: {w:?}");
        assert!(
            (w[2] - ocp.r_aux / (2.0 * nu)).abs() < 1e-12,
            "stage {l}: {w:?}"
        );
    }
    // The predicted states are those of the trajectory (Euler on the initial grid).
    let (mut x, dtau) = (vec![0.2, 0.0], 1.0 / n as f64);
    for l in 0..n {
        let w = s.stage_vector(l).unwrap().to_vec();
        let mut dx = [0.0; 2];
        ocp.dynamics(0.0, &x, &w, &mut dx);
        for i in 0..2 {
            x[i] += dtau * dx[i];
        }
        let got = &s.states()[l * 2..l * 2 + 2];
        assert!((got[0] - x[0]).abs() < 1e-12 && (got[1] - x[1]).abs() < 1e-12);
    }
}

#[test]
fn a_bad_guess_is_refused_and_changes_nothing() {
    let mut ocp = Lq::default();
    let mut s = Solver::new(ocp.dims(), settings(50)).unwrap();
    s.initialize(&mut ocp, 0.0, &[0.0, 0.0]).unwrap();
    let before = s.stage_vectors().to_vec();
    assert_eq!(
        s.initialize_with(&mut ocp, 0.0, &[0.0, 0.0], InitialGuess::Controls(&[1.0])),
        Err(InitError::DimensionMismatch {
            what: "guess",
            expected: 2,
            found: 1
        })
    );
    assert_eq!(
        s.initialize_with(
            &mut ocp,
            0.0,
            &[0.0, 0.0],
            InitialGuess::Trajectory(&[0.0; 15])
        ),
        Err(InitError::DimensionMismatch {
            what: "guess",
            expected: 16,
            found: 15
        })
    );
    assert_eq!(
        s.initialize_with(
            &mut ocp,
            0.0,
            &[0.0, 0.0],
            InitialGuess::Controls(&[f64::NAN, 0.0])
        ),
        Err(InitError::NonFiniteGuess)
    );
    assert_eq!(s.stage_vectors(), &before[..]);
}

#[test]
fn per_agent_initial_controls_replace_u_des() {
    let mut c = Composition::new();
    let a = c
        .add_agent(PointMass::plain(), AddOptions::named("a"))
        .unwrap();
    let limit = c
        .add_constraint(
            InputLimit::boxed(Method::Auxiliary),
            a,
            AddOptions::default(),
        )
        .unwrap();
    let nw = c.dims().nw();
    let mut w = vec![0.0; nw];
    c.initial_guess(&mut w);
    let u_des = &PM_DEFAULTS[common::pm::U_DES..common::pm::U_DES + 2];
    assert_eq!(&w[..2], u_des, "u_des by default");
    c.set_initial_controls(a, Some(&[0.5, -0.5])).unwrap();
    c.initial_guess(&mut w);
    assert_eq!(&w[..2], &[0.5, -0.5]);
    // The solver starts from them: with zero iterations they are the controls of U.
    let mut s = Solver::new(c.dims(), settings(0)).unwrap();
    let x0 = vec![0.0; c.dims().nx];
    s.initialize(&mut c, 0.0, &x0).unwrap();
    assert_eq!(s.control(), &[0.5, -0.5]);
    c.set_initial_controls(a, None).unwrap();
    c.initial_guess(&mut w);
    assert_eq!(&w[..2], u_des);
    // Refusals name the problem and change nothing.
    assert!(matches!(
        c.set_initial_controls(a, Some(&[1.0])),
        Err(ComposeError::ControlLength {
            expected: 2,
            found: 1,
            ..
        })
    ));
    assert!(matches!(
        c.set_initial_controls(a, Some(&[1.0, f64::INFINITY])),
        Err(ComposeError::NonFiniteControl { index: 1, .. })
    ));
    assert!(matches!(
        c.set_initial_controls(limit, Some(&[1.0, 1.0])),
        Err(ComposeError::NotAnAgent { .. })
    ));
    c.initial_guess(&mut w);
    assert_eq!(&w[..2], u_des);
}

#[test]
fn the_constructors_are_valid_and_follow_their_rules() {
    let s = Settings::fixed_horizon(2.0, 40, 0.005);
    assert_eq!(s.validate(), Ok(vec![]));
    assert_eq!((s.horizon, s.stages, s.dt, s.alpha), (2.0, 40, 0.005, 0.0));
    assert!((s.zeta * s.dt - 0.5).abs() < 1e-12);
    let g = Settings::growing_horizon(2.0, 40, 0.005, 3.0);
    assert_eq!(g.alpha, 3.0);
    assert_eq!(Settings { alpha: 0.0, ..g }, s);
    assert_eq!(Settings::thesis_pose_tracking(), Settings::default());
    let zero = Settings {
        init_max_iterations: 0,
        ..s
    };
    assert_eq!(zero.validate(), Ok(vec![]), "0 iterations is valid");
}
