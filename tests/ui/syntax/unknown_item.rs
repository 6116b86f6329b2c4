// A misspelt keyword.
denmpc_macros::agent! {
    pub struct Robot {
        state x, v;
        control u;
        param k = 2;
        dynamic { x = v, v = u }
    }
}

fn main() {}
