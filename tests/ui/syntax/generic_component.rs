// A component has no generic parameters: one error, and the type still exists.
denmpc_macros::agent! {
    pub struct Robot<T> {
        state x, v;
        control u;
        dynamics { x = v, v = u }
    }
}

fn main() {
    let _: Box<dyn denmpc::Component> = Box::new(Robot);
    let _ = (Robot::NX, Robot::STATE_X, Robot::CONTROL_U);
}
