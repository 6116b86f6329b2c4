// Agent names that differ only in case give the same constants.
use denmpc_problems::models::Rhmy;
use denmpc_problems::terms::InputLimitsBarrier;

denmpc_macros::ocp! {
    pub struct Pair {
        agent a: Rhmy;
        agent A: Rhmy;
        constraint InputLimitsBarrier on A;
    }
}

fn main() {
    let _ = (Pair::default(), Pair::NX, Pair::X_A);
}
