//! The aerial manipulator (MUAV) terms of chapter 6 on an HMDV agent.

denmpc_macros::constraint! {
    /// End-effector position tracking (6.10)/(7.53) with the forward kinematics (6.8) written as
    /// its transform chain (6.1)-(6.5): UAV position, attitude (yaw from the direction vector,
    /// measured pitch `pitch`), arm mount (6.2), base link (6.3), two DH joints (6.4) and the
    /// tool frame (6.5). Arm geometry from Table 6.1 (metres). The joint angles are parameters,
    /// set by the pitch inverse kinematics (6.15) (see `pitch_ik`).
    pub struct EndEffectorTracking {
        state x, y, z, ox, oy;
        /// Desired end-effector position.
        param p_des = [0, 0, 1];
        /// Weights Q_ee,p (position) and Q_ee,o (direction vector, (7.53)).
        param q_ee = [1, 1, 1], q_o = [0, 0], o_des = [1, 0];
        param theta1 = 0, theta2 = 0, pitch = 0;
        param mount = [0.02, 0, -0.13], tool = [-0.02, 0, -0.16], a0 = 0, a1 = 0.071, a2 = 0.102;
        let dh = |theta, a| [[cos(theta), -sin(theta), 0, a * cos(theta)],
                             [sin(theta), cos(theta), 0, a * sin(theta)],
                             [0, 0, 1, 0], [0, 0, 0, 1]];
        let g_from_v = [[1, 0, 0, x], [0, 1, 0, y], [0, 0, 1, z], [0, 0, 0, 1]];
        let v_from_b = [[ox, -oy, 0, 0], [oy, ox, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
            * [[cos(pitch), 0, sin(pitch), 0], [0, 1, 0, 0], [-sin(pitch), 0, cos(pitch), 0], [0, 0, 0, 1]];
        let b_from_m = [[0, 1, 0, mount[0]], [0, 0, -1, mount[1]], [-1, 0, 0, mount[2]], [0, 0, 0, 1]];
        let m_from_j1 = [[1, 0, 0, a0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]];
        let ef_from_e = [[1, 0, 0, tool[0]], [0, 0, 1, tool[2]], [0, -1, 0, -tool[1]], [0, 0, 0, 1]];
        let g_from_e = g_from_v * v_from_b * b_from_m * m_from_j1 * dh(theta1, a1) * dh(theta2, a2) * ef_from_e;
        let p_e = [g_from_e[0][3], g_from_e[1][3], g_from_e[2][3]];
        stage_cost = quad(p_des - p_e, q_ee) + quad(o_des - [ox, oy], q_o);
    }
}

denmpc_macros::constraint! {
    /// Heading to the object (6.9): the direction vector tracks the xy-projection of
    /// p_P - p (normalised), 0.5 q_psi |(p_P - p)_xy / d_xy - o|^2.
    pub struct HeadingToObject {
        state x, y, ox, oy;
        param p_obj = [0, 0], q_psi = 0;
        let dxy = norm(p_obj - [x, y]);
        stage_cost = 0.5 * q_psi * (sq((p_obj[0] - x) / dxy - ox) + sq((p_obj[1] - y) / dxy - oy));
    }
}

/// Pitch inverse kinematics (6.15) under theta1 = theta2: the joint angle that gives the
/// end-effector pitch `pitch_e_des` at UAV pitch `pitch` (radians).
pub fn pitch_ik(pitch_e_des: f64, pitch: f64) -> f64 {
    -(pitch_e_des - pitch - std::f64::consts::FRAC_PI_2) / 2.0
}
