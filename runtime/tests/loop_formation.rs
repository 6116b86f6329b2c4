//! A runtime-formation-like event sequence (thesis §7.5.3) with hand-written components:
//! two point masses tracking the same point keep apart by a sigmoid collision-avoidance
//! coupling (a line of two); a third agent with two couplings joins at `T1` (a triangle of
//! three) and leaves at `T2` (a line again). The solver is never cold-started: the horizon
//! clock runs on, the staying agents' control is continuous across the events, and `||F||`
//! right after each event is bounded by that of a cold restart at the same instant.

mod common;

use common::{Distance, InputLimit, Method, PM_DEFAULTS, PointMass, dist, pm};
use denmpc::closed_loop::{ClosedLoop, LoopEvent, StepStatus};
use denmpc::sim::Plant;
use denmpc::solver::{EventPolish, EventRestart, EventStart};
use denmpc::{AddOptions, ComponentRef, Composition, Event, Handle, Ocp, Settings, Solver};

const T1: f64 = 3.0;
const T2: f64 = 8.0;

/// Point mass tracking the origin at rest, isotropic weights, `u_des = 0`.
fn agent_params() -> Vec<f64> {
    let mut p = PM_DEFAULTS[..17].to_vec();
    p[pm::X_DES..pm::X_DES + 4].fill(0.0);
    p[pm::U_DES..pm::U_DES + 2].fill(0.0);
    p[pm::Q..pm::Q + 4].copy_from_slice(&[2.0, 2.0, 1.0, 1.0]);
    p[pm::R..pm::R + 2].copy_from_slice(&[0.5, 0.5]);
    // No terminal cost: it would pull towards the common target without the (stage-only)
    // collision avoidance and, with the growing horizon, into the local minimum at distance 0.
    p[pm::QF..pm::QF + 4].fill(0.0);
    p
}

/// Pure collision avoidance: only the sigmoid `kH sig(d_min^2 - r^2, kA)`, d_min 1.5, kH 4,
/// kA 2 (as (7.45)).
fn ca_params() -> Vec<f64> {
    let mut p = common::DISTANCE_DEFAULTS.to_vec();
    for k in [dist::W_D, dist::W_F, dist::W_U, dist::W_V] {
        p[k] = 0.0;
    }
    p[dist::D_MIN] = 1.5;
    p[dist::KAPPA_H] = 4.0;
    p[dist::KAPPA_A] = 2.0;
    p
}

fn settings() -> Settings {
    // runtime-formation: N 10, T 3, h 1e-3, zeta 10, dt 0.01, kmax 6, alpha 2, rtol 0.1.
    Settings {
        stages: 10,
        horizon: 3.0,
        fd_step: 1e-3,
        zeta: 10.0,
        dt: 0.01,
        kmax: 6,
        alpha: 2.0,
        rtol: 0.1,
        // The warm start these tests examine: the zero-horizon copy, no polish, never a
        // restart (the thesis's rule; the defaults add the horizon start, the polish and the
        // fallback restart, which the tests that examine them set).
        event_start: EventStart::ZeroHorizon,
        event_polish: EventPolish::OFF,
        event_restart: EventRestart::Never,
        ..Settings::default()
    }
}

fn add_agent(c: &mut Composition, name: &str) -> Handle {
    let a = c
        .add_agent(
            PointMass::plain(),
            AddOptions::named(name).with_params(agent_params()),
        )
        .unwrap();
    c.add_constraint(InputLimit::boxed(Method::Barrier), a, AddOptions::default())
        .unwrap();
    a
}

fn couple(c: &mut Composition, i: Handle, j: Handle) {
    c.add_coupling(
        Box::new(Distance),
        i,
        j,
        AddOptions::default().with_params(ca_params()),
    )
    .unwrap();
}

fn events_add() -> Vec<LoopEvent> {
    vec![
        LoopEvent::AddAgent {
            component: PointMass::plain(),
            options: AddOptions::named("uav3").with_params(agent_params()),
            plant: Plant::new(PointMass::plain(), &[0.0, 1.6, 0.0, 0.0]).unwrap(),
        },
        Event::AddConstraint {
            component: InputLimit::boxed(Method::Barrier),
            agent: "uav3".into(),
            options: AddOptions::default(),
        }
        .into(),
        Event::AddCoupling {
            component: Box::new(Distance),
            i: "uav1".into(),
            j: "uav3".into(),
            options: AddOptions::default().with_params(ca_params()),
        }
        .into(),
        Event::AddCoupling {
            component: Box::new(Distance),
            i: "uav2".into(),
            j: "uav3".into(),
            options: AddOptions::default().with_params(ca_params()),
        }
        .into(),
    ]
}

/// `||F||` of a cold restart at `t` and the measured global `x` of `sim` in the current
/// structure (agents `n` = 2 or 3): a fresh composition of the same components, the
/// zero-horizon solution copied into every stage of the horizon the running solver has.
fn cold_f_norm(sim: &ClosedLoop, n: usize, t: f64, x: &[f64]) -> f64 {
    let mut c = Composition::new();
    let hs: Vec<Handle> = (1..=n)
        .map(|k| add_agent(&mut c, &format!("uav{k}")))
        .collect();
    for i in 0..n {
        for j in i + 1..n {
            couple(&mut c, hs[i], hs[j]);
        }
    }
    assert_eq!(c.dims(), sim.composition().dims());
    let cold = Settings {
        alpha: 0.0,
        horizon: sim.solver().horizon_length(t),
        ..settings()
    };
    let mut s = Solver::new(c.dims(), cold).unwrap();
    s.initialize(&mut c, t, x).unwrap();
    s.f_norm()
}

fn distance(r: &denmpc::closed_loop::Record, a: &str, b: &str, k: usize) -> f64 {
    let p = |n: &str, s: &str| r.state(n, s).unwrap()[k];
    (p(a, "x") - p(b, "x")).hypot(p(a, "y") - p(b, "y"))
}

/// What one run of the scenario measured.
struct Outcome {
    f_before: [f64; 2],
    f_after: [f64; 2],
    f_cold: [f64; 2],
    refine_iterations: usize,
    f_unrefined: f64,
    add_elapsed: std::time::Duration,
    adopt_elapsed: std::time::Duration,
    distances: (f64, [f64; 3], f64),
}

fn scenario(refine: usize) -> Outcome {
    let settings = Settings {
        event_refine_iterations: refine,
        // The thesis's warm start (what this test checks: the staying agents' control continuous).
        event_start: EventStart::ZeroHorizon,
        event_polish: EventPolish {
            iterations: 0,
            kmax: 0,
        },
        ..settings()
    };
    let dt = settings.dt;
    let mut c = Composition::new();
    let a1 = add_agent(&mut c, "uav1");
    let a2 = add_agent(&mut c, "uav2");
    couple(&mut c, a1, a2);
    let mut sim = ClosedLoop::new(c, settings).unwrap();
    sim.add_plant(
        a1,
        Plant::new(PointMass::plain(), &[-0.7, 0.0, 0.0, 0.0]).unwrap(),
    )
    .unwrap();
    sim.add_plant(
        a2,
        Plant::new(PointMass::plain(), &[0.7, 0.3, 0.0, 0.0]).unwrap(),
    )
    .unwrap();
    for e in events_add() {
        sim.schedule(T1, e).unwrap();
    }
    sim.schedule(
        T2,
        Event::Remove {
            target: ComponentRef::from("uav3"),
        },
    )
    .unwrap();
    sim.reserve((12.0 / dt) as usize + 1);

    let mut f_before = [0.0; 2];
    let mut f_after = [0.0; 2];
    let mut f_cold = [0.0; 2];
    let mut event_steps = [0; 2];
    let mut refine_iterations = 0;
    let mut f_unrefined = 0.0;
    for (e, (t_event, n_after)) in [(T1, 3), (T2, 2)].into_iter().enumerate() {
        while sim.time() < t_event - 0.5 * dt {
            sim.step();
        }
        // U(t_event) as predicted before the event: the staying agents' next control.
        let u_pred = sim.solver().stage_vector(0).unwrap()[..4].to_vec();
        let k = sim.record().len();
        let t = sim.time();
        let rep = sim.step();
        assert_eq!(rep.events, if e == 0 { 4 } else { 1 });
        let adopt = sim.adopt_log()[e].clone();
        let info = adopt.result.unwrap();
        assert_eq!(adopt.step, k);
        assert!(!info.cold && info.g_carried, "{info:?}");
        // Continuity: the staying agents (the first two, in both layouts) apply exactly what
        // the solver had planned before the event.
        assert_eq!(&sim.record().u_at(k).unwrap()[..4], &u_pred[..]);
        let x = sim.record().x_at(k).unwrap().to_vec();
        f_before[e] = info.f_norm_before;
        f_after[e] = info.f_norm;
        f_cold[e] = cold_f_norm(&sim, n_after, t, &x);
        event_steps[e] = k;
        if e == 0 {
            refine_iterations = info.refine_iterations;
            f_unrefined = info.f_norm_unrefined;
        }
    }
    let summary = sim.run(4.0).unwrap();
    eprintln!(
        "update time mean {:?}, p50 {:?}, p99 {:?}, max {:?}",
        summary.update_mean, summary.update_p50, summary.update_p99, summary.update_max
    );

    let r = sim.record();
    let f = r.f_norm();
    // No cold restart anywhere: the horizon clock started once, no recovery.
    assert_eq!(sim.solver().time_origin(), 0.0);
    assert!(r.status().iter().all(|s| matches!(
        s,
        StepStatus::Solved(st) if !matches!(st, denmpc::Status::Recovered { .. })
    )));
    // ||F|| decays again after each event (zeta = 10: by exp(-10) in 1 s, if it were linear).
    let settle = (1.0 / dt) as usize;
    for k in event_steps {
        assert!(f[k + settle] < 0.02 * f[k], "{} -> {}", f[k], f[k + settle]);
    }
    let [k1, k2] = event_steps;
    Outcome {
        f_before,
        f_after,
        f_cold,
        refine_iterations,
        f_unrefined,
        add_elapsed: sim.adopt_log()[0].elapsed,
        adopt_elapsed: sim.adopt_log()[0].result.unwrap().elapsed,
        distances: (
            distance(r, "uav1", "uav2", k1 - 1),
            [
                distance(r, "uav1", "uav2", k2 - 1),
                distance(r, "uav1", "uav3", k2 - 1),
                distance(r, "uav2", "uav3", k2 - 1),
            ],
            distance(r, "uav1", "uav2", r.len() - 1),
        ),
    }
}

/// The bound on `||F||` right after an event. The jump is set by the change of the problem:
/// the new (or removed) collision-avoidance forces act on the staying agents' costates over the
/// whole 3 s horizon, and the new agent starts from its zero-horizon plan. A cold restart at
/// the same instant and horizon (every agent re-initialised by the zero-horizon solve) faces
/// the same change, so its `||F||` is the reference: with the staying agents at rest in
/// formation their zero-horizon solution is close to their plan, and the two are of the same
/// size (measured: 14.1 vs 12.5 after the add, 8.4 vs 8.9 after the remove). A warm start that
/// damaged the carried solution would exceed it clearly; the bound allows 50 %. What a cold
/// restart loses is checked directly: the staying agents' control is continuous (bitwise the
/// planned one), the horizon clock runs on, and `||F||` decays by 50x within 1 s.
#[test]
fn add_and_remove_an_agent_with_two_couplings_without_cold_restart() {
    for refine in [0, 3] {
        let o = scenario(refine);
        eprintln!(
            "refine {refine} ({} it): add: ||F|| before {:.3e}, after {:.3e}, cold restart {:.3e}; \
             remove: before {:.3e}, after {:.3e}, cold {:.3e}; add event phase {:?} (solver {:?})",
            o.refine_iterations,
            o.f_before[0],
            o.f_after[0],
            o.f_cold[0],
            o.f_before[1],
            o.f_after[1],
            o.f_cold[1],
            o.add_elapsed,
            o.adopt_elapsed
        );
        for e in 0..2 {
            assert!(
                o.f_after[e] <= 1.5 * o.f_cold[e],
                "event {e}: {} vs cold {}",
                o.f_after[e],
                o.f_cold[e]
            );
        }
        if refine > 0 {
            assert!(o.refine_iterations > 0);
            assert!(
                o.f_after[0] < 0.9 * o.f_unrefined,
                "{} vs {}",
                o.f_after[0],
                o.f_unrefined
            );
        }
        // Geometry: line of two, triangle of three, line of two.
        let (d2, tri, d_end) = o.distances;
        eprintln!("distances: two {d2:.3}, three {tri:.3?}, two again {d_end:.3}");
        assert!(d2 > 1.0, "{d2}");
        let (lo, hi) = tri
            .iter()
            .fold((f64::MAX, 0.0f64), |(l, h), &d| (l.min(d), h.max(d)));
        assert!(hi - lo < 0.1 * hi, "not equilateral: {tri:?}");
        assert!(lo > 1.0);
        assert!((d_end - d2).abs() < 0.05 * d2, "{d_end} vs {d2}");
    }
}
