//! The `udpm` provider: LCM over UDP multicast.
//!
//! Like LCM, it sends from one socket (multicast TTL from the URL, multicast loopback on, so
//! a process receives its own messages, and so do other LCM processes on the host) and
//! receives on another bound to the group and port with `SO_REUSEADDR`/`SO_REUSEPORT`, so
//! several processes share the port. The receive socket is non-blocking; waiting is done
//! with `poll(2)` on its file descriptor, which callers may also poll themselves.

use std::io;
use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4, UdpSocket};
use std::os::fd::{AsRawFd, RawFd};
use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

use socket2::{Domain, Protocol, Socket, Type};

use crate::url::UdpmParams;
use crate::wire::{self, Complete, Limits, MAX_DATAGRAM, Reassembler};

/// Datagrams still read after the deadline of a bounded wait (so a zero timeout drains what
/// is already queued, up to this many, before giving up).
const OVERDUE_BUDGET: usize = 256;

/// The sending half: cheap to clone, `Send`, shareable between threads.
#[derive(Debug)]
pub(crate) struct UdpmSender {
    sock: UdpSocket,
    dest: SocketAddr,
    seqno: Arc<AtomicU32>,
    scratch: Vec<u8>,
}

impl UdpmSender {
    pub(crate) fn try_clone(&self) -> io::Result<UdpmSender> {
        Ok(UdpmSender {
            sock: self.sock.try_clone()?,
            dest: self.dest,
            seqno: Arc::clone(&self.seqno),
            scratch: Vec::new(),
        })
    }

    pub(crate) fn publish(&mut self, channel: &str, data: &[u8]) -> Result<(), crate::Error> {
        // One sequence number per message, shared by the clones of this sender.
        let seqno = self.seqno.fetch_add(1, Ordering::Relaxed);
        let (sock, dest) = (&self.sock, self.dest);
        let sent = wire::for_each_datagram(seqno, channel, data, &mut self.scratch, |d| {
            let n = sock.send_to(d, dest)?;
            if n == d.len() {
                Ok(())
            } else {
                Err(io::Error::new(
                    io::ErrorKind::WriteZero,
                    "short datagram write",
                ))
            }
        })?;
        sent.map_err(|e| crate::Error::Io("udpm send", e))
    }
}

/// The receiving half.
#[derive(Debug)]
pub(crate) struct UdpmReceiver {
    sock: UdpSocket,
    buf: Vec<u8>,
    pub(crate) reasm: Reassembler,
    kernel_rbuf: usize,
}

pub(crate) fn open(
    p: &UdpmParams,
    limits: Limits,
) -> Result<(UdpmSender, UdpmReceiver), crate::Error> {
    let ctx = |what: &'static str| move |e: io::Error| crate::Error::Io(what, e);
    let dest = SocketAddr::V4(SocketAddrV4::new(p.addr, p.port));

    let send = UdpSocket::bind((Ipv4Addr::UNSPECIFIED, 0)).map_err(ctx("udpm send socket"))?;
    send.set_multicast_ttl_v4(u32::from(p.ttl))
        .map_err(ctx("udpm IP_MULTICAST_TTL"))?;
    send.set_multicast_loop_v4(true)
        .map_err(ctx("udpm IP_MULTICAST_LOOP"))?;

    let s = Socket::new(Domain::IPV4, Type::DGRAM, Some(Protocol::UDP))
        .map_err(ctx("udpm recv socket"))?;
    s.set_reuse_address(true)
        .map_err(ctx("udpm SO_REUSEADDR"))?;
    s.set_reuse_port(true).map_err(ctx("udpm SO_REUSEPORT"))?;
    if p.recv_buf_size > 0 {
        s.set_recv_buffer_size(p.recv_buf_size)
            .map_err(ctx("udpm SO_RCVBUF"))?;
    }
    let kernel_rbuf = s.recv_buffer_size().unwrap_or(0);
    s.bind(&SocketAddr::V4(SocketAddrV4::new(p.addr, p.port)).into())
        .map_err(ctx("udpm bind"))?;
    s.join_multicast_v4(&p.addr, &Ipv4Addr::UNSPECIFIED)
        .map_err(ctx("udpm IP_ADD_MEMBERSHIP"))?;
    s.set_nonblocking(true).map_err(ctx("udpm O_NONBLOCK"))?;
    let recv: UdpSocket = s.into();

    Ok((
        UdpmSender {
            sock: send,
            dest,
            seqno: Arc::new(AtomicU32::new(0)),
            scratch: Vec::new(),
        },
        UdpmReceiver {
            sock: recv,
            buf: vec![0; MAX_DATAGRAM],
            reasm: Reassembler::new(limits),
            kernel_rbuf,
        },
    ))
}

/// Waits until `fd` is readable or `timeout` passes (`None`: forever). True if readable.
pub(crate) fn wait_readable(fd: RawFd, timeout: Option<Duration>) -> io::Result<bool> {
    let ms = match timeout {
        None => -1,
        Some(t) => i32::try_from(
            t.as_millis()
                .saturating_add(u128::from(t.subsec_nanos() % 1_000_000 != 0)),
        )
        .unwrap_or(i32::MAX),
    };
    let mut pfd = libc::pollfd {
        fd,
        events: libc::POLLIN,
        revents: 0,
    };
    // SAFETY: `pfd` is a valid pollfd for the duration of the call and nfds is 1.
    let r = unsafe { libc::poll(&mut pfd, 1, ms) };
    if r < 0 {
        let e = io::Error::last_os_error();
        if e.kind() == io::ErrorKind::Interrupted {
            return Ok(false);
        }
        return Err(e);
    }
    Ok(r > 0)
}

impl UdpmReceiver {
    pub(crate) fn fd(&self) -> RawFd {
        self.sock.as_raw_fd()
    }

    pub(crate) fn kernel_recv_buffer(&self) -> usize {
        self.kernel_rbuf
    }

    /// Reads datagrams until one completes a message for which `accept` returns true, or
    /// until `deadline` (`None`: no deadline). Returns whether a message was accepted.
    pub(crate) fn recv(
        &mut self,
        deadline: Option<Instant>,
        accept: &mut dyn FnMut(&str, &[u8]) -> bool,
    ) -> Result<bool, crate::Error> {
        let mut overdue = 0usize;
        loop {
            match self.sock.recv_from(&mut self.buf) {
                Ok((n, from)) => {
                    let dgram = &self.buf[..n.min(self.buf.len())];
                    if let Some(c) = self.reasm.accept(from, dgram) {
                        let (ch, data) = match c {
                            Complete::Short { channel, data }
                            | Complete::Long { channel, data } => (channel, data),
                        };
                        if accept(ch, data) {
                            return Ok(true);
                        }
                        self.reasm.stats.unmatched += 1;
                    }
                    // A stream of unwanted datagrams must not keep a bounded wait from
                    // returning: past the deadline, stop after a bounded number more.
                    if deadline.is_some_and(|d| Instant::now() >= d) {
                        overdue += 1;
                        if overdue >= OVERDUE_BUDGET {
                            return Ok(false);
                        }
                    }
                }
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                    let left = match deadline {
                        None => None,
                        Some(d) => {
                            let now = Instant::now();
                            if now >= d {
                                return Ok(false);
                            }
                            Some(d - now)
                        }
                    };
                    wait_readable(self.fd(), left).map_err(|e| crate::Error::Io("udpm poll", e))?;
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(crate::Error::Io("udpm recv", e)),
            }
        }
    }
}
