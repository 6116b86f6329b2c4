//! (e) The composed OCP functions and the polling of the event sources allocate nothing, also
//! after a series of structural events.

mod common;

use common::{Damping, Distance, InputLimit, Method, PointMass, Rng};
use denmpc::alloc_counter::{CountingAllocator, allocations};
use denmpc::event::{self, TimedEvents};
use denmpc::{AddOptions, Composition, Event, Ocp};

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

/// Two agents with all three inequality methods, an equality constraint and a coupling, after
/// adds and removes (so that the slots and the parameter block have been reshuffled).
fn composition() -> Composition {
    let mut c = Composition::new();
    let gone = c
        .add_agent(PointMass::limited(), AddOptions::default())
        .unwrap();
    let a1 = c
        .add_agent(PointMass::limited(), AddOptions::default())
        .unwrap();
    c.add_coupling(Box::new(Distance), gone, a1, AddOptions::default())
        .unwrap();
    let a2 = c
        .add_agent(PointMass::plain(), AddOptions::default())
        .unwrap();
    for (m, a) in [
        (Method::Barrier, a1),
        (Method::Auxiliary, a2),
        (Method::Sigmoid, a2),
    ] {
        c.add_constraint(InputLimit::boxed(m), a, AddOptions::default())
            .unwrap();
    }
    c.add_constraint(Box::new(Damping), a1, AddOptions::default())
        .unwrap();
    c.remove(gone).unwrap();
    c.add_coupling(Box::new(Distance), a2, a1, AddOptions::default())
        .unwrap();
    c
}

#[test]
fn ocp_methods_and_event_polling_do_not_allocate() {
    let mut c = composition();
    let d = c.dims();
    assert!(d.naux > 0 && d.neq > 0);
    let mut rng = Rng(5);
    let x = rng.vec(d.nx, -1.0, 1.0);
    let mut w = rng.vec(d.nw(), -0.9, 0.9);
    let lam = rng.vec(d.nx, -1.0, 1.0);
    let (mut dx, mut dhdx, mut lambda_n) = (vec![0.0; d.nx], vec![0.0; d.nx], vec![0.0; d.nx]);
    let mut residual = vec![0.0; d.nw()];
    let (_tx, rx) = event::channel();
    let mut timed = TimedEvents::new();
    timed
        .push(
            1e9,
            Event::Remove {
                target: "nobody".into(),
            },
        )
        .unwrap();

    let before = allocations();
    let mut acc = 0.0;
    for k in 0..10_000 {
        let t = f64::from(k) * 1e-3;
        assert!(rx.try_next().is_none());
        assert!(timed.pop_due(t).is_none());
        c.initial_guess(&mut w);
        c.init_aux(t, &x, &mut w);
        c.dynamics(t, &x, &w, &mut dx);
        c.final_costate(t, &x, &mut lambda_n);
        c.stage(t, &x, &w, None, &lam, &mut dhdx, &mut residual);
        c.project(&mut w);
        acc += c.hamiltonian(t, &x, &w, &lam) + c.final_cost(t, &x);
        acc += c.max_violation(t, &x, &w).map_or(0.0, |v| v.value);
        acc += residual[0] + dhdx[0] + dx[0] + lambda_n[0];
    }
    let n = allocations() - before;
    assert_eq!(n, 0, "{n} allocations in 10000 rounds");
    assert!(acc.is_finite());
    // The counter does count in this binary.
    let probe = std::hint::black_box(vec![0u8; 16]);
    assert!(allocations() > before);
    drop(probe);
}

/// The composition under the CMSC/GMRES solver in closed loop (explicit-Euler plant): the
/// optimality residual stays small, the agents approach their targets, the inputs respect their
/// limits up to the softness of the methods, and nothing allocates after initialisation.
#[test]
fn closed_loop_with_the_solver_converges_without_allocating() {
    use denmpc::{Settings, Solver};
    let mut c = Composition::new();
    let a1 = c
        .add_agent(PointMass::plain(), AddOptions::default())
        .unwrap();
    let a2 = c
        .add_agent(PointMass::limited(), AddOptions::default())
        .unwrap();
    c.set_param(a2, "x_des", &[-1.0, 1.0, 0.0, 0.0]).unwrap();
    c.add_constraint(
        InputLimit::boxed(Method::Barrier),
        a1,
        AddOptions::default(),
    )
    .unwrap();
    c.add_constraint(
        InputLimit::boxed(Method::Auxiliary),
        a2,
        AddOptions::default(),
    )
    .unwrap();
    c.add_constraint(
        InputLimit::boxed(Method::Sigmoid),
        a2,
        AddOptions::default(),
    )
    .unwrap();
    c.add_coupling(Box::new(Distance), a1, a2, AddOptions::default())
        .unwrap();
    let d = c.dims();
    let settings = Settings {
        zeta: 10.0,
        dt: 0.01,
        ..Settings::default()
    };
    let mut solver = Solver::new(d, settings).unwrap();
    let mut x = vec![0.0; d.nx];
    x[4] = 0.3;
    let mut dx = vec![0.0; d.nx];
    let mut w = vec![0.0; d.nw()];
    solver.initialize(&mut c, 0.0, &x).unwrap();
    let before = allocations();
    let mut worst_f: f64 = 0.0;
    let mut worst_u: f64 = 0.0;
    let mut last_f = f64::NAN;
    for k in 0..1000 {
        let t = f64::from(k) * settings.dt;
        let info = solver.update(&mut c, t, &x).unwrap();
        if k >= 50 {
            worst_f = worst_f.max(info.f_norm);
        }
        last_f = info.f_norm;
        w[..d.nu].copy_from_slice(&solver.control()[..d.nu]);
        worst_u = w[..d.nu].iter().fold(worst_u, |m, u| m.max(u.abs()));
        c.dynamics(t, &x, &w, &mut dx);
        for (xi, di) in x.iter_mut().zip(&dx) {
            *xi += settings.dt * di;
        }
    }
    assert_eq!(allocations() - before, 0);
    // Tracking error of the continuation during the transient (about 2e-2 here), then the
    // residual decays to the optimum of the steady state.
    assert!(worst_f < 5e-2, "||F|| reached {worst_f}");
    assert!(last_f < 1e-6, "final ||F|| = {last_f}");
    assert!(worst_u < 1.05, "|u| reached {worst_u}");
    // At rest, closer to the targets than at the start (the couplings pull the agents towards
    // distance d and offset o, so not onto them).
    assert!(
        x[2..4].iter().chain(&x[6..8]).all(|v| v.abs() < 1e-2),
        "{x:?}"
    );
    let err1 = ((x[0] - 1.0).powi(2) + (x[1] + 1.0).powi(2)).sqrt();
    let err2 = ((x[4] + 1.0).powi(2) + (x[5] - 1.0).powi(2)).sqrt();
    assert!(err1 < 1.0 && err2 < 1.2, "{x:?}");
}
