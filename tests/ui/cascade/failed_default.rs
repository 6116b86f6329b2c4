// A failed parameter default: its uses and its constant add no error.
denmpc_macros::agent! {
    pub struct Robot {
        state x, v;
        control u;
        param k = 2;
        param gain = frob(1);
        dynamics { x = v, v = gain * u }
        param_set fast { gain = 2 }
    }
}

fn main() {
    // The rest of the program uses the type as declared: no follow-on error.
    let mut c = denmpc::Composition::new();
    let _ = c.add_agent(Box::new(Robot), denmpc::AddOptions::named("r"));
    let _ = (Robot::NX, Robot::STATE_X, Robot::CONTROL_U, Robot::P_K, Robot::DEFAULT_PARAMS, Robot::P_GAIN, Robot::PARAMS_FAST);
}
