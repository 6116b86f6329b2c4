//! Membership: a join adds the rules' couplings with a warm start, a silent neighbour is
//! flagged stale and then held where it was last predicted, a leave removes it.

use denmpc::alloc_counter::{CountingAllocator, allocations};
use denmpc::local::LocalProblem;
use denmpc::sim::Plant;
use denmpc_distributed::agent::Agent;
use denmpc_distributed::membership::{CouplingRule, Freshness, Member, Staleness};
use denmpc_distributed::problem::Make;
use denmpc_distributed::scenarios::{collision_avoidance_rule, formation_agent};

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

/// runtime-formation's solver settings (also the swarm's).
use denmpc_distributed::scenarios::formation_settings as settings;

fn ca_rule() -> CouplingRule {
    collision_avoidance_rule(None)
}

struct Sim {
    agent: Agent,
    plant: Plant,
    x: Vec<f64>,
}

fn sim(name: &str, x0: [f64; 6]) -> Sim {
    let spec = formation_agent(name, x0);
    let mut local = LocalProblem::new((spec.make)(), name, Some(spec.params.clone())).unwrap();
    for (make, p) in &spec.constraints {
        local.add_constraint(make(), None, Some(p.clone())).unwrap();
    }
    let mut agent = Agent::new(local, settings()).unwrap();
    agent.set_rules(vec![ca_rule()]);
    agent.set_staleness(Staleness {
        stale_after: 0.05,
        hold: 0.2,
    });
    agent.initialize(0.0, &x0).unwrap();
    let plant = Plant::new((spec.make)(), &x0)
        .and_then(|p| p.with_params(&spec.params))
        .unwrap();
    Sim {
        agent,
        plant,
        x: x0.to_vec(),
    }
}

fn step(s: &mut Sim, t: f64) {
    s.agent.step(t, &s.x).unwrap();
    s.plant.step(t, s.agent.control(), settings().dt).unwrap();
    s.x.copy_from_slice(s.plant.state());
}

fn deliver(to: &mut Sim, from: &Sim, name: &str) {
    let p = to.agent.local_mut().prediction_mut(name).unwrap();
    p.receive(from.agent.publication()).unwrap();
}

fn dist(a: &Sim, b: &Sim) -> f64 {
    ((a.x[0] - b.x[0]).powi(2) + (a.x[1] - b.x[1]).powi(2) + (a.x[2] - b.x[2]).powi(2)).sqrt()
}

#[test]
fn join_couples_with_a_warm_start_silence_holds_and_leave_removes() {
    let dt = settings().dt;
    // Both fly to (0, 0, 2) alone first, from 2.4 m apart.
    let mut a = sim("uav1", [0.0, -1.2, 2.0, 0.0, 0.0, 0.0]);
    let mut b = sim("uav2", [0.0, 1.2, 2.0, 0.0, 0.0, 0.0]);
    let mut k = 0;
    let t = |k: usize| k as f64 * dt;
    for _ in 0..30 {
        step(&mut a, t(k));
        step(&mut b, t(k));
        k += 1;
    }
    // They see each other: each applies the rule; both get the same coupling (i = uav1).
    let ty = a
        .agent
        .local()
        .composition()
        .info(a.agent.local().own())
        .unwrap();
    let ja = a
        .agent
        .join(t(k), &a.x.clone(), "uav2", ty, 10, &b.x)
        .unwrap();
    let jb = b
        .agent
        .join(t(k), &b.x.clone(), "uav1", ty, 10, &a.x)
        .unwrap();
    assert_eq!(
        ja.couplings,
        vec!["CollisionAvoidancePair/uav1/uav2".to_owned()]
    );
    assert_eq!(jb.couplings, ja.couplings);
    for j in [&ja, &jb] {
        assert!(!j.adopt.cold, "warm start fell back to a cold start");
        assert!(j.adopt.f_norm.is_finite());
    }
    // Flying together: collision avoidance keeps them apart where alone they would meet.
    let mut min_d = f64::INFINITY;
    for _ in 0..400 {
        deliver(&mut a, &b, "uav2");
        deliver(&mut b, &a, "uav1");
        assert_eq!(a.agent.refresh(t(k)).stale, 0);
        step(&mut a, t(k));
        step(&mut b, t(k));
        min_d = min_d.min(dist(&a, &b));
        k += 1;
    }
    assert!(min_d > 1.2, "closest approach {min_d}");

    // uav2 goes silent: stale after 0.05 s, held after 0.2 s, and the held prediction
    // stands still (no allocation in these intervals).
    let mut seen = Vec::with_capacity(40);
    let before = allocations();
    for _ in 0..40 {
        a.agent.refresh(t(k));
        seen.push(a.agent.freshness("uav2").unwrap());
        step(&mut a, t(k));
        k += 1;
    }
    assert_eq!(allocations() - before, 0);
    assert!(seen.contains(&Freshness::Stale));
    assert_eq!(seen.last(), Some(&Freshness::Held));
    let p = a.agent.local().prediction("uav2").unwrap();
    let (mut x1, mut x2) = ([0.0; 6], [0.0; 6]);
    p.sample_states(t(k), &mut x1);
    p.sample_states(t(k) + 2.5, &mut x2);
    assert_eq!(x1, x2);
    assert!((x1[1] - b.x[1]).abs() < 0.2, "held near its last position");

    // Its token goes: removed with its coupling, and uav1 flies on.
    let l = a.agent.leave(t(k), &a.x.clone(), "uav2").unwrap();
    assert_eq!(l.couplings, ja.couplings);
    assert_eq!(a.agent.local().couplings().count(), 0);
    for _ in 0..50 {
        step(&mut a, t(k));
        k += 1;
    }
    assert!(a.agent.solver().f_norm().is_finite());
}

#[test]
fn rules_orient_couplings_the_same_way_on_both_sides() {
    let mut r = ca_rule();
    let (a, b) = (
        Member {
            name: "zeta",
            agent_type: "Rhmy",
        },
        Member {
            name: "alpha",
            agent_type: "Hmdv",
        },
    );
    assert_eq!(r.sides(a, b), Some((b, a)), "by name without types");
    r.types = Some(("Rhmy", "Hmdv"));
    assert_eq!(r.sides(a, b), Some((a, b)));
    assert_eq!(r.sides(b, a), Some((a, b)));
    r.types = Some(("Hmdv", "Hmdv"));
    assert_eq!(r.sides(a, b), None);
    r.radius = Some(2.0);
    assert!(r.wanted(1.9, false) && !r.wanted(2.1, false));
    assert!(
        r.wanted(2.1, true) && !r.wanted(2.3, true),
        "10 % hysteresis"
    );
    let _: Make = r.coupling;
}
