//! `Estimator::push` does not allocate: a counting global allocator, armed only on this thread
//! around the pushes, sees zero allocations for both methods.

// Test code: a failing unwrap is a failing test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use registration::{Estimator, Method, Params, Update};

struct Counting;

static ALLOCS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static ARMED: Cell<bool> = const { Cell::new(false) };
}

// SAFETY: forwards to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if ARMED.with(|a| a.get()) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(p, l) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn push_never_allocates() {
    for method in [Method::Svd, Method::Incremental] {
        let mut g = common::Gen::new(1, 6f64.to_radians(), 0.0, [0.0; 3]);
        g.f_amp = 2.0;
        let samples: Vec<_> = (0..4000).map(|_| g.step()).collect();
        let mut est = Box::new(
            Estimator::new(Params {
                method,
                ..Params::default()
            })
            .unwrap(),
        );
        let before = ALLOCS.load(Ordering::Relaxed);
        let mut estimates = 0;
        ARMED.with(|a| a.set(true));
        for s in &samples {
            if let Update::Estimate(_) = est.push(*s) {
                estimates += 1;
            }
        }
        ARMED.with(|a| a.set(false));
        assert_eq!(
            ALLOCS.load(Ordering::Relaxed),
            before,
            "{method:?} allocated"
        );
        assert!(estimates > 1000);
    }
}
