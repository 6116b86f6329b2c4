//! A cart-pole (not from the thesis): the standard benchmark of swing-up controllers, used to
//! test bounded inputs on a problem whose optimum needs the bound.

denmpc_macros::agent! {
    /// Cart-pole with a point mass at the tip of a massless pole: cart position `p`, pole angle
    /// `theta` from upright (pi: hanging), their rates `v` and `omega`; input the horizontal
    /// force on the cart. Lagrange's equations with tip position (p + l sin theta, l cos theta).
    /// Quadratic tracking cost towards the upright pose.
    pub struct CartPole {
        state p [m], theta [rad], v [m/s], omega [rad/s];
        control force [N];
        /// Cart mass [kg], pole tip mass [kg], pole length [m], gravity [m/s^2].
        param m_cart = 1, m_pole = 0.1, l = 0.8, g = 9.81;
        param weight_x = [1000, 1000, 0.01, 0.01], weight_u = [0.01];
        param weight_final = [1000, 1000, 0.01, 0.01];
        param x_des = [0, 0, 0, 0], u_des = [0];
        let s = sin(theta);
        let c = cos(theta);
        let acc = (force - m_pole * g * s * c + m_pole * l * s * sq(omega)) / (m_cart + m_pole * sq(s));
        dynamics {
            p = v,
            theta = omega,
            v = acc,
            omega = (g * s - c * acc) / l,
        }
        stage_cost = quad(states - x_des, weight_x) + quad(controls - u_des, weight_u);
        final_cost = quad(states - x_des, weight_final);
    }
}

denmpc_macros::constraint! {
    /// |force| <= f_max by auxiliary variables.
    pub struct ForceLimitAuxiliary {
        control force;
        param f_max = 80;
        inequality force_limit: sq(force) <= sq(f_max), auxiliary(reward = 1e-3);
    }
}

denmpc_macros::constraint! {
    /// |force| <= f_max as a user writes a hard bound: auxiliary variables with every option
    /// at its default, so that the closed loop adapts the reward.
    pub struct ForceLimit {
        control force;
        param f_max = 80;
        inequality force_limit: sq(force) <= sq(f_max), auxiliary();
    }
}

denmpc_macros::constraint! {
    /// |force| <= f_max by the relaxed barrier.
    pub struct ForceLimitBarrier {
        control force;
        param f_max = 80;
        inequality force_limit: sq(force) <= sq(f_max), barrier(weight = 1e-3);
    }
}
