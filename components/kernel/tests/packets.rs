//! Property tests of the link packets: decoding arbitrary bytes never panics, every valid
//! packet survives an encode/decode round trip, and every single-bit flip of an encoded
//! packet is refused. Structured telemetry values (arrays, structs) round-trip too and
//! decode into named scalars with nothing but the dictionary's JSON type.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use kernel::bus::{CmdResponse, EventRecord};
use kernel::packet::{
    Body, CommandPacket, MAX_CMD_ARGS, MAX_PACKET, MAX_TLM_ENTRIES, Packet, PacketError, TlmEntry,
    TlmPacket,
};
use kernel::time::{Time, TimeBase};
use kernel::tlm::{MAX_TLM_SCALARS, Pose, Quat, TlmData, TlmValue, Vec3};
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

/// A telemetry value of 1 to MAX_TLM_SCALARS scalars of any types.
fn tlm_value() -> impl Strategy<Value = TlmValue> {
    prop_oneof![
        value().prop_map(TlmValue::from),
        prop::collection::vec(value(), 1..=MAX_TLM_SCALARS).prop_map(|v| {
            let mut t = TlmValue::new();
            for x in v {
                assert!(t.push(x));
            }
            t
        }),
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
        // As many entries as fit a packet (see the telemetry service's split below).
        prop::collection::vec((any::<u32>(), time(), tlm_value()), 0..=MAX_TLM_ENTRIES).prop_map(
            |e| {
                let mut t = TlmPacket::default();
                for (id, time, value) in e {
                    t.entries.push(TlmEntry { id, time, value }).unwrap();
                    if !fits(&t) {
                        t.entries.pop();
                        break;
                    }
                }
                Body::Telemetry(t)
            }
        ),
    ]
}

/// True when a packet of these entries with the largest header encodes within the limit.
fn fits(t: &TlmPacket) -> bool {
    let p = Packet::new(u32::MAX, worst_time(), Body::Telemetry(t.clone()));
    p.encode(&mut [0u8; 2048]).is_ok()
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
    fn structured_values_round_trip_to_their_types(
        q in prop::array::uniform7(any::<f64>()),
        p in prop::array::uniform7(-1e3f64..1e3),
        us in prop::array::uniform4(any::<u64>()),
    ) {
        let pose = Pose::new(Vec3::new(p[0], p[1], p[2]), Quat::new(p[3], p[4], p[5], p[6]));
        let mut t = TlmPacket::default();
        for (id, value) in [(1, TlmValue::of(&q)), (2, TlmValue::of(&pose)), (3, TlmValue::of(&us))] {
            t.entries.push(TlmEntry { id, time: worst_time(), value }).unwrap();
        }
        let bytes = encode(&Packet::new(7, worst_time(), Body::Telemetry(t)));
        let Body::Telemetry(back) = Packet::decode(&bytes).unwrap().body else {
            panic!("not telemetry")
        };
        let [a, b, c] = &back.entries[..] else { panic!("three entries") };
        prop_assert!(<[f64; 7]>::TYPE.matches(&a.value));
        let q2 = a.value.to::<[f64; 7]>().unwrap();
        prop_assert!(q2.iter().zip(&q).all(|(x, y)| x.to_bits() == y.to_bits()));
        prop_assert!(Pose::TYPE.matches(&b.value));
        prop_assert_eq!(b.value.to::<Pose>(), Some(pose));
        prop_assert_eq!(c.value.to::<[u64; 4]>(), Some(us));
        prop_assert_eq!(c.value.to::<Pose>(), None, "another shape does not decode as a Pose");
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

fn largest_like(value: &TlmValue) -> TlmEntry {
    TlmEntry {
        id: u32::MAX,
        time: worst_time(),
        value: *value,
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
    // Worst-case entries: 24 scalar ones would encode to about 600 bytes; a structured
    // one of MAX_TLM_SCALARS worst-case scalars to about 200.
    let worst_struct = {
        let mut v = TlmValue::new();
        while v.push(Value::I64(i64::MIN)) {}
        v
    };
    assert_eq!(worst_struct.len(), MAX_TLM_SCALARS);
    let mut bytes = [0u8; 512];
    let largest = TlmEntry {
        id: u32::MAX,
        time: worst_time(),
        value: worst_struct,
    };
    let n = postcard::to_slice(&largest, &mut bytes).unwrap().len();
    assert!(
        n <= TlmEntry::MAX_ENCODED,
        "{n} bytes: MAX_ENCODED is a bound"
    );
    let mut counts = Vec::new();
    for value in [TlmValue::from(Value::I64(i64::MIN)), worst_struct] {
        // 30 fit the outbox (16 packets) even at two worst-case structured values each.
        let mut slots: Vec<kernel::TlmSlot> = (0..30)
            .map(|_| kernel::TlmSlot {
                id: u32::MAX,
                value,
                time: worst_time(),
                valid: true,
                updated: true,
            })
            .collect();
        let mut chan = TlmChan::new();
        let mut out: Outbox<TlmChanOut> = Outbox::new();
        chan.pack(&mut out, worst_time(), slots.iter_mut());
        let pkts: Vec<TlmPacket> = std::iter::from_fn(|| out.pop())
            .map(|TlmChanOut::Packet(_, t)| t)
            .collect();
        let total: usize = pkts.iter().map(|t| t.entries.len()).sum();
        assert_eq!(total, 30, "no value lost to the split");
        for (i, t) in pkts.iter().enumerate() {
            assert!(t.entries.iter().all(|e| e.value.bits_eq(&value)));
            assert!(fits(t), "every packed packet encodes");
            let mut more = t.clone();
            if i + 1 < pkts.len() && more.entries.push(largest_like(&value)).is_ok() {
                assert!(!fits(&more), "packet {i} is split by size only when full");
            }
        }
        counts.push(pkts.len());
    }
    assert!(
        counts[1] > counts[0],
        "structured values take more packets: {counts:?}"
    );

    // Packed without the size check, they would not encode: a typed error, no panic.
    let mut t = TlmPacket::default();
    for _ in 0..MAX_TLM_ENTRIES {
        t.entries
            .push(TlmEntry {
                id: u32::MAX,
                time: worst_time(),
                value: Value::I64(i64::MIN).into(),
            })
            .unwrap();
    }
    let p = Packet::new(0, worst_time(), Body::Telemetry(t));
    let mut buf = [0u8; 1024];
    assert_eq!(p.encode(&mut buf), Err(PacketError::TooLong));
}

kernel::tlm_struct! {
    /// A struct with mixed field types and a nested struct, for the dictionary test.
    struct Probe {
        mode: u8,
        at: Vec3,
        counts: [u16; 3],
        ok: bool,
    }
}

kernel::telemetry! {
    /// Channels of every shape.
    enum ProbeTlm {
        /// A scalar.
        S = 0x00: f32,
        /// An array.
        A = 0x01: [i32; 5],
        /// A struct.
        P = 0x02: Probe,
    }
}

/// Walks a dictionary JSON type: appends `(column name, scalar type name)` per scalar.
fn json_columns(name: &str, ty: &serde_json::Value, out: &mut Vec<(String, String)>) {
    if let Some(s) = ty.as_str() {
        out.push((name.to_string(), s.to_string()));
        return;
    }
    match ty["kind"].as_str() {
        Some("array") => {
            for i in 0..ty["len"].as_u64().unwrap() {
                json_columns(&format!("{name}[{i}]"), &ty["elem"], out);
            }
        }
        Some("struct") => {
            for f in ty["fields"].as_array().unwrap() {
                json_columns(
                    &format!("{name}.{}", f["name"].as_str().unwrap()),
                    &f["ty"],
                    out,
                );
            }
        }
        k => panic!("unknown kind {k:?}"),
    }
}

fn type_name(v: &Value) -> &'static str {
    v.ty().name()
}

#[test]
fn telemetry_of_every_shape_decodes_with_the_dictionary_type_alone() {
    use kernel::ChannelSet;
    let probe = Probe {
        mode: 3,
        at: Vec3::new(0.5, -1.0, 2.0),
        counts: [1, 2, 65535],
        ok: true,
    };
    let sent = [
        ProbeTlm::S(1.25),
        ProbeTlm::A([-5, 0, 5, i32::MAX, i32::MIN]),
        ProbeTlm::P(probe),
    ];
    let mut t = TlmPacket::default();
    for ch in &sent {
        let id = ProbeTlm::DEFS[ch.index()].local;
        t.entries
            .push(TlmEntry {
                id,
                time: worst_time(),
                value: ch.value(),
            })
            .unwrap();
    }
    let bytes = encode(&Packet::new(1, worst_time(), Body::Telemetry(t)));
    // The ground side: the bytes and, per channel, the dictionary's JSON type.
    let dict: Vec<serde_json::Value> = ProbeTlm::DEFS.iter().map(|d| d.ty.to_json()).collect();
    assert_eq!(dict[0], serde_json::json!("f32"));
    assert_eq!(
        dict[1],
        serde_json::json!({"kind": "array", "elem": "i32", "len": 5})
    );
    assert_eq!(dict[2]["kind"], "struct");
    assert_eq!(dict[2]["name"], "Probe");
    assert_eq!(dict[2]["fields"][1]["ty"]["name"], "Vec3");
    let Body::Telemetry(back) = Packet::decode(&bytes).unwrap().body else {
        panic!("not telemetry")
    };
    let mut decoded = Vec::new();
    for e in &back.entries {
        let mut cols = Vec::new();
        json_columns(&format!("probe.{}", e.id), &dict[e.id as usize], &mut cols);
        assert_eq!(
            cols.len(),
            e.value.len(),
            "as many scalars as the type names"
        );
        for ((name, ty), v) in cols.into_iter().zip(e.value.iter()) {
            assert_eq!(ty, type_name(&v), "{name} has its dictionary type");
            decoded.push((name, v.to_string()));
        }
    }
    let want: Vec<(String, String)> = [
        ("probe.0", "1.25"),
        ("probe.1[0]", "-5"),
        ("probe.1[1]", "0"),
        ("probe.1[2]", "5"),
        ("probe.1[3]", "2147483647"),
        ("probe.1[4]", "-2147483648"),
        ("probe.2.mode", "3"),
        ("probe.2.at.x", "0.5"),
        ("probe.2.at.y", "-1"),
        ("probe.2.at.z", "2"),
        ("probe.2.counts[0]", "1"),
        ("probe.2.counts[1]", "2"),
        ("probe.2.counts[2]", "65535"),
        ("probe.2.ok", "true"),
    ]
    .iter()
    .map(|(a, b)| (a.to_string(), b.to_string()))
    .collect();
    assert_eq!(decoded, want);
    // And the kernel's own flattening gives the same names.
    let kernel_cols: Vec<String> = ProbeTlm::DEFS
        .iter()
        .flat_map(|d| d.ty.columns(&format!("probe.{}", d.local)))
        .collect();
    assert_eq!(
        kernel_cols,
        want.iter().map(|w| w.0.clone()).collect::<Vec<_>>()
    );
    assert_eq!(back.entries[2].value.to::<Probe>(), Some(probe));
}

/// Postcard's own encoding of a packet (the reference the codec must match byte for byte).
fn postcard_bytes(p: &Packet) -> Vec<u8> {
    postcard::to_allocvec(p).unwrap()
}

/// Postcard's own decoding of a packet's body bytes (no CRC): the packet and what is left.
fn postcard_decode(b: &[u8]) -> Option<(Packet, usize)> {
    let mut de = postcard::Deserializer::from_bytes(b);
    let p = <Packet as serde::Deserialize>::deserialize(&mut de).ok()?;
    let rest = de.finalize().ok()?;
    Some((p, rest.len()))
}

proptest! {
    #[test]
    fn the_codec_writes_what_postcard_writes(p in packet()) {
        let mut buf = [0u8; 1024];
        let n = kernel::codec::encode(&p, &mut buf).unwrap();
        prop_assert_eq!(&buf[..n], &postcard_bytes(&p)[..]);
        let q = kernel::codec::decode(&buf[..n]).unwrap();
        prop_assert_eq!(postcard_bytes(&q), postcard_bytes(&p));
    }

    #[test]
    fn a_telemetry_entrys_computed_length_is_its_encodings(
        id in any::<u32>(),
        t in time(),
        value in tlm_value(),
    ) {
        // What the telemetry service splits packets by, against what postcard writes.
        let e = TlmEntry { id, time: t, value };
        let n = postcard::to_allocvec(&e).unwrap().len();
        prop_assert_eq!(e.encoded_len(), n);
        prop_assert!(n <= TlmEntry::MAX_ENCODED);
    }

    #[test]
    fn decoding_in_place_over_another_packet_gives_the_packet_alone(p in packet(), before in packet()) {
        // `decode_from` reuses the packet it fills (a telemetry body's entries are
        // overwritten in place): whatever it held before leaves no trace.
        let bytes = encode(&p);
        let mut q = before;
        q.decode_from(&bytes).unwrap();
        prop_assert_eq!(encode(&q), bytes);
        prop_assert_eq!(postcard_bytes(&q), postcard_bytes(&p));
    }

    #[test]
    fn the_codec_reads_what_postcard_reads_and_refuses_what_it_refuses(
        p in packet(),
        edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..4),
        cut in any::<prop::sample::Index>(),
        junk in prop::collection::vec(any::<u8>(), 0..64),
        which in 0u8..3,
    ) {
        // Valid bytes with a few bytes replaced, truncated, or plain junk.
        let mut b = postcard_bytes(&p);
        match which {
            0 => for (i, v) in &edits { let k = i.index(b.len()); b[k] = *v; },
            1 => { let k = cut.index(b.len() + 1); b.truncate(k); }
            _ => b = junk,
        }
        // Exactly the bytes of one packet (postcard: decoded, nothing left over).
        let ours = kernel::codec::decode(&b).ok().map(|q| postcard_bytes(&q));
        let theirs = postcard_decode(&b).filter(|(_, rest)| *rest == 0).map(|(q, _)| postcard_bytes(&q));
        prop_assert_eq!(ours, theirs);
    }
}

#[test]
fn over_long_and_overflowing_varints_are_refused_as_postcard_refuses_them() {
    // Header: version 1, kind Command (index 0), then the sequence number as a varint.
    for (seq, valid) in [
        (&[0x80, 0x80, 0x80, 0x80, 0x10][..], false), // u32 overflow in the fifth byte
        (&[0x80, 0x80, 0x80, 0x80, 0x80, 0x00], false), // six bytes
        (&[0xff, 0xff, 0xff, 0xff, 0x0f], true),      // u32::MAX: fine
    ] {
        let mut b = vec![1u8, 0];
        b.extend_from_slice(seq);
        b.extend_from_slice(&[1, 0, 0, 0, 0, 0, 0]); // time, body: command 0, 0, no args
        let ours = kernel::codec::decode(&b).ok().map(|q| postcard_bytes(&q));
        let theirs = postcard_decode(&b)
            .filter(|(_, r)| *r == 0)
            .map(|(q, _)| postcard_bytes(&q));
        assert_eq!(ours, theirs, "{seq:x?}");
        assert_eq!(ours.is_some(), valid, "{seq:x?}");
    }
}
