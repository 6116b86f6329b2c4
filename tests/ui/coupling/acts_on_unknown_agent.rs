// acts_on must name an agent of the coupling.
denmpc_macros::coupling! {
    pub struct Term {
        agent a { state x; }
        agent b { state x; }
        #[acts_on(c)]
        stage_cost = sq(a.x - b.x);
    }
}

fn main() {}
