// The dynamics split over two blocks: one error, at the second.
denmpc_macros::agent! {
    pub struct Robot {
        state x, v;
        control u;
        param k = 2;
        dynamics { x = v }
        dynamics { v = u }
    }
}

fn main() {
    let _ = (Robot::NX, Robot::STATE_X, Robot::P_K);
}
