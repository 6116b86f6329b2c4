//! A hard bound by auxiliary variables with the reward schedule ([`RewardSchedule`]): the
//! reward decays from a start value at which the continuation follows the pressed bound to the
//! DSL's default `1e-3`, with the horizon as time constant. The bound is reached (the
//! acceleration within 1 % of its limit while the optimum presses it) without a violation and
//! without a recovery. Neither fixed reward does both: the start value keeps the acceleration
//! more than 5 % off the limit, the default one is too stiff to follow (recoveries, the bound
//! violated many times over). BENCHMARKS.md, "Bounds without tuning".

use denmpc::alloc_counter::CountingAllocator;
use denmpc::closed_loop::ClosedLoop;
use denmpc::compose::{AddOptions, Composition, Handle};
use denmpc::event::{Event, channel};
use denmpc::inequality::RewardSchedule;
use denmpc::sim::Plant;
use denmpc::solver::Settings;

#[path = "support/bounded_double_integrator.rs"]
mod model;
use model::{AccelerationBound, DoubleIntegrator, MassSpring, SpeedBound};

// Counts allocations, so that the record's per-step counts are real.
#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

const HORIZON: f64 = 1.0;
const START_REWARD: f64 = 10.0;

/// N 20, T 1 s, dt 10 ms, zeta 100, kmax 5 (BENCHMARKS.md, "Bounds without tuning").
fn settings() -> Settings {
    Settings {
        zeta: 100.0,
        dt: 0.01,
        horizon: HORIZON,
        stages: 20,
        kmax: 5,
        ..Settings::default()
    }
}

struct Run {
    recoveries: usize,
    peak: f64,
    final_p: f64,
}

fn run(start: f64, schedule: Option<RewardSchedule>) -> Run {
    let mut c = Composition::new();
    let a = c
        .add_agent(Box::new(DoubleIntegrator), AddOptions::named("di"))
        .unwrap();
    let mut p = AccelerationBound::DEFAULT_PARAMS.to_vec();
    p[AccelerationBound::P_BOUND_REWARD.start] = start;
    let bound = c
        .add_constraint(
            Box::new(AccelerationBound),
            a,
            AddOptions::default().with_params(p),
        )
        .unwrap();
    let mut cl = ClosedLoop::new(c, settings()).unwrap();
    cl.add_plant(
        a,
        Plant::new(Box::new(DoubleIntegrator), &[3.0, 0.0]).unwrap(),
    )
    .unwrap();
    // The rewards of this test are fixed or scheduled: a reward at the default (`start` =
    // the default) would be adapted by the loop.
    cl.fix_rewards().unwrap();
    if let Some(schedule) = schedule {
        let index = cl.param_index(bound, "bound.reward").unwrap();
        cl.set_hook(move |ctx| schedule.apply(ctx, index).unwrap());
    }
    let summary = cl.run(8.0).unwrap();
    let r = cl.record();
    let peak = (0..r.len())
        .filter_map(|k| r.u_at(k))
        .fold(0.0f64, |m, u| m.max(u[0].abs()));
    let final_p = r.x_at(r.len() - 1).unwrap()[0];
    eprintln!(
        "start reward {start}, schedule {schedule:?}: recoveries {}, peak |a| {peak:.4}, \
         final p {final_p:.4}",
        summary.recoveries
    );
    Run {
        recoveries: summary.recoveries,
        peak,
        final_p,
    }
}

#[test]
fn reward_schedule_reaches_the_bound_without_violating_it() {
    let default_reward = AccelerationBound::DEFAULT_PARAMS[AccelerationBound::P_BOUND_REWARD.start];
    let schedule = RewardSchedule::over_horizon(START_REWARD, default_reward, HORIZON);
    schedule.validate().unwrap();
    let scheduled = run(START_REWARD, Some(schedule));
    assert_eq!(scheduled.recoveries, 0);
    assert!(
        scheduled.peak <= 1.0 + 1e-3,
        "violation {}",
        scheduled.peak - 1.0
    );
    assert!(
        scheduled.peak >= 0.99,
        "bound not reached: {}",
        scheduled.peak
    );
    assert!(scheduled.final_p.abs() < 0.01, "{}", scheduled.final_p);

    // The start reward alone stays off the bound; the default reward alone does not follow.
    let large = run(START_REWARD, None);
    assert_eq!(large.recoveries, 0);
    assert!(large.peak < 0.95, "{}", large.peak);
    let small = run(default_reward, None);
    assert!(small.recoveries > 0, "{}", small.recoveries);
    assert!(small.peak > 2.0, "{}", small.peak);
}

/// A closed loop over 8 s with every option at its default (the bound's reward not given):
/// the loop adapts the reward, or keeps it fixed ([`ClosedLoop::fix_rewards`]). Returns the
/// recoveries, the largest `|bounded(x, u)|`, the final position and the steps that allocated.
fn default_loop(
    spring: bool,
    adapt: bool,
    bounded: impl Fn(&[f64], &[f64]) -> f64,
) -> (usize, f64, f64, usize) {
    let mut c = Composition::new();
    let (agent, x0) = if spring {
        let a = c
            .add_agent(Box::new(MassSpring), AddOptions::named("spring"))
            .unwrap();
        c.add_constraint(Box::new(SpeedBound), a, AddOptions::default())
            .unwrap();
        (a, [2.0, 0.0])
    } else {
        let a = c
            .add_agent(Box::new(DoubleIntegrator), AddOptions::named("di"))
            .unwrap();
        c.add_constraint(Box::new(AccelerationBound), a, AddOptions::default())
            .unwrap();
        (a, [3.0, 0.0])
    };
    let mut cl = ClosedLoop::new(c, settings()).unwrap();
    let plant = if spring {
        Plant::new(Box::new(MassSpring), &x0).unwrap()
    } else {
        Plant::new(Box::new(DoubleIntegrator), &x0).unwrap()
    };
    cl.add_plant(agent, plant).unwrap();
    if !adapt {
        assert_eq!(
            cl.fix_rewards().unwrap(),
            1,
            "the one block, adapted by default"
        );
    }
    let summary = cl.run(8.0).unwrap();
    let r = cl.record();
    let peak = (0..r.len())
        .filter_map(|k| Some(bounded(r.x_at(k)?, r.u_at(k)?)))
        .fold(0.0f64, |m, b| m.max(b.abs()));
    let final_p = r.x_at(r.len() - 1).unwrap()[0];
    eprintln!(
        "spring {spring}, adapt {adapt}: recoveries {}, peak {peak:.4}, final p {final_p:.4}",
        summary.recoveries
    );
    (
        summary.recoveries,
        peak,
        final_p,
        summary.steps_with_allocations,
    )
}

#[test]
fn default_options_hold_and_reach_the_bounds() {
    // |a| <= 1 (BENCHMARKS.md: peak 0.9808, no violation, no recovery) and the state bound
    // |v| <= 2 (peak 1.9896), both pressed by the optimum.
    for (spring, limit) in [(false, 1.0), (true, 2.0)] {
        let bounded = move |x: &[f64], u: &[f64]| if spring { x[1] } else { u[0] };
        let (recoveries, peak, final_p, allocating) = default_loop(spring, true, bounded);
        assert_eq!(recoveries, 0, "spring {spring}");
        assert!(peak <= limit * (1.0 + 1e-3), "violation {}", peak - limit);
        assert!(peak >= 0.97 * limit, "bound not used: {peak} of {limit}");
        assert!(final_p.abs() < 0.01, "{final_p}");
        assert_eq!(allocating, 0, "the adaptation allocates nothing per step");
        // With the reward fixed at its default the same loop does not follow.
        let (recoveries, peak, _, _) = default_loop(spring, false, bounded);
        assert!(recoveries > 0, "spring {spring}: {recoveries}");
        assert!(peak > 2.0 * limit, "spring {spring}: {peak}");
    }
}

/// How a user sets the acceleration bound's reward in [`user_value_wins`].
#[derive(Clone, Copy, Debug)]
enum SetBy {
    /// A scheduled [`Event::SetParam`].
    Scheduled,
    /// An [`Event::SetParam`] through the loop's receiver, sent between two steps.
    Queued,
    /// The step hook's `set_param`, at one step only.
    Hook,
}

/// The double integrator with two adapted auxiliary blocks (the acceleration bound and a
/// speed bound), over 3 s; the acceleration bound's reward is set to `user` at step `k1`
/// (`None`: never). Returns both rewards at every step (the values each update used).
fn two_adapted_rewards(user: Option<(usize, f64, SetBy)>) -> (Vec<f64>, Vec<f64>) {
    let mut c = Composition::new();
    let a = c
        .add_agent(Box::new(DoubleIntegrator), AddOptions::named("di"))
        .unwrap();
    let bound: Handle = c
        .add_constraint(Box::new(AccelerationBound), a, AddOptions::named("accel"))
        .unwrap();
    let speed = c
        .add_constraint(Box::new(SpeedBound), a, AddOptions::named("vel"))
        .unwrap();
    let mut cl = ClosedLoop::new(c, settings()).unwrap();
    cl.add_plant(
        a,
        Plant::new(Box::new(DoubleIntegrator), &[3.0, 0.0]).unwrap(),
    )
    .unwrap();
    assert_eq!(cl.adapt_rewards().unwrap(), 2);
    cl.track_param(bound, "bound.reward").unwrap();
    cl.track_param(speed, "speed.reward").unwrap();
    let set = |v: f64| Event::SetParam {
        target: "accel".into(),
        name: "bound.reward".into(),
        values: vec![v],
    };
    let (tx, rx) = channel();
    cl.set_receiver(rx);
    let dt = settings().dt;
    match user {
        Some((k1, v, SetBy::Scheduled)) => cl.schedule(k1 as f64 * dt, set(v)).unwrap(),
        Some((k1, v, SetBy::Hook)) => {
            let index = cl.param_index(bound, "bound.reward").unwrap();
            cl.set_hook(move |ctx| {
                if ctx.step == k1 {
                    ctx.set_param(index, &[v]).unwrap();
                }
            });
        }
        Some((_, _, SetBy::Queued)) | None => {}
    }
    let steps = 300;
    cl.reserve(steps);
    for k in 0..steps {
        if let Some((k1, v, SetBy::Queued)) = user
            && k == k1
        {
            tx.send(set(v)).unwrap();
        }
        cl.step();
    }
    let r = cl.record();
    assert_eq!(r.len(), steps);
    (
        r.param("accel.bound.reward", 0).unwrap(),
        r.param("vel.speed.reward", 0).unwrap(),
    )
}

/// A reward the user sets while the loop adapts it keeps the user's value from then on
/// (scheduled, queued or by the hook; also a value equal to the adapted one at that step);
/// the other block keeps adapting.
#[test]
fn user_value_wins_over_the_adapted_reward() {
    let (acc, speed) = two_adapted_rewards(None);
    let k1 = 50;
    let floor = AccelerationBound::DEFAULT_PARAMS[AccelerationBound::P_BOUND_REWARD.start];
    // Both adapt without a user: they fall after k1.
    assert!(
        acc[acc.len() - 1] < acc[k1],
        "{} {}",
        acc[k1],
        acc[acc.len() - 1]
    );
    assert!(speed[speed.len() - 1] < speed[k1]);
    assert!(acc.iter().chain(&speed).all(|&r| r >= floor));

    let adapted_at_k1 = acc[k1];
    for (value, by) in [
        (0.5, SetBy::Scheduled),
        (0.5, SetBy::Queued),
        (0.5, SetBy::Hook),
        // The value the adaptation would have used at k1: only the event shows the user.
        (adapted_at_k1, SetBy::Scheduled),
    ] {
        let (acc_user, speed_user) = two_adapted_rewards(Some((k1, value, by)));
        assert_eq!(&acc_user[..k1], &acc[..k1], "{by:?}: adapted before k1");
        assert!(
            acc_user[k1..].iter().all(|&r| r == value),
            "{by:?}: the user's {value} held, got {:?}",
            &acc_user[k1..k1 + 5]
        );
        assert!(
            speed_user[speed_user.len() - 1] < speed_user[k1],
            "{by:?}: the other block keeps adapting"
        );
    }
}

/// A bound added by an event, its reward left to the default: adapted from its addition on,
/// from `1e4` times the default, while a bound adapted from the start keeps its course.
#[test]
fn a_bound_added_by_an_event_adapts_from_its_addition() {
    let mut c = Composition::new();
    let a = c
        .add_agent(Box::new(DoubleIntegrator), AddOptions::named("di"))
        .unwrap();
    // A speed bound the loop does not press (10 m/s), adapted from the start.
    let speed = c
        .add_constraint(Box::new(SpeedBound), a, AddOptions::named("speed"))
        .unwrap();
    c.set_param(speed, "v_max", &[10.0]).unwrap();
    let mut cl = ClosedLoop::new(c, settings()).unwrap();
    cl.add_plant(
        a,
        Plant::new(Box::new(DoubleIntegrator), &[3.0, 0.0]).unwrap(),
    )
    .unwrap();
    let event = Event::AddConstraint {
        component: Box::new(AccelerationBound),
        agent: "di".into(),
        options: AddOptions::named("accel"),
    };
    cl.schedule(1.0, event).unwrap();
    let summary = cl.run(2.0).unwrap();
    assert_eq!(summary.recoveries, 0);
    let reward = |name: &str, p: &str| {
        let comp = cl.composition();
        comp.param(comp.handle(name).unwrap(), p).unwrap()[0]
    };
    let (speed, accel) = (
        reward("speed", "speed.reward"),
        reward("accel", "bound.reward"),
    );
    eprintln!("after 2 s: speed bound's reward {speed:.4}, the one added at 1 s {accel:.4}");
    // Nominal courses: 10 exp(-2) = 1.35 and 10 exp(-1) = 3.68 (holds only delay them).
    assert!(
        speed < accel,
        "the earlier one is further down: {speed} vs {accel}"
    );
    assert!(
        accel < 10.0 && accel >= 10.0 * (-1.0f64).exp() * 0.999,
        "{accel}"
    );
}
