// A function the language does not know.
denmpc_macros::agent! {
    pub struct Robot {
        state x, v;
        control u;
        param k = 2;
        dynamics { x = v, v = u }
        stage_cost = frob(x);
    }
}

fn main() {}
