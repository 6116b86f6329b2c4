// A cost must be a scalar.
denmpc_macros::agent! {
    pub struct Robot {
        state x, v;
        control u;
        param k = 2;
        dynamics { x = v, v = u }
        stage_cost = [x, v];
    }
}

fn main() {}
