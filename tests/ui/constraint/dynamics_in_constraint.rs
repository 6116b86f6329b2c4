// Constraints have no dynamics.
denmpc_macros::constraint! {
    pub struct Term {
        state x;
        dynamics { x = 1 }
    }
}

fn main() {}
