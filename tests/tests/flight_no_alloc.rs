//! After start-up the flight deployment allocates nothing: 10 s of simulated cutting (the
//! sim, arm driver, F/T sensor, controller with its IK, registration, teleop playback of
//! the operator's segments, telemetry packing, events and framing) under a counting global
//! allocator.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

// SAFETY: forwards to the system allocator; only counts (per thread, so that the test
// harness's other threads do not disturb the count).
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

fn allocations() -> u64 {
    COUNT.with(Cell::get)
}

#[test]
fn ten_seconds_of_cutting_allocate_nothing() {
    let mut o = testbed::run::Options::new(testbed::run::scenario_dir().join("sinusoid_10.toml"));
    o.seconds = Some(20.0);
    let mut r = testbed::run::FlightRun::new(o).unwrap();
    // Start-up and the approach; cutting from about 2.4 s.
    r.run_until(4.0);
    assert_eq!(
        r.tlm("ctrl.MODE"),
        Some(kernel::Value::U8(controller::Mode::Cutting as u8))
    );
    // The counter counts: an allocation now is seen.
    let before = allocations();
    drop(std::hint::black_box(vec![1u8; 16]));
    assert_eq!(allocations(), before + 1);

    let before = allocations();
    r.run_until(14.0);
    let during = allocations() - before;
    assert_eq!(during, 0, "{during} allocations in 10 s of cutting");
    // It really was cutting, estimating and downlinking all along.
    assert_eq!(
        r.tlm("ctrl.MODE"),
        Some(kernel::Value::U8(controller::Mode::Cutting as u8))
    );
    assert!(r.topo.reg.comp.estimator().counters().estimates > 100);
    assert!(r.topo.downlink.comp.frames > 100);
}
