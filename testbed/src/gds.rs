//! The F Prime GDS's transport (`flight --gds HOST:PORT`): a TCP client of the GDS (its
//! default role: the GDS listens, the flight software connects) on a link thread of its
//! own, off the control thread. The control thread hands it frames through a bounded
//! queue and takes received bytes from another; a full queue drops and counts. When the
//! GDS goes away the thread reconnects, waiting 100 ms, then twice as long after each
//! failure, up to 2 s; frames that arrive while it is disconnected are dropped and
//! counted.

use kernel::svc::fprime::FpFrame;
use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpStream, ToSocketAddrs};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::thread::JoinHandle;
use std::time::Duration;

/// Frames queued for the link thread.
pub const DOWN_DEPTH: usize = 256;
/// Received chunks queued for the control thread.
pub const UP_DEPTH: usize = 64;
/// Bytes of one received chunk.
pub const CHUNK: usize = 512;
/// The first wait before reconnecting.
pub const BACKOFF_MIN: Duration = Duration::from_millis(100);
/// The longest wait before reconnecting.
pub const BACKOFF_MAX: Duration = Duration::from_secs(2);

/// What the link thread counted (shared with the control thread).
#[derive(Debug, Default)]
pub struct GdsStats {
    /// Connections made.
    pub connects: AtomicU64,
    /// Connections lost.
    pub disconnects: AtomicU64,
    /// Frames written to the GDS.
    pub frames_sent: AtomicU64,
    /// Frames dropped because no GDS was connected.
    pub dropped_disconnected: AtomicU64,
    /// Received chunks dropped because the control thread's queue was full.
    pub dropped_up: AtomicU64,
    /// Bytes received.
    pub bytes_received: AtomicU64,
    /// Connected now.
    pub connected: AtomicBool,
}

/// One received chunk.
pub type Chunk = ([u8; CHUNK], usize);

/// The control thread's end of the GDS link.
pub struct GdsLink {
    down: SyncSender<FpFrame>,
    up: Receiver<Chunk>,
    /// Frames the control thread could not queue (the down queue was full).
    pub dropped_down: u64,
    stats: Arc<GdsStats>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl GdsLink {
    /// Starts the link thread for the GDS at `addr` (`HOST:PORT`).
    pub fn start(addr: &str) -> Result<Self, String> {
        let target: SocketAddr = addr
            .to_socket_addrs()
            .map_err(|e| format!("--gds {addr}: {e}"))?
            .next()
            .ok_or_else(|| format!("--gds {addr}: no address"))?;
        let (down, down_rx) = sync_channel::<FpFrame>(DOWN_DEPTH);
        let (up_tx, up) = sync_channel::<Chunk>(UP_DEPTH);
        let stats = Arc::new(GdsStats::default());
        let stop = Arc::new(AtomicBool::new(false));
        let (s, st) = (stats.clone(), stop.clone());
        let thread = std::thread::Builder::new()
            .name("gds-link".into())
            .spawn(move || link_thread(target, &down_rx, &up_tx, &s, &st))
            .map_err(|e| e.to_string())?;
        Ok(Self {
            down,
            up,
            dropped_down: 0,
            stats,
            stop,
            thread: Some(thread),
        })
    }

    /// Queues a frame for the GDS (dropped and counted if the queue is full).
    pub fn send(&mut self, f: FpFrame) {
        if let Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) = self.down.try_send(f) {
            self.dropped_down += 1;
        }
    }

    /// The next chunk of bytes received from the GDS, if any.
    pub fn recv(&mut self) -> Option<Chunk> {
        self.up.try_recv().ok()
    }

    /// What the link thread counted.
    pub fn stats(&self) -> &GdsStats {
        &self.stats
    }

    /// The counters as JSON (for the run summary).
    pub fn summary(&self) -> serde_json::Value {
        let s = &self.stats;
        let g = |a: &AtomicU64| a.load(Ordering::Relaxed);
        serde_json::json!({
            "connects": g(&s.connects),
            "disconnects": g(&s.disconnects),
            "frames_sent": g(&s.frames_sent),
            "bytes_received": g(&s.bytes_received),
            "dropped_disconnected": g(&s.dropped_disconnected),
            "dropped_down_queue": self.dropped_down,
            "dropped_up_queue": g(&s.dropped_up),
        })
    }
}

impl Drop for GdsLink {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn link_thread(
    target: SocketAddr,
    down: &Receiver<FpFrame>,
    up: &SyncSender<Chunk>,
    stats: &GdsStats,
    stop: &AtomicBool,
) {
    let mut backoff = BACKOFF_MIN;
    while !stop.load(Ordering::Relaxed) {
        let Ok(mut stream) = TcpStream::connect_timeout(&target, Duration::from_secs(1)) else {
            // Nobody to send to: what is queued is dropped and counted.
            let t0 = std::time::Instant::now();
            while t0.elapsed() < backoff && !stop.load(Ordering::Relaxed) {
                while down.try_recv().is_ok() {
                    stats.dropped_disconnected.fetch_add(1, Ordering::Relaxed);
                }
                std::thread::sleep(Duration::from_millis(10));
            }
            backoff = (backoff * 2).min(BACKOFF_MAX);
            continue;
        };
        backoff = BACKOFF_MIN;
        let _ = stream.set_nodelay(true);
        let _ = stream.set_read_timeout(Some(Duration::from_millis(2)));
        stats.connects.fetch_add(1, Ordering::Relaxed);
        stats.connected.store(true, Ordering::Relaxed);
        serve(&mut stream, down, up, stats, stop);
        stats.connected.store(false, Ordering::Relaxed);
        stats.disconnects.fetch_add(1, Ordering::Relaxed);
    }
}

/// Moves bytes both ways until the connection fails or the link stops.
fn serve(
    stream: &mut TcpStream,
    down: &Receiver<FpFrame>,
    up: &SyncSender<Chunk>,
    stats: &GdsStats,
    stop: &AtomicBool,
) {
    let mut buf = [0u8; CHUNK];
    while !stop.load(Ordering::Relaxed) {
        // Bounded: at most the queue's depth of frames per pass.
        for _ in 0..DOWN_DEPTH {
            let Ok(f) = down.try_recv() else { break };
            if stream.write_all(&f).is_err() {
                return;
            }
            stats.frames_sent.fetch_add(1, Ordering::Relaxed);
        }
        match stream.read(&mut buf) {
            Ok(0) => return,
            Ok(n) => {
                stats.bytes_received.fetch_add(n as u64, Ordering::Relaxed);
                if up.try_send((buf, n)).is_err() {
                    stats.dropped_up.fetch_add(1, Ordering::Relaxed);
                }
            }
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted
                ) => {}
            Err(_) => return,
        }
    }
}
