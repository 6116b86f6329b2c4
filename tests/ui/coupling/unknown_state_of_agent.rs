// A coupling reads a state its agent does not declare.
denmpc_macros::coupling! {
    pub struct Term {
        agent a { state x, y; }
        agent b { state x, y; }
        stage_cost = sq(a.x - b.zz);
    }
}

fn main() {}
