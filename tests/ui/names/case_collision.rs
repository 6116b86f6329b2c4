// Names that differ only in case give the same constant (STATE_X).
denmpc_macros::agent! {
    pub struct Robot {
        state x, v, X;
        control u;
        param k = 2;
        dynamics { x = v, v = u, X = 0 }
        stage_cost = sq(X);
    }
}

fn main() {
    // The rest of the program uses the type as declared: no follow-on error.
    let mut c = denmpc::Composition::new();
    let _ = c.add_agent(Box::new(Robot), denmpc::AddOptions::named("r"));
    let _ = (Robot::NX, Robot::STATE_X, Robot::CONTROL_U, Robot::P_K, Robot::DEFAULT_PARAMS);
}
