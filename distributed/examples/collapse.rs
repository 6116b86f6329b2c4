//! The collision wall's collapsed formation: runtime-formation's three agents, uav1 and uav2
//! started closer than in the scenario, run by the central controller for 20 s, for the
//! scenario's wall (height `kappa_h` 4, steepness `kappa_a` 2, `d_min` 1.5 m) and stiffer ones.
//!
//! The wall `kappa_h * sig(d_min^2 - d^2, kappa_a)` is flat where it saturates: at distance 0
//! its push vanishes, and two robots pulled to one goal stay merged when the wall's stiffness
//! there, `2 kappa_h kappa_a s0 (1 - s0)` with `s0 = sig(kappa_a d_min^2)`, is below the
//! position weight pulling them together (2 here). The table shows where that decides the
//! outcome.
//!
//! ```text
//! cargo run --release -p denmpc-distributed --no-default-features --example collapse
//! ```

use denmpc_distributed::compare::{central, min_distance};
use denmpc_distributed::problem::{Make, Problem, params};
use denmpc_distributed::scenarios::{formation_settings, runtime_formation};

denmpc_macros::coupling! {
    /// Apart by at least `d_min` as an inequality with a barrier.
    pub struct ApartBarrier {
        agent i { state x, y, z; }
        agent j { state x, y, z; }
        param d_min = 1.5;
        inequality apart: sq(d_min) <= norm2([i.x - j.x, i.y - j.y, i.z - j.z]), barrier();
    }
}

denmpc_macros::coupling! {
    /// Apart by at least `d_min` as an inequality with an auxiliary variable.
    pub struct ApartAuxiliary {
        agent i { state x, y, z; }
        agent j { state x, y, z; }
        param d_min = 1.5;
        inequality apart: sq(d_min) <= norm2([i.x - j.x, i.y - j.y, i.z - j.z]), auxiliary();
    }
}

fn barrier() -> Box<dyn denmpc::Component> {
    Box::new(ApartBarrier)
}
fn auxiliary() -> Box<dyn denmpc::Component> {
    Box::new(ApartAuxiliary)
}

/// uav1 and uav2 `start` apart along y, run 20 s: final uav1-uav2, uav1-uav3, closest.
fn outcome(p: &Problem, start: f64) -> Result<(f64, f64, f64), String> {
    let mut x = p.x0();
    // States x, y, z, ... of uav1 at 0..6, of uav2 at 6..12: apart along y.
    x[1] = -start / 2.0;
    x[7] = start / 2.0;
    let q = p.with_states(&x);
    let run = central(&q, formation_settings(), 20.0)?;
    let last = run.x.last().ok_or("empty run")?;
    let d = |a: usize, b: usize| (last[a] - last[b]).hypot(last[a + 1] - last[b + 1]);
    Ok((d(0, 6), d(0, 12), min_distance(&q, &run)))
}

/// The weight of runtime-formation's tracking cost on x and y.
const POSITION_WEIGHT: f64 = 2.0;

fn main() -> Result<(), String> {
    let base = runtime_formation();
    println!(
        "| kappa_h | kappa_a | wall stiffness at d = 0 | start uav1-uav2 [m] | final uav1-uav2 [m] | final uav1-uav3 [m] | closest [m] |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- |");
    for (kappa_h, kappa_a) in [(4.0, 2.0), (20.0, 2.0), (20.0, 0.5), (100.0, 1.0)] {
        let mut p = base.clone();
        for c in &mut p.couplings {
            c.params = params(
                c.make,
                &[
                    ("d_min", &[1.5]),
                    ("kappa_h", &[kappa_h]),
                    ("kappa_a", &[kappa_a]),
                ],
            );
        }
        let s0 = 1.0 / (1.0 + (-kappa_a * 1.5f64.powi(2)).exp());
        let stiffness = 2.0 * kappa_h * kappa_a * s0 * (1.0 - s0);
        for start in [1.2, 1.0, 0.6, 0.2] {
            let (d12, d13, closest) = outcome(&p, start)?;
            println!(
                "| {kappa_h} | {kappa_a} | {stiffness:.2} ({}) | {start:.1} | {d12:.3} | {d13:.3} | {closest:.3} |",
                if stiffness > POSITION_WEIGHT {
                    "> weight 2"
                } else {
                    "< weight 2"
                },
            );
        }
    }
    for (name, make) in [
        ("barrier", barrier as Make),
        ("auxiliary", auxiliary as Make),
    ] {
        let mut p = base.clone();
        for c in &mut p.couplings {
            c.make = make;
            c.params = params(make, &[]);
        }
        for start in [1.2, 1.0, 0.6, 0.2] {
            match outcome(&p, start) {
                Ok((d12, d13, closest)) => println!(
                    "| inequality, {name} | | | {start:.1} | {d12:.3} | {d13:.3} | {closest:.3} |"
                ),
                Err(e) => println!("| inequality, {name} | | | {start:.1} | failed: {e} | | |"),
            }
        }
    }
    Ok(())
}
