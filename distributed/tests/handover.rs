//! The I/O-to-loop handover: replays and impostors rejected, the loop's copy equal to the
//! accepted payload. (Its sequence lock, `SeqSlice`, is the runtime's and is tested for torn
//! reads under concurrent writes in `denmpc::seqlock`.)

use denmpc::local::{Prediction, Section};
use denmpc_distributed::handover::Inbox;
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

/// The inbox that replaces a staying neighbour's (a reshape after a coupling change) keeps
/// rejecting what the replaced one had accepted; a fresh one (a neighbour that left and
/// rejoined) does not know it.
#[test]
fn a_replacing_inbox_keeps_the_replay_state() {
    let (mut old, _) = Inbox::new("a", "Rhmy", &template());
    old.accept(&payload("a", "Rhmy", 5, 10, 1.0)).unwrap();
    let (mut new, mut mailbox) = Inbox::new("a", "Rhmy", &template());
    new.succeed(&old);
    assert_eq!(
        new.accept(&payload("a", "Rhmy", 5, 10, 2.0)).unwrap_err(),
        PayloadError::Stale {
            received: (5, 10),
            last: (5, 10)
        }
    );
    assert_eq!((new.stats().accepted, new.stats().rejected), (1, 1));
    new.accept(&payload("a", "Rhmy", 5, 11, 3.0)).unwrap();
    let mut held = template();
    assert!(mailbox.take_into(&mut held));
    assert_eq!(held.states(), &[3.0; 8]);
    // Another sender's inbox passes nothing on.
    let (mut other, _) = Inbox::new("b", "Rhmy", &template());
    other.succeed(&old);
    other.accept(&payload("b", "Rhmy", 1, 0, 1.0)).unwrap();
    let (mut fresh, _) = Inbox::new("a", "Rhmy", &template());
    fresh.accept(&payload("a", "Rhmy", 5, 10, 1.0)).unwrap();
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
