// An unknown name, with a suggestion.
denmpc_macros::agent! {
    pub struct Robot {
        state x, v;
        control u;
        param k = 2;
        dynamics { x = vv, v = u }
    }
}

fn main() {}
