//! The `fd-accuracy` bench target's measurement on one scenario: the forward differences the
//! GMRES operator uses are of order one in the step (1e-3 -> 1e-6 gains about three digits),
//! against a reference that is itself accurate to far more digits.

use denmpc_problems::report::fd_accuracy::operator_digits;
use denmpc_problems::scenarios;

#[test]
fn forward_differences_gain_three_digits_from_h_1e_3_to_1e_6() {
    let sc = scenarios::find("pose-tracking-dji").unwrap();
    let runs = operator_digits(&sc).unwrap();
    assert!(!runs.is_empty());
    for r in runs {
        println!("{r:?}");
        assert_eq!(r.fd_step, 1e-3);
        for d in [r.along_rate, r.along_fixed] {
            // Measured (release) 4.5 / 6.3 digits at 1e-3, 7.5 / 9.3 at 1e-6, reference 11.4.
            assert!(d.forward > 3.0, "{d:?}");
            let gain = d.small - d.forward;
            assert!((2.0..4.0).contains(&gain), "order one: {d:?}");
            assert!(
                d.reference > d.small + 1.0,
                "reference finer than both: {d:?}"
            );
        }
    }
}
