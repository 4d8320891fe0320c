//! Per-sample cost of the estimator in steady state (window full, N_min = 300, every sample
//! accepted and estimated, stiffness compensation active): the paper's SVD version against the
//! incremental one. The sample generator's own cost is measured too, to subtract.

// Test code: a failing unwrap is a failing test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
#![allow(missing_docs)] // criterion_group! generates undocumented items.

use criterion::{Criterion, black_box, criterion_group, criterion_main};
use registration::{Estimator, Method, Params, Sample, Update};

/// A cheap deterministic stream: a straight cut 5 deg off x_c, 0.5 mm steps, a sinusoidal force
/// on k = 12.4 kN/m, pseudo-random jitter of 10 um.
struct Stream {
    i: u64,
    lcg: u64,
}

impl Stream {
    fn next(&mut self) -> Sample {
        self.i += 1;
        self.lcg = self
            .lcg
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let jitter = ((self.lcg >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2e-5;
        let s = self.i as f64 * 5e-4;
        let a = 5f64.to_radians();
        let f = 5.0 + 2.0 * (self.i as f64 * 0.02).sin();
        Sample {
            t_s: self.i as f64 * 0.01,
            p_base: [
                100.0 + s * a.cos(),
                -50.0 + jitter,
                20.0 - s * a.sin() - f / 12_400.0 + jitter,
            ],
            fz_n: f,
            q_cutter_to_base: [1.0, 0.0, 0.0, 0.0],
        }
    }
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("per_sample");
    g.bench_function("generator_only", |b| {
        let mut st = Stream { i: 0, lcg: 1 };
        b.iter(|| black_box(st.next()))
    });
    for (name, method) in [
        ("svd_n300", Method::Svd),
        ("incremental_n300", Method::Incremental),
    ] {
        let p = Params {
            method,
            n_min: 300,
            ..Params::default()
        };
        let mut est = Box::new(Estimator::new(p).unwrap());
        let mut st = Stream { i: 0, lcg: 1 };
        for _ in 0..1000 {
            est.push(st.next());
        }
        assert!(matches!(est.push(st.next()), Update::Estimate(_)));
        g.bench_function(name, |b| {
            b.iter(|| black_box(est.push(black_box(st.next()))))
        });
        assert!(matches!(est.push(st.next()), Update::Estimate(_)));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
