//! The F Prime link's components through the harness: the deframer turns a byte stream
//! with garbage into the commands it holds (arguments converted to the kernel's), refuses
//! what is not a valid command with an event, and never panics on random bytes; the
//! framer frames events and telemetry only once attached, splits telemetry over frames,
//! and passes what it receives on when its outputs are wired.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use kernel::harness::Harness;
use kernel::packet::{CommandPacket, TlmEntry, TlmPacket};
use kernel::svc::fprime::frame::{self, FrameReader};
use kernel::svc::fprime::{
    FprimeDeframer, FprimeDeframerEvent, FprimeDeframerOut, FprimeFramer, packet,
};
use kernel::{Time, TimeBase, TlmValue, Value};

kernel::commands! {
    /// Commands of a toy.
    pub enum ToyCmd {
        /// Takes a force.
        Set = 0x01 { force: f64, on: bool },
    }
}

/// A deployment of one instance with the toy's commands.
static INSTANCES: [kernel::topology::InstanceDef; 1] = [kernel::topology::InstanceDef {
    name: "toy",
    ty: "Toy",
    base: 0x1000,
    kind: kernel::ComponentKind::Passive,
    commands: <ToyCmd as kernel::CommandSet>::DEFS,
    events: &[],
    channels: &[],
    params: &[],
    inputs: &[],
    outputs: &[],
    sched: &[],
}];

fn framed_command(op: u32, args: &[Value]) -> Vec<u8> {
    let mut p = [0u8; 64];
    let n = packet::encode_command(op, args, &mut p).unwrap();
    let mut out = vec![0u8; n + 12];
    let m = frame::encode(&p[..n], &mut out).unwrap();
    out.truncate(m);
    out
}

#[test]
fn the_deframer_converts_commands_and_refuses_the_rest() {
    let mut h = Harness::new(FprimeDeframer::new(&INSTANCES));
    let mut stream = b"sitting well".to_vec();
    stream.extend(framed_command(
        0x1001,
        &[Value::F64(2.5), Value::Bool(true)],
    ));
    stream.extend(framed_command(0x1001, &[Value::F64(2.5)])); // one argument short
    stream.extend(b"sitting well");
    stream.extend(framed_command(0x7777, &[])); // nobody's: passed on for INVALID_OPCODE
    h.port(FprimeDeframer::on_bytes, 0, &stream[..]);
    let mut args = [0u8; 16];
    let n = kernel::CommandSet::encode_args(
        &ToyCmd::Set {
            force: 2.5,
            on: true,
        },
        &mut args,
    )
    .unwrap();
    assert_eq!(
        h.sent(),
        [
            &FprimeDeframerOut::Command(0, CommandPacket::new(0x1001, 1, &args[..n]).unwrap()),
            &FprimeDeframerOut::Command(0, CommandPacket::new(0x7777, 2, &[]).unwrap()),
        ]
    );
    assert_eq!(
        kernel::assert_event!(h, FprimeDeframerEvent::BadArguments { .. }),
        FprimeDeframerEvent::BadArguments {
            opcode: 0x1001,
            reason: 1
        }
    );
    assert_eq!(h.comp.stats().skipped, 24);
}

proptest::proptest! {
    #[test]
    fn the_deframer_never_panics_on_random_bytes(
        chunks in proptest::collection::vec(proptest::collection::vec(proptest::num::u8::ANY, 0..600), 0..8)
    ) {
        let mut h = Harness::new(FprimeDeframer::new(&INSTANCES));
        for c in &chunks {
            h.port(FprimeDeframer::on_bytes, 0, &c[..]);
        }
        let s = h.comp.stats();
        let total: usize = chunks.iter().map(Vec::len).sum();
        proptest::prop_assert!(s.skipped as usize <= total);
    }
}

#[test]
fn the_framer_frames_once_attached_and_splits_telemetry() {
    let mut h = Harness::new(FprimeFramer::new());
    let t = Time {
        base: TimeBase::Sim,
        seconds: 1,
        micros: 0,
    };
    let mut pkt = TlmPacket::default();
    let mut v = TlmValue::new();
    for i in 0..16 {
        v.push(Value::F64(f64::from(i)));
    }
    for id in 0..24 {
        pkt.entries
            .push(TlmEntry {
                id,
                time: t,
                value: v,
            })
            .unwrap();
    }
    h.port(FprimeFramer::on_tlm, 0, &pkt);
    assert_eq!(h.comp.queued(), 0, "not attached: nothing framed");
    h.comp.attach();
    h.port(FprimeFramer::on_tlm, 0, &pkt);
    // 24 entries of 4 + 11 + 128 bytes: 3 per 512-byte payload, 8 frames.
    let mut ids = Vec::new();
    let mut frames = 0;
    while let Some(f) = h.comp.pop_frame() {
        frames += 1;
        FrameReader::new().feed(&f, |p| {
            let mut r = packet::Reader::new(p.unwrap());
            assert_eq!(r.u16().unwrap(), 1);
            while !r.rest().is_empty() {
                ids.push(r.u32().unwrap());
                r.take(packet::TIME_LEN + 128).unwrap();
            }
        });
    }
    assert_eq!(frames, 8);
    assert_eq!(ids, (0..24).collect::<Vec<_>>());
}
