//! The I/O-to-loop handover: replays and impostors rejected, the loop's copy equal to the
//! accepted payload, no torn value under concurrent writes.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use denmpc::local::{Prediction, Section};
use denmpc_distributed::handover::{Inbox, SeqSlice};
use denmpc_distributed::payload::{PayloadError, encode};

fn template() -> Prediction {
    Prediction::new(
        2,
        1,
        3,
        vec![Section {
            key: "K/a/b".into(),
            offset: 0,
            width: 1,
        }],
    )
}

fn payload(name: &str, ty: &str, epoch: u64, seq: u64, value: f64) -> Vec<u8> {
    let mut p = template();
    p.set(seq as f64, 0.1, &[value; 8], &[value; 3], &[value; 3])
        .unwrap();
    let mut out = Vec::new();
    encode(name, ty, epoch, seq, &p, &mut out);
    out
}

#[test]
fn accepted_payloads_reach_the_loop_and_replays_do_not() {
    let (mut inbox, mut mailbox) = Inbox::new("a", "Rhmy", &template());
    let mut held = template();
    assert!(!mailbox.take_into(&mut held), "nothing stored yet");
    inbox.accept(&payload("a", "Rhmy", 5, 10, 1.0)).unwrap();
    assert!(mailbox.take_into(&mut held));
    assert_eq!(held.states(), &[1.0; 8]);
    assert_eq!(held.multipliers(), &[1.0; 3]);
    assert_eq!(held.stamp(), 10.0);
    assert!(!mailbox.take_into(&mut held), "taken once");

    // The same sequence number again, an older one, an older epoch: replays.
    for (epoch, seq) in [(5, 10), (5, 9), (4, 99)] {
        let e = inbox
            .accept(&payload("a", "Rhmy", epoch, seq, 2.0))
            .unwrap_err();
        assert_eq!(
            e,
            PayloadError::Stale {
                received: (epoch, seq),
                last: (5, 10)
            }
        );
    }
    // Another sender's or another type's payload on this neighbour's inbox.
    assert!(matches!(
        inbox.accept(&payload("b", "Rhmy", 9, 1, 3.0)),
        Err(PayloadError::Mismatch { what: "sender", .. })
    ));
    assert!(matches!(
        inbox.accept(&payload("a", "Hmdv", 9, 1, 3.0)),
        Err(PayloadError::Mismatch {
            what: "agent type",
            ..
        })
    ));
    assert!(
        !mailbox.take_into(&mut held),
        "nothing new after rejections"
    );
    assert_eq!(held.states(), &[1.0; 8]);
    assert_eq!(inbox.stats().accepted, 1);
    assert_eq!(inbox.stats().rejected, 5);

    // A restarted sender (newer epoch) starts its sequence again.
    inbox.accept(&payload("a", "Rhmy", 6, 0, 4.0)).unwrap();
    assert!(mailbox.take_into(&mut held));
    assert_eq!(held.controls(), &[4.0; 3]);
}

#[test]
fn a_truncated_payload_changes_nothing_downstream() {
    let (mut inbox, mut mailbox) = Inbox::new("a", "Rhmy", &template());
    let good = payload("a", "Rhmy", 1, 1, 1.0);
    inbox.accept(&good).unwrap();
    let mut held = template();
    assert!(mailbox.take_into(&mut held));
    let bad = payload("a", "Rhmy", 1, 2, 7.0);
    assert!(inbox.accept(&bad[..bad.len() - 1]).is_err());
    assert!(!mailbox.take_into(&mut held));
    // The rejected sequence number is not consumed: the complete payload still goes in.
    inbox.accept(&bad).unwrap();
    assert!(mailbox.take_into(&mut held));
    assert_eq!(held.states()[0], 7.0);
}

/// Two writers store arrays whose words are all equal; the reader never sees a mix.
#[test]
fn concurrent_writes_never_show_a_torn_value() {
    let slot = Arc::new(SeqSlice::new(64));
    let stop = Arc::new(AtomicBool::new(false));
    let writers: Vec<_> = (0..2)
        .map(|w| {
            let (slot, stop) = (Arc::clone(&slot), Arc::clone(&stop));
            std::thread::spawn(move || {
                let mut k = 0u64;
                while !stop.load(Ordering::Relaxed) {
                    k += 1;
                    let v = (2 * k + w) as f64;
                    slot.write(std::iter::repeat_n(v, 64));
                    if k.is_multiple_of(16) {
                        std::thread::yield_now();
                    }
                }
                k
            })
        })
        .collect();
    let mut out = vec![0.0; 64];
    let (mut reads, mut last) = (0u64, 0u64);
    let start = std::time::Instant::now();
    while start.elapsed() < std::time::Duration::from_secs(10)
        && (reads < 1000 || start.elapsed() < std::time::Duration::from_millis(300))
    {
        if let Some(v) = slot.try_read(&mut out) {
            assert!(out.iter().all(|w| *w == out[0]), "torn read");
            assert!(v >= last);
            last = v;
            reads += 1;
        }
    }
    stop.store(true, Ordering::Relaxed);
    let written: u64 = writers.into_iter().map(|h| h.join().unwrap()).sum();
    assert_eq!(slot.version(), written);
    assert!(reads >= 100, "{reads} reads");
}
