//! The prediction payload: round trip, and every malformed, mismatched or hostile payload
//! rejected with its reason, without a panic and without a change of the receiver's state.

use denmpc::local::{Prediction, Section};
use denmpc_distributed::payload::{Limits, PayloadError, encode, parse};

fn sender() -> Prediction {
    let mut p = Prediction::new(
        3,
        2,
        4,
        vec![
            Section {
                key: "Other/a/c".into(),
                offset: 0,
                width: 1,
            },
            Section {
                key: "SameClimb/a/b".into(),
                offset: 1,
                width: 2,
            },
        ],
    );
    let x: Vec<f64> = (0..15).map(|k| k as f64 * 0.5).collect();
    let u: Vec<f64> = (0..8).map(|k| -(k as f64)).collect();
    let m: Vec<f64> = (0..12).map(|k| 100.0 + k as f64).collect();
    p.set(12.5, 0.3, &x, &u, &m).unwrap();
    p
}

/// What receiver `b` holds for sender `a`: its states and controls, and the one section it
/// needs.
fn receiver() -> Prediction {
    Prediction::new(
        3,
        2,
        4,
        vec![Section {
            key: "SameClimb/a/b".into(),
            offset: 0,
            width: 2,
        }],
    )
}

fn bytes() -> Vec<u8> {
    let mut out = Vec::new();
    encode("a", "Rhmy", 7, 42, &sender(), &mut out);
    out
}

/// Byte offset of the first value (after the header, names and sections).
fn values_at(b: &[u8]) -> usize {
    b.len() - 8 * (15 + 8 + 12)
}

#[test]
fn round_trip_equals_receiving_the_prediction_itself() {
    let b = bytes();
    let p = parse(&b, &Limits::default()).unwrap();
    assert_eq!((p.name, p.agent_type, p.epoch, p.seq), ("a", "Rhmy", 7, 42));
    assert_eq!((p.stages, p.nx, p.nu, p.nm()), (4, 3, 2, 3));
    let secs: Vec<_> = p.sections().collect();
    assert_eq!(secs, vec![("Other/a/c", 0, 1), ("SameClimb/a/b", 1, 2)]);
    let mut via_bytes = receiver();
    p.write_into(&mut via_bytes).unwrap();
    let mut direct = receiver();
    direct.receive(&sender()).unwrap();
    assert_eq!(via_bytes, direct);
    assert_eq!(via_bytes.multipliers()[..4], [101.0, 102.0, 104.0, 105.0]);
    assert_eq!(p.len(), b.len());
}

#[test]
fn encoding_reuses_its_buffer() {
    let mut out = Vec::with_capacity(4096);
    let ptr = out.as_ptr();
    for seq in 0..10 {
        encode("a", "Rhmy", 1, seq, &sender(), &mut out);
    }
    assert_eq!(out.as_ptr(), ptr);
}

/// Parses `b` and, if that succeeds, writes it into a fresh receiver; returns the error and
/// checks that a failure left the receiver as it was.
fn reject(b: &[u8]) -> PayloadError {
    let mut r = receiver();
    r.set(1.0, 0.1, &[9.0; 15], &[9.0; 8], &[9.0; 8]).unwrap();
    let before = r.clone();
    let err = match parse(b, &Limits::default()) {
        Err(e) => e,
        Ok(p) => match p.write_into(&mut r) {
            Err(e) => e,
            Ok(()) => panic!("accepted"),
        },
    };
    assert_eq!(r, before, "state changed by a rejected payload ({err})");
    err
}

#[test]
fn every_truncation_is_rejected() {
    let b = bytes();
    for n in 0..b.len() {
        let e = reject(&b[..n]);
        assert!(
            matches!(e, PayloadError::Truncated { .. }),
            "{n} bytes: {e}"
        );
    }
}

#[test]
fn trailing_bytes_bad_magic_and_version_are_rejected() {
    let mut b = bytes();
    b.push(0);
    assert_eq!(reject(&b), PayloadError::TrailingBytes(1));
    let mut b = bytes();
    b[0] = b'X';
    assert_eq!(reject(&b), PayloadError::BadMagic);
    let mut b = bytes();
    b[4] = 2;
    assert_eq!(reject(&b), PayloadError::UnsupportedVersion(2));
}

#[test]
fn non_finite_values_are_rejected() {
    let b = bytes();
    let v = values_at(&b);
    for (at, what) in [
        (v, "state"),
        (v + 8 * 15, "control"),
        (v + 8 * 23, "multiplier"),
    ] {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut c = b.clone();
            c[at..at + 8].copy_from_slice(&bad.to_le_bytes());
            assert_eq!(reject(&c), PayloadError::NonFinite(what));
        }
    }
    let mut c = b.clone();
    c[24..32].copy_from_slice(&f64::NAN.to_le_bytes());
    assert_eq!(reject(&c), PayloadError::NonFinite("stamp"));
    let mut c = b;
    c[32..40].copy_from_slice(&(-1.0f64).to_le_bytes());
    assert_eq!(reject(&c), PayloadError::NegativeInterval);
}

#[test]
fn wrong_dimensions_and_missing_sections_are_rejected() {
    let mut out = Vec::new();
    // Another stage count, another state dimension.
    let mut p = Prediction::new(3, 2, 5, sender().sections().to_vec());
    p.set(0.0, 0.1, &[0.0; 18], &[0.0; 10], &[0.0; 15]).unwrap();
    encode("a", "Rhmy", 1, 1, &p, &mut out);
    assert!(matches!(
        reject(&out),
        PayloadError::Dimensions { what: "stages", .. }
    ));
    let mut p = Prediction::new(4, 2, 4, sender().sections().to_vec());
    p.set(0.0, 0.1, &[0.0; 20], &[0.0; 8], &[0.0; 12]).unwrap();
    encode("a", "Rhmy", 1, 1, &p, &mut out);
    assert!(matches!(
        reject(&out),
        PayloadError::Dimensions {
            what: "states per node",
            ..
        }
    ));
    // Without the section the receiver needs, or with it at another width.
    let mut p = Prediction::new(3, 2, 4, vec![]);
    p.set(0.0, 0.1, &[0.0; 15], &[0.0; 8], &[]).unwrap();
    encode("a", "Rhmy", 1, 1, &p, &mut out);
    assert_eq!(
        reject(&out),
        PayloadError::MissingSection("SameClimb/a/b".into())
    );
    let mut p = Prediction::new(
        3,
        2,
        4,
        vec![Section {
            key: "SameClimb/a/b".into(),
            offset: 0,
            width: 3,
        }],
    );
    p.set(0.0, 0.1, &[0.0; 15], &[0.0; 8], &[0.0; 12]).unwrap();
    encode("a", "Rhmy", 1, 1, &p, &mut out);
    assert_eq!(
        reject(&out),
        PayloadError::MissingSection("SameClimb/a/b".into())
    );
}

#[test]
fn hostile_sizes_are_rejected_before_anything_is_read() {
    let b = bytes();
    for (at, what) in [
        (40, "stages"),
        (44, "dimensions"),
        (48, "dimensions"),
        (52, "sections"),
    ] {
        let mut c = b.clone();
        c[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
        assert_eq!(reject(&c), PayloadError::TooLarge(what), "field at {at}");
    }
    // A name length beyond the bytes.
    let mut c = b.clone();
    c[56..58].copy_from_slice(&u16::MAX.to_le_bytes());
    assert!(matches!(reject(&c), PayloadError::Truncated { .. }));
    // A name that is not UTF-8.
    let mut c = b.clone();
    c[58] = 0xff;
    assert_eq!(reject(&c), PayloadError::BadName);
    let tight = Limits {
        bytes: 64,
        ..Limits::default()
    };
    assert_eq!(
        parse(&b, &tight).unwrap_err(),
        PayloadError::TooLarge("payload")
    );
}

/// Every single-byte change and random bytes: parse or reject, never panic; a rejected
/// payload never changes the receiver (checked in `reject`).
#[test]
fn mutations_and_noise_never_panic() {
    let b = bytes();
    let mut accepted = 0;
    for at in 0..b.len() {
        for v in [0u8, 1, 0x7f, 0x80, 0xff] {
            let mut c = b.clone();
            c[at] = v;
            if reject_or_accept(&c) {
                accepted += 1;
            }
        }
    }
    assert!(accepted > 0);
    // A simple deterministic generator for noise.
    let mut s = 0x9e3779b97f4a7c15u64;
    for len in [0usize, 10, 56, 57, 200, 1000] {
        for _ in 0..50 {
            let c: Vec<u8> = (0..len)
                .map(|_| {
                    s ^= s << 13;
                    s ^= s >> 7;
                    s ^= s << 17;
                    s as u8
                })
                .collect();
            let _ = reject_or_accept(&c);
        }
    }
}

fn reject_or_accept(b: &[u8]) -> bool {
    let mut r = receiver();
    let before = r.clone();
    let ok = parse(b, &Limits::default()).is_ok_and(|p| p.write_into(&mut r).is_ok());
    if !ok {
        assert_eq!(r, before, "state changed by a rejected payload");
    }
    ok
}
