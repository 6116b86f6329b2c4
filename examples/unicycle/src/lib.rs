//! Two unicycles that swap places without colliding: the model, the coupling and the composed
//! problem, shared by the simulation (`main.rs`) and the ROS node (`bin/unicycle-ros.rs`).

use denmpc::{AddOptions, ComposeError, Composition, Handle, Settings};

denmpc_macros::agent! {
    /// A unicycle: position `x, y` and heading `theta`, driven by speed `v` and turn rate `w`.
    pub struct Unicycle {
        state x, y, theta;
        control v, w;
        param q = [1, 1, 0], r = [1, 1], x_des = [0, 0, 0];
        dynamics {
            x = v * cos(theta),
            y = v * sin(theta),
            theta = w,
        }
        stage_cost = quad(states - x_des, q) + quad(controls, r);
        final_cost = quad(states - x_des, q);
        // |v| <= 1 m/s, |w| <= 1 rad/s.
        inequality limits: controls * controls <= 1, barrier(weight = 1e-3);
    }
}

denmpc_macros::coupling! {
    /// Collision avoidance: a smooth wall where the distance falls below `d_min`.
    pub struct KeepApart {
        agent i { state x, y; }
        agent j { state x, y; }
        param d_min = 0.6, height = 20, steepness = 20;
        stage_cost = height * sig(sq(d_min) - norm2([i.x - j.x, i.y - j.y]), steepness);
    }
}

/// The robots' names, start states `[x, y, theta]` and targets `x_des`: they swap places,
/// passing each other 0.2 m apart sideways.
pub const ROBOTS: [(&str, [f64; 3], [f64; 3]); 2] = [
    ("r1", [0.0, 0.1, 0.0], [4.0, 0.1, 0.0]),
    (
        "r2",
        [4.0, -0.1, std::f64::consts::PI],
        [0.0, -0.1, std::f64::consts::PI],
    ),
];

/// Control interval 10 ms, a 3 s horizon of 30 stages: long enough to see the swerve and the
/// way back onto the line (with 1.5 s the robots pass but end 8 cm beside their targets).
pub fn settings() -> Settings {
    Settings {
        horizon: 3.0,
        stages: 30,
        dt: 0.01,
        zeta: 10.0,
        ..Settings::default()
    }
}

/// The two unicycles (targets set) and the coupling between them.
pub fn problem() -> Result<(Composition, Vec<Handle>), ComposeError> {
    let mut ocp = Composition::new();
    let mut robots = Vec::new();
    for (name, _, target) in ROBOTS {
        let h = ocp.add_agent(Box::new(Unicycle), AddOptions::named(name))?;
        ocp.set_param(h, "x_des", &target)?;
        robots.push(h);
    }
    ocp.add_coupling(
        Box::new(KeepApart),
        robots[0],
        robots[1],
        AddOptions::named("apart"),
    )?;
    Ok((ocp, robots))
}
