//! Per-sample cost of both methods, best of several repetitions (robust to a loaded machine):
//! `cargo run --release -p registration --example cost [svd|incremental]`. The criterion bench
//! (`cargo bench -p registration`) is the reference; this is a quick cross-check (and, under
//! `perf stat -e instructions:u`, a load-independent one).

use std::hint::black_box;
use std::time::Instant;

use registration::{Estimator, Method, Params, Sample, Update};

fn sample(i: u64) -> Sample {
    let s = i as f64 * 5e-4;
    let a = 5f64.to_radians();
    let jitter = ((i.wrapping_mul(2654435761) % 1000) as f64 - 500.0) * 2e-8;
    let f = 5.0 + 2.0 * (i as f64 * 0.02).sin();
    Sample {
        t_s: i as f64 * 0.01,
        p_base: [
            100.0 + s * a.cos(),
            -50.0 + jitter,
            20.0 - s * a.sin() - f / 12_400.0 + jitter,
        ],
        fz_n: f,
        q_cutter_to_base: [1.0, 0.0, 0.0, 0.0],
    }
}

fn main() -> Result<(), registration::ParamError> {
    const N: u64 = 20_000;
    let only = std::env::args().nth(1);
    for (name, method) in [("svd", Method::Svd), ("incremental", Method::Incremental)] {
        if only.as_deref().is_some_and(|o| o != name) {
            continue;
        }
        let mut est = Box::new(Estimator::new(Params {
            method,
            ..Params::default()
        })?);
        let mut i = 0;
        for _ in 0..1000 {
            i += 1;
            est.push(sample(i));
        }
        let mut best = f64::INFINITY;
        let mut estimates = 0u64;
        for _ in 0..7 {
            let t0 = Instant::now();
            for _ in 0..N {
                i += 1;
                if let Update::Estimate(_) = black_box(est.push(black_box(sample(i)))) {
                    estimates += 1;
                }
            }
            best = best.min(t0.elapsed().as_secs_f64() / N as f64);
        }
        println!(
            "{method:?}: best {:.1} ns per sample (N_min 300, {estimates} estimates)",
            best * 1e9
        );
    }
    Ok(())
}
