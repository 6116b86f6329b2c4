//! `denmpc bench glue`: how much of an update is spent outside the generated kernels.
//!
//! For every run of every scenario (and the 32-agent swarm of the scaling benchmark), the
//! closed loop runs to the middle of its duration; the solver is cloned just before the next
//! step, and that step's update (time, measured state) is then replayed from the clone:
//!
//! 1. once through a recording [`Ocp`] wrapper (bench only: it allocates) that logs every call
//!    with its inputs, which gives the calls per update by kind;
//! 2. then, interleaved `reps` times: the whole update on the bare composition
//!    ([`timed_update`]), the logged calls replayed through the composed [`Ocp`] functions
//!    (`ocp_pass`), and through the components' kernels alone (`kernel_pass`,
//!    [`denmpc::compose::Kernels`]: no length checks, zero fills or NaN handling).
//!
//! The glue share is update time / kernel time of the same calls (medians over the
//! repetitions), split into the solver's part (update / composed calls) and the composition's
//! (composed calls / kernels). The three drivers are `#[inline(never)]` so that callgrind
//! counts their instructions alone, deterministically (every replay is the same update):
//!
//! ```sh
//! valgrind --tool=callgrind --toggle-collect='*glue::timed_update*' \
//!     target/release/denmpc bench glue --only benchmark-physical --repeat 4
//! ```
//!
//! gives `4 x (runs of the scenario)` updates (`--toggle-collect='*glue::kernel_pass*'`: their
//! kernels; the swarm, `--only scaling`, replays `ceil(R / 4)` times per run).

use std::cell::Cell;
use std::hint::black_box;
use std::ops::Range;
use std::time::{Duration, Instant};

use denmpc::closed_loop::ClosedLoop;
use denmpc::{Composition, Ocp, OcpDims, Settings, Solver};

use super::bench::{BenchReport, BenchRow, Value};
use super::stats::Timing;
use super::summary::human_us;
use crate::scenarios::common::Options;
use crate::scenarios::{self, ScenarioError};

/// One logged `Ocp` call: its time and the ranges of its inputs in the log's arena.
#[derive(Clone, Debug)]
enum Call {
    Dynamics {
        t: f64,
        x: Range<usize>,
        w: Range<usize>,
        /// Through [`Ocp::dynamics_caching`] (replayed into a scratch cache).
        caching: bool,
    },
    Stage {
        t: f64,
        x: Range<usize>,
        w: Range<usize>,
        aux_target: Option<Range<usize>>,
        lambda_next: Range<usize>,
        /// The values [`Ocp::stage_cached`] read, if it was that call.
        cache: Option<Range<usize>>,
    },
    Final {
        t: f64,
        x: Range<usize>,
    },
}

/// The calls of one update with their inputs.
#[derive(Default)]
struct Log {
    data: Vec<f64>,
    calls: Vec<Call>,
    projects: Cell<usize>,
    init_aux: usize,
}

impl Log {
    fn push(&mut self, v: &[f64]) -> Range<usize> {
        let start = self.data.len();
        self.data.extend_from_slice(v);
        start..self.data.len()
    }

    fn count(&self, f: impl Fn(&Call) -> bool) -> usize {
        self.calls.iter().filter(|c| f(c)).count()
    }
}

/// An `Ocp` that logs every call and forwards it (bench only: it allocates).
struct Recorder<'a> {
    ocp: &'a mut Composition,
    log: Log,
}

impl Ocp for Recorder<'_> {
    fn dims(&self) -> OcpDims {
        self.ocp.dims()
    }

    fn dynamics(&mut self, t: f64, x: &[f64], w: &[f64], dx: &mut [f64]) {
        self.log_dynamics(t, x, w, false);
        self.ocp.dynamics(t, x, w, dx);
    }

    fn stage_cache_len(&self) -> usize {
        self.ocp.stage_cache_len()
    }

    fn dynamics_caching(
        &mut self,
        t: f64,
        x: &[f64],
        w: &[f64],
        dx: &mut [f64],
        cache: &mut [f64],
    ) {
        self.log_dynamics(t, x, w, true);
        self.ocp.dynamics_caching(t, x, w, dx, cache);
    }

    fn stage_cached(
        &mut self,
        t: f64,
        x: &[f64],
        w: &[f64],
        aux_target: Option<&[f64]>,
        lambda_next: &[f64],
        dhdx: &mut [f64],
        residual: &mut [f64],
        cache: &[f64],
    ) {
        self.log_stage(t, x, w, aux_target, lambda_next, Some(cache));
        self.ocp
            .stage_cached(t, x, w, aux_target, lambda_next, dhdx, residual, cache);
    }

    fn final_costate(&mut self, t: f64, x: &[f64], lambda: &mut [f64]) {
        let x_r = self.log.push(x);
        self.log.calls.push(Call::Final { t, x: x_r });
        self.ocp.final_costate(t, x, lambda);
    }

    fn stage(
        &mut self,
        t: f64,
        x: &[f64],
        w: &[f64],
        aux_target: Option<&[f64]>,
        lambda_next: &[f64],
        dhdx: &mut [f64],
        residual: &mut [f64],
    ) {
        self.log_stage(t, x, w, aux_target, lambda_next, None);
        self.ocp
            .stage(t, x, w, aux_target, lambda_next, dhdx, residual);
    }

    fn init_aux(&mut self, t: f64, x: &[f64], w: &mut [f64]) {
        self.log.init_aux += 1;
        self.ocp.init_aux(t, x, w);
    }

    fn project(&self, w: &mut [f64]) {
        self.log.projects.set(self.log.projects.get() + 1);
        self.ocp.project(w);
    }

    fn initial_guess(&self, w: &mut [f64]) {
        self.ocp.initial_guess(w);
    }
}

impl Recorder<'_> {
    fn log_dynamics(&mut self, t: f64, x: &[f64], w: &[f64], caching: bool) {
        let (x, w) = (self.log.push(x), self.log.push(w));
        self.log.calls.push(Call::Dynamics { t, x, w, caching });
    }

    fn log_stage(
        &mut self,
        t: f64,
        x: &[f64],
        w: &[f64],
        aux_target: Option<&[f64]>,
        lambda_next: &[f64],
        cache: Option<&[f64]>,
    ) {
        let x = self.log.push(x);
        let w = self.log.push(w);
        let aux_target = aux_target.map(|z| self.log.push(z));
        let lambda_next = self.log.push(lambda_next);
        let cache = cache.map(|c| self.log.push(c));
        self.log.calls.push(Call::Stage {
            t,
            x,
            w,
            aux_target,
            lambda_next,
            cache,
        });
    }
}

/// Output buffers of the replays.
struct Outputs {
    a: Vec<f64>,
    b: Vec<f64>,
    /// The caching dynamics' values (their stage calls replay the logged ones).
    cache: Vec<f64>,
}

impl Outputs {
    fn new(d: OcpDims, cache: usize) -> Self {
        Self {
            a: vec![0.0; d.nx],
            b: vec![0.0; d.nw()],
            cache: vec![0.0; cache],
        }
    }
}

/// One update of `s` (a fresh clone of the snapshot) on the bare composition: its wall time.
#[inline(never)]
pub fn timed_update(
    s: &mut Solver,
    ocp: &mut Composition,
    t: f64,
    x0: &[f64],
) -> (Duration, Option<usize>) {
    let start = Instant::now();
    let r = s.update(ocp, t, x0);
    let elapsed = start.elapsed();
    (elapsed, r.ok().map(|i| i.gmres_iterations))
}

/// The logged calls through the composed `Ocp` functions.
#[inline(never)]
fn ocp_pass(ocp: &mut Composition, log: &Log, out: &mut Outputs) -> Duration {
    let d = &log.data;
    let start = Instant::now();
    for c in &log.calls {
        match c {
            Call::Dynamics { t, x, w, caching } => {
                let (x, w) = (&d[x.clone()], &d[w.clone()]);
                if *caching {
                    ocp.dynamics_caching(*t, x, w, &mut out.a, &mut out.cache);
                } else {
                    ocp.dynamics(*t, x, w, &mut out.a);
                }
            }
            Call::Stage {
                t,
                x,
                w,
                aux_target,
                lambda_next,
                cache,
            } => {
                let (x, w) = (&d[x.clone()], &d[w.clone()]);
                let aux_target = aux_target.clone().map(|r| &d[r]);
                let lambda_next = &d[lambda_next.clone()];
                let (a, b) = (&mut out.a, &mut out.b);
                match cache {
                    Some(c) => {
                        ocp.stage_cached(*t, x, w, aux_target, lambda_next, a, b, &d[c.clone()])
                    }
                    None => ocp.stage(*t, x, w, aux_target, lambda_next, a, b),
                }
            }
            Call::Final { t, x } => ocp.final_costate(*t, &d[x.clone()], &mut out.a),
        }
    }
    black_box(&mut *out);
    start.elapsed()
}

/// The logged calls through the components' kernels alone.
#[inline(never)]
fn kernel_pass(ocp: &mut Composition, log: &Log, out: &mut Outputs) -> Duration {
    let d = &log.data;
    let mut k = ocp.kernels();
    let start = Instant::now();
    for c in &log.calls {
        match c {
            Call::Dynamics { t, x, w, caching } => {
                let (x, w) = (&d[x.clone()], &d[w.clone()]);
                if *caching {
                    k.dynamics_caching(*t, x, w, &mut out.a, &mut out.cache);
                } else {
                    k.dynamics(*t, x, w, &mut out.a);
                }
            }
            Call::Stage {
                t,
                x,
                w,
                aux_target,
                lambda_next,
                cache,
            } => {
                let (x, w) = (&d[x.clone()], &d[w.clone()]);
                let aux_target = aux_target.clone().map(|r| &d[r]);
                let lambda_next = &d[lambda_next.clone()];
                let (a, b) = (&mut out.a, &mut out.b);
                match cache {
                    Some(c) => {
                        k.stage_cached(*t, x, w, aux_target, lambda_next, a, b, &d[c.clone()])
                    }
                    None => k.stage(*t, x, w, aux_target, lambda_next, a, b),
                }
            }
            Call::Final { t, x } => k.final_costate(*t, &d[x.clone()], &mut out.a),
        }
    }
    black_box(&mut *out);
    start.elapsed()
}

/// A real update of `cl` to replay: the solver just before it, its time and measured state,
/// and the composition after it (the same as during it: the chosen step had no event).
pub(super) struct Sample {
    pub(super) snapshot: Solver,
    pub(super) composition: Composition,
    pub(super) t: f64,
    pub(super) x0: Vec<f64>,
    pub(super) gmres_iterations: usize,
}

/// Runs `cl` to `fraction` of `duration`, then on to the first step without events whose
/// update succeeded, and returns that update.
pub(super) fn sample(mut cl: ClosedLoop, duration: f64, fraction: f64) -> Result<Sample, String> {
    cl.start().map_err(|e| e.to_string())?;
    let dt = cl.solver().settings().dt;
    let steps = (duration / dt).round() as usize;
    let first = ((steps as f64 * fraction) as usize).min(steps.saturating_sub(1));
    for _ in 0..first {
        cl.step();
    }
    for _ in first..steps.max(first + 1) {
        let snapshot = cl.solver().clone();
        cl.step();
        let r = cl.record();
        let k = r.len() - 1;
        let solved = matches!(
            r.status()[k],
            denmpc::closed_loop::StepStatus::Solved(denmpc::Status::MaxIterations)
                | denmpc::closed_loop::StepStatus::Solved(denmpc::Status::Converged)
                | denmpc::closed_loop::StepStatus::Solved(denmpc::Status::Breakdown)
        );
        if r.events()[k] == 0 && solved && snapshot.dims() == cl.composition().dims() {
            let t = r.time()[k];
            let gmres_iterations = r.gmres_iterations()[k] as usize;
            let x0 = cl.measured().to_vec();
            let (composition, _) = cl.into_parts();
            return Ok(Sample {
                snapshot,
                composition,
                t,
                x0,
                gmres_iterations,
            });
        }
    }
    Err("no step without events and with a successful update".to_owned())
}

/// What one sample measured.
struct Measured {
    row: BenchRow,
    line: String,
}

fn measure(scenario: &str, run: &str, s: Sample, reps: usize) -> Result<Measured, String> {
    let Sample {
        snapshot,
        mut composition,
        t,
        x0,
        gmres_iterations,
    } = s;
    let settings: Settings = *snapshot.settings();
    let dims = composition.dims();
    let per = composition.kernels().calls();

    // The calls of the update, logged.
    let mut rec = Recorder {
        ocp: &mut composition,
        log: Log::default(),
    };
    let info = snapshot
        .clone()
        .update(&mut rec, t, &x0)
        .map_err(|e| format!("replayed update refused: {e}"))?;
    let log = rec.log;
    if info.gmres_iterations != gmres_iterations {
        return Err(format!(
            "replayed update ran {} GMRES iterations, the loop's {gmres_iterations}",
            info.gmres_iterations
        ));
    }
    let n_dyn = log.count(|c| matches!(c, Call::Dynamics { .. }));
    let n_stage = log.count(|c| matches!(c, Call::Stage { .. }));
    let n_final = log.count(|c| matches!(c, Call::Final { .. }));
    let kernel_calls = n_dyn * per.dynamics + n_stage * per.stage + n_final * per.final_costate;

    // Side by side, interleaved.
    let mut out = Outputs::new(dims, composition.stage_cache_len());
    let (mut tu, mut to, mut tk) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..reps {
        let mut s = snapshot.clone();
        let (d, it) = timed_update(&mut s, &mut composition, t, &x0);
        if it != Some(gmres_iterations) {
            return Err("a timed replay differed from the logged update".to_owned());
        }
        tu.push(d);
        to.push(ocp_pass(&mut composition, &log, &mut out));
        tk.push(kernel_pass(&mut composition, &log, &mut out));
    }
    let (u, o, k) = (Timing::of(&tu), Timing::of(&to), Timing::of(&tk));
    let glue = u.p50_us / k.p50_us;
    let solver_part = u.p50_us / o.p50_us;
    let composition_part = o.p50_us / k.p50_us;
    let sweeps = n_stage as f64 / settings.stages as f64;
    let ns_per_kernel = k.p50_us * 1e3 / kernel_calls.max(1) as f64;
    let line = format!(
        "| {scenario} | {run} | {} | {} | {gmres_iterations} | {n_dyn} / {n_stage} / {n_final} | {sweeps:.0} | {} | {kernel_calls} | {} | {} | {} | {ns_per_kernel:.1} | **{glue:.2}** | {solver_part:.2} | {composition_part:.2} |",
        settings.stages,
        settings.kmax,
        2 * settings.kmax,
        human_us(u.p50_us),
        human_us(o.p50_us),
        human_us(k.p50_us),
    );
    let round3 = |v: f64| (v * 1e3).round() / 1e3;
    let row = BenchRow {
        scenario: scenario.to_owned(),
        run: run.to_owned(),
        solver: denmpc_report::summary::solver_name(settings.shooting),
        composition: "modular",
        agents: composition.agents().count(),
        stages: settings.stages,
        kmax: settings.kmax,
        updates: reps,
        timing: u,
        allocs_per_update: f64::NAN,
        thesis: "-".to_owned(),
        extra: vec![
            ("gmres_iterations", Value::Int(gmres_iterations as u64)),
            ("dynamics_calls", Value::Int(n_dyn as u64)),
            ("stage_calls", Value::Int(n_stage as u64)),
            ("final_costate_calls", Value::Int(n_final as u64)),
            ("project_calls", Value::Int(log.projects.get() as u64)),
            ("init_aux_calls", Value::Int(log.init_aux as u64)),
            ("sweeps", Value::Num(round3(sweeps))),
            ("kernel_calls", Value::Int(kernel_calls as u64)),
            ("ocp_calls_p50_us", Value::Num(round3(o.p50_us))),
            ("kernels_p50_us", Value::Num(round3(k.p50_us))),
            ("ns_per_kernel_call", Value::Num(round3(ns_per_kernel))),
            ("glue_share", Value::Num(round3(glue))),
            ("solver_share", Value::Num(round3(solver_part))),
            ("composition_share", Value::Num(round3(composition_part))),
        ],
    };
    Ok(Measured { row, line })
}

/// The header of the note table of [`glue`].
const HEADER: &str = "| scenario | run | N | kmax | GMRES it. | Ocp calls dyn / stage / final | sweeps | C++ 2 kmax | kernel calls | update p50 | composed calls p50 | kernels p50 | ns / kernel call | glue share | solver part | composition part |\n|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|";

/// The glue benchmark over every scenario run and the 32-agent swarm (`reps` interleaved
/// repetitions each, a quarter of them for the swarm), or over the runs of scenario `only`
/// (`scaling`: the swarm).
pub fn glue(reps: usize, only: Option<&str>) -> Result<BenchReport, String> {
    let reps = reps.max(1);
    if let Some(id) = only
        && id != "scaling"
        && scenarios::find(id).is_none()
    {
        return Err(format!("glue: unknown scenario `{id}`"));
    }
    let mut report = BenchReport::default();
    let mut lines = Vec::new();
    let mut push = |m: Measured| {
        lines.push(m.line);
        report.rows.push(m.row);
    };
    for sc in scenarios::all() {
        if only.is_some_and(|id| id != sc.id) {
            continue;
        }
        eprintln!("[bench] glue: {}", sc.id);
        let p = (sc.build)(&Options::default())
            .map_err(|e: ScenarioError| format!("{}: {e}", sc.id))?;
        let duration = p.duration;
        for run in p.runs {
            let s = sample(run.closed_loop, duration, 0.5)
                .map_err(|e| format!("{} {}: {e}", sc.id, run.label))?;
            push(measure(sc.id, run.label, s, reps).map_err(|e| format!("{}: {e}", sc.id))?);
        }
    }
    let settings = super::bench::scaling_settings();
    let swarm = only.is_none_or(|id| id == "scaling");
    if swarm {
        eprintln!("[bench] glue: scaling n = 32");
    }
    for (label, settings) in [
        ("n=32", settings),
        (
            "n=32,rtol=0",
            Settings {
                rtol: 0.0,
                ..settings
            },
        ),
    ] {
        if !swarm {
            break;
        }
        let cl = super::bench::swarm(32, settings).map_err(|e| format!("scaling: {e}"))?;
        let s = sample(cl, 2.0, 0.5).map_err(|e| format!("scaling {label}: {e}"))?;
        push(measure("scaling", label, s, reps.div_ceil(4))?);
    }
    report.notes.push(format!(
        "glue: one update per run (the first without events after half the duration), replayed {reps} times interleaved with its logged Ocp calls through the composed functions and through the kernels alone (the swarm a quarter as often); medians. glue share = update / kernels, solver part = update / composed calls, composition part = composed calls / kernels.\n{HEADER}\n{}",
        lines.join("\n")
    ));
    Ok(report)
}
