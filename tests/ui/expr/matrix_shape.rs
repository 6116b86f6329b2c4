// Matrix-vector product with mismatched shapes.
denmpc_macros::agent! {
    pub struct Robot {
        state x, v;
        control u;
        param k = 2;
        dynamics { x = v, v = u }
        stage_cost = sum([[1, 0], [0, 1]] * [x, v, u]);
    }
}

fn main() {}
