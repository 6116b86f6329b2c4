//! The multi-agent problems the distributed runs are compared on, as [`Problem`]s.

use denmpc_problems::models::Rhmy;
use denmpc_problems::terms::{CollisionAvoidancePair, InputLimitsBarrier};

use crate::problem::{AgentSpec, CouplingSpec, Make, Problem, params};

fn rhmy() -> Box<dyn denmpc::Component> {
    Box::new(Rhmy)
}
fn barrier() -> Box<dyn denmpc::Component> {
    Box::new(InputLimitsBarrier)
}
fn ca() -> Box<dyn denmpc::Component> {
    Box::new(CollisionAvoidancePair)
}

/// RHMY weights of runtime-formation (thesis (7.48)-(7.49)) and its common target (0, 0, 2).
const Q: [f64; 6] = [2.0, 2.0, 8.0, 3.0, 10.5, 10.5];
const R: [f64; 4] = [5.5, 5.5, 3.0, 3.1];
const TARGET: [f64; 6] = [0.0, 0.0, 2.0, 0.0, 0.0, 0.0];

/// An RHMY agent with runtime-formation's weights and target, barrier input limits.
pub fn formation_agent(name: &str, x0: [f64; 6]) -> AgentSpec {
    AgentSpec {
        name: name.to_owned(),
        make: rhmy as Make,
        params: params(
            rhmy,
            &[("weight_x", &Q), ("weight_u", &R), ("x_des", &TARGET)],
        ),
        x0: x0.to_vec(),
        constraints: vec![(barrier as Make, params(barrier, &[]))],
    }
}

/// Pairwise collision avoidance with runtime-formation's parameters (d_min 1.5, kappa_h 4,
/// kappa_a 2).
pub fn collision_avoidance(i: &str, j: &str) -> CouplingSpec {
    CouplingSpec {
        make: ca as Make,
        i: i.to_owned(),
        j: j.to_owned(),
        params: params(
            ca,
            &[("d_min", &[1.5]), ("kappa_h", &[4.0]), ("kappa_a", &[2.0])],
        ),
        acting_on_i_only: false,
    }
}

/// runtime-formation's three agents as they fly after UAV 3 joined: uav1 and uav2 1.2 m apart,
/// uav3 at (2.4, 1, 2), collision avoidance between every pair.
pub fn runtime_formation() -> Problem {
    let starts = [
        [0.0, -0.6, 2.0, 0.0, 0.0, 0.0],
        [0.0, 0.6, 2.0, 0.0, 0.0, 0.0],
        [2.4, 1.0, 2.0, 0.0, 0.0, 0.0],
    ];
    let agents: Vec<AgentSpec> = starts
        .iter()
        .enumerate()
        .map(|(k, x)| formation_agent(&format!("uav{}", k + 1), *x))
        .collect();
    all_pairs(agents)
}

/// The scaling benchmark's swarm: `n` RHMY agents on a square grid 1.5 m apart at z = 2,
/// centred 1 m beside the target, all-pairs collision avoidance.
pub fn swarm(n: usize) -> Problem {
    let side = (n as f64).sqrt().ceil() as usize;
    let c = (side as f64 - 1.0) / 2.0;
    let agents = (0..n)
        .map(|k| {
            let (i, j) = ((k % side) as f64, (k / side) as f64);
            let x = [(i - c) * 1.5 + 1.0, (j - c) * 1.5, 2.0, 0.0, 0.0, 0.0];
            formation_agent(&format!("uav{}", k + 1), x)
        })
        .collect();
    all_pairs(agents)
}

/// `agents` with collision avoidance between every pair `(i, j)`, `i` before `j`.
pub fn all_pairs(agents: Vec<AgentSpec>) -> Problem {
    let mut couplings = Vec::new();
    for (k, a) in agents.iter().enumerate() {
        for b in &agents[k + 1..] {
            couplings.push(collision_avoidance(&a.name, &b.name));
        }
    }
    Problem { agents, couplings }
}
