//! Membership: a join adds the rules' couplings with a warm start, a silent neighbour is
//! flagged stale and then held where it was last predicted, a leave removes it.

use denmpc::Ocp;
use denmpc::alloc_counter::{CountingAllocator, allocations};
use denmpc::local::LocalProblem;
use denmpc::sim::Plant;
use denmpc_distributed::agent::Agent;
use denmpc_distributed::membership::{CouplingRule, Freshness, Member, RuleError, Staleness};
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
    agent.set_rules(vec![ca_rule()]).unwrap();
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

denmpc_macros::agent! {
    /// A planar robot by velocity commands; its position is `px, py` (no `x, y, z`).
    pub struct Planar {
        state px, py;
        control vx, vy;
        param q = [1, 1], r = [1, 1], x_des = [0, 0];
        dynamics { px = vx, py = vy }
        stage_cost = quad(states - x_des, q) + quad(controls, r);
        final_cost = quad(states - x_des, q);
    }
}

denmpc_macros::coupling! {
    /// A soft wall where two planar robots come closer than `d_min`.
    pub struct PlanarApart {
        agent i { state px, py; }
        agent j { state px, py; }
        param d_min = 1, height = 1, steepness = 4;
        stage_cost = height * sig(sq(d_min) - norm2([i.px - j.px, i.py - j.py]), steepness);
    }
}

fn planar_apart() -> Box<dyn denmpc::Component> {
    Box::new(PlanarApart)
}

fn planar_rule(radius: Option<f64>, position: &'static [&'static str]) -> CouplingRule {
    CouplingRule {
        coupling: planar_apart,
        params: denmpc_distributed::problem::params(planar_apart, &[]),
        types: None,
        radius,
        position,
        acting_on_i_only: false,
    }
}

fn planar_agent() -> Agent {
    let local = LocalProblem::new(Box::new(Planar), "p1", None).unwrap();
    let mut agent = Agent::new(local, settings()).unwrap();
    agent.initialize(0.0, &[0.0, 0.0]).unwrap();
    agent
}

fn planar_info() -> &'static denmpc::ComponentInfo {
    denmpc::Component::info(&Planar)
}

/// A radius rule on the states `px, py`: a planar robot that joins 3 m away is parked (2 m
/// radius), one 1 m away is coupled; moving the parked one within the radius couples it,
/// moving it beyond 1.1 times the radius parks it again.
#[test]
fn planar_robots_are_parked_beyond_the_radius_of_their_own_position_states() {
    let mut a = planar_agent();
    a.set_rules(vec![planar_rule(Some(2.0), &["px", "py"])])
        .unwrap();
    let (x, info) = ([0.0, 0.0], planar_info());
    let far = a.join(0.0, &x, "p2", info, 10, &[3.0, 0.0]).unwrap();
    assert!(far.couplings.is_empty(), "{:?}", far.couplings);
    assert!(a.local().is_parked("p2"));
    let near = a.join(0.0, &x, "p3", info, 10, &[0.6, 0.8]).unwrap();
    assert_eq!(near.couplings, vec!["PlanarApart/p1/p3".to_owned()]);
    assert!(!a.local().is_parked("p3"));
    assert_eq!(a.apply_radius(0.0, &x).unwrap(), 0, "nothing crossed");

    let move_to = |a: &mut Agent, name: &str, pos: [f64; 2]| {
        let p = a.local_mut().prediction_mut(name).unwrap();
        p.stationary(0.0, &pos, &[0.0, 0.0]).unwrap();
    };
    move_to(&mut a, "p2", [1.5, 1.0]);
    assert_eq!(a.apply_radius(0.0, &x).unwrap(), 1);
    assert!(!a.local().is_parked("p2"));
    assert!(a.local().couplings().any(|c| c == "PlanarApart/p1/p2"));
    // Within the hysteresis (2.1 m < 2.2 m) it stays; beyond it goes.
    move_to(&mut a, "p2", [2.1, 0.0]);
    assert_eq!(a.apply_radius(0.0, &x).unwrap(), 0);
    move_to(&mut a, "p2", [0.0, -2.3]);
    assert_eq!(a.apply_radius(0.0, &x).unwrap(), 1);
    assert!(a.local().is_parked("p2"));
    assert_eq!(
        a.local().couplings().collect::<Vec<_>>(),
        ["PlanarApart/p1/p3"]
    );
    a.step(0.0, &x).unwrap();
    assert!(a.solver().f_norm().is_finite());
}

/// A radius rule whose position states an agent type lacks is refused when set (naming the
/// type and the states), and a joining neighbour of such a type is refused; coupling at any
/// distance is what `radius: None` says.
#[test]
fn a_radius_rule_without_the_position_states_is_an_error_not_an_all_distance_coupling() {
    let mut a = planar_agent();
    let e = a
        .set_rules(vec![planar_rule(Some(2.0), CouplingRule::XYZ)])
        .unwrap_err();
    assert_eq!(
        e,
        RuleError::MissingPosition {
            coupling: "PlanarApart",
            agent_type: "Planar",
            position: CouplingRule::XYZ,
            missing: vec!["x", "y", "z"],
        }
    );
    let msg = e.to_string();
    assert!(
        msg.contains("Planar has no x, y, z") && msg.contains("radius: None"),
        "{msg}"
    );
    assert_eq!(
        a.set_rules(vec![planar_rule(Some(2.0), &["px", "y"])])
            .unwrap_err()
            .to_string()
            .split("; ")
            .next(),
        Some(
            "the radius rule of PlanarApart measures the distance of the states px, y but agent type Planar has no y"
        )
    );
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            a.set_rules(vec![planar_rule(Some(bad), &["px", "py"])]),
            Err(RuleError::Radius { .. })
        ));
    }
    // The refused rules were not set: a join couples by no rule at all.
    let x = [0.0, 0.0];
    let j = a
        .join(0.0, &x, "p2", planar_info(), 10, &[9.0, 0.0])
        .unwrap();
    assert!(j.couplings.is_empty());
    // Explicitly at any distance: coupled 9 m away.
    let mut b = planar_agent();
    b.set_rules(vec![planar_rule(None, CouplingRule::XYZ)])
        .unwrap();
    let j = b
        .join(0.0, &x, "p2", planar_info(), 10, &[9.0, 0.0])
        .unwrap();
    assert_eq!(j.couplings, vec!["PlanarApart/p1/p2".to_owned()]);

    // A rule that fits the own type but not a joining neighbour's: the join is refused and
    // changes nothing.
    let mut uav = sim("uav1", [0.0, 0.0, 2.0, 0.0, 0.0, 0.0]);
    uav.agent
        .set_rules(vec![collision_avoidance_rule(Some(2.0))])
        .unwrap();
    let before = uav.agent.local().dims();
    let e = uav
        .agent
        .join(0.0, &uav.x.clone(), "p9", planar_info(), 10, &[0.5, 0.0])
        .unwrap_err();
    assert!(
        e.contains("p9") && e.contains("Planar has no x, y, z"),
        "{e}"
    );
    assert!(!uav.agent.local().has_neighbour("p9"));
    assert_eq!(uav.agent.local().dims(), before);
    // A rule of another pair of types (planar with planar, on x, y, z) binds neither the uav
    // nor a uav with a planar robot: the uav accepts it and the join, a planar robot refuses
    // it.
    let mut planar_pairs = collision_avoidance_rule(Some(2.0));
    planar_pairs.types = Some(("Planar", "Planar"));
    uav.agent.set_rules(vec![planar_pairs.clone()]).unwrap();
    let j = uav
        .agent
        .join(0.0, &uav.x.clone(), "p9", planar_info(), 10, &[0.5, 0.0])
        .unwrap();
    assert!(j.couplings.is_empty());
    assert!(matches!(
        planar_agent().set_rules(vec![planar_pairs]),
        Err(RuleError::MissingPosition {
            agent_type: "Planar",
            ..
        })
    ));
}
