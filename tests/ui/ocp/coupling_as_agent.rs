// A coupling declared as an agent: one error at the type.
use denmpc_problems::models::Rhmy;
use denmpc_problems::terms::FormationDistance;

denmpc_macros::ocp! {
    pub struct Pair {
        agent a: FormationDistance;
        agent b: Rhmy;
    }
}

fn main() {
    let _ = (Pair::default(), Pair::NX);
}
