//! Input limits (5.18): u_k^2 - 1 <= 0 for the four velocity references, by each method.

denmpc_macros::constraint! {
    /// |u_k| <= 1 by the relaxed primal barrier (4.119).
    pub struct InputLimitsBarrier {
        control ux, uy, uz, uw;
        inequality limits: controls * controls <= 1, barrier(weight = 1e-3);
    }
}

denmpc_macros::constraint! {
    /// |u_k| <= 1 by auxiliary variables (4.121)-(4.131).
    pub struct InputLimitsAuxiliary {
        control ux, uy, uz, uw;
        inequality limits: controls * controls <= 1, auxiliary(reward = 1e-3);
    }
}

denmpc_macros::constraint! {
    /// |u_k| <= 1 as a soft sigmoid constraint (4.141).
    pub struct InputLimitsSigmoid {
        control ux, uy, uz, uw;
        inequality limits: controls * controls <= 1, sigmoid(kappa_h = 1, kappa_a = 10);
    }
}
