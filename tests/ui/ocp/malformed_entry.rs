// A malformed entry: one error, the other entries still define the composition.
use denmpc_problems::models::Rhmy;
use denmpc_problems::terms::FormationDistance;

denmpc_macros::ocp! {
    pub struct Pair {
        agent a: Rhmy;
        agent b Rhmy;
        coupling FormationDistance(a, b);
    }
}

fn main() {
    let _ = (Pair::default(), Pair::NX, Pair::X_A);
}
