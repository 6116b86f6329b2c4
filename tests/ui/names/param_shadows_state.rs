// A parameter with the name of a state.
denmpc_macros::agent! {
    pub struct Robot {
        state x, v;
        control u;
        param k = 2;
        param v = 1;
        dynamics { x = v, v = u }
    }
}

fn main() {}
