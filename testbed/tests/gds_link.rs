//! The F Prime link against a fake GDS (a TCP server in the test): the flight software
//! connects to it, the fake GDS sends keepalives, random bytes, an oversized frame, a
//! frame with a wrong CRC, a command nobody owns, a command whose arguments do not decode
//! and valid commands with and without arguments; each bad input is counted and reported
//! by an event that comes down the link, each valid command is answered with
//! `OpCodeDispatched` / `OpCodeCompleted`, and the flight keeps running. Then the fake GDS
//! drops the connection and the flight reconnects.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use kernel::Value;
use kernel::svc::fprime::frame::{self, FrameReader};
use kernel::svc::fprime::packet::{self, Reader};
use std::collections::HashMap;
use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::mpsc;
use std::time::{Duration, Instant};
use testbed::SimFlight;
use testbed::run::{FlightRun, Options, scenario_dir};

/// A downlinked event: its dictionary name and arguments.
type Ev = (String, Vec<Value>);

/// Reads frames from the flight and decodes the events by the dictionary.
fn reader_thread(mut s: TcpStream, tx: mpsc::Sender<Ev>) {
    let dict = SimFlight::fprime_dictionary();
    let mut by_id: HashMap<u64, (String, Vec<kernel::ValueType>)> = HashMap::new();
    for e in dict["events"].as_array().unwrap() {
        let tys = e["formalParams"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| {
                kernel::ValueType::from_name(&p["type"]["name"].as_str().unwrap().to_lowercase())
                    .unwrap()
            })
            .collect();
        by_id.insert(
            e["id"].as_u64().unwrap(),
            (e["name"].as_str().unwrap().into(), tys),
        );
    }
    let mut r = FrameReader::new();
    let mut buf = [0u8; 4096];
    s.set_read_timeout(Some(Duration::from_millis(50))).unwrap();
    loop {
        match s.read(&mut buf) {
            Ok(0) => return,
            Ok(n) => r.feed(&buf[..n], |f| {
                let Ok(p) = f else {
                    panic!("the flight sent a bad frame: {f:?}")
                };
                let mut rd = Reader::new(p);
                if rd.u16().unwrap() != 2 {
                    return;
                }
                let id = rd.u32().unwrap();
                rd.take(packet::TIME_LEN).unwrap();
                let (name, tys) = by_id
                    .get(&u64::from(id))
                    .expect("event id in the dictionary");
                let args = tys.iter().map(|t| rd.value(*t).unwrap()).collect();
                assert!(rd.rest().is_empty(), "{name}: extra bytes");
                let _ = tx.send((name.clone(), args));
            }),
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            Err(_) => return,
        }
    }
}

fn opcode(name: &str) -> u32 {
    let d = SimFlight::fprime_dictionary();
    d["commands"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == name)
        .unwrap_or_else(|| panic!("no command {name}"))["opcode"]
        .as_u64()
        .unwrap() as u32
}

fn framed(payload: &[u8]) -> Vec<u8> {
    let mut out = vec![0u8; payload.len() + 12];
    let n = frame::encode(payload, &mut out).unwrap();
    out.truncate(n);
    out
}

fn command(op: u32, args: &[Value]) -> Vec<u8> {
    let mut buf = [0u8; 64];
    let n = packet::encode_command(op, args, &mut buf).unwrap();
    framed(&buf[..n])
}

/// Steps the flight until `events` holds what `done` wants (or panics after `secs` of
/// wall time).
fn step_until(
    run: &mut FlightRun,
    rx: &mpsc::Receiver<Ev>,
    events: &mut Vec<Ev>,
    secs: f64,
    done: impl Fn(&[Ev]) -> bool,
) {
    let t0 = Instant::now();
    while !done(events) {
        assert!(
            t0.elapsed().as_secs_f64() < secs,
            "timed out; events so far: {events:?}"
        );
        for _ in 0..10 {
            run.step();
        }
        std::thread::sleep(Duration::from_millis(2));
        events.extend(rx.try_iter());
    }
}

fn has(ev: &[Ev], name: &str, args: &[Value]) -> bool {
    ev.iter().any(|(n, a)| n == name && a.starts_with(args))
}

#[test]
fn bad_input_from_the_gds_is_counted_and_reported_and_the_flight_reconnects() {
    let gds = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = gds.local_addr().unwrap().to_string();
    let mut o = Options::new(scenario_dir().join("patch.toml"));
    o.gds = Some(addr);
    o.seconds = Some(1000.0);
    let mut run = FlightRun::new(o).unwrap();
    gds.set_nonblocking(true).unwrap();
    let accept = |run: &mut FlightRun| {
        let t0 = Instant::now();
        loop {
            match gds.accept() {
                Ok((s, _)) => {
                    s.set_nonblocking(false).unwrap();
                    return s;
                }
                Err(_) => {
                    assert!(
                        t0.elapsed() < Duration::from_secs(10),
                        "the flight did not connect"
                    );
                    run.step();
                    std::thread::sleep(Duration::from_millis(5));
                }
            }
        }
    };
    let mut s = accept(&mut run);
    let (tx, rx) = mpsc::channel();
    let rd = s.try_clone().unwrap();
    let t = std::thread::spawn(move || reader_thread(rd, tx));
    let mut events = Vec::new();

    let noop = opcode("cmd_disp.NOOP");
    let set_force = opcode("ctrl.SET_FORCE");
    let nobody = 0x0F00_0001;
    let mut junk = b"sitting well".to_vec();
    // Random bytes (a fixed xorshift stream, no start word in it by construction).
    let mut x = 0x2545_F491_4F6C_DD1Du64;
    for _ in 0..2000 {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        junk.push((x as u8) & 0x7F);
    }
    s.write_all(&junk).unwrap();
    // An oversized frame (length 100000), then a frame with a wrong CRC.
    s.write_all(&[0xde, 0xad, 0xbe, 0xef, 0x00, 0x01, 0x86, 0xa0])
        .unwrap();
    let mut bad = command(noop, &[]);
    let last = bad.len() - 1;
    bad[last] ^= 0x55;
    s.write_all(&bad).unwrap();
    // A command nobody owns, one with arguments that do not decode (3 bytes for an F64),
    // a keepalive, then good commands without and with arguments.
    s.write_all(&command(nobody, &[])).unwrap();
    let mut short = command(set_force, &[]);
    let mut payload = short[8..short.len() - 4].to_vec();
    payload.extend_from_slice(&[1, 2, 3]);
    short = framed(&payload);
    s.write_all(&short).unwrap();
    s.write_all(b"sitting well").unwrap();
    s.write_all(&command(noop, &[])).unwrap();
    s.write_all(&command(set_force, &[Value::F64(12.5)]))
        .unwrap();

    step_until(&mut run, &rx, &mut events, 30.0, |ev| {
        has(
            ev,
            "fp_deframer.BAD_FRAME",
            &[Value::U8(1), Value::U32(100_000)],
        ) && has(ev, "fp_deframer.BAD_FRAME", &[Value::U8(2), Value::U32(6)])
            && has(
                ev,
                "fp_deframer.BAD_ARGUMENTS",
                &[Value::U32(set_force), Value::U8(1)],
            )
            && has(ev, "cmd_disp.INVALID_OPCODE", &[Value::U32(nobody)])
            && has(
                ev,
                "cmd_disp.OpCodeError",
                &[Value::U32(nobody), Value::U8(1)],
            )
            && has(
                ev,
                "cmd_disp.OpCodeDispatched",
                &[Value::U32(noop), Value::I32(2)],
            )
            && has(ev, "cmd_disp.OpCodeCompleted", &[Value::U32(noop)])
            && has(ev, "cmd_disp.OpCodeCompleted", &[Value::U32(set_force)])
            && has(ev, "ctrl.FORCE_SET", &[Value::F64(12.5)])
    });
    let st = run.topo.fp_deframer.comp.stats();
    assert_eq!((st.oversized, st.bad_crc, st.frames), (1, 1, 4), "{st:?}");
    assert!(st.skipped >= 2000 + 24, "{st:?}");
    assert!(run.topo.fp_deframer.comp.stats().frames >= 4);

    // The GDS goes away: the flight reconnects and is commanded again.
    s.shutdown(std::net::Shutdown::Both).unwrap();
    t.join().unwrap();
    let s2 = accept(&mut run);
    let (tx, rx) = mpsc::channel();
    let rd = s2.try_clone().unwrap();
    let t = std::thread::spawn(move || reader_thread(rd, tx));
    let mut events = Vec::new();
    (&s2).write_all(&command(noop, &[])).unwrap();
    step_until(&mut run, &rx, &mut events, 30.0, |ev| {
        has(ev, "cmd_disp.OpCodeCompleted", &[Value::U32(noop)])
    });
    let s = run.summary();
    s2.shutdown(std::net::Shutdown::Both).unwrap();
    t.join().unwrap();
    drop(run);
    assert!(s["sim_seconds"].as_f64().unwrap() > 0.0);
}
