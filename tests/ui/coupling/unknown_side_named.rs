// A name that is not one of the coupling's agents: the message lists them by their names.
denmpc_macros::coupling! {
    pub struct Pair {
        agent a { state x, y; }
        agent b { state x, y; }
        param d = 1;
        stage_cost = sq(a.x - c.x) + d;
    }
}

fn main() {
    // The rest of the program uses the type as declared: no follow-on error.
    let _: Box<dyn denmpc::Component> = Box::new(Pair);
    let _ = (Pair::NXI, Pair::NXJ, Pair::P_D, Pair::STATES_I, Pair::STATES_J);
}
