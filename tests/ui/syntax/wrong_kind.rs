// A coupling's body in `agent!`: one error, at its first item.
denmpc_macros::agent! {
    pub struct Pair {
        agent i { state x; }
        agent j { state x; }
        param d = 1;
        stage_cost = sq(i.x - j.x - d);
    }
}

fn main() {
    let _ = Pair::P_D;
}
