// Index past the end of the state vector.
denmpc_macros::agent! {
    pub struct Robot {
        state x, v;
        control u;
        param k = 2;
        dynamics { x = v, v = u }
        stage_cost = states[2];
    }
}

fn main() {}
