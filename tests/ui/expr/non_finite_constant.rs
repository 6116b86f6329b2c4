// A constant that evaluates to -inf.
denmpc_macros::agent! {
    pub struct Robot {
        state x, v;
        control u;
        param k = 2;
        param floor = ln(0);
        dynamics { x = v, v = u }
    }
}

fn main() {
    // The rest of the program uses the type as declared: no follow-on error.
    let mut c = denmpc::Composition::new();
    let _ = c.add_agent(Box::new(Robot), denmpc::AddOptions::named("r"));
    let _ = (Robot::NX, Robot::STATE_X, Robot::CONTROL_U, Robot::P_K, Robot::DEFAULT_PARAMS, Robot::P_FLOOR);
}
