// A function the engine cannot differentiate.
denmpc_macros::agent! {
    pub struct Robot {
        state x, v;
        control u;
        param k = 2;
        dynamics { x = v, v = floor(u) }
    }
}

fn main() {}
