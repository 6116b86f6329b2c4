//! Thesis models built directly with the engine's API (no DSL), shared by the engine's tests,
//! its demo example and its benchmark. Equation numbers refer to the thesis.
#![allow(dead_code)]

use denmpc_codegen::{Function, Graph, Id, VectorId};

/// The arguments every stage function of an agent takes.
pub struct AgentVectors {
    pub t: Id,
    pub x: VectorId,
    pub u: VectorId,
    pub p: VectorId,
    pub lambda: VectorId,
}

/// A model: dynamics and stage cost over declared vectors.
pub struct Model {
    pub name: &'static str,
    pub vectors: AgentVectors,
    pub f: Vec<Id>,
    pub stage_cost: Id,
}

fn vectors(g: &mut Graph, nx: usize, nu: usize, np: usize) -> AgentVectors {
    let t = g.scalar("t");
    AgentVectors {
        t,
        x: g.vector("x", nx),
        u: g.vector("u", nu),
        p: g.vector("p", np),
        lambda: g.vector("lambda", nx),
    }
}

/// `(a - b)^T diag(w) (a - b)`.
pub fn weighted_error(g: &mut Graph, a: &[Id], b: &[Id], w: &[Id]) -> Id {
    let terms: Vec<Id> = a
        .iter()
        .zip(b)
        .zip(w)
        .map(|((&a, &b), &w)| {
            let e = g.sub(a, b);
            let e2 = g.powi(e, 2);
            g.mul(w, e2)
        })
        .collect();
    g.sum(&terms)
}

/// Tracking cost (5.16) with parameters laid out as `[q (nx), r (nu), x_des (nx), u_des (nu)]`
/// starting at `offset` in `p`.
fn tracking_cost(g: &mut Graph, v: &AgentVectors, nx: usize, nu: usize, offset: usize) -> Id {
    let x = g.vars(v.x);
    let u = g.vars(v.u);
    let p: Vec<Id> = g.vars(v.p);
    let q = &p[offset..offset + nx];
    let r = &p[offset + nx..offset + nx + nu];
    let x_des = &p[offset + nx + nu..offset + 2 * nx + nu];
    let u_des = &p[offset + 2 * nx + nu..offset + 2 * nx + 2 * nu];
    let lx = weighted_error(g, &x, x_des, q);
    let lu = weighted_error(g, &u, u_des, r);
    g.add(lx, lu)
}

/// HMDV (3.40): x = (x, y, z, ox, oy, vx, vy, vz, wpsi), u = (ux, uy, uz, uw),
/// p = (ax, bx, ay, by, az, bz, apsi, bpsi, q[9], r[4], x_des[9], u_des[4]).
pub fn hmdv() -> (Graph, Model) {
    let mut g = Graph::new();
    let v = vectors(&mut g, 9, 4, 8 + 2 * 13);
    let x = g.vars(v.x);
    let u = g.vars(v.u);
    let p = g.vars(v.p);
    let (ox, oy, vx, vy, vz, w) = (x[3], x[4], x[5], x[6], x[7], x[8]);
    let pt1 = |g: &mut Graph, a: Id, s: Id, b: Id, inp: Id| {
        let l = g.mul(a, s);
        let r = g.mul(b, inp);
        g.add(l, r)
    };
    let vxo = g.mul(vx, ox);
    let vyo = g.mul(vy, oy);
    let vxoy = g.mul(vx, oy);
    let vyox = g.mul(vy, ox);
    let f = vec![
        g.sub(vxo, vyo),
        g.add(vxoy, vyox),
        vz,
        {
            let m = g.mul(oy, w);
            g.neg(m)
        },
        g.mul(ox, w),
        pt1(&mut g, p[0], vx, p[1], u[0]),
        pt1(&mut g, p[2], vy, p[3], u[1]),
        pt1(&mut g, p[4], vz, p[5], u[2]),
        pt1(&mut g, p[6], w, p[7], u[3]),
    ];
    let stage_cost = tracking_cost(&mut g, &v, 9, 4, 8);
    let m = Model {
        name: "hmdv",
        vectors: v,
        f,
        stage_cost,
    };
    (g, m)
}

/// Physical model with Euler angles (3.14): x = (x, y, z, vx, vy, vz, roll, pitch, yaw, p, q, r),
/// u = (thrust, torque x, y, z), p = (g, m, Ix, Iy, Iz, q[12], r[4], x_des[12], u_des[4]).
pub fn physical_euler() -> (Graph, Model) {
    let mut g = Graph::new();
    let v = vectors(&mut g, 12, 4, 5 + 2 * 16);
    let x = g.vars(v.x);
    let u = g.vars(v.u);
    let p = g.vars(v.p);
    let (grav, m, ix, iy, iz) = (p[0], p[1], p[2], p[3], p[4]);
    let (phi, theta, psi, wp, wq, wr) = (x[6], x[7], x[8], x[9], x[10], x[11]);
    let (sf, cf) = (g.sin(phi), g.cos(phi));
    let (st, ct, tt) = (g.sin(theta), g.cos(theta), g.tan(theta));
    let (sp, cp) = (g.sin(psi), g.cos(psi));
    let thrust = g.div(u[0], m);
    // v̇x = Γ/m (cos φ cos ψ sin θ + sin φ sin ψ)
    let a1 = g.mul(cf, cp);
    let a1 = g.mul(a1, st);
    let a2 = g.mul(sf, sp);
    let ax = g.add(a1, a2);
    let ax = g.mul(thrust, ax);
    // v̇y = Γ/m (−cos ψ sin φ + cos φ sin θ sin ψ)
    let b1 = g.mul(cp, sf);
    let b2 = g.mul(cf, st);
    let b2 = g.mul(b2, sp);
    let ay = g.sub(b2, b1);
    let ay = g.mul(thrust, ay);
    // v̇z = −g + Γ/m cos θ cos φ
    let c1 = g.mul(ct, cf);
    let c1 = g.mul(thrust, c1);
    let az = g.sub(c1, grav);
    // Euler angle rates.
    let rc = g.mul(wr, cf);
    let qs = g.mul(wq, sf);
    let rcqs = g.add(rc, qs);
    let d1 = g.mul(rcqs, tt);
    let droll = g.add(wp, d1);
    let qc = g.mul(wq, cf);
    let rs = g.mul(wr, sf);
    let dpitch = g.sub(qc, rs);
    let dyaw = g.div(rcqs, ct);
    // Body rates.
    let iyz = g.sub(iy, iz);
    let qr = g.mul(wq, wr);
    let e1 = g.mul(qr, iyz);
    let e1 = g.add(u[1], e1);
    let dp = g.div(e1, ix);
    let izx = g.sub(iz, ix);
    let pr = g.mul(wp, wr);
    let e2 = g.mul(pr, izx);
    let e2 = g.add(u[2], e2);
    let dq = g.div(e2, iy);
    let ixy = g.sub(ix, iy);
    let pq = g.mul(wp, wq);
    let e3 = g.mul(pq, ixy);
    let e3 = g.add(u[3], e3);
    let dr = g.div(e3, iz);
    let f = vec![
        x[3], x[4], x[5], ax, ay, az, droll, dpitch, dyaw, dp, dq, dr,
    ];
    let stage_cost = tracking_cost(&mut g, &v, 12, 4, 5);
    let m = Model {
        name: "physical_euler",
        vectors: v,
        f,
        stage_cost,
    };
    (g, m)
}

/// A 4x4 homogeneous transform of expressions, row major.
pub type Transform = [[Id; 4]; 4];

pub fn transform(g: &mut Graph, rows: [[f64; 4]; 4]) -> Transform {
    rows.map(|r| r.map(|c| g.constant(c)))
}

pub fn matmul(g: &mut Graph, a: &Transform, b: &Transform) -> Transform {
    let mut out = *a;
    for i in 0..4 {
        for j in 0..4 {
            let col: Vec<Id> = (0..4).map(|k| b[k][j]).collect();
            out[i][j] = g.dot(&a[i], &col);
        }
    }
    out
}

/// Sensor cone (5.71) with the sensor-frame transform (5.72)-(5.74), as a stage cost of the
/// RHMDV agent (x = x, y, z, ox, oy, vx, vy) tracking the object at `p[0..3]`;
/// p = (xo, yo, zo, ds, alpha_fov, beta_fov, kH, kG, kA).
pub fn sensor_cone() -> (Graph, Model) {
    let mut g = Graph::new();
    let v = vectors(&mut g, 7, 4, 9);
    let x = g.vars(v.x);
    let p = g.vars(v.p);
    let (ox, oy) = (x[3], x[4]);
    let (ds, alpha, beta, kh, kg, ka) = (p[3], p[4], p[5], p[6], p[7], p[8]);
    let zero = g.constant(0.0);
    let one = g.constant(1.0);
    let (mx, my, mz) = (g.neg(x[0]), g.neg(x[1]), g.neg(x[2]));
    let moy = g.neg(oy);
    // (5.72): V1 <- G, rotation by the direction vector after translation by -p.
    let rot: Transform = [
        [ox, oy, zero, zero],
        [moy, ox, zero, zero],
        [zero, zero, one, zero],
        [zero, zero, zero, one],
    ];
    let trans: Transform = [
        [one, zero, zero, mx],
        [zero, one, zero, my],
        [zero, zero, one, mz],
        [zero, zero, zero, one],
    ];
    let v1_g = matmul(&mut g, &rot, &trans);
    // (5.73): S <- V1, translation by ds along x, then rotation by the inclination beta.
    let (sb, cb) = (g.sin(beta), g.cos(beta));
    let msb = g.neg(sb);
    let mds = g.neg(ds);
    let tilt: Transform = [
        [cb, zero, msb, zero],
        [zero, one, zero, zero],
        [sb, zero, cb, zero],
        [zero, zero, zero, one],
    ];
    let shift: Transform = [
        [one, zero, zero, mds],
        [zero, one, zero, zero],
        [zero, zero, one, zero],
        [zero, zero, zero, one],
    ];
    let s_v1 = matmul(&mut g, &tilt, &shift);
    let s_g = matmul(&mut g, &s_v1, &v1_g);
    // (5.74): object in sensor coordinates.
    let po = [p[0], p[1], p[2], one];
    let s: Vec<Id> = (0..3).map(|i| g.dot(&s_g[i], &po)).collect();
    let (sx, sy, sz) = (s[0], s[1], s[2]);
    // (5.71) with sigmoids (5.72 text): sig(-Sx)(1 + kG |S|^2) + sig(cin1) sig(Sx) (1 + kG (Sy^2 + Sz^2)).
    let sx2 = g.powi(sx, 2);
    let sy2 = g.powi(sy, 2);
    let sz2 = g.powi(sz, 2);
    let syz = g.add(sy2, sz2);
    let all = g.add(sx2, syz);
    let msx = g.neg(sx);
    let behind = g.sig(msx, ka);
    let kall = g.mul(kg, all);
    let w1 = g.add(one, kall);
    let t1 = g.mul(behind, w1);
    let sa = g.sin(alpha);
    let sxa = g.mul(sx, sa);
    let sxa2 = g.powi(sxa, 2);
    let cin1 = g.sub(syz, sxa2);
    let outside = g.sig(cin1, ka);
    let front = g.sig(sx, ka);
    let kyz = g.mul(kg, syz);
    let w2 = g.add(one, kyz);
    let t2 = g.mul(outside, front);
    let t2 = g.mul(t2, w2);
    let cone = g.add(t1, t2);
    let stage_cost = g.mul(kh, cone);
    let f = Vec::new();
    let m = Model {
        name: "sensor_cone",
        vectors: v,
        f,
        stage_cost,
    };
    (g, m)
}

/// Unit-quaternion rotation (2.23) (standard convention, body to world) as a transform.
fn quaternion_transform(g: &mut Graph, q: [Id; 4]) -> Transform {
    let [w, x, y, z] = q;
    let one = g.constant(1.0);
    let two = g.constant(2.0);
    let zero = g.constant(0.0);
    let prod = |g: &mut Graph, a: Id, b: Id| {
        let m = g.mul(a, b);
        g.mul(two, m)
    };
    let sq = |g: &mut Graph, a: Id, b: Id| {
        let a2 = g.powi(a, 2);
        let b2 = g.powi(b, 2);
        let s = g.add(a2, b2);
        let s = g.mul(two, s);
        g.sub(one, s)
    };
    let (xy, wz, xz, wy, yz, wx) = (
        prod(g, x, y),
        prod(g, w, z),
        prod(g, x, z),
        prod(g, w, y),
        prod(g, y, z),
        prod(g, w, x),
    );
    [
        [sq(g, y, z), g.sub(xy, wz), g.add(xz, wy), zero],
        [g.add(xy, wz), sq(g, x, z), g.sub(yz, wx), zero],
        [g.sub(xz, wy), g.add(yz, wx), sq(g, x, y), zero],
        [zero, zero, zero, one],
    ]
}

/// DH joint (6.4): rotation by theta about z and translation a along the rotated x axis.
fn joint(g: &mut Graph, theta: Id, a: Id) -> Transform {
    let (s, c) = (g.sin(theta), g.cos(theta));
    let ms = g.neg(s);
    let zero = g.constant(0.0);
    let one = g.constant(1.0);
    let ac = g.mul(a, c);
    let as_ = g.mul(a, s);
    [
        [c, ms, zero, ac],
        [s, c, zero, as_],
        [zero, zero, one, zero],
        [zero, zero, zero, one],
    ]
}

/// MUAV end-effector position (6.8) from its transform chain (6.1)-(6.5):
/// x = (x, y, z, qw, qx, qy, qz, theta1, theta2),
/// p = (xM, yM, zM, xE, yE, zE, a0, a1, a2) (Table 6.1).
/// Returns the graph, the state vector, the parameter vector and the three position entries.
pub fn muav_end_effector() -> (Graph, VectorId, VectorId, [Id; 3]) {
    let mut g = Graph::new();
    let xv = g.vector("x", 9);
    let pv = g.vector("p", 9);
    let x = g.vars(xv);
    let p = g.vars(pv);
    let zero = g.constant(0.0);
    let one = g.constant(1.0);
    let m_one = g.constant(-1.0);
    // (6.1)
    let position: Transform = [
        [one, zero, zero, x[0]],
        [zero, one, zero, x[1]],
        [zero, zero, one, x[2]],
        [zero, zero, zero, one],
    ];
    // (2.23)
    let body = quaternion_transform(&mut g, [x[3], x[4], x[5], x[6]]);
    // (6.2)
    let mount: Transform = [
        [zero, one, zero, p[0]],
        [zero, zero, m_one, p[1]],
        [m_one, zero, zero, p[2]],
        [zero, zero, zero, one],
    ];
    // (6.3)
    let base: Transform = [
        [one, zero, zero, p[6]],
        [zero, one, zero, zero],
        [zero, zero, one, zero],
        [zero, zero, zero, one],
    ];
    // (6.4)
    let j1 = joint(&mut g, x[7], p[7]);
    let j2 = joint(&mut g, x[8], p[8]);
    // (6.5)
    let m_ye = g.neg(p[4]);
    let tool: Transform = [
        [one, zero, zero, p[3]],
        [zero, zero, one, p[5]],
        [zero, m_one, zero, m_ye],
        [zero, zero, zero, one],
    ];
    let mut t = position;
    for next in [body, mount, base, j1, j2, tool] {
        t = matmul(&mut g, &t, &next);
    }
    (g, xv, pv, [t[0][3], t[1][3], t[2][3]])
}

/// The atomic functions of Table 7.1 that an agent's dynamics and stage cost give, plus the
/// fused stage kernel, each with the op count of the scalar whose gradient it is.
pub fn atomic_functions(g: &mut Graph, m: &Model) -> Vec<(Function, Option<Function>)> {
    let v = &m.vectors;
    let args = [g.find_vector("t").unwrap(), v.x, v.u, v.p];
    let x = g.vars(v.x);
    let u = g.vars(v.u);
    let mut out = Vec::new();
    let l = Function::new("stage_cost", &args).returns(m.stage_cost);
    let dldx = g.gradient(m.stage_cost, &x);
    let dldu = g.gradient(m.stage_cost, &u);
    out.push((
        Function::new("stage_cost_dx", &args).output("out", dldx),
        Some(l.clone()),
    ));
    out.push((
        Function::new("stage_cost_du", &args).output("out", dldu),
        Some(l.clone()),
    ));
    out.insert(0, (l, None));
    if !m.f.is_empty() {
        let lam = g.vars(v.lambda);
        let lam_f = g.dot(&lam, &m.f);
        let fargs = [args[0], v.x, v.u, v.p, v.lambda];
        let scalar = Function::new("lambda_dot_f", &fargs).returns(lam_f);
        out.push((
            Function::new("dynamics", &args).output("out", m.f.clone()),
            None,
        ));
        let fx = g.gradient(lam_f, &x);
        let fu = g.gradient(lam_f, &u);
        out.push((
            Function::new("dynamics_dx_t_lambda", &fargs).output("out", fx),
            Some(scalar.clone()),
        ));
        out.push((
            Function::new("dynamics_du_t_lambda", &fargs).output("out", fu),
            Some(scalar),
        ));
        let h = g.add(m.stage_cost, lam_f);
        let xu: Vec<_> = x.iter().chain(&u).copied().collect();
        let grad = g.gradient(h, &xu);
        let (hx, hu) = grad.split_at(x.len());
        let hamiltonian = Function::new("hamiltonian", &fargs).returns(h);
        out.push((
            Function::new("stage_kernel", &fargs)
                .doc("Fused dH/dx and dH/du of H = L + lambda^T f, accumulated.")
                .accumulate("dhdx", hx.to_vec())
                .accumulate("dhdu", hu.to_vec()),
            Some(hamiltonian),
        ));
    }
    out
}
