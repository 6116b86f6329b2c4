// `^` is XOR in Rust.
denmpc_macros::agent! {
    pub struct Robot {
        state x, v;
        control u;
        param k = 2;
        dynamics { x = v, v = u }
        stage_cost = k * x ^ 2;
    }
}

fn main() {}
