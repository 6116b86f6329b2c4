//! Potential functions of chapter 5 against an object at a parameter position `p_o`.
//!
//! The thesis writes the switching conditions of (5.76)-(5.86) as `0 <= c`; the potentials here
//! are oriented so that they penalise what the text describes: being closer than `d_min`
//! (Figure 5.29a) and farther than `d_max` (cohesion, Figure 5.30).

denmpc_macros::constraint! {
    /// Collision avoidance with a static obstacle by the sigmoid (5.55):
    /// kappa_h / (1 + exp(-kappa_a (d_des^2 - |p_o - p|^2))).
    pub struct ObstacleAvoidance {
        state x, y, z;
        param p_o = [0, 0, 1], d_des = 1, kappa_h = 3, kappa_a = 6;
        stage_cost = kappa_h * sig(sq(d_des) - norm2(p_o - [x, y, z]), kappa_a);
    }
}

denmpc_macros::constraint! {
    /// Minimum distance with gradient (5.80):
    /// sig(d_min^2 - |p_o - p|^2, kappa_a) (kappa_h - kappa_g |p_o - p|^2).
    pub struct MinDistance {
        state x, y, z;
        param p_o = [0, 0, 1], d_min = 1, kappa_h = 1.5, kappa_g = 1e-3, kappa_a = 3;
        let d2 = norm2(p_o - [x, y, z]);
        stage_cost = sig(sq(d_min) - d2, kappa_a) * (kappa_h - kappa_g * d2);
    }
}

denmpc_macros::constraint! {
    /// Maximum distance (cohesion) (5.86):
    /// sig(|p_o - p|^2 - d_max^2, kappa_a) (kappa_h + kappa_g |p_o - p|^2).
    pub struct MaxDistance {
        state x, y, z;
        param p_o = [0, 0, 1], d_max = 2, kappa_h = 1.5, kappa_g = 1e-4, kappa_a = 3;
        let d2 = norm2(p_o - [x, y, z]);
        stage_cost = sig(d2 - sq(d_max), kappa_a) * (kappa_h + kappa_g * d2);
    }
}

denmpc_macros::constraint! {
    /// Sensor cone (5.71) in sigmoid form, with the object `p_o` transformed into the sensor
    /// frame by the chain (5.72)-(5.74): G -> V1 (direction vector), V1 -> S (offset `ds` along
    /// x, inclination `beta_fov`). `kappa_h` scales the whole potential.
    pub struct SensorCone {
        state x, y, z, ox, oy;
        param p_o = [0, 0, 1], ds = 0.17, alpha_fov = 0.5, beta_fov = 0.5;
        param kappa_h = 0.4, kappa_g = 0.01, kappa_a = 2;
        let v1_from_g = [[ox, oy, 0, 0], [-oy, ox, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
            * [[1, 0, 0, -x], [0, 1, 0, -y], [0, 0, 1, -z], [0, 0, 0, 1]];
        let s_from_v1 = [[cos(beta_fov), 0, -sin(beta_fov), 0], [0, 1, 0, 0],
                         [sin(beta_fov), 0, cos(beta_fov), 0], [0, 0, 0, 1]]
            * [[1, 0, 0, -ds], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]];
        let s = s_from_v1 * v1_from_g * [p_o[0], p_o[1], p_o[2], 1];
        let (sx, sy, sz) = (s[0], s[1], s[2]);
        stage_cost = kappa_h * (sig(-sx, kappa_a) * (1 + kappa_g * (sq(sx) + sq(sy) + sq(sz)))
            + sig(sq(sy) + sq(sz) - sq(sx * sin(alpha_fov)), kappa_a) * sig(sx, kappa_a)
                * (1 + kappa_g * (sq(sy) + sq(sz))));
    }
}

/// The object `p_o` in the sensor frame S of a UAV at `p` with direction vector `o`: the chain
/// (5.72)-(5.73) that [`SensorCone`] and `SensorConePair` evaluate (G -> V1 by position and
/// direction vector, V1 -> S by the offset `ds` along V1x and the inclination `beta_fov`, which
/// tilts the sensor axis downwards: it is `[cos beta, 0, -sin beta]` in V1).
pub fn sensor_frame(p: [f64; 3], o: [f64; 2], p_o: [f64; 3], ds: f64, beta_fov: f64) -> [f64; 3] {
    let d = [p_o[0] - p[0], p_o[1] - p[1], p_o[2] - p[2]];
    let v = [
        o[0] * d[0] + o[1] * d[1] - ds,
        -o[1] * d[0] + o[0] * d[1],
        d[2],
    ];
    let (s, c) = beta_fov.sin_cos();
    [c * v[0] - s * v[2], v[1], s * v[0] + c * v[2]]
}

/// The absolute tracking angle (5.96)/(7.43) between the sensor axis and the object at `s`
/// (sensor frame, [`sensor_frame`]): `|arccos(s_x / |s|)|`, in `[0, pi]`.
pub fn tracking_angle(s: [f64; 3]) -> f64 {
    let n = (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt();
    (s[0] / n).clamp(-1.0, 1.0).acos()
}
