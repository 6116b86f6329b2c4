// Dynamics vector longer than the state vector.
denmpc_macros::agent! {
    pub struct Robot {
        state x, v;
        control u;
        param k = 2;
        dynamics = [v, u, 0];
    }
}

fn main() {}
