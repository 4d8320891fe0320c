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
use link::{DownlinkConfig, LinkKey, SecureDownlink};

const T0: u64 = 1_800_000_000_000_000;

fn key() -> LinkKey {
    LinkKey::new([9; 32])
}

fn downlink(budget: u32) -> Harness<SecureDownlink> {
    let mut h = Harness::new(SecureDownlink::new(DownlinkConfig {
        key: key(),
        first_seq: 100,
        utc_offset_us: T0,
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
