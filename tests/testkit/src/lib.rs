//! What the project's tests share, written once: the counting allocator below, and
//! [`RecordingArm`], a fake of the arm hardware that records what it is given.
//!
//! [`Counting`] is a global allocator that counts the allocations of the current thread
//! while [`count_allocations`] runs a closure: a test binary installs it
//!
//! ```text
//! #[global_allocator]
//! static GLOBAL: testkit::Counting = testkit::Counting;
//! ```
//!
//! and asserts `testkit::count_allocations(|| run_the_loop()).1 == 0`. Counting is per
//! thread, so the test harness's own threads do not disturb it. [`assert_counting_works`]
//! checks first that the allocator is really installed (a test that counted nothing
//! because the allocator was missing would prove nothing).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

thread_local! {
    /// Counting is on for this thread.
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    /// This thread's allocations (and reallocations) while counting.
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn count() {
    if COUNTING.try_with(Cell::get).unwrap_or(false) {
        let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
    }
}

/// The counting allocator: forwards to the system allocator, counting allocations,
/// zeroed allocations and reallocations on the thread that is counting.
pub struct Counting;

// SAFETY: every call is forwarded unchanged to the system allocator.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: the caller's contract is the system allocator's.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: as above.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Runs `f` counting this thread's allocations; returns its result and the count.
pub fn count_allocations<R>(f: impl FnOnce() -> R) -> (R, u64) {
    let before = ALLOCATIONS.with(Cell::get);
    COUNTING.with(|c| c.set(true));
    let r = f();
    COUNTING.with(|c| c.set(false));
    (r, ALLOCATIONS.with(Cell::get) - before)
}

/// Turns counting on or off for this thread (for code that runs in pieces, such as a rate
/// group's cycles on its own thread: on before each, off after).
pub fn set_counting(on: bool) {
    COUNTING.with(|c| c.set(on));
}

/// This thread's allocations counted so far.
pub fn thread_allocations() -> u64 {
    ALLOCATIONS.with(Cell::get)
}

/// Panics unless [`Counting`] is the global allocator (it sees a `Vec`'s allocation).
#[allow(clippy::panic)] // a test helper: failing loudly is its job
pub fn assert_counting_works() {
    let (v, n) = count_allocations(|| std::hint::black_box(vec![1u8; 16]));
    drop(v);
    if n == 0 {
        panic!("testkit::Counting is not the global allocator of this test binary");
    }
}

/// A fake of the arm and its F/T sensor (`wam::ArmHardware`) that records every command it
/// is given: a perfect servo (each cycle the arm is where it was commanded) that refuses a
/// non-finite command (recorded all the same, the arm holding), its F/T counts all equal
/// to its sample counter.
#[derive(Debug)]
pub struct RecordingArm {
    /// The joint positions now.
    pub q: [f64; wam::N_JOINTS],
    /// The sample counter (one per cycle).
    pub seq: u64,
    /// Every command given to `cycle`, in order.
    pub applied: Vec<wam::JointCmd>,
}

impl RecordingArm {
    /// The arm at rest at `q`, nothing applied yet.
    pub fn at(q: [f64; wam::N_JOINTS]) -> Self {
        Self {
            q,
            seq: 0,
            applied: Vec::new(),
        }
    }
}

impl wam::ArmHardware for RecordingArm {
    fn cycle(&mut self, cmd: &wam::JointCmd) -> Result<(), wam::Refusal> {
        self.applied.push(*cmd);
        self.seq += 1;
        if cmd.q.iter().any(|x| !x.is_finite()) {
            return Err(wam::Refusal::NonFinite);
        }
        self.q = cmd.q;
        Ok(())
    }

    fn feedback(&self) -> wam::JointFeedback {
        wam::JointFeedback {
            q: self.q,
            qd: [0.0; wam::N_JOINTS],
            seq: self.seq,
        }
    }

    fn ft_counts(&self) -> wam::FtCounts {
        // Test counters stay far below 2^53: exact as f64.
        #[allow(clippy::cast_precision_loss)]
        let c = self.seq as f64;
        wam::FtCounts {
            counts: [c; 6],
            saturated: [false; 6],
            seq: self.seq,
        }
    }
}
