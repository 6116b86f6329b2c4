//! The plain-Rust geometry the scenarios use in their hooks and checks (sensor frame, tracking
//! angle, end-effector forward kinematics) agrees with the DSL terms the controller optimises.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};

use denmpc_problems::terms::{
    ArmGeometry, EndEffectorTracking, SensorCone, end_effector_position, pitch_ik, sensor_frame,
    tracking_angle,
};

/// A small deterministic generator of points in `[-1, 1]`.
fn points(n: usize) -> impl Iterator<Item = [f64; 8]> {
    let mut s = 0x2545_f491_4f6c_dd1d_u64;
    (0..n).map(move |_| {
        std::array::from_fn(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        })
    })
}

fn sig(c: f64, a: f64) -> f64 {
    1.0 / (1.0 + (-a * c).exp())
}

#[test]
fn sensor_frame_matches_the_dsl_cone() {
    for r in points(200) {
        let yaw = 3.0 * r[3];
        let (p, o) = ([r[0], r[1], 1.0 + r[2]], [yaw.cos(), yaw.sin()]);
        let p_o = [2.0 * r[4], 2.0 * r[5], 1.0 + r[6]];
        let (ds, alpha, beta, kh, kg, ka): (f64, f64, f64, f64, f64, f64) =
            (0.17, 0.5, 0.5 + 0.2 * r[7], 0.4, 0.01, 2.0);
        let s = sensor_frame(p, o, p_o, ds, beta);
        let [sx, sy, sz] = s;
        // (5.71) in sigmoid form, scaled by kappa_h (5.87).
        let want = kh
            * (sig(-sx, ka) * (1.0 + kg * (sx * sx + sy * sy + sz * sz))
                + sig(sy * sy + sz * sz - (sx * alpha.sin()).powi(2), ka)
                    * sig(sx, ka)
                    * (1.0 + kg * (sy * sy + sz * sz)));
        let params = [p_o[0], p_o[1], p_o[2], ds, alpha, beta, kh, kg, ka];
        let x = [p[0], p[1], p[2], o[0], o[1]];
        let got = SensorCone::stage_cost(0.0, &x, &[], &params);
        assert!((got - want).abs() < 1e-12, "{got} vs {want} at {r:?}");
    }
}

#[test]
fn sensor_axis_points_forward_and_down() {
    // An object on the inclined axis, 1 m from the sensor, is at angle 0.
    let (ds, beta): (f64, f64) = (0.17, 0.5);
    let p_o = [ds + beta.cos(), 0.0, 1.0 - beta.sin()];
    let s = sensor_frame([0.0, 0.0, 1.0], [1.0, 0.0], p_o, ds, beta);
    assert!((s[0] - 1.0).abs() < 1e-12 && s[1].abs() < 1e-12 && s[2].abs() < 1e-12);
    assert!(tracking_angle(s) < 1e-6);
    // Straight behind: pi.
    let s = sensor_frame([0.0, 0.0, 1.0], [0.0, 1.0], [0.0, -3.0, 1.0], 0.0, 0.0);
    assert!((tracking_angle(s) - std::f64::consts::PI).abs() < 1e-9);
}

#[test]
fn forward_kinematics_matches_the_dsl_chain() {
    let g = ArmGeometry::default();
    for r in points(200) {
        let yaw = 3.0 * r[3];
        let (p, o) = ([r[0], r[1], 1.0 + r[2]], [yaw.cos(), yaw.sin()]);
        let (t1, t2, pitch) = (1.5 * r[4], 1.5 * r[5], 0.3 * r[6]);
        let pe = end_effector_position(p, o, pitch, t1, t2, &g);
        let offset = [0.3, -0.2, 0.1 * r[7]];
        let mut params = EndEffectorTracking::DEFAULT_PARAMS;
        for d in 0..3 {
            params[EndEffectorTracking::P_P_DES.start + d] = pe[d] + offset[d];
        }
        params[EndEffectorTracking::P_THETA1.start] = t1;
        params[EndEffectorTracking::P_THETA2.start] = t2;
        params[EndEffectorTracking::P_PITCH.start] = pitch;
        let x = [p[0], p[1], p[2], o[0], o[1]];
        // q_ee = I, q_o = 0: the cost is the squared offset.
        let got = EndEffectorTracking::stage_cost(0.0, &x, &[], &params);
        let want: f64 = offset.iter().map(|e| e * e).sum();
        assert!((got - want).abs() < 1e-12, "{got} vs {want} at {r:?}");
    }
}

#[test]
fn forward_kinematics_geometry() {
    let g = ArmGeometry::default();
    // Arm straight down (theta = 0): below the mount by a1 + a2 + tool x, tool z forward.
    let pe = end_effector_position([0.0; 3], [1.0, 0.0], 0.0, 0.0, 0.0, &g);
    let want = [0.02 - 0.16, 0.0, -0.13 - 0.071 - 0.102 + 0.02];
    for d in 0..3 {
        assert!((pe[d] - want[d]).abs() < 1e-12, "{pe:?} vs {want:?}");
    }
    // The pitch IK (6.15) for a level end effector: theta1 = theta2 = pi/4, the second link
    // horizontal, the tool hanging 16 cm below it.
    let t = pitch_ik(0.0, 0.0);
    assert!((t - FRAC_PI_4).abs() < 1e-12);
    let pe = end_effector_position([0.0; 3], [0.0, 1.0], 0.0, t, t, &g);
    let fwd = 0.071 * FRAC_PI_4.sin() + 0.102 - 0.02 + 0.02;
    let down = -0.13 - 0.071 * FRAC_PI_4.cos() - 0.16;
    // Yaw pi/2: forward is +y.
    assert!(pe[0].abs() < 1e-12 && (pe[1] - fwd).abs() < 1e-12 && (pe[2] - down).abs() < 1e-12);
    // End-effector pitch (6.14): pi/2 - theta1 - theta2 + pitch.
    assert!((FRAC_PI_2 - 2.0 * pitch_ik(0.5, 0.1) + 0.1 - 0.5).abs() < 1e-12);
}
