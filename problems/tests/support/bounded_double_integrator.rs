//! The bounded double integrator of `tests/reward_schedule.rs` and
//! `examples/bounded_double_integrator.rs` (one definition, included by path by both).

denmpc_macros::agent! {
    /// Position and speed, driven by the acceleration `a`: from rest at 3 to rest at 0 the
    /// unconstrained optimum asks for an acceleration of about 5.
    pub struct DoubleIntegrator {
        state p, v;
        control a;
        stage_cost = 10 * sq(p) + 1 * sq(v) + 0.1 * sq(a);
        final_cost = 10 * sq(p) + 1 * sq(v);
        dynamics { p = v, v = a }
    }
}

denmpc_macros::constraint! {
    /// |a| <= a_max by auxiliary variables, the DSL's default reward and nu_min.
    pub struct AccelerationBound {
        control a;
        param a_max = 1;
        inequality bound: sq(a) <= sq(a_max), auxiliary();
    }
}
