//! Hand-written components for the composition tests (what the DSL will generate), and helpers.
//!
//! - [`PointMass`]: agent, states `x, y, vx, vy`, controls `ux, uy`, tracking cost; the
//!   `limited` variant adds an agent-level speed limit `vx^2 + vy^2 - vmax^2 <= 0` handled by
//!   auxiliary variables.
//! - [`InputLimit`]: constraint `u_k^2 - u_max^2 <= 0` on `ux, uy`, with any of the three methods.
//! - [`Damping`]: constraint with the equality `ux + k vx = 0` and a final cost `kf vx^2`.
//! - [`Distance`]: coupling on `(x, y)` and `(ux, uy)` of two agents; side `j` lists its states
//!   in the order `y, x` (to exercise the gather maps). Stage cost
//!   `w_d (r^2 - d^2)^2 + w_f |p_i - p_j - o|^2 + w_u |u_i - u_j|^2`, where the `w_f` term acts on
//!   side `i` only (its `j` gradients are dropped); final cost `w_v (r^2 - d^2)^2`; soft
//!   inequality `d_min^2 - r^2 <= 0` (sigmoid).
#![allow(dead_code)] // Each test binary uses a different subset.

use denmpc::component::{
    Component, ComponentInfo, ConstraintBlock, Gradient, InequalityMethod, Kind, Multipliers,
    ParamInfo, Point, Side,
};

const fn param(name: &'static str, offset: usize, len: usize) -> ParamInfo {
    ParamInfo {
        name,
        offset,
        len,
        doc: "",
    }
}

// ---- PointMass ----------------------------------------------------------------------------

/// Parameter offsets of [`PointMass`].
pub mod pm {
    pub const M: usize = 0;
    pub const X_DES: usize = 1;
    pub const U_DES: usize = 5;
    pub const Q: usize = 7;
    pub const R: usize = 11;
    pub const QF: usize = 13;
    pub const VMAX: usize = 17;
    pub const R_NU: usize = 18;
    pub const NU_MIN: usize = 19;
}

const PM_SIDE: [Side; 1] = [Side {
    name: "own",
    states: &["x", "y", "vx", "vy"],
    controls: &["ux", "uy"],
    state_units: &[],
    control_units: &[],
}];

const PM_PARAMS: [ParamInfo; 9] = [
    param("m", pm::M, 1),
    param("x_des", pm::X_DES, 4),
    param("u_des", pm::U_DES, 2),
    param("q", pm::Q, 4),
    param("r", pm::R, 2),
    param("qf", pm::QF, 4),
    param("vmax", pm::VMAX, 1),
    param("r_nu", pm::R_NU, 1),
    param("nu_min", pm::NU_MIN, 1),
];

pub const PM_DEFAULTS: [f64; 20] = [
    2.0, // m
    1.0, -1.0, 0.0, 0.0, // x_des
    0.1, -0.2, // u_des
    1.0, 2.0, 0.5, 0.3, // q
    0.1, 0.2, // r
    3.0, 3.0, 1.0, 1.0, // qf
    2.0, 0.05, 1e-3, // vmax, r_nu, nu_min (limited variant only)
];

static PM_INFO: ComponentInfo = ComponentInfo {
    name: "PointMass",
    doc: "2D point mass",
    kind: Kind::Agent,
    sides: &PM_SIDE,
    params: &PM_PARAMS_PLAIN,
    default_params: PM_DEFAULTS.split_at(17).0,
    equalities: &[],
    n_eq: 0,
    inequalities: &[],
    n_in: 0,
};

const PM_PARAMS_PLAIN: [ParamInfo; 6] = [
    PM_PARAMS[0],
    PM_PARAMS[1],
    PM_PARAMS[2],
    PM_PARAMS[3],
    PM_PARAMS[4],
    PM_PARAMS[5],
];

static PM_LIMITED_INFO: ComponentInfo = ComponentInfo {
    name: "LimitedPointMass",
    doc: "2D point mass with a speed limit",
    kind: Kind::Agent,
    sides: &PM_SIDE,
    params: &PM_PARAMS,
    default_params: &PM_DEFAULTS,
    equalities: &[],
    n_eq: 0,
    inequalities: &[ConstraintBlock {
        name: "speed",
        offset: 0,
        len: 1,
        method: InequalityMethod::Auxiliary {
            reward: pm::R_NU,
            nu_min: pm::NU_MIN,
            adapt_reward: false,
        },
    }],
    n_in: 1,
};

/// 2D point-mass agent.
#[derive(Clone, Copy, Debug)]
pub struct PointMass {
    pub limited: bool,
}

impl PointMass {
    pub fn plain() -> Box<dyn Component> {
        Box::new(Self { limited: false })
    }
    pub fn limited() -> Box<dyn Component> {
        Box::new(Self { limited: true })
    }
}

impl Component for PointMass {
    fn info(&self) -> &'static ComponentInfo {
        if self.limited {
            &PM_LIMITED_INFO
        } else {
            &PM_INFO
        }
    }

    fn dynamics(&self, at: &Point<'_>, dx: &mut [f64]) {
        let (x, u, m) = (at.x[0], at.u[0], at.p[pm::M]);
        dx[0] = x[2];
        dx[1] = x[3];
        dx[2] = u[0] / m;
        dx[3] = u[1] / m;
    }

    fn residuals(&self, at: &Point<'_>, _ceq: &mut [f64], cin: &mut [f64]) {
        if self.limited {
            let (x, p) = (at.x[0], at.p);
            cin[0] = x[2] * x[2] + x[3] * x[3] - p[pm::VMAX] * p[pm::VMAX];
        }
    }

    fn stage_gradient(&self, at: &Point<'_>, mu: &Multipliers<'_>, out: Gradient<'_>) {
        let (x, u, p, l) = (at.x[0], at.u[0], at.p, mu.lambda);
        let [dx, _] = out.dx;
        let [du, _] = out.du;
        for k in 0..4 {
            dx[k] += 2.0 * p[pm::Q + k] * (x[k] - p[pm::X_DES + k]);
        }
        dx[2] += l[0];
        dx[3] += l[1];
        for k in 0..2 {
            du[k] += 2.0 * p[pm::R + k] * (u[k] - p[pm::U_DES + k]) + l[2 + k] / p[pm::M];
        }
        if self.limited {
            dx[2] += 2.0 * x[2] * mu.weight[0];
            dx[3] += 2.0 * x[3] * mu.weight[0];
        }
    }

    fn final_gradient(&self, at: &Point<'_>, out: [&mut [f64]; 2]) {
        let (x, p) = (at.x[0], at.p);
        let [dx, _] = out;
        for k in 0..4 {
            dx[k] += 2.0 * p[pm::QF + k] * (x[k] - p[pm::X_DES + k]);
        }
    }

    fn stage_cost(&self, at: &Point<'_>) -> f64 {
        let (x, u, p) = (at.x[0], at.u[0], at.p);
        let mut l = 0.0;
        for k in 0..4 {
            l += p[pm::Q + k] * (x[k] - p[pm::X_DES + k]).powi(2);
        }
        for k in 0..2 {
            l += p[pm::R + k] * (u[k] - p[pm::U_DES + k]).powi(2);
        }
        l
    }

    fn final_cost(&self, at: &Point<'_>) -> f64 {
        let (x, p) = (at.x[0], at.p);
        (0..4)
            .map(|k| p[pm::QF + k] * (x[k] - p[pm::X_DES + k]).powi(2))
            .sum()
    }
}

// ---- InputLimit ---------------------------------------------------------------------------

/// Which inequality method a test component uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    Barrier,
    Auxiliary,
    Sigmoid,
}

const LIMIT_SIDE: [Side; 1] = [Side {
    name: "own",
    states: &[],
    controls: &["ux", "uy"],
    state_units: &[],
    control_units: &[],
}];

macro_rules! limit_info {
    ($name:literal, $method:expr, $m1:literal, $m2:literal, $defaults:expr) => {
        ComponentInfo {
            name: $name,
            doc: "",
            kind: Kind::Constraint,
            sides: &LIMIT_SIDE,
            params: &[param("u_max", 0, 1), param($m1, 1, 1), param($m2, 2, 1)],
            default_params: &$defaults,
            equalities: &[],
            n_eq: 0,
            inequalities: &[ConstraintBlock {
                name: "limit",
                offset: 0,
                len: 2,
                method: $method,
            }],
            n_in: 2,
        }
    };
}

pub const LIMIT_BARRIER_DEFAULTS: [f64; 3] = [1.0, 0.1, 1e-2];
pub const LIMIT_AUX_DEFAULTS: [f64; 3] = [1.0, 0.05, 1e-3];
pub const LIMIT_SIGMOID_DEFAULTS: [f64; 3] = [1.0, 2.0, 8.0];

static LIMIT_BARRIER: ComponentInfo = limit_info!(
    "InputLimitBarrier",
    InequalityMethod::Barrier {
        weight: 1,
        delta: 2
    },
    "q",
    "delta",
    LIMIT_BARRIER_DEFAULTS
);
static LIMIT_AUX: ComponentInfo = limit_info!(
    "InputLimitAux",
    InequalityMethod::Auxiliary {
        reward: 1,
        nu_min: 2,
        adapt_reward: false,
    },
    "r",
    "nu_min",
    LIMIT_AUX_DEFAULTS
);
static LIMIT_SIGMOID: ComponentInfo = limit_info!(
    "InputLimitSigmoid",
    InequalityMethod::Sigmoid {
        kappa_h: 1,
        kappa_a: 2
    },
    "kappa_h",
    "kappa_a",
    LIMIT_SIGMOID_DEFAULTS
);

/// `u_k^2 - u_max^2 <= 0` on `ux, uy`.
#[derive(Clone, Copy, Debug)]
pub struct InputLimit(pub Method);

impl InputLimit {
    pub fn boxed(m: Method) -> Box<dyn Component> {
        Box::new(Self(m))
    }
}

impl Component for InputLimit {
    fn info(&self) -> &'static ComponentInfo {
        match self.0 {
            Method::Barrier => &LIMIT_BARRIER,
            Method::Auxiliary => &LIMIT_AUX,
            Method::Sigmoid => &LIMIT_SIGMOID,
        }
    }
    fn dynamics(&self, _: &Point<'_>, _: &mut [f64]) {}
    fn residuals(&self, at: &Point<'_>, _ceq: &mut [f64], cin: &mut [f64]) {
        let (u, umax) = (at.u[0], at.p[0]);
        for k in 0..2 {
            cin[k] = u[k] * u[k] - umax * umax;
        }
    }
    fn stage_gradient(&self, at: &Point<'_>, m: &Multipliers<'_>, out: Gradient<'_>) {
        let [du, _] = out.du;
        for k in 0..2 {
            du[k] += 2.0 * at.u[0][k] * m.weight[k];
        }
    }
    fn final_gradient(&self, _: &Point<'_>, _: [&mut [f64]; 2]) {}
    fn stage_cost(&self, _: &Point<'_>) -> f64 {
        0.0
    }
    fn final_cost(&self, _: &Point<'_>) -> f64 {
        0.0
    }
}

// ---- Damping ------------------------------------------------------------------------------

pub const DAMPING_DEFAULTS: [f64; 2] = [0.5, 0.7];

static DAMPING: ComponentInfo = ComponentInfo {
    name: "Damping",
    doc: "",
    kind: Kind::Constraint,
    sides: &[Side {
        name: "own",
        states: &["vx"],
        controls: &["ux"],
        state_units: &[],
        control_units: &[],
    }],
    params: &[param("k", 0, 1), param("kf", 1, 1)],
    default_params: &DAMPING_DEFAULTS,
    equalities: &[ConstraintBlock {
        name: "damp",
        offset: 0,
        len: 1,
        method: (),
    }],
    n_eq: 1,
    inequalities: &[],
    n_in: 0,
};

/// `ceq = ux + k vx`, final cost `kf vx^2`.
#[derive(Clone, Copy, Debug)]
pub struct Damping;

impl Component for Damping {
    fn info(&self) -> &'static ComponentInfo {
        &DAMPING
    }
    fn dynamics(&self, _: &Point<'_>, _: &mut [f64]) {}
    fn residuals(&self, at: &Point<'_>, ceq: &mut [f64], _cin: &mut [f64]) {
        ceq[0] = at.u[0][0] + at.p[0] * at.x[0][0];
    }
    fn stage_gradient(&self, at: &Point<'_>, m: &Multipliers<'_>, out: Gradient<'_>) {
        let [dx, _] = out.dx;
        let [du, _] = out.du;
        dx[0] += at.p[0] * m.mu[0];
        du[0] += m.mu[0];
    }
    fn final_gradient(&self, at: &Point<'_>, out: [&mut [f64]; 2]) {
        let [dx, _] = out;
        dx[0] += 2.0 * at.p[1] * at.x[0][0];
    }
    fn stage_cost(&self, _: &Point<'_>) -> f64 {
        0.0
    }
    fn final_cost(&self, at: &Point<'_>) -> f64 {
        at.p[1] * at.x[0][0] * at.x[0][0]
    }
}

// ---- Distance -----------------------------------------------------------------------------

/// Parameter offsets of [`Distance`].
pub mod dist {
    pub const D: usize = 0;
    pub const W_D: usize = 1;
    pub const W_F: usize = 2;
    pub const O: usize = 3;
    pub const W_U: usize = 5;
    pub const W_V: usize = 6;
    pub const D_MIN: usize = 7;
    pub const KAPPA_H: usize = 8;
    pub const KAPPA_A: usize = 9;
}

pub const DISTANCE_DEFAULTS: [f64; 10] = [1.5, 0.3, 0.7, 0.5, -0.25, 0.2, 0.4, 0.8, 1.0, 5.0];

static DISTANCE: ComponentInfo = ComponentInfo {
    name: "Distance",
    doc: "",
    kind: Kind::Coupling,
    sides: &[
        Side {
            name: "i",
            states: &["x", "y"],
            controls: &["ux", "uy"],
            state_units: &[],
            control_units: &[],
        },
        Side {
            name: "j",
            states: &["y", "x"],
            controls: &["ux", "uy"],
            state_units: &[],
            control_units: &[],
        },
    ],
    params: &[
        param("d", dist::D, 1),
        param("w_d", dist::W_D, 1),
        param("w_f", dist::W_F, 1),
        param("offset", dist::O, 2),
        param("w_u", dist::W_U, 1),
        param("w_v", dist::W_V, 1),
        param("d_min", dist::D_MIN, 1),
        param("kappa_h", dist::KAPPA_H, 1),
        param("kappa_a", dist::KAPPA_A, 1),
    ],
    default_params: &DISTANCE_DEFAULTS,
    equalities: &[],
    n_eq: 0,
    inequalities: &[ConstraintBlock {
        name: "min_distance",
        offset: 0,
        len: 1,
        method: InequalityMethod::Sigmoid {
            kappa_h: dist::KAPPA_H,
            kappa_a: dist::KAPPA_A,
        },
    }],
    n_in: 1,
};

/// Distance coupling (see the module documentation).
#[derive(Clone, Copy, Debug)]
pub struct Distance;

impl Distance {
    /// `(delta = p_i - p_j, r^2 - d^2)`; side `j` is stored as `[y, x]`.
    fn geometry(at: &Point<'_>) -> ([f64; 2], f64) {
        let (xi, xj, p) = (at.x[0], at.x[1], at.p);
        let delta = [xi[0] - xj[1], xi[1] - xj[0]];
        let e = delta[0] * delta[0] + delta[1] * delta[1] - p[dist::D] * p[dist::D];
        (delta, e)
    }
}

impl Component for Distance {
    fn info(&self) -> &'static ComponentInfo {
        &DISTANCE
    }
    fn dynamics(&self, _: &Point<'_>, _: &mut [f64]) {}
    fn residuals(&self, at: &Point<'_>, _ceq: &mut [f64], cin: &mut [f64]) {
        let (delta, _) = Self::geometry(at);
        let dmin = at.p[dist::D_MIN];
        cin[0] = dmin * dmin - delta[0] * delta[0] - delta[1] * delta[1];
    }
    fn stage_gradient(&self, at: &Point<'_>, m: &Multipliers<'_>, out: Gradient<'_>) {
        let p = at.p;
        let (delta, e) = Self::geometry(at);
        let [dxi, dxj] = out.dx;
        let [dui, duj] = out.du;
        for k in 0..2 {
            // Both sides: w_d (r^2 - d^2)^2 and the inequality weight.
            let g = 4.0 * p[dist::W_D] * e * delta[k] - 2.0 * delta[k] * m.weight[0];
            dxi[k] += g;
            dxj[1 - k] -= g;
            // Side i only: the follow term w_f |delta - o|^2.
            dxi[k] += 2.0 * p[dist::W_F] * (delta[k] - p[dist::O + k]);
            let gu = 2.0 * p[dist::W_U] * (at.u[0][k] - at.u[1][k]);
            dui[k] += gu;
            duj[k] -= gu;
        }
    }
    fn final_gradient(&self, at: &Point<'_>, out: [&mut [f64]; 2]) {
        let (delta, e) = Self::geometry(at);
        let [dxi, dxj] = out;
        for k in 0..2 {
            let g = 4.0 * at.p[dist::W_V] * e * delta[k];
            dxi[k] += g;
            dxj[1 - k] -= g;
        }
    }
    fn stage_cost(&self, at: &Point<'_>) -> f64 {
        let p = at.p;
        let (delta, e) = Self::geometry(at);
        let mut l = p[dist::W_D] * e * e;
        for k in 0..2 {
            l += p[dist::W_F] * (delta[k] - p[dist::O + k]).powi(2);
            l += p[dist::W_U] * (at.u[0][k] - at.u[1][k]).powi(2);
        }
        l
    }
    fn final_cost(&self, at: &Point<'_>) -> f64 {
        let (_, e) = Self::geometry(at);
        at.p[dist::W_V] * e * e
    }
}

// ---- components for error cases ------------------------------------------------------------

static NEEDS_Z: ComponentInfo = ComponentInfo {
    name: "NeedsZ",
    doc: "",
    kind: Kind::Coupling,
    sides: &[
        Side {
            name: "i",
            states: &["x"],
            controls: &[],
            state_units: &[],
            control_units: &[],
        },
        Side {
            name: "j",
            states: &["x", "z"],
            controls: &[],
            state_units: &[],
            control_units: &[],
        },
    ],
    params: &[],
    default_params: &[],
    equalities: &[],
    n_eq: 0,
    inequalities: &[],
    n_in: 0,
};

static BAD_BLOCKS: ComponentInfo = ComponentInfo {
    name: "BadBlocks",
    doc: "",
    kind: Kind::Constraint,
    sides: &LIMIT_SIDE,
    params: &[param("q", 0, 1)],
    default_params: &[1.0],
    equalities: &[],
    n_eq: 0,
    // Rows 1..3 of a 2-row residual, and a method parameter beyond the parameter vector.
    inequalities: &[ConstraintBlock {
        name: "broken",
        offset: 1,
        len: 2,
        method: InequalityMethod::Barrier {
            weight: 0,
            delta: 4,
        },
    }],
    n_in: 2,
};

/// A component with a fixed description and no behaviour, for error cases.
#[derive(Clone, Copy, Debug)]
pub struct Inert(pub &'static ComponentInfo);

impl Inert {
    pub fn needs_z() -> Box<dyn Component> {
        Box::new(Self(&NEEDS_Z))
    }
    pub fn bad_blocks() -> Box<dyn Component> {
        Box::new(Self(&BAD_BLOCKS))
    }
}

impl Component for Inert {
    fn info(&self) -> &'static ComponentInfo {
        self.0
    }
    fn dynamics(&self, _: &Point<'_>, _: &mut [f64]) {}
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

// ---- helpers ------------------------------------------------------------------------------

/// Deterministic pseudo-random numbers in `[lo, hi)` (SplitMix64), so tests need no RNG crate.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_f64(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        lo + (hi - lo) * (z >> 11) as f64 / (1u64 << 53) as f64
    }

    pub fn vec(&mut self, n: usize, lo: f64, hi: f64) -> Vec<f64> {
        (0..n).map(|_| self.next_f64(lo, hi)).collect()
    }
}

/// All outputs of the composed functions at one point, for comparisons.
#[derive(Debug, PartialEq)]
pub struct Outputs {
    pub dx: Vec<f64>,
    pub lambda_n: Vec<f64>,
    pub dhdx: Vec<f64>,
    pub residual: Vec<f64>,
    pub h: f64,
}

/// Evaluates every composed function at `(x, w, lambda)`.
pub fn outputs(c: &mut denmpc::Composition, x: &[f64], w: &[f64], lambda: &[f64]) -> Outputs {
    use denmpc::Ocp;
    let d = c.dims();
    let mut o = Outputs {
        dx: vec![0.0; d.nx],
        lambda_n: vec![0.0; d.nx],
        dhdx: vec![0.0; d.nx],
        residual: vec![0.0; d.nw()],
        h: 0.0,
    };
    c.dynamics(0.3, x, w, &mut o.dx);
    c.final_costate(0.3, x, &mut o.lambda_n);
    c.stage(0.3, x, w, None, lambda, &mut o.dhdx, &mut o.residual);
    o.h = c.hamiltonian(0.3, x, w, lambda);
    o
}
