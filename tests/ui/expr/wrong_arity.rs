// A built-in called with the wrong number of arguments.
denmpc_macros::agent! {
    pub struct Robot {
        state x, v;
        control u;
        param k = 2;
        dynamics { x = v, v = u }
        stage_cost = atan2(x);
    }
}

fn main() {}
