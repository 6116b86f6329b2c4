//! Closed loop with one exchange per interval: runtime-formation's three agents
//! distributed against central, the same plants and settings. The distributed formation
//! settles where the central one does, costs about the same, keeps the same distances, and
//! no agent allocates in an interval.

use denmpc::alloc_counter::CountingAllocator;
use denmpc_distributed::compare::{Exchange, central, cost, distributed, final_gap, min_distance};
use denmpc_distributed::scenarios::runtime_formation;

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

/// runtime-formation's solver settings (also the swarm's).
use denmpc_distributed::scenarios::formation_settings as settings;

/// Pairwise distances and distances to the common target (0, 0) at the end of a run.
fn shape(r: &denmpc_distributed::compare::Run) -> Vec<f64> {
    let x = r.x.last().unwrap();
    let p = |a: usize, q: usize| x[6 * a + q];
    let mut out = Vec::new();
    for (a, b) in [(0, 1), (0, 2), (1, 2)] {
        out.push(
            (0..3)
                .map(|q| (p(a, q) - p(b, q)).powi(2))
                .sum::<f64>()
                .sqrt(),
        );
    }
    for a in 0..3 {
        out.push((p(a, 0).powi(2) + p(a, 1).powi(2)).sqrt());
    }
    out
}

#[test]
fn distributed_runtime_formation_matches_the_central_one() {
    let p = runtime_formation();
    let s = settings();
    // 30 s: the central formation then moves less than 1e-4 m/s.
    let duration = 30.0;
    let c = central(&p, s, duration).unwrap();
    let d = distributed(&p, s, duration, &Exchange::default()).unwrap();
    let gap = final_gap(&p, &c, &d);
    let (sc, sd) = (shape(&c), shape(&d));
    let shape_gap = sc
        .iter()
        .zip(&sd)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let (jc, jd) = (cost(&p, &c, s.dt).unwrap(), cost(&p, &d, s.dt).unwrap());
    let (mc, md) = (min_distance(&p, &c), min_distance(&p, &d));
    eprintln!(
        "runtime-formation {duration} s: formation (pairwise distances, distances to the target) differs by {shape_gap:.2e} m, positions by {gap:.2e} m; cost central {jc:.4} distributed {jd:.4} ({:+.3} %); min distance central {mc:.4} distributed {md:.4}; allocations {} / {}",
        100.0 * (jd - jc) / jc,
        c.allocations,
        d.allocations
    );
    // The formation; its rotation about the target is free (the costs are symmetric), and
    // the two runs settle a few milliradians apart (measured 6.4 mm at 1.06 m).
    assert!(
        shape_gap <= 1e-3,
        "formation {shape_gap} m from the central one"
    );
    assert!(gap <= 2e-2, "positions {gap} m apart");
    assert!(((jd - jc) / jc).abs() <= 0.03, "cost {jd} vs {jc}");
    assert!(md >= mc - 0.05, "min distance {md} vs {mc}");
    assert_eq!(d.allocations, 0);
    assert_eq!(c.allocations, 0);
}
