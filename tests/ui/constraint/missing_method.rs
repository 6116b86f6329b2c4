// Every inequality names its handling.
denmpc_macros::agent! {
    pub struct Robot {
        state x, v;
        control u;
        param k = 2;
        dynamics { x = v, v = u }
        inequality limit: u * u <= 1;
    }
}

fn main() {}
