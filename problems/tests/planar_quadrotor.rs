//! A model none of the scenarios has: a planar quadrotor (6 states, 2 thrusts), flown from
//! rest at the origin to (2, 1) with both thrusts bounded by auxiliary variables, default
//! solver settings and default bound options. With them the loop adapts the rewards, the bounds
//! hold and the target is reached without a recovery; with the default reward kept fixed
//! (`ClosedLoop::fix_rewards`) the thrusts leave their bounds and the quadrotor flies off
//! (BENCHMARKS.md, "Bounds without tuning").

use denmpc::closed_loop::ClosedLoop;
use denmpc::compose::{AddOptions, Composition};
use denmpc::sim::{Integrator, Plant};
use denmpc::solver::Settings;

denmpc_macros::agent! {
    /// A planar quadrotor: position x, z, pitch th; thrusts f1, f2 of its two rotors.
    pub struct PlanarQuad {
        state x [m], z [m], th [rad], vx [m/s], vz [m/s], om [rad/s];
        control f1 [N], f2 [N];
        param m = 0.5, l = 0.2, j = 0.01, g = 9.81;
        param q = [10, 10, 1, 1, 1, 1], r = [0.1, 0.1], x_des = [0; 6], f_hover = 2.4525;
        dynamics {
            x = vx,
            z = vz,
            th = om,
            vx = -(f1 + f2) * sin(th) / m,
            vz = (f1 + f2) * cos(th) / m - g,
            om = l * (f1 - f2) / j,
        }
        stage_cost = quad(states - x_des, q) + quad([f1 - f_hover, f2 - f_hover], r);
        final_cost = quad(states - x_des, q);
        inequality thrust_max: [f1, f2] <= [4, 4], auxiliary();
        inequality thrust_min: [0, 0] <= [f1, f2], auxiliary();
    }
}

const F_MAX: f64 = 4.0;
const TARGET: [f64; 2] = [2.0, 1.0];

struct Flight {
    thrust_range: (f64, f64),
    miss: f64,
    recoveries: usize,
}

fn fly(adapt: bool) -> Flight {
    let mut ocp = Composition::new();
    let h = ocp
        .add_agent(Box::new(PlanarQuad), AddOptions::named("quad"))
        .unwrap();
    ocp.set_param(h, "x_des", &[TARGET[0], TARGET[1], 0.0, 0.0, 0.0, 0.0])
        .unwrap();
    let mut cl = ClosedLoop::new(ocp, Settings::default()).unwrap();
    let plant = Plant::new(Box::new(PlanarQuad), &[0.0; 6])
        .unwrap()
        .with_integrator(Integrator::Rk4);
    cl.add_plant(h, plant).unwrap();
    if !adapt {
        assert_eq!(
            cl.fix_rewards().unwrap(),
            2,
            "both blocks adapted by default"
        );
    }
    let summary = cl.run(10.0).unwrap();
    let rec = cl.record();
    let (f1, f2) = (
        rec.control("quad", "f1").unwrap(),
        rec.control("quad", "f2").unwrap(),
    );
    let lo = f1.iter().chain(&f2).copied().fold(f64::INFINITY, f64::min);
    let hi = f1
        .iter()
        .chain(&f2)
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    let (x, z) = (
        rec.state("quad", "x").unwrap(),
        rec.state("quad", "z").unwrap(),
    );
    let miss = (x[x.len() - 1] - TARGET[0]).hypot(z[z.len() - 1] - TARGET[1]);
    eprintln!(
        "adapt {adapt}: thrust {lo:.3}..{hi:.3} N, {miss:.4} m from the target, {} recoveries",
        summary.recoveries
    );
    Flight {
        thrust_range: (lo, hi),
        miss,
        recoveries: summary.recoveries,
    }
}

#[test]
fn default_options_hold_both_thrust_bounds_and_reach_the_target() {
    let f = fly(true);
    assert_eq!(f.recoveries, 0);
    assert!(f.thrust_range.1 <= F_MAX * 1.01, "{:?}", f.thrust_range);
    assert!(f.thrust_range.0 >= -0.01 * F_MAX, "{:?}", f.thrust_range);
    assert!(f.miss < 0.01, "{} m from the target", f.miss);
}

#[test]
fn the_fixed_default_reward_lets_the_thrust_exceed_its_bound() {
    let f = fly(false);
    assert!(f.thrust_range.1 > F_MAX * 1.1, "{:?}", f.thrust_range);
}
