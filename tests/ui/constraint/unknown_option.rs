// A misspelt option of a handling method.
denmpc_macros::agent! {
    pub struct Robot {
        state x, v;
        control u;
        param k = 2;
        dynamics { x = v, v = u }
        inequality limit: u * u <= 1, barrier(wieght = 1e-3);
    }
}

fn main() {}
