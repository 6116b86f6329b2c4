// A fixed composition binds a coupling to an agent type that lacks one of its states.
use denmpc_problems::models::Rhmy;
use denmpc_problems::terms::CameraFacing;

denmpc_macros::ocp! {
    pub struct Pair {
        agent a: Rhmy;
        agent b: Rhmy;
        coupling CameraFacing(a, b);
    }
}

fn main() {
    let _ = Pair::default();
}
