// A type that is no agent: one error at the type.
denmpc_macros::ocp! {
    pub struct Pair {
        agent a: String;
        agent b: denmpc_problems::models::Rhmy;
        coupling denmpc_problems::terms::FormationDistance(a, b);
    }
}

fn main() {
    let p = Pair::default();
    let _ = (Pair::NX, Pair::X_B, Pair::P_FORMATION_DISTANCE_A_B, p.modular());
}
