//! Architecture invariant: a closed loop does not allocate outside events. 10,000 control
//! updates of a three-agent formation whose constraints use all three inequality methods
//! (barrier and sigmoid input limits, auxiliary-variable speed and input limits, sigmoid
//! minimum distances), with RK4 plants with substeps, a post-step hook and seeded
//! disturbance, a per-step hook that moves a target through `set_param_at`, and an agent
//! added and removed by timed events, counted per step by the counting allocator.

mod common;
mod loop_common;

use common::PointMass;
use denmpc::alloc_counter::CountingAllocator;
use denmpc::closed_loop::{ClosedLoop, LoopEvent, StepStatus};
use denmpc::sim::{Disturbance, Integrator, Plant};
use denmpc::{ComponentRef, Event, Settings};
use loop_common::{add_third, pair};

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

fn plant(component: Box<dyn denmpc::Component>, x0: [f64; 4], seed: u64) -> Plant {
    let d = Disturbance::new(seed)
        .derivative_noise("vx", 0.05)
        .state_noise("x", 1e-4)
        .bias("vy", 0.02);
    Plant::new(component, &x0)
        .unwrap()
        .with_integrator(Integrator::Rk4)
        .with_substeps(2)
        .unwrap()
        // A post-step hook (actuator-like speed saturation), allocation-free.
        .with_hook(Box::new(|x| {
            x[2] = x[2].clamp(-5.0, 5.0);
            x[3] = x[3].clamp(-5.0, 5.0);
        }))
        .with_disturbance(&d)
        .unwrap()
}

#[test]
fn no_allocation_in_10000_closed_loop_updates_outside_events() {
    let (c, [a1, a2]) = pair();
    let settings = Settings {
        zeta: 20.0,
        stages: 5,
        kmax: 4,
        dt: 0.01,
        ..loop_common::settings()
    };
    let mut sim = ClosedLoop::new(c, settings).unwrap();
    sim.add_plant(a1, plant(PointMass::plain(), [-0.5, 0.0, 0.0, 0.0], 1))
        .unwrap();
    sim.add_plant(a2, plant(PointMass::limited(), [1.5, 0.2, 0.0, 0.0], 2))
        .unwrap();
    // a3 with its two couplings joins at 30 s and leaves at 70 s.
    let mut add = add_third().into_iter();
    let Some(Event::AddAgent { component, options }) = add.next() else {
        unreachable!("add_third starts with the agent")
    };
    let a3 = plant(PointMass::limited(), [0.5, 1.0, 0.0, 0.0], 3);
    sim.schedule(
        30.0,
        LoopEvent::AddAgent {
            component,
            options,
            plant: a3,
        },
    )
    .unwrap();
    for e in add {
        sim.schedule(30.0, e).unwrap();
    }
    sim.schedule(
        70.0,
        Event::Remove {
            target: ComponentRef::from("a3"),
        },
    )
    .unwrap();
    // The target of a1 circles slowly: a parameter change every step, allocation-free.
    let target = sim.param_index(a1, "x_des").unwrap();
    sim.set_hook(move |ctx| {
        let (s, c) = (0.2 * ctx.t).sin_cos();
        let _ = ctx.set_param(target, &[0.5 * c - 0.5, 0.5 * s, 0.0, 0.0]);
    });
    sim.track_param(a1, "x_des").unwrap();
    // Every agent's target, a3's from its join: the rule runs in the event phase.
    let rule = |c: &denmpc::Composition, h| match c.kind(h) {
        Ok(denmpc::Kind::Agent) => vec!["x_des"],
        _ => Vec::new(),
    };
    assert_eq!(
        sim.track_params_by(rule).unwrap(),
        1,
        "a2's (a1's is tracked)"
    );

    let summary = sim.run(100.0).unwrap();
    let r = sim.record();
    assert_eq!(r.len(), 10_000);
    assert_eq!(summary.updates, 10_000);
    let event_steps: Vec<usize> = (0..r.len()).filter(|&k| r.events()[k] > 0).collect();
    assert_eq!(event_steps, [3000, 7000]);
    for k in 0..r.len() {
        assert_eq!(r.update_allocations()[k], 0, "allocation in update {k}");
        assert_eq!(
            r.allocations()[k],
            0,
            "allocation in step {k} outside its event phase"
        );
    }
    assert_eq!(summary.steps_with_allocations, 0);
    assert_eq!(summary.refused, 0);
    assert!(
        r.status()
            .iter()
            .all(|s| matches!(s, StepStatus::Solved(_))),
    );
    assert!(sim.event_log().iter().all(|e| e.result.is_ok()));
    assert!(sim.adopt_log().iter().all(|a| a.result.is_ok()));
    // It also controlled: a1 follows its moving target.
    let (x, xd) = (r.state("a1", "x").unwrap(), r.param("a1.x_des", 0).unwrap());
    assert!(
        (x[9999] - xd[9999]).abs() < 0.3,
        "{} vs {}",
        x[9999],
        xd[9999]
    );
    // a3's target is recorded while a3 exists; a3 and its components are kept as retired.
    let a3 = r
        .param("a3.x_des", 0)
        .expect("a3's target tracked at its join");
    assert!(a3[..3000].iter().chain(&a3[7000..]).all(|v| v.is_nan()));
    assert!(a3[3000..7000].iter().all(|v| *v == 0.5), "{}", a3[3000]);
    assert_eq!(r.params_at(0).unwrap().len(), 8, "a1's and a2's x_des");
    assert_eq!(r.params_at(3000).unwrap().len(), 12, "and a3's");
    let retired: Vec<&str> = r
        .retired()
        .iter()
        .filter_map(|c| c.name.as_deref())
        .collect();
    assert_eq!(retired, ["a3", "lim3", "d31", "d23"]);
    let segment_of = |k: usize| r.segments().iter().rfind(|s| s.first_step <= k).unwrap();
    assert!(segment_of(5000).components.contains(&r.retired()[0].handle));
    assert!(!segment_of(8000).components.contains(&r.retired()[0].handle));
    eprintln!("{summary:#?}");
}
