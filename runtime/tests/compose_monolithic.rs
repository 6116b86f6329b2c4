//! The composed OCP against a hand-written monolithic implementation of the same two-agent
//! problem, against finite differences of its own Hamiltonian, and the unidirectional coupling
//! term.

mod common;

use common::{
    DAMPING_DEFAULTS, DISTANCE_DEFAULTS, Damping, Distance, InputLimit, LIMIT_AUX_DEFAULTS,
    LIMIT_BARRIER_DEFAULTS, LIMIT_SIGMOID_DEFAULTS, Method, PM_DEFAULTS, PointMass, Rng, dist,
    outputs, pm,
};
use denmpc::{AddOptions, Composition, Handle, Ocp, OcpDims};

/// Agent 2's parameters: the defaults with other targets and mass.
fn pm2_params() -> Vec<f64> {
    let mut p = PM_DEFAULTS.to_vec();
    p[pm::M] = 1.3;
    p[pm::X_DES..pm::X_DES + 4].copy_from_slice(&[-0.5, 2.0, 0.1, -0.1]);
    p[pm::U_DES..pm::U_DES + 2].copy_from_slice(&[0.3, 0.05]);
    p
}

struct Scenario {
    c: Composition,
    a1: Handle,
    a2: Handle,
    coupling: Handle,
}

/// a1 (plain), a2 (speed-limited, aux), barrier input limit and damping equality on a1,
/// sigmoid and aux input limits on a2, distance coupling (a1, a2).
fn scenario() -> Scenario {
    let mut c = Composition::new();
    let a1 = c
        .add_agent(PointMass::plain(), AddOptions::named("a1"))
        .unwrap();
    let a2 = c
        .add_agent(
            PointMass::limited(),
            AddOptions::named("a2").with_params(pm2_params()),
        )
        .unwrap();
    c.add_constraint(
        InputLimit::boxed(Method::Barrier),
        a1,
        AddOptions::default(),
    )
    .unwrap();
    c.add_constraint(Box::new(Damping), a1, AddOptions::default())
        .unwrap();
    c.add_constraint(
        InputLimit::boxed(Method::Sigmoid),
        a2,
        AddOptions::default(),
    )
    .unwrap();
    c.add_constraint(
        InputLimit::boxed(Method::Auxiliary),
        a2,
        AddOptions::default(),
    )
    .unwrap();
    let coupling = c
        .add_coupling(Box::new(Distance), a1, a2, AddOptions::default())
        .unwrap();
    Scenario {
        c,
        a1,
        a2,
        coupling,
    }
}

// ---- the monolithic implementation ---------------------------------------------------------
//
// x = [x1, y1, vx1, vy1, x2, y2, vx2, vy2]
// w = [ux1, uy1, ux2, uy2 | mu_damp | nu_s, l_s | nu_a1, l_a1, nu_a2, l_a2]

const NX: usize = 8;
const NW: usize = 11;

fn barrier_weight(c: f64) -> f64 {
    let [_, q, delta] = LIMIT_BARRIER_DEFAULTS;
    let s = -c;
    if s >= delta {
        q / s
    } else {
        q * (2.0 * delta - s) / (delta * delta)
    }
}

fn sigmoid_weight(c: f64, kappa_h: f64, kappa_a: f64) -> f64 {
    let s = 1.0 / (1.0 + (-kappa_a * c).exp());
    kappa_h * kappa_a * s * (1.0 - s)
}

fn mono_dynamics(x: &[f64], w: &[f64]) -> Vec<f64> {
    let (m1, m2) = (PM_DEFAULTS[pm::M], pm2_params()[pm::M]);
    vec![
        x[2],
        x[3],
        w[0] / m1,
        w[1] / m1,
        x[6],
        x[7],
        w[2] / m2,
        w[3] / m2,
    ]
}

fn mono_final(x: &[f64]) -> Vec<f64> {
    let (p1, p2) = (PM_DEFAULTS.to_vec(), pm2_params());
    let d = &DISTANCE_DEFAULTS;
    let mut l = vec![0.0; NX];
    for k in 0..4 {
        l[k] = 2.0 * p1[pm::QF + k] * (x[k] - p1[pm::X_DES + k]);
        l[4 + k] = 2.0 * p2[pm::QF + k] * (x[4 + k] - p2[pm::X_DES + k]);
    }
    l[2] += 2.0 * DAMPING_DEFAULTS[1] * x[2];
    let (dx, dy) = (x[0] - x[4], x[1] - x[5]);
    let e = dx * dx + dy * dy - d[dist::D] * d[dist::D];
    let wv = d[dist::W_V];
    l[0] += 4.0 * wv * e * dx;
    l[1] += 4.0 * wv * e * dy;
    l[4] -= 4.0 * wv * e * dx;
    l[5] -= 4.0 * wv * e * dy;
    l
}

fn mono_stage(x: &[f64], w: &[f64], lam: &[f64], w_f: f64) -> (Vec<f64>, Vec<f64>) {
    let (p1, p2) = (PM_DEFAULTS.to_vec(), pm2_params());
    let mut g = vec![0.0; NX];
    let mut f = vec![0.0; NW];
    // Agents: tracking cost and lambda^T f.
    for (p, xo, uo) in [(&p1, 0, 0), (&p2, 4, 2)] {
        for k in 0..4 {
            g[xo + k] = 2.0 * p[pm::Q + k] * (x[xo + k] - p[pm::X_DES + k]);
        }
        g[xo + 2] += lam[xo];
        g[xo + 3] += lam[xo + 1];
        for k in 0..2 {
            f[uo + k] =
                2.0 * p[pm::R + k] * (w[uo + k] - p[pm::U_DES + k]) + lam[xo + 2 + k] / p[pm::M];
        }
    }
    // a2's speed limit, auxiliary variables at w[5], w[6].
    let c = x[6] * x[6] + x[7] * x[7] - p2[pm::VMAX] * p2[pm::VMAX];
    let (nu, li) = (w[5], w[6]);
    g[6] += 2.0 * x[6] * li;
    g[7] += 2.0 * x[7] * li;
    f[5] = 2.0 * nu * li - p2[pm::R_NU];
    f[6] = c + nu * nu;
    // Barrier input limit on a1.
    for k in 0..2 {
        let c = w[k] * w[k] - LIMIT_BARRIER_DEFAULTS[0].powi(2);
        f[k] += 2.0 * w[k] * barrier_weight(c);
    }
    // Damping equality on a1, multiplier w[4].
    let [kd, _] = DAMPING_DEFAULTS;
    f[4] = w[0] + kd * x[2];
    f[0] += w[4];
    g[2] += kd * w[4];
    // Sigmoid input limit on a2.
    let [umax, kh, ka] = LIMIT_SIGMOID_DEFAULTS;
    for k in 0..2 {
        let c = w[2 + k] * w[2 + k] - umax * umax;
        f[2 + k] += 2.0 * w[2 + k] * sigmoid_weight(c, kh, ka);
    }
    // Auxiliary input limit on a2, w[7..11].
    let [umax, r, _] = LIMIT_AUX_DEFAULTS;
    for k in 0..2 {
        let c = w[2 + k] * w[2 + k] - umax * umax;
        let (nu, li) = (w[7 + 2 * k], w[8 + 2 * k]);
        f[2 + k] += 2.0 * w[2 + k] * li;
        f[7 + 2 * k] = 2.0 * nu * li - r;
        f[8 + 2 * k] = c + nu * nu;
    }
    // Distance coupling.
    let d = &DISTANCE_DEFAULTS;
    let delta = [x[0] - x[4], x[1] - x[5]];
    let r2 = delta[0] * delta[0] + delta[1] * delta[1];
    let e = r2 - d[dist::D] * d[dist::D];
    let v = sigmoid_weight(
        d[dist::D_MIN] * d[dist::D_MIN] - r2,
        d[dist::KAPPA_H],
        d[dist::KAPPA_A],
    );
    for k in 0..2 {
        let sym = 4.0 * d[dist::W_D] * e * delta[k] - 2.0 * v * delta[k];
        g[k] += sym + 2.0 * w_f * (delta[k] - d[dist::O + k]);
        g[4 + k] -= sym;
        let gu = 2.0 * d[dist::W_U] * (w[k] - w[2 + k]);
        f[k] += gu;
        f[2 + k] -= gu;
    }
    (g, f)
}

/// A point with inputs near the limits (barrier rows in both pieces) and positive slacks.
fn point(rng: &mut Rng) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let x = rng.vec(NX, -1.5, 1.5);
    let mut w = rng.vec(NW, -1.2, 1.2);
    for k in [5, 7, 9] {
        w[k] = rng.next_f64(0.05, 1.0);
    }
    let lam = rng.vec(NX, -2.0, 2.0);
    (x, w, lam)
}

fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| (x - y).abs() <= tol * (1.0 + y.abs()))
}

#[test]
fn layout_is_as_documented() {
    let s = scenario();
    assert_eq!(
        s.c.dims(),
        OcpDims {
            nx: 8,
            nu: 4,
            neq: 1,
            naux: 6
        }
    );
    assert_eq!(s.c.layout(s.a2).unwrap().x, 4..8);
    assert_eq!(s.c.layout(s.a2).unwrap().aux, 5..7);
    assert_eq!(s.c.state_index(s.a2, "vy"), Ok(7));
    assert_eq!(s.c.control_index(s.a2, "ux"), Ok(2));
    assert_eq!(s.c.layout(s.coupling).unwrap().aux, 11..11);
}

/// (a) stage, dynamics and final costate equal the monolithic implementation to 1e-12.
#[test]
fn composition_equals_monolithic() {
    let mut s = scenario();
    let mut rng = Rng(7);
    let mut saw_relaxed = false;
    for _ in 0..200 {
        let (x, w, lam) = point(&mut rng);
        saw_relaxed |= w[..2]
            .iter()
            .any(|u| 1.0 - u * u < LIMIT_BARRIER_DEFAULTS[2]);
        let o = outputs(&mut s.c, &x, &w, &lam);
        let (g, f) = mono_stage(&x, &w, &lam, DISTANCE_DEFAULTS[dist::W_F]);
        assert!(close(&o.dx, &mono_dynamics(&x, &w), 1e-12));
        assert!(
            close(&o.lambda_n, &mono_final(&x), 1e-12),
            "{:?}",
            o.lambda_n
        );
        assert!(close(&o.dhdx, &g, 1e-12), "{:?}\n{:?}", o.dhdx, g);
        assert!(close(&o.residual, &f, 1e-12), "{:?}\n{:?}", o.residual, f);
    }
    assert!(saw_relaxed, "no point in the relaxed barrier piece");
}

/// (b) dH/dx and F = dH/dw equal central differences of the total Hamiltonian (with the
/// one-sided term switched off, since its j-gradient is dropped on purpose), and the final
/// costate equals the central differences of the final cost.
#[test]
fn gradients_match_finite_differences_of_hamiltonian() {
    let mut s = scenario();
    s.c.set_param(s.coupling, "w_f", &[0.0]).unwrap();
    let d = s.c.dims();
    let mut rng = Rng(11);
    let h = 1e-6;
    for _ in 0..20 {
        let (x, w, lam) = point(&mut rng);
        let o = outputs(&mut s.c, &x, &w, &lam);
        for k in 0..d.nx {
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[k] += h;
            xm[k] -= h;
            let fd = (s.c.hamiltonian(0.3, &xp, &w, &lam) - s.c.hamiltonian(0.3, &xm, &w, &lam))
                / (2.0 * h);
            assert!(
                (fd - o.dhdx[k]).abs() < 1e-5 * (1.0 + fd.abs()),
                "x{k}: {fd} vs {}",
                o.dhdx[k]
            );
            let fdv = (s.c.final_cost(0.3, &xp) - s.c.final_cost(0.3, &xm)) / (2.0 * h);
            assert!(
                (fdv - o.lambda_n[k]).abs() < 1e-5 * (1.0 + fdv.abs()),
                "V x{k}"
            );
        }
        for k in 0..d.nw() {
            let (mut wp, mut wm) = (w.clone(), w.clone());
            wp[k] += h;
            wm[k] -= h;
            let fd = (s.c.hamiltonian(0.3, &x, &wp, &lam) - s.c.hamiltonian(0.3, &x, &wm, &lam))
                / (2.0 * h);
            assert!(
                (fd - o.residual[k]).abs() < 1e-5 * (1.0 + fd.abs()),
                "w{k}: {fd} vs {}",
                o.residual[k]
            );
        }
        // dH/dlambda = f: the costate enters H only through lambda^T f.
        for k in 0..d.nx {
            let (mut lp, mut lm) = (lam.clone(), lam.clone());
            lp[k] += h;
            lm[k] -= h;
            let fd =
                (s.c.hamiltonian(0.3, &x, &w, &lp) - s.c.hamiltonian(0.3, &x, &w, &lm)) / (2.0 * h);
            assert!((fd - o.dx[k]).abs() < 1e-6 * (1.0 + fd.abs()));
        }
    }
}

/// (f) A term acting on side i only contributes nothing to side j's gradients, but its full
/// gradient on side i.
#[test]
fn unidirectional_term_leaves_side_j_alone() {
    let build = |with_coupling: bool| {
        let mut c = Composition::new();
        let a1 = c
            .add_agent(PointMass::plain(), AddOptions::default())
            .unwrap();
        let a2 = c
            .add_agent(PointMass::plain(), AddOptions::default())
            .unwrap();
        if with_coupling {
            // Only the follow term: every symmetric weight zero.
            let mut p = DISTANCE_DEFAULTS.to_vec();
            for k in [dist::W_D, dist::W_U, dist::W_V, dist::KAPPA_H] {
                p[k] = 0.0;
            }
            c.add_coupling(
                Box::new(Distance),
                a1,
                a2,
                AddOptions::default().with_params(p),
            )
            .unwrap();
        }
        c
    };
    let (mut with, mut without) = (build(true), build(false));
    let mut rng = Rng(3);
    let h = 1e-6;
    for _ in 0..20 {
        let x = rng.vec(8, -2.0, 2.0);
        let w = rng.vec(4, -1.0, 1.0);
        let lam = rng.vec(8, -1.0, 1.0);
        let a = outputs(&mut with, &x, &w, &lam);
        let b = outputs(&mut without, &x, &w, &lam);
        // Side j (agent 2): bit for bit as without the coupling.
        assert_eq!(a.dhdx[4..], b.dhdx[4..]);
        assert_eq!(a.residual, b.residual);
        // Side i: the follow term's gradient 2 w_f (delta - o).
        let w_f = DISTANCE_DEFAULTS[dist::W_F];
        for k in 0..2 {
            let delta = x[k] - x[4 + k];
            let want = 2.0 * w_f * (delta - DISTANCE_DEFAULTS[dist::O + k]);
            assert!((a.dhdx[k] - b.dhdx[k] - want).abs() < 1e-12);
            // The cost does depend on x_j: the j-gradient is dropped, not zero by accident.
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[4 + k] += h;
            xm[4 + k] -= h;
            let fd = (with.hamiltonian(0.0, &xp, &w, &lam) - with.hamiltonian(0.0, &xm, &w, &lam))
                / (2.0 * h)
                - (without.hamiltonian(0.0, &xp, &w, &lam)
                    - without.hamiltonian(0.0, &xm, &w, &lam))
                    / (2.0 * h);
            assert!((fd + want).abs() < 1e-6, "{fd} vs {}", -want);
        }
    }
}

#[test]
fn init_aux_solves_the_aux_rows_and_project_clips() {
    let mut s = scenario();
    let d = s.c.dims();
    let x = vec![0.2, -0.1, 0.5, -0.3, 1.0, 0.4, 0.6, 0.2];
    let mut w = vec![0.0; d.nw()];
    s.c.initial_guess(&mut w);
    // Controls from u_des, multipliers zero.
    assert_eq!(w[..5], [0.1, -0.2, 0.3, 0.05, 0.0]);
    s.c.init_aux(0.0, &x, &mut w);
    let mut dhdx = vec![0.0; d.nx];
    let mut f = vec![0.0; d.nw()];
    s.c.stage(0.0, &x, &w, None, &x, &mut dhdx, &mut f);
    for k in d.nu + d.neq..d.nw() {
        assert!(f[k].abs() < 1e-12, "aux row {k}: {}", f[k]);
    }
    assert!(w[5..].iter().all(|&v| v > 0.0));
    w[5] = -0.2;
    w[7] = 0.0;
    s.c.project(&mut w);
    assert_eq!((w[5], w[7]), (1e-3, 1e-3));
    let before = w.clone();
    s.c.project(&mut w);
    assert_eq!(w, before);
    // Nothing but the slacks changes.
    let _ = s.a1;
}

#[test]
fn violations_are_reported_with_their_origin() {
    let mut s = scenario();
    let d = s.c.dims();
    let x = vec![0.0, 0.0, 3.0, 0.0, 0.5, 0.5, 0.0, 0.0];
    let mut w = vec![0.0; d.nw()];
    // a2's speed is 0, a1's inputs within limits; the agents are 0.71 apart (< d_min = 0.8).
    let v = s.c.max_violation(0.0, &x, &w).unwrap();
    assert_eq!((v.handle, v.block, v.row), (s.coupling, "min_distance", 0));
    assert!((v.value - (0.64 - 0.5)).abs() < 1e-12);
    // a2's input uy violates its limits by 0.44 (two limit constraints: the first one wins).
    w[3] = 1.2;
    let v = s.c.max_violation(0.0, &x, &w).unwrap();
    assert_eq!((v.block, v.row), ("limit", 1));
    assert!((v.value - 0.44).abs() < 1e-12);
    assert_eq!(s.c.attached(v.handle).unwrap(), [Some(s.a2), None]);
    w[3] = f64::NAN;
    assert!(s.c.max_violation(0.0, &x, &w).unwrap().value.is_nan());
}

#[test]
fn wrong_buffer_lengths_give_nan_not_a_panic() {
    let mut s = scenario();
    let mut dx = vec![0.0; 8];
    s.c.dynamics(0.0, &[0.0; 7], &[0.0; 11], &mut dx);
    assert!(dx.iter().all(|v| v.is_nan()));
    let mut g = vec![0.0; 8];
    let mut f = vec![0.0; 10];
    s.c.stage(0.0, &[0.0; 8], &[0.0; 11], None, &[0.0; 8], &mut g, &mut f);
    assert!(g.iter().chain(&f).all(|v| v.is_nan()));
    assert!(
        s.c.hamiltonian(0.0, &[0.0; 8], &[0.0; 3], &[0.0; 8])
            .is_nan()
    );
}
