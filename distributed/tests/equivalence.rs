//! Fixed-time equivalence: the local problems' conditions are the central rows, and the
//! exchange of predictions at a frozen time converges to the central solution.

mod support;

use denmpc::Ocp;
use denmpc::local::Relaxation;
use denmpc_distributed::curvature::Curvature;
use denmpc_distributed::fixed_time::{Grid, Sweep, initial_u, residual};
use denmpc_distributed::jacobi::{Anderson, Exchange, Start, equivalence, relative_difference};
use denmpc_distributed::jacobi::{Central, Jacobi};
use denmpc_distributed::problem::{Problem, central_indices};
use denmpc_distributed::scenarios::{jittered_swarm, runtime_formation, swarm};

/// runtime-formation's horizon at full length: T = 3 s, N = 10.
const GRID: Grid = Grid {
    t: 0.0,
    dtau: 0.3,
    stages: 10,
};

/// Every agent's local `F` and costates, with its neighbours' predictions taken from a central
/// trajectory, equal the central rows of its variables (to rounding: the sums run in another
/// order).
fn local_rows_match(problem: &Problem) {
    let mut central = problem.central().unwrap();
    let d = central.dims();
    let x0 = problem.x0();
    let mut u = initial_u(&mut central, GRID.t, &x0, GRID.stages);
    // A trajectory off the optimum, with nonzero multipliers.
    for (k, v) in u.iter_mut().enumerate() {
        *v += 0.1 * ((k as f64) * 0.7).sin();
    }
    let mut cs = Sweep::new(d.nx, GRID.stages);
    let mut cf = vec![0.0; d.nw() * GRID.stages];
    residual(&mut central, GRID, &x0, &u, &mut cs, &mut cf);

    // Every agent's publication cut from the central trajectory.
    let mut locals = Vec::new();
    let mut publications = Vec::new();
    for a in &problem.agents {
        let lp = problem.local(&a.name, GRID.stages).unwrap();
        let (cw, cx) = central_indices(&lp, &central).unwrap();
        let ld = lp.dims();
        let mut lu = vec![0.0; ld.nw() * GRID.stages];
        let mut states = vec![0.0; ld.nx * GRID.stages];
        for l in 0..GRID.stages {
            for (k, &c) in cw.iter().enumerate() {
                lu[l * ld.nw() + k] = u[l * d.nw() + c];
            }
            for k in 0..ld.nx {
                states[l * ld.nx + k] = cs.x[(l + 1) * d.nx + cx + k];
            }
        }
        let mut p = lp.new_publication(GRID.stages);
        assert!(lp.write_prediction(GRID.t, GRID.dtau, &a.x0, &states, &lu, &mut p));
        publications.push((a.name.clone(), p));
        locals.push((lp, lu, cw, cx));
    }
    let mut worst = 0.0f64;
    for (lp, lu, cw, cx) in &mut locals {
        for k in 0.. {
            let Some(n) = lp.neighbour_name(k).map(str::to_owned) else {
                break;
            };
            let from = &publications.iter().find(|(m, _)| *m == n).unwrap().1;
            lp.prediction_at_mut(k).unwrap().receive(from).unwrap();
        }
        let ld = lp.dims();
        let x0i = &x0[*cx..*cx + ld.nx];
        let mut ls = Sweep::new(ld.nx, GRID.stages);
        let mut lf = vec![0.0; ld.nw() * GRID.stages];
        residual(lp, GRID, x0i, lu, &mut ls, &mut lf);
        for l in 0..GRID.stages {
            for (k, &c) in cw.iter().enumerate() {
                let (a, b) = (lf[l * ld.nw() + k], cf[l * d.nw() + c]);
                worst = worst.max((a - b).abs() / b.abs().max(1.0));
            }
            for k in 0..ld.nx {
                for (lv, cv) in [(&ls.x, &cs.x), (&ls.lambda, &cs.lambda)] {
                    let (a, b) = (lv[l * ld.nx + k], cv[l * d.nx + *cx + k]);
                    worst = worst.max((a - b).abs() / b.abs().max(1.0));
                }
            }
        }
    }
    assert!(worst <= 1e-12, "largest relative difference {worst:e}");
}

#[test]
fn local_rows_are_the_central_rows_runtime_formation() {
    local_rows_match(&runtime_formation());
}

#[test]
fn local_rows_are_the_central_rows_swarm_of_8() {
    local_rows_match(&swarm(8));
}

#[test]
fn local_rows_are_the_central_rows_with_an_equality_coupling() {
    local_rows_match(&support::equality_problem());
}

#[test]
fn local_rows_are_the_central_rows_with_an_auxiliary_coupling() {
    local_rows_match(&support::auxiliary_problem());
}

/// Rounds to 1e-6 in U and X from `start` with relaxation `theta`, printed for the report;
/// at most `bound`.
fn converges(
    name: &str,
    problem: &Problem,
    start: Start,
    theta: impl Into<Exchange>,
    bound: usize,
) {
    let theta = theta.into();
    let e = equivalence(problem, GRID, start, theta, 1e-6, bound, 400).unwrap();
    for (r, (du, dx, f)) in e.rounds.iter().enumerate() {
        eprintln!(
            "{name}: round {}: dU {du:.3e} dX {dx:.3e} max local ||F|| {f:.1e}",
            r + 1
        );
    }
    let n = e
        .rounds_needed
        .unwrap_or_else(|| panic!("{name}: not within 1e-6 in {bound} rounds"));
    eprintln!(
        "{name} ({start:?}, {theta:?}): {n} rounds; central Newton {:?}",
        e.central
    );
}

/// The start of a running exchange: the central solution one interval (0.1 s) earlier.
const PREVIOUS: Start = Start::Previous { dt: 0.1 };
/// Relaxation of the received multipliers only: with one owner per equality row the plain
/// exchange oscillates (the owner matches the other side's old controls, the other side
/// reacts to the owner's old multiplier) and diverges here.
const EQUALITY_RELAXATION: Relaxation = Relaxation {
    states: 1.0,
    multipliers: 0.15,
};
/// Relaxation of states and multipliers for the auxiliary-variable separation (17 rounds
/// against 23 without, cold).
const AUXILIARY_RELAXATION: Relaxation = Relaxation {
    states: 0.9,
    multipliers: 0.7,
};

#[test]
fn exchange_converges_to_the_central_solution_runtime_formation() {
    let p = runtime_formation();
    converges("runtime-formation", &p, Start::Cold, Relaxation::NONE, 20);
    converges("runtime-formation", &p, PREVIOUS, Relaxation::NONE, 20);
}

#[test]
fn exchange_converges_to_the_central_solution_with_an_equality_coupling() {
    let p = support::equality_problem();
    // Measured: 25 rounds cold, 16 from the previous interval (the 20-round target is missed
    // from the cold start).
    converges(
        "equality coupling",
        &p,
        Start::Cold,
        EQUALITY_RELAXATION,
        30,
    );
    converges("equality coupling", &p, PREVIOUS, EQUALITY_RELAXATION, 20);
}

#[test]
fn plain_exchange_does_not_converge_with_an_equality_coupling() {
    let e = equivalence(
        &support::equality_problem(),
        GRID,
        Start::Cold,
        Relaxation::NONE,
        1e-6,
        30,
        400,
    )
    .unwrap();
    assert_eq!(e.rounds_needed, None);
    let last = e.rounds.last().unwrap();
    assert!(last.0 > 1e-2, "{last:?}");
}

#[test]
fn exchange_converges_to_the_central_solution_with_an_auxiliary_coupling() {
    let p = support::auxiliary_problem();
    converges(
        "auxiliary coupling",
        &p,
        Start::Cold,
        AUXILIARY_RELAXATION,
        20,
    );
    converges("auxiliary coupling", &p, PREVIOUS, AUXILIARY_RELAXATION, 20);
}

/// The 4-agent all-pairs swarm: plain Jacobi needs 29 rounds cold and 22 from the previous
/// interval; relaxing the states by 0.9 brings both within 20 (measured 18 and 17).
#[test]
fn relaxed_exchange_converges_within_20_rounds_swarm_of_4() {
    let p = swarm(4);
    let theta = Relaxation {
        states: 0.9,
        multipliers: 1.0,
    };
    converges("swarm of 4", &p, Start::Cold, theta, 20);
    converges("swarm of 4", &p, PREVIOUS, theta, 20);
}

/// The 32-agent all-pairs swarm of the scaling benchmark: the central solution is a fixed
/// point of the exchange (started from it, one round of 32 local solves returns it). It is a
/// repelling one: started from it with the plants moved by a millisecond, the plain exchange
/// drifts away, and from a cold start or the previous interval the exchanges settle (if at
/// all) on other central solutions (see BENCHMARKS.md); this test checks the claim of the
/// method at full size. About 10 s in a release build, minutes in a debug build (the
/// central Newton solve of 1280 unknowns): `cargo test --release -p denmpc-distributed
/// --test equivalence -- --ignored`.
#[test]
#[ignore = "minutes in a debug build; run with --release -- --ignored"]
fn central_solution_is_a_fixed_point_of_the_exchange_swarm_of_32() {
    let e = equivalence(
        &swarm(32),
        GRID,
        Start::Previous { dt: 0.0 },
        Relaxation::NONE,
        1e-8,
        1,
        400,
    )
    .unwrap();
    let (du, dx, f) = e.rounds[0];
    eprintln!(
        "swarm of 32 from the central solution, one round: dU {du:.3e} dX {dx:.3e} local ||F|| {f:.1e}"
    );
    assert_eq!(e.rounds_needed, Some(1), "{:?}", e.rounds);
}

/// Negative eigenvalues of the reduced Hessian at `problem`'s central solution (cold) and
/// the spectral radius of the linearised plain exchange there.
fn curvature(problem: &Problem) -> (usize, f64) {
    let mut c = Central::solve(problem, GRID, 400).unwrap();
    assert!(c.info.converged, "{:?}", c.info);
    let exchange = Jacobi::new(problem, GRID, &c.composition, 400).unwrap();
    let k = Curvature::of(&mut c, GRID, &problem.x0(), &exchange);
    (k.negative, k.rate_plain)
}

/// Why the 8-agent swarm misses the 20 rounds: its central solution is a saddle point of the
/// cost (one negative curvature), where the linearised exchange moves away (rate above 1);
/// runtime-formation's is a minimum with rate below 1 (measured 0.453: the decay per round
/// the exchange shows).
#[test]
fn the_swarm_of_8_central_solution_is_a_saddle_and_repels_the_exchange() {
    let (negative, rate) = curvature(&swarm(8));
    eprintln!("swarm of 8: {negative} negative curvatures, plain rate {rate:.3}");
    assert!(negative >= 1 && rate > 1.0, "{negative} {rate}");
    let (negative, rate) = curvature(&runtime_formation());
    eprintln!("runtime-formation: {negative} negative curvatures, plain rate {rate:.3}");
    assert!(negative == 0 && rate < 1.0, "{negative} {rate}");
}

/// The same 8 agents with the grid's symmetry broken: the central solution is a minimum, and
/// from the previous interval Gauss-Seidel reaches it to 1e-6 within 20 rounds (measured 11).
#[test]
fn sequential_exchange_converges_within_20_rounds_jittered_swarm_of_8() {
    let p = jittered_swarm(8, 0.3);
    let (negative, rate) = curvature(&p);
    assert!(negative == 0 && rate < 1.0, "{negative} {rate}");
    converges(
        "jittered swarm of 8",
        &p,
        PREVIOUS,
        Exchange::Sequential(Relaxation::NONE),
        20,
    );
}

#[test]
fn relative_difference_is_relative() {
    assert_eq!(relative_difference(&[1.0, 1.0], &[1.0, 1.0]), 0.0);
    assert!((relative_difference(&[2.0], &[1.0]) - 1.0).abs() < 1e-15);
}

/// Anderson acceleration of the exchange on the 4-agent swarm, where plain Jacobi needs 29
/// rounds cold and 22 from the previous interval: global (memory 3) and per agent (memory 2,
/// the variant that needs nothing over the network) both within 20 from both starts.
#[test]
fn anderson_exchange_converges_within_20_rounds_swarm_of_4() {
    let p = swarm(4);
    let plain = equivalence(&p, GRID, Start::Cold, Relaxation::NONE, 1e-6, 20, 400).unwrap();
    assert_eq!(
        plain.rounds_needed, None,
        "plain Jacobi is the slow reference"
    );
    for a in [Anderson::global(3), Anderson::per_agent(2)] {
        converges("swarm of 4", &p, Start::Cold, Exchange::Anderson(a), 20);
        converges("swarm of 4", &p, PREVIOUS, Exchange::Anderson(a), 20);
    }
}

/// Multiplier relaxation of the Gauss-Seidel exchange on the equality coupling (a scan of
/// 0.05 .. 0.5: 0.25 is the fastest, 13 rounds cold and 10 from the previous interval; 0.5
/// fails cold).
const SEQUENTIAL_EQUALITY_RELAXATION: Relaxation = Relaxation {
    states: 1.0,
    multipliers: 0.25,
};

/// The equality coupling: the Jacobi exchange with its multipliers damped needs 25 rounds
/// cold; agents one after another (Gauss-Seidel), the owners reading the newest controls,
/// need 13 (and 10 from the previous interval).
#[test]
fn sequential_exchange_converges_within_20_rounds_with_an_equality_coupling() {
    let p = support::equality_problem();
    let jacobi = equivalence(&p, GRID, Start::Cold, EQUALITY_RELAXATION, 1e-6, 20, 400).unwrap();
    assert_eq!(
        jacobi.rounds_needed, None,
        "the Jacobi exchange is the slow reference"
    );
    let gs = Exchange::Sequential(SEQUENTIAL_EQUALITY_RELAXATION);
    converges("equality coupling", &p, Start::Cold, gs, 20);
    converges("equality coupling", &p, PREVIOUS, gs, 20);
}

/// Rounds to 1e-6 of the coupling problems, plain, relaxed and Anderson-accelerated, printed
/// as the rows of the equivalence table in BENCHMARKS.md (the bench binary cannot build these
/// problems: their couplings come from the macros, a dev-dependency):
/// `cargo test --release -p denmpc-distributed --no-default-features --test equivalence --
/// --ignored --nocapture coupling_problems_table`.
#[test]
#[ignore = "a measurement; run with --release -- --ignored --nocapture"]
fn coupling_problems_table() {
    let exchanges = [
        Exchange::from(Relaxation::NONE),
        Exchange::from(EQUALITY_RELAXATION),
        Exchange::from(AUXILIARY_RELAXATION),
        Exchange::Anderson(Anderson::per_agent(2)),
        Exchange::Anderson(Anderson::per_agent(3)),
        Exchange::Anderson(Anderson::per_agent(5)),
        Exchange::Anderson(Anderson::global(2)),
        Exchange::Anderson(Anderson::global(3)),
        Exchange::Anderson(Anderson::global(5)),
        Exchange::Anderson(Anderson::per_agent(2).mixed(EQUALITY_RELAXATION)),
        Exchange::Anderson(Anderson::per_agent(3).mixed(EQUALITY_RELAXATION)),
        Exchange::Anderson(Anderson::global(2).mixed(EQUALITY_RELAXATION)),
        Exchange::Anderson(Anderson::global(3).mixed(EQUALITY_RELAXATION)),
        Exchange::Anderson(Anderson::global(5).mixed(EQUALITY_RELAXATION)),
        Exchange::Sequential(Relaxation::NONE),
        Exchange::Sequential(EQUALITY_RELAXATION),
        Exchange::Sequential(SEQUENTIAL_EQUALITY_RELAXATION),
        Exchange::Sequential(AUXILIARY_RELAXATION),
    ];
    for (name, p) in [
        ("equality coupling", support::equality_problem()),
        ("auxiliary coupling", support::auxiliary_problem()),
    ] {
        for start in [Start::Cold, PREVIOUS] {
            for ex in exchanges {
                let e = equivalence(&p, GRID, start, ex, 1e-6, 40, 400).unwrap();
                let last = e.rounds.last().copied().unwrap_or_default();
                println!(
                    "| {name} | {start:?} | {ex} | {} | {:.1e} | {:.1e} | {:.1e} |",
                    e.rounds_needed.map_or("> 40".into(), |r| r.to_string()),
                    last.0,
                    last.1,
                    e.central_f_last
                );
            }
        }
    }
}
