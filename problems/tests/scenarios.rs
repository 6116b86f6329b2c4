//! Every scenario of the thesis runs as a closed loop and passes its check.

use denmpc_problems::scenarios::{self, Options};

fn check(id: &str) {
    let scenario = scenarios::find(id).unwrap_or_else(|| panic!("scenario {id} is not registered"));
    let mut prepared = (scenario.build)(&Options::default()).expect("builds");
    prepared.run().expect("runs");
    let check = prepared.evaluate();
    println!("{id}:\n{check}");
    assert!(check.passed(), "{id} failed its check:\n{check}");
}

macro_rules! scenario_tests {
    ($($name:ident => $id:literal,)*) => {
        $(#[test] fn $name() { check($id); })*

        #[test]
        fn every_scenario_has_a_test() {
            let tested = [$($id),*];
            for s in scenarios::all() {
                assert!(tested.contains(&s.id), "scenario {} has no test", s.id);
            }
        }
    };
}

scenario_tests! {
    benchmark_physical => "benchmark-physical",
    pose_tracking_ardrone => "pose-tracking-ardrone",
    pose_tracking_dji => "pose-tracking-dji",
    yaw_wrap => "yaw-wrap",
    target_position_control => "target-position-control",
    collision_avoidance => "collision-avoidance",
    task_based_sensor => "task-based-sensor",
    muav_pose_tracking => "muav-pose-tracking",
    muav_grasping => "muav-grasping",
    formation_modular => "formation-modular",
    sensor_tracking_pair => "sensor-tracking-pair",
    runtime_formation => "runtime-formation",
    cooperative_manipulation => "cooperative-manipulation",
}
