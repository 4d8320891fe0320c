//! What crosses between rate groups (std): the bounded channels the topology puts on every
//! connection whose two ends run in different rate groups, and the shared records the
//! groups publish for each other (telemetry snapshots, drop counters, cycle statistics).
//!
//! Each rate group may run on its own thread ([`crate::rt`]), so nothing here is touched
//! through `&mut` from two groups: every item is shared by reference and locks or atomics
//! inside it. Each lock is held for one copy (a push, a pop, one snapshot publication),
//! never while a handler runs; a publisher that finds a snapshot busy does not wait (it
//! publishes at its next cycle). Storage is fixed when the deployment is built: nothing
//! allocates while it runs.
//!
//! - [`Fifo`]: a bounded FIFO (a connection declared `fifo(N)`, an async connection across
//!   groups, the commands for a group, the events, responses and parameter updates for
//!   the services' groups). A push onto a full one is refused and counted.
//! - [`Latest`]: a latest-value cell (a connection declared `latest`): the consumer sees
//!   the newest value written since it last looked, once.
//! - [`Snapshot`]: one group's telemetry slots, copied for the telemetry service's group.
//! - [`SharedDrops`], [`SharedStats`]: a group's drop counters and cycle statistics.

use crate::bus::{DropCounters, TlmSlot};
use crate::queue::Queue;
use crate::svc::GroupStats;
use std::sync::atomic::{AtomicBool, AtomicI32, AtomicU32, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Mutex, MutexGuard, PoisonError, TryLockError};

/// Depth of the command channel into a rate group that is not the dispatcher's.
pub const COMMAND_DEPTH: usize = 16;
/// Depth of each group's channel of events to the event log's group.
pub const EVENT_DEPTH: usize = 128;
/// Depth of each group's channel of command responses to the dispatcher's group.
pub const RESPONSE_DEPTH: usize = 16;
/// Depth of each group's channel of parameter updates to the parameter database's group.
pub const PARAM_DEPTH: usize = 16;
/// Depth of an async connection across rate groups without a declared `fifo(N)`.
pub const ASYNC_DEPTH: usize = 16;

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panic while holding the lock cannot leave a queue half-written (each operation is
    // one push or pop): the data is still consistent, so a poisoned lock is used as is.
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// A bounded FIFO between two rate groups; a push onto a full one is refused and counted.
#[derive(Debug, Default)]
pub struct Fifo<T, const N: usize> {
    q: Mutex<Queue<T, N>>,
    len: AtomicUsize,
    dropped: AtomicU32,
}

impl<T, const N: usize> Fifo<T, N> {
    /// An empty channel.
    pub fn new() -> Self {
        Self {
            q: Mutex::new(Queue::new()),
            len: AtomicUsize::new(0),
            dropped: AtomicU32::new(0),
        }
    }

    /// Appends `item`; `false` (counted) when the channel is full.
    pub fn push(&self, item: T) -> bool {
        let mut q = lock(&self.q);
        let ok = q.push(item);
        self.len.store(q.len(), Ordering::Release);
        if !ok {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
        ok
    }

    /// Removes the oldest item (one load when empty: no lock).
    pub fn pop(&self) -> Option<T> {
        if self.len.load(Ordering::Acquire) == 0 {
            return None;
        }
        let mut q = lock(&self.q);
        let item = q.pop();
        self.len.store(q.len(), Ordering::Release);
        item
    }

    /// Items waiting.
    pub fn len(&self) -> usize {
        self.len.load(Ordering::Acquire)
    }

    /// True when nothing waits.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Items refused because the channel was full.
    pub fn dropped(&self) -> u32 {
        self.dropped.load(Ordering::Relaxed)
    }
}

/// A latest-value cell between two rate groups: each write replaces the value the
/// consumer has not taken yet (not a loss: the connection asks for the latest).
#[derive(Debug, Default)]
pub struct Latest<T> {
    v: Mutex<Option<T>>,
    fresh: AtomicBool,
    writes: AtomicU64,
}

impl<T> Latest<T> {
    /// An empty cell.
    pub fn new() -> Self {
        Self {
            v: Mutex::new(None),
            fresh: AtomicBool::new(false),
            writes: AtomicU64::new(0),
        }
    }

    /// Stores `value` (replacing one not taken yet).
    pub fn write(&self, value: T) {
        *lock(&self.v) = Some(value);
        self.fresh.store(true, Ordering::Release);
        self.writes.fetch_add(1, Ordering::Relaxed);
    }

    /// The value written since the last take, if any (one load when none: no lock).
    pub fn take(&self) -> Option<T> {
        if !self.fresh.swap(false, Ordering::AcqRel) {
            return None;
        }
        lock(&self.v).take()
    }

    /// Values written so far.
    pub fn writes(&self) -> u64 {
        self.writes.load(Ordering::Relaxed)
    }

    /// Items waiting (0 or 1).
    pub fn len(&self) -> usize {
        usize::from(self.fresh.load(Ordering::Acquire))
    }

    /// True when no value waits.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// One rate group's telemetry slots as last published, for the telemetry service's group.
#[derive(Debug, Default)]
pub struct Snapshot {
    slots: Mutex<Box<[TlmSlot]>>,
    busy: AtomicU32,
}

impl Snapshot {
    /// A snapshot of `slots` (at build time: the group's slots, ids set, nothing written).
    pub fn new<'s>(slots: impl Iterator<Item = &'s TlmSlot>) -> Self {
        Self {
            slots: Mutex::new(slots.copied().collect()),
            busy: AtomicU32::new(0),
        }
    }

    /// Copies the slots written since the last publication into the snapshot (marking them
    /// updated there, clearing the group's own marks). `false` when the telemetry service
    /// is reading it: nothing copied, nothing cleared; publish again at the next cycle.
    pub fn publish<'s>(&self, slots: impl Iterator<Item = &'s mut TlmSlot>) -> bool {
        let mut snap = match self.slots.try_lock() {
            Ok(g) => g,
            Err(TryLockError::Poisoned(p)) => p.into_inner(),
            Err(TryLockError::WouldBlock) => {
                self.busy.fetch_add(1, Ordering::Relaxed);
                return false;
            }
        };
        for (dst, src) in snap.iter_mut().zip(slots) {
            if src.updated {
                *dst = *src;
                src.updated = false;
            }
        }
        true
    }

    /// The snapshot's slots, for the telemetry service to pack (and clear their marks).
    pub fn lock(&self) -> MutexGuard<'_, Box<[TlmSlot]>> {
        lock(&self.slots)
    }

    /// Publications deferred because the snapshot was being read.
    pub fn deferred(&self) -> u32 {
        self.busy.load(Ordering::Relaxed)
    }
}

/// One rate group's drop counters, published for the others (the health service's group
/// reports the whole deployment's).
#[derive(Debug, Default)]
pub struct SharedDrops {
    c: [AtomicU32; 5],
    version: AtomicU32,
}

impl SharedDrops {
    /// Nothing dropped.
    pub fn new() -> Self {
        Self::default()
    }

    /// Publishes the group's counters; a change moves the version.
    pub fn publish(&self, d: &DropCounters) {
        let v = [
            d.outbox,
            d.unconnected,
            d.async_queue,
            d.throttled,
            d.routing_bound,
        ];
        if self
            .c
            .iter()
            .zip(v)
            .all(|(a, x)| a.load(Ordering::Relaxed) == x)
        {
            return;
        }
        for (a, x) in self.c.iter().zip(v) {
            a.store(x, Ordering::Relaxed);
        }
        self.version.fetch_add(1, Ordering::Release);
    }

    /// How many times the counters changed (a reader sums them again only when it moved).
    pub fn version(&self) -> u32 {
        self.version.load(Ordering::Acquire)
    }

    /// The counters last published.
    pub fn load(&self) -> DropCounters {
        let [outbox, unconnected, async_queue, throttled, routing_bound] =
            self.c.each_ref().map(|a| a.load(Ordering::Relaxed));
        DropCounters {
            outbox,
            unconnected,
            async_queue,
            throttled,
            routing_bound,
        }
    }
}

/// One rate group's cycle statistics (written by the group, read by the rate-group
/// service's group), and what its thread could get of the OS.
#[derive(Debug, Default)]
pub struct SharedStats {
    cycles: AtomicU64,
    slips: AtomicU32,
    max_ns: AtomicU64,
    last_slip_ns: AtomicU64,
    deadline_misses: AtomicU64,
    realtime_refused: AtomicI32,
}

impl SharedStats {
    /// Nothing recorded.
    pub fn new() -> Self {
        Self::default()
    }

    /// One cycle ran for `elapsed_ns` in a period of `period_ns` (longer: a cycle slip).
    pub fn record(&self, elapsed_ns: u64, period_ns: u64) {
        self.cycles.fetch_add(1, Ordering::Relaxed);
        self.max_ns.fetch_max(elapsed_ns, Ordering::Relaxed);
        if elapsed_ns > period_ns {
            self.last_slip_ns.store(elapsed_ns, Ordering::Relaxed);
            self.slips.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// The driver skipped `n` of the group's deadlines (its thread woke too late).
    pub fn missed(&self, n: u64) {
        self.deadline_misses.fetch_add(n, Ordering::Relaxed);
    }

    /// The group's thread asked for real-time scheduling and was refused with OS error
    /// `errno` (0: not refused).
    pub fn set_realtime_refused(&self, errno: i32) {
        self.realtime_refused.store(errno, Ordering::Relaxed);
    }

    /// What was recorded, for the rate-group service.
    pub fn load(&self, period_ns: u64) -> GroupStats {
        GroupStats {
            cycles: self.cycles.load(Ordering::Relaxed),
            slips: self.slips.load(Ordering::Relaxed),
            max_ns: self.max_ns.load(Ordering::Relaxed),
            last_slip_ns: self.last_slip_ns.load(Ordering::Relaxed),
            deadline_misses: self.deadline_misses.load(Ordering::Relaxed),
            period_ns,
            realtime_refused: self.realtime_refused.load(Ordering::Relaxed),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fifo_counts_what_it_refuses() {
        let f: Fifo<u32, 2> = Fifo::new();
        assert!(f.push(1) && f.push(2));
        assert!(!f.push(3));
        assert_eq!(f.dropped(), 1);
        assert_eq!((f.pop(), f.pop(), f.pop()), (Some(1), Some(2), None));
    }

    #[test]
    fn latest_gives_the_newest_once() {
        let l = Latest::new();
        l.write(1);
        l.write(2);
        assert_eq!((l.take(), l.take()), (Some(2), None));
        assert_eq!(l.writes(), 2);
    }

    #[test]
    fn snapshot_copies_only_what_was_written() {
        let mut own = [TlmSlot::new(1), TlmSlot::new(2)];
        let snap = Snapshot::new(own.iter());
        own[1].updated = true;
        own[1].valid = true;
        assert!(snap.publish(own.iter_mut()));
        assert!(!own[1].updated, "the group's mark is cleared");
        let s = snap.lock();
        assert!(!s[0].updated && s[1].updated && s[1].valid && s[1].id == 2);
        // Held by the reader: the publisher does not wait.
        assert!(!snap.publish(own.iter_mut()));
        assert_eq!(snap.deferred(), 1);
    }
}
