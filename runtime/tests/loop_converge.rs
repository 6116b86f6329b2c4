//! Closed loops on small problems: convergence to the target, robustness (NaN measurements
//! from a hook or a plant, refused events), events from the thread-safe queue, the record's
//! accessors, and an outer target position control loop (thesis (5.43)) through the per-step
//! hook.

mod common;
mod loop_common;

use common::{InputLimit, Method, PointMass};
use denmpc::closed_loop::{ClosedLoop, Fallback, LoopError, LoopEvent, StepStatus};
use denmpc::event;
use denmpc::sim::Plant;
use denmpc::solver::UpdateError;
use denmpc::{AddOptions, Composition, Event, Handle, Ocp, Settings};
use loop_common::{limited_params, plain_params, settings};

/// One point mass tracking `(1, -1)` with an auxiliary-variable input limit.
fn single() -> (ClosedLoop, Handle) {
    single_with(settings())
}

/// [`single`] with these settings.
fn single_with(settings: Settings) -> (ClosedLoop, Handle) {
    let mut c = Composition::new();
    let a = c
        .add_agent(
            PointMass::plain(),
            AddOptions::named("a").with_params(plain_params(1.0, -1.0)),
        )
        .unwrap();
    c.add_constraint(
        InputLimit::boxed(Method::Auxiliary),
        a,
        AddOptions::default(),
    )
    .unwrap();
    let mut sim = ClosedLoop::new(c, settings).unwrap();
    let plant = Plant::new(PointMass::plain(), &[0.0; 4]).unwrap();
    sim.add_plant(a, plant).unwrap();
    (sim, a)
}

#[test]
fn converges_to_the_target() {
    let (mut sim, a) = single();
    let s = sim.run(12.0).unwrap();
    assert_eq!(s.steps, 1200);
    assert_eq!((s.refused, s.recoveries), (0, 0));
    let x = sim.plant(a).unwrap().state();
    assert!(
        (x[0] - 1.0).abs() < 1e-3 && (x[1] + 1.0).abs() < 1e-3,
        "{x:?}"
    );
    assert!(x[2].hypot(x[3]) < 1e-3);
    assert!(s.final_f_norm < 1e-5, "{s:?}");
    // The input limit |u| <= 1 held (auxiliary variables are a hard constraint, to the
    // continuation's accuracy).
    let r = sim.record();
    for name in ["ux", "uy"] {
        let u = r.control("a", name).unwrap();
        assert!(u.iter().all(|v| v.abs() <= 1.0 + 1e-3), "{name}");
        assert!(
            u.iter().any(|v| v.abs() > 0.5),
            "{name}: the limit was approached"
        );
    }
    // Record accessors.
    assert_eq!(r.time().len(), 1200);
    assert_eq!(r.x_at(0).unwrap(), &[0.0; 4]);
    assert_eq!(r.state("a", "x").unwrap()[1199], r.x_at(1199).unwrap()[0]);
    assert!(r.state("a", "nope").is_none() && r.state("b", "x").is_none());
    let csv = r.to_csv();
    assert!(csv.starts_with("t,a.x,a.y,a.vx,a.vy,a.ux,a.uy,f_norm"));
    assert_eq!(csv.lines().count(), 1201);
    assert!(s.update_p50 <= s.update_p99 && s.update_p99 <= s.update_max);
}

#[test]
fn nan_measurements_are_refused_with_a_fallback_and_the_loop_recovers() {
    for fallback in [Fallback::KeepLast, Fallback::Zero] {
        let (mut sim, a) = single();
        sim.set_fallback(fallback);
        // Injected sensor fault: steps 100..105 see a NaN.
        sim.set_hook(|ctx| {
            if (100..105).contains(&ctx.step) {
                ctx.x[0] = f64::NAN;
            }
        });
        sim.run(2.0).unwrap();
        // A plant fault: its state becomes NaN for three steps.
        let good = sim.plant(a).unwrap().state().to_vec();
        sim.plant_mut(a)
            .unwrap()
            .set_state(&[f64::NAN, 0.0, 0.0, 0.0])
            .unwrap();
        for _ in 0..3 {
            let rep = sim.step();
            assert_eq!(
                rep.status,
                StepStatus::Refused(UpdateError::NonFiniteMeasurement)
            );
        }
        sim.plant_mut(a).unwrap().set_state(&good).unwrap();
        let s = sim.run(10.0).unwrap();

        let r = sim.record();
        let refused: Vec<usize> = (0..r.len())
            .filter(|&k| matches!(r.status()[k], StepStatus::Refused(_)))
            .collect();
        assert_eq!(refused, [100, 101, 102, 103, 104, 200, 201, 202]);
        assert_eq!(s.refused, 8);
        let u = r.u_at(101).unwrap();
        match fallback {
            Fallback::KeepLast => assert_eq!(u, r.u_at(99).unwrap()),
            Fallback::Zero => assert_eq!(u, &[0.0, 0.0]),
        }
        assert!(r.f_norm()[101].is_nan());
        let x = sim.plant(a).unwrap().state();
        assert!(
            (x[0] - 1.0).abs() < 1e-2 && (x[1] + 1.0).abs() < 1e-2,
            "{x:?}"
        );
    }
}

#[test]
fn refused_events_are_logged_and_change_nothing() {
    let (mut sim, a) = single();
    // An agent without a plant, a plant that does not fit, a missing target.
    sim.schedule(
        0.5,
        Event::AddAgent {
            component: PointMass::plain(),
            options: AddOptions::named("ghost"),
        },
    )
    .unwrap();
    let wrong = Plant::new(Box::new(common::Damping), &[]);
    assert!(wrong.is_err(), "a constraint is no plant");
    sim.schedule(
        0.5,
        Event::Remove {
            target: "nobody".into(),
        },
    )
    .unwrap();
    sim.schedule(
        0.5,
        LoopEvent::SetPlantParam {
            agent: "a".into(),
            name: "m".into(),
            values: vec![1.0, 2.0],
        },
    )
    .unwrap();
    assert!(matches!(
        sim.schedule(f64::NAN, Event::Remove { target: "a".into() }),
        Err(LoopError::InvalidTime(t)) if t.is_nan()
    ));
    let dims = sim.composition().dims();
    let s = sim.run(1.0).unwrap();
    assert_eq!(sim.event_log().len(), 3);
    assert!(sim.event_log().iter().all(|e| e.result.is_err()));
    assert!(matches!(
        sim.event_log()[0].result,
        Err(LoopError::NoPlantFor(Some(ref n))) if n == "ghost"
    ));
    assert_eq!(s.events_failed, 3);
    assert!(sim.adopt_log().is_empty());
    assert_eq!(sim.composition().dims(), dims);
    assert_eq!(s.refused, 0);
    let _ = a;
}

#[test]
fn queued_events_with_a_staged_plant() {
    let (mut sim, a) = single();
    let (tx, rx) = event::channel();
    sim.set_receiver(rx);
    sim.stage_plant(
        "b",
        Plant::new(PointMass::limited(), &[0.0, 1.0, 0.0, 0.0]).unwrap(),
    );
    sim.run(1.0).unwrap();
    let producer = std::thread::spawn(move || {
        tx.send(Event::AddAgent {
            component: PointMass::limited(),
            options: AddOptions::named("b").with_params(limited_params(-1.0, 1.0)),
        })
        .unwrap();
        tx.send(Event::AddCoupling {
            component: Box::new(common::Distance),
            i: "a".into(),
            j: "b".into(),
            options: AddOptions::default().with_params(loop_common::distance_params(1.0)),
        })
        .unwrap();
    });
    producer.join().unwrap();
    let s = sim.run(10.0).unwrap();
    assert_eq!(s.events_applied, 2);
    let adopt = &sim.adopt_log()[0];
    assert_eq!(adopt.step, 100);
    let info = adopt.result.unwrap();
    assert!(info.g_carried && !info.cold);
    // The coupling (distance 1) pulls the pair together against their targets 2.8 apart.
    let b = sim.composition().handle("b").unwrap();
    let (xa, xb) = (sim.plant(a).unwrap().state(), sim.plant(b).unwrap().state());
    let d = (xa[0] - xb[0]).hypot(xa[1] - xb[1]);
    assert!(d > 1.0 && d < 2.0, "{xa:?} {xb:?}");
    assert!(
        xb[0] < -0.3 && xb[1] > 0.3,
        "b went towards its target: {xb:?}"
    );
    let r = sim.record();
    assert_eq!(r.segments().len(), 2);
    assert_eq!(r.agent_names(), ["a", "b"]);
    let bx = r.state("b", "x").unwrap();
    assert!(bx[99].is_nan() && bx[100] == 0.0);
    assert!(s.final_f_norm < 1e-3);
}

/// Target position control (thesis §5.4, (5.43)): the target moves at constant speed; the
/// controller tracks `x_des` with a constant lag; an outer PI loop on the position error,
/// `x_des = p_target + kp e + ki int e`, shrinks it (the P part by `1 / (1 + kp)`) and removes
/// it over time (the I part; with the thesis's `ki = 0.001` that takes minutes, so a larger
/// `ki` shows it here). The hook changes `x_des` every step through a resolved parameter
/// index (no allocation).
#[test]
fn target_position_control_removes_the_tracking_lag() {
    let lag = |gains: Option<(f64, f64)>| -> f64 {
        let (mut sim, a) = single();
        let target = sim.param_index(a, "x_des").unwrap();
        let mut integral = [0.0; 2];
        let dt = settings().dt;
        sim.set_hook(move |ctx| {
            let p = [0.2 * ctx.t, 0.0];
            let mut des = [p[0], p[1], 0.2, 0.0];
            if let Some((kp, ki)) = gains {
                for k in 0..2 {
                    let e = p[k] - ctx.x[k];
                    integral[k] += e * dt;
                    des[k] = p[k] + kp * e + ki * integral[k];
                }
            }
            ctx.set_param(target, &des).unwrap();
        });
        sim.track_param(a, "x_des").unwrap();
        sim.run(20.0).unwrap();
        let r = sim.record();
        let (x, t) = (r.state("a", "x").unwrap(), r.time());
        let k = r.len() - 1;
        (0.2 * t[k] - x[k]).abs()
    };
    let (without, thesis, integral) = (lag(None), lag(Some((2.0, 0.001))), lag(Some((2.0, 0.5))));
    eprintln!(
        "tracking lag without TPC {without:.4}, kp 2 ki 0.001: {thesis:.4}, kp 2 ki 0.5: {integral:.5}"
    );
    assert!(thesis < 0.4 * without, "{thesis} vs {without}");
    assert!(integral < 0.05 * without, "{integral} vs {without}");
}

#[test]
fn setup_errors() {
    let (mut sim, a) = single();
    let err = sim
        .add_plant(a, Plant::new(PointMass::plain(), &[0.0; 4]).unwrap())
        .unwrap_err();
    assert!(
        matches!(&err, LoopError::DuplicatePlant(w) if w.handle == Some(a)),
        "{err:?}"
    );
    let mut c = Composition::new();
    c.add_agent(PointMass::plain(), AddOptions::named("x"))
        .unwrap();
    let mut bare = ClosedLoop::new(c, Settings::default()).unwrap();
    let err = bare.start().unwrap_err();
    assert!(matches!(err, LoopError::MissingPlant(_)));
    // Errors name agents by the name given at add time, not by handle.
    assert_eq!(
        err.to_string(),
        "agent `x` (PointMass) has no plant (attach one with `ClosedLoop::add_plant`)"
    );
    // A step without plants does not panic either.
    let rep = bare.step();
    assert!(matches!(rep.status, StepStatus::Refused(_)));
    assert!(matches!(
        ClosedLoop::new(
            Composition::new(),
            Settings {
                dt: -1.0,
                ..settings()
            }
        ),
        Err(LoopError::Settings(_))
    ));
    sim.start().unwrap();
    assert_eq!(sim.track_param(a, "x_des"), Err(LoopError::AlreadyStarted));
}

/// A faulty agent (mass 0 in model and plant: the dynamics divide by zero) joins by an event:
/// the warm start and the cold initialisation both fail, the loop applies the fallback (no
/// panic), its plant turns NaN; removing the agent by a later event (applied although the
/// measurement is NaN, the adoption waits for a finite one) brings the loop back.
#[test]
fn a_faulty_agent_is_survived_and_removed() {
    let (mut sim, a) = single();
    let mut bad = plain_params(0.0, 0.0);
    bad[common::pm::M] = 0.0;
    let plant = Plant::new(PointMass::plain(), &[0.5, 0.5, 0.0, 0.0])
        .unwrap()
        .with_param("m", &[0.0])
        .unwrap();
    sim.schedule(
        1.0,
        LoopEvent::AddAgent {
            component: PointMass::plain(),
            options: AddOptions::named("bad").with_params(bad),
            plant,
        },
    )
    .unwrap();
    sim.schedule(
        2.0,
        Event::Remove {
            target: "bad".into(),
        },
    )
    .unwrap();
    let s = sim.run(12.0).unwrap();
    let r = sim.record();
    let refused: Vec<usize> = (0..r.len())
        .filter(|&k| matches!(r.status()[k], StepStatus::Refused(_)))
        .collect();
    assert_eq!(refused, (100..200).collect::<Vec<_>>());
    assert_eq!(s.refused, 100);
    let log = sim.adopt_log();
    assert_eq!(log.len(), 2);
    assert_eq!(
        (log[0].step, &log[0].result, log[0].rebuilt),
        (
            100,
            &Err(denmpc::solver::AdoptError::NonFiniteResidual),
            Some(false)
        )
    );
    assert_eq!((log[1].step, log[1].rebuilt), (200, Some(true)));
    assert!(r.state("bad", "x").unwrap()[150].is_nan());
    let x = sim.plant(a).unwrap().state();
    assert!(
        (x[0] - 1.0).abs() < 1e-2 && (x[1] + 1.0).abs() < 1e-2,
        "{x:?}"
    );
}

#[test]
fn set_param_at_checks_like_set_param() {
    let mut c = Composition::new();
    let a = c
        .add_agent(PointMass::plain(), AddOptions::named("a"))
        .unwrap();
    let lim = c
        .add_constraint(InputLimit::boxed(Method::Barrier), a, AddOptions::default())
        .unwrap();
    let x_des = c.param_index(a, "x_des").unwrap();
    c.set_param_at(x_des, &[1.0, 2.0, 3.0, 4.0]).unwrap();
    assert_eq!(c.param(a, "x_des").unwrap(), &[1.0, 2.0, 3.0, 4.0]);
    assert_eq!(c.param_at(x_des).unwrap(), &[1.0, 2.0, 3.0, 4.0]);
    let before = c.all_params().to_vec();
    assert!(c.set_param_at(x_des, &[1.0]).is_err());
    assert!(c.set_param_at(x_des, &[f64::NAN, 0.0, 0.0, 0.0]).is_err());
    let delta = c.param_index(lim, "delta").unwrap();
    assert!(matches!(
        c.set_param_at(delta, &[-1.0]),
        Err(denmpc::ComposeError::InvalidMethodParam { .. })
    ));
    assert_eq!(c.all_params(), &before[..]);
    c.set_param_at(delta, &[0.05]).unwrap();
    assert_eq!(c.param(lim, "delta").unwrap(), &[0.05]);
    // A stale index (component removed) is refused.
    c.remove(lim).unwrap();
    assert!(c.set_param_at(delta, &[0.05]).is_err());
    assert!(c.param_index(a, "nope").is_err());
}

/// A parameter event (a target step) restarts the solver cold under `Regrow`, keeps the warm
/// start under `Never`, and under `Fallback` restarts only if the held solution's `||F||`
/// under the new parameters is above the threshold; that restart is reported with the
/// residual and the threshold, in the phase log and in one line.
#[test]
fn parameter_events_restart_only_where_the_setting_says() {
    use denmpc::solver::EventRestart;
    for (restart, expected) in [
        (EventRestart::Never, false),
        (EventRestart::Regrow, true),
        (EventRestart::Fallback { max_residual: 10.0 }, false),
        (
            EventRestart::Fallback {
                max_residual: 1e-12,
            },
            true,
        ),
    ] {
        let settings = Settings {
            event_restart: restart,
            ..settings()
        };
        let (mut sim, _) = single_with(settings);
        sim.schedule(
            1.0,
            Event::SetParam {
                target: "a".into(),
                name: "x_des".into(),
                values: vec![0.0, 0.0, 0.0, 0.0],
            },
        )
        .unwrap();
        sim.run(1.5).unwrap();
        let restarted: Vec<bool> = sim.phase_log().iter().map(|p| p.restarted).collect();
        assert_eq!(restarted, [expected], "{restart:?}");
        let fallback = sim.phase_log()[0].fallback;
        let lines = sim.fallback_lines();
        if let EventRestart::Fallback { max_residual } = restart {
            assert_eq!(fallback.is_some(), expected, "{restart:?}");
            if let Some(fb) = fallback {
                assert!(fb.f_norm > max_residual && fb.max_residual == max_residual);
                assert_eq!(lines.len(), 1, "{lines:?}");
                assert!(
                    lines[0].contains("SetParam") && lines[0].contains("1.000e-12"),
                    "{lines:?}"
                );
            }
        } else {
            assert_eq!(fallback, None);
        }
        if fallback.is_none() {
            assert!(lines.is_empty(), "{lines:?}");
        }
    }
}

/// The loop's adaptive reward (`ClosedLoop::adapt_rewards`): the auxiliary block's written
/// reward becomes the floor, the reward starts 1e4 times higher, falls while the loop tracks
/// and never rises or goes below the floor; only before the start.
#[test]
fn adapted_reward_starts_high_and_falls_to_the_written_reward() {
    // The tests' zeta of 10: the fall does not depend on the continuation's rate (under the
    // rule tied to zeta the reward crawled here, 500 to 439 in 5 s). It takes ln(1e4) = 9.2
    // horizons (1 s) to reach the floor.
    let (mut sim, _) = single_with(settings());
    let limit = sim.composition().handles()[1];
    let written = sim.composition().param(limit, "r").unwrap()[0];
    assert_eq!(sim.adapt_rewards().unwrap(), 1, "the input limit's block");
    assert_eq!(
        sim.adapt_rewards().unwrap(),
        1,
        "adapting twice adds nothing"
    );
    sim.track_param(limit, "r").unwrap();
    assert_eq!(
        sim.composition().param(limit, "r").unwrap()[0],
        1e4 * written,
        "set before the initialisation"
    );
    let summary = sim.run(10.0).unwrap();
    assert_eq!(summary.recoveries, 0);
    let r = sim.record();
    // An unnamed component is labelled by its handle.
    let rewards = r.param(&format!("{limit}.r"), 0).unwrap();
    assert_eq!(rewards[0], 1e4 * written);
    assert!(rewards.windows(2).all(|w| w[1] <= w[0]), "never rises");
    assert!(rewards.iter().all(|&v| v >= written));
    assert_eq!(*rewards.last().unwrap(), written, "reaches the floor");
    assert!(matches!(
        sim.adapt_rewards(),
        Err(LoopError::AlreadyStarted)
    ));
}
