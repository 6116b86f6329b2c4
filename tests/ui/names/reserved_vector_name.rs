// `states` is the state vector; its uses add no further error.
denmpc_macros::agent! {
    pub struct Robot {
        state x, v, states;
        control u;
        param k = 2;
        dynamics { x = v, v = u, states = 0 }
        stage_cost = sq(states);
    }
}

fn main() {
    // The rest of the program uses the type as declared: no follow-on error.
    let mut c = denmpc::Composition::new();
    let _ = c.add_agent(Box::new(Robot), denmpc::AddOptions::named("r"));
    let _ = (Robot::NX, Robot::STATE_X, Robot::CONTROL_U, Robot::P_K, Robot::DEFAULT_PARAMS);
}
