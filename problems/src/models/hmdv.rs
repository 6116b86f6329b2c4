//! Hover model with direction-vector attitude (HMDV, thesis (3.40)).

denmpc_macros::agent! {
    /// HMDV (3.40) with the AR.Drone 2.0 parameters (3.49) and input limits |u| <= 1.
    pub struct HmdvArDrone {
        state x, y, z, ox, oy, vx, vy, vz, wpsi;
        control ux, uy, uz, uw;
        param ax = -0.6, bx = 1.2, ay = -0.6, by = 1.2, az = -1.9, bz = 2.1, apsi = -5, bpsi = 9;
        param q = [1, 1, 1, 1, 1, 0, 0, 0, 0], r = [1, 1, 1, 1];
        param x_des = [0, 0, 0, 1, 0, 0, 0, 0, 0], u_des = [0; 4];
        dynamics {
            x = vx * ox - vy * oy,
            y = vx * oy + vy * ox,
            z = vz,
            ox = -oy * wpsi,
            oy = ox * wpsi,
            vx = ax * vx + bx * ux,
            vy = ay * vy + by * uy,
            vz = az * vz + bz * uz,
            wpsi = apsi * wpsi + bpsi * uw,
        }
        stage_cost = quad(states - x_des, q) + quad(controls - u_des, r);
        inequality input_limits: controls * controls <= 1, barrier(weight = 1e-3);
    }
}
