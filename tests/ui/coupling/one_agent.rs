// A coupling has two agents.
denmpc_macros::coupling! {
    pub struct Term {
        agent a { state x; }
        stage_cost = sq(a.x);
    }
}

fn main() {}
