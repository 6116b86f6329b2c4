// Dynamics count differs from the state count.
denmpc_macros::agent! {
    pub struct Robot {
        state x, v;
        control u;
        param k = 2;
        dynamics { x = v }
    }
}

fn main() {}
