// pow needs a constant exponent.
denmpc_macros::agent! {
    pub struct Robot {
        state x, v;
        control u;
        param k = 2;
        dynamics { x = v, v = pow(u, x) }
    }
}

fn main() {}
