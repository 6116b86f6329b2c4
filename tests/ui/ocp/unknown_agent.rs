// A constraint attached to an agent the composition does not declare.
denmpc_macros::ocp! {
    pub struct Single {
        agent a: denmpc_problems::models::Rhmy;
        constraint denmpc_problems::terms::InputLimitsBarrier on b;
    }
}

fn main() {}
