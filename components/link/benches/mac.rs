//! The link's figures: sealing and opening a frame (HMAC-SHA256 over header and payload)
//! for a small frame (a motion segment's size) and a full one.

#![allow(missing_docs, clippy::unwrap_used)]

use criterion::{Criterion, criterion_group, criterion_main};
use link::frame::{self, Direction, FrameBuf, LinkKey};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let k = LinkKey::new([7; 32]);
    for n in [64usize, 512] {
        let payload = vec![0x5a; n];
        let mut f = FrameBuf::new();
        c.bench_function(&format!("seal {n} B payload"), |b| {
            b.iter(|| frame::seal(&k, Direction::Up, 1, 1_000, black_box(&payload), &mut f))
        });
        frame::seal(&k, Direction::Up, 1, 1_000, &payload, &mut f).unwrap();
        c.bench_function(&format!("open {n} B payload"), |b| {
            b.iter(|| frame::open(&k, Direction::Up, black_box(&f), 1_000, 1_000_000).is_ok())
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).warm_up_time(std::time::Duration::from_millis(300)).measurement_time(std::time::Duration::from_secs(1));
    targets = bench
}
criterion_main!(benches);
