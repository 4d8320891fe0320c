//! Property tests on hostile input: arbitrary and mutated datagrams into the reassembler,
//! arbitrary and damaged log bytes into the log reader, arbitrary bytes into the decoders
//! and the schema parser. No panic, bounded memory, never a wrong message.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may

use std::net::SocketAddr;

use lcm::LcmType;
use lcm::eventlog::{LogReader, LogWriter};
use lcm::schema::Schema;
use lcm::types::{PacketT, TelemetryT, sample_telemetry};
use lcm::wire::{self, Complete, Limits, Reassembler};
use proptest::prelude::*;

const LIMITS: Limits = Limits {
    max_message_size: 400_000,
    max_buffers: 4,
    max_total_bytes: 600_000,
};

fn datagrams(seq: u32, ch: &str, data: &[u8]) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    let mut scratch = Vec::new();
    wire::for_each_datagram::<()>(seq, ch, data, &mut scratch, |d| {
        out.push(d.to_vec());
        Ok(())
    })
    .unwrap()
    .unwrap();
    out
}

/// A datagram that is mostly a plausible LC03 fragment header with random fields.
fn fragmentish() -> impl Strategy<Value = Vec<u8>> {
    (
        any::<u8>(),
        0u32..1_000_000,
        0u32..500_000,
        0u16..8,
        0u16..8,
        prop::collection::vec(any::<u8>(), 0..3000),
    )
        .prop_map(|(seq, size, off, no, n, body)| {
            let mut v = b"LC03".to_vec();
            v.extend_from_slice(&u32::from(seq % 4).to_be_bytes());
            v.extend_from_slice(&size.to_be_bytes());
            v.extend_from_slice(&off.to_be_bytes());
            v.extend_from_slice(&no.to_be_bytes());
            v.extend_from_slice(&n.to_be_bytes());
            v.extend_from_slice(&body);
            v
        })
}

fn any_datagram() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        prop::collection::vec(any::<u8>(), 0..100),
        prop::collection::vec(any::<u8>(), 0..70_000),
        fragmentish(),
        prop::collection::vec(any::<u8>(), 0..200)
            .prop_map(|b| [b"LC02\0\0\0\0".as_slice(), &b].concat()),
    ]
}

proptest! {
    // A fixed seed keeps runs reproducible; the regression file keeps past failures.
    #![proptest_config(ProptestConfig {
        cases: 256,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x4c43_3033),
        ..ProptestConfig::default()
    })]

    #[test]
    fn arbitrary_datagrams_never_panic_and_memory_stays_bounded(
        dgrams in prop::collection::vec((0u16..3, any_datagram()), 0..60)
    ) {
        let mut r = Reassembler::new(LIMITS);
        for (src, d) in &dgrams {
            let from = SocketAddr::from(([127, 0, 0, 1], 1000 + src));
            if let Some(c) = r.accept(from, d) {
                prop_assert!(c.channel().len() <= wire::MAX_CHANNEL_LEN);
                prop_assert!(c.data().len() <= LIMITS.max_message_size);
            }
            prop_assert!(r.buffers() <= LIMITS.max_buffers);
            prop_assert!(r.buffered_bytes() <= LIMITS.max_total_bytes);
        }
        prop_assert_eq!(r.stats.datagrams, dgrams.len() as u64);
    }

    #[test]
    fn shuffled_duplicated_or_lost_fragments_give_the_message_or_nothing(
        size in 65_500usize..350_000,
        seed in any::<u64>(),
        drop_one in any::<bool>(),
        noise in prop::collection::vec(fragmentish(), 0..5),
    ) {
        let data: Vec<u8> = (0..size).map(|i| (i as u64 ^ seed).wrapping_mul(0x9e37_79b9) as u8).collect();
        let mut d = datagrams(7, "FUZZ", &data);
        // Deterministic shuffle and duplication from the seed.
        let n = d.len();
        for i in 0..n {
            let j = (seed.rotate_left(i as u32) as usize) % n;
            d.swap(i, j);
        }
        d.push(d[(seed as usize) % n].clone());
        if drop_one {
            d.remove((seed as usize >> 8) % n);
        }
        // Room for every noise message besides ours, so the limits never evict ours.
        let roomy = Limits { max_buffers: 8, max_total_bytes: 8 * LIMITS.max_message_size, ..LIMITS };
        let mut r = Reassembler::new(roomy);
        let other = SocketAddr::from(([127, 0, 0, 2], 9));
        let me = SocketAddr::from(([127, 0, 0, 1], 9));
        let mut done = 0;
        for (k, g) in d.iter().enumerate() {
            if let Some(x) = noise.get(k) {
                let _ = r.accept(other, x);
            }
            if let Some(c) = r.accept(me, g) {
                prop_assert_eq!(c, Complete::Long { channel: "FUZZ", data: &data });
                done += 1;
            }
        }
        // A lost fragment can be stood in for by nothing: then no message at all. The
        // duplicate may be the lost one's twin, so with drop_one either outcome is fine.
        if !drop_one {
            prop_assert_eq!(done, 1);
        }
        prop_assert!(done <= 1);
    }

    #[test]
    fn arbitrary_log_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..4000)) {
        let mut n = 0usize;
        let mut total = 0usize;
        for e in LogReader::with_max_data(bytes.as_slice(), 1 << 16) {
            match e {
                Ok(ev) => {
                    total += 28 + ev.channel.len() + ev.data.len();
                    n += 1;
                }
                Err(e) => {
                    prop_assert_eq!(e.offset as usize, total);
                    prop_assert_eq!(e.events as usize, n);
                }
            }
            prop_assert!(total <= bytes.len());
        }
    }

    #[test]
    fn damaged_log_yields_the_events_before_the_damage(
        events in prop::collection::vec(("[A-Z]{1,8}", prop::collection::vec(any::<u8>(), 0..300)), 1..8),
        at in any::<prop::sample::Index>(),
        xor in 1u8..,
    ) {
        let mut w = LogWriter::new(Vec::new());
        let mut starts = Vec::new();
        let mut off = 0;
        for (i, (ch, data)) in events.iter().enumerate() {
            starts.push(off);
            w.write_event(i as i64 * 10, ch, data).unwrap();
            off += 28 + ch.len() + data.len();
        }
        let mut bytes = w.into_inner().unwrap();
        let pos = at.index(bytes.len());
        bytes[pos] ^= xor;
        let first_bad = starts.iter().rposition(|&s| s <= pos).unwrap();
        let got: Vec<_> = LogReader::new(bytes.as_slice()).collect();
        // Every event wholly before the damaged record reads back intact.
        for (i, (ch, data)) in events.iter().enumerate().take(first_bad) {
            let ev = got[i].as_ref().unwrap();
            prop_assert_eq!(&ev.channel, ch);
            prop_assert_eq!(&ev.data, data);
        }
    }

    #[test]
    fn arbitrary_bytes_into_decoders_and_schema_parser(bytes in prop::collection::vec(any::<u8>(), 0..600)) {
        let mut with_fp = TelemetryT::fingerprint().to_be_bytes().to_vec();
        with_fp.extend_from_slice(&bytes);
        let _ = TelemetryT::decode(&with_fp);
        let mut with_fp = PacketT::fingerprint().to_be_bytes().to_vec();
        with_fp.extend_from_slice(&bytes);
        if let Ok(p) = PacketT::decode(&with_fp) {
            prop_assert!(p.data.len() <= bytes.len());
        }
        let _ = Schema::parse(&String::from_utf8_lossy(&bytes));
    }

    #[test]
    fn mutated_messages_into_generated_decoders(
        flips in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8),
        cut in any::<prop::sample::Index>(),
    ) {
        // A valid message with a few bytes changed, then maybe truncated: the generated
        // decoders return an error or a value that re-encodes to exactly those bytes.
        let mut b = sample_telemetry(3).encode().unwrap();
        for (i, v) in &flips {
            let k = 8 + i.index(b.len() - 8);
            b[k] = *v;
        }
        if let Ok(t) = TelemetryT::decode(&b) {
            let mut again = t.encode().unwrap();
            // `boolean` decodes any nonzero byte as true and re-encodes it as 1.
            prop_assert_eq!(again[8 + 13], u8::from(b[8 + 13] != 0));
            again[8 + 13] = b[8 + 13];
            prop_assert_eq!(again, b.clone());
        }
        let short = &b[..cut.index(b.len())];
        prop_assert!(TelemetryT::decode(short).is_err());
        let e = cov::EverythingT {
            n: 1,
            var_by_n: vec![5],
            grid: vec![[1.0; 4]],
            many: vec![cov::InnerT { a: 1, s: "x".into() }],
            qualified: [vec![cov::InnerT::default()], vec![cov::InnerT::default()]],
            ..Default::default()
        };
        let mut b = e.encode().unwrap();
        for (i, v) in &flips {
            let k = 8 + i.index(b.len() - 8);
            b[k] = *v;
        }
        let _ = cov::EverythingT::decode(&b);
        let _ = cov::SelfRefT::decode(&b);
    }
}

/// The types generated from `tests/data/coverage.lcm` (see build.rs).
#[allow(
    dead_code,
    missing_docs,
    clippy::identity_op,
    clippy::erasing_op,
    clippy::approx_constant
)]
mod cov {
    use lcm::LcmType;
    use lcm::codec::{DecodeError, Decoder, EncodeError, Encoder};
    include!(concat!(env!("OUT_DIR"), "/coverage_types.rs"));
}
