//! The secure frame and the anti-replay window: what is sealed opens with the same key and
//! direction; every tampering, wrong key, stale or future time tag and replay is refused
//! with its reason; arbitrary bytes never open and never panic (both directions).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use link::frame::{self, Direction, FrameBuf, HEADER, LinkKey, MAC, Reject, ReplayWindow};
use proptest::prelude::*;

const NOW: u64 = 1_800_000_000_000_000;
const FRESH: u64 = 30_000_000;

fn key(b: u8) -> LinkKey {
    LinkKey::new([b; 32])
}

fn sealed(k: &LinkKey, dir: Direction, seq: u64, t: u64, payload: &[u8]) -> FrameBuf {
    let mut f = FrameBuf::new();
    frame::seal(k, dir, seq, t, payload, &mut f).unwrap();
    f
}

#[test]
fn a_sealed_frame_opens_with_its_header_and_payload() {
    let k = key(7);
    let f = sealed(&k, Direction::Up, 42, NOW, b"hello");
    assert_eq!(f.len(), HEADER + 5 + MAC);
    let (h, p) = frame::open(&k, Direction::Up, &f, NOW, FRESH).unwrap();
    assert_eq!(
        (h.seq, h.time_us, h.key_id, p),
        (42, NOW, k.id(), &b"hello"[..])
    );
}

#[test]
fn each_attack_is_refused_with_its_reason() {
    let k = key(7);
    let f = sealed(&k, Direction::Up, 42, NOW, b"a command");
    let open = |b: &[u8], now| {
        frame::open(&k, Direction::Up, b, now, FRESH)
            .map(|_| ())
            .unwrap_err()
    };
    // Another key (another id): unknown key.
    let other = sealed(&key(8), Direction::Up, 42, NOW, b"a command");
    assert_eq!(open(&other, NOW), Reject::UnknownKey);
    // Same id forged with another key: the MAC fails.
    let mut forged = other.clone();
    forged[2..4].copy_from_slice(&k.id().to_be_bytes());
    assert_eq!(open(&forged, NOW), Reject::BadMac);
    // Every single flipped bit in the signed part or the MAC is refused.
    for i in 0..f.len() {
        let mut g = f.clone();
        g[i] ^= 0x01;
        let r = open(&g, NOW);
        assert!(
            matches!(r, Reject::BadMac | Reject::Malformed | Reject::UnknownKey),
            "byte {i}: {r:?}"
        );
    }
    // Truncated anywhere.
    for n in 0..f.len() {
        assert_eq!(open(&f[..n], NOW), Reject::Malformed, "truncated to {n}");
    }
    // A downlink frame played back up.
    let down = sealed(&k, Direction::Down, 43, NOW, b"a command");
    assert_eq!(open(&down, NOW), Reject::Malformed);
    // From the far past, from the future.
    assert_eq!(open(&f, NOW + FRESH + 1), Reject::Stale);
    assert_eq!(open(&f, NOW - FRESH - 1), Reject::Future);
    assert!(frame::open(&k, Direction::Up, &f, NOW + FRESH, FRESH).is_ok());
}

#[test]
fn the_window_accepts_each_number_once_in_any_order_within_64() {
    let mut w = ReplayWindow::new(0);
    assert!(w.accept(10));
    assert!(!w.accept(10));
    assert!(w.accept(5)); // late but inside the window
    assert!(!w.accept(5));
    assert!(w.accept(100));
    assert!(w.accept(37)); // 63 behind
    assert!(!w.accept(36)); // 64 behind: too old
    assert!(!w.accept(10));
    assert_eq!(w.highest(), 100);
    // A restart from the persisted highest refuses it and everything below.
    let mut r = ReplayWindow::new(w.highest());
    assert!(!r.accept(100) && !r.accept(99) && !r.accept(1));
    assert!(r.accept(101));
}

#[test]
fn the_key_id_is_derived_from_the_key() {
    assert_eq!(key(1).id(), key(1).id());
    assert_ne!(key(1).id(), key(2).id());
    assert!(LinkKey::from_slice(&[0; 31]).is_none());
}

proptest! {
    #[test]
    fn arbitrary_bytes_never_open_either_way(bytes in proptest::collection::vec(any::<u8>(), 0..700)) {
        let k = key(3);
        for dir in [Direction::Up, Direction::Down] {
            prop_assert!(frame::open(&k, dir, &bytes, NOW, FRESH).is_err());
        }
    }

    #[test]
    fn a_valid_frame_with_any_byte_changed_never_opens(i in 0usize..(HEADER + 16 + MAC), x in 1u8..=255, up in any::<bool>()) {
        let k = key(3);
        let dir = if up { Direction::Up } else { Direction::Down };
        let mut f = sealed(&k, dir, 9, NOW, &[0x5a; 16]);
        f[i] ^= x;
        prop_assert!(frame::open(&k, dir, &f, NOW, FRESH).is_err());
    }
}
