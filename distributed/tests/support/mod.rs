//! Test problems beyond the scenarios: an equality coupling and an inequality coupling by
//! auxiliary variables, whose rows have one owner.
#![allow(dead_code)]

use denmpc::Component;
use denmpc_distributed::problem::{CouplingSpec, Make, Problem, params};
use denmpc_distributed::scenarios::{collision_avoidance, formation_agent};

denmpc_macros::coupling! {
    /// Both agents climb at the same rate: an equality row over the two agents' controls.
    pub struct SameClimb {
        agent i { control uz; }
        agent j { control uz; }
        equality same_climb: i.uz == j.uz;
    }
}

denmpc_macros::coupling! {
    /// Keep at least `d_min`: an inequality row by auxiliary variables.
    pub struct Separation {
        agent i { state x, y, z; }
        agent j { state x, y, z; }
        param d_min = 1;
        inequality separation: sq(d_min) <= norm2([i.x - j.x, i.y - j.y, i.z - j.z]),
            auxiliary(reward = 0.1);
    }
}

fn same_climb() -> Box<dyn Component> {
    Box::new(SameClimb)
}
fn separation() -> Box<dyn Component> {
    Box::new(Separation)
}

/// Three formation agents at different altitudes, collision avoidance between every pair,
/// and uav1-uav2, uav3-uav2 climbing at the same rate (rows owned by uav1 and uav3; uav2 owns
/// none and reads both multipliers).
pub fn equality_problem() -> Problem {
    let agents = vec![
        formation_agent("uav1", [0.0, -0.6, 1.5, 0.0, 0.0, 0.0]),
        formation_agent("uav2", [0.0, 0.6, 2.5, 0.0, 0.0, 0.0]),
        formation_agent("uav3", [2.4, 1.0, 2.2, 0.0, 0.0, 0.0]),
    ];
    let mut p = denmpc_distributed::scenarios::all_pairs(agents);
    for (i, j) in [("uav1", "uav2"), ("uav3", "uav2")] {
        p.couplings.push(CouplingSpec {
            make: same_climb as Make,
            i: i.into(),
            j: j.into(),
            params: params(same_climb, &[]),
            acting_on_i_only: false,
        });
    }
    p
}

/// Three formation agents with one common target: uav1-uav2 and uav2-uav3 kept 1 m apart
/// by the auxiliary-variable separation (owned by uav1 and uav2), uav1-uav3 by collision
/// avoidance.
pub fn auxiliary_problem() -> Problem {
    let agents = vec![
        formation_agent("uav1", [0.0, -0.6, 2.0, 0.0, 0.0, 0.0]),
        formation_agent("uav2", [0.0, 0.6, 2.0, 0.0, 0.0, 0.0]),
        formation_agent("uav3", [1.0, 1.0, 2.0, 0.0, 0.0, 0.0]),
    ];
    let sep = |i: &str, j: &str| CouplingSpec {
        make: separation as Make,
        i: i.into(),
        j: j.into(),
        params: params(separation, &[("d_min", &[1.0])]),
        acting_on_i_only: false,
    };
    Problem {
        agents,
        couplings: vec![
            sep("uav1", "uav2"),
            sep("uav2", "uav3"),
            collision_avoidance("uav1", "uav3"),
        ],
    }
}
