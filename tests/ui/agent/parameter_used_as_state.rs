// A parameter given an equation as if it were a state.
denmpc_macros::agent! {
    pub struct Robot {
        state x, v;
        control u;
        param k = 2;
        dynamics { x = v, k = u }
    }
}

fn main() {}
