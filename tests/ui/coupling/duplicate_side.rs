// The same agent declared twice.
denmpc_macros::coupling! {
    pub struct Pair {
        agent i { state x; }
        agent i { state y; }
        param d = 1;
        stage_cost = sq(i.x) + d;
    }
}

fn main() {
    // The rest of the program uses the type as declared: no follow-on error.
    let _: Box<dyn denmpc::Component> = Box::new(Pair);
    let _ = (Pair::NXI, Pair::NXJ, Pair::P_D, Pair::STATES_I, Pair::STATES_J);
}
