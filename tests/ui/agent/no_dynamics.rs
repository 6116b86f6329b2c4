// An agent without dynamics.
denmpc_macros::agent! {
    pub struct Robot {
        state x, v;
        control u;
        param k = 2;
    }
}

fn main() {}
