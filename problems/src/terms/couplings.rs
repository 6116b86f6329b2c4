//! Couplings between two agents (thesis chapter 7). Each names only the states it reads, so it
//! binds to any pair of agent types that have them.

denmpc_macros::coupling! {
    /// Formation distance (7.18) as the text intends (the pair keeps `d_des`):
    /// q_d (|p_i - p_j| - d_des)^2. As printed, q_d |p_i - p_j| - d_des is minimal at distance 0.
    pub struct FormationDistance {
        agent i { state x, y, z; }
        agent j { state x, y, z; }
        param q_d = 10, d_des = 1;
        stage_cost = q_d * sq(norm([i.x - j.x, i.y - j.y, i.z - j.z]) - d_des);
    }
}

denmpc_macros::coupling! {
    /// Pairwise collision avoidance (7.45) by the saturation function:
    /// kappa_h / (1 + exp(-kappa_a (d_min^2 - |p_i - p_j|^2))).
    pub struct CollisionAvoidancePair {
        agent i { state x, y, z; }
        agent j { state x, y, z; }
        param d_min = 1.5, kappa_h = 4, kappa_a = 2;
        stage_cost = kappa_h * sig(sq(d_min) - norm2([i.x - j.x, i.y - j.y, i.z - j.z]), kappa_a);
    }
}

denmpc_macros::coupling! {
    /// Camera facing (7.54): agent j hovers `d_des` in front of agent i, facing it:
    /// q_o |o_j + o_i|^2 + q_d |p_j - p_i - d_des [o_ix, o_iy, 0]|^2
    /// (the thesis prints [o_ix, o_ix, 0]; the scheme of Figure 7.15 needs [o_ix, o_iy, 0]).
    pub struct CameraFacing {
        agent i { state x, y, z, ox, oy; }
        agent j { state x, y, z, ox, oy; }
        param q_o = 1, q_d = 1, d_des = 1.5;
        stage_cost = q_o * norm2([j.ox + i.ox, j.oy + i.oy])
            + q_d * norm2([j.x - i.x - d_des * i.ox, j.y - i.y - d_des * i.oy, j.z - i.z]);
    }
}

denmpc_macros::coupling! {
    /// Agent i keeps agent j in its camera cone (5.71)-(5.74); acts on i only (§7.5.2).
    #[acts_on(i)]
    pub struct SensorConePair {
        agent i { state x, y, z, ox, oy; }
        agent j { state x, y, z; }
        param ds = 0.17, alpha_fov = 0.5, beta_fov = 0.5;
        param kappa_h = 0.4, kappa_g = 0.01, kappa_a = 2;
        let v1_from_g = [[i.ox, i.oy, 0, 0], [-i.oy, i.ox, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
            * [[1, 0, 0, -i.x], [0, 1, 0, -i.y], [0, 0, 1, -i.z], [0, 0, 0, 1]];
        let s_from_v1 = [[cos(beta_fov), 0, -sin(beta_fov), 0], [0, 1, 0, 0],
                         [sin(beta_fov), 0, cos(beta_fov), 0], [0, 0, 0, 1]]
            * [[1, 0, 0, -ds], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]];
        let s = s_from_v1 * v1_from_g * [j.x, j.y, j.z, 1];
        let (sx, sy, sz) = (s[0], s[1], s[2]);
        stage_cost = kappa_h * (sig(-sx, kappa_a) * (1 + kappa_g * (sq(sx) + sq(sy) + sq(sz)))
            + sig(sq(sy) + sq(sz) - sq(sx * sin(alpha_fov)), kappa_a) * sig(sx, kappa_a)
                * (1 + kappa_g * (sq(sy) + sq(sz))));
    }
}

denmpc_macros::coupling! {
    /// Minimum distance to agent j (5.80), acting on i only.
    #[acts_on(i)]
    pub struct MinDistancePair {
        agent i { state x, y, z; }
        agent j { state x, y, z; }
        param d_min = 1, kappa_h = 1.5, kappa_g = 1e-3, kappa_a = 3;
        let d2 = norm2([i.x - j.x, i.y - j.y, i.z - j.z]);
        stage_cost = sig(sq(d_min) - d2, kappa_a) * (kappa_h - kappa_g * d2);
    }
}

denmpc_macros::coupling! {
    /// Maximum distance to agent j (5.86), acting on i only.
    #[acts_on(i)]
    pub struct MaxDistancePair {
        agent i { state x, y, z; }
        agent j { state x, y, z; }
        param d_max = 2, kappa_h = 1.5, kappa_g = 1e-4, kappa_a = 3;
        let d2 = norm2([i.x - j.x, i.y - j.y, i.z - j.z]);
        stage_cost = sig(d2 - sq(d_max), kappa_a) * (kappa_h + kappa_g * d2);
    }
}
