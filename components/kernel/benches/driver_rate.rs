//! The wall-clock driver at 1 kHz: runs the test deployment (every kernel service, a
//! queued toy component, commands up the link every 10 ms) for 5 s on real time and
//! prints the rate achieved, the wake-up lateness percentiles, the slips and the rate
//! groups' longest execution times.
//!
//! `cargo bench -p kernel --bench driver_rate` (`DRIVER_SECONDS=n` to change the length,
//! `DRIVER_SPIN_US=n` the spinning margin before each deadline; run it under
//! `chrt -f 50` for a real-time scheduling class).
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

#[path = "../tests/common/mod.rs"]
mod common;

use kernel::svc::driver::{DriverConfig, monotonic_ns, run, wall_time};
use std::time::Duration;

fn main() {
    let seconds: u64 = std::env::var("DRIVER_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    let hz = 1_000_000 / common::TestDeployment::BASE_PERIOD_US;
    let ticks = seconds * hz;
    let mut d = common::started();
    d.timer = monotonic_ns;
    let cmd = common::frame(common::TOY_SET, 1, &[5]);
    let mut cfg = DriverConfig::new(Duration::from_micros(
        common::TestDeployment::BASE_PERIOD_US,
    ));
    if let Some(us) = std::env::var("DRIVER_SPIN_US")
        .ok()
        .and_then(|s| s.parse().ok())
    {
        cfg.spin = Duration::from_micros(us);
    }
    let stats = run(cfg, ticks, |k| {
        if k % 10 == 0 {
            d.uplink(&cmd);
        }
        d.tick(wall_time());
    });
    let max_us = d.rg.comp.max_ns().map(|ns| ns as f64 / 1000.0);
    println!(
        "wall-clock driver: {ticks} ticks asked at {hz} Hz ({seconds} s), spinning the last {} us",
        cfg.spin.as_micros()
    );
    println!("  achieved rate       {:.2} Hz", stats.achieved_hz());
    println!(
        "  wake-up lateness    p50 {} us, p99 {} us, p99.9 {} us, max {:.1} us",
        stats.late_percentile_us(0.5),
        stats.late_percentile_us(0.99),
        stats.late_percentile_us(0.999),
        stats.max_late_ns as f64 / 1000.0
    );
    println!("  slips (missed slots) {}", stats.slips);
    println!(
        "  rate-group max execution: 1 kHz {:.1} us, 100 Hz {:.1} us, 10 Hz {:.1} us; cycle slips {:?}",
        max_us[0],
        max_us[1],
        max_us[2],
        &d.rg.comp.slips()[..3]
    );
    println!(
        "  commands run {}, frames downlinked {}, drops {}",
        d.toy.comp.sets,
        d.ground.comp.frames,
        d.bus.total_dropped()
    );
}
