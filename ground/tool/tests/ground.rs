//! The ground library: the delay line (delays, loss, duplication, reordering, all seeded),
//! the downlink receiver (arbitrary bytes never accepted; a sealed frame once), commands by
//! name, the sequence numbers that survive the process.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use ground::client::{DownlinkReceiver, encode_command};
use ground::delay::{DelayConfig, DelayLine};
use ground::keyfile::{TxSeq, unix_us};
use link::frame::{self, Direction};
use proptest::prelude::*;
use std::time::{Duration, Instant};

#[test]
fn the_delay_line_delays_by_its_delay_and_keeps_order_without_reordering() {
    let t0 = Instant::now();
    let mut d = DelayLine::new(DelayConfig::delay(2.5));
    for i in 0..10u8 {
        d.push(t0 + Duration::from_millis(u64::from(i)), &[i]);
    }
    let mut out = Vec::new();
    assert_eq!(
        d.pop_due(t0 + Duration::from_millis(2499), &mut |b| out.push(b[0])),
        0
    );
    d.pop_due(t0 + Duration::from_millis(2504), &mut |b| out.push(b[0]));
    assert_eq!(out, vec![0, 1, 2, 3, 4]);
    d.pop_due(t0 + Duration::from_secs(3), &mut |b| out.push(b[0]));
    assert_eq!(out, (0..10).collect::<Vec<u8>>());
    assert!(d.is_empty());
}

#[test]
fn loss_duplication_and_reordering_happen_at_their_rates_and_repeat_with_the_seed() {
    let cfg = DelayConfig {
        delay_s: 0.5,
        jitter_s: 0.01,
        loss: 0.1,
        dup: 0.2,
        reorder: 0.3,
        seed: 42,
    };
    let run = || {
        let t0 = Instant::now();
        let mut d = DelayLine::new(cfg);
        let mut out = Vec::new();
        for i in 0..2000u32 {
            let t = t0 + Duration::from_millis(u64::from(i));
            d.push(t, &i.to_le_bytes());
            d.pop_due(t, &mut |b| {
                out.push(u32::from_le_bytes(b.try_into().unwrap()))
            });
        }
        d.pop_due(t0 + Duration::from_secs(10), &mut |b| {
            out.push(u32::from_le_bytes(b.try_into().unwrap()))
        });
        (d.stats, out)
    };
    let (s, out) = run();
    let n = 2000.0;
    assert!((s.lost as f64 / n - 0.1).abs() < 0.03, "{s:?}");
    assert!(
        (s.duplicated as f64 / (n - s.lost as f64) - 0.2).abs() < 0.04,
        "{s:?}"
    );
    assert!(s.reordered > 400, "{s:?}");
    assert_eq!(s.delivered, s.received - s.lost + s.duplicated);
    assert_eq!(out.len() as u64, s.delivered);
    assert!(
        out.windows(2).any(|w| w[1] < w[0]),
        "nothing arrived out of order"
    );
    // Same seed, same fate.
    assert_eq!(run().1, out);
}

#[test]
fn the_receiver_accepts_a_sealed_downlink_frame_once() {
    let k = link::LinkKey::new([4; 32]);
    let now = unix_us();
    let mut buf = [0u8; 64];
    let n = kernel::packet::Packet::new(
        0,
        kernel::Time::zero(kernel::TimeBase::Sim),
        kernel::packet::Body::Response(kernel::bus::CmdResponse {
            opcode: 0x0100_0000,
            seq: 9,
            status: kernel::CmdStatus::Ok,
        }),
    )
    .encode(&mut buf)
    .unwrap();
    let mut f = link::FrameBuf::new();
    frame::seal(&k, Direction::Down, 5, now, &buf[..n], &mut f).unwrap();
    let mut rx = DownlinkReceiver::new(k.clone(), 30.0);
    let p = rx.open(&f, now).unwrap().unwrap();
    assert_eq!(ground::client::packet_json(&p)["command"], "cmd_disp.NOOP");
    assert_eq!(rx.open(&f, now).unwrap_err(), link::Reject::Replay);
    // An uplink frame is not a downlink one.
    frame::seal(&k, Direction::Up, 6, now, &buf[..n], &mut f).unwrap();
    assert_eq!(rx.open(&f, now).unwrap_err(), link::Reject::Malformed);
}

#[test]
fn commands_are_encoded_by_name_and_unknown_ones_refused() {
    let c = encode_command("ctrl.JOG", &["0.01".into(), "0".into(), "0".into()], 3).unwrap();
    assert_eq!(ground::client::command_name(c.opcode), "ctrl.JOG");
    assert_eq!(c.seq, 3);
    assert!(encode_command("ctrl.NO_SUCH", &[], 1).is_err());
    assert!(encode_command("ctrl.JOG", &["x".into()], 1).is_err());
}

#[test]
fn the_senders_sequence_numbers_go_forward_across_processes() {
    let dir = std::env::temp_dir().join(format!("fsw-ground-seq-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let key = dir.join("k.key");
    // A counter far ahead of the clock (a clock stepped back): still forward.
    ground::keyfile::write_counter(&ground::keyfile::beside(&key, "ground-tx"), u64::MAX / 2)
        .unwrap();
    let a = TxSeq::open(&key).take().unwrap();
    let b = TxSeq::open(&key).take().unwrap(); // a second "process"
    assert_eq!(b, a + 1);
    assert_eq!(a, u64::MAX / 2 + 1);
}

proptest! {
    #[test]
    fn arbitrary_bytes_never_reach_the_ground_as_packets(bytes in proptest::collection::vec(any::<u8>(), 0..700)) {
        let mut rx = DownlinkReceiver::new(link::LinkKey::new([4; 32]), 30.0);
        prop_assert!(rx.open(&bytes, unix_us()).is_err());
        prop_assert_eq!(rx.accepted, 0);
    }
}
