// A typo in an agent: one error, and the rest of the program (a composition, the constants, a fixed composition) compiles against the type.
denmpc_macros::agent! {
    pub struct Robot {
        state x, y, z;
        control ux, uy, uz, uw;
        param k = 2, w = [1, 2];
        param_set fast { k = 3 }
        dynamics { x = vv, y = ux, z = uy }
        inequality lim: ux <= 1, barrier(weight = 1e-3);
        stage_cost = sq(uz) + sq(uw);
    }
}

denmpc_macros::ocp! {
    pub struct Pair {
        agent a: Robot;
        agent b: Robot;
        constraint denmpc_problems::terms::InputLimitsBarrier on a;
        coupling denmpc_problems::terms::FormationDistance(a, b);
    }
}

fn main() {
    // The rest of the program uses the type as declared: no follow-on error.
    let mut c = denmpc::Composition::new();
    let _ = c.add_agent(Box::new(Robot), denmpc::AddOptions::named("r"));
    let _ = (Robot::NX, Robot::STATE_X, Robot::CONTROL_UW, Robot::P_K, Robot::P_W);
    let _ = (Robot::P_LIM_WEIGHT, Robot::PARAMS_FAST, Robot::INFO, Robot::DEFAULT_PARAMS);
    let mut dx = [0.0; 3];
    Robot::dynamics(0.0, &[0.0; 3], &[0.0; 4], &Robot::PARAMS_FAST, &mut dx);
    let _ = Pair::default().modular();
}
