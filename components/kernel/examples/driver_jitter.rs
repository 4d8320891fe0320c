//! The wall-clock driver alone (no work per tick) at SCHED_FIFO priority 80 when the OS
//! allows: how late this machine wakes a 1 kHz thread, whatever the software does (the
//! floor under the rate groups' figures). `cargo run --release -p kernel --example
//! driver_jitter -- [SECONDS]`; prints one JSON line.
fn main() {
    let seconds: u64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(10);
    let fifo = kernel::rt::set_fifo_priority(80);
    let cfg = kernel::svc::driver::DriverConfig::new(std::time::Duration::from_millis(1));
    let mut worst = (0u64, 0u64);
    let mut last = kernel::svc::driver::monotonic_ns();
    let start = last;
    let st = kernel::svc::driver::run(cfg, seconds * 1000, |_| {
        let now = kernel::svc::driver::monotonic_ns();
        let gap = now - last;
        if gap > worst.0 {
            worst = (gap, (now - start) / 1_000_000);
        }
        last = now;
    });
    println!(
        "{{\"sched_fifo_80\":{},\"ticks\":{},\"slips\":{},\"late_p50_us\":{},\"late_p99_us\":{},\"late_max_us\":{},\"longest_gap_us\":{},\"longest_gap_at_ms\":{}}}",
        fifo.is_ok(),
        st.ticks,
        st.slips,
        st.late_percentile_us(0.5),
        st.late_percentile_us(0.99),
        st.max_late_ns / 1000,
        worst.0 / 1000,
        worst.1
    );
}
