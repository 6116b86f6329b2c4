//! The bound kernels the DSL generates (`Component::stage_bound` and siblings, which read and
//! write the composition's global buffers at offsets resolved once per relayout) give the
//! same numbers as the per-call slice interface (`Component::stage_gradient` and siblings
//! behind the composition's generic loop): every component of `problems/` on agents of every
//! model, including sides whose names are scattered over their agent's layout, and after
//! removing a component (which moves every offset).

use denmpc::component::{
    Binding, Component, ComponentInfo, Gradient, Multipliers, Point, StageArgs,
};
use denmpc::{AddOptions, Composition, Handle, Ocp, OcpDims};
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

/// A random stage point of a composition of dimensions `d`: time, states, a stage vector
/// whose aux variables are positive (slacks), the next costate.
fn random_stage(rng: &mut Rng, d: OcpDims) -> (f64, Vec<f64>, Vec<f64>, Vec<f64>) {
    let t = rng.next();
    let x = rng.vec(d.nx);
    let mut w = rng.vec(d.nw());
    for v in &mut w[d.nu + d.neq..] {
        *v = v.abs() + 0.1;
    }
    let lam = rng.vec(d.nx);
    (t, x, w, lam)
}

fn agree_at_random_points(bound: &mut Composition, generic: &mut Composition, seed: u64) {
    let d = bound.dims();
    assert_eq!(d, generic.dims(), "same layout");
    let mut rng = Rng(seed);
    for _ in 0..100 {
        let (t, x, w, lam) = random_stage(&mut rng, d);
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

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|e| e.to_bits()).collect()
}

/// The stage kernels reading the values the caching dynamics stored at the same point give
/// exactly the plain kernels' numbers (the same operations on the same values), with and
/// without an aux target, and after a removal moves every agent's cache range.
fn cached_kernels_match_bitwise(c: &mut Composition, seed: u64) {
    let d = c.dims();
    let nc = c.stage_cache_len();
    assert!(nc > 0, "the test agents share sines and cosines");
    let mut rng = Rng(seed);
    for _ in 0..50 {
        let (t, x, w, lam) = random_stage(&mut rng, d);
        let target = rng.vec(d.nw());
        let mut cache = vec![f64::NAN; nc];
        let (mut a, mut b) = (vec![0.0; d.nx], vec![0.0; d.nx]);
        c.dynamics(t, &x, &w, &mut a);
        c.dynamics_caching(t, &x, &w, &mut b, &mut cache);
        assert_eq!(bits(&a), bits(&b), "caching dynamics");
        assert!(cache.iter().all(|v| v.is_finite()), "every range filled");
        for aux_target in [None, Some(&target[..])] {
            let (mut ra, mut rb) = (vec![0.0; d.nw()], vec![0.0; d.nw()]);
            c.stage(t, &x, &w, aux_target, &lam, &mut a, &mut ra);
            c.stage_cached(t, &x, &w, aux_target, &lam, &mut b, &mut rb, &cache);
            assert_eq!(bits(&a), bits(&b), "cached stage dH/dx");
            assert_eq!(bits(&ra), bits(&rb), "cached stage F");
        }
    }
}

#[test]
fn cached_stage_kernels_are_bit_identical() {
    assert_eq!(PhysicalEuler.stage_cache_len(), PhysicalEuler::STAGE_CACHE);
    const { assert!(PhysicalEuler::STAGE_CACHE > 0) };
    let (mut c, h) = compose(true);
    cached_kernels_match_bitwise(&mut c, 0x1234_5678_9abc_def1);
    let rhmdv = AGENTS.iter().position(|(n, _)| *n == "rhmdv").unwrap();
    let before = c.stage_cache_len();
    c.remove(h[rhmdv]).unwrap();
    assert_eq!(c.stage_cache_len(), before - Rhmdv.stage_cache_len());
    cached_kernels_match_bitwise(&mut c, 0x0fed_cba9_8765_4321);
}

/// Where the cache cannot be trusted (a focus evaluates only some agents' dynamics; a buffer
/// of another length) the caching dynamics store nothing and the cached stage is the plain
/// one; hand-written components (the generic path) have no cache.
#[test]
fn the_cache_falls_back_where_it_could_be_stale() {
    let (mut c, _) = compose(true);
    let d = c.dims();
    let nc = c.stage_cache_len();
    let (x, w, lam) = (vec![0.3; d.nx], vec![0.2; d.nw()], vec![0.1; d.nx]);
    let (mut a, mut b) = (vec![0.0; d.nx], vec![0.0; d.nx]);
    let (mut ra, mut rb) = (vec![0.0; d.nw()], vec![0.0; d.nw()]);
    let wrong = vec![0.0; nc + 1];
    let mut cache = vec![f64::NAN; nc];
    c.dynamics_caching(0.0, &x, &w, &mut a, &mut cache[..nc - 1]);
    assert!(
        cache.iter().all(|v| v.is_nan()),
        "short buffer: nothing stored"
    );
    c.stage(0.0, &x, &w, None, &lam, &mut a, &mut ra);
    c.stage_cached(0.0, &x, &w, None, &lam, &mut b, &mut rb, &wrong);
    assert_eq!((bits(&a), bits(&ra)), (bits(&b), bits(&rb)), "wrong length");
    let focus_w: Vec<usize> = (0..d.nu).collect();
    let focus_x: Vec<usize> = (0..d.nx).collect();
    c.set_focus(Some(denmpc::Focus {
        w: &focus_w,
        x: &focus_x,
    }));
    c.dynamics_caching(0.0, &x, &w, &mut a, &mut cache);
    assert!(cache.iter().all(|v| v.is_nan()), "focus: nothing stored");
    c.set_focus(None);
    let (generic, _) = compose(false);
    assert_eq!(generic.stage_cache_len(), 0);
}

/// A solver with the sweep cache (`Solver::for_ocp`) runs exactly the updates of one without
/// (`Solver::new`, uncached kernels), under both shooting methods.
#[test]
fn the_sweep_cache_leaves_the_updates_bit_identical() {
    use denmpc::{Settings, Shooting, Solver};
    for shooting in [Shooting::Multiple, Shooting::Single] {
        let mut c = Composition::new();
        let pe = c
            .add_agent(b::<PhysicalEuler>(), AddOptions::named("pe"))
            .unwrap();
        c.add_constraint(b::<ObstacleAvoidance>(), pe, AddOptions::default())
            .unwrap();
        let settings = Settings {
            shooting,
            ..Settings::default()
        };
        let mut cached = Solver::for_ocp(&c, settings).unwrap();
        let mut plain = Solver::new(c.dims(), settings).unwrap();
        let mut x = vec![0.0; c.dims().nx];
        x[..3].copy_from_slice(&[0.5, -0.3, 0.2]);
        x[6..9].copy_from_slice(&[0.1, -0.2, 0.3]);
        cached.initialize(&mut c, 0.0, &x).unwrap();
        plain.initialize(&mut c, 0.0, &x).unwrap();
        for k in 1..=20 {
            let t = k as f64 * settings.dt;
            let a = cached.update(&mut c, t, &x).unwrap();
            let b = plain.update(&mut c, t, &x).unwrap();
            assert_eq!(a.gmres_iterations, b.gmres_iterations);
            assert_eq!(bits(cached.stage_vectors()), bits(plain.stage_vectors()));
            assert_eq!(bits(cached.states()), bits(plain.states()));
            assert_eq!(cached.f_norm().to_bits(), plain.f_norm().to_bits());
            x[0] += 0.01;
        }
    }
}

/// Forwards the composition's per-stage [`Ocp`] methods but not [`Ocp::sweep`]: the solver's
/// sweeps then take the trait's per-stage default.
struct PerStage<'a>(&'a mut Composition);

impl Ocp for PerStage<'_> {
    fn dims(&self) -> denmpc::OcpDims {
        self.0.dims()
    }
    fn dynamics(&mut self, t: f64, x: &[f64], w: &[f64], dx: &mut [f64]) {
        self.0.dynamics(t, x, w, dx);
    }
    fn final_costate(&mut self, t: f64, x: &[f64], lambda: &mut [f64]) {
        self.0.final_costate(t, x, lambda);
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
        self.0
            .stage(t, x, w, aux_target, lambda_next, dhdx, residual);
    }
    fn stage_cache_len(&self) -> usize {
        self.0.stage_cache_len()
    }
    fn dynamics_caching(
        &mut self,
        t: f64,
        x: &[f64],
        w: &[f64],
        dx: &mut [f64],
        cache: &mut [f64],
    ) {
        self.0.dynamics_caching(t, x, w, dx, cache);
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
        self.0
            .stage_cached(t, x, w, aux_target, lambda_next, dhdx, residual, cache);
    }
    fn init_aux(&mut self, t: f64, x: &[f64], w: &mut [f64]) {
        self.0.init_aux(t, x, w);
    }
    fn project(&self, w: &mut [f64]) {
        self.0.project(w);
    }
    fn initial_guess(&self, w: &mut [f64]) {
        self.0.initial_guess(w);
    }
}

/// The composition's own sweeps (`Ocp::sweep`: lengths, focus and cache checked once per
/// sweep, a single bound agent's kernels called directly) run exactly the updates of the
/// per-stage default, under both shooting methods: one bound agent (with and without the
/// sweep cache), one with a constraint, every component bound, every component generic.
#[test]
fn the_composition_sweeps_match_the_per_stage_default_bitwise() {
    use denmpc::{Settings, Shooting, Solver};
    fn single(constrained: bool) -> Composition {
        let mut c = Composition::new();
        let pe = c
            .add_agent(b::<PhysicalEuler>(), AddOptions::named("pe"))
            .unwrap();
        if constrained {
            c.add_constraint(b::<ObstacleAvoidance>(), pe, AddOptions::default())
                .unwrap();
        }
        c
    }
    type Case = (&'static str, fn() -> Composition);
    let cases: [Case; 4] = [
        ("one agent", || single(false)),
        ("one agent and a constraint", || single(true)),
        ("every component bound", || compose(true).0),
        ("every component generic", || compose(false).0),
    ];
    for (name, make) in cases {
        for shooting in [Shooting::Multiple, Shooting::Single] {
            for with_cache in [true, false] {
                let (mut own, mut default) = (make(), make());
                let settings = Settings {
                    shooting,
                    ..Settings::default()
                };
                let solver = || match with_cache {
                    true => Solver::for_ocp(&own, settings).unwrap(),
                    false => Solver::new(own.dims(), settings).unwrap(),
                };
                let (mut a, mut b) = (solver(), solver());
                let mut x: Vec<f64> = Rng(7).vec(own.dims().nx).iter().map(|v| 0.5 * v).collect();
                let ra = a.initialize(&mut own, 0.0, &x).is_ok();
                let rb = b.initialize(&mut PerStage(&mut default), 0.0, &x).is_ok();
                assert_eq!(ra, rb, "{name}");
                let mut updates = 0;
                for k in 1..=10 {
                    let t = k as f64 * settings.dt;
                    let ua = a.update(&mut own, t, &x);
                    let ub = b.update(&mut PerStage(&mut default), t, &x);
                    match (ua, ub) {
                        (Ok(ua), Ok(ub)) => {
                            assert_eq!(ua.gmres_iterations, ub.gmres_iterations, "{name}");
                            assert_eq!(ua.f_norm.to_bits(), ub.f_norm.to_bits(), "{name}");
                            updates += 1;
                        }
                        (Err(ea), Err(eb)) => assert_eq!(ea, eb, "{name}"),
                        (ua, ub) => panic!("{name}: {ua:?} against {ub:?}"),
                    }
                    assert_eq!(bits(a.stage_vectors()), bits(b.stage_vectors()), "{name}");
                    assert_eq!(bits(a.states()), bits(b.states()), "{name}");
                    x[0] += 0.01;
                }
                assert!(updates > 0, "{name}: no update succeeded");
            }
        }
    }
}

/// `Ocp::dynamics_jvp`, `stage_jvp` (with condensed aux variables) and `final_costate_jvp`
/// of the composition of every component (scattered sides included) against central
/// differences of `Ocp::dynamics`, `stage` and `final_costate`; a composition with a
/// hand-written component has none.
#[test]
fn composed_directional_derivatives_match_central_differences() {
    let (mut c, _) = compose(true);
    assert!(c.has_jvp());
    let d = c.dims();
    let mut rng = Rng(0x51_7cc1_b727_220a);
    let e = 1e-6;
    for _ in 0..20 {
        let (t, x, w, lam) = random_stage(&mut rng, d);
        let target = rng.vec(d.nw());
        let (dx, dlam) = (rng.vec(d.nx), rng.vec(d.nx));
        let mut dw = rng.vec(d.nw());
        // Aux variables are condensed, not directions.
        dw[d.nu + d.neq..].fill(0.0);
        let moved = |v: &[f64], dv: &[f64], s: f64| -> Vec<f64> {
            v.iter().zip(dv).map(|(a, b)| a + s * b).collect()
        };
        let central = |f: &mut dyn FnMut(f64) -> Vec<f64>| -> Vec<f64> {
            let (hi, lo) = (f(e), f(-e));
            hi.iter()
                .zip(&lo)
                .map(|(h, l)| (h - l) / (2.0 * e))
                .collect()
        };
        // The values the dynamics cache at this point: the cached kernels read them and must
        // give the same, bit for bit.
        let mut cache = vec![f64::NAN; c.stage_cache_len()];
        assert!(!cache.is_empty(), "the physical models share their sines");
        c.dynamics_caching(t, &x, &w, &mut vec![0.0; d.nx], &mut cache);
        let mut exact = vec![0.0; d.nx];
        c.dynamics_jvp(t, &x, &w, &dx, &dw, &mut exact, None);
        let mut cached = vec![0.0; d.nx];
        c.dynamics_jvp(t, &x, &w, &dx, &dw, &mut cached, Some(&cache));
        assert_eq!(cached, exact, "cached dynamics_jvp");
        // ... and do read it: from a cache of NaNs they return NaNs.
        let garbage = vec![f64::NAN; cache.len()];
        c.dynamics_jvp(t, &x, &w, &dx, &dw, &mut cached, Some(&garbage));
        assert!(cached.iter().any(|v| v.is_nan()), "the cache is read");
        let fd = central(&mut |s| {
            let mut out = vec![0.0; d.nx];
            c.dynamics(t, &moved(&x, &dx, s), &moved(&w, &dw, s), &mut out);
            out
        });
        assert_close("dynamics_jvp", ["jvp", "central"], 1e-6, &exact, &fd);
        c.final_costate_jvp(t, &x, &dx, &mut exact);
        let fd = central(&mut |s| {
            let mut out = vec![0.0; d.nx];
            c.final_costate(t, &moved(&x, &dx, s), &mut out);
            out
        });
        assert_close("final_costate_jvp", ["jvp", "central"], 1e-6, &exact, &fd);
        let (mut g, mut r) = (vec![0.0; d.nx], vec![0.0; d.nw()]);
        c.stage_jvp(
            t,
            &x,
            &w,
            Some(&target),
            &lam,
            &dx,
            &dw,
            &dlam,
            &mut g,
            &mut r,
            None,
        );
        let (mut gc, mut rc) = (vec![0.0; d.nx], vec![0.0; d.nw()]);
        c.stage_jvp(
            t,
            &x,
            &w,
            Some(&target),
            &lam,
            &dx,
            &dw,
            &dlam,
            &mut gc,
            &mut rc,
            Some(&cache),
        );
        assert_eq!((&gc, &rc), (&g, &r), "cached stage_jvp");
        let fd = central(&mut |s| {
            let (mut g, mut r) = (vec![0.0; d.nx], vec![0.0; d.nw()]);
            let (xs, ws, ls) = (moved(&x, &dx, s), moved(&w, &dw, s), moved(&lam, &dlam, s));
            c.stage(t, &xs, &ws, Some(&target), &ls, &mut g, &mut r);
            g.extend_from_slice(&r[..d.nu + d.neq]);
            g
        });
        g.extend_from_slice(&r[..d.nu + d.neq]);
        assert_close("stage_jvp", ["jvp", "central"], 1e-6, &g, &fd);
        assert!(r[d.nu + d.neq..].iter().all(|v| *v == 0.0), "aux part 0");
    }
    // A hand-written (slice-interface only) component: no directional derivatives.
    let (generic, _) = compose(false);
    assert!(!generic.has_jvp());
}
