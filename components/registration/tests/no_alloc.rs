//! `Estimator::push` does not allocate: a counting global allocator, armed only on this thread
//! around the pushes, sees zero allocations for both methods.

// Test code: a failing unwrap is a failing test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use registration::{Estimator, Method, Params, Update};

#[global_allocator]
static GLOBAL: testkit::Counting = testkit::Counting;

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
        testkit::assert_counting_works();
        let (estimates, allocations) = testkit::count_allocations(|| {
            let mut estimates = 0;
            for s in &samples {
                if let Update::Estimate(_) = est.push(*s) {
                    estimates += 1;
                }
            }
            estimates
        });
        assert_eq!(allocations, 0, "{method:?} allocated");
        assert!(estimates > 1000);
    }
}
