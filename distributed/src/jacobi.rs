//! The exchange of predictions at one frozen time, in one process: every agent solves its
//! local problem exactly ([`crate::fixed_time::Newton`]), publishes its prediction, and reads
//! its neighbours' (by direct copy, no network), round after round (a Jacobi iteration).
//! Compared with the central solution of the same problem, it shows that the fixed point of
//! the exchange is the central solution and how many rounds reach it.

use denmpc::compose::Composition;
use denmpc::local::{LocalProblem, Prediction, Relaxation};
use denmpc::{Ocp, Settings};

use crate::fixed_time::{Grid, Newton, NewtonInfo, initial_u};
use crate::problem::{Problem, central_indices};

/// Tolerance on `||F||` of every Newton solve.
pub const NEWTON_TOL: f64 = 1e-11;
/// Newton steps per solve at most.
pub const NEWTON_STEPS: usize = 60;
/// Horizon continuation of the cold solves ([`Newton::solve_continued`]): the central one and
/// every agent's first.
pub const PIECES: usize = 10;

struct Member {
    local: LocalProblem,
    newton: Newton,
    u: Vec<f64>,
    x0: Vec<f64>,
    publication: Prediction,
    /// Per local stage entry, its entry in the central stage vector; first own state in the
    /// central `x`.
    central_w: Vec<usize>,
    central_x: usize,
    /// Index of each neighbour (join order) among the members.
    neighbours: Vec<usize>,
    /// Rounds done.
    rounds: usize,
}

/// The central problem solved at the frozen grid.
pub struct Central {
    /// The central composition.
    pub composition: Composition,
    /// Its solution `U` (`N nw`).
    pub u: Vec<f64>,
    /// Its states `x_1 .. x_N` (`N nx`).
    pub states: Vec<f64>,
    /// Its costates `lambda_1 .. lambda_N`.
    pub costates: Vec<f64>,
    /// The solve.
    pub info: NewtonInfo,
}

impl Central {
    /// Solves `problem`'s central composition at `grid` from the start states, cold (a
    /// horizon continuation from the initial guess).
    pub fn solve(problem: &Problem, grid: Grid, kmax: usize) -> Result<Self, String> {
        Self::solve_with(problem, grid, kmax, None)
    }

    /// The same from the stage vectors `u` (e.g. a nearby solution), without continuation.
    pub fn solve_from(
        problem: &Problem,
        grid: Grid,
        kmax: usize,
        u: Vec<f64>,
    ) -> Result<Self, String> {
        Self::solve_with(problem, grid, kmax, Some(u))
    }

    fn solve_with(
        problem: &Problem,
        grid: Grid,
        kmax: usize,
        start: Option<Vec<f64>>,
    ) -> Result<Self, String> {
        let mut c = problem.central().map_err(|e| e.to_string())?;
        let d = c.dims();
        let x0 = problem.x0();
        let mut newton = Newton::new(d.nx, d.nw(), grid.stages, kmax);
        let (u, info) = match start {
            Some(mut u) if u.len() == d.nw() * grid.stages => {
                let info = newton.solve(&mut c, grid, &x0, &mut u, NEWTON_TOL, NEWTON_STEPS);
                (u, info)
            }
            _ => {
                let mut u = initial_u(&mut c, grid.t, &x0, grid.stages);
                let info = newton.solve_continued(
                    &mut c,
                    grid,
                    &x0,
                    &mut u,
                    NEWTON_TOL,
                    NEWTON_STEPS,
                    PIECES,
                );
                (u, info)
            }
        };
        let nx = d.nx;
        Ok(Self {
            composition: c,
            u,
            states: newton.sweep.x[nx..].to_vec(),
            costates: newton.sweep.lambda[nx..].to_vec(),
            info,
        })
    }
}

/// Report of one [`Jacobi::round`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoundInfo {
    /// Largest `||F||` of the local solves.
    pub f_max: f64,
    /// Whether every local solve converged.
    pub converged: bool,
    /// Newton steps over all agents.
    pub newton_steps: usize,
}

/// Agents as separate local problems at one frozen grid, exchanging predictions by copy.
pub struct Jacobi {
    grid: Grid,
    members: Vec<Member>,
    names: Vec<String>,
}

impl Jacobi {
    /// Every agent's local problem of `problem` at `grid`, the neighbours held stationary at
    /// their start states; `central` gives the layout the solutions are assembled in.
    pub fn new(
        problem: &Problem,
        grid: Grid,
        central: &Composition,
        kmax: usize,
    ) -> Result<Self, String> {
        let names: Vec<String> = problem.agents.iter().map(|a| a.name.clone()).collect();
        let mut members = Vec::new();
        for a in &problem.agents {
            let mut local = problem
                .local(&a.name, grid.stages)
                .map_err(|e| e.to_string())?;
            for k in 0.. {
                let Some(n) = local.neighbour_name(k) else {
                    break;
                };
                let x = problem.agent(n).map(|s| s.x0.clone()).unwrap_or_default();
                let nu = local.prediction(n).map_or(0, |p| p.nu());
                let p = local.prediction_at_mut(k).ok_or("neighbour vanished")?;
                p.stationary(grid.t, &x, &vec![0.0; nu])
                    .map_err(|e| e.to_string())?;
            }
            let d = local.dims();
            let u = initial_u(&mut local, grid.t, &a.x0, grid.stages);
            let (central_w, central_x) = central_indices(&local, central)
                .ok_or_else(|| format!("{}: a component is missing centrally", a.name))?;
            let neighbours = local
                .neighbours()
                .map(|n| names.iter().position(|m| m == n).unwrap_or(usize::MAX))
                .collect();
            members.push(Member {
                newton: Newton::new(d.nx, d.nw(), grid.stages, kmax),
                publication: local.new_publication(grid.stages),
                u,
                x0: a.x0.clone(),
                local,
                central_w,
                central_x,
                neighbours,
                rounds: 0,
            });
        }
        Ok(Self {
            grid,
            members,
            names,
        })
    }

    /// Starts every agent from a central solution (its own part of `u`, and its neighbours'
    /// predictions cut from `u`, `states` = `x_1 .. x_N` and the start states `x0`), as a
    /// running exchange starts an interval from the previous one.
    pub fn warm_start(
        &mut self,
        central: &Composition,
        x0: &[f64],
        u: &[f64],
        states: &[f64],
    ) -> Result<(), String> {
        let d = central.dims();
        let n = self.grid.stages;
        let mut publications = Vec::new();
        for m in &mut self.members {
            let ld = m.local.dims();
            let mut own = vec![0.0; ld.nx * n];
            for l in 0..n {
                for (k, &c) in m.central_w.iter().enumerate() {
                    m.u[l * ld.nw() + k] = u[l * d.nw() + c];
                }
                own[l * ld.nx..(l + 1) * ld.nx]
                    .copy_from_slice(&states[l * d.nx + m.central_x..][..ld.nx]);
            }
            let x0i = &x0[m.central_x..m.central_x + ld.nx];
            if !m.local.write_prediction(
                self.grid.t,
                self.grid.dtau,
                x0i,
                &own,
                &m.u,
                &mut m.publication,
            ) {
                return Err("publication does not fit".into());
            }
            m.rounds = 1;
            publications.push(m.publication.clone());
        }
        for m in &mut self.members {
            for (k, &j) in m.neighbours.iter().enumerate() {
                let p = m.local.prediction_at_mut(k).ok_or("neighbour vanished")?;
                p.receive(&publications[j]).map_err(|e| e.to_string())?;
            }
        }
        Ok(())
    }

    /// Agent names in the central order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// The local problem of member `k`.
    pub fn local(&self, k: usize) -> &LocalProblem {
        &self.members[k].local
    }

    /// One round: every agent solves its local problem with the predictions it holds, then
    /// every agent takes its neighbours' new predictions, blended with the relaxation `theta`
    /// ([`Relaxation::NONE`]: plain Jacobi).
    pub fn round(&mut self, theta: Relaxation) -> Result<RoundInfo, String> {
        let grid = self.grid;
        let mut info = RoundInfo {
            f_max: 0.0,
            converged: true,
            newton_steps: 0,
        };
        for m in &mut self.members {
            let (local, u) = (&mut m.local, &mut m.u);
            let r = if m.rounds == 0 {
                m.newton
                    .solve_continued(local, grid, &m.x0, u, NEWTON_TOL, NEWTON_STEPS, PIECES)
            } else {
                m.newton
                    .solve(local, grid, &m.x0, u, NEWTON_TOL, NEWTON_STEPS)
            };
            m.rounds += 1;
            info.f_max = info.f_max.max(r.f_norm);
            info.converged &= r.converged;
            info.newton_steps += r.iterations;
            let nx = m.x0.len();
            let states = &m.newton.sweep.x[nx..];
            if !m
                .local
                .write_prediction(grid.t, grid.dtau, &m.x0, states, &m.u, &mut m.publication)
            {
                return Err(format!("{}: publication does not fit", m.local.name()));
            }
        }
        let publications: Vec<Prediction> =
            self.members.iter().map(|m| m.publication.clone()).collect();
        for m in &mut self.members {
            for (k, &j) in m.neighbours.iter().enumerate() {
                let from = publications.get(j).ok_or("unknown neighbour")?;
                let name = m.local.name().to_owned();
                let p = m.local.prediction_at_mut(k).ok_or("neighbour vanished")?;
                p.receive_relaxed(from, theta)
                    .map_err(|e| format!("{name} from {}: {e}", self.names[j]))?;
            }
        }
        Ok(info)
    }

    /// The agents' solutions assembled in the central layout: `U` (`N nw`), states and
    /// costates of nodes `1 .. N` (`N nx` each).
    pub fn assemble(&self, central: &Composition) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let d = central.dims();
        let n = self.grid.stages;
        let mut u = vec![0.0; n * d.nw()];
        let mut x = vec![0.0; n * d.nx];
        let mut lam = vec![0.0; n * d.nx];
        for m in &self.members {
            let ld = m.local.dims();
            for l in 0..n {
                for (k, &c) in m.central_w.iter().enumerate() {
                    u[l * d.nw() + c] = m.u[l * ld.nw() + k];
                }
                for k in 0..ld.nx {
                    x[l * d.nx + m.central_x + k] = m.newton.sweep.x[(l + 1) * ld.nx + k];
                    lam[l * d.nx + m.central_x + k] = m.newton.sweep.lambda[(l + 1) * ld.nx + k];
                }
            }
        }
        (u, x, lam)
    }
}

/// `||a - b|| / ||b||` (`||a - b||` if `b` is zero).
pub fn relative_difference(a: &[f64], b: &[f64]) -> f64 {
    let d: f64 = a.iter().zip(b).map(|(p, q)| (p - q) * (p - q)).sum();
    let n: f64 = b.iter().map(|q| q * q).sum();
    if n > 0.0 { (d / n).sqrt() } else { d.sqrt() }
}

/// Outcome of [`equivalence`].
#[derive(Clone, Debug, PartialEq)]
pub struct Equivalence {
    /// The central solve.
    pub central: NewtonInfo,
    /// Per round: relative difference to the central solution in `U`, in `X` (states and
    /// costates), and the largest local `||F||`.
    pub rounds: Vec<(f64, f64, f64)>,
    /// First round after which both differences were at most the tolerance.
    pub rounds_needed: Option<usize>,
}

/// Where the exchange starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Start {
    /// Every agent from its own initial guess (a horizon continuation of its first solve),
    /// its neighbours held stationary at their start states.
    Cold,
    /// From the central solution one plant interval `dt` earlier: the central problem is
    /// solved at the start states, the plants advanced by `dt` with its first controls
    /// (explicit Euler), and the agents start from that earlier solution while the
    /// comparison is with the central solution at the advanced states (one interval of a
    /// running exchange).
    Previous {
        /// The interval.
        dt: f64,
    },
    /// From the real-time solution of the central closed loop after `seconds` under
    /// `settings`: time, measured states and horizon frozen there, the central Newton solve
    /// and every agent start from the solver's `U` and `X` (what a running exchange tracks).
    Running {
        /// Run time before freezing.
        seconds: f64,
        /// The closed loop's solver settings.
        settings: Settings,
    },
}

/// Runs up to `max_rounds` rounds of [`Jacobi`] with relaxation `theta` at `grid` and
/// compares every round with the central solution; stops after the first round within
/// `tol` in both `U` and `X`.
pub fn equivalence(
    problem: &Problem,
    grid: Grid,
    start: Start,
    theta: Relaxation,
    tol: f64,
    max_rounds: usize,
    kmax: usize,
) -> Result<Equivalence, String> {
    let mut earlier = None;
    let mut grid = grid;
    let problem = match start {
        Start::Cold => problem.clone(),
        Start::Running { seconds, settings } => {
            let mut cl = problem.closed_loop(settings)?;
            cl.run(seconds).map_err(|e| e.to_string())?;
            let t = cl.time();
            let c = cl.composition();
            let mut x = Vec::new();
            for a in &problem.agents {
                let h = c.handle(&a.name).map_err(|e| e.to_string())?;
                x.extend_from_slice(cl.plant(h).ok_or("no plant")?.state());
            }
            let s = cl.solver();
            grid = Grid {
                t,
                dtau: s.horizon_length(t) / settings.stages as f64,
                stages: settings.stages,
            };
            let p = problem.with_states(&x);
            // The loop's composition has the same layout as a fresh central one.
            let mut central = p.central().map_err(|e| e.to_string())?;
            let u = s.stage_vectors().to_vec();
            let mut sweep = crate::fixed_time::Sweep::new(x.len(), grid.stages);
            let mut f = vec![0.0; u.len()];
            crate::fixed_time::residual(&mut central, grid, &x, &u, &mut sweep, &mut f);
            let states = sweep.x[x.len()..].to_vec();
            earlier = Some((
                x,
                Central {
                    composition: central,
                    u,
                    states,
                    costates: Vec::new(),
                    info: NewtonInfo {
                        iterations: 0,
                        f_norm: f64::NAN,
                        converged: true,
                        gmres_iterations: 0,
                    },
                },
            ));
            p
        }
        Start::Previous { dt } => {
            let mut c = Central::solve(problem, grid, kmax)?;
            if !c.info.converged {
                return Err(format!("central Newton did not converge: {:?}", c.info));
            }
            let x0 = problem.x0();
            let mut dx = vec![0.0; x0.len()];
            c.composition
                .dynamics(grid.t, &x0, &c.u[..c.composition.dims().nw()], &mut dx);
            let x1: Vec<f64> = x0.iter().zip(&dx).map(|(x, v)| x + dt * v).collect();
            earlier = Some((x0, c));
            problem.with_states(&x1)
        }
    };
    let problem = &problem;
    let central = match &earlier {
        // From the earlier solution: Newton converges to the nearby solution.
        Some((_, e)) => Central::solve_from(problem, grid, kmax, e.u.clone())?,

        None => Central::solve(problem, grid, kmax)?,
    };
    if !central.info.converged {
        return Err(format!(
            "central Newton did not converge: {:?}",
            central.info
        ));
    }
    let mut j = Jacobi::new(problem, grid, &central.composition, kmax)?;
    if let Some((x0, e)) = &earlier {
        j.warm_start(&e.composition, x0, &e.u, &e.states)?;
    }
    let mut out = Equivalence {
        central: central.info,
        rounds: Vec::new(),
        rounds_needed: None,
    };
    let xc: Vec<f64> = central
        .states
        .iter()
        .chain(&central.costates)
        .copied()
        .collect();
    for r in 1..=max_rounds {
        let info = j.round(theta)?;
        let (u, x, lam) = j.assemble(&central.composition);
        let xd: Vec<f64> = x.into_iter().chain(lam).collect();
        let du = relative_difference(&u, &central.u);
        let dx = relative_difference(&xd, &xc);
        out.rounds.push((du, dx, info.f_max));
        if du <= tol && dx <= tol && info.converged {
            out.rounds_needed = Some(r);
            break;
        }
    }
    Ok(out)
}

/// The largest `||F||` of `central`'s conditions at the agents' assembled solution, a check
/// that does not rely on the comparison with the central Newton solution.
pub fn central_residual(central: &mut Composition, grid: Grid, x0: &[f64], u: &[f64]) -> f64 {
    let d = central.dims();
    let mut s = crate::fixed_time::Sweep::new(d.nx, grid.stages);
    let mut f = vec![0.0; d.nw() * grid.stages];
    crate::fixed_time::residual(central, grid, x0, u, &mut s, &mut f)
}
