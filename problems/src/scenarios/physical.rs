//! benchmark-physical (thesis §4.4): the physical Euler-angle quadrotor (3.14) steered from
//! (1, -1, 1) with yaw pi/2 to the origin by CMSC/GMRES.
//!
//! Two runs: the thesis's settings (dt = 0.1, where zeta dt = 1 sits at the continuation's
//! stability edge) with an explicit-Euler plant at the controller rate, and dt = 0.01, which
//! converges robustly. Both are compared with the reference values of an
//! independent implementation.

use std::f64::consts::FRAC_PI_2;

use denmpc::closed_loop::{ClosedLoop, Record};
use denmpc::compose::Composition;

use super::common::{Options, Tuning, add_agent, plant, standard_plots, state, step_at};
use super::{Check, Prepared, Run, Scenario, ScenarioError};
use crate::models::PhysicalEuler;

pub(super) fn scenarios() -> Vec<Scenario> {
    vec![Scenario {
        id: "benchmark-physical",
        section: "4.4",
        title: "physical quadrotor (3.14) to the origin; thesis settings (dt 0.1) and dt 0.01",
        thesis_time: "mean 0.17 ms, max 0.28 ms",
        duration: 10.0,
        build,
    }]
}

const X0: [f64; 12] = [
    1.0, -1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, FRAC_PI_2, 0.0, 0.0, 0.0,
];

fn closed_loop(dt: f64, options: &Options) -> Result<ClosedLoop, ScenarioError> {
    let mut c = Composition::new();
    // Defaults of PhysicalEuler are the §4.4 benchmark: g 9.81, m 1, Ix = Iy = 1, Iz 0.5,
    // Q = diag(10,10,10,0,0,0,1,1,1,0,0,0), R = 0.1 I, x_des = 0, u_des = (9.81, 0, 0, 0).
    let a = add_agent(&mut c, PhysicalEuler, "quadrotor", &[])?;
    let p = plant(&c, a, PhysicalEuler, &X0)?;
    let tuning = Tuning {
        zeta: 10.0,
        alpha: 1.5,
        dt,
        horizon: 2.0,
        stages: 20,
        h: 1e-3,
        rtol: 1e-5,
        kmax: 5,
    };
    let mut cl = ClosedLoop::new(c, tuning.settings(options))?;
    cl.add_plant(a, p)?;
    denmpc_report::track_targets(&mut cl)?;
    Ok(cl)
}

/// Reference rows of the independent implementation: (t, x, y, z, yaw).
const REFERENCE_DT_01: [(f64, [f64; 4]); 4] = [
    (0.5, [1.000000, -1.000000, 0.708172, 1.349659]),
    (1.0, [0.798883, -0.705163, 0.059675, 0.382710]),
    (2.0, [-0.329577, 0.272348, -0.008258, -0.107100]),
    (5.0, [0.006925, -0.011091, -0.000907, -0.000163]),
];
const REFERENCE_DT_001: [(f64, [f64; 4]); 4] = [
    (0.5, [0.991265, -0.992161, 0.610136, 1.192903]),
    (1.0, [0.628961, -0.638676, 0.156660, 0.407930]),
    (2.0, [-0.074520, 0.182394, -0.013235, -0.062876]),
    (5.0, [-0.000735, 0.001304, -0.000003, 0.000494]),
];

fn check_run(c: &mut Check, label: &str, r: &Record, reference: &[(f64, [f64; 4])]) {
    let names = ["x", "y", "z", "yaw"];
    let series: Vec<Vec<f64>> = names.iter().map(|n| state(r, "quadrotor", n)).collect();
    let mut worst: f64 = 0.0;
    for (t, want) in reference {
        let k = step_at(r, *t);
        for (s, w) in series.iter().zip(want) {
            worst = worst.max(s.get(k).map_or(f64::INFINITY, |v| (v - w).abs()));
        }
    }
    c.at_most(
        format!("{label}: max deviation from the reference table up to t = 5"),
        worst,
        1e-3,
    );
    let last = r.len().saturating_sub(1);
    let dist = (0..3)
        .map(|d| series[d].get(last).copied().unwrap_or(f64::NAN).powi(2))
        .sum::<f64>()
        .sqrt();
    c.at_most(
        format!("{label}: distance to the origin at the end [m]"),
        dist,
        0.01,
    );
}

fn build(options: &Options) -> Result<Prepared, ScenarioError> {
    let thesis = closed_loop(0.1, options)?;
    let fine = closed_loop(0.01, options)?;
    let mut plots = standard_plots(0, "dt-0.1", &thesis);
    plots.extend(standard_plots(1, "dt-0.01", &fine));
    // The reference tables hold for CMSC/GMRES; C/GMRES is only checked for convergence.
    let compare = options.shooting == denmpc::solver::Shooting::Multiple;
    Ok(Prepared {
        runs: vec![
            Run {
                label: "dt-0.1",
                closed_loop: thesis,
            },
            Run {
                label: "dt-0.01",
                closed_loop: fine,
            },
        ],
        duration: options.duration_or(10.0),
        check: Box::new(move |records: &[&Record]| {
            let mut c = Check::default();
            let (r01, r001) = (records[0], records[1]);
            if compare {
                check_run(&mut c, "dt 0.1", r01, &REFERENCE_DT_01);
                check_run(&mut c, "dt 0.01", r001, &REFERENCE_DT_001);
            } else {
                check_run(&mut c, "dt 0.1", r01, &[]);
                check_run(&mut c, "dt 0.01", r001, &[]);
            }
            c
        }),
        derived: Box::new(|_| Vec::new()),
        plots,
    })
}
