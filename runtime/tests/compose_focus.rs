//! `Ocp::set_focus` on a composition: a focused evaluation runs only the components that write
//! the focus entries, is exact (bitwise) on them, and the full evaluation comes back when the
//! focus is cleared or the layout changes.

mod common;
mod loop_common;

use common::Rng;
use denmpc::{Composition, Focus, Ocp};
use loop_common::{add_third, pair};

/// Every output of the composed functions at `(x, w, lambda)`.
fn outputs(c: &mut Composition, x: &[f64], w: &[f64], lam: &[f64]) -> [Vec<f64>; 5] {
    let d = c.dims();
    let (mut dx, mut lam_n, mut dhdx, mut f) = (
        vec![0.0; d.nx],
        vec![0.0; d.nx],
        vec![0.0; d.nx],
        vec![0.0; d.nw()],
    );
    c.dynamics(0.3, x, w, &mut dx);
    c.final_costate(0.3, x, &mut lam_n);
    c.stage(0.3, x, w, None, lam, &mut dhdx, &mut f);
    let mut aux = w.to_vec();
    c.init_aux(0.3, x, &mut aux);
    [dx, lam_n, dhdx, f, aux]
}

#[test]
fn focus_is_exact_on_its_entries_and_restricts_the_rest() {
    let (mut c, _) = pair();
    for e in add_third() {
        c.apply(e).unwrap();
    }
    let d = c.dims();
    let a3 = c.layout(c.handle("a3").unwrap()).unwrap();
    let lim3 = c.layout(c.handle("lim3").unwrap()).unwrap();
    let mut rng = Rng(7);
    let x = rng.vec(d.nx, -1.0, 1.0);
    let mut w = rng.vec(d.nw(), -0.5, 0.5);
    // Slacks positive, as the aux methods expect.
    for v in &mut w[d.nu + d.neq..] {
        *v = v.abs() + 0.1;
    }
    let lam = rng.vec(d.nx, -1.0, 1.0);
    let full = outputs(&mut c, &x, &w, &lam);

    // The new agent's controls and its constraint's aux variables, its states.
    let focus_w: Vec<usize> = a3.u.clone().chain(lim3.aux.clone()).collect();
    let focus_x: Vec<usize> = a3.x.clone().collect();
    c.set_focus(Some(Focus {
        w: &focus_w,
        x: &focus_x,
    }));
    let focused = outputs(&mut c, &x, &w, &lam);
    for (k, (a, b)) in full.iter().zip(&focused).enumerate() {
        let entries = if k == 3 || k == 4 { &focus_w } else { &focus_x };
        for &i in entries {
            assert_eq!(a[i].to_bits(), b[i].to_bits(), "output {k} entry {i}");
        }
    }
    // Restricted: a1's own cost and its coupling with a2 are not evaluated (its control rows
    // hold d31's control term alone), nor a1's dynamics.
    let a1 = c.layout(c.handle("a1").unwrap()).unwrap();
    assert!(a1.u.clone().any(|i| full[3][i] != focused[3][i]));
    assert!(a1.x.clone().any(|i| full[2][i] != focused[2][i]));

    // Cleared: the full evaluation again, bitwise.
    c.set_focus(None);
    assert_eq!(outputs(&mut c, &x, &w, &lam), full);

    // A layout change drops a focus (it names entries of the old layout).
    c.set_focus(Some(Focus {
        w: &focus_w,
        x: &focus_x,
    }));
    c.apply(denmpc::Event::Remove {
        target: "d23".into(),
    })
    .unwrap();
    let d = c.dims();
    let (x, w, lam) = (&x[..d.nx], &w[..d.nw()], &lam[..d.nx]);
    let after = outputs(&mut c, x, w, lam);
    c.set_focus(None);
    assert_eq!(outputs(&mut c, x, w, lam), after);
}
