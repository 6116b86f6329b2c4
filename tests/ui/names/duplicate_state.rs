// A state declared twice.
denmpc_macros::agent! {
    pub struct Robot {
        state x, v, x;
        control u;
        dynamics { x = v, v = u }
    }
}

fn main() {}
