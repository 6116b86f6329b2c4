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
use denmpc_distributed::transport::{Endpoints, Exchange, open, prediction_key};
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
    agent.set_rules(vec![CouplingRule {
        coupling: ca.make,
        params: ca.params,
        types: None,
        radius: None,
        acting_on_i_only: false,
    }]);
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

#[test]
fn two_agents_join_exchange_reject_and_leave_over_zenoh() {
    let group = format!("test{}", std::process::id());
    let port = free_port();
    let listen = Endpoints {
        listen: vec![format!("tcp/127.0.0.1:{port}")],
        ..Endpoints::default()
    };
    let connect = Endpoints {
        connect: vec![format!("tcp/127.0.0.1:{port}")],
        ..Endpoints::default()
    };
    let mut a = robot(&group, "uav1", [0.0, -1.0, 2.0, 0.0, 0.0, 0.0], &listen);
    let mut b = robot(&group, "uav2", [0.0, 1.0, 2.0, 0.0, 0.0, 0.0], &connect);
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
