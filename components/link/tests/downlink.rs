//! The downlink scheduler: responses and events go before telemetry, the byte budget per
//! second holds, every frame it lets out is sealed (opens with the key, sequence numbers
//! one apart), and what does not fit is dropped and counted by reason.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use kernel::bus::CmdResponse;
use kernel::harness::Harness;
use kernel::packet::{Body, Packet, TlmEntry, TlmPacket};
use kernel::svc::link::Frame;
use kernel::{CmdStatus, Time, TimeBase, Value};
use link::downlink::{DownlinkEvent, DownlinkParam, DownlinkTlm};
use link::frame::{self, Direction};
use link::{DownlinkConfig, GroupRule, LinkKey, SecureDownlink, TlmGroups};

const T0: u64 = 1_800_000_000_000_000;

fn key() -> LinkKey {
    LinkKey::new([9; 32])
}

fn downlink(budget: u32) -> Harness<SecureDownlink> {
    let mut h = Harness::new(SecureDownlink::new(DownlinkConfig {
        key: key(),
        first_seq: 100,
        utc_offset_us: T0,
        groups: TlmGroups::default(),
    }));
    h.load_defaults();
    assert_eq!(h.set_param(DownlinkParam::BudgetBps(budget)), CmdStatus::Ok);
    h
}

fn packet(body: Body) -> Frame {
    let mut f = Frame::new();
    f.resize_default(kernel::packet::MAX_PACKET).unwrap();
    let n = Packet::new(0, Time::zero(TimeBase::Sim), body)
        .encode(&mut f)
        .unwrap();
    f.truncate(n);
    f
}

fn response(seq: u32) -> Frame {
    packet(Body::Response(CmdResponse {
        opcode: 1,
        seq,
        status: CmdStatus::Ok,
    }))
}

fn telemetry(n: usize) -> Frame {
    let mut t = TlmPacket::default();
    for i in 0..n {
        let _ = t.entries.push(TlmEntry {
            id: i as u32,
            time: Time::zero(TimeBase::Sim),
            value: kernel::TlmValue::from(Value::F64(1.5)),
        });
    }
    packet(Body::Telemetry(t))
}

fn drain(h: &mut Harness<SecureDownlink>) -> Vec<Packet> {
    let mut out = Vec::new();
    let mut seq = None;
    while let Some(f) = h.invoke(|c, _| c.pop()) {
        let (hd, p) = frame::open(
            &key(),
            Direction::Down,
            &f,
            T0 + h.bus.now.as_micros(),
            1_000_000,
        )
        .unwrap();
        if let Some(s) = seq {
            assert_eq!(hd.seq, s + 1);
        }
        seq = Some(hd.seq);
        out.push(Packet::decode(p).unwrap());
    }
    out
}

#[test]
fn responses_go_before_telemetry_within_the_budget() {
    let mut h = downlink(10_000);
    h.schedule(); // the bucket starts now
    // A burst: telemetry first, then two responses, more than the bucket holds.
    h.advance_us(100_000);
    for _ in 0..6 {
        h.invoke(|c, ctx| c.on_frame(ctx, 0, &telemetry(20)));
    }
    h.invoke(|c, ctx| c.on_frame(ctx, 0, &response(1)));
    h.invoke(|c, ctx| c.on_frame(ctx, 0, &response(2)));
    let mut sent = Vec::new();
    let mut bytes = 0usize;
    for _ in 0..20 {
        h.advance_us(100_000);
        h.schedule();
        let got = drain(&mut h);
        bytes += got.len();
        sent.extend(got);
    }
    // Both responses went out before the queued telemetry that waited for budget.
    let first_response = sent
        .iter()
        .position(|p| matches!(p.body, Body::Response(_)))
        .unwrap();
    // At most what the bucket let out before the responses arrived went first.
    assert!(
        first_response <= 2,
        "responses waited behind telemetry: {first_response}"
    );
    assert_eq!(
        sent.iter()
            .filter(|p| matches!(p.body, Body::Response(_)))
            .count(),
        2
    );
    assert_eq!(sent.len(), 8, "{bytes}");
    // The budget: over 2.1 s at 10 000 B/s, no more than 21 000 bytes plus one burst.
    assert!(
        h.comp.bytes <= 21_000 + 1_000 + frame::MAX_FRAME as u64,
        "{}",
        h.comp.bytes
    );
}

#[test]
fn a_budget_too_small_for_the_stream_drops_and_counts_by_reason() {
    let mut h = downlink(1024);
    h.schedule();
    for _ in 0..100 {
        h.invoke(|c, ctx| c.on_frame(ctx, 0, &telemetry(20)));
    }
    // 32 queued at most: the rest refused as "telemetry queue full" (reason 2).
    let d = h.comp.drops();
    assert_eq!(
        d[1],
        100 - link::downlink::TLM_DEPTH as u32 - h.comp.frames as u32
    );
    assert_eq!(d[0], 0);
    kernel::assert_event!(h, DownlinkEvent::Dropped { .. });
    // Nobody drains the transmit queue: it fills and counts (reason 3).
    for _ in 0..200 {
        h.advance_us(100_000);
        h.schedule();
        h.invoke(|c, ctx| c.on_frame(ctx, 0, &response(7)));
    }
    assert!(h.comp.drops()[2] > 0);
    h.advance_us(100_000);
    h.schedule();
    assert_eq!(h.tlm(DownlinkTlm::DropTxFull), Some(h.comp.drops()[2]));
}

/// Group 0: ids 0x4000..=0x4fff (fast); group 2: 0x0100_0000 and up (housekeeping); the
/// rest group 1.
fn grouped(budget: u32) -> Harness<SecureDownlink> {
    let rules = [
        GroupRule {
            first: 0x4000,
            last: 0x4fff,
            group: 0,
        },
        GroupRule {
            first: 0x0100_0000,
            last: 0x01ff_ffff,
            group: 2,
        },
    ];
    let mut h = Harness::new(SecureDownlink::new(DownlinkConfig {
        key: key(),
        first_seq: 100,
        utc_offset_us: T0,
        groups: TlmGroups::new(&rules, 1).unwrap(),
    }));
    h.load_defaults();
    assert_eq!(h.set_param(DownlinkParam::BudgetBps(budget)), CmdStatus::Ok);
    h
}

/// One packing cycle's packet: `fast` channels of group 0 and `slow` of group 2, mixed.
fn mixed(fast: u32, slow: u32) -> Frame {
    let mut t = TlmPacket::default();
    for i in 0..fast.max(slow) {
        for id in [
            (i < fast).then_some(0x4000 + i),
            (i < slow).then_some(0x0100_0000 + i),
        ]
        .into_iter()
        .flatten()
        {
            t.entries
                .push(TlmEntry {
                    id,
                    time: Time::zero(TimeBase::Sim),
                    value: kernel::TlmValue::from(Value::F64(1.5)),
                })
                .unwrap();
        }
    }
    packet(Body::Telemetry(t))
}

/// Runs `cycles` packing cycles at 10 Hz; returns the telemetry packets received, as
/// (fast entries, slow entries) each.
fn run_cycles(h: &mut Harness<SecureDownlink>, cycles: usize) -> Vec<(usize, usize)> {
    h.schedule();
    let mut got = Vec::new();
    for _ in 0..cycles {
        h.advance_us(100_000);
        h.invoke(|c, ctx| c.on_frame(ctx, 0, &mixed(6, 14)));
        h.schedule();
        for p in drain(h) {
            let Body::Telemetry(t) = p.body else {
                panic!("not telemetry: {p:?}")
            };
            let fast = t.entries.iter().filter(|e| e.id < 0x0100_0000).count();
            got.push((fast, t.entries.len() - fast));
        }
    }
    got
}

#[test]
fn under_a_small_budget_the_fast_group_keeps_its_rate_and_housekeeping_degrades() {
    // Demand: the whole of a cycle's packet (20 entries) every 100 ms is more than 3.4 kB/s;
    // the fast part (6 entries) alone is well under it.
    let whole = (mixed(6, 14).len() + frame::HEADER + frame::MAC) * 10;
    let fast_only = (mixed(6, 0).len() + frame::HEADER + frame::MAC) * 10;
    let budget = 3400;
    assert!(
        whole > budget && fast_only < budget / 2,
        "{whole} {fast_only}"
    );
    let mut h = grouped(budget as u32);
    let got = run_cycles(&mut h, 100);
    // Every packet is one group's: the scheduler split the mixed packets.
    assert!(
        got.iter()
            .all(|&(f, s)| (f == 6 && s == 0) || (f == 0 && s == 14))
    );
    let fast = got.iter().filter(|p| p.0 > 0).count();
    let slow = got.iter().filter(|p| p.1 > 0).count();
    // The fast group kept its 10 Hz: every cycle's fast packet went down (the last one
    // may still wait for budget), none dropped.
    assert!(fast >= 99, "fast packets {fast}");
    let g0 = h.comp.group_stats(0);
    assert_eq!((g0.drop_full, g0.drop_rate, g0.drop_tx), (0, 0, 0));
    assert_eq!(g0.sent as usize, fast);
    // Housekeeping got what was left: fewer packets, its queue overflowing (oldest first),
    // counted by group and reason.
    let g2 = h.comp.group_stats(2);
    assert!(slow < 90 && slow > 0, "slow packets {slow}");
    assert!(g2.drop_full > 0);
    assert_eq!(g2.sent as usize, slow);
    assert_eq!(g2.drop_full as usize + slow + g2.queued as usize, 100);
    assert_eq!(h.comp.drops()[1], g2.drop_full);
    h.advance_us(100_000);
    h.schedule();
    assert_eq!(
        h.tlm(DownlinkTlm::GroupDropFull),
        Some([0, 0, g2.drop_full])
    );
    // The budget held over the 10 s.
    assert!(h.comp.bytes <= 10 * budget as u64 + 2 * frame::MAX_FRAME as u64);

    // The same stream with the priorities swapped: now the control group is the one
    // that degrades (the priority, not the ids, decides).
    let mut h = grouped(budget as u32);
    assert_eq!(h.set_param(DownlinkParam::G0Priority(9)), CmdStatus::Ok);
    let got = run_cycles(&mut h, 100);
    let fast = got.iter().filter(|p| p.0 > 0).count();
    assert!(fast < 90, "fast packets {fast}");
    assert!(h.comp.group_stats(0).drop_full > 0);
    assert_eq!(h.comp.group_stats(2).drop_full, 0);
}

#[test]
fn a_group_rate_limit_decimates_its_packing_cycles_and_counts_them() {
    let mut h = grouped(1_000_000);
    assert_eq!(h.set_param(DownlinkParam::G2RateHz(1.0)), CmdStatus::Ok);
    let got = run_cycles(&mut h, 50);
    let fast = got.iter().filter(|p| p.0 > 0).count();
    let slow = got.iter().filter(|p| p.1 > 0).count();
    // 5 s at 10 Hz: every fast cycle, one housekeeping cycle a second.
    assert_eq!(fast, 50);
    assert_eq!(slow, 5);
    assert_eq!(h.comp.group_stats(2).drop_rate, 45);
    assert_eq!(h.comp.group_stats(0).drop_rate, 0);
    h.advance_us(100_000);
    h.schedule();
    assert_eq!(h.tlm(DownlinkTlm::GroupDropRate), Some([0, 0, 45]));
    assert_eq!(h.tlm(DownlinkTlm::GroupSent), Some([50, 0, 5]));
    // A packet wholly in one group goes down as it came (no re-encoding).
    let mut h = grouped(1_000_000);
    h.schedule();
    h.advance_us(100_000);
    let f = mixed(6, 0);
    h.invoke(|c, ctx| c.on_frame(ctx, 0, &f));
    let out = drain(&mut h);
    assert_eq!(out, vec![Packet::decode(&f).unwrap()]);
}

#[test]
fn the_dictionary_hash_goes_down_once_a_second() {
    let mut h = Harness::new(
        SecureDownlink::new(DownlinkConfig {
            key: key(),
            first_seq: 1,
            utc_offset_us: T0,
            groups: TlmGroups::default(),
        })
        .with_dictionary_hash(0xABCD_1234),
    );
    h.load_defaults();
    // 3 s at 10 Hz: written at 0, 1 and 2 s.
    for _ in 0..30 {
        h.schedule();
        h.advance_us(100_000);
    }
    assert_eq!(
        h.tlm_history(DownlinkTlm::DictionaryHash),
        vec![0xABCD_1234u32; 3]
    );
}
