//! Runs the example deployment for N ticks of simulated time, sends it a command through
//! its uplink as the ground would, and prints what came down. `--dictionary` prints the
//! deployment's dictionary instead.

use kernel::packet::{Body, CommandPacket, Packet};
use kernel::time::{Clock, SimClock};
use topology::example::Example;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args
        .iter()
        .any(|a| a == "--dictionary" || a == "dictionary")
    {
        println!(
            "{}",
            serde_json::to_string_pretty(&Example::dictionary()).unwrap_or_default()
        );
        return;
    }
    let ticks: u64 = args
        .iter()
        .position(|a| a == "--ticks")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok())
        .unwrap_or(2000);

    let mut topo = Example::build(None);
    topo.start();
    let mut clock = SimClock::new();
    let mut sent_cmd = false;
    for k in 0..ticks {
        topo.tick(clock.now());
        clock.step(Example::BASE_PERIOD_US);
        if k == ticks / 2 && !sent_cmd {
            // The ground resets the counter: a Reset command, framed as on the link.
            let Some(cmd) = CommandPacket::new(0x1000, 1, &[]) else {
                continue;
            };
            let pkt = Packet::new(0, clock.now(), Body::Command(cmd));
            let mut buf = [0u8; 512];
            if let Ok(n) = pkt.encode(&mut buf) {
                let (c, mut ctx) = topo.deframer.split(&mut topo.bus);
                c.on_bytes(&mut ctx, 0, &buf[..n]);
                topo.propagate();
            }
            sent_cmd = true;
        }
    }

    println!(
        "example deployment: {ticks} ticks of {} us",
        Example::BASE_PERIOD_US
    );
    let mut events = Vec::new();
    let mut tlm_values = 0usize;
    for f in topo.ground.comp.frames.iter() {
        match Packet::decode(f) {
            Ok(Packet {
                body: Body::Event(e),
                ..
            }) => events.push(e),
            Ok(Packet {
                body: Body::Telemetry(t),
                ..
            }) => tlm_values += t.entries.len(),
            Ok(Packet {
                body: Body::Response(r),
                ..
            }) => {
                println!(
                    "  response: opcode {:#x} seq {} -> {}",
                    r.opcode,
                    r.seq,
                    r.status.name()
                )
            }
            _ => {}
        }
    }
    println!(
        "  frames downlinked: {} (last {} kept)",
        topo.ground.comp.received,
        topo.ground.comp.frames.len()
    );
    println!("  telemetry values in kept frames: {tlm_values}");
    for e in &events {
        println!(
            "  event: {}",
            kernel::dictionary::event_text(Example::INSTANCES, e)
        );
    }
    for s in topo.telemetry().filter(|s| s.valid) {
        if let Some(name) = kernel::dictionary::channel_name(Example::INSTANCES, s.id) {
            println!("  tlm {name} = {}", s.value);
        }
    }
    println!("  dropped anywhere: {}", topo.total_dropped());
}
