//! Every scenario's check can fail: each test breaks the mechanism that check items depend on
//! (a weight, a potential, a target, by a `SetParam` event at t = 0 in one run) and expects
//! those items to fail.

use denmpc::event::Event;
use denmpc_problems::scenarios::{self, Check, Options};

/// Runs scenario `id` (its default duration) with `(run, component, parameter, values)`
/// applied at t = 0 and returns the check.
fn broken(id: &str, duration: Option<f64>, changes: &[(usize, &str, &str, &[f64])]) -> Check {
    let scenario = scenarios::find(id).expect("registered");
    let options = Options {
        duration,
        ..Options::default()
    };
    let mut prepared = (scenario.build)(&options).expect("builds");
    for &(run, target, name, values) in changes {
        prepared.runs[run]
            .closed_loop
            .schedule(
                0.0,
                Event::SetParam {
                    target: target.into(),
                    name: name.into(),
                    values: values.to_vec(),
                },
            )
            .expect("schedules");
    }
    prepared.run().expect("runs");
    let check = prepared.evaluate();
    println!("{id} (broken):\n{check}");
    check
}

fn assert_fails(check: &Check, what: &str) {
    let item = check
        .items
        .iter()
        .find(|i| i.what.starts_with(what))
        .unwrap_or_else(|| panic!("no check item `{what}`"));
    assert!(!item.passed, "`{what}` passed: {}", item.measured);
    assert!(!check.passed());
}

#[test]
fn pose_tracking_with_a_sluggish_drone() {
    let c = broken(
        "pose-tracking-dji",
        None,
        &[(0, "uav", "weight_u", &[200.0, 200.0, 200.0, 20.0])],
    );
    assert_fails(&c, "TC1: longest settling time");
    assert_fails(&c, "TC3: largest yaw error");
}

#[test]
fn yaw_wrap_without_attitude_tracking_of_the_direction_vector() {
    let c = broken(
        "yaw-wrap",
        None,
        &[(1, "uav", "weight_x", &[1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0])],
    );
    assert_fails(&c, "direction vector: |rotation");
    assert_fails(&c, "direction vector: largest yaw error");
}

#[test]
fn collision_avoidance_with_a_sluggish_drone() {
    let c = broken(
        "collision-avoidance",
        None,
        &[(0, "uav", "weight_u", &[50.0, 50.0, 50.0, 50.0])],
    );
    assert_fails(&c, "section 1: distance at t = 50 s to the rest point");
}

#[test]
fn formation_modular_with_a_different_coupling() {
    // The modular composition loses its coupling weight; the monolithic one keeps it.
    let c = broken(
        "formation-modular",
        None,
        &[(0, "formation_distance_a_b", "q_d", &[0.0])],
    );
    assert_fails(&c, "modular and monolithic trajectories identical");
}

#[test]
fn runtime_formation_with_a_stiffer_uav1() {
    let c = broken(
        "runtime-formation",
        None,
        &[(0, "uav1", "weight_x", &[20.0, 20.0, 8.0, 3.0, 10.5, 10.5])],
    );
    assert_fails(&c, "before UAV 3 joins (t = 8 s): |d12");
    assert_fails(&c, "with UAV 3 (t = 44 s): largest |side");
}

#[test]
fn task_based_sensor_without_obstacle_avoidance() {
    let c = broken(
        "task-based-sensor",
        Some(20.0),
        &[
            (0, "obstacle", "kappa_h", &[0.0]),
            (0, "obstacle", "kappa_g", &[0.0]),
        ],
    );
    assert_fails(&c, "min obstacle distance");
}

#[test]
fn sensor_tracking_pair_with_a_sluggish_tracker() {
    let c = broken(
        "sensor-tracking-pair",
        Some(12.0),
        &[(0, "uav1", "weight_u", &[1e4; 4])],
    );
    assert_fails(&c, "max tracking angle");
}

#[test]
fn muav_pose_tracking_without_end_effector_tracking() {
    let c = broken(
        "muav-pose-tracking",
        Some(7.0),
        &[(0, "ee", "q_ee", &[0.0; 3])],
    );
    assert_fails(&c, "worst end-effector error");
}

#[test]
fn muav_grasping_with_an_unreachable_target() {
    // The controller tracks a point 10 cm above the neck: the 6 mm condition never holds.
    let c = broken(
        "muav-grasping",
        Some(10.0),
        &[(0, "ee", "p_des", &[0.5, 0.8, 1.1])],
    );
    assert_fails(&c, "step chain");
    assert_fails(&c, "closest end effector");
}

#[test]
fn cooperative_manipulation_with_a_sluggish_ardrone() {
    let c = broken(
        "cooperative-manipulation",
        Some(25.0),
        &[(0, "ardrone", "weight_u", &[1e4; 4])],
    );
    assert_fails(&c, "AR.Drone placement error");
}
