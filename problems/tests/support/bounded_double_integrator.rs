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

denmpc_macros::agent! {
    /// A mass on a damped spring (stiffness 1, damping 0.1, unit mass) driven by the force
    /// `f`, from rest at 2 to rest at the origin: unconstrained the closed loop moves at up
    /// to 7.7, so a speed bound below that is pressed while the mass travels.
    pub struct MassSpring {
        state p, v;
        control f;
        stage_cost = 10 * sq(p) + 0.1 * sq(v) + 0.01 * sq(f);
        final_cost = 10 * sq(p) + 0.1 * sq(v);
        dynamics { p = v, v = f - p - 0.1 * v }
    }
}

denmpc_macros::constraint! {
    /// |v| <= v_max by auxiliary variables, the DSL's default reward and nu_min: a state
    /// bound (the force enters it only through the dynamics).
    pub struct SpeedBound {
        state v;
        param v_max = 2;
        inequality speed: sq(v) <= sq(v_max), auxiliary();
    }
}
