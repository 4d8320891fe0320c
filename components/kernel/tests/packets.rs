//! Property tests of the link packets: decoding arbitrary bytes never panics, every valid
//! packet survives an encode/decode round trip, and every single-bit flip of an encoded
//! packet is refused.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use kernel::bus::{CmdResponse, EventRecord};
use kernel::packet::{
    Body, CommandPacket, MAX_CMD_ARGS, MAX_PACKET, MAX_TLM_ENTRIES, Packet, PacketError, TlmEntry,
    TlmPacket,
};
use kernel::time::{Time, TimeBase};
use kernel::{CmdStatus, Severity, Value};
use proptest::prelude::*;

const CRC: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

fn time() -> impl Strategy<Value = Time> {
    (0u8..3, any::<u32>(), 0u32..1_000_000).prop_map(|(b, seconds, micros)| Time {
        base: [TimeBase::None, TimeBase::Sim, TimeBase::Wall][usize::from(b)],
        seconds,
        micros,
    })
}

fn value() -> impl Strategy<Value = Value> {
    prop_oneof![
        any::<bool>().prop_map(Value::Bool),
        any::<u8>().prop_map(Value::U8),
        any::<u16>().prop_map(Value::U16),
        any::<u32>().prop_map(Value::U32),
        any::<u64>().prop_map(Value::U64),
        any::<i8>().prop_map(Value::I8),
        any::<i16>().prop_map(Value::I16),
        any::<i32>().prop_map(Value::I32),
        any::<i64>().prop_map(Value::I64),
        any::<f32>().prop_map(Value::F32),
        any::<f64>().prop_map(Value::F64),
    ]
}

fn status() -> impl Strategy<Value = CmdStatus> {
    prop::sample::select(vec![
        CmdStatus::Ok,
        CmdStatus::InvalidOpcode,
        CmdStatus::ValidationError,
        CmdStatus::FormatError,
        CmdStatus::ExecutionError,
        CmdStatus::Busy,
    ])
}

fn body() -> impl Strategy<Value = Body> {
    prop_oneof![
        (
            any::<u32>(),
            any::<u32>(),
            prop::collection::vec(any::<u8>(), 0..=MAX_CMD_ARGS)
        )
            .prop_map(|(op, seq, args)| Body::Command(CommandPacket::new(op, seq, &args).unwrap())),
        (any::<u32>(), any::<u32>(), status()).prop_map(|(opcode, seq, status)| {
            Body::Response(CmdResponse {
                opcode,
                seq,
                status,
            })
        }),
        (
            any::<u32>(),
            prop::sample::select(Severity::ALL.to_vec()),
            time(),
            prop::collection::vec(value(), 0..=8)
        )
            .prop_map(|(id, severity, time, args)| Body::Event(EventRecord {
                id,
                severity,
                time,
                args: heapless::Vec::from_slice(&args).unwrap(),
            })),
        // At most 19 entries: 24 worst-case ones do not fit a packet (see below).
        prop::collection::vec((any::<u32>(), time(), value()), 0..=19).prop_map(|e| {
            let mut t = TlmPacket::default();
            for (id, time, value) in e {
                t.entries.push(TlmEntry { id, time, value }).unwrap();
            }
            Body::Telemetry(t)
        }),
    ]
}

fn packet() -> impl Strategy<Value = Packet> {
    (any::<u32>(), time(), body()).prop_map(|(seq, t, b)| Packet::new(seq, t, b))
}

fn encode(p: &Packet) -> Vec<u8> {
    let mut buf = [0u8; 1024];
    let n = p.encode(&mut buf).expect("every valid packet fits");
    buf[..n].to_vec()
}

proptest! {
    #[test]
    fn decoding_arbitrary_bytes_never_panics(bytes in prop::collection::vec(any::<u8>(), 0..700)) {
        let _ = Packet::decode(&bytes);
    }

    #[test]
    fn decoding_arbitrary_bytes_behind_a_valid_crc_never_panics(
        bytes in prop::collection::vec(any::<u8>(), 0..400),
        version_one in any::<bool>(),
    ) {
        // Get past the CRC (and often the version) check, so postcard sees the junk.
        let mut b = bytes;
        if version_one && !b.is_empty() {
            b[0] = kernel::packet::VERSION;
        }
        let crc = CRC.checksum(&b).to_le_bytes();
        b.extend_from_slice(&crc);
        match Packet::decode(&b) {
            Ok(p) => prop_assert_eq!(p.header.kind, p.body.kind()),
            Err(e) => prop_assert!(e != PacketError::BadCrc),
        }
    }

    #[test]
    fn every_valid_packet_round_trips(p in packet()) {
        let bytes = encode(&p);
        prop_assert!(bytes.len() <= MAX_PACKET);
        let q = Packet::decode(&bytes).unwrap();
        // Compare the encodings: NaN values are not equal to themselves.
        prop_assert_eq!(encode(&q), bytes);
        prop_assert_eq!(q.header, p.header);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn every_single_bit_flip_is_refused(p in packet()) {
        let bytes = encode(&p);
        for bit in 0..bytes.len() * 8 {
            let mut b = bytes.clone();
            b[bit / 8] ^= 1 << (bit % 8);
            prop_assert_eq!(Packet::decode(&b), Err(PacketError::BadCrc), "bit {}", bit);
        }
        // And every truncation or extension.
        for n in 0..bytes.len() {
            prop_assert!(Packet::decode(&bytes[..n]).is_err());
        }
        let mut longer = bytes.clone();
        longer.push(0);
        prop_assert!(Packet::decode(&longer).is_err());
    }
}

fn worst_time() -> Time {
    Time {
        base: TimeBase::Wall,
        seconds: u32::MAX,
        micros: 999_999,
    }
}

#[test]
fn the_largest_command_and_event_packets_fit_the_limit() {
    let big_event = Body::Event(EventRecord {
        id: u32::MAX,
        severity: Severity::Diagnostic,
        time: worst_time(),
        args: heapless::Vec::from_slice(&[Value::U64(u64::MAX); 8]).unwrap(),
    });
    let cmd = Body::Command(CommandPacket::new(u32::MAX, u32::MAX, &[0xff; MAX_CMD_ARGS]).unwrap());
    for b in [big_event, cmd] {
        let p = Packet::new(u32::MAX, worst_time(), b);
        let mut buf = [0u8; MAX_PACKET];
        let n = p.encode(&mut buf).expect("fits MAX_PACKET");
        assert!(n <= MAX_PACKET);
    }
}

#[test]
fn the_telemetry_service_never_builds_a_packet_too_long_to_encode() {
    use kernel::component::Outbox;
    use kernel::svc::TelemetryService;
    use kernel::svc::tlm_chan::{TlmChan, TlmChanOut};
    // Worst-case entries: 24 of them would encode to about 600 bytes.
    let mut slots: Vec<kernel::TlmSlot> = (0..60)
        .map(|_| kernel::TlmSlot {
            id: u32::MAX,
            value: Value::I64(i64::MIN),
            time: worst_time(),
            valid: true,
            updated: true,
        })
        .collect();
    let mut chan = TlmChan::new();
    let mut out: Outbox<TlmChanOut> = Outbox::new();
    chan.pack(&mut out, worst_time(), slots.iter_mut());
    let mut total = 0;
    while let Some(TlmChanOut::Packet(_, t)) = out.pop() {
        total += t.entries.len();
        let p = Packet::new(u32::MAX, worst_time(), Body::Telemetry(t));
        let mut buf = [0u8; MAX_PACKET];
        let n = p.encode(&mut buf).expect("every packed packet encodes");
        assert!(n <= MAX_PACKET);
    }
    assert_eq!(total, 60, "no value lost to the split");

    // Packed without the size check, they would not encode: a typed error, no panic.
    let mut t = TlmPacket::default();
    for _ in 0..MAX_TLM_ENTRIES {
        t.entries
            .push(TlmEntry {
                id: u32::MAX,
                time: worst_time(),
                value: Value::I64(i64::MIN),
            })
            .unwrap();
    }
    let p = Packet::new(0, worst_time(), Body::Telemetry(t));
    let mut buf = [0u8; 1024];
    assert_eq!(p.encode(&mut buf), Err(PacketError::TooLong));
}
