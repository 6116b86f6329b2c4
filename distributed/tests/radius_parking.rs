//! Radius rules with parking: a neighbour that flies beyond the coupling radius leaves the
//! other agents' local problems (no placeholder), and comes back when it returns; the closed
//! loop is the one with every neighbour kept in the problems, and without events the
//! intervals do not allocate.

use denmpc::alloc_counter::CountingAllocator;
use denmpc_distributed::compare::{Exchange, ParamStep, Run, distributed, min_distance};
use denmpc_distributed::problem::Problem;
use denmpc_distributed::scenarios::{
    collision_avoidance, collision_avoidance_rule, formation_agent,
};

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

use denmpc_distributed::scenarios::formation_settings as settings;

const RADIUS: f64 = 2.0;

/// uav1 and uav2 hover near the target (0, 0, 2); uav3 starts beside them, is sent to
/// (6, 0, 2) at once and back to the target at 1.3 s.
fn scenario() -> (Problem, Vec<ParamStep>) {
    let problem = Problem {
        agents: vec![
            formation_agent("uav1", [0.0, -0.8, 2.0, 0.0, 0.0, 0.0]),
            formation_agent("uav2", [0.0, 0.8, 2.0, 0.0, 0.0, 0.0]),
            formation_agent("uav3", [1.6, 0.0, 2.0, 0.0, 0.0, 0.0]),
        ],
        couplings: Vec::new(),
    };
    let target = |x: f64, t: f64| ParamStep {
        t,
        agent: "uav3".to_owned(),
        param: "x_des",
        values: vec![x, 0.0, 2.0, 0.0, 0.0, 0.0],
    };
    (problem, vec![target(6.0, 0.0), target(0.0, 1.3)])
}

fn run(keep_uncoupled: bool) -> Run {
    let (problem, schedule) = scenario();
    let rules = vec![collision_avoidance_rule(Some(RADIUS))];
    let exchange = Exchange {
        rules: Some(rules),
        schedule,
        keep_uncoupled,
        ..Exchange::default()
    };
    distributed(&problem, settings(), 6.0, &exchange).unwrap()
}

fn distance(x: &[f64], i: usize, j: usize) -> f64 {
    (0..3)
        .map(|q| (x[6 * i + q] - x[6 * j + q]).powi(2))
        .sum::<f64>()
        .sqrt()
}

#[test]
fn a_neighbour_beyond_the_radius_is_parked_and_placed_again_on_return() {
    let parked = run(false);
    let kept = run(true);
    // 3 agents x 2 placed neighbours while all are within the radius; 2 while uav3 is
    // parked in uav1's and uav2's problems and they in its.
    assert!(kept.placed.iter().all(|&p| p == 6), "kept: always all");
    let out = parked
        .placed
        .iter()
        .position(|&p| p != 6)
        .expect("uav3 parked");
    let back = out
        + parked.placed[out..]
            .iter()
            .position(|&p| p != 2)
            .expect("placed again");
    assert!(parked.placed[out..back].iter().all(|&p| p == 2));
    assert!(
        parked.placed[back..].iter().all(|&p| p == 6),
        "and stays placed"
    );
    assert!(out > 0 && back < parked.placed.len());
    // Parked when beyond the hysteresis (1.1 r), placed again within the radius: the rule at
    // interval k measures from the state entering it (`x[k - 1]`) to the prediction (a
    // centimetre of slack).
    let d3 = |k: usize| distance(&parked.x[k], 0, 2).min(distance(&parked.x[k], 1, 2));
    assert!(
        (d3(out - 1) - 1.1 * RADIUS).abs() < 0.01,
        "parked at {}",
        d3(out - 1)
    );
    assert!(
        (d3(back - 1) - RADIUS).abs() < 0.01,
        "placed at {}",
        d3(back - 1)
    );
    assert_eq!(parked.radius_events, 8, "4 couplings removed, 4 added");
    assert_eq!(
        parked.structure,
        vec![(2, 2); 3],
        "couplings and placed at the end"
    );
    // Parking changes nothing the agents compute: the same closed loop.
    let gap = parked
        .x
        .iter()
        .zip(&kept.x)
        .flat_map(|(a, b)| a.iter().zip(b).map(|(p, q)| (p - q).abs()))
        .fold(0.0f64, f64::max);
    assert!(gap < 1e-9, "parked vs kept states differ by {gap}");
    let (problem, _) = scenario();
    let (mp, mk) = (
        min_distance(&problem, &parked),
        min_distance(&problem, &kept),
    );
    assert!(
        (mp - mk).abs() < 1e-9 && mp > 1.5,
        "min distance {mp} vs {mk}"
    );
    assert_eq!(parked.allocations, 0, "allocations outside events (parked)");
    assert_eq!(kept.allocations, 0, "allocations outside events (kept)");
}

#[test]
fn parking_refuses_a_coupled_neighbour_keeps_its_prediction_and_a_coupling_places_it() {
    use denmpc::Ocp;
    use denmpc::local::{CouplingOptions, LocalError};
    let problem = denmpc_distributed::scenarios::runtime_formation();
    let s = settings();
    let mut lp = problem.local("uav1", s.stages).unwrap();
    let dims = lp.dims();
    let components = lp.composition().len();
    assert_eq!(lp.placed_neighbours(), 2);
    assert_eq!(
        lp.park_neighbour("uav2"),
        Err(LocalError::Coupled("uav2".to_owned()))
    );
    assert!(matches!(
        lp.park_neighbour("uav9"),
        Err(LocalError::UnknownAgent(_))
    ));
    let key = lp
        .couplings()
        .find(|k| k.ends_with("/uav1/uav2"))
        .unwrap()
        .to_owned();
    lp.remove_coupling(&key).unwrap();
    lp.park_neighbour("uav2").unwrap();
    lp.park_neighbour("uav2").unwrap();
    assert!(lp.is_parked("uav2") && !lp.is_parked("uav3"));
    assert_eq!(lp.placed_neighbours(), 1);
    // Placeholder and coupling gone, the own rows unchanged in size.
    assert_eq!(lp.composition().len(), components - 2);
    assert_eq!(lp.dims(), dims);
    // Still a neighbour in join order, its prediction received.
    assert_eq!(lp.neighbour_name(0), Some("uav2"));
    let mut from = lp.prediction("uav2").unwrap().clone();
    let (x, _, _) = from.buffers_mut();
    x.fill(0.5);
    from.commit(0.1, 0.3);
    lp.prediction_at_mut(0).unwrap().receive(&from).unwrap();
    assert_eq!(lp.prediction("uav2").unwrap().stamp(), 0.1);
    // A coupling with it places it back.
    let ca = collision_avoidance("uav1", "uav2");
    lp.add_coupling(
        (ca.make)(),
        "uav1",
        "uav2",
        CouplingOptions {
            params: Some(ca.params),
            ..CouplingOptions::default()
        },
    )
    .unwrap();
    assert!(!lp.is_parked("uav2"));
    assert_eq!(lp.placed_neighbours(), 2);
    assert_eq!(lp.composition().len(), components);
    assert_eq!(lp.prediction("uav2").unwrap().states()[0], 0.5);
}
