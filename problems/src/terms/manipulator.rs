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

/// The MUAV arm geometry of Table 6.1 (metres): arm base in the body frame, tool offset in
/// E-aligned coordinates, link lengths. The defaults of [`EndEffectorTracking`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmGeometry {
    /// Arm base position in the body frame B.
    pub mount: [f64; 3],
    /// Tool offset (frame EF to E) in E-aligned coordinates.
    pub tool: [f64; 3],
    /// DH link lengths a0, a1, a2.
    pub a: [f64; 3],
}

impl Default for ArmGeometry {
    fn default() -> Self {
        Self {
            mount: [0.02, 0.0, -0.13],
            tool: [-0.02, 0.0, -0.16],
            a: [0.0, 0.071, 0.102],
        }
    }
}

/// The end-effector position (6.8) of the chain [`EndEffectorTracking`] evaluates, for a UAV at
/// `p` with direction vector `o`, pitch `pitch` (roll 0) and joint angles `theta1`, `theta2`.
/// At `theta1 + theta2 = pi/2` the arm points forward and E is parallel to B (end-effector
/// pitch (6.14) `pi/2 - theta1 - theta2 + pitch`).
pub fn end_effector_position(
    p: [f64; 3],
    o: [f64; 2],
    pitch: f64,
    theta1: f64,
    theta2: f64,
    g: &ArmGeometry,
) -> [f64; 3] {
    let (s1, c1) = theta1.sin_cos();
    let (s12, c12) = (theta1 + theta2).sin_cos();
    let [tx, ty, tz] = g.tool;
    // Joint 1 frame J1 (= M shifted by a0): the links (6.4) and the tool offset (6.5), whose
    // EF coordinates are (tx, tz, -ty).
    let m = [
        g.a[0] + g.a[1] * c1 + g.a[2] * c12 + c12 * tx - s12 * tz,
        g.a[1] * s1 + g.a[2] * s12 + s12 * tx + c12 * tz,
        -ty,
    ];
    // M -> B (6.2): xM -> -zB, yM -> xB, zM -> -yB.
    let b = [m[1] + g.mount[0], -m[2] + g.mount[1], -m[0] + g.mount[2]];
    // B -> V: pitch about y, then yaw from the direction vector.
    let (sp, cp) = pitch.sin_cos();
    let v = [cp * b[0] + sp * b[2], b[1], -sp * b[0] + cp * b[2]];
    [
        p[0] + o[0] * v[0] - o[1] * v[1],
        p[1] + o[1] * v[0] + o[0] * v[1],
        p[2] + v[2],
    ]
}
