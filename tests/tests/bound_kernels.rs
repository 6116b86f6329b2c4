//! The bound kernels the DSL generates (`Component::stage_bound` and siblings, which read and
//! write the composition's global buffers at offsets resolved once per relayout) give the
//! same numbers as the per-call slice interface (`Component::stage_gradient` and siblings
//! behind the composition's generic loop): every component of `problems/` on agents of every
//! model, including sides whose names are scattered over their agent's layout, and after
//! removing a component (which moves every offset).

use denmpc::component::{
    Binding, Component, ComponentInfo, Gradient, Multipliers, Point, StageArgs,
};
use denmpc::{AddOptions, Composition, Handle, Ocp};
use denmpc_problems::models::*;
use denmpc_problems::terms::*;

mod support;
use support::{Rng, assert_close};

/// The two sides compared (bound kernels vs the slice interface; they agree up to
/// summation order: the generic path adds consecutive sides' gradients in place, the bound
/// kernels through local arrays).
const NAMES: [&str; 2] = ["bound", "generic"];
const RTOL: f64 = 1e-12;

denmpc_macros::agent! {
    /// A hover model whose states and controls are declared in a scrambled order, so that
    /// every constraint and coupling on it gathers and scatters non-consecutive entries.
    pub struct Scrambled {
        state oy, vz, z, ox, y, vx, x, vy, wyaw;
        control uw, ux, uz, uy;
        param a = -0.5, b = 1.5, weight_x = [1; 9], x_des = [0; 9];
        dynamics {
            oy = wyaw * ox,
            vz = a * vz + b * uz,
            z = vz,
            ox = -wyaw * oy,
            y = vy,
            vx = a * vx + b * ux,
            x = vx,
            vy = a * vy + b * uy,
            wyaw = a * wyaw + b * uw,
        }
        stage_cost = quad(states - x_des, weight_x) + dot(controls, controls);
        final_cost = 0.5 * quad(states - x_des, weight_x);
    }
}

/// Forwards only the per-call slice interface, hiding the bound kernels: the composition then
/// takes its generic path for this component.
struct Generic(Box<dyn Component>);

impl Component for Generic {
    fn info(&self) -> &'static ComponentInfo {
        self.0.info()
    }
    fn dynamics(&self, at: &Point<'_>, dx: &mut [f64]) {
        self.0.dynamics(at, dx)
    }
    fn residuals(&self, at: &Point<'_>, ceq: &mut [f64], cin: &mut [f64]) {
        self.0.residuals(at, ceq, cin)
    }
    fn stage_gradient(&self, at: &Point<'_>, m: &Multipliers<'_>, out: Gradient<'_>) {
        self.0.stage_gradient(at, m, out)
    }
    fn final_gradient(&self, at: &Point<'_>, out: [&mut [f64]; 2]) {
        self.0.final_gradient(at, out)
    }
    fn stage_cost(&self, at: &Point<'_>) -> f64 {
        self.0.stage_cost(at)
    }
    fn final_cost(&self, at: &Point<'_>) -> f64 {
        self.0.final_cost(at)
    }
}

type Make = fn() -> Box<dyn Component>;

fn b<C: Component + Default + 'static>() -> Box<dyn Component> {
    Box::new(C::default())
}

/// Agents (name, type), constraints (type, agent) and couplings (type, i, j) covering every
/// component of `problems/`; every constraint or coupling on `s` reads scattered entries.
const AGENTS: [(&str, Make); 7] = [
    ("pe", b::<PhysicalEuler>),
    ("pq", b::<PhysicalQuat>),
    ("hmy", b::<Hmy>),
    ("rhmy", b::<Rhmy>),
    ("rhmdv", b::<Rhmdv>),
    ("hmdv", b::<Hmdv>),
    ("s", b::<Scrambled>),
];
const CONSTRAINTS: [(Make, &str); 13] = [
    (b::<InputLimitsBarrier>, "hmdv"),
    (b::<InputLimitsAuxiliary>, "rhmy"),
    (b::<InputLimitsSigmoid>, "hmy"),
    (b::<InputLimitsAuxiliary>, "s"),
    (b::<InputLimitsBarrier>, "s"),
    (b::<ObstacleAvoidance>, "pe"),
    (b::<ObstacleAvoidance>, "s"),
    (b::<MinDistance>, "rhmdv"),
    (b::<MaxDistance>, "s"),
    (b::<SensorCone>, "s"),
    (b::<EndEffectorTracking>, "hmdv"),
    (b::<EndEffectorTracking>, "s"),
    (b::<HeadingToObject>, "s"),
];
const COUPLINGS: [(Make, &str, &str); 8] = [
    (b::<FormationDistance>, "pq", "rhmy"),
    (b::<CollisionAvoidancePair>, "s", "hmy"),
    (b::<CameraFacing>, "rhmdv", "s"),
    (b::<CameraFacing>, "hmdv", "rhmdv"),
    (b::<SensorConePair>, "s", "pe"),
    (b::<MinDistancePair>, "hmdv", "s"),
    (b::<MaxDistancePair>, "rhmy", "pe"),
    (b::<FormationDistance>, "s", "hmdv"),
];

/// The test composition, with each component's bound kernels used or hidden.
fn compose(bound: bool) -> (Composition, Vec<Handle>) {
    let wrap = |c: Box<dyn Component>| -> Box<dyn Component> {
        if bound { c } else { Box::new(Generic(c)) }
    };
    let mut c = Composition::new();
    let mut handles = Vec::new();
    for (name, make) in AGENTS {
        handles.push(c.add_agent(wrap(make()), AddOptions::named(name)).unwrap());
    }
    for (make, on) in CONSTRAINTS {
        let a = c.handle(on).unwrap();
        handles.push(
            c.add_constraint(wrap(make()), a, AddOptions::default())
                .unwrap(),
        );
    }
    for (make, i, j) in COUPLINGS {
        let (i, j) = (c.handle(i).unwrap(), c.handle(j).unwrap());
        handles.push(
            c.add_coupling(wrap(make()), i, j, AddOptions::default())
                .unwrap(),
        );
    }
    (c, handles)
}

fn agree_at_random_points(bound: &mut Composition, generic: &mut Composition, seed: u64) {
    let d = bound.dims();
    assert_eq!(d, generic.dims(), "same layout");
    let mut rng = Rng(seed);
    for _ in 0..100 {
        let t = rng.next();
        let x = rng.vec(d.nx);
        let mut w = rng.vec(d.nw());
        for v in &mut w[d.nu + d.neq..] {
            *v = v.abs() + 0.1;
        }
        let lam = rng.vec(d.nx);
        let (mut a, mut b) = (vec![7.0; d.nx], vec![-7.0; d.nx]);
        bound.dynamics(t, &x, &w, &mut a);
        generic.dynamics(t, &x, &w, &mut b);
        assert_close("dynamics", NAMES, RTOL, &a, &b);
        bound.final_costate(t, &x, &mut a);
        generic.final_costate(t, &x, &mut b);
        assert_close("final_costate", NAMES, RTOL, &a, &b);
        let (mut ra, mut rb) = (vec![7.0; d.nw()], vec![-7.0; d.nw()]);
        bound.stage(t, &x, &w, None, &lam, &mut a, &mut ra);
        generic.stage(t, &x, &w, None, &lam, &mut b, &mut rb);
        assert!(a.iter().chain(&ra).all(|v| v.is_finite()), "finite stage");
        assert_close("stage dH/dx", NAMES, RTOL, &a, &b);
        assert_close("stage F", NAMES, RTOL, &ra, &rb);
        // Condensed aux variables: the same through both paths.
        let target = rng.vec(d.nw());
        bound.stage(t, &x, &w, Some(&target), &lam, &mut a, &mut ra);
        generic.stage(t, &x, &w, Some(&target), &lam, &mut b, &mut rb);
        assert!(
            a.iter().chain(&ra).all(|v| v.is_finite()),
            "finite condensed stage"
        );
        assert_close("condensed stage dH/dx", NAMES, RTOL, &a, &b);
        assert_close("condensed stage F", NAMES, RTOL, &ra, &rb);
    }
}

#[test]
fn bound_kernels_agree_with_the_slice_interface() {
    let (mut bound, hb) = compose(true);
    let (mut generic, hg) = compose(false);
    agree_at_random_points(&mut bound, &mut generic, 0x9e37_79b9_7f4a_7c15);
    // Removing an agent in the middle drops its constraints and couplings and moves every
    // offset after it: the bindings must follow.
    let rhmdv = AGENTS.iter().position(|(n, _)| *n == "rhmdv").unwrap();
    bound.remove(hb[rhmdv]).unwrap();
    generic.remove(hg[rhmdv]).unwrap();
    agree_at_random_points(&mut bound, &mut generic, 0x2545_f491_4f6c_dd1d);
}

#[test]
fn a_wrong_buffer_length_gives_nan_not_a_panic() {
    let (mut c, _) = compose(true);
    let d = c.dims();
    let x = vec![0.1; d.nx];
    let w = vec![0.2; d.nw()];
    let mut dx = vec![0.0; d.nx + 1];
    c.dynamics(0.0, &x, &w, &mut dx);
    assert!(dx.iter().all(|v| v.is_nan()));
    let (mut g, mut r) = (vec![0.0; d.nx], vec![0.0; d.nw()]);
    c.stage(0.0, &x, &w[1..], None, &x, &mut g, &mut r);
    assert!(g.iter().chain(&r).all(|v| v.is_nan()));
}

#[test]
fn a_binding_that_does_not_fit_the_buffers_fails_without_panicking() {
    let (x, w) = ([0.5; 3], [0.5; 2]);
    let (mut g, mut r) = ([0.0; 3], [0.0; 2]);
    let unbound = Binding::default();
    for c in [
        b::<Rhmy>(),
        b::<InputLimitsAuxiliary>(),
        b::<FormationDistance>(),
    ] {
        let mut a = StageArgs {
            t: 0.0,
            x: &x,
            w: &w,
            aux_target: None,
            lambda_next: &x,
            params: &[],
            dhdx: &mut g,
            residual: &mut r,
        };
        assert!(!c.stage_bound(&unbound, &mut a), "{}", c.info().name);
        assert!(!c.final_gradient_bound(&unbound, 0.0, &x, &[], &mut g));
    }
    assert!(!Rhmy.dynamics_bound(&unbound, 0.0, &x, &w, &[], &mut g));
    assert_eq!((g, r), ([0.0; 3], [0.0; 2]), "nothing written");
}

#[test]
fn components_without_a_final_cost_say_so() {
    assert!(!FormationDistance.has_final_gradient());
    assert!(!InputLimitsAuxiliary.has_final_gradient());
    assert!(Scrambled.has_final_gradient());
    assert!(Rhmy.has_bound_kernels());
}
