//! Shared set-up of the solver-event and closed-loop tests: a formation of hand-written point
//! masses (runtime/tests/common) with distance couplings and input limits of all three
//! inequality methods, and an allocation-free global explicit-Euler plant.
#![allow(dead_code)] // each test binary uses a subset

use crate::common::{Distance, InputLimit, Method, PM_DEFAULTS, PointMass, dist, pm};
use denmpc::solver::{EventPolish, EventRestart, EventStart};
use denmpc::{AddOptions, Composition, Event, Handle, Ocp, Settings};

/// Parameters of a plain point mass tracking `(px, py)` at rest, with `u_des = 0`.
pub fn plain_params(px: f64, py: f64) -> Vec<f64> {
    let mut p = PM_DEFAULTS[..17].to_vec();
    p[pm::X_DES..pm::X_DES + 4].copy_from_slice(&[px, py, 0.0, 0.0]);
    p[pm::U_DES..pm::U_DES + 2].copy_from_slice(&[0.0, 0.0]);
    p
}

/// As [`plain_params`] for the speed-limited variant (auxiliary variables).
pub fn limited_params(px: f64, py: f64) -> Vec<f64> {
    let mut p = PM_DEFAULTS.to_vec();
    p[pm::X_DES..pm::X_DES + 4].copy_from_slice(&[px, py, 0.0, 0.0]);
    p[pm::U_DES..pm::U_DES + 2].copy_from_slice(&[0.0, 0.0]);
    p
}

/// Distance coupling keeping `d` apart, without the offset-following term.
pub fn distance_params(d: f64) -> Vec<f64> {
    let mut p = crate::common::DISTANCE_DEFAULTS.to_vec();
    p[dist::D] = d;
    // The quartic distance term is stiff far from d: keep it weak.
    p[dist::W_D] = 0.05;
    p[dist::W_F] = 0.0;
    p[dist::D_MIN] = 0.5 * d;
    p
}

/// Two agents `a1` (plain, barrier input limit) and `a2` (speed-limited by auxiliary
/// variables, sigmoid input limit) with a distance coupling `d12`.
pub fn pair() -> (Composition, [Handle; 2]) {
    let mut c = Composition::new();
    let a1 = c
        .add_agent(
            PointMass::plain(),
            AddOptions::named("a1").with_params(plain_params(0.0, 0.0)),
        )
        .unwrap();
    let a2 = c
        .add_agent(
            PointMass::limited(),
            AddOptions::named("a2").with_params(limited_params(1.0, 0.0)),
        )
        .unwrap();
    c.add_constraint(
        InputLimit::boxed(Method::Barrier),
        a1,
        AddOptions::named("lim1"),
    )
    .unwrap();
    c.add_constraint(
        InputLimit::boxed(Method::Sigmoid),
        a2,
        AddOptions::named("lim2"),
    )
    .unwrap();
    c.add_coupling(
        Box::new(Distance),
        a1,
        a2,
        AddOptions::named("d12").with_params(distance_params(1.0)),
    )
    .unwrap();
    (c, [a1, a2])
}

/// The events adding agent `a3` (speed-limited, auxiliary input limit) with couplings to
/// `a1` and `a2`.
pub fn add_third() -> Vec<Event> {
    vec![
        Event::AddAgent {
            component: PointMass::limited(),
            options: AddOptions::named("a3").with_params(limited_params(0.5, 0.8)),
        },
        Event::AddConstraint {
            component: InputLimit::boxed(Method::Auxiliary),
            agent: "a3".into(),
            options: AddOptions::named("lim3"),
        },
        Event::AddCoupling {
            component: Box::new(Distance),
            i: "a3".into(),
            j: "a1".into(),
            options: AddOptions::named("d31").with_params(distance_params(1.0)),
        },
        Event::AddCoupling {
            component: Box::new(Distance),
            i: "a2".into(),
            j: "a3".into(),
            options: AddOptions::named("d23").with_params(distance_params(1.0)),
        },
    ]
}

/// Solver settings of these tests (pose-tracking-like, zeta dt = 0.1).
pub fn settings() -> Settings {
    Settings {
        zeta: 10.0,
        alpha: 1.0,
        horizon: 1.0,
        stages: 10,
        kmax: 10,
        rtol: 1e-8,
        dt: 0.01,
        // The warm start these tests examine: the zero-horizon copy, no polish, never a
        // restart (the thesis's rule; the defaults add the horizon start, the polish and the
        // fallback restart, which the tests that examine them set).
        event_start: EventStart::ZeroHorizon,
        event_polish: EventPolish::OFF,
        event_restart: EventRestart::Never,
        ..Settings::default()
    }
}

/// Explicit-Euler plant of the whole composition, allocation-free between [`GlobalPlant::resize`].
pub struct GlobalPlant {
    w: Vec<f64>,
    dx: Vec<f64>,
}

impl GlobalPlant {
    pub fn new(c: &Composition) -> Self {
        let d = c.dims();
        Self {
            w: vec![0.0; d.nw()],
            dx: vec![0.0; d.nx],
        }
    }
    pub fn resize(&mut self, c: &Composition) {
        *self = Self::new(c);
    }
    pub fn step(&mut self, c: &mut Composition, t: f64, x: &mut [f64], u: &[f64], dt: f64) {
        self.w[..u.len()].copy_from_slice(u);
        c.dynamics(t, x, &self.w, &mut self.dx);
        for (xi, di) in x.iter_mut().zip(&self.dx) {
            *xi += dt * di;
        }
    }
}
