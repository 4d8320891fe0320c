//! The udpm provider against itself: self-delivery (multicast loopback, as LCM does it),
//! several instances on one port, poll-driven use, publishing from another thread, and
//! hostile datagrams sent over a real socket. Run inside a private network namespace:
//! `scripts/netns.sh cargo test -p lcm --offline`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may

mod common;

use std::net::UdpSocket;
use std::os::fd::RawFd;
use std::time::{Duration, Instant};

use common::{pattern, require_netns, url};
use lcm::{Lcm, Limits};

const WAIT: Duration = Duration::from_secs(10);

fn recv_n(lcm: &mut Lcm, n: usize) -> Vec<lcm::Message> {
    let mut out = Vec::new();
    let end = Instant::now() + WAIT;
    while out.len() < n && Instant::now() < end {
        if let Some(m) = lcm.recv_timeout(Some(Duration::from_millis(100))).unwrap() {
            out.push(m);
        }
    }
    out
}

#[test]
fn self_delivery_and_a_second_instance_receive_small_and_fragmented() {
    require_netns();
    let u = url(7720);
    let mut a = Lcm::new(&u).unwrap();
    let mut b = Lcm::new(&u).unwrap();
    a.subscribe("TEL").unwrap();
    b.subscribe("TEL|BIG\\..*").unwrap();
    a.publish("TEL2", b"not for a").unwrap(); // whole-name match: "TEL" does not take TEL2
    a.publish("TEL", b"small").unwrap();
    a.publish("BIG.ONE", &pattern(250_000)).unwrap();
    let got_a = recv_n(&mut a, 1);
    assert_eq!(got_a.len(), 1);
    assert_eq!(
        (got_a[0].channel.as_str(), got_a[0].data.as_slice()),
        ("TEL", b"small".as_slice())
    );
    assert!(
        a.recv_timeout(Some(Duration::from_millis(200)))
            .unwrap()
            .is_none()
    );
    assert_eq!(a.stats().unmatched, 2, "{:?}", a.stats());
    let got_b = recv_n(&mut b, 2);
    assert_eq!(got_b.len(), 2);
    assert_eq!(got_b[0].data, b"small");
    assert_eq!(got_b[1].channel, "BIG.ONE");
    assert!(got_b[1].data == pattern(250_000));
    assert!(
        b.kernel_recv_buffer().unwrap() >= 2_097_152,
        "recv_buf_size honoured"
    );
}

fn readable(fd: RawFd, ms: i32) -> bool {
    let mut p = libc::pollfd {
        fd,
        events: libc::POLLIN,
        revents: 0,
    };
    // SAFETY: one valid pollfd.
    unsafe { libc::poll(&mut p, 1, ms) > 0 }
}

#[test]
fn poll_driven_with_fd_and_zero_timeout() {
    require_netns();
    let mut lcm = Lcm::new(&url(7721)).unwrap();
    lcm.subscribe("P").unwrap();
    let fd = lcm.fd().unwrap();
    assert!(!readable(fd, 0));
    assert!(lcm.recv_timeout(Some(Duration::ZERO)).unwrap().is_none());
    lcm.publish("P", b"1").unwrap();
    assert!(readable(fd, 5000), "fd readable after a message arrives");
    let m = lcm.recv_timeout(Some(Duration::ZERO)).unwrap().unwrap();
    assert_eq!(m.data, b"1");
    assert!(!readable(fd, 0));
}

#[test]
fn publisher_on_another_thread() {
    require_netns();
    let mut lcm = Lcm::new(&url(7722)).unwrap();
    lcm.subscribe("T.*").unwrap();
    let mut p = lcm.publisher().unwrap();
    let h = std::thread::spawn(move || {
        for i in 0..50u8 {
            p.publish("T1", &[i; 100]).unwrap();
        }
    });
    let got = recv_n(&mut lcm, 50);
    h.join().unwrap();
    let firsts: Vec<u8> = got.iter().map(|m| m.data[0]).collect();
    assert_eq!(firsts, (0..50).collect::<Vec<u8>>());
}

#[test]
fn hostile_datagrams_are_dropped_counted_and_memory_stays_bounded() {
    require_netns();
    let u = url(7723);
    let limits = Limits {
        max_message_size: 1 << 20,
        max_buffers: 4,
        max_total_bytes: 3 << 20,
    };
    let mut lcm = Lcm::with_limits(&u, limits).unwrap();
    lcm.subscribe(".*").unwrap();
    let raw = UdpSocket::bind("0.0.0.0:0").unwrap();
    raw.set_multicast_loop_v4(true).unwrap();
    raw.set_multicast_ttl_v4(0).unwrap();
    let dest = "239.255.76.67:7723";
    let lc03 = |seq: u32, size: u32, off: u32, no: u16, n: u16, body: &[u8]| {
        let mut v = b"LC03".to_vec();
        for x in [seq, size, off] {
            v.extend_from_slice(&x.to_be_bytes());
        }
        v.extend_from_slice(&no.to_be_bytes());
        v.extend_from_slice(&n.to_be_bytes());
        v.extend_from_slice(body);
        v
    };
    let mut bad: Vec<Vec<u8>> = vec![
        vec![],
        b"LC0".to_vec(),
        b"LC02\0\0\0\0".to_vec(),
        b"LC02\0\0\0\0no-nul-terminator".to_vec(),
        [b"LC02\0\0\0\0".as_slice(), &[b'x'; 64], b"\0data"].concat(), // channel too long
        b"ZZZZ\0\0\0\0C\0".to_vec(),
        lc03(1, 100, 0, 0, 0, b"C\0x"),
        lc03(1, 100, 0, 5, 2, b"x"),
        lc03(1, u32::MAX, 0, 1, 2, b"x"),
        lc03(1, 10, 9, 1, 2, b"xyz"),
        vec![0xff; 60_000],
    ];
    // A flood of first fragments of distinct 1 MiB messages that never complete.
    for seq in 100..140u32 {
        bad.push(lc03(
            seq,
            1 << 20,
            0,
            0,
            17,
            &[b"F\0".as_slice(), &[0; 1000]].concat(),
        ));
    }
    for d in &bad {
        raw.send_to(d, dest).unwrap();
    }
    raw.send_to(&[b"LC02\0\0\0\x01OK\0".as_slice(), b"fine"].concat(), dest)
        .unwrap();
    let got = recv_n(&mut lcm, 1);
    assert_eq!(got.len(), 1);
    assert_eq!(
        (got[0].channel.as_str(), got[0].data.as_slice()),
        ("OK", b"fine".as_slice())
    );
    let s = lcm.stats();
    assert_eq!(s.messages, 1, "{s:?}");
    assert_eq!(s.dropped_short, 3, "{s:?}");
    assert_eq!(s.dropped_bad_channel, 2, "{s:?}");
    assert_eq!(s.dropped_bad_magic, 2, "{s:?}");
    assert_eq!(s.dropped_bad_fragment, 3, "{s:?}");
    assert_eq!(s.dropped_oversize, 1, "{s:?}");
    assert_eq!(
        s.dropped_incomplete,
        40 - 3,
        "flood evicted down to the limits: {s:?}"
    );
    let (bufs, bytes) = lcm.reassembly_usage();
    assert!(
        bufs <= 4 && bytes <= 3 << 20,
        "reassembly bounded: {bufs} buffers, {bytes} bytes"
    );
}

#[test]
fn a_backlog_of_unwanted_messages_does_not_hold_a_zero_timeout_wait() {
    require_netns();
    let mut lcm = Lcm::new(&url(7724)).unwrap();
    lcm.subscribe("WANTED").unwrap();
    // 1000 unwanted datagrams queued in the socket (loopback delivers as they are sent).
    for _ in 0..1000 {
        lcm.publish("NOISE", &[0; 200]).unwrap();
    }
    std::thread::sleep(Duration::from_millis(50));
    // A zero-timeout wait reads a bounded number (256) past its deadline, then returns.
    assert!(lcm.recv_timeout(Some(Duration::ZERO)).unwrap().is_none());
    assert_eq!(lcm.stats().datagrams, 256);
    assert!(lcm.recv_timeout(Some(Duration::ZERO)).unwrap().is_none());
    assert_eq!(lcm.stats().datagrams, 512);
    // A wanted message behind the backlog is still reached by the following calls.
    lcm.publish("WANTED", b"w").unwrap();
    let mut got = None;
    for _ in 0..10 {
        if let Some(m) = lcm.recv_timeout(Some(Duration::ZERO)).unwrap() {
            got = Some(m);
            break;
        }
    }
    assert_eq!(got.unwrap().data, b"w");
    assert_eq!(lcm.stats().unmatched, 1000);
}
