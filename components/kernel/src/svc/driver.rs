//! The wall-clock rate-group driver (std): calls a tick closure at a base period with
//! absolute deadlines, so the rate does not drift with the time each tick takes.
//!
//! Each deadline is `start + k * period`. The driver sleeps until shortly before the
//! deadline (the OS wakes late by tens of microseconds), then spins to it. A tick that
//! ends so late that the next slot's whole window `[deadline, deadline + period)` has
//! passed is an overrun: the missed slots are counted as slips and the driver
//! resynchronises on the slot whose window holds the present, instead of running the
//! missed ticks back to back (bursting). A tick that starts late within its own window
//! runs at once and counts as lateness, not as a slip. [`DriverStats`] reports the achieved rate, the
//! wake-up jitter percentiles (from a fixed histogram: no allocation while running) and
//! the slips.
//!
//! [`monotonic_ns`] is the topology timer for wall-clock runs:
//! `topo.timer = kernel::svc::driver::monotonic_ns;` makes the rate groups' execution
//! times real.

use std::sync::OnceLock;
use std::time::{Duration, Instant};

static EPOCH: OnceLock<Instant> = OnceLock::new();

/// Monotonic nanoseconds since a process-wide epoch (the first call).
pub fn monotonic_ns() -> u64 {
    let epoch = *EPOCH.get_or_init(Instant::now);
    u64::try_from(epoch.elapsed().as_nanos()).unwrap_or(u64::MAX)
}

/// The wall-clock [`Time`](crate::Time) since the same epoch as [`monotonic_ns`].
pub fn wall_time() -> crate::Time {
    crate::Time::from_micros(crate::TimeBase::Wall, monotonic_ns() / 1000)
}

/// Width of one jitter histogram bucket, in nanoseconds.
pub const BUCKET_NS: u64 = 1_000;
/// Number of jitter histogram buckets (the last one holds everything above).
pub const BUCKETS: usize = 2_001;

/// How the driver runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DriverConfig {
    /// The base period.
    pub period: Duration,
    /// How long before a deadline the driver stops sleeping and starts spinning.
    pub spin: Duration,
}

impl DriverConfig {
    /// A driver at `period` that spins for the last 200 microseconds.
    pub const fn new(period: Duration) -> Self {
        Self {
            period,
            spin: Duration::from_micros(200),
        }
    }
}

/// What one run of the driver achieved.
#[derive(Clone, Debug)]
pub struct DriverStats {
    /// Ticks run.
    pub ticks: u64,
    /// Deadlines missed (slots skipped after an overrun).
    pub slips: u64,
    /// Wall time from the start of the first tick to the start of the last.
    pub elapsed: Duration,
    /// Wake-up lateness (tick start minus its deadline), 1 us buckets; the last bucket
    /// holds every lateness of [`BUCKETS`]` - 1` us or more.
    pub histogram: Box<[u32; BUCKETS]>,
    /// The largest lateness seen, in nanoseconds.
    pub max_late_ns: u64,
}

impl DriverStats {
    /// Ticks per second achieved: tick intervals run over the time they took.
    pub fn achieved_hz(&self) -> f64 {
        let s = self.elapsed.as_secs_f64();
        if s > 0.0 && self.ticks > 1 {
            (self.ticks - 1) as f64 / s
        } else {
            0.0
        }
    }

    /// The lateness below which a fraction `q` (0..=1) of the ticks started, in
    /// microseconds (the upper edge of the histogram bucket).
    pub fn late_percentile_us(&self, q: f64) -> u64 {
        let total: u64 = self.histogram.iter().map(|&c| u64::from(c)).sum();
        if total == 0 {
            return 0;
        }
        // In 0 ..= total: the quantile of a fraction clamped into 0 ..= 1.
        #[allow(clippy::cast_possible_truncation)]
        let want = ((q.clamp(0.0, 1.0) * total as f64).ceil() as u64).max(1);
        let mut seen = 0u64;
        for (i, &c) in self.histogram.iter().enumerate() {
            seen += u64::from(c);
            if seen >= want {
                return (i as u64 + 1) * BUCKET_NS / 1000;
            }
        }
        BUCKETS as u64 * BUCKET_NS / 1000
    }
}

impl Default for DriverStats {
    /// Nothing run.
    fn default() -> Self {
        Self {
            ticks: 0,
            slips: 0,
            elapsed: Duration::ZERO,
            histogram: Box::new([0; BUCKETS]),
            max_late_ns: 0,
        }
    }
}

/// Runs `tick(k)` for `ticks` ticks at the configured period, `k` counting the slots
/// since the start (so a slip shows as a gap in `k`). Returns what it achieved.
pub fn run(cfg: DriverConfig, ticks: u64, tick: impl FnMut(u64)) -> DriverStats {
    run_from(cfg, monotonic_ns(), ticks, tick)
}

/// [`run`] with the first deadline at `start` ([`monotonic_ns`] time): several drivers
/// (one per rate group, on their threads) started at one instant keep their slots aligned.
pub fn run_from(
    cfg: DriverConfig,
    start: u64,
    ticks: u64,
    mut tick: impl FnMut(u64),
) -> DriverStats {
    let period = u64::try_from(cfg.period.as_nanos())
        .unwrap_or(u64::MAX)
        .max(1);
    let spin = u64::try_from(cfg.spin.as_nanos()).unwrap_or(0);
    let DriverStats {
        mut histogram,
        mut slips,
        mut max_late_ns,
        ..
    } = DriverStats::default();
    let (mut first_woke, mut last_woke) = (None, start);
    let mut slot = 0u64;
    for i in 0..ticks {
        let deadline = start.saturating_add(slot.saturating_mul(period));
        wait_until(deadline, spin);
        let woke = monotonic_ns();
        first_woke.get_or_insert(woke);
        last_woke = woke;
        let late = woke.saturating_sub(deadline);
        max_late_ns = max_late_ns.max(late);
        let bucket = usize::try_from(late / BUCKET_NS)
            .unwrap_or(BUCKETS - 1)
            .min(BUCKETS - 1);
        if let Some(h) = histogram.get_mut(bucket) {
            *h = h.saturating_add(1);
        }
        tick(slot);
        if i + 1 == ticks {
            break;
        }
        // The next slot is the one whose window `[deadline, deadline + period)` holds
        // now (run at once, late) or is still ahead; slots whose whole window passed
        // are skipped and counted as slips. At most one tick per window: no burst.
        let done = monotonic_ns();
        let next = slot + 1;
        let next_deadline = start.saturating_add(next.saturating_mul(period));
        let behind = done.saturating_sub(next_deadline) / period;
        slips += behind;
        slot = next + behind;
    }
    let elapsed = Duration::from_nanos(last_woke.saturating_sub(first_woke.unwrap_or(last_woke)));
    DriverStats {
        ticks,
        slips,
        elapsed,
        histogram,
        max_late_ns,
    }
}

/// Sleeps until `spin` ns before `deadline`, then spins to it.
fn wait_until(deadline: u64, spin: u64) {
    let now = monotonic_ns();
    if deadline > now + spin {
        std::thread::sleep(Duration::from_nanos(deadline - now - spin));
    }
    while monotonic_ns() < deadline {
        std::hint::spin_loop();
    }
}
