//! Real time (std, Linux): each rate group on its own thread, at its own priority, so that
//! a faster group preempts the slower ones (F Prime gives each rate group an active
//! component and a thread for this reason).
//!
//! [`run_groups`] is what a deployment's generated `run_threaded` calls: one thread per
//! group, each driving its group's cycles at the group's period against the wall clock
//! ([`crate::svc::driver`], absolute deadlines, all groups' slots aligned on one start
//! instant). With [`RtConfig::fifo_priority`] the fastest group's thread gets that
//! SCHED_FIFO priority and each slower one a step less; where the OS refuses (no
//! privilege, an out-of-range priority) the thread keeps normal scheduling and its
//! group's record says so (the rate-group service raises a WARNING_LO `NoRealtime`).
//! Optionally each group is pinned to a CPU ([`RtConfig::cpus`]) and the process's memory
//! locked ([`RtConfig::lock_memory`], `mlockall`: no page fault on the run path).
//!
//! Threads, names and the drivers' histograms are made before the first cycle; the cycles
//! themselves allocate nothing.

use crate::cross::SharedStats;
use crate::svc::driver::{self, DriverConfig, DriverStats};
use std::time::Duration;

/// Around which point of a group's cycle a hook runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Before the cycle (what arrived from outside goes in).
    Before,
    /// After it (what it produced goes out).
    After,
}

/// How the groups' threads are set up.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RtConfig {
    /// SCHED_FIFO priority of the fastest group (1..=99); each slower group gets one less
    /// (at least 1). `None`: normal scheduling for every group.
    pub fifo_priority: Option<i32>,
    /// CPUs to pin the groups to: group `i` on `cpus[i % len]`. Empty: no pinning.
    pub cpus: Vec<usize>,
    /// Lock the process's memory (`mlockall(MCL_CURRENT | MCL_FUTURE)`) before starting.
    pub lock_memory: bool,
    /// How long before each deadline a driver stops sleeping and spins (default 200 us
    /// when zero).
    pub spin: Duration,
}

/// One group for [`run_groups`].
pub struct GroupTask<'a> {
    /// The group's divisor of the base rate.
    pub divisor: u64,
    /// Where the group's record lives (deadline misses, a refused priority).
    pub stats: &'a SharedStats,
    /// Runs the group's cycle at base tick `k` (relative to the run's start).
    pub cycle: &'a mut (dyn FnMut(u64) + Send),
}

/// What one group's thread got and achieved.
#[derive(Clone, Debug)]
pub struct GroupRun {
    /// The group's divisor of the base rate.
    pub divisor: u64,
    /// The SCHED_FIFO priority it ran at (`None`: normal scheduling).
    pub priority: Option<i32>,
    /// The OS error with which its priority was refused.
    pub priority_error: Option<i32>,
    /// The CPU it was pinned to, if any.
    pub cpu: Option<usize>,
    /// The OS error with which pinning was refused.
    pub cpu_error: Option<i32>,
    /// Its driver's figures: rate achieved, lateness, slips (skipped deadlines).
    pub driver: DriverStats,
}

/// What a threaded run achieved.
#[derive(Clone, Debug)]
pub struct RtReport {
    /// `Ok` if memory was locked as asked (or not asked), else the OS error.
    pub memory_locked: Result<bool, i32>,
    /// Each group, fastest first.
    pub groups: Vec<GroupRun>,
}

/// Runs `ticks` base ticks of `base` period: each task on its own thread, at the
/// configured priority and CPU, its cycles at `divisor * base`. Returns when every group
/// has run its share (`ticks / divisor` cycles).
pub fn run_groups(
    cfg: &RtConfig,
    base: Duration,
    ticks: u64,
    tasks: &mut [GroupTask<'_>],
) -> RtReport {
    let memory_locked = if cfg.lock_memory {
        lock_memory().map(|()| true)
    } else {
        Ok(false)
    };
    let spin = if cfg.spin.is_zero() {
        Duration::from_micros(200)
    } else {
        cfg.spin
    };
    // Every group's first deadline: a little after now, once each thread is set up.
    let start = driver::monotonic_ns().saturating_add(20_000_000);
    let groups = std::thread::scope(|s| {
        let handles: Vec<_> = tasks
            .iter_mut()
            .enumerate()
            .map(|(i, task)| {
                let priority = cfg.fifo_priority.map(|p| {
                    p.saturating_sub(i32::try_from(i).unwrap_or(i32::MAX))
                        .max(1)
                });
                let cpu = (!cfg.cpus.is_empty())
                    .then(|| cfg.cpus.get(i % cfg.cpus.len()).copied())
                    .flatten();
                let divisor = task.divisor.max(1);
                let period = base.saturating_mul(u32::try_from(divisor).unwrap_or(u32::MAX));
                let cycles = ticks / divisor;
                std::thread::Builder::new()
                    .name(format!("rate-group-{i}"))
                    .spawn_scoped(s, move || {
                        let cpu_error = cpu.and_then(|c| pin_to_cpu(c).err());
                        let priority_error = priority.and_then(|p| set_fifo_priority(p).err());
                        if let Some(e) = priority_error {
                            task.stats.set_realtime_refused(e);
                        }
                        let mut last: Option<u64> = None;
                        let stats = task.stats;
                        let cycle = &mut task.cycle;
                        let d = driver::run_from(
                            DriverConfig { period, spin },
                            start,
                            cycles,
                            |slot| {
                                let expected = last.map_or(0, |l| l + 1);
                                if slot > expected {
                                    stats.missed(slot - expected);
                                }
                                last = Some(slot);
                                cycle(slot.saturating_mul(divisor));
                            },
                        );
                        GroupRun {
                            divisor,
                            priority: priority.filter(|_| priority_error.is_none()),
                            priority_error,
                            cpu: cpu.filter(|_| cpu_error.is_none()),
                            cpu_error,
                            driver: d,
                        }
                    })
            })
            .collect();
        handles
            .into_iter()
            .filter_map(|h| h.ok().and_then(|h| h.join().ok()))
            .collect()
    });
    RtReport {
        memory_locked,
        groups,
    }
}

fn errno() -> i32 {
    std::io::Error::last_os_error().raw_os_error().unwrap_or(-1)
}

/// Gives the calling thread SCHED_FIFO at `priority`; the OS error if refused.
#[cfg(target_os = "linux")]
pub fn set_fifo_priority(priority: i32) -> Result<(), i32> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: plain FFI calls on the calling thread with a valid, initialised parameter.
    let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if rc == 0 { Ok(()) } else { Err(rc) }
}

/// Pins the calling thread to `cpu`; the OS error if refused.
#[cfg(target_os = "linux")]
pub fn pin_to_cpu(cpu: usize) -> Result<(), i32> {
    // SAFETY: the set is zero-initialised and only touched through libc's CPU_* helpers,
    // with a CPU number checked against the set's size.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if cpu >= 8 * std::mem::size_of::<libc::cpu_set_t>() {
            return Err(libc::EINVAL);
        }
        libc::CPU_SET(cpu, &mut set);
        if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0 {
            Ok(())
        } else {
            Err(errno())
        }
    }
}

/// Locks the process's memory, present and future (`mlockall`); the OS error if refused.
#[cfg(target_os = "linux")]
pub fn lock_memory() -> Result<(), i32> {
    // SAFETY: a plain FFI call with constant flags.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
        Ok(())
    } else {
        Err(errno())
    }
}

/// Not available off Linux: always refused.
#[cfg(not(target_os = "linux"))]
pub fn set_fifo_priority(_priority: i32) -> Result<(), i32> {
    Err(-1)
}

/// Not available off Linux: always refused.
#[cfg(not(target_os = "linux"))]
pub fn pin_to_cpu(_cpu: usize) -> Result<(), i32> {
    Err(-1)
}

/// Not available off Linux: always refused.
#[cfg(not(target_os = "linux"))]
pub fn lock_memory() -> Result<(), i32> {
    Err(-1)
}
