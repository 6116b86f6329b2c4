// An agent declared as a constraint: one error at the type.
use denmpc_problems::models::Rhmy;

denmpc_macros::ocp! {
    pub struct Single {
        agent a: Rhmy;
        constraint Rhmy on a;
    }
}

fn main() {
    let _ = (Single::default(), Single::P_RHMY_ON_A);
}
