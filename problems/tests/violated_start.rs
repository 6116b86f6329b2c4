//! Auxiliary-variable bounds violated at a measurement: from the start, after an event that
//! tightens the bound below the state, after the continuation overshot a pressed bound, and a
//! control bound violated by the initial guess. No real slack meets `c + nu^2 = 0` while
//! `c > 0`; the closed loop must still bring the bound back without a rollback and without
//! running away (it drove the state away from the bound, to x = 6.5 with 299 recoveries, before
//! the condensing treated a violated reference apart; docs/constraints.md, `auxiliary`).
//!
//! All with `Settings::default()` (`zeta = 1`, 10 stages, 1 s horizon, 10 ms) and the DSL's
//! default options (`reward = 1e-3`, `nu_min = 1e-3`), RK4 plant, 10 s. The condensing of a
//! violated row is examined with that reward kept fixed (`ClosedLoop::fix_rewards`); the
//! tests named "adaptive" run the loop's default, which adapts it. The times stated are the
//! measured ones with a margin (BENCHMARKS.md, "Bounds without tuning").

use denmpc::closed_loop::{ClosedLoop, StepStatus};
use denmpc::compose::{AddOptions, Composition};
use denmpc::event::Event;
use denmpc::sim::{Integrator, Plant};
use denmpc::solver::{InitialGuess, Settings, Status};

denmpc_macros::agent! {
    /// A double integrator sent to x = 3 past the wall x <= x_max.
    pub struct Wall {
        state x, v;
        control a;
        param x_des = 3, x_max = 1;
        dynamics { x = v, v = a }
        stage_cost = sq(x - x_des) + 0.1 * sq(v) + 0.1 * sq(a);
        final_cost = sq(x - x_des);
        inequality wall: x <= x_max, auxiliary();
    }
}

denmpc_macros::agent! {
    /// The same wall as a barrier.
    pub struct WallBarrier {
        state x, v;
        control a;
        param x_des = 3, x_max = 1;
        dynamics { x = v, v = a }
        stage_cost = sq(x - x_des) + 0.1 * sq(v) + 0.1 * sq(a);
        final_cost = sq(x - x_des);
        inequality wall: x <= x_max, barrier();
    }
}

denmpc_macros::agent! {
    /// The same double integrator with the input bound |a| <= 1 instead.
    pub struct InputLimit {
        state x, v;
        control a;
        param x_des = 3;
        dynamics { x = v, v = a }
        stage_cost = sq(x - x_des) + 0.1 * sq(v) + 0.1 * sq(a);
        final_cost = sq(x - x_des);
        inequality limit: sq(a) <= 1, auxiliary();
    }
}

const DT: f64 = 0.01;
const STEPS: usize = 1000;
/// A bound counts as restored once its violation stays at or below this, in its units.
const TOLERANCE: f64 = 1e-2;

struct Run {
    x: Vec<f64>,
    a: Vec<f64>,
    recoveries: usize,
}

/// `guess`: controls for every stage, used as they are (no zero-horizon refinement).
fn run(
    agent: fn() -> Box<dyn denmpc::Component>,
    x0: f64,
    guess: Option<f64>,
    setup: impl FnOnce(&mut ClosedLoop),
) -> Run {
    let mut ocp = Composition::new();
    let h = ocp.add_agent(agent(), AddOptions::named("di")).unwrap();
    let settings = Settings {
        init_max_iterations: match guess {
            Some(_) => 0,
            None => Settings::default().init_max_iterations,
        },
        ..Settings::default()
    };
    let mut cl = ClosedLoop::new(ocp, settings).unwrap();
    let plant = Plant::new(agent(), &[x0, 0.0]).unwrap();
    cl.add_plant(h, plant.with_integrator(Integrator::Rk4))
        .unwrap();
    setup(&mut cl);
    if let Some(a) = guess {
        cl.start_with(InitialGuess::Controls(&[a])).unwrap();
    }
    cl.run(STEPS as f64 * DT).unwrap();
    let r = cl.record();
    let recoveries = r
        .status()
        .iter()
        .filter(|s| matches!(s, StepStatus::Solved(Status::Recovered { .. })))
        .count();
    Run {
        x: (0..r.len()).map(|k| r.x_at(k).unwrap()[0]).collect(),
        a: (0..r.len()).map(|k| r.u_at(k).unwrap()[0]).collect(),
        recoveries,
    }
}

/// The violated-row condensing at the DSL's default reward, kept fixed.
fn fixed(cl: &mut ClosedLoop) {
    assert_eq!(cl.fix_rewards().unwrap(), 1, "adapted by default");
}

/// The loop's default: the reward left to the default is adapted.
fn adaptive(cl: &mut ClosedLoop) {
    assert_eq!(cl.adapt_rewards().unwrap(), 1, "adapted by default already");
}

fn wall() -> Box<dyn denmpc::Component> {
    Box::new(Wall)
}

fn wall_barrier() -> Box<dyn denmpc::Component> {
    Box::new(WallBarrier)
}

fn input_limit() -> Box<dyn denmpc::Component> {
    Box::new(InputLimit)
}

/// Seconds until `violation` stays within [`TOLERANCE`] to the end (`None`: not restored).
fn restored_after(violation: &[f64]) -> Option<f64> {
    (0..violation.len())
        .find(|&k| violation[k..].iter().all(|&e| e <= TOLERANCE))
        .map(|k| k as f64 * DT)
}

fn largest(v: &[f64]) -> f64 {
    v.iter().fold(f64::NEG_INFINITY, |m, &e| m.max(e.abs()))
}

#[test]
fn a_state_bound_violated_at_the_start_is_restored() {
    // From x = 2 against x <= 1: the multiplier grows from the start until it outweighs the
    // cost's pull towards 3 (the state first drifts on to about 2.9), then the bound is reached.
    let r = run(wall, 2.0, None, fixed);
    let violation: Vec<f64> = r.x.iter().map(|x| x - 1.0).collect();
    let back = restored_after(&violation);
    println!(
        "x0 = 2: restored after {back:?} s, recoveries {}, largest x {:.3}, |a| {:.3}, final x {:.4}",
        r.recoveries,
        largest(&r.x),
        largest(&r.a),
        r.x[STEPS - 1]
    );
    assert_eq!(r.recoveries, 0);
    assert!(
        back.is_some_and(|t| t <= 9.0),
        "restored within 9 s: {back:?}"
    );
    assert!(
        largest(&r.x) < 3.0,
        "never past the target: {}",
        largest(&r.x)
    );
    assert!(largest(&r.a) < 5.0, "no runaway command: {}", largest(&r.a));
    assert!(
        (r.x[STEPS - 1] - 1.0).abs() < TOLERANCE,
        "ends at the bound"
    );
}

#[test]
fn a_bound_tightened_below_the_state_is_restored() {
    // At t = 4 s the state rests at the wall x = 1; the wall moves to 0.5.
    let r = run(wall, 0.0, None, |cl| {
        fixed(cl);
        let event = Event::SetParam {
            target: "di".into(),
            name: "x_max".into(),
            values: vec![0.5],
        };
        cl.schedule(4.0, event).unwrap();
    });
    let event_step = 400;
    let violation: Vec<f64> = r.x[event_step..].iter().map(|x| x - 0.5).collect();
    let back = restored_after(&violation);
    println!(
        "tightened at 4 s: restored after {back:?} s, recoveries {}, |a| {:.3}, final x {:.4}",
        r.recoveries,
        largest(&r.a),
        r.x[STEPS - 1]
    );
    assert_eq!(r.recoveries, 0);
    assert!(
        back.is_some_and(|t| t <= 5.0),
        "restored within 5 s: {back:?}"
    );
    assert!(
        r.x[event_step..].iter().all(|&x| x > 0.0),
        "no overshoot past 0"
    );
    assert!(
        largest(&r.a) < 10.0,
        "no runaway command: {}",
        largest(&r.a)
    );
}

#[test]
fn a_pressed_state_bound_the_continuation_overshoots_is_restored() {
    // From inside: the continuation cannot follow the default reward's barrier on this bound
    // and overshoots it; that violation is the same regime as a violated start.
    let r = run(wall, 0.0, None, fixed);
    let violation: Vec<f64> = r.x.iter().map(|x| x - 1.0).collect();
    let back = restored_after(&violation);
    println!(
        "x0 = 0: within {TOLERANCE} of the bound for good after {back:?} s, recoveries {}, largest x {:.4}",
        r.recoveries,
        largest(&r.x)
    );
    assert_eq!(r.recoveries, 0);
    assert!(
        back.is_some_and(|t| t <= 8.5),
        "restored within 8.5 s: {back:?}"
    );
    // Measured 2.942: the bound is passed by far while the multiplier builds up (before the
    // violated rows were condensed apart: 286 rollbacks and 4.0), but never up to the target.
    assert!(largest(&r.x) < 2.99, "largest x {}", largest(&r.x));
}

#[test]
fn a_control_bound_violated_by_the_initial_guess_is_restored() {
    // |a| <= 1 with the guess a = 3 on every stage, used as it is.
    let r = run(input_limit, 0.0, Some(3.0), fixed);
    let violation: Vec<f64> = r.a.iter().map(|a| a.abs() - 1.0).collect();
    let back = restored_after(&violation);
    println!(
        "guess a = 3: |a| <= 1 + {TOLERANCE} for good after {back:?} s, recoveries {}, largest |a| {:.3}, final x {:.4}",
        r.recoveries,
        largest(&r.a),
        r.x[STEPS - 1]
    );
    assert_eq!(r.recoveries, 0);
    assert!(
        back.is_some_and(|t| t <= 3.5),
        "restored within 3.5 s: {back:?}"
    );
    // Measured 4.54: commands beyond the guess on the way back (no runaway).
    assert!(largest(&r.a) < 6.0, "no runaway command: {}", largest(&r.a));
    assert!((r.x[STEPS - 1] - 3.0).abs() < 0.1, "reaches the target");
}

#[test]
fn the_barrier_restores_the_same_violated_start() {
    // The barrier's relaxed piece pulls with a fixed stiffness from the first update.
    let r = run(wall_barrier, 2.0, None, |_| ());
    let violation: Vec<f64> = r.x.iter().map(|x| x - 1.0).collect();
    let back = restored_after(&violation);
    println!(
        "barrier, x0 = 2: restored after {back:?} s, recoveries {}, largest x {:.3}, final x {:.4}",
        r.recoveries,
        largest(&r.x),
        r.x[STEPS - 1]
    );
    assert_eq!(r.recoveries, 0);
    assert!(
        back.is_some_and(|t| t <= 2.0),
        "restored within 2 s: {back:?}"
    );
    assert!(
        (r.x[STEPS - 1] - 1.0).abs() < TOLERANCE,
        "ends at the bound"
    );
}

#[test]
fn the_adaptive_reward_keeps_the_pressed_bound() {
    // The pressed case above with the adaptive reward: the slack starts wide, the
    // continuation follows the bound as the reward falls.
    let r = run(wall, 0.0, None, adaptive);
    println!(
        "adaptive, x0 = 0: recoveries {}, largest x {:.4}, final x {:.4}",
        r.recoveries,
        largest(&r.x),
        r.x[STEPS - 1]
    );
    assert_eq!(r.recoveries, 0);
    assert!(
        largest(&r.x) < 1.0 + TOLERANCE,
        "largest x {}",
        largest(&r.x)
    );
}

#[test]
fn the_adaptive_reward_restores_a_violated_start() {
    // From x = 2 with the adaptive reward: the high start reward's multiplier pulls the
    // state back quickly (before the violated rows were condensed apart: 498 rollbacks and
    // the state driven away).
    let r = run(wall, 2.0, None, adaptive);
    let violation: Vec<f64> = r.x.iter().map(|x| x - 1.0).collect();
    let back = restored_after(&violation);
    println!(
        "adaptive, x0 = 2: restored after {back:?} s, recoveries {}, largest x {:.4}, final x {:.4}",
        r.recoveries,
        largest(&r.x),
        r.x[STEPS - 1]
    );
    assert_eq!(r.recoveries, 0);
    assert!(
        back.is_some_and(|t| t <= 3.0),
        "restored within 3 s: {back:?}"
    );
    assert!(
        largest(&r.x) < 2.0 + 1e-3,
        "hardly further out than the start: {}",
        largest(&r.x)
    );
}

/// The known regression of the violated-row rule, kept as a failing test to fix against
/// (`-- --ignored`; BENCHMARKS.md, "A violated auxiliary bound: condensed apart"). The
/// adaptive reward is the loop's default for a reward left to the default, so this is what
/// a guess outside such a bound, used as it is, does by default.
#[test]
#[ignore = "known regression: fails, x runs on to 64 (adaptive reward with a violating guess)"]
fn the_adaptive_reward_restores_a_control_bound_violated_by_the_guess() {
    // |a| <= 1, guess a = 3 used as it is, adaptive reward (start 10). Measured: the guess's
    // multiplier r / (2 nu_min) = 4985 gives ||F|| = 9.5e4, which the continuation takes 6 s
    // to bring down at zeta = 1 (a falls from 3 to 1.0013 meanwhile, x passes the target);
    // then the multiplier is spent and the violated rule's force floor r / (2 nu) = 5000 makes
    // the barely violated row so stiff (~1e6) that GMRES stalls at ||F|| ~ 200 for 3 s, and
    // x runs on to 64.
    let r = run(input_limit, 0.0, Some(3.0), adaptive);
    let violation: Vec<f64> = r.a.iter().map(|a| a.abs() - 1.0).collect();
    let back = restored_after(&violation);
    println!(
        "adaptive, guess a = 3: |a| <= 1 + {TOLERANCE} for good after {back:?} s, recoveries {}, largest |a| {:.3}, largest x {:.3}, final x {:.4}",
        r.recoveries,
        largest(&r.a),
        largest(&r.x),
        r.x[STEPS - 1]
    );
    assert!(back.is_some(), "restored: {back:?}");
    assert!((r.x[STEPS - 1] - 3.0).abs() < 0.1, "reaches the target");
}
