//! A hard bound by auxiliary variables with the reward schedule ([`RewardSchedule`]): the
//! reward decays from a start value at which the continuation follows the pressed bound to the
//! DSL's default `1e-3`, with the horizon as time constant. The bound is reached (the
//! acceleration within 1 % of its limit while the optimum presses it) without a violation and
//! without a recovery. Neither fixed reward does both: the start value keeps the acceleration
//! more than 5 % off the limit, the default one is too stiff to follow (recoveries, the bound
//! violated many times over). BENCHMARKS.md, "Bounds without tuning".

use denmpc::closed_loop::ClosedLoop;
use denmpc::compose::{AddOptions, Composition};
use denmpc::inequality::RewardSchedule;
use denmpc::sim::Plant;
use denmpc::solver::Settings;

#[path = "support/bounded_double_integrator.rs"]
mod model;
use model::{AccelerationBound, DoubleIntegrator};

const HORIZON: f64 = 1.0;
const START_REWARD: f64 = 10.0;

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
    let s = Settings {
        zeta: 100.0,
        dt: 0.01,
        horizon: HORIZON,
        stages: 20,
        kmax: 5,
        ..Settings::default()
    };
    let mut cl = ClosedLoop::new(c, s).unwrap();
    cl.add_plant(
        a,
        Plant::new(Box::new(DoubleIntegrator), &[3.0, 0.0]).unwrap(),
    )
    .unwrap();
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
