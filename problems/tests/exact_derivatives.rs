//! The exact GMRES operator (`Derivatives::Exact`, the generated `*_jvp` kernels through the
//! condensing sweeps): its directional derivative against the central-difference reference
//! of the `fd-accuracy` bench, its closed loop beside forward differences, and no allocation
//! per update, also through condensed auxiliary variables.

use denmpc::alloc_counter::CountingAllocator;
use denmpc::solver::Derivatives;
use denmpc_problems::report::fd_accuracy::operator_digits;
use denmpc_problems::scenarios::{self, Options};

// Counts allocations, so that the record's per-step counts are real.
#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

#[test]
fn the_exact_operator_agrees_with_the_reference_beyond_forward_differences() {
    let sc = scenarios::find("pose-tracking-dji").unwrap();
    for r in operator_digits(&sc).unwrap() {
        for d in [r.along_rate, r.along_fixed] {
            println!("{d:?}");
            let exact = d
                .exact
                .expect("a barrier-only problem has exact derivatives");
            // Measured (release): 11.9 / 12.4 digits, reference's own 11.4, h = 1e-6 7.5 / 9.3.
            assert!(exact > d.small + 2.0, "{d:?}");
            assert!(
                exact > d.reference - 1.0,
                "as exact as the reference: {d:?}"
            );
        }
    }
}

#[test]
fn condensed_auxiliary_variables_are_differentiated_too() {
    // collision-avoidance bounds its inputs by auxiliary variables, condensed per stage: the
    // tangent sweep differentiates their condensed weights.
    let sc = scenarios::find("collision-avoidance").unwrap();
    let runs = operator_digits(&sc).unwrap();
    assert!(!runs.is_empty());
    for r in runs {
        for d in [r.along_rate, r.along_fixed] {
            println!("{d:?}");
            // Measured (release): 12.0 / 11.4 digits, h = 1e-6 6.9 / 8.6, reference 10.9.
            let exact = d
                .exact
                .expect("generated components have exact derivatives");
            assert!(exact > d.small + 2.0, "{d:?}");
        }
    }
}

#[test]
fn the_exact_closed_loop_follows_forward_differences_without_allocating() {
    let sc = scenarios::find("pose-tracking-dji").unwrap();
    let run = |derivatives| {
        let mut p = (sc.build)(&Options {
            duration: Some(5.0),
            derivatives,
            ..Options::default()
        })
        .unwrap();
        p.run().unwrap();
        p
    };
    let (fd, exact) = (run(Derivatives::ForwardDifference), run(Derivatives::Exact));
    let (a, b) = (&fd.records()[0], &exact.records()[0]);
    assert_eq!(a.len(), b.len());
    assert!(b.update_allocations().iter().all(|&n| n == 0));
    let mut largest = 0.0f64;
    let mut differs = false;
    for k in 0..a.len() {
        let (xa, xb) = (a.x_at(k).unwrap(), b.x_at(k).unwrap());
        for (p, q) in xa.iter().zip(xb) {
            largest = largest.max((p - q).abs());
            differs |= p != q;
        }
    }
    println!("largest state difference forward differences vs exact: {largest:e}");
    // Another operator, so another trajectory, but close: measured 5.1e-10 over 5 s (the
    // whole scenario's check with the exact operator: `denmpc bench fd-accuracy`).
    assert!(differs, "the exact operator was used");
    assert!(largest < 1e-6, "{largest}");
}
