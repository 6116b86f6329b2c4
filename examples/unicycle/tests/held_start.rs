//! A known limitation, kept as a runnable reproduction (ignored: it fails today).
//!
//! The example's own runs set the targets from the start. On ROS the controller first holds
//! the start poses and the targets arrive later; when both arrive in the same control step,
//! the two unicycles, facing each other, can settle in front of each other at the wall (a
//! local optimum of the receding-horizon problem, the head-on deadlock) or, with the wall a
//! cost, squeeze past it. Which hold times do so depends on the last bits of the arithmetic,
//! so the test scans 101 of them.
//!
//! `cargo test --release --manifest-path examples/unicycle/Cargo.toml -- --ignored --nocapture`

use denmpc::{ClosedLoop, Integrator, Plant};
use unicycle::{ROBOTS, Unicycle, problem, settings};

/// Holds the start poses until `hold` s, then sets both targets in one step and runs 25 s
/// more; returns each robot's distance to its target at the end and the closest approach.
fn held_then_both_targets(hold: f64) -> Result<([f64; 2], f64), Box<dyn std::error::Error>> {
    let (mut ocp, handles) = problem()?;
    for ((_, start, _), h) in ROBOTS.iter().zip(&handles) {
        ocp.set_param(*h, "x_des", start)?;
    }
    let mut sim = ClosedLoop::new(ocp, settings())?;
    for ((name, start, _), h) in ROBOTS.iter().zip(&handles) {
        let plant = Plant::new(Box::new(Unicycle), start)?.with_integrator(Integrator::Rk4);
        sim.add_plant(*h, plant)?;
        sim.track_param(*name, "x_des")?;
    }
    let targets = [ROBOTS[0].2, ROBOTS[1].2];
    let index = [
        sim.param_index("r1", "x_des")?,
        sim.param_index("r2", "x_des")?,
    ];
    let step = settings().dt;
    sim.set_hook(move |c| {
        if (c.t - hold).abs() < step / 2.0 {
            for (i, target) in index.iter().zip(&targets) {
                c.set_param(*i, target).expect("x_des has three entries");
            }
        }
    });
    sim.run(hold + 25.0)?;
    let rec = sim.record();
    let series = |robot: &str, state: &str| rec.state(robot, state).unwrap_or_default();
    let (x1, y1) = (series("r1", "x"), series("r1", "y"));
    let (x2, y2) = (series("r2", "x"), series("r2", "y"));
    let closest = (0..x1.len())
        .map(|k| (x1[k] - x2[k]).hypot(y1[k] - y2[k]))
        .fold(f64::INFINITY, f64::min);
    let last = x1.len() - 1;
    let off = |x: &[f64], y: &[f64], t: [f64; 3]| (x[last] - t[0]).hypot(y[last] - t[1]);
    Ok((
        [off(&x1, &y1, targets[0]), off(&x2, &y2, targets[1])],
        closest,
    ))
}

#[test]
#[ignore = "known limitation: 14 of these 101 hold times end in the head-on deadlock or closer than 0.4 m"]
fn both_targets_after_a_hold_are_reached_apart() {
    let mut failed = Vec::new();
    for k in 0..=100 {
        let hold = 1.0 + 0.03 * k as f64;
        let (off, closest) = held_then_both_targets(hold).expect("the closed loop runs");
        if off.iter().any(|&o| o > 0.1) || closest < 0.4 {
            failed.push(format!(
                "hold {hold:.2} s: {:.3} / {:.3} m from the targets, closest {closest:.3} m",
                off[0], off[1]
            ));
        }
    }
    assert!(
        failed.is_empty(),
        "{} of 101:\n{}",
        failed.len(),
        failed.join("\n")
    );
}
