//! Two agents over zenoh on loopback in one process (each with its own session): the
//! liveliness token and the first prediction make a join, predictions flow both ways
//! through the I/O threads, hostile payloads on a neighbour's key are rejected without a
//! change, dropping an agent's session is a leave. The loop never allocates between events.

use std::net::TcpListener;
use std::time::{Duration, Instant};

use denmpc::alloc_counter::{CountingAllocator, allocations};
use denmpc::local::LocalProblem;
use denmpc::sim::Plant;
use denmpc_distributed::agent::Agent;
use denmpc_distributed::membership::CouplingRule;
use denmpc_distributed::node::Node;
use denmpc_distributed::payload::encode;
use denmpc_distributed::scenarios::{collision_avoidance, formation_agent};
use denmpc_distributed::transport::{Endpoints, Exchange, Reshaped, open, prediction_key};
use zenoh::Wait;

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

/// runtime-formation's solver settings (also the swarm's).
use denmpc_distributed::scenarios::formation_settings as settings;

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

struct Robot {
    node: Node,
    plant: Plant,
    x: Vec<f64>,
}

fn robot(group: &str, name: &str, x0: [f64; 6], e: &Endpoints) -> Robot {
    let spec = formation_agent(name, x0);
    let mut local = LocalProblem::new((spec.make)(), name, Some(spec.params.clone())).unwrap();
    for (make, p) in &spec.constraints {
        local.add_constraint(make(), None, Some(p.clone())).unwrap();
    }
    let info = local.composition().info(local.own()).unwrap();
    let mut agent = Agent::new(local, settings()).unwrap();
    let ca = collision_avoidance("a", "b");
    agent
        .set_rules(vec![CouplingRule {
            coupling: ca.make,
            params: ca.params,
            types: None,
            radius: None,
            position: CouplingRule::XYZ,
            acting_on_i_only: false,
        }])
        .unwrap();
    agent.initialize(0.0, &x0).unwrap();
    let session = open(e).unwrap();
    let exchange = Exchange::new(session, group, name, info.name, agent.publication()).unwrap();
    let plant = Plant::new((spec.make)(), &x0)
        .and_then(|p| p.with_params(&spec.params))
        .unwrap();
    Robot {
        node: Node::new(agent, exchange, vec![info]),
        plant,
        x: x0.to_vec(),
    }
}

fn interval(r: &mut Robot, t: f64) -> denmpc_distributed::node::Interval {
    let Robot { node, plant, x } = r;
    let i = node.interval(t, x).unwrap();
    plant.step(t, node.agent.control(), settings().dt).unwrap();
    x.copy_from_slice(plant.state());
    i
}

/// uav1 (listening on a free loopback port) and uav2 (connecting to it) 2 m apart in group
/// `group`, and the connecting endpoints (for another session).
fn pair(group: &str) -> (Robot, Robot, Endpoints) {
    let port = free_port();
    let listen = Endpoints {
        listen: vec![format!("tcp/127.0.0.1:{port}")],
        ..Endpoints::default()
    };
    let connect = Endpoints {
        connect: vec![format!("tcp/127.0.0.1:{port}")],
        ..Endpoints::default()
    };
    let a = robot(group, "uav1", [0.0, -1.0, 2.0, 0.0, 0.0, 0.0], &listen);
    let b = robot(group, "uav2", [0.0, 1.0, 2.0, 0.0, 0.0, 0.0], &connect);
    (a, b, connect)
}

#[test]
fn two_agents_join_exchange_reject_and_leave_over_zenoh() {
    let group = format!("test{}", std::process::id());
    let (mut a, mut b, connect) = pair(&group);
    let dt = settings().dt;
    let start = Instant::now();
    let mut k = 0usize;
    // Until both have joined (bounded by wall time), the loop paced by a short sleep so
    // that the I/O threads deliver.
    while !(a.node.agent.local().has_neighbour("uav2")
        && b.node.agent.local().has_neighbour("uav1"))
    {
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "no join within 20 s"
        );
        interval(&mut a, k as f64 * dt);
        interval(&mut b, k as f64 * dt);
        k += 1;
        std::thread::sleep(Duration::from_millis(2));
    }
    assert_eq!(
        a.node.agent.local().couplings().collect::<Vec<_>>(),
        vec!["CollisionAvoidancePair/uav1/uav2"]
    );
    // Flying together: predictions arrive, no allocation in the loop between events.
    let mut received = 0;
    let mut alloc_free = 0;
    let mut min_d = f64::INFINITY;
    for _ in 0..300 {
        let before = allocations();
        let ia = interval(&mut a, k as f64 * dt);
        let ib = interval(&mut b, k as f64 * dt);
        if ia.events + ib.events == 0 {
            assert_eq!(allocations() - before, 0, "allocations at interval {k}");
            alloc_free += 1;
        }
        received += ia.received;
        let d = ((a.x[0] - b.x[0]).powi(2) + (a.x[1] - b.x[1]).powi(2)).sqrt();
        min_d = min_d.min(d);
        k += 1;
        std::thread::sleep(Duration::from_millis(1));
    }
    assert!(alloc_free > 250);
    assert!(
        received > 100,
        "{received} predictions of uav2 taken by uav1"
    );
    assert!(min_d > 1.2, "closest approach {min_d}");
    let sent = b
        .node
        .exchange
        .counters()
        .sent
        .load(std::sync::atomic::Ordering::Relaxed);
    assert!(sent > 100);

    // Hostile payloads on uav2's key while uav2 is paused: rejected, none taken by uav1.
    // First let uav2's last predictions arrive.
    for _ in 0..30 {
        a.node.interval(k as f64 * dt, &a.x).unwrap();
        k += 1;
        std::thread::sleep(Duration::from_millis(10));
    }
    let accepted = |r: &Robot| {
        r.node
            .exchange
            .counters()
            .accepted
            .load(std::sync::atomic::Ordering::Relaxed)
    };
    let accepted_before = accepted(&a);
    let taken_before = a.node.agent.local().prediction("uav2").unwrap().received();
    let rejected_before = a.node.rejected;
    let intruder = open(&connect).unwrap();
    let publisher = intruder
        .declare_publisher(prediction_key(&group, "uav2"))
        .wait()
        .unwrap();
    let mut good = Vec::new();
    encode("uav2", "Rhmy", 1, 1, b.node.agent.publication(), &mut good);
    let mut nan = good.clone();
    let at = nan.len() - 8;
    nan[at..].copy_from_slice(&f64::NAN.to_le_bytes());
    let hostile: Vec<Vec<u8>> = vec![
        good[..good.len() / 2].to_vec(), // truncated
        nan,                             // NaN
        good.clone(),                    // replay: epoch 1 is older than uav2's
        b"not a prediction".to_vec(),
    ];
    std::thread::sleep(Duration::from_millis(300));
    for h in &hostile {
        publisher.put(h.as_slice()).wait().unwrap();
    }
    let t_wait = Instant::now();
    while a.node.rejected < rejected_before + hostile.len() as u64 {
        assert!(
            t_wait.elapsed() < Duration::from_secs(10),
            "rejections not reported"
        );
        a.node.interval(k as f64 * dt, &a.x).unwrap();
        k += 1;
        std::thread::sleep(Duration::from_millis(5));
    }
    assert_eq!(
        accepted(&a),
        accepted_before,
        "a hostile payload was accepted"
    );
    let taken = a.node.agent.local().prediction("uav2").unwrap().received();
    assert_eq!(
        taken, taken_before,
        "a hostile payload reached uav1's problem"
    );
    let last = a
        .node
        .last_rejected
        .as_ref()
        .map(|(f, e)| format!("{f}: {e}"));
    eprintln!(
        "{} rejected, the last {last:?}",
        a.node.rejected - rejected_before
    );

    // uav2's session closes: its token goes, uav1 removes it and its coupling.
    drop(b);
    let t_wait = Instant::now();
    while a.node.agent.local().has_neighbour("uav2") {
        assert!(
            t_wait.elapsed() < Duration::from_secs(20),
            "no leave within 20 s"
        );
        interval(&mut a, k as f64 * dt);
        k += 1;
        std::thread::sleep(Duration::from_millis(5));
    }
    assert_eq!(a.node.agent.local().couplings().count(), 0);
}

fn accepted(r: &Robot) -> u64 {
    r.node
        .exchange
        .counters()
        .accepted
        .load(std::sync::atomic::Ordering::Relaxed)
}

/// Steps `b` once (it publishes) and waits until `a`'s I/O thread has accepted that
/// prediction into its inbox, without stepping `a` (so that the loop has not taken it).
fn one_prediction_pending(a: &Robot, b: &mut Robot, t: f64) {
    // Whatever was in flight arrives first.
    std::thread::sleep(Duration::from_millis(50));
    let before = accepted(a);
    interval(b, t);
    let start = Instant::now();
    while accepted(a) == before {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "no prediction within 10 s"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// A radius event (the coupling removed, the neighbour parked, then coupled again) keeps the
/// staying neighbour's inbox: what the loop took of it goes on, and a prediction that arrived
/// just before the event is taken in the interval of the event. The reshape of old, which
/// rebuilt every inbox, loses such a prediction (shown at the end).
#[test]
fn a_radius_event_keeps_the_neighbours_inbox_and_loses_no_prediction() {
    let (mut a, mut b, _) = pair(&format!("reshape{}", std::process::id()));
    let dt = settings().dt;
    let start = Instant::now();
    let mut k = 0usize;
    while a.node.exchange.taken_version("uav2").unwrap_or(0) < 5
        || !b.node.agent.local().has_neighbour("uav1")
    {
        assert!(start.elapsed() < Duration::from_secs(20), "no exchange");
        interval(&mut a, k as f64 * dt);
        interval(&mut b, k as f64 * dt);
        k += 1;
        std::thread::sleep(Duration::from_millis(2));
    }
    let radius_rule = |r: f64| {
        let ca = collision_avoidance("a", "b");
        CouplingRule {
            coupling: ca.make,
            params: ca.params,
            types: None,
            radius: Some(r),
            position: CouplingRule::XYZ,
            acting_on_i_only: false,
        }
    };
    let received = |r: &Robot| r.node.agent.local().prediction("uav2").unwrap().received();
    // About 2 m apart: a radius of 0.5 m removes the coupling, one of 10 m adds it again.
    for (radius, coupled) in [(0.5, false), (10.0, true)] {
        one_prediction_pending(&a, &mut b, k as f64 * dt);
        let (taken, got) = (a.node.exchange.taken_version("uav2").unwrap(), received(&a));
        a.node.agent.set_rules(vec![radius_rule(radius)]).unwrap();
        let i = interval(&mut a, k as f64 * dt);
        k += 1;
        assert_eq!(i.events, 1, "radius {radius}");
        assert_eq!(a.node.agent.local().is_coupled_with("uav2"), coupled);
        assert_eq!(a.node.agent.local().is_parked("uav2"), !coupled);
        assert_eq!(
            i.received, 1,
            "the pending prediction taken (radius {radius})"
        );
        assert_eq!(received(&a), got + 1);
        assert!(
            a.node.exchange.taken_version("uav2").unwrap() > taken,
            "the same mailbox goes on"
        );
        // Nothing to rebuild left: a reshape now keeps everything.
        assert_eq!(
            a.node.reshape(),
            Reshaped {
                kept: 1,
                ..Reshaped::default()
            }
        );
    }
    // The old reshape rebuilt the inbox: the pending prediction is lost, the new mailbox
    // starts from nothing.
    one_prediction_pending(&a, &mut b, k as f64 * dt);
    let r = a.node.reshape_rebuilding_every_inbox();
    assert_eq!((r.kept, r.built, r.outgoing_rebuilt), (0, 1, true));
    assert_eq!(a.node.exchange.taken_version("uav2"), Some(0));
    assert_eq!(a.node.exchange.take(a.node.agent.local_mut()), 0);
}

/// What a reshape keeps, builds and drops, by neighbour list and layout (a session of its
/// own, no peers: the registrations are only counted).
#[test]
fn a_reshape_builds_only_new_or_re_laid_out_inboxes_and_drops_only_those_that_left() {
    use denmpc::local::{Prediction, Section};
    let plain = Prediction::new(6, 4, 10, Vec::new());
    let with_rows = Prediction::new(
        6,
        4,
        10,
        vec![Section {
            key: "K/uav1/c".into(),
            offset: 0,
            width: 2,
        }],
    );
    let session = open(&Endpoints::default()).unwrap();
    let group = format!("shapes{}", std::process::id());
    let mut ex = Exchange::new(session, &group, "uav1", "Rhmy", &plain).unwrap();
    fn list<'a>(
        names: &[(&'a str, &'a Prediction)],
    ) -> impl Iterator<Item = (&'a str, &'a Prediction, &'a str)> {
        let v: Vec<_> = names.iter().map(|&(n, p)| (n, p, "Rhmy")).collect();
        v.into_iter()
    }
    let (plain_ref, rows_ref) = (&plain, &with_rows);
    let r = ex.reshape(list(&[("a", plain_ref), ("b", plain_ref)]), &plain);
    assert_eq!(
        (r.kept, r.built, r.dropped, r.outgoing_rebuilt),
        (0, 2, 0, false)
    );
    let r = ex.reshape(
        list(&[("a", plain_ref), ("b", plain_ref), ("c", plain_ref)]),
        &plain,
    );
    assert_eq!((r.kept, r.built, r.dropped), (2, 1, 0), "c joined");
    // b left, c's layout changed (a coupling that needs its multipliers), the own
    // publication's too.
    let r = ex.reshape(list(&[("a", plain_ref), ("c", rows_ref)]), rows_ref);
    assert_eq!(
        (r.kept, r.built, r.dropped, r.outgoing_rebuilt),
        (1, 1, 1, true)
    );
    assert_eq!(ex.taken_version("b"), None);
    assert_eq!(ex.taken_version("c"), Some(0));
    // The own prediction is handed over only in its current layout.
    let r = ex.reshape(list(&[("a", plain_ref), ("c", rows_ref)]), rows_ref);
    assert_eq!(
        (r.kept, r.built, r.dropped, r.outgoing_rebuilt),
        (2, 0, 0, false)
    );
}
