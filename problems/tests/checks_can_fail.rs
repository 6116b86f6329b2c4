//! The checks of the sensor and manipulation scenarios fail when the behaviour they assert is
//! broken: each test disables the mechanism one check item depends on (by a `SetParam` event
//! at t = 0) and expects that item to fail.

use denmpc::event::Event;
use denmpc_problems::scenarios::{self, Options};

/// Runs scenario `id` for `duration` s with `events` applied at t = 0 and returns the check.
fn sabotaged(id: &str, duration: f64, events: Vec<(&str, &str, Vec<f64>)>) -> scenarios::Check {
    let scenario = scenarios::find(id).expect("registered");
    let options = Options {
        duration: Some(duration),
        ..Options::default()
    };
    let mut prepared = (scenario.build)(&options).expect("builds");
    for (target, name, values) in events {
        prepared.runs[0]
            .closed_loop
            .schedule(
                0.0,
                Event::SetParam {
                    target: target.into(),
                    name: name.into(),
                    values,
                },
            )
            .expect("schedules");
    }
    prepared.run().expect("runs");
    let check = prepared.evaluate();
    println!("{id} (sabotaged):\n{check}");
    check
}

fn assert_fails(check: &scenarios::Check, what: &str) {
    let item = check
        .items
        .iter()
        .find(|i| i.what.starts_with(what))
        .unwrap_or_else(|| panic!("no check item `{what}`"));
    assert!(!item.passed, "`{what}` passed: {}", item.measured);
    assert!(!check.passed());
}

#[test]
fn task_based_sensor_without_obstacle_avoidance() {
    let c = sabotaged(
        "task-based-sensor",
        20.0,
        vec![
            ("obstacle", "kappa_h", vec![0.0]),
            ("obstacle", "kappa_g", vec![0.0]),
        ],
    );
    assert_fails(&c, "min obstacle distance");
}

#[test]
fn sensor_tracking_pair_with_a_sluggish_tracker() {
    let c = sabotaged(
        "sensor-tracking-pair",
        12.0,
        vec![("uav1", "weight_u", vec![1e4; 4])],
    );
    assert_fails(&c, "max tracking angle");
}

#[test]
fn muav_pose_tracking_without_end_effector_tracking() {
    let c = sabotaged(
        "muav-pose-tracking",
        7.0,
        vec![("ee", "q_ee", vec![0.0; 3])],
    );
    assert_fails(&c, "worst end-effector error");
}

#[test]
fn muav_grasping_with_an_unreachable_target() {
    // The controller tracks a point 10 cm above the neck: the 6 mm condition never holds.
    let c = sabotaged(
        "muav-grasping",
        10.0,
        vec![("ee", "p_des", vec![0.5, 0.8, 1.1])],
    );
    assert_fails(&c, "step chain");
    assert_fails(&c, "closest end effector");
}

#[test]
fn cooperative_manipulation_with_a_sluggish_ardrone() {
    let c = sabotaged(
        "cooperative-manipulation",
        25.0,
        vec![("ardrone", "weight_u", vec![1e4; 4])],
    );
    assert_fails(&c, "AR.Drone placement error");
}
