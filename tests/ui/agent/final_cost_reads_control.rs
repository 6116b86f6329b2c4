// V may only depend on states.
denmpc_macros::agent! {
    pub struct Robot {
        state x, v;
        control u;
        param k = 2;
        dynamics { x = v, v = u }
        final_cost = sq(u);
    }
}

fn main() {}
