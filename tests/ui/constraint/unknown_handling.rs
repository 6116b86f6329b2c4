// An inequality handling that does not exist.
denmpc_macros::agent! {
    pub struct Robot {
        state x, v;
        control u;
        param k = 2;
        dynamics { x = v, v = u }
        inequality limit: u * u <= 1, penalty(weight = 1);
    }
}

fn main() {}
