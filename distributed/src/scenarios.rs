//! The multi-agent problems the distributed runs are compared on, as [`Problem`]s.

use denmpc::Component;
use denmpc_problems::models::Rhmy;
use denmpc_problems::terms::{
    CollisionAvoidancePair, FormationDistance, InputLimitsAuxiliary, InputLimitsBarrier,
};

use crate::compare::ParamStep;
use crate::membership::CouplingRule;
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
fn formation_distance() -> Box<dyn denmpc::Component> {
    Box::new(FormationDistance)
}
fn limits_auxiliary() -> Box<dyn denmpc::Component> {
    Box::new(InputLimitsAuxiliary)
}

/// The settings of formation-modular (T = 1 s, N = 10, dt = 0.1 s, kmax 30, as the `denmpc`
/// scenario).
pub use denmpc_problems::scenarios::formation_modular_settings;
/// The solver settings of runtime-formation and the scaling swarm (those of the `scaling`
/// benchmark: T = 3 s, N = 10, dt = 10 ms, kmax 6).
pub use denmpc_problems::scenarios::runtime_formation_settings as formation_settings;

/// formation-modular (thesis §7.5.1) as the `denmpc` scenario sets it up: agents `a` and `b`,
/// RHMY parameter set (7.20) with Q_a = diag(1,1,2,1,0,0), Q_b = diag(0,0,2,1,0,0), R = 10 I,
/// input limits by auxiliary variables (reward 1e-4), the formation distance coupling
/// (q_d 10, d_des 1), starts (0, 0, 0) and (0, 1, 0); and its schedule: `a`'s target steps
/// to (1, 0, 0) at 10 s.
pub fn formation_modular() -> (Problem, Vec<ParamStep>) {
    let rhmy_params = |q: &[f64]| {
        let mut p = Rhmy::PARAMS_SET_7_20.to_vec();
        let info = Rhmy.info();
        for (name, v) in [("weight_x", q), ("weight_u", &[10.0; 4][..])] {
            if let Some(pi) = info.param(name) {
                p[pi.offset..pi.offset + pi.len].copy_from_slice(v);
            }
        }
        p
    };
    let limits = params(limits_auxiliary, &[("limits.reward", &[1e-4])]);
    let agent = |name: &str, q: &[f64], x0: [f64; 6]| AgentSpec {
        name: name.to_owned(),
        make: rhmy as Make,
        params: rhmy_params(q),
        x0: x0.to_vec(),
        constraints: vec![(limits_auxiliary as Make, limits.clone())],
    };
    let problem = Problem {
        agents: vec![
            agent("a", &[1.0, 1.0, 2.0, 1.0, 0.0, 0.0], [0.0; 6]),
            agent(
                "b",
                &[0.0, 0.0, 2.0, 1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0, 0.0, 0.0, 0.0],
            ),
        ],
        couplings: vec![CouplingSpec {
            make: formation_distance as Make,
            i: "a".to_owned(),
            j: "b".to_owned(),
            params: params(formation_distance, &[]),
            acting_on_i_only: false,
        }],
    };
    let schedule = vec![ParamStep {
        t: 10.0,
        agent: "a".to_owned(),
        param: "x_des",
        values: vec![1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    }];
    (problem, schedule)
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

/// The rule of [`collision_avoidance`] between every pair of agents (within `radius`, if
/// given).
pub fn collision_avoidance_rule(radius: Option<f64>) -> CouplingRule {
    let c = collision_avoidance("a", "b");
    CouplingRule {
        coupling: c.make,
        params: c.params,
        types: None,
        radius,
        position: CouplingRule::XYZ,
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

/// [`swarm`] with every start position moved by up to `amplitude` in x and y (a fixed
/// pseudo-random sequence, the same on every call): the grid's symmetry broken. The symmetric
/// grid puts agents head-on, where the central solution is a saddle point of the cost;
/// jittered by 0.3 m, the 8-agent swarm's is a minimum (BENCHMARKS.md).
pub fn jittered_swarm(n: usize, amplitude: f64) -> Problem {
    let mut p = swarm(n);
    // xorshift64: deterministic and dependency-free; any fixed sequence would do.
    let mut seed: u64 = 0x2545_f491_4f6c_dd1d;
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    for a in &mut p.agents {
        a.x0[0] += amplitude * next();
        a.x0[1] += amplitude * next();
    }
    p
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
