//! The robot interface with a composition of this test's own making (a unicycle agent and a
//! distance coupling, written here in the DSL, nothing from `denmpc-problems`), driven by a
//! fake transport: the simulated robots' plants publish poses through the robots' own
//! mapping (the velocity estimator, renamed to the model's `theta`) into the controller's
//! slots, as the subscriptions would. Checks convergence to targets, a second robot joining
//! with its coupling by a request, no allocation outside the event phase, and set-up errors
//! that name what does not fit.

use std::sync::Arc;

use denmpc::alloc_counter::{CountingAllocator, allocations};
use denmpc::compose::{AddOptions, Composition};
use denmpc::event::Event;
use denmpc::sim::Plant;
use denmpc::solver::{EventPolish, EventRestart, EventStart, Settings};
use denmpc_ros::command::{RequestSender, parse_command, requests};
use denmpc_ros::estimator::quaternion_of_yaw;
use denmpc_ros::measure::{MAX_VALUES, PoseInput};
use denmpc_ros::robot_sim::{SimRobot, start_state};
use denmpc_ros::shared::{CommandMode, Outcome, Shared};
use denmpc_ros::stamp::Stamp;
use denmpc_ros::{
    Controller, ControllerConfig, Joinable, Measure, MeasureExt, Robot, RobotProblem, Target,
    TwistMap, VelocityEstimator,
};

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

denmpc_macros::agent! {
    /// A unicycle: position and heading, driven by speed and turn rate.
    pub struct Unicycle {
        state x, y, theta;
        control v, w;
        param q = [1, 1, 0], r = [1, 1], x_des = [0, 0, 0];
        dynamics { x = v * cos(theta), y = v * sin(theta), theta = w }
        stage_cost = quad(states - x_des, q) + quad(controls, r);
        final_cost = quad(states - x_des, q);
        inequality limits: controls * controls <= 1, barrier(weight = 1e-3);
    }
}

denmpc_macros::coupling! {
    /// Keeps two unicycles apart: a sigmoid wall at `d_min`.
    pub struct KeepApart {
        agent i { state x, y; }
        agent j { state x, y; }
        param d_min = 0.6, height = 2, steepness = 20;
        stage_cost = height * sig(sq(d_min) - norm2([i.x - j.x, i.y - j.y]), steepness);
    }
}

fn twist() -> TwistMap {
    TwistMap::new().linear_x("v").angular_z("w")
}

fn mapping() -> impl Measure {
    VelocityEstimator::default().renamed(&[("yaw", "theta")])
}

fn settings() -> Settings {
    Settings {
        horizon: 1.5,
        stages: 15,
        dt: 0.01,
        zeta: 10.0,
        ..Settings::default()
    }
}

/// r1 in the problem, r2 joinable with its coupling to r1.
fn problem() -> RobotProblem {
    problem_with(settings())
}

fn problem_with(settings: Settings) -> RobotProblem {
    let mut c = Composition::new();
    c.add_agent(Box::new(Unicycle), AddOptions::named("r1"))
        .unwrap();
    let r2 = Joinable::new("r2", |c: &Composition| {
        let mut events = vec![Event::AddAgent {
            component: Box::new(Unicycle),
            options: AddOptions::named("r2"),
        }];
        if c.handle("r1").is_ok() {
            events.push(Event::AddCoupling {
                component: Box::new(KeepApart),
                i: "r1".into(),
                j: "r2".into(),
                options: AddOptions::named("apart/r1/r2"),
            });
        }
        events
    });
    RobotProblem::new(
        c,
        settings,
        vec![
            Robot::new("r1", mapping(), twist()),
            Robot::new("r2", mapping(), twist()),
        ],
    )
    .with_joinable([r2])
}

/// The plants and the robots' mappings, without the wire.
struct FakeTransport {
    robots: Vec<SimRobot>,
    mappings: Vec<Box<dyn Measure>>,
}

const EPOCH_NS: i64 = 1_700_000_000_000_000_000;

impl FakeTransport {
    fn new(problem: &RobotProblem, starts: &[[f64; 4]]) -> Self {
        let robots = starts
            .iter()
            .zip(&problem.robots)
            .map(|(p, r)| {
                let x0 = start_state(denmpc::Component::info(&Unicycle), *p, &[("yaw", "theta")]);
                let plant = Plant::new(Box::new(Unicycle), &x0).unwrap();
                SimRobot::new(&r.name, plant, &r.command, &[("yaw", "theta")]).unwrap()
            })
            .collect();
        let mappings = problem.inputs().into_iter().map(|i| i.mapping).collect();
        Self { robots, mappings }
    }

    fn step(&mut self, shared: &Shared, now_ns: u64, dt: f64) {
        for (k, (r, m)) in self.robots.iter_mut().zip(&mut self.mappings).enumerate() {
            let u = shared.agent(k).command().map_or([0.0; 6], |(u, _)| u);
            r.step(now_ns as f64 * 1e-9, u, dt).unwrap();
            let (position, yaw) = r.pose();
            let input = PoseInput {
                stamp: Stamp::from_nanos(EPOCH_NS + now_ns as i64),
                position,
                orientation: quaternion_of_yaw(yaw),
                twist: None,
            };
            let mut values = [0.0; MAX_VALUES];
            let n = m.names().len();
            m.measure(&input, &mut values[..n]).unwrap();
            shared
                .agent(k)
                .post_measurement(input.stamp, &values[..n], now_ns);
        }
    }

    fn distance(&self, k: usize, p: [f64; 2]) -> f64 {
        let (q, _) = self.robots[k].pose();
        (q[0] - p[0]).hypot(q[1] - p[1])
    }

    fn between(&self) -> f64 {
        let (p, _) = self.robots[0].pose();
        self.distance(1, [p[0], p[1]])
    }
}

fn setup() -> (Controller, Arc<Shared>, RequestSender, FakeTransport) {
    setup_with(settings())
}

fn setup_with(settings: Settings) -> (Controller, Arc<Shared>, RequestSender, FakeTransport) {
    setup_from(problem_with(settings))
}

/// The controller of `p` with its fake transport; r2 faces r1 from 1.5 m beyond r1's target.
fn setup_from(p: RobotProblem) -> (Controller, Arc<Shared>, RequestSender, FakeTransport) {
    let io = FakeTransport::new(
        &p,
        &[[0.0, 0.0, 0.0, 0.0], [2.5, 0.0, 0.0, core::f64::consts::PI]],
    );
    let shared = Arc::new(Shared::new(p.robots.len()));
    let (tx, rx) = requests();
    let c = Controller::new(
        p,
        Arc::clone(&shared),
        ControllerConfig::default(),
        rx,
        None,
    )
    .unwrap();
    (c, shared, tx, io)
}

/// `steps` control updates of 10 ms; returns the allocations of those without events and
/// adoption, and the smallest distance between the robots.
fn run(
    c: &mut Controller,
    io: &mut FakeTransport,
    shared: &Shared,
    from: u64,
    steps: u64,
) -> (u64, f64) {
    let dt = 10_000_000;
    let (mut allocs, mut closest) = (0, f64::INFINITY);
    for k in from..from + steps {
        io.step(shared, k * dt, 0.01);
        let before = allocations();
        let t = c.tick(k * dt + 1);
        if t.events == 0 && !t.adopted {
            allocs += allocations() - before;
        }
        assert!(
            matches!(
                t.outcome,
                Outcome::Converged | Outcome::MaxIterations | Outcome::Breakdown
            ),
            "step {k}: {t:?}"
        );
        if c.status().active == 0b11 {
            closest = closest.min(io.between());
        }
    }
    (allocs, closest)
}

#[test]
fn a_user_composition_tracks_targets_and_a_robot_joins_with_its_coupling() {
    let (mut c, shared, tx, mut io) = setup();
    // Straight ahead of r1 (a unicycle cannot move sideways: a target beside it is reached
    // only by a manoeuvre a short horizon does not see).
    let goal1 = [1.0, 0.0];
    shared.agent(0).post_target([goal1[0], goal1[1], 0.0], 0.0);
    io.step(&shared, 0, 0.01);
    assert!(matches!(
        c.tick(1).outcome,
        Outcome::Converged | Outcome::MaxIterations
    ));
    let (mut allocs, _) = run(&mut c, &mut io, &shared, 1, 1500);
    let d = io.distance(0, goal1);
    eprintln!("r1 {d:.4} m from its target after 15 s");
    assert!(d < 0.05, "r1 {d} m from its target after 15 s");
    assert_eq!(
        shared.agent(1).command().unwrap().1,
        CommandMode::Inactive,
        "r2 is not in the problem"
    );

    // r2 joins with the coupling, and is sent onto r1's position, head-on: only the coupling
    // keeps them apart.
    tx.send(parse_command(c.roster(), "add r2").unwrap())
        .unwrap();
    shared.agent(1).post_target([goal1[0], goal1[1], 0.0], 0.0);
    let (a, closest) = run(&mut c, &mut io, &shared, 1501, 1500);
    allocs += a;
    assert_eq!(c.status().active, 0b11);
    assert_eq!(c.composition().len(), 3, "r1, r2, apart/r1/r2");
    assert_eq!(shared.agent(1).command().unwrap().1, CommandMode::Control);
    eprintln!(
        "closest approach {closest:.3} m; r2 {:.3} m from its target",
        io.distance(1, goal1)
    );
    assert!(closest > 0.4, "closest approach {closest} m (d_min 0.6)");
    assert!(
        io.distance(1, goal1) < 1.0,
        "r2 went towards its target: {} m",
        io.distance(1, goal1)
    );

    tx.send(parse_command(c.roster(), "remove r2").unwrap())
        .unwrap();
    allocs += run(&mut c, &mut io, &shared, 3001, 500).0;
    assert_eq!(c.status().active, 0b01);
    assert_eq!(c.composition().len(), 1);
    assert_eq!(shared.agent(1).command().unwrap().1, CommandMode::Inactive);
    assert_eq!(c.status().events_refused, 0);
    assert_eq!(allocs, 0, "allocations in 3500 updates without events");
}

/// The same head-on join with the horizon start and the polish (no time budget, so that the
/// run is deterministic). Their plan, like the zero-horizon start's, sends r2 through r1's
/// soft wall within the 1.5 s horizon and leaves `||F||` about 10 over the whole horizon;
/// from there the continuation spikes to `||F||` 3e4 and is rolled back at step 1679 (the
/// zero-horizon start survives it only with kmax 10: with kmax 20 it is rolled back too).
/// The documented rule for such problems: `EventRestart::Fallback` restarts cold (the
/// horizon regrows from zero) when the warm start leaves `||F||` above its threshold.
#[test]
fn a_head_on_join_with_the_horizon_start_goes_through_with_the_fallback() {
    let (mut c, shared, tx, mut io) = setup_with(Settings {
        event_start: EventStart::HORIZON,
        event_polish: EventPolish::ONE,
        event_budget: Some(f64::INFINITY),
        event_restart: EventRestart::Fallback { max_residual: 1.0 },
        ..settings()
    });
    let goal1 = [1.0, 0.0];
    shared.agent(0).post_target([goal1[0], goal1[1], 0.0], 0.0);
    io.step(&shared, 0, 0.01);
    c.tick(1);
    run(&mut c, &mut io, &shared, 1, 1500);
    tx.send(parse_command(c.roster(), "add r2").unwrap())
        .unwrap();
    shared.agent(1).post_target([goal1[0], goal1[1], 0.0], 0.0);
    let (_, closest) = run(&mut c, &mut io, &shared, 1501, 1);
    let horizon = c.solver().horizon_length(15.01);
    assert!(
        horizon < 0.1,
        "no cold restart at the join: T = {horizon} s"
    );
    // Past the steps where the warm starts were rolled back (1614 and 1679).
    let (_, later) = run(&mut c, &mut io, &shared, 1502, 400);
    let closest = closest.min(later);
    eprintln!("closest approach {closest:.3} m");
    assert!(closest > 0.4, "closest approach {closest} m (d_min 0.6)");
    assert_eq!(c.status().active, 0b11);
}

#[test]
fn set_up_errors_name_what_does_not_fit() {
    let err = |p: RobotProblem| {
        let shared = Arc::new(Shared::new(p.robots.len()));
        Controller::new(p, shared, ControllerConfig::default(), requests().1, None)
            .unwrap_err()
            .to_string()
    };
    // The estimator's `yaw` not renamed: the model's `theta` is fed by nothing.
    let mut p = problem();
    p.robots[0] = Robot::new("r1", VelocityEstimator::default(), twist());
    let e = err(p);
    assert!(e.contains("robot `r1`: state `theta` of Unicycle"), "{e}");
    let mut p = problem();
    p.robots[0].command = TwistMap::velocity_references();
    let e = err(p);
    assert!(e.contains("linear.x: Unicycle has no control `ux`"), "{e}");
    let mut p = problem();
    p.robots[0].target = Some(Target::states("goal"));
    let e = err(p);
    assert!(e.contains("no parameter `goal`"), "{e}");
    let mut p = problem();
    p.robots[0].target = Some(Target::entries("x_des", &["x", "y"]));
    let e = err(p);
    assert!(e.contains("has 3 entries, the target gives 2"), "{e}");
    let mut p = problem();
    p.robots.remove(0);
    let e = err(p);
    assert!(e.contains("agent `r1` has no robot"), "{e}");
    let mut p = problem();
    p.robots[1].name = "r1".into();
    assert!(err(p).contains("named twice"));
}

denmpc_macros::agent! {
    /// A point robot, which the unicycle's robot spec does not fit (no `v`, `w`, `theta`).
    pub struct Point {
        state x, y;
        control vx, vy;
        param x_des = [0, 0];
        dynamics { x = vx, y = vy }
        stage_cost = norm2(states - x_des) + 0.1 * norm2(controls);
    }
}

#[test]
fn a_join_its_robot_cannot_control_is_refused_with_the_reason() {
    let mut p = problem();
    p.joinable
        .push(Joinable::new("r2_point", |_: &Composition| {
            vec![Event::AddAgent {
                component: Box::new(Point),
                options: AddOptions::named("r2"),
            }]
        }));
    let shared = Arc::new(Shared::new(p.robots.len()));
    let (tx, rx) = requests();
    let (log_tx, log) = std::sync::mpsc::channel();
    let mut c = Controller::new(
        p,
        Arc::clone(&shared),
        ControllerConfig::default(),
        rx,
        Some(log_tx),
    )
    .unwrap();
    tx.send(parse_command(c.roster(), "add r2_point").unwrap())
        .unwrap();
    let t = c.tick(1);
    assert_eq!(t.events, 1);
    assert_eq!(c.composition().len(), 1, "nothing added");
    assert_eq!(c.status().events_refused, 1);
    let lines: Vec<String> = log.try_iter().collect();
    assert!(
        lines
            .iter()
            .any(|l| l.contains("event refused: add agent r2 (Point)")
                && l.contains("robot `r2`: linear.x: Point has no control `v`")),
        "{lines:?}"
    );
}

denmpc_macros::agent! {
    /// The unicycle with its speed bound written as a user writes a hard bound: auxiliary
    /// variables with every option at its default.
    pub struct BoundedUnicycle {
        state x, y, theta;
        control v, w;
        param q = [1, 1, 0], r = [1, 1], x_des = [0, 0, 0];
        dynamics { x = v * cos(theta), y = v * sin(theta), theta = w }
        stage_cost = quad(states - x_des, q) + quad(controls, r);
        final_cost = quad(states - x_des, q);
        inequality speed: sq(v) <= 0.25, auxiliary();
    }
}

/// The controller adapts a reward left to the default like the closed loop does: from
/// `1e4` times the default at the start, falling; a robot that joins starts its own course
/// while the first keeps its; the loop still allocates nothing outside events.
#[test]
fn rewards_left_to_the_default_are_adapted_also_for_a_robot_that_joins() {
    let mut ocp = Composition::new();
    ocp.add_agent(Box::new(BoundedUnicycle), AddOptions::named("r1"))
        .unwrap();
    let r2 = Joinable::new("r2", |_: &Composition| {
        vec![Event::AddAgent {
            component: Box::new(BoundedUnicycle),
            options: AddOptions::named("r2"),
        }]
    });
    let p = RobotProblem::new(
        ocp,
        settings(),
        vec![
            Robot::new("r1", mapping(), twist()),
            Robot::new("r2", mapping(), twist()),
        ],
    )
    .with_joinable([r2]);
    let (mut c, shared, tx, mut io) = setup_from(p);
    let reward = |c: &Controller, robot: &str| {
        let comp = c.composition();
        comp.param(comp.handle(robot).unwrap(), "speed.reward")
            .unwrap()[0]
    };
    assert_eq!(reward(&c, "r1"), 10.0, "starts at 1e4 times the default");
    shared.agent(0).post_target([1.0, 0.0, 0.0], 0.0);
    let (allocs, _) = run(&mut c, &mut io, &shared, 0, 300);
    let r1 = reward(&c, "r1");
    eprintln!("r1's reward after 3 s: {r1:.4}");
    assert!((1e-3..10.0).contains(&r1), "r1's reward falls: {r1}");
    assert_eq!(allocs, 0);

    tx.send(parse_command(c.roster(), "add r2").unwrap())
        .unwrap();
    run(&mut c, &mut io, &shared, 300, 1);
    let (r1_after, r2) = (reward(&c, "r1"), reward(&c, "r2"));
    eprintln!("after the join: r1 {r1_after:.4}, r2 {r2:.4}");
    assert!(r1_after <= r1, "r1 keeps its course: {r1_after} after {r1}");
    assert!(r2 > 9.0, "r2 starts its own: {r2}");
}
