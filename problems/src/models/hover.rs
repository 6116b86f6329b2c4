//! Hover models with velocity-reference inputs (thesis §3.4-§3.5): the commercial UAV's inner
//! controller makes each velocity channel a first-order lag `v' = a v + b u`.
//!
//! Units as the thesis labels them (Figure 3.4): positions [m], yaw [rad], velocities [m/s],
//! the velocity references [m/s] and [rad/s] (for the identification they are normalised,
//! (3.54)); the direction vector `(ox, oy)` has none.

denmpc_macros::agent! {
    /// Hover model with yaw attitude (HMY, (3.24)): position, yaw, velocities in the vehicle
    /// frame V1, yaw rate. Row 3 of (3.24) is read as `z' = vz`.
    pub struct Hmy {
        state x [m], y [m], z [m], yaw [rad], vx [m/s], vy [m/s], vz [m/s], wyaw [rad/s];
        control ux [m/s], uy [m/s], uz [m/s], uw [rad/s];
        param ax = -0.6, bx = 1.2, ay = -0.6, by = 1.2, az = -1.9, bz = 2.1, ayaw = -5, byaw = 9;
        param weight_x = [1; 8], weight_u = [1; 4], x_des = [0; 8], u_des = [0; 4];
        dynamics {
            x = vx * cos(yaw) - vy * sin(yaw),
            y = vx * sin(yaw) + vy * cos(yaw),
            z = vz,
            yaw = wyaw,
            vx = ax * vx + bx * ux,
            vy = ay * vy + by * uy,
            vz = az * vz + bz * uz,
            wyaw = ayaw * wyaw + byaw * uw,
        }
        stage_cost = quad(states - x_des, weight_x) + quad(controls - u_des, weight_u);
    }
}

denmpc_macros::agent! {
    /// Reduced hover model with yaw attitude (RHMY, (3.27)): position, yaw, planar velocities;
    /// `z' = bz uz` and `yaw' = ayaw yaw + byaw uw` (ayaw = 0 except in set (7.20)).
    /// Default parameters: set (3.29).
    pub struct Rhmy {
        state x [m], y [m], z [m], yaw [rad], vx [m/s], vy [m/s];
        control ux [m/s], uy [m/s], uz [m/s], uw [rad/s];
        param ax = -0.5092, bx = 1.458, ay = -0.5092, by = 1.458, bz = 1, ayaw = 0, byaw = 1.6;
        param weight_x = [1; 6], weight_u = [1; 4], x_des = [0; 6], u_des = [0; 4];
        /// Set (5.32), identified for §5.4.
        param_set set_5_32 { ax = -0.8799, bx = 3.273, ay = -0.5092, by = 1.458, bz = 0.8827, byaw = 1.265 }
        /// Set (7.20): (5.32) with `yaw' = -0.005879 yaw + 1.265 uw`.
        param_set set_7_20 {
            ax = -0.8799, bx = 3.273, ay = -0.5092, by = 1.458, bz = 0.8827, ayaw = -0.005879, byaw = 1.265
        }
        /// Set (5.57), used for collision avoidance (§5.5).
        param_set set_5_57 { ax = -0.5092, bx = 1.458, ay = -0.5092, by = 1.458, bz = 1, byaw = 1.6 }
        dynamics {
            x = vx * cos(yaw) - vy * sin(yaw),
            y = vx * sin(yaw) + vy * cos(yaw),
            z = bz * uz,
            yaw = ayaw * yaw + byaw * uw,
            vx = ax * vx + bx * ux,
            vy = ay * vy + by * uy,
        }
        stage_cost = quad(states - x_des, weight_x) + quad(controls - u_des, weight_u);
    }
}

denmpc_macros::agent! {
    /// Reduced hover model with direction-vector attitude (RHMDV, (3.37)), with `z' = bz uz`
    /// and `vy' = ay vy + by uy` as in (3.27). Default parameters: set (3.29).
    pub struct Rhmdv {
        state x [m], y [m], z [m], ox, oy, vx [m/s], vy [m/s];
        control ux [m/s], uy [m/s], uz [m/s], uw [rad/s];
        param ax = -0.5092, bx = 1.458, ay = -0.5092, by = 1.458, bz = 1, byaw = 1.6;
        param weight_x = [1; 7], weight_u = [1; 4], x_des = [0, 0, 0, 1, 0, 0, 0], u_des = [0; 4];
        dynamics {
            x = vx * ox - vy * oy,
            y = vx * oy + vy * ox,
            z = bz * uz,
            ox = -oy * byaw * uw,
            oy = ox * byaw * uw,
            vx = ax * vx + bx * ux,
            vy = ay * vy + by * uy,
        }
        stage_cost = quad(states - x_des, weight_x) + quad(controls - u_des, weight_u);
    }
}

denmpc_macros::agent! {
    /// Hover model with direction-vector attitude (HMDV, (3.40)), the main model of chapters
    /// 5-7. Default parameters: AR.Drone 2.0 (3.49), Table 3.2.
    pub struct Hmdv {
        state x [m], y [m], z [m], ox, oy, vx [m/s], vy [m/s], vz [m/s], wyaw [rad/s];
        control ux [m/s], uy [m/s], uz [m/s], uw [rad/s];
        param ax = -0.6, bx = 1.2, ay = -0.6, by = 1.2, az = -1.9, bz = 2.1, ayaw = -5, byaw = 9;
        param weight_x = [1, 1, 1, 1, 1, 0, 0, 0, 0], weight_u = [1; 4];
        param x_des = [0, 0, 0, 1, 0, 0, 0, 0, 0], u_des = [0; 4];
        /// DJI M100 (3.55), Table 3.3, inputs normalised to |u| <= 1 (3.54).
        param_set dji_m100 { ax = -1, bx = 10, ay = -1, by = 10, az = -2, bz = 8, ayaw = -5, byaw = 8 }
        dynamics {
            x = vx * ox - vy * oy,
            y = vx * oy + vy * ox,
            z = vz,
            ox = -oy * wyaw,
            oy = ox * wyaw,
            vx = ax * vx + bx * ux,
            vy = ay * vy + by * uy,
            vz = az * vz + bz * uz,
            wyaw = ayaw * wyaw + byaw * uw,
        }
        stage_cost = quad(states - x_des, weight_x) + quad(controls - u_des, weight_u);
    }
}
