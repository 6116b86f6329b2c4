//! The generated `*_jvp` kernels (exact directional derivatives of a component's dynamics,
//! residuals, fused stage kernel and terminal gradient) against central differences of the
//! same component's primal kernels, for every component type of `problems/`, at random points,
//! directions and multipliers.

use denmpc::component::{Component, Gradient, Multipliers, Point, Tangent};
use denmpc_problems::models::*;
use denmpc_problems::terms::*;

mod support;
use support::Rng;

fn b<C: Component + Default + 'static>() -> Box<dyn Component> {
    Box::new(C::default())
}

fn every_component() -> Vec<Box<dyn Component>> {
    vec![
        b::<PhysicalEuler>(),
        b::<PhysicalQuat>(),
        b::<Hmy>(),
        b::<Rhmy>(),
        b::<Rhmdv>(),
        b::<Hmdv>(),
        b::<CartPole>(),
        b::<InputLimitsBarrier>(),
        b::<InputLimitsAuxiliary>(),
        b::<InputLimitsSigmoid>(),
        b::<ForceLimitBarrier>(),
        b::<ForceLimitAuxiliary>(),
        b::<ObstacleAvoidance>(),
        b::<MinDistance>(),
        b::<MaxDistance>(),
        b::<SensorCone>(),
        b::<EndEffectorTracking>(),
        b::<HeadingToObject>(),
        b::<FormationDistance>(),
        b::<CollisionAvoidancePair>(),
        b::<CameraFacing>(),
        b::<SensorConePair>(),
        b::<MinDistancePair>(),
        b::<MaxDistancePair>(),
    ]
}

/// A point of a component: states, controls per side, multipliers, and their directions.
struct Sample {
    x: [Vec<f64>; 2],
    u: [Vec<f64>; 2],
    lambda: Vec<f64>,
    mu: Vec<f64>,
    weight: Vec<f64>,
}

impl Sample {
    fn random(c: &dyn Component, rng: &mut Rng) -> Self {
        let info = c.info();
        let side = |k: usize| info.sides.get(k);
        let nx = |k: usize| side(k).map_or(0, |s| s.states.len());
        let nu = |k: usize| side(k).map_or(0, |s| s.controls.len());
        // Away from the origin: distances and norms are not smooth there.
        let shifted = |rng: &mut Rng, n: usize| -> Vec<f64> {
            rng.vec(n).into_iter().map(|v| 0.5 + 0.9 * v).collect()
        };
        let agent = info.kind == denmpc::Kind::Agent;
        Self {
            x: [
                shifted(rng, nx(0)),
                shifted(rng, nx(1)).iter().map(|v| v + 2.0).collect(),
            ],
            u: [shifted(rng, nu(0)), shifted(rng, nu(1))],
            lambda: rng.vec(if agent { nx(0) } else { 0 }),
            mu: rng.vec(info.n_eq),
            weight: rng.vec(info.n_in),
        }
    }

    fn plus(&self, eps: f64, d: &Sample) -> Sample {
        let add = |a: &[f64], b: &[f64]| -> Vec<f64> {
            a.iter().zip(b).map(|(p, q)| p + eps * q).collect()
        };
        Sample {
            x: [add(&self.x[0], &d.x[0]), add(&self.x[1], &d.x[1])],
            u: [add(&self.u[0], &d.u[0]), add(&self.u[1], &d.u[1])],
            lambda: add(&self.lambda, &d.lambda),
            mu: add(&self.mu, &d.mu),
            weight: add(&self.weight, &d.weight),
        }
    }

    fn point<'a>(&'a self, p: &'a [f64]) -> Point<'a> {
        Point {
            t: 0.3,
            x: [&self.x[0], &self.x[1]],
            u: [&self.u[0], &self.u[1]],
            p,
        }
    }

    fn tangent(&self) -> Tangent<'_> {
        Tangent {
            x: [&self.x[0], &self.x[1]],
            u: [&self.u[0], &self.u[1]],
        }
    }

    fn multipliers(&self) -> Multipliers<'_> {
        Multipliers {
            lambda: &self.lambda,
            mu: &self.mu,
            weight: &self.weight,
        }
    }
}

/// Every output of the four kernels at `s`, concatenated: f, ceq, cin, dH/dx and dH/du of
/// both sides, dV/dx of both sides.
fn primal(c: &dyn Component, p: &[f64], s: &Sample) -> Vec<f64> {
    let info = c.info();
    let at = s.point(p);
    let mut f = vec![0.0; s.x[0].len()];
    if info.kind == denmpc::Kind::Agent {
        c.dynamics(&at, &mut f);
    }
    let (mut ceq, mut cin) = (vec![0.0; info.n_eq], vec![0.0; info.n_in]);
    c.residuals(&at, &mut ceq, &mut cin);
    let mut g = gradient_buffers(s);
    {
        let [gx0, gx1, gu0, gu1] = &mut g;
        c.stage_gradient(
            &at,
            &s.multipliers(),
            Gradient {
                dx: [gx0, gx1],
                du: [gu0, gu1],
            },
        );
    }
    let mut v = [vec![0.0; s.x[0].len()], vec![0.0; s.x[1].len()]];
    {
        let [v0, v1] = &mut v;
        c.final_gradient(&at, [v0, v1]);
    }
    [f, ceq, cin]
        .into_iter()
        .chain(g)
        .chain(v)
        .flatten()
        .collect()
}

fn gradient_buffers(s: &Sample) -> [Vec<f64>; 4] {
    [
        vec![0.0; s.x[0].len()],
        vec![0.0; s.x[1].len()],
        vec![0.0; s.u[0].len()],
        vec![0.0; s.u[1].len()],
    ]
}

/// The same outputs' directional derivatives by the `*_jvp` kernels.
fn tangent(c: &dyn Component, p: &[f64], s: &Sample, d: &Sample) -> Vec<f64> {
    let info = c.info();
    let at = s.point(p);
    let dir = d.tangent();
    let mut f = vec![0.0; s.x[0].len()];
    if info.kind == denmpc::Kind::Agent {
        c.dynamics_jvp(&at, &dir, &mut f);
    }
    let (mut ceq, mut cin) = (vec![0.0; info.n_eq], vec![0.0; info.n_in]);
    c.residuals_jvp(&at, &dir, &mut ceq, &mut cin);
    let mut g = gradient_buffers(s);
    {
        let [gx0, gx1, gu0, gu1] = &mut g;
        c.stage_gradient_jvp(
            &at,
            &s.multipliers(),
            &dir,
            &d.multipliers(),
            Gradient {
                dx: [gx0, gx1],
                du: [gu0, gu1],
            },
        );
    }
    let mut v = [vec![0.0; s.x[0].len()], vec![0.0; s.x[1].len()]];
    {
        let [v0, v1] = &mut v;
        c.final_gradient_jvp(&at, &dir, [v0, v1]);
    }
    [f, ceq, cin]
        .into_iter()
        .chain(g)
        .chain(v)
        .flatten()
        .collect()
}

#[test]
fn jvp_kernels_match_central_differences_of_the_primal_kernels() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let eps = 1e-5;
    let mut checked = 0;
    for c in every_component() {
        let c = c.as_ref();
        let name = c.info().name;
        assert!(c.has_jvp(), "{name}: generated components have jvp kernels");
        let p = c.info().default_params;
        for _ in 0..5 {
            let s = Sample::random(c, &mut rng);
            let d = Sample::random(c, &mut rng);
            let exact = tangent(c, p, &s, &d);
            let hi = primal(c, p, &s.plus(eps, &d));
            let lo = primal(c, p, &s.plus(-eps, &d));
            let scale = primal(c, p, &s)
                .iter()
                .chain(&exact)
                .fold(1.0f64, |m, v| m.max(v.abs()));
            for (k, ((e, h), l)) in exact.iter().zip(&hi).zip(&lo).enumerate() {
                let central = (h - l) / (2.0 * eps);
                assert!(
                    (e - central).abs() <= 1e-6 * scale,
                    "{name} output {k}: jvp {e}, central difference {central}"
                );
                checked += 1;
            }
        }
    }
    assert!(checked > 1000, "{checked} outputs checked");
}

#[test]
fn a_zero_direction_has_zero_derivatives() {
    let mut rng = Rng(7);
    for c in every_component() {
        let c = c.as_ref();
        let p = c.info().default_params;
        let s = Sample::random(c, &mut rng);
        let zero = s.plus(-1.0, &s);
        let d = tangent(c, p, &s, &zero);
        assert!(d.iter().all(|v| *v == 0.0), "{}: {d:?}", c.info().name);
    }
}
