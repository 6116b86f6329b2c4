//! `denmpc bench fd-accuracy`: how many digits the GMRES operator's forward differences have.
//!
//! The solver never forms the Jacobian of the condensed residual `F(U)`: GMRES iterates on
//! `A v = F(U + h v) - F(U)` with the forward-difference step `h` of the settings, so each
//! product carries an error of order `h` times the residual's curvature along `v`. For every
//! run of every scenario, at three updates of its closed loop (a quarter, half and three
//! quarters of the duration, each the first without events after that time), this target
//! evaluates the residual the update linearises along two unit directions ([`probe`]): the
//! previous rate `Udot` (the GMRES warm start, normalised) and a fixed direction with entries
//! of both signs. The reference directional derivative is the Richardson extrapolation of
//! central differences at `e = 1e-3` (error of order `e^4`); its agreement with the same at
//! `e = 1e-4` is reported as the reference's own digits. Digits are `-log10` of the relative
//! error (norm of the difference over the norm of the reference), the worst of the three
//! updates.
//!
//! Beside it, the closed loop: every scenario run again with `h = 1e-6` (an operator with about
//! three more digits, and the continuation's time derivative with them), the largest
//! difference of any state over the run from the run at the scenario's own `h`, and the
//! scenario's check for both.
//!
//! [`probe`]: denmpc::Solver::probe_residuals

use super::bench::BenchReport;
use super::glue::{Sample, sample};
use crate::scenarios::common::Options;
use crate::scenarios::{self, ScenarioError};
use denmpc::solver::Derivatives;

/// Where in the closed loop the updates are taken (fractions of the duration).
const FRACTIONS: [f64; 3] = [0.25, 0.5, 0.75];
/// Central-difference steps of the reference (the second checks the first).
const REFERENCE_STEPS: [f64; 2] = [1e-3, 1e-4];
/// The smaller forward-difference step shown beside the scenario's own.
pub const SMALL_STEP: f64 = 1e-6;

/// Digits of `a` against `reference`: `-log10(|a - reference| / |reference|)`, at most 16.
fn digits(a: &[f64], reference: &[f64]) -> f64 {
    let diff = a
        .iter()
        .zip(reference)
        .map(|(a, r)| (a - r).powi(2))
        .sum::<f64>()
        .sqrt();
    let size = reference.iter().map(|r| r * r).sum::<f64>().sqrt();
    if diff == 0.0 {
        16.0
    } else {
        (-(diff / size).log10()).min(16.0)
    }
}

fn unit(v: Vec<f64>) -> Option<Vec<f64>> {
    let norm = v.iter().map(|e| e * e).sum::<f64>().sqrt();
    (norm.is_finite() && norm > 0.0).then(|| v.iter().map(|e| e / norm).collect())
}

/// Digits of one direction: forward differences at `h` and at [`SMALL_STEP`], and the
/// reference's own agreement.
#[derive(Clone, Copy, Debug)]
pub struct Digits {
    /// At the scenario's own step `h`.
    pub forward: f64,
    /// At [`SMALL_STEP`].
    pub small: f64,
    /// The reference at `e = 1e-3` against the same at `e = 1e-4`.
    pub reference: f64,
    /// The exact operator ([`denmpc::solver::Derivatives::Exact`], the generated `*_jvp`
    /// kernels); `None` where the update falls back to forward differences.
    pub exact: Option<f64>,
}

/// The digits of one scenario run, the worst of its three updates.
#[derive(Clone, Debug)]
pub struct RunDigits {
    /// The run's label.
    pub run: &'static str,
    /// Stages N.
    pub stages: usize,
    /// GMRES dimension.
    pub gmres_dimension: usize,
    /// The scenario's forward-difference step.
    pub fd_step: f64,
    /// Along the warm start `Udot`.
    pub along_rate: Digits,
    /// Along the fixed direction.
    pub along_fixed: Digits,
}

/// The operator's digits for every run of `sc` (the closed loops run to each sampled update).
pub fn operator_digits(sc: &scenarios::Scenario) -> Result<Vec<RunDigits>, String> {
    let build =
        || (sc.build)(&Options::default()).map_err(|e: ScenarioError| format!("{}: {e}", sc.id));
    let runs = build()?.runs.len();
    let mut out = Vec::with_capacity(runs);
    for r in 0..runs {
        let mut worst: Option<RunDigits> = None;
        for fraction in FRACTIONS {
            let p = build()?;
            let duration = p.duration;
            let run = p.runs.into_iter().nth(r).ok_or("run vanished")?;
            let label = run.label;
            let mut s = sample(run.closed_loop, duration, fraction)
                .map_err(|e| format!("{} {label}: {e}", sc.id))?;
            let settings = *s.snapshot.settings();
            let [rate, fixed] = directions(&s)?;
            let (along_rate, along_fixed) = (along(&mut s, &rate)?, along(&mut s, &fixed)?);
            worst = Some(match worst {
                None => RunDigits {
                    run: label,
                    stages: settings.stages,
                    gmres_dimension: s.snapshot.gmres_dimension(),
                    fd_step: settings.fd_step,
                    along_rate,
                    along_fixed,
                },
                Some(w) => RunDigits {
                    along_rate: w.along_rate.worst(along_rate),
                    along_fixed: w.along_fixed.worst(along_fixed),
                    ..w
                },
            });
        }
        out.extend(worst);
    }
    Ok(out)
}

impl Digits {
    fn worst(self, o: Self) -> Self {
        Self {
            forward: self.forward.min(o.forward),
            small: self.small.min(o.small),
            reference: self.reference.min(o.reference),
            exact: match (self.exact, o.exact) {
                (Some(a), Some(b)) => Some(a.min(b)),
                _ => None,
            },
        }
    }
}

fn along(s: &mut Sample, v: &[f64]) -> Result<Digits, String> {
    let h = s.snapshot.settings().fd_step;
    let [e1, e2] = REFERENCE_STEPS;
    let steps = [
        0.0,
        h,
        SMALL_STEP,
        e1,
        -e1,
        e1 / 2.0,
        -e1 / 2.0,
        e2,
        -e2,
        e2 / 2.0,
        -e2 / 2.0,
    ];
    let f = s
        .snapshot
        .probe_residuals(&mut s.composition, s.t, &s.x0, v, &steps)
        .map_err(|e| format!("probe refused: {e}"))?;
    let quotient = |a: &[f64], b: &[f64], step: f64| -> Vec<f64> {
        a.iter().zip(b).map(|(a, b)| (a - b) / step).collect()
    };
    let richardson = |k: usize, e: f64| -> Vec<f64> {
        let d1 = quotient(&f[k], &f[k + 1], 2.0 * e);
        let d2 = quotient(&f[k + 2], &f[k + 3], e);
        d1.iter()
            .zip(&d2)
            .map(|(a, b)| (4.0 * b - a) / 3.0)
            .collect()
    };
    let reference = richardson(3, e1);
    let check = richardson(7, e2);
    let exact = s
        .snapshot
        .probe_directional(&mut s.composition, s.t, &s.x0, v)
        .map_err(|e| format!("probe refused: {e}"))?;
    Ok(Digits {
        forward: digits(&quotient(&f[1], &f[0], h), &reference),
        small: digits(&quotient(&f[2], &f[0], SMALL_STEP), &reference),
        reference: digits(&check, &reference),
        exact: exact.map(|e| digits(&e, &reference)),
    })
}

/// The two directions of one sample: the previous rate (reduced, normalised) and a fixed one.
fn directions(s: &Sample) -> Result<[Vec<f64>; 2], String> {
    let n = s.snapshot.gmres_dimension();
    let stages = s.snapshot.settings().stages;
    let nr = n / stages;
    let rates = s.snapshot.stage_rates();
    let nw = rates.len() / stages;
    let rate: Vec<f64> = rates
        .chunks_exact(nw)
        .flat_map(|stage| stage[..nr].iter().copied())
        .collect();
    let fixed: Vec<f64> = (0..n).map(|k| ((k * 7 + 3) % 11) as f64 - 5.0).collect();
    let fixed = unit(fixed).ok_or("empty GMRES dimension")?;
    // A zero rate (a problem at rest) falls back to the fixed direction.
    let rate = unit(rate).unwrap_or_else(|| fixed.clone());
    Ok([rate, fixed])
}

/// The closed loops at the scenario's `h` and at [`SMALL_STEP`]: one table line per run.
fn closed_loops(sc: &scenarios::Scenario) -> Result<Vec<String>, String> {
    let prepared = |fd_step: Option<f64>, derivatives: Derivatives| {
        let options = Options {
            fd_step,
            derivatives,
            ..Options::default()
        };
        let mut p = (sc.build)(&options).map_err(|e| format!("{}: {e}", sc.id))?;
        p.run().map_err(|e| format!("{}: {e}", sc.id))?;
        Ok::<_, String>(p)
    };
    let fd = Derivatives::ForwardDifference;
    let (own, small, exact) = (
        prepared(None, fd)?,
        prepared(Some(SMALL_STEP), fd)?,
        prepared(None, Derivatives::Exact)?,
    );
    let passed = |p: &scenarios::Prepared| {
        let c = p.evaluate();
        let n = c.items.iter().filter(|i| i.passed).count();
        let failed: Vec<String> = c
            .items
            .iter()
            .filter(|i| !i.passed)
            .map(|i| format!("{}: {} (bound {})", i.what, i.measured, i.bound))
            .collect();
        match failed.is_empty() {
            true => format!("{n} of {}", c.items.len()),
            false => format!("{n} of {}, failed: {}", c.items.len(), failed.join("; ")),
        }
    };
    // The check is the whole scenario's: evaluated once, shown on every run's line.
    let (passed_own, passed_small, passed_exact) = (passed(&own), passed(&small), passed(&exact));
    let largest = |a: &denmpc::closed_loop::Record, b: &denmpc::closed_loop::Record| {
        let mut largest = 0.0f64;
        for k in 0..a.len().min(b.len()) {
            if let (Some(xa), Some(xb)) = (a.x_at(k), b.x_at(k))
                && xa.len() == xb.len()
            {
                for (p, q) in xa.iter().zip(xb) {
                    largest = largest.max((p - q).abs());
                }
            }
        }
        largest
    };
    let mean_us = |r: &denmpc::closed_loop::Record| {
        let t = r.update_time();
        t.iter().map(|d| d.as_secs_f64() * 1e6).sum::<f64>() / t.len().max(1) as f64
    };
    let mut lines = Vec::new();
    let (ra, rb, re) = (own.records(), small.records(), exact.records());
    for (((a, b), e), run) in ra.iter().zip(rb).zip(re).zip(&own.runs) {
        let mean = |r: &denmpc::closed_loop::Record| {
            let f: Vec<f64> = r
                .f_norm()
                .iter()
                .copied()
                .filter(|f| f.is_finite())
                .collect();
            f.iter().sum::<f64>() / f.len().max(1) as f64
        };
        lines.push(format!(
            "| {} | {} | {:.2e} | {:.2e} | {:.3e} / {:.3e} / {:.3e} | {} / {} / {} | {:.1} / {:.1} |",
            sc.id,
            run.label,
            largest(a, b),
            largest(a, e),
            mean(a),
            mean(b),
            mean(e),
            passed_own,
            passed_small,
            passed_exact,
            mean_us(a),
            mean_us(e),
        ));
    }
    Ok(lines)
}

const LOOP_HEADER: &str = "| scenario | run | largest state difference, h vs 1e-6 | h vs exact | mean ||F||: h / 1e-6 / exact | check items passed: h / 1e-6 / exact | mean update µs: h / exact (sequential runs) |\n|---|---|---:|---:|---:|---:|---:|";

const HEADER: &str = "| scenario | run | N | GMRES dim. | h | digits, forward difference at h: along Udot / fixed | at h = 1e-6: along Udot / fixed | exact operator: along Udot / fixed | reference's own digits |\n|---|---|---:|---:|---:|---:|---:|---:|---:|";

/// The digits table over every scenario run (or the runs of scenario `only`).
pub fn fd_accuracy(only: Option<&str>) -> Result<BenchReport, String> {
    if let Some(id) = only
        && scenarios::find(id).is_none()
    {
        return Err(format!("fd-accuracy: unknown scenario `{id}`"));
    }
    let mut lines = Vec::new();
    let mut loops = Vec::new();
    for sc in scenarios::all() {
        if only.is_some_and(|id| id != sc.id) {
            continue;
        }
        eprintln!("[bench] fd-accuracy: {}", sc.id);
        loops.extend(closed_loops(&sc)?);
        for d in operator_digits(&sc)? {
            lines.push(format!(
                "| {} | {} | {} | {} | {:e} | {:.1} / {:.1} | {:.1} / {:.1} | {} | {:.1} |",
                sc.id,
                d.run,
                d.stages,
                d.gmres_dimension,
                d.fd_step,
                d.along_rate.forward,
                d.along_fixed.forward,
                d.along_rate.small,
                d.along_fixed.small,
                match (d.along_rate.exact, d.along_fixed.exact) {
                    (Some(a), Some(b)) => format!("{a:.1} / {b:.1}"),
                    _ => "forward differences (aux rows or no jvp)".to_owned(),
                },
                d.along_rate.reference.min(d.along_fixed.reference)
            ));
        }
    }
    let mut report = BenchReport::default();
    report.notes.push(format!(
        "fd-accuracy: digits of the GMRES operator's forward-difference directional derivative against central differences (Richardson, e = 1e-3; checked at 1e-4), worst of three updates per run (at 1/4, 1/2, 3/4 of the duration), along the warm start Udot and a fixed direction, both of unit length.\n{HEADER}\n{}",
        lines.join("\n")
    ));
    report.notes.push(format!(
        "fd-accuracy, closed loops: every run at the scenario's h, at h = 1e-6 and with the exact operator (Derivatives::Exact; states in their units; the check items of the whole scenario; update times of the three runs, one after the other).\n{LOOP_HEADER}\n{}",
        loops.join("\n")
    ));
    Ok(report)
}
