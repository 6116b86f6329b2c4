//! The control loop of the built-in scenarios without ROS: a fake transport (the simulated
//! robots' plants and the pose estimator, as the I/O threads would run them) feeds the
//! controller's slots. Checks that the loop converges, that it never allocates outside its
//! event phase (counting allocator), that the handover works with the I/O on another thread,
//! timeouts and the safe command, agents joining and leaving by events.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use denmpc::alloc_counter::{CountingAllocator, allocations};
use denmpc_ros::VelocityEstimator;
use denmpc_ros::command::{Request, RequestSender, parse_command, requests};
use denmpc_ros::controller::{Controller, ControllerConfig};
use denmpc_ros::estimator::{EstimatorConfig, quaternion_of_yaw};
use denmpc_ros::measure::{MAX_VALUES, Measure, PoseInput};
use denmpc_ros::robot_sim::SimRobot;
use denmpc_ros::shared::{CommandMode, Outcome, Shared};
use denmpc_ros::stamp::Stamp;
use denmpc_ros_scenarios::scenario::{RobotScenario, build};

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

/// The robots of a scenario with their estimators: what the sim process and the controller's
/// subscriptions do, without the wire.
struct FakeTransport {
    robots: Vec<SimRobot>,
    estimators: Vec<VelocityEstimator>,
}

const EPOCH_NS: i64 = 1_700_000_000_000_000_000;

impl FakeTransport {
    fn new(s: &RobotScenario) -> Self {
        Self {
            robots: s.sim_robots().unwrap(),
            estimators: s
                .agents
                .iter()
                .map(|_| VelocityEstimator::new(EstimatorConfig::default()).unwrap())
                .collect(),
        }
    }

    /// Applies the latest commands over `dt` and posts the new poses, stamped `now_ns`.
    fn step(&mut self, shared: &Shared, now_ns: u64, dt: f64) {
        for (k, (r, e)) in self.robots.iter_mut().zip(&mut self.estimators).enumerate() {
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
            e.measure(&input, &mut values).unwrap();
            shared
                .agent(k)
                .post_measurement(input.stamp, &values[..10], now_ns);
        }
    }

    fn distance(&self, k: usize, p: [f64; 3]) -> f64 {
        let (q, _) = self.robots[k].pose();
        (0..3).map(|i| (q[i] - p[i]).powi(2)).sum::<f64>().sqrt()
    }
}

fn controller(id: &str) -> (Controller, Arc<Shared>, RequestSender, Arc<RobotScenario>) {
    let s = Arc::new(build(id, None, None).unwrap());
    let shared = Arc::new(Shared::new(s.agents.len()));
    let (tx, rx) = requests();
    let c = Controller::new(
        s.problem(EstimatorConfig::default()).unwrap(),
        Arc::clone(&shared),
        ControllerConfig::default(),
        rx,
        None,
    )
    .unwrap();
    (c, shared, tx, s)
}

/// The request that adds joinable `path`.
fn join(c: &Controller, path: &str) -> Request {
    Request::Join(c.roster().joinable.iter().position(|p| p == path).unwrap())
}

/// Ticks `steps` times at `dt`; returns the allocations of the ticks without events and
/// adoption and those of the others, and asserts every update solved.
fn run(
    c: &mut Controller,
    io: &mut FakeTransport,
    shared: &Shared,
    from: u64,
    steps: u64,
    dt_ns: u64,
) -> (u64, u64) {
    let (mut allocs, mut event_allocs) = (0, 0);
    for k in from..from + steps {
        let now = k * dt_ns;
        io.step(shared, now, dt_ns as f64 * 1e-9);
        let before = allocations();
        let t = c.tick(now + 1);
        let n = allocations() - before;
        if t.events == 0 && !t.adopted {
            allocs += n;
        } else {
            event_allocs += n;
        }
        assert!(
            matches!(
                t.outcome,
                Outcome::Converged | Outcome::MaxIterations | Outcome::Breakdown
            ),
            "step {k}: {t:?}"
        );
    }
    (allocs, event_allocs)
}

#[test]
fn formation_converges_and_the_loop_allocates_only_for_events() {
    let (mut c, shared, tx, s) = controller("formation");
    let mut io = FakeTransport::new(&s);
    let dt = 10_000_000;
    // Targets far enough apart for the collision avoidance to be negligible.
    let targets = [[1.0, -1.5, 2.5], [-1.0, 1.5, 1.5], [2.5, 0.0, 2.0]];
    for (k, p) in targets.iter().enumerate() {
        shared.agent(k).post_target(*p, 0.0);
    }
    // The first tick initialises the solver.
    io.step(&shared, 0, 0.01);
    assert_eq!(c.tick(1).outcome, Outcome::Converged);
    let (mut allocs, _) = run(&mut c, &mut io, &shared, 1, 3000, dt);
    for k in 0..2 {
        let d = io.distance(k, targets[k]);
        assert!(d < 0.05, "uav{} {d} m from its target after 30 s", k + 1);
    }
    tx.send(join(&c, "uav3")).unwrap();
    let (a, event_allocs) = run(&mut c, &mut io, &shared, 3001, 3000, dt);
    allocs += a;
    // The counter counts: the event phase allocates (new component, layout, solver buffers).
    assert!(event_allocs > 0);
    assert_eq!(c.status().active, 0b111);
    assert!(io.distance(2, targets[2]) < 0.05, "uav3 at its target");
    let roster = Arc::clone(c.roster());
    tx.send(parse_command(&roster, "set uav1 weight_u 6 6 3 3.1").unwrap())
        .unwrap();
    tx.send(parse_command(&roster, "remove uav3").unwrap())
        .unwrap();
    allocs += run(&mut c, &mut io, &shared, 6001, 1000, dt).0;
    assert_eq!(c.status().active, 0b011);
    assert_eq!(shared.agent(2).command().unwrap().1, CommandMode::Inactive);
    assert_eq!(c.status().events_refused, 0);
    assert_eq!(allocs, 0, "allocations in 7000 updates without events");
}

#[test]
fn pose_tracking_with_the_io_on_another_thread_never_allocates_in_the_loop() {
    let (mut c, shared, _tx, s) = controller("pose-ardrone");
    let target = [1.0, 0.5, 1.8];
    shared.agent(0).post_target(target, 0.5);
    let stop = Arc::new(AtomicBool::new(false));
    // Distance to the target as f64 bits, published by the I/O thread.
    let distance = Arc::new(AtomicU64::new(f64::INFINITY.to_bits()));
    // The fake I/O thread: 240 Hz poses as from a motion-capture system, on the wall clock.
    // The plant advances by the time that really passed (a loaded CI machine oversleeps), so
    // it behaves like a physical robot rather than a simulation that falls behind.
    let io_thread = {
        let (shared, stop, s) = (Arc::clone(&shared), Arc::clone(&stop), Arc::clone(&s));
        let distance = Arc::clone(&distance);
        std::thread::spawn(move || {
            let mut io = FakeTransport::new(&s);
            let period = Duration::from_nanos(4_166_667);
            let mut last = shared.now_ns();
            let mut next = Instant::now();
            while !stop.load(Ordering::Relaxed) {
                let now = shared.now_ns();
                let dt = (now.saturating_sub(last) as f64 * 1e-9).clamp(1e-4, 0.05);
                last = now;
                io.step(&shared, now, dt);
                distance.store(io.distance(0, target).to_bits(), Ordering::Relaxed);
                next += period;
                std::thread::sleep(next.saturating_duration_since(Instant::now()));
            }
        })
    };
    let dt = Duration::from_millis(10);
    let start = Instant::now();
    let mut next = start;
    let (mut allocs, mut solved) = (0, 0);
    // Settling takes about 6 s on an idle machine; the deadline leaves room for a loaded one.
    let deadline = Duration::from_secs(40);
    let mut d = f64::INFINITY;
    while start.elapsed() < deadline {
        let before = allocations();
        let t = c.tick(shared.now_ns());
        let n = allocations() - before;
        if t.events == 0 && !t.adopted {
            allocs += n;
        }
        solved += u64::from(matches!(
            t.outcome,
            Outcome::Converged | Outcome::MaxIterations | Outcome::Breakdown
        ));
        d = f64::from_bits(distance.load(Ordering::Relaxed));
        if d < 0.1 && start.elapsed() > Duration::from_secs(2) {
            break;
        }
        next += dt;
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    }
    let elapsed = start.elapsed();
    stop.store(true, Ordering::Relaxed);
    io_thread.join().unwrap();
    assert_eq!(allocs, 0, "allocations in the control loop");
    assert!(solved > 100, "{solved} solved updates");
    assert!(d < 0.1, "{d} m from the target after {elapsed:?}");
    assert_eq!(c.status().timed_out, 0);
}

fn post(shared: &Shared, k: usize, p: [f64; 3], yaw: f64, now_ns: u64) {
    let mut e = VelocityEstimator::default();
    let input = PoseInput {
        stamp: Stamp::from_nanos(1_000_000_000 + now_ns as i64),
        position: p,
        orientation: quaternion_of_yaw(yaw),
        twist: None,
    };
    let mut values = [0.0; MAX_VALUES];
    e.measure(&input, &mut values).unwrap();
    shared
        .agent(k)
        .post_measurement(input.stamp, &values[..10], now_ns);
}

const MS: u64 = 1_000_000;

#[test]
fn waits_for_measurements_then_controls_towards_the_target() {
    let (mut c, shared, _tx, _) = controller("pose-ardrone");
    let t = c.tick(10 * MS);
    assert_eq!(t.outcome, Outcome::Waiting);
    assert_eq!(
        shared.agent(0).command(),
        Some(([0.0; 6], CommandMode::Waiting))
    );
    assert_eq!(c.status().missing, 1);
    post(&shared, 0, [0.0, 0.0, 1.5], 0.0, 15 * MS);
    shared.agent(0).post_target([1.0, 0.0, 1.5], 0.0);
    let t = c.tick(20 * MS);
    assert!(matches!(
        t.outcome,
        Outcome::Converged | Outcome::MaxIterations
    ));
    // The horizon grows from zero (alpha = 1): after 1.5 s it is 0.78 s long.
    for k in 3..150 {
        post(&shared, 0, [0.0, 0.0, 1.5], 0.0, k * 10 * MS);
        c.tick(k * 10 * MS + MS);
    }
    let (u, mode) = shared.agent(0).command().unwrap();
    assert_eq!(mode, CommandMode::Control);
    assert!(u[0] > 0.1, "forward towards x = 1: {u:?}");
    assert_eq!(c.status().initializations, 1);
}

#[test]
fn stale_then_timed_out_gives_the_safe_command_and_control_resumes() {
    let (mut c, shared, _tx, _) = controller("pose-ardrone");
    shared.agent(0).post_target([1.0, 0.0, 1.5], 0.0);
    post(&shared, 0, [0.0, 0.0, 1.5], 0.0, 0);
    c.tick(10 * MS);
    assert_eq!(c.status().stale, 0);
    c.tick(150 * MS);
    assert_eq!((c.status().stale, c.status().timed_out), (1, 0));
    assert_eq!(shared.agent(0).command().unwrap().1, CommandMode::Control);
    c.tick(600 * MS);
    assert_eq!(c.status().timed_out, 1);
    assert_eq!(
        shared.agent(0).command(),
        Some(([0.0; 6], CommandMode::Safe))
    );
    post(&shared, 0, [0.0, 0.0, 1.5], 0.0, 700 * MS);
    c.tick(710 * MS);
    assert_eq!(c.status().timed_out, 0);
    assert_eq!(
        c.status().initializations,
        2,
        "re-initialised on resumption"
    );
    assert_eq!(shared.agent(0).command().unwrap().1, CommandMode::Control);
    assert!(c.status().f_norm.is_finite());
}

#[test]
fn agents_join_and_leave_by_events_with_their_couplings() {
    let (mut c, shared, tx, s) = controller("formation");
    for k in 0..3 {
        let p = s.agents[k].start;
        post(&shared, k, [p[0], p[1], p[2]], p[3], 0);
    }
    c.tick(10 * MS);
    assert_eq!(c.composition().len(), 2 + 2 + 1);
    tx.send(join(&c, "uav3")).unwrap();
    let t = c.tick(20 * MS);
    assert_eq!((t.events, t.adopted), (1, true));
    // uav3, its input limits, its CA couplings to uav1 and uav2.
    assert_eq!(c.composition().len(), 5 + 4);
    assert_eq!(c.status().active, 0b111);
    assert_eq!(shared.agent(2).command().unwrap().1, CommandMode::Control);
    let roster = Arc::clone(c.roster());
    tx.send(parse_command(&roster, "remove uav3").unwrap())
        .unwrap();
    tx.send(parse_command(&roster, "remove uav3").unwrap())
        .unwrap();
    let t = c.tick(30 * MS);
    assert_eq!(t.events, 2);
    assert_eq!(c.composition().len(), 5);
    assert_eq!(
        (c.status().events_applied, c.status().events_refused),
        (5, 1)
    );
    assert_eq!(
        shared.agent(2).command(),
        Some(([0.0; 6], CommandMode::Inactive))
    );
    assert!(matches!(
        c.tick(40 * MS).outcome,
        Outcome::Converged | Outcome::MaxIterations
    ));
}

#[test]
fn a_join_whose_first_event_is_refused_skips_the_rest() {
    let (mut c, shared, tx, s) = controller("formation");
    for k in 0..3 {
        let p = s.agents[k].start;
        post(&shared, k, [p[0], p[1], p[2]], p[3], 0);
    }
    c.tick(10 * MS);
    // uav2 is present: adding it again is refused, and so nothing else of it is added.
    tx.send(join(&c, "uav2")).unwrap();
    c.tick(20 * MS);
    assert_eq!(c.composition().len(), 5);
    assert_eq!(
        (c.status().events_applied, c.status().events_refused),
        (0, 1)
    );
}
