// Elementwise operation on vectors of different lengths.
denmpc_macros::agent! {
    pub struct Robot {
        state x, v;
        control u;
        param k = 2;
        dynamics { x = v, v = u }
        stage_cost = norm([x, v] + [1, 2, 3]);
    }
}

fn main() {}
