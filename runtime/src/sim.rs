//! Plant simulation: integrates an agent's dynamics `f(t, x, u)` ([`Component::dynamics`])
//! with the plant's own parameter vector, so that model mismatch is a plant whose parameters
//! differ from the controller's (thesis §5.3.1: plant = discretised prediction model).
//!
//! - Integrators ([`Integrator`]): explicit Euler `x <- x + h f(t, x, u)` (3.43) and classical
//!   RK4, with `substeps` steps of `h = dt / substeps` per control interval `dt`; the input is
//!   held over the interval (zero-order hold).
//! - Post-step hooks, run after every substep: renormalisation of state groups given by name
//!   (the direction vector `(ox, oy)` of (3.45), a quaternion), and an optional user function.
//! - Disturbance ([`Disturbance`]): a constant bias on chosen derivatives (wind), Gaussian noise
//!   on chosen derivatives (a new sample held over each substep) and on chosen states (added
//!   once per control interval, before the hooks), from an own seeded generator (SplitMix64 and
//!   Box-Muller): identical seeds give identical trajectories.
//!
//! Architecture invariant: [`Plant::step`] does not allocate and does not panic; all scratch
//! is sized when the plant is built.

use core::fmt;

use crate::component::{Component, ComponentInfo, Kind, Point};
use crate::compose::{Suggest, closest};

/// Integration method of a [`Plant`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Integrator {
    /// Explicit Euler (3.43): `x <- x + h f(t, x, u)`.
    #[default]
    Euler,
    /// Classical fourth-order Runge-Kutta.
    Rk4,
}

/// A refused plant operation; the plant is unchanged.
#[derive(Clone, Debug, PartialEq)]
pub enum SimError {
    /// The component is not an agent (it has no dynamics).
    NotAnAgent {
        /// Component type name.
        component: &'static str,
    },
    /// A vector has the wrong length.
    Length {
        /// Which vector (`x0`, `u`, `params`, a parameter name).
        what: &'static str,
        /// Required length.
        expected: usize,
        /// Given length.
        found: usize,
    },
    /// The agent has no state of this name.
    UnknownState {
        /// The name asked for.
        name: String,
        /// The closest state name, if one is close.
        suggestion: Option<String>,
    },
    /// The agent has no parameter of this name.
    UnknownParam {
        /// The name asked for.
        name: String,
        /// The closest parameter name, if one is close.
        suggestion: Option<String>,
    },
    /// A parameter, state, noise level or bias is NaN or infinite.
    NonFinite {
        /// Which value.
        what: &'static str,
    },
    /// `substeps` is zero.
    ZeroSubsteps,
    /// The step length `dt` is not positive and finite.
    InvalidStep(f64),
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotAnAgent { component } => write!(f, "`{component}` is not an agent"),
            Self::Length {
                what,
                expected,
                found,
            } => write!(f, "`{what}` has length {found}, expected {expected}"),
            Self::UnknownState { name, suggestion } => {
                write!(f, "no state `{name}`{}", Suggest(suggestion))
            }
            Self::UnknownParam { name, suggestion } => {
                write!(f, "no parameter `{name}`{}", Suggest(suggestion))
            }
            Self::NonFinite { what } => write!(f, "`{what}` is not finite"),
            Self::ZeroSubsteps => f.write_str("substeps must be at least 1"),
            Self::InvalidStep(dt) => write!(f, "step length {dt} is not positive and finite"),
        }
    }
}

impl std::error::Error for SimError {}

/// Deterministic pseudo-random numbers: SplitMix64 (Steele, Lea, Flood 2014), standard normal
/// samples by Box-Muller. Small and reproducible across platforms; not for cryptography.
#[derive(Clone, Debug)]
pub struct Rng {
    state: u64,
    spare: Option<f64>,
}

impl Rng {
    /// A generator with this seed.
    pub fn new(seed: u64) -> Self {
        Self {
            state: seed,
            spare: None,
        }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)` (53 random bits).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Standard normal sample.
    pub fn normal(&mut self) -> f64 {
        if let Some(s) = self.spare.take() {
            return s;
        }
        // 1 - uniform lies in (0, 1]: the logarithm is finite.
        let r = (-2.0 * (1.0 - self.uniform()).ln()).sqrt();
        let (s, c) = (core::f64::consts::TAU * self.uniform()).sin_cos();
        self.spare = Some(r * s);
        r * c
    }
}

/// What a disturbance term acts on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Target {
    StateNoise,
    DerivativeNoise,
    Bias,
}

/// Disturbance of a [`Plant`], configured by state names (resolved by
/// [`Plant::with_disturbance`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Disturbance {
    seed: u64,
    terms: Vec<(String, Target, f64)>,
}

impl Disturbance {
    /// No disturbance yet; noise drawn from a generator seeded with `seed`.
    pub fn new(seed: u64) -> Self {
        Self {
            seed,
            terms: Vec::new(),
        }
    }

    /// Gaussian noise of standard deviation `sigma` added to `state` once per control
    /// interval.
    pub fn state_noise(mut self, state: &str, sigma: f64) -> Self {
        self.terms
            .push((state.to_owned(), Target::StateNoise, sigma));
        self
    }

    /// Gaussian noise of standard deviation `sigma` added to the derivative of `state`, a new
    /// sample held constant over each substep.
    pub fn derivative_noise(mut self, state: &str, sigma: f64) -> Self {
        self.terms
            .push((state.to_owned(), Target::DerivativeNoise, sigma));
        self
    }

    /// A constant `bias` added to the derivative of `state` (e.g. wind on a position).
    pub fn bias(mut self, state: &str, bias: f64) -> Self {
        self.terms.push((state.to_owned(), Target::Bias, bias));
        self
    }
}

/// A user post-step hook: called with the state after every substep.
pub type PostStepHook = Box<dyn FnMut(&mut [f64]) + Send>;

/// One agent's plant: its dynamics, parameters, state and integration settings.
pub struct Plant {
    component: Box<dyn Component>,
    info: &'static ComponentInfo,
    params: Vec<f64>,
    x: Vec<f64>,
    integrator: Integrator,
    substeps: usize,
    /// Index groups renormalised to unit length after every substep.
    normalize: Vec<Vec<usize>>,
    hook: Option<PostStepHook>,
    rng: Rng,
    /// `(index, sigma)` of state noise.
    state_noise: Vec<(usize, f64)>,
    /// `(index, sigma)` of derivative noise.
    derivative_noise: Vec<(usize, f64)>,
    /// Bias plus the held noise sample of every derivative.
    offset: Vec<f64>,
    bias: Vec<f64>,
    disturbed: bool,
    k: [Vec<f64>; 4],
    tmp: Vec<f64>,
}

impl fmt::Debug for Plant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Plant")
            .field("component", &self.info.name)
            .field("x", &self.x)
            .field("integrator", &self.integrator)
            .field("substeps", &self.substeps)
            .finish_non_exhaustive()
    }
}

fn check_finite(v: &[f64], what: &'static str) -> Result<(), SimError> {
    if v.iter().all(|e| e.is_finite()) {
        Ok(())
    } else {
        Err(SimError::NonFinite { what })
    }
}

impl Plant {
    /// A plant of the agent `component` at state `x0`, with the component's default
    /// parameters, explicit Euler, one substep, no hook and no disturbance.
    pub fn new(component: Box<dyn Component>, x0: &[f64]) -> Result<Self, SimError> {
        let info = component.info();
        if info.kind != Kind::Agent || info.sides.is_empty() {
            return Err(SimError::NotAnAgent {
                component: info.name,
            });
        }
        let nx = info.sides[0].states.len();
        if x0.len() != nx {
            return Err(SimError::Length {
                what: "x0",
                expected: nx,
                found: x0.len(),
            });
        }
        check_finite(x0, "x0")?;
        let v = || vec![0.0; nx];
        Ok(Self {
            component,
            info,
            params: info.default_params.to_vec(),
            x: x0.to_vec(),
            integrator: Integrator::Euler,
            substeps: 1,
            normalize: Vec::new(),
            hook: None,
            rng: Rng::new(0),
            state_noise: Vec::new(),
            derivative_noise: Vec::new(),
            offset: v(),
            bias: v(),
            disturbed: false,
            k: [v(), v(), v(), v()],
            tmp: v(),
        })
    }

    /// This plant with the whole parameter vector `params` (model mismatch).
    pub fn with_params(mut self, params: &[f64]) -> Result<Self, SimError> {
        if params.len() != self.params.len() {
            return Err(SimError::Length {
                what: "params",
                expected: self.params.len(),
                found: params.len(),
            });
        }
        check_finite(params, "params")?;
        self.params.copy_from_slice(params);
        Ok(self)
    }

    /// This plant with one named parameter changed.
    pub fn with_param(mut self, name: &str, values: &[f64]) -> Result<Self, SimError> {
        self.set_param(name, values)?;
        Ok(self)
    }

    /// This plant with another integrator.
    pub fn with_integrator(mut self, integrator: Integrator) -> Self {
        self.integrator = integrator;
        self
    }

    /// This plant with `substeps >= 1` integration steps per control interval.
    pub fn with_substeps(mut self, substeps: usize) -> Result<Self, SimError> {
        if substeps == 0 {
            return Err(SimError::ZeroSubsteps);
        }
        self.substeps = substeps;
        Ok(self)
    }

    /// This plant renormalising the named states to unit Euclidean length after every substep
    /// (e.g. `["ox", "oy"]`, (3.45)). A group of zero or non-finite length is left alone.
    pub fn normalize(mut self, states: &[&str]) -> Result<Self, SimError> {
        let group = states
            .iter()
            .map(|n| self.state_index(n))
            .collect::<Result<Vec<_>, _>>()?;
        self.normalize.push(group);
        Ok(self)
    }

    /// This plant with a user hook run after every substep (after the renormalisations). It
    /// must not allocate if the loop is to stay allocation-free.
    pub fn with_hook(mut self, hook: PostStepHook) -> Self {
        self.hook = Some(hook);
        self
    }

    /// This plant with the disturbance `d` (names resolved now; replaces a previous one).
    pub fn with_disturbance(mut self, d: &Disturbance) -> Result<Self, SimError> {
        let nx = self.x.len();
        let (mut sn, mut dn, mut bias) = (Vec::new(), Vec::new(), vec![0.0; nx]);
        for (name, target, value) in &d.terms {
            let k = self.state_index(name)?;
            if !value.is_finite() {
                return Err(SimError::NonFinite {
                    what: "disturbance",
                });
            }
            match target {
                Target::StateNoise => sn.push((k, *value)),
                Target::DerivativeNoise => dn.push((k, *value)),
                Target::Bias => bias[k] += value,
            }
        }
        self.disturbed = !dn.is_empty() || bias.iter().any(|&b| b != 0.0);
        self.state_noise = sn;
        self.derivative_noise = dn;
        self.bias = bias;
        self.rng = Rng::new(d.seed);
        Ok(self)
    }

    /// Index of the named state.
    pub fn state_index(&self, name: &str) -> Result<usize, SimError> {
        self.info.sides[0]
            .states
            .iter()
            .position(|&n| n == name)
            .ok_or_else(|| SimError::UnknownState {
                name: name.to_owned(),
                suggestion: closest(name, self.info.sides[0].states.iter().copied())
                    .map(str::to_owned),
            })
    }

    /// The agent's description (state and control names).
    pub fn info(&self) -> &'static ComponentInfo {
        self.info
    }

    /// The current state.
    pub fn state(&self) -> &[f64] {
        &self.x
    }

    /// Overwrites the state (length must match; NaN is allowed, e.g. to inject a fault).
    pub fn set_state(&mut self, x: &[f64]) -> Result<(), SimError> {
        if x.len() != self.x.len() {
            return Err(SimError::Length {
                what: "x",
                expected: self.x.len(),
                found: x.len(),
            });
        }
        self.x.copy_from_slice(x);
        Ok(())
    }

    /// The plant's parameter vector.
    pub fn params(&self) -> &[f64] {
        &self.params
    }

    /// Sets one named parameter of the plant (finite values of the parameter's length).
    pub fn set_param(&mut self, name: &str, values: &[f64]) -> Result<(), SimError> {
        let p = self
            .info
            .param(name)
            .ok_or_else(|| SimError::UnknownParam {
                name: name.to_owned(),
                suggestion: closest(name, self.info.params.iter().map(|p| p.name))
                    .map(str::to_owned),
            })?;
        if values.len() != p.len {
            return Err(SimError::Length {
                what: "parameter",
                expected: p.len,
                found: values.len(),
            });
        }
        check_finite(values, "parameter")?;
        self.params[p.offset..p.offset + p.len].copy_from_slice(values);
        Ok(())
    }

    /// Number of controls the plant expects.
    pub fn n_controls(&self) -> usize {
        self.info.sides[0].controls.len()
    }

    /// `out = f(t, x, u) + bias + held noise`.
    fn deriv(&self, t: f64, x: &[f64], u: &[f64], out: &mut [f64]) {
        let at = Point {
            t,
            x: [x, &[]],
            u: [u, &[]],
            p: &self.params,
        };
        self.component.dynamics(&at, out);
        if self.disturbed {
            for (o, d) in out.iter_mut().zip(&self.offset) {
                *o += d;
            }
        }
    }

    /// Advances the state from `t` to `t + dt` with the input `u` held constant, in
    /// `substeps` steps of the integrator, each followed by the post-step hooks; then the
    /// state noise (and the hooks once more). Refused without change on a wrong `u` length or
    /// a non-positive `dt`; a non-finite `u` or state is integrated as is (the controller
    /// rejects the resulting measurement). No allocation.
    pub fn step(&mut self, t: f64, u: &[f64], dt: f64) -> Result<(), SimError> {
        if u.len() != self.n_controls() {
            return Err(SimError::Length {
                what: "u",
                expected: self.n_controls(),
                found: u.len(),
            });
        }
        if !(dt.is_finite() && dt > 0.0) {
            return Err(SimError::InvalidStep(dt));
        }
        let h = dt / self.substeps as f64;
        for s in 0..self.substeps {
            let ts = t + s as f64 * h;
            if self.disturbed {
                self.offset.copy_from_slice(&self.bias);
                for &(k, sigma) in &self.derivative_noise {
                    self.offset[k] += sigma * self.rng.normal();
                }
            }
            match self.integrator {
                Integrator::Euler => self.euler(ts, u, h),
                Integrator::Rk4 => self.rk4(ts, u, h),
            }
            self.post_step();
        }
        if !self.state_noise.is_empty() {
            for &(k, sigma) in &self.state_noise {
                self.x[k] += sigma * self.rng.normal();
            }
            self.post_step();
        }
        Ok(())
    }

    fn euler(&mut self, t: f64, u: &[f64], h: f64) {
        let mut k1 = std::mem::take(&mut self.k[0]);
        self.deriv(t, &self.x, u, &mut k1);
        for (x, k) in self.x.iter_mut().zip(&k1) {
            *x += h * k;
        }
        self.k[0] = k1;
    }

    fn rk4(&mut self, t: f64, u: &[f64], h: f64) {
        // Moved out and back so that `deriv(&self)` can borrow the plant; no allocation.
        let [mut k1, mut k2, mut k3, mut k4] = std::mem::take(&mut self.k);
        let mut tmp = std::mem::take(&mut self.tmp);
        let x = &self.x;
        self.deriv(t, x, u, &mut k1);
        for i in 0..x.len() {
            tmp[i] = x[i] + 0.5 * h * k1[i];
        }
        self.deriv(t + 0.5 * h, &tmp, u, &mut k2);
        for i in 0..x.len() {
            tmp[i] = x[i] + 0.5 * h * k2[i];
        }
        self.deriv(t + 0.5 * h, &tmp, u, &mut k3);
        for i in 0..x.len() {
            tmp[i] = x[i] + h * k3[i];
        }
        self.deriv(t + h, &tmp, u, &mut k4);
        for i in 0..self.x.len() {
            self.x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        self.k = [k1, k2, k3, k4];
        self.tmp = tmp;
    }

    fn post_step(&mut self) {
        for group in &self.normalize {
            let n = group
                .iter()
                .map(|&k| self.x[k] * self.x[k])
                .sum::<f64>()
                .sqrt();
            if n > 0.0 && n.is_finite() {
                for &k in group {
                    self.x[k] /= n;
                }
            }
        }
        if let Some(hook) = &mut self.hook {
            hook(&mut self.x);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::component::{Gradient, Multipliers, ParamInfo, Side};

    /// `x' = A x + B u` with `A = [[0, 1], [-w^2, -c]]`, `B = [0, 1]`, and a unit-vector pair
    /// `(ox, oy)` rotating at rate `u`.
    struct Osc;

    static OSC: ComponentInfo = ComponentInfo {
        name: "Osc",
        doc: "",
        kind: Kind::Agent,
        sides: &[Side {
            name: "own",
            states: &["p", "v", "ox", "oy"],
            controls: &["u"],
            state_units: &[],
            control_units: &[],
        }],
        params: &[
            ParamInfo {
                name: "w",
                offset: 0,
                len: 1,
                doc: "",
            },
            ParamInfo {
                name: "c",
                offset: 1,
                len: 1,
                doc: "",
            },
        ],
        default_params: &[2.0, 0.3],
        equalities: &[],
        n_eq: 0,
        inequalities: &[],
        n_in: 0,
    };

    impl Component for Osc {
        fn info(&self) -> &'static ComponentInfo {
            &OSC
        }
        fn dynamics(&self, at: &Point<'_>, dx: &mut [f64]) {
            let (x, u, p) = (at.x[0], at.u[0], at.p);
            dx[0] = x[1];
            dx[1] = -p[0] * p[0] * x[0] - p[1] * x[1] + u[0];
            dx[2] = -x[3] * u[0];
            dx[3] = x[2] * u[0];
        }
        fn residuals(&self, _: &Point<'_>, _: &mut [f64], _: &mut [f64]) {}
        fn stage_gradient(&self, _: &Point<'_>, _: &Multipliers<'_>, _: Gradient<'_>) {}
        fn final_gradient(&self, _: &Point<'_>, _: [&mut [f64]; 2]) {}
        fn stage_cost(&self, _: &Point<'_>) -> f64 {
            0.0
        }
        fn final_cost(&self, _: &Point<'_>) -> f64 {
            0.0
        }
    }

    const X0: [f64; 4] = [1.0, -0.5, 1.0, 0.0];

    #[test]
    fn euler_step_is_x_plus_dt_f_exactly() {
        let mut plant = Plant::new(Box::new(Osc), &X0).unwrap();
        let (t, u, dt) = (0.3, [0.7], 0.05);
        let mut f = [0.0; 4];
        let at = Point {
            t,
            x: [&X0, &[]],
            u: [&u, &[]],
            p: &[2.0, 0.3],
        };
        Osc.dynamics(&at, &mut f);
        plant.step(t, &u, dt).unwrap();
        for i in 0..4 {
            assert_eq!(plant.state()[i], X0[i] + dt * f[i]);
        }
    }

    /// Exact solution of the damped oscillator with `u = 0` (underdamped), via the matrix
    /// exponential written out.
    fn exact(t: f64) -> [f64; 2] {
        let (w, c) = (2.0f64, 0.3f64);
        let s = -c / 2.0;
        let wd = (w * w - s * s).sqrt();
        let (p0, v0) = (X0[0], X0[1]);
        // p(t) = e^{s t} (A cos wd t + B sin wd t), A = p0, B = (v0 - s p0) / wd.
        let (a, b) = (p0, (v0 - s * p0) / wd);
        let (sn, cs) = (wd * t).sin_cos();
        let e = (s * t).exp();
        let p = e * (a * cs + b * sn);
        let v = s * p + e * (-a * wd * sn + b * wd * cs);
        [p, v]
    }

    fn rk4_error(steps: usize) -> f64 {
        let mut plant = Plant::new(Box::new(Osc), &X0)
            .unwrap()
            .with_integrator(Integrator::Rk4);
        let t_end = 2.0;
        let dt = t_end / steps as f64;
        for k in 0..steps {
            plant.step(k as f64 * dt, &[0.0], dt).unwrap();
        }
        let e = exact(t_end);
        (plant.state()[0] - e[0]).hypot(plant.state()[1] - e[1])
    }

    #[test]
    fn rk4_converges_with_order_four() {
        let (e1, e2, e3) = (rk4_error(20), rk4_error(40), rk4_error(80));
        for r in [e1 / e2, e2 / e3] {
            let order = r.log2();
            assert!(
                (order - 4.0).abs() < 0.2,
                "observed order {order} ({e1} {e2} {e3})"
            );
        }
    }

    #[test]
    fn substeps_equal_smaller_control_steps() {
        let mut a = Plant::new(Box::new(Osc), &X0)
            .unwrap()
            .with_substeps(4)
            .unwrap();
        let mut b = Plant::new(Box::new(Osc), &X0).unwrap();
        a.step(0.0, &[0.2], 0.1).unwrap();
        for k in 0..4 {
            b.step(k as f64 * 0.025, &[0.2], 0.025).unwrap();
        }
        for (x, y) in a.state().iter().zip(b.state()) {
            assert!((x - y).abs() < 1e-15);
        }
    }

    #[test]
    fn renormalisation_keeps_unit_direction_vector() {
        for integrator in [Integrator::Euler, Integrator::Rk4] {
            let mut plain = Plant::new(Box::new(Osc), &X0)
                .unwrap()
                .with_integrator(integrator);
            let mut normed = Plant::new(Box::new(Osc), &X0)
                .unwrap()
                .with_integrator(integrator)
                .normalize(&["ox", "oy"])
                .unwrap();
            for k in 0..200 {
                plain.step(k as f64 * 0.05, &[3.0], 0.05).unwrap();
                normed.step(k as f64 * 0.05, &[3.0], 0.05).unwrap();
                let x = normed.state();
                assert!((x[2].hypot(x[3]) - 1.0).abs() < 1e-14);
            }
            // Without it explicit Euler drifts off the unit circle.
            if integrator == Integrator::Euler {
                let x = plain.state();
                assert!(x[2].hypot(x[3]) > 1.5);
            }
        }
        assert_eq!(
            Plant::new(Box::new(Osc), &X0)
                .unwrap()
                .normalize(&["oz"])
                .err(),
            Some(SimError::UnknownState {
                name: "oz".into(),
                suggestion: Some("ox".into())
            })
        );
    }

    fn noisy(seed: u64) -> Vec<f64> {
        let d = Disturbance::new(seed)
            .state_noise("p", 0.01)
            .derivative_noise("v", 0.5)
            .bias("p", 0.2);
        let mut plant = Plant::new(Box::new(Osc), &X0)
            .unwrap()
            .with_integrator(Integrator::Rk4)
            .with_substeps(2)
            .unwrap()
            .with_disturbance(&d)
            .unwrap();
        let mut out = Vec::new();
        for k in 0..100 {
            plant.step(k as f64 * 0.01, &[0.1], 0.01).unwrap();
            out.extend_from_slice(plant.state());
        }
        out
    }

    #[test]
    fn identical_seeds_give_identical_trajectories() {
        let (a, b, c) = (noisy(7), noisy(7), noisy(8));
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert!(a.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn bias_acts_as_a_constant_derivative() {
        let x0 = [0.0, 0.0, 1.0, 0.0];
        let d = Disturbance::new(1).bias("p", 0.5);
        let mut plant = Plant::new(Box::new(Osc), &x0)
            .unwrap()
            .with_disturbance(&d)
            .unwrap();
        plant.step(0.0, &[0.0], 0.1).unwrap();
        assert_eq!(plant.state()[0], 0.05);
    }

    #[test]
    fn normal_samples_have_unit_variance() {
        let mut r = Rng::new(42);
        let n = 20_000;
        let s: Vec<f64> = (0..n).map(|_| r.normal()).collect();
        let mean = s.iter().sum::<f64>() / n as f64;
        let var = s.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(
            mean.abs() < 0.03 && (var - 1.0).abs() < 0.05,
            "{mean} {var}"
        );
    }

    #[test]
    fn model_mismatch_and_bad_input() {
        let mut a = Plant::new(Box::new(Osc), &X0).unwrap();
        let mut b = Plant::new(Box::new(Osc), &X0)
            .unwrap()
            .with_param("w", &[3.0])
            .unwrap();
        a.step(0.0, &[0.0], 0.1).unwrap();
        b.step(0.0, &[0.0], 0.1).unwrap();
        assert_ne!(a.state()[1], b.state()[1]);
        let before = a.state().to_vec();
        assert!(matches!(
            a.step(0.0, &[0.0, 1.0], 0.1),
            Err(SimError::Length { .. })
        ));
        assert_eq!(a.step(0.0, &[0.0], 0.0), Err(SimError::InvalidStep(0.0)));
        assert_eq!(a.state(), &before[..]);
        assert!(Plant::new(Box::new(Osc), &[0.0; 3]).is_err());
        assert!(Plant::new(Box::new(Osc), &[f64::NAN; 4]).is_err());
        assert!(a.set_param("w", &[f64::INFINITY]).is_err());
    }
}
