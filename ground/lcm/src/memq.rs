//! The `memq://` provider: an in-process bounded queue, for single-process use and tests.
//!
//! As in LCM, an instance delivers what it publishes to its own subscribers. Publishers
//! made with [`crate::Lcm::publisher`] share the queue, so other threads can publish into
//! it. When the queue is full, the new message is dropped and counted.

use std::collections::VecDeque;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::Instant;

#[derive(Debug)]
pub(crate) struct Queued {
    pub(crate) channel: String,
    pub(crate) data: Vec<u8>,
    pub(crate) utime: i64,
}

#[derive(Debug, Default)]
struct State {
    queue: VecDeque<Queued>,
    dropped_full: u64,
}

#[derive(Debug)]
pub(crate) struct Memq {
    state: Mutex<State>,
    ready: Condvar,
    capacity: usize,
}

impl Memq {
    pub(crate) fn new(capacity: usize) -> Arc<Memq> {
        Arc::new(Memq {
            state: Mutex::new(State {
                queue: VecDeque::with_capacity(capacity),
                dropped_full: 0,
            }),
            ready: Condvar::new(),
            capacity,
        })
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        // A panic in another thread while holding the lock cannot leave the queue
        // inconsistent (every update is a single push or pop), so poisoning is ignored.
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    pub(crate) fn publish(&self, channel: &str, data: &[u8]) {
        let mut s = self.lock();
        if s.queue.len() >= self.capacity {
            s.dropped_full += 1;
            return;
        }
        s.queue.push_back(Queued {
            channel: channel.to_string(),
            data: data.to_vec(),
            utime: crate::utime_now(),
        });
        drop(s);
        self.ready.notify_one();
    }

    pub(crate) fn dropped_full(&self) -> u64 {
        self.lock().dropped_full
    }

    pub(crate) fn capacity(&self) -> usize {
        self.capacity
    }

    pub(crate) fn len(&self) -> usize {
        self.lock().queue.len()
    }

    /// Pops the next message, waiting until `deadline` (`None`: forever).
    pub(crate) fn pop(&self, deadline: Option<Instant>) -> Option<Queued> {
        let mut s = self.lock();
        loop {
            if let Some(m) = s.queue.pop_front() {
                return Some(m);
            }
            match deadline {
                None => s = self.ready.wait(s).unwrap_or_else(|p| p.into_inner()),
                Some(d) => {
                    let now = Instant::now();
                    if now >= d {
                        return None;
                    }
                    s = self
                        .ready
                        .wait_timeout(s, d - now)
                        .unwrap_or_else(|p| p.into_inner())
                        .0;
                }
            }
        }
    }
}
