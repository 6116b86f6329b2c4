//! Physical thrust/torque quadrotor models (thesis §3.2-§3.3).

denmpc_macros::agent! {
    /// Physical model with Euler angles (3.14): global position and velocity, roll, pitch, yaw,
    /// body rates p, q, r; inputs thrust and body torques. Defaults: the §4.4 benchmark.
    pub struct PhysicalEuler {
        state x [m], y [m], z [m], vx [m/s], vy [m/s], vz [m/s], roll [rad], pitch [rad], yaw [rad],
            p [rad/s], q [rad/s], r [rad/s];
        control thrust [N], tau_x [N m], tau_y [N m], tau_z [N m];
        /// Gravity [m/s^2].
        param g = 9.81;
        /// Mass [kg].
        param m = 1;
        /// Principal moments of inertia.
        param ix = 1, iy = 1, iz = 0.5;
        param weight_x = [10, 10, 10, 0, 0, 0, 1, 1, 1, 0, 0, 0], weight_u = [0.1; 4];
        param x_des = [0; 12], u_des = [9.81, 0, 0, 0];
        dynamics {
            x = vx, y = vy, z = vz,
            vx = thrust / m * (cos(roll) * cos(yaw) * sin(pitch) + sin(roll) * sin(yaw)),
            vy = thrust / m * (cos(roll) * sin(pitch) * sin(yaw) - cos(yaw) * sin(roll)),
            vz = thrust / m * cos(pitch) * cos(roll) - g,
            roll = p + (r * cos(roll) + q * sin(roll)) * tan(pitch),
            pitch = q * cos(roll) - r * sin(roll),
            yaw = (r * cos(roll) + q * sin(roll)) / cos(pitch),
            p = (tau_x + q * r * (iy - iz)) / ix,
            q = (tau_y + p * r * (iz - ix)) / iy,
            r = (tau_z + p * q * (ix - iy)) / iz,
        }
        stage_cost = quad(states - x_des, weight_x) + quad(controls - u_des, weight_u);
    }
}

denmpc_macros::agent! {
    /// Physical model with a unit quaternion (3.18): global position and velocity, attitude
    /// quaternion (w, x, y, z), body rates. The rotation matrix is the standard one of a unit
    /// quaternion (the thesis's (2.23) prints two entry pairs with swapped signs, which is not
    /// orthogonal); the quaternion rate is (3.17) with the body rates rotated into G.
    pub struct PhysicalQuat {
        state x [m], y [m], z [m], vx [m/s], vy [m/s], vz [m/s], qw, qx, qy, qz,
            p [rad/s], q [rad/s], r [rad/s];
        control thrust [N], tau_x [N m], tau_y [N m], tau_z [N m];
        param g = 9.81, m = 1, ix = 1, iy = 1, iz = 0.5;
        param weight_x = [10, 10, 10, 0, 0, 0, 1, 1, 1, 1, 0, 0, 0], weight_u = [0.1; 4];
        param x_des = [0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0], u_des = [9.81, 0, 0, 0];
        let rot = [
            [1 - 2 * (sq(qy) + sq(qz)), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)],
            [2 * (qx * qy + qw * qz), 1 - 2 * (sq(qx) + sq(qz)), 2 * (qy * qz - qw * qx)],
            [2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (sq(qx) + sq(qy))],
        ];
        let acc = rot * [0, 0, thrust / m];
        let w_g = rot * [p, q, r];
        let inertia = [ix, iy, iz];
        let omega = [p, q, r];
        let w_dot = ([tau_x, tau_y, tau_z] - cross(omega, inertia * omega)) / inertia;
        let q_dot = 0.5 * [[-qx, -qy, -qz], [qw, qz, -qy], [-qz, qw, qx], [qy, -qx, qw]] * w_g;
        dynamics = [vx, vy, vz, acc[0], acc[1], acc[2] - g,
                    q_dot[0], q_dot[1], q_dot[2], q_dot[3], w_dot[0], w_dot[1], w_dot[2]];
        stage_cost = quad(states - x_des, weight_x) + quad(controls - u_des, weight_u);
    }
}
