//! Agents on local problems in the real-time loop: no allocation per control interval
//! (update, publication, receiving the neighbours' predictions), and the formation forms.

use denmpc::alloc_counter::{CountingAllocator, allocations};
use denmpc::sim::Plant;
use denmpc_distributed::agent::Agent;
use denmpc_distributed::scenarios::runtime_formation;

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

/// runtime-formation's solver settings (also the swarm's).
use denmpc_distributed::scenarios::formation_settings as settings;

#[test]
fn agents_step_exchange_and_plants_without_allocating() {
    let problem = runtime_formation();
    let s = settings();
    let mut agents: Vec<Agent> = problem
        .agents
        .iter()
        .map(|a| Agent::new(problem.local(&a.name, s.stages).unwrap(), s).unwrap())
        .collect();
    let mut x: Vec<Vec<f64>> = problem.agents.iter().map(|a| a.x0.clone()).collect();
    for (a, x0) in agents.iter_mut().zip(&x) {
        a.initialize(0.0, x0).unwrap();
    }
    let names: Vec<String> = problem.agents.iter().map(|a| a.name.clone()).collect();
    // Plants: the agents' own models, explicit Euler at the control rate.
    let mut plants: Vec<Plant> = problem
        .agents
        .iter()
        .map(|a| {
            Plant::new((a.make)(), &a.x0)
                .and_then(|p| p.with_params(&a.params))
                .unwrap()
        })
        .collect();
    for k in 0..400 {
        let t = k as f64 * s.dt;
        let before = allocations();
        // Exchange: everyone reads everyone's latest publication (a Jacobi step with lag one).
        for i in 0..agents.len() {
            for j in 0..agents.len() {
                if i == j {
                    continue;
                }
                let (a, b) = if i < j {
                    let (l, r) = agents.split_at_mut(j);
                    (&mut l[i], &r[0])
                } else {
                    let (l, r) = agents.split_at_mut(i);
                    (&mut r[0], &l[j])
                };
                let p = a.local_mut().prediction_mut(&names[j]).unwrap();
                p.receive(b.publication()).unwrap();
            }
        }
        for ((a, xi), plant) in agents.iter_mut().zip(&mut x).zip(&mut plants) {
            a.step(t, xi).unwrap();
            plant.step(t, a.control(), s.dt).unwrap();
            xi.copy_from_slice(plant.state());
        }
        assert_eq!(allocations() - before, 0, "allocations at step {k}");
    }
    // Pairwise distances after 4 s: collision avoidance holds them apart (central runtime-
    // formation: about 1.84 m for three agents).
    for i in 0..3 {
        for j in i + 1..3 {
            let d = ((x[i][0] - x[j][0]).powi(2) + (x[i][1] - x[j][1]).powi(2)).sqrt();
            assert!(d > 1.2, "uav{} - uav{}: {d}", i + 1, j + 1);
        }
    }
}
