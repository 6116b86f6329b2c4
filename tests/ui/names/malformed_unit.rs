// A unit with a character units do not use.
denmpc_macros::agent! {
    pub struct Robot {
        state x [m], v [m, s];
        control u;
        dynamics { x = v, v = u }
    }
}

fn main() {}
