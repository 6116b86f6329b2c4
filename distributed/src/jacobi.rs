//! The exchange of predictions at one frozen time, in one process: every agent solves its
//! local problem exactly ([`crate::fixed_time::Newton`]), publishes its prediction, and reads
//! its neighbours' (by direct copy, no network), round after round (a Jacobi iteration).
//! Compared with the central solution of the same problem, it shows that the fixed point of
//! the exchange is the central solution and how many rounds reach it.
//!
//! A round is a fixed-point map `p -> G(p)` on the stacked predictions `p` (every agent's
//! published states, controls and owned multipliers): the receivers hold `p`, every agent
//! solves, and `G(p)` is what they would publish. Plain Jacobi takes `p_{k+1} = G(p_k)`;
//! [`Exchange::Relaxed`] blends at the receivers; [`Exchange::Anderson`] extrapolates from the
//! last few rounds (Anderson acceleration, below).

use std::collections::VecDeque;
use std::fmt;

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
    /// Anderson history of its publications ([`Exchange::Anderson`]).
    history: History,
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

/// How the predictions of one round become the predictions the next round reads.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Exchange {
    /// Every receiver blends the new prediction with the one it held
    /// ([`Prediction::receive_relaxed`]; [`Relaxation::NONE`]: plain Jacobi).
    Relaxed(Relaxation),
    /// Every sender publishes an Anderson-accelerated prediction instead of its raw solution;
    /// the receivers take it as it is.
    Anderson(Anderson),
    /// Gauss-Seidel: the agents solve one after another in their join order, each reading
    /// the newest predictions (of this round for the agents before it), blended as in
    /// [`Exchange::Relaxed`]. Over a network a round is a chain of `n` solves and messages
    /// instead of one parallel step.
    Sequential(Relaxation),
}

impl From<Relaxation> for Exchange {
    fn from(theta: Relaxation) -> Self {
        Self::Relaxed(theta)
    }
}

impl fmt::Display for Exchange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Relaxed(t) if *t == Relaxation::NONE => write!(f, "plain"),
            Self::Relaxed(t) => write!(f, "relaxed {}, {}", t.states, t.multipliers),
            Self::Sequential(t) if *t == Relaxation::NONE => write!(f, "Gauss-Seidel"),
            Self::Sequential(t) => {
                write!(f, "Gauss-Seidel, relaxed {}, {}", t.states, t.multipliers)
            }
            Self::Anderson(a) => {
                let scope = match a.scope {
                    AndersonScope::PerAgent => "per agent",
                    AndersonScope::Global => "global",
                };
                write!(f, "Anderson {scope}, m {}", a.memory)?;
                if a.mixing != Relaxation::NONE {
                    write!(f, ", mixing {}, {}", a.mixing.states, a.mixing.multipliers)?;
                }
                Ok(())
            }
        }
    }
}

/// Anderson acceleration (type II) of the exchange's fixed-point map `p -> G(p)`.
///
/// With the residual `f_k = G(p_k) - p_k` and the differences of the last `memory` rounds,
/// `dF_i = f_{i+1} - f_i` and `dP_i = p_{i+1} - p_i`, the next prediction is
/// `p_{k+1} = p_k - dP gamma + B (f_k - dF gamma)` with `gamma` minimising
/// `||f_k - dF gamma||`: the combination of the recent rounds whose linearised residual is
/// smallest (on a linear map, a Krylov method over the rounds), followed by a step of the
/// mixing `B` (diagonal: `mixing.states` on states and controls, `mixing.multipliers` on
/// multipliers; [`Relaxation::NONE`]: `p_{k+1} = G(p_k) - dG gamma`). With a mixing below 1
/// it accelerates the relaxed exchange (the remedy where the plain one diverges). `gamma`
/// solves the normal equations `(dF^T dF) gamma = dF^T f_k`, a `memory x memory` system.
///
/// Over a network: [`AndersonScope::PerAgent`] runs it on every sender's own part of `p`
/// with its own history and needs nothing beyond the plain exchange;
/// [`AndersonScope::Global`] sums the agents' Gram matrices `dF_j^T dF_j` and vectors
/// `dF_j^T f_j` (an all-reduce of `memory (memory + 1)` numbers per round) and every agent
/// applies the same `gamma`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Anderson {
    /// Rounds of history kept (the columns of `dF`, `dP`).
    pub memory: usize,
    /// Whose residuals the least-squares problem spans.
    pub scope: AndersonScope,
    /// Safeguard: when `||f_k|| > restart ||f_{k-1}||` the history is dropped and the round
    /// takes the mixing step `p_k + B f_k` alone.
    pub restart: f64,
    /// The mixing `B`.
    pub mixing: Relaxation,
}

impl Anderson {
    /// Per-agent Anderson of memory `memory`, no mixing, restarted when the residual grows.
    pub const fn per_agent(memory: usize) -> Self {
        Self {
            memory,
            scope: AndersonScope::PerAgent,
            restart: 1.0,
            mixing: Relaxation::NONE,
        }
    }

    /// Global Anderson of memory `memory`, no mixing, restarted when the residual grows.
    pub const fn global(memory: usize) -> Self {
        Self {
            memory,
            scope: AndersonScope::Global,
            restart: 1.0,
            mixing: Relaxation::NONE,
        }
    }

    /// The same with mixing `mixing`.
    pub const fn mixed(self, mixing: Relaxation) -> Self {
        Self { mixing, ..self }
    }
}

/// Which residuals one Anderson least-squares problem spans.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AndersonScope {
    /// Every agent its own prediction.
    PerAgent,
    /// The stacked predictions of all agents.
    Global,
}

/// One sender's Anderson history over its publication vector (states, controls, then
/// multipliers, in the publication's order).
#[derive(Clone, Debug, Default)]
struct History {
    /// `p_k`: what the receivers hold of this sender (empty before its first publication).
    sent: Vec<f64>,
    /// Entries of `sent` that are states and controls (the multipliers follow).
    states: usize,
    /// `f_k` of this round, `p` and `f` of the previous one.
    f: Vec<f64>,
    p_prev: Vec<f64>,
    f_prev: Vec<f64>,
    /// Whether `p_prev`, `f_prev` hold a round.
    has_prev: bool,
    /// Columns `dF_i`, `dP_i`, oldest first.
    df: VecDeque<Vec<f64>>,
    dp: VecDeque<Vec<f64>>,
}

impl History {
    /// Takes `f_k = G(p_k) - p_k` from the publication `G(p_k)`; false if there is no `p_k`
    /// yet (the first publication is sent as it is).
    fn observe(&mut self, publication: &Prediction) -> bool {
        let parts = [
            publication.states(),
            publication.controls(),
            publication.multipliers(),
        ];
        let len: usize = parts.iter().map(|v| v.len()).sum();
        if self.sent.len() != len {
            self.sent_as(publication);
            return false;
        }
        self.f.clear();
        for v in parts {
            self.f.extend_from_slice(v);
        }
        for (f, p) in self.f.iter_mut().zip(&self.sent) {
            *f -= p;
        }
        true
    }

    /// Records `publication` as what the receivers hold (a first publication, a warm start).
    fn sent_as(&mut self, publication: &Prediction) {
        self.sent.clear();
        self.sent.extend_from_slice(publication.states());
        self.sent.extend_from_slice(publication.controls());
        self.states = self.sent.len();
        self.sent.extend_from_slice(publication.multipliers());
        self.has_prev = false;
        self.restart();
    }

    /// `||f_k||^2`, `||f_{k-1}||^2` (infinite without a previous round).
    fn residuals(&self) -> (f64, f64) {
        let now = dot(&self.f, &self.f);
        let before = if self.has_prev {
            dot(&self.f_prev, &self.f_prev)
        } else {
            f64::INFINITY
        };
        (now, before)
    }

    /// Appends this round's differences, dropping the oldest beyond `memory`.
    fn push(&mut self, memory: usize) {
        if !self.has_prev || memory == 0 {
            return;
        }
        let (mut df, mut dp) = if self.df.len() >= memory {
            (
                self.df.pop_front().unwrap_or_default(),
                self.dp.pop_front().unwrap_or_default(),
            )
        } else {
            (Vec::new(), Vec::new())
        };
        df.clear();
        df.extend(self.f.iter().zip(&self.f_prev).map(|(a, b)| a - b));
        dp.clear();
        dp.extend(self.sent.iter().zip(&self.p_prev).map(|(a, b)| a - b));
        self.df.push_back(df);
        self.dp.push_back(dp);
    }

    fn restart(&mut self) {
        self.df.clear();
        self.dp.clear();
    }

    /// Adds `dF^T dF` to `gram` and `dF^T f` to `rhs` (`columns` each, row-major).
    fn accumulate(&self, gram: &mut [f64], rhs: &mut [f64]) {
        let m = self.df.len();
        for a in 0..m {
            rhs[a] += dot(&self.df[a], &self.f);
            for b in 0..m {
                gram[a * m + b] += dot(&self.df[a], &self.df[b]);
            }
        }
    }

    /// Publishes `p_{k+1} = p_k - dP gamma + B (f_k - dF gamma)` (`gamma` empty: the mixing
    /// step alone) and moves this round into the previous one.
    fn step(&mut self, gamma: &[f64], mixing: Relaxation, publication: &mut Prediction) {
        self.p_prev.clone_from(&self.sent);
        self.f_prev.clone_from(&self.f);
        for (k, f) in self.f.iter_mut().enumerate() {
            for (c, &w) in self.df.iter().zip(gamma) {
                *f -= w * c[k];
            }
        }
        for (k, p) in self.sent.iter_mut().enumerate() {
            for (c, &w) in self.dp.iter().zip(gamma) {
                *p -= w * c[k];
            }
            let b = if k < self.states {
                mixing.states
            } else {
                mixing.multipliers
            };
            *p += b * self.f[k];
        }
        let (stamp, dtau) = (publication.stamp(), publication.dtau());
        let (x, u, m) = publication.buffers_mut();
        let (sx, rest) = self.sent.split_at(x.len());
        let (su, sm) = rest.split_at(u.len());
        x.copy_from_slice(sx);
        u.copy_from_slice(su);
        m.copy_from_slice(sm);
        publication.commit(stamp, dtau);
        self.has_prev = true;
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(p, q)| p * q).sum()
}

/// Solves the Anderson normal equations `gram gamma = rhs` (`m x m`, symmetric positive
/// semi-definite) by Cholesky with a small Tikhonov term (nearly parallel columns are common
/// once the exchange has converged in some directions); `None` if it is singular anyway.
fn solve_gram(gram: &mut [f64], rhs: &mut [f64]) -> Option<()> {
    let m = rhs.len();
    let trace: f64 = (0..m).map(|a| gram[a * m + a]).sum();
    if !(trace.is_finite() && trace > 0.0) {
        return None;
    }
    let reg = 1e-12 * trace;
    for a in 0..m {
        gram[a * m + a] += reg;
    }
    // In place: the lower triangle becomes L with gram = L L^T.
    for j in 0..m {
        let mut d = gram[j * m + j];
        for k in 0..j {
            d -= gram[j * m + k] * gram[j * m + k];
        }
        if d.is_nan() || d <= 0.0 {
            return None;
        }
        let d = d.sqrt();
        gram[j * m + j] = d;
        for i in j + 1..m {
            let mut v = gram[i * m + j];
            for k in 0..j {
                v -= gram[i * m + k] * gram[j * m + k];
            }
            gram[i * m + j] = v / d;
        }
    }
    for i in 0..m {
        let mut v = rhs[i];
        for k in 0..i {
            v -= gram[i * m + k] * rhs[k];
        }
        rhs[i] = v / gram[i * m + i];
    }
    for i in (0..m).rev() {
        let mut v = rhs[i];
        for k in i + 1..m {
            v -= gram[k * m + i] * rhs[k];
        }
        rhs[i] = v / gram[i * m + i];
    }
    rhs.iter().all(|v| v.is_finite()).then_some(())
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
                history: History::default(),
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
            m.history.sent_as(&m.publication);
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

    /// Where member `k`'s controls sit in a central stage vector (its entries of `w`, in its
    /// local order).
    pub fn central_controls(&self, k: usize) -> &[usize] {
        &self.members[k].central_w
    }

    /// The local problem of member `k`.
    pub fn local(&self, k: usize) -> &LocalProblem {
        &self.members[k].local
    }

    /// One round: every agent solves its local problem with the predictions it holds, then
    /// every agent takes its neighbours' new predictions as `exchange` says (a
    /// [`Relaxation`]: blended at the receivers, [`Relaxation::NONE`]: plain Jacobi).
    pub fn round(&mut self, exchange: impl Into<Exchange>) -> Result<RoundInfo, String> {
        let exchange = exchange.into();
        let theta = match exchange {
            Exchange::Relaxed(theta) | Exchange::Sequential(theta) => theta,
            Exchange::Anderson(_) => Relaxation::NONE,
        };
        let mut info = RoundInfo {
            f_max: 0.0,
            converged: true,
            newton_steps: 0,
        };
        for k in 0..self.members.len() {
            self.solve_member(k, &mut info)?;
            if matches!(exchange, Exchange::Sequential(_)) {
                self.deliver(Some(k), theta)?;
            }
        }
        match exchange {
            Exchange::Anderson(a) => self.accelerate(a),
            Exchange::Sequential(_) => return Ok(info),
            Exchange::Relaxed(_) => {}
        }
        self.deliver(None, theta)?;
        Ok(info)
    }

    /// Member `k` solves its local problem with the predictions it holds and writes its
    /// publication.
    fn solve_member(&mut self, k: usize, info: &mut RoundInfo) -> Result<(), String> {
        let grid = self.grid;
        let m = &mut self.members[k];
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
        Ok(())
    }

    /// Every member takes the publications of its neighbours (only member `from`'s if
    /// given), blended by `theta`.
    fn deliver(&mut self, from: Option<usize>, theta: Relaxation) -> Result<(), String> {
        let publications: Vec<Option<Prediction>> = (0..self.members.len())
            .map(|j| (from.is_none_or(|f| f == j)).then(|| self.members[j].publication.clone()))
            .collect();
        for m in &mut self.members {
            for (k, &j) in m.neighbours.iter().enumerate() {
                let Some(p) = publications.get(j).ok_or("unknown neighbour")? else {
                    continue;
                };
                let name = m.local.name().to_owned();
                let held = m.local.prediction_at_mut(k).ok_or("neighbour vanished")?;
                held.receive_relaxed(p, theta)
                    .map_err(|e| format!("{name} from {}: {e}", self.names[j]))?;
            }
        }
        Ok(())
    }

    /// Replaces every publication `G(p_k)` by its Anderson step ([`Anderson`]).
    fn accelerate(&mut self, a: Anderson) {
        let memory = a.memory;
        let mut observed = Vec::with_capacity(self.members.len());
        for m in &mut self.members {
            observed.push(m.history.observe(&m.publication));
        }
        let mut gram = Vec::new();
        let mut rhs = Vec::new();
        match a.scope {
            AndersonScope::PerAgent => {
                for (m, &seen) in self.members.iter_mut().zip(&observed) {
                    if !seen {
                        continue;
                    }
                    let h = &mut m.history;
                    let (now, before) = h.residuals();
                    if now > a.restart * a.restart * before {
                        h.restart();
                    } else {
                        h.push(memory);
                    }
                    let k = h.df.len();
                    gram.clear();
                    gram.resize(k * k, 0.0);
                    rhs.clear();
                    rhs.resize(k, 0.0);
                    h.accumulate(&mut gram, &mut rhs);
                    if solve_gram(&mut gram, &mut rhs).is_none() {
                        rhs.clear();
                    }
                    h.step(&rhs, a.mixing, &mut m.publication);
                }
            }
            AndersonScope::Global => {
                // Every member observes or none does (one cold start or one warm start).
                if !observed.iter().all(|&o| o) {
                    return;
                }
                let (now, before) = self
                    .members
                    .iter()
                    .map(|m| m.history.residuals())
                    .fold((0.0, 0.0), |(a, b), (c, d)| (a + c, b + d));
                let restart = now > a.restart * a.restart * before;
                for m in &mut self.members {
                    if restart {
                        m.history.restart();
                    } else {
                        m.history.push(memory);
                    }
                }
                let k = self.members.first().map_or(0, |m| m.history.df.len());
                gram.resize(k * k, 0.0);
                rhs.resize(k, 0.0);
                for m in &self.members {
                    m.history.accumulate(&mut gram, &mut rhs);
                }
                if solve_gram(&mut gram, &mut rhs).is_none() {
                    rhs.clear();
                }
                for m in &mut self.members {
                    m.history.step(&rhs, a.mixing, &mut m.publication);
                }
            }
        }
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
    /// `||F||` of the central conditions at the agents' assembled `U` of the last round (a
    /// check that does not rely on the reference solution: is that point a central
    /// solution at all?).
    pub central_f_last: f64,
    /// Relative difference in `U` between the reference the rounds were compared with and
    /// the central Newton solution from the start (0 for [`Reference::Start`]).
    pub reference_gap: f64,
}

/// Which central solution the rounds are compared with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reference {
    /// The central Newton solution from the start (cold: continuation; otherwise from the
    /// start's `U`).
    Start,
    /// The central Newton solution from the agents' point after all rounds: where the
    /// exchange went, if that is a central solution too (a problem with several solutions).
    /// Every round is run; the rounds are counted afterwards.
    Limit,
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

/// The central solution of `problem` at `grid` (cold) and `problem` with its plants advanced
/// by `dt` with that solution's first controls (explicit Euler): the two ends of one interval
/// of [`Start::Previous`].
pub fn advanced(
    problem: &Problem,
    grid: Grid,
    kmax: usize,
    dt: f64,
) -> Result<(Problem, Central), String> {
    let mut c = Central::solve(problem, grid, kmax)?;
    if !c.info.converged {
        return Err(format!("central Newton did not converge: {:?}", c.info));
    }
    let x0 = problem.x0();
    let mut dx = vec![0.0; x0.len()];
    c.composition
        .dynamics(grid.t, &x0, &c.u[..c.composition.dims().nw()], &mut dx);
    let x1: Vec<f64> = x0.iter().zip(&dx).map(|(x, v)| x + dt * v).collect();
    Ok((problem.with_states(&x1), c))
}

/// The frozen problem of [`Start::Running`]: `problem` with its plants where the real-time
/// central closed loop under `settings` left them after `seconds`, the grid of the loop's
/// solver then, the measured states, and the solver's `U` and `X` as a [`Central`] (not
/// Newton-solved: `info` reports 0 iterations).
pub fn running(
    problem: &Problem,
    seconds: f64,
    settings: Settings,
) -> Result<(Problem, Grid, Vec<f64>, Central), String> {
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
    let grid = Grid {
        t,
        dtau: s.horizon_length(t) / settings.stages as f64,
        stages: settings.stages,
    };
    let p = problem.with_states(&x);
    // The loop's composition has the same layout as a fresh central one.
    let mut central = p.central().map_err(|e| e.to_string())?;
    let u = s.stage_vectors().to_vec();
    let states = crate::fixed_time::states(&mut central, grid, &x, &u);
    let c = Central {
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
    };
    Ok((p, grid, x, c))
}

/// Runs up to `max_rounds` rounds of [`Jacobi`] with `exchange` (e.g. a [`Relaxation`]) at
/// `grid` and compares every round with the central solution; stops after the first round
/// within `tol` in both `U` and `X`.
pub fn equivalence(
    problem: &Problem,
    grid: Grid,
    start: Start,
    exchange: impl Into<Exchange>,
    tol: f64,
    max_rounds: usize,
    kmax: usize,
) -> Result<Equivalence, String> {
    equivalence_to(
        problem,
        grid,
        start,
        exchange.into(),
        tol,
        max_rounds,
        kmax,
        Reference::Start,
    )
}

/// [`equivalence`] compared with the central solution `reference` says.
#[allow(clippy::too_many_arguments)]
pub fn equivalence_to(
    problem: &Problem,
    grid: Grid,
    start: Start,
    exchange: Exchange,
    tol: f64,
    max_rounds: usize,
    kmax: usize,
    reference: Reference,
) -> Result<Equivalence, String> {
    let mut earlier = None;
    let mut grid = grid;
    let problem = match start {
        Start::Cold => problem.clone(),
        Start::Running { seconds, settings } => {
            let (p, g, x, c) = running(problem, seconds, settings)?;
            grid = g;
            earlier = Some((x, c));
            p
        }
        Start::Previous { dt } => {
            let (advanced, c) = advanced(problem, grid, kmax, dt)?;
            earlier = Some((problem.x0(), c));
            advanced
        }
    };
    let problem = &problem;
    let mut central = match &earlier {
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
        central_f_last: f64::NAN,
        reference_gap: 0.0,
    };
    // Per round: assembled U, states and costates, whether every local solve converged.
    let mut points = Vec::new();
    for _ in 1..=max_rounds {
        let info = j.round(exchange)?;
        let (u, x, lam) = j.assemble(&central.composition);
        let xd: Vec<f64> = x.into_iter().chain(lam).collect();
        points.push((u, xd, info));
        if reference == Reference::Start {
            let (u, xd, info) = &points[points.len() - 1];
            if compare(&mut out, &central, u, xd, info, tol) {
                break;
            }
        }
    }
    let x0 = problem.x0();
    if let Some((u, _, _)) = points.last() {
        out.central_f_last = central_residual(&mut central.composition, grid, &x0, u);
    }
    if reference == Reference::Limit {
        let Some((last, _, _)) = points.last() else {
            return Ok(out);
        };
        let limit = Central::solve_from(problem, grid, kmax, last.clone())?;
        if !limit.info.converged {
            return Err(format!(
                "central Newton from the exchange's last point did not converge: {:?}",
                limit.info
            ));
        }
        out.reference_gap = relative_difference(&limit.u, &central.u);
        for (u, xd, info) in &points {
            if compare(&mut out, &limit, u, xd, info, tol) {
                break;
            }
        }
    }
    Ok(out)
}

/// Appends one round's differences to `reference` to `out`; true (and `rounds_needed` set) if
/// it is within `tol`.
fn compare(
    out: &mut Equivalence,
    reference: &Central,
    u: &[f64],
    xd: &[f64],
    info: &RoundInfo,
    tol: f64,
) -> bool {
    let xc: Vec<f64> = reference
        .states
        .iter()
        .chain(&reference.costates)
        .copied()
        .collect();
    let du = relative_difference(u, &reference.u);
    let dx = relative_difference(xd, &xc);
    out.rounds.push((du, dx, info.f_max));
    let done = du <= tol && dx <= tol && info.converged;
    if done {
        out.rounds_needed = Some(out.rounds.len());
    }
    done
}

/// The largest `||F||` of `central`'s conditions at the agents' assembled solution, a check
/// that does not rely on the comparison with the central Newton solution.
pub fn central_residual(central: &mut Composition, grid: Grid, x0: &[f64], u: &[f64]) -> f64 {
    let d = central.dims();
    let mut s = crate::fixed_time::Sweep::new(d.nx, grid.stages);
    let mut f = vec![0.0; d.nw() * grid.stages];
    crate::fixed_time::residual(central, grid, x0, u, &mut s, &mut f)
}
