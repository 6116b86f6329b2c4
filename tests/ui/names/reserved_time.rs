// `t` is time.
denmpc_macros::agent! {
    pub struct Robot {
        state x, v;
        control u;
        param k = 2;
        param t = 1;
        dynamics { x = v, v = u }
    }
}

fn main() {}
