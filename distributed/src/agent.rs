//! One agent's real-time controller in a distributed run: its local problem, its own
//! continuation solver, and its published prediction.

use denmpc::local::{LocalProblem, Prediction};
use denmpc::solver::InitError;
use denmpc::{Ocp, Settings, Solver, UpdateError, UpdateInfo};

/// An agent's controller (spec: one control interval = read the neighbours' latest
/// predictions, one CMSC/GMRES update of the local problem, publish the new prediction).
/// The neighbours' predictions are written into the local problem by whoever receives them
/// ([`Agent::local_mut`], [`LocalProblem::prediction_mut`]) between steps.
pub struct Agent {
    local: LocalProblem,
    solver: Solver,
    publication: Prediction,
    /// A stage vector holding the applied control, for the model prediction of `x_0`.
    w: Vec<f64>,
    dx: Vec<f64>,
    x_next: Vec<f64>,
}

impl Agent {
    /// The controller of `local` with solver `settings`.
    pub fn new(local: LocalProblem, settings: Settings) -> Result<Self, String> {
        let d = local.dims();
        let solver = Solver::new(d, settings).map_err(|e| e.to_string())?;
        Ok(Self {
            publication: local.new_publication(settings.stages),
            w: vec![0.0; d.nw()],
            dx: vec![0.0; d.nx],
            x_next: vec![0.0; d.nx],
            local,
            solver,
        })
    }

    /// Zero-horizon initialisation at `(t0, x0)` and the first publication (stamped `t0`).
    pub fn initialize(&mut self, t0: f64, x0: &[f64]) -> Result<(), InitError> {
        self.solver.initialize(&mut self.local, t0, x0)?;
        let dtau = self.solver.horizon_length(t0) / self.solver.settings().stages as f64;
        self.local.write_prediction(
            t0,
            dtau,
            x0,
            self.solver.states(),
            self.solver.stage_vectors(),
            &mut self.publication,
        );
        Ok(())
    }

    /// One control interval at time `t` with the own measured state `x`: the update (the
    /// control to apply is then [`Agent::control`]), then the prediction of `U(t + dt)`
    /// stamped `t + dt` with `x_0 = x + dt f(x, u)` (explicit Euler of the model), where `dt`
    /// is the interval the update used. Never allocates.
    pub fn step(&mut self, t: f64, x: &[f64]) -> Result<UpdateInfo, UpdateError> {
        let info = self.solver.update(&mut self.local, t, x)?;
        let dt = info.dt;
        let nu = self.local.dims().nu;
        self.w[..nu].copy_from_slice(self.solver.control());
        self.local.dynamics(t, x, &self.w, &mut self.dx);
        for ((n, xv), v) in self.x_next.iter_mut().zip(x).zip(&self.dx) {
            *n = xv + dt * v;
        }
        let n = self.solver.settings().stages as f64;
        let dtau = self.solver.horizon_length(t + dt) / n;
        self.local.write_prediction(
            t + dt,
            dtau,
            &self.x_next,
            self.solver.states(),
            self.solver.stage_vectors(),
            &mut self.publication,
        );
        Ok(info)
    }

    /// The control to apply until the next step.
    pub fn control(&self) -> &[f64] {
        self.solver.control()
    }

    /// The latest own prediction.
    pub fn publication(&self) -> &Prediction {
        &self.publication
    }

    /// The local problem.
    pub fn local(&self) -> &LocalProblem {
        &self.local
    }

    /// The local problem, to write neighbours' predictions into.
    pub fn local_mut(&mut self) -> &mut LocalProblem {
        &mut self.local
    }

    /// The solver.
    pub fn solver(&self) -> &Solver {
        &self.solver
    }
}
