//! Preemptive rate groups against the wall clock: a 10 Hz member that sleeps 20 ms makes
//! the 1 kHz group slip when all groups share one thread (the lockstep `tick`), and does
//! not when each group runs on its own thread (`run_threaded`). A priority the OS refuses
//! leaves the group at normal scheduling and raises the rate-group service's WARNING_LO.
//! No group's cycle allocates on its thread; pinning and memory locking take effect or
//! say why not. One test binary, so that no other test
//! competes for the cores while it measures.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

#[global_allocator]
static GLOBAL: testkit::Counting = testkit::Counting;

use kernel::component::{Ctx, PortNum};
use kernel::rt::{Phase, RtConfig};
use kernel::svc::dispatcher::Dispatcher;
use kernel::svc::driver::{self, DriverConfig};
use kernel::svc::event_log::EventLog;
use kernel::svc::param_db::ParamDb;
use kernel::svc::rate_group::RateGroups;
use kernel::svc::tlm_chan::TlmChan;
use kernel::{Component, ComponentKind, NoChannels, NoCommands, NoEvents, NoParams, Severity};
use std::sync::atomic::{AtomicU64, Ordering};

kernel::events! {
    /// Events of the ticker.
    pub enum TickerEvent {
        /// Another thousand cycles.
        Thousand = 0x00 { cycles: u64 } ActivityLo "{} cycles",
    }
}

kernel::telemetry! {
    /// Channels of the ticker.
    pub enum TickerTlm {
        /// Cycles run.
        Cycles = 0x00: u64,
    }
}
use kernel::{Time, TimeBase};
use std::time::Duration;

/// The 1 kHz member: counts its cycles, sends its count to the slow member.
#[derive(Debug, Default)]
pub struct Ticker {
    /// Cycles run.
    pub cycles: u64,
}

kernel::ports! {
    impl Ticker {
        sched [schedule],
        inputs {}
        /// Output ports of the ticker.
        #[derive(Clone, Copy, Debug, PartialEq)]
        outputs TickerOut {
            /// Its cycle count.
            Count: u64 [1],
        }
    }
}

impl Component for Ticker {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = TickerOut;
    type Cmd = NoCommands;
    type Event = TickerEvent;
    type Tlm = TickerTlm;
    type Param = NoParams;

    fn schedule(&mut self, ctx: &mut Ctx<'_, Self>) {
        self.cycles += 1;
        ctx.send(TickerOut::Count(0, self.cycles));
        ctx.tlm(TickerTlm::Cycles(self.cycles));
        if self.cycles % 1000 == 0 {
            ctx.event(TickerEvent::Thousand {
                cycles: self.cycles,
            });
        }
    }
}

/// The 10 Hz member: sleeps in each cycle (a long file write, say), keeps the newest
/// count it was given.
#[derive(Debug, Default)]
pub struct Sleeper {
    /// How long each cycle sleeps.
    pub sleep: Duration,
    /// The newest count received.
    pub last: u64,
}

impl Sleeper {
    /// Input port: the ticker's count.
    pub fn on_count(&mut self, _ctx: &mut Ctx<'_, Self>, _port: PortNum, v: &u64) {
        self.last = *v;
    }
}

kernel::ports! {
    impl Sleeper {
        sched [schedule],
        inputs {
            /// The ticker's count.
            sync on_count: u64 [1],
        }
        /// Output ports of the sleeper (none).
        #[derive(Clone, Copy, Debug, PartialEq)]
        outputs SleeperOut {}
    }
}

impl Component for Sleeper {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = SleeperOut;
    type Cmd = NoCommands;
    type Event = NoEvents;
    type Tlm = NoChannels;
    type Param = NoParams;

    fn schedule(&mut self, _ctx: &mut Ctx<'_, Self>) {
        std::thread::sleep(self.sleep);
    }
}

kernel::topology! {
    /// A 1 kHz group and a 10 Hz group whose member sleeps.
    pub struct TwoRates {
        instances {
            fast: Ticker = 0x1000 { Count[0] -> slow.on_count[0] latest },
            slow: Sleeper = 0x2000 {},
            cmd_disp: Dispatcher = 0x0100_0000 {},
            evlog: EventLog = 0x0101_0000 {},
            tlm_chan: TlmChan = 0x0102_0000 {},
            prm_db: ParamDb = 0x0103_0000 {},
            rg: RateGroups = 0x0104_0000 {},
        }
        services {
            dispatcher: cmd_disp,
            event_log: evlog,
            telemetry: tlm_chan,
            params: prm_db,
            rate_groups: rg,
        }
        rate_groups(base_period_us = 1000) {
            1: [fast],
            100: [slow, cmd_disp, evlog, tlm_chan, prm_db],
        }
    }
}

fn two_rates(sleep: Duration) -> TwoRates {
    let mut d = TwoRates::new(TwoRatesParts {
        fast: Ticker::default(),
        slow: Sleeper { sleep, last: 0 },
        cmd_disp: Dispatcher::new(),
        evlog: EventLog::new(),
        tlm_chan: TlmChan::new(),
        prm_db: ParamDb::new(),
        rg: RateGroups::new(),
    });
    d.timer = driver::monotonic_ns;
    d.start();
    d
}

const TICKS: u64 = 2_000;

/// Slips the platform itself may cause in a 2 s run (a real-time thread doing nothing
/// misses about one deadline a second on the development microVM).
const PLATFORM_SLIPS: u64 = 8;

#[test]
fn a_sleeping_10_hz_member_does_not_make_the_1_khz_group_slip_on_its_own_thread() {
    let sleep = Duration::from_millis(20);

    // One thread for every group: each 10 Hz cycle holds the 1 kHz group for 20 ms.
    let mut d = two_rates(sleep);
    let cfg = DriverConfig::new(Duration::from_millis(1));
    let shared = driver::run(cfg, TICKS, |k| {
        d.tick(Time::from_micros(TimeBase::Wall, k * 1000));
    });
    println!(
        "one thread: {} slips in {} ticks, {:.1} Hz",
        shared.slips,
        TICKS,
        shared.achieved_hz()
    );
    assert!(
        shared.slips >= 10 * (TICKS / 100),
        "one thread: the sleep should cost the 1 kHz group at least 10 slots a 10 Hz cycle, \
         it cost {}",
        shared.slips
    );

    // A thread per group, the 1 kHz one at real-time priority where the OS allows.
    let mut d = two_rates(sleep);
    let rt = RtConfig {
        fifo_priority: Some(60),
        ..RtConfig::default()
    };
    let report = d.run_threaded(
        &rt,
        Time::zero(TimeBase::Wall),
        TICKS,
        &mut TwoRatesHooks::default(),
    );
    let fast = &report.groups[0];
    let slow = &report.groups[1];
    println!(
        "threaded: fast group {} slips, lateness p99 {} us, max {} us, priority {:?} \
         (refused: {:?}); slow group {} slips",
        fast.driver.slips,
        fast.driver.late_percentile_us(0.99),
        fast.driver.max_late_ns / 1000,
        fast.priority,
        fast.priority_error,
        slow.driver.slips
    );
    assert_eq!(fast.driver.ticks, TICKS, "the fast group ran every cycle");
    // The sleeping member would cost at least 200 slips (it did on one thread). This
    // machine alone stalls a do-nothing real-time thread about once a second for a few
    // milliseconds (a microVM: `cargo run --release -p kernel --example driver_jitter`
    // measures it); those few are the platform's, so a handful is allowed, not the 200.
    assert!(
        fast.driver.slips <= PLATFORM_SLIPS,
        "the 1 kHz group on its own thread missed {} deadlines (one thread: {})",
        fast.driver.slips,
        shared.slips
    );
    assert!(
        d.group_stats()[0].slips <= 2,
        "1 kHz cycles longer than 1 ms: {}",
        d.group_stats()[0].slips
    );
    assert_eq!(d.fast.comp.cycles, TICKS);
    // The slow group ran its cycles, each sleeping 20 ms of its 100 ms, and saw the
    // fast group's count across the groups (a latest-value connection).
    assert_eq!(slow.driver.ticks, TICKS / 100);
    assert!(d.group_stats()[1].max_ns >= 20_000_000);
    assert!(
        d.slow.comp.last > TICKS - 200,
        "last count {}",
        d.slow.comp.last
    );
}

#[test]
fn a_refused_priority_leaves_normal_scheduling_and_raises_a_warning() {
    let mut d = two_rates(Duration::ZERO);
    // 1000 is outside SCHED_FIFO's range: the OS refuses it, whoever runs the test.
    let rt = RtConfig {
        fifo_priority: Some(1000),
        ..RtConfig::default()
    };
    let mut cycles_seen = 0u64;
    let mut on_fast = |_: &mut TwoRatesGroup0<'_>, phase: Phase, _k: u64| {
        if phase == Phase::After {
            cycles_seen += 1;
        }
    };
    let mut hooks = TwoRatesHooks {
        g0: Some(&mut on_fast),
        ..TwoRatesHooks::default()
    };
    let report = d.run_threaded(&rt, Time::zero(TimeBase::Wall), 300, &mut hooks);
    assert!(report.groups.iter().all(|g| g.priority.is_none()));
    assert!(report.groups.iter().all(|g| g.priority_error.is_some()));
    assert_eq!(report.groups[0].driver.ticks, 300, "it ran anyway");
    assert_eq!(
        cycles_seen, 300,
        "the hook ran after every cycle of its group"
    );
    assert_ne!(d.rg.comp.stats()[0].realtime_refused, 0);
    let warnings = d.evlog.comp.counts()[Severity::WarningLo as usize];
    assert!(
        warnings >= 1,
        "no WARNING_LO event for the refused priority"
    );
}

#[test]
fn no_cycle_allocates_on_its_groups_thread() {
    testkit::assert_counting_works();
    let mut d = two_rates(Duration::from_millis(1));
    let total = AtomicU64::new(0);
    let cycles = AtomicU64::new(0);
    // Counting on for the cycle only: the threads' own start-up (spawning, the drivers'
    // histograms) is before the first cycle.
    let count = |phase: Phase| match phase {
        Phase::Before => testkit::set_counting(true),
        Phase::After => {
            testkit::set_counting(false);
            total.store(
                total.load(Ordering::Relaxed) + testkit::thread_allocations(),
                Ordering::Relaxed,
            );
            cycles.fetch_add(1, Ordering::Relaxed);
        }
    };
    let mut f0 = |_: &mut TwoRatesGroup0<'_>, p: Phase, _: u64| count(p);
    let mut f1 = |_: &mut TwoRatesGroup1<'_>, p: Phase, _: u64| count(p);
    let mut hooks = TwoRatesHooks {
        g0: Some(&mut f0),
        g1: Some(&mut f1),
    };
    d.run_threaded(
        &RtConfig::default(),
        Time::zero(TimeBase::Wall),
        2_000,
        &mut hooks,
    );
    assert_eq!(cycles.load(Ordering::Relaxed), 2_000 + 20);
    // What crossed: the count (latest), the 1000th cycle's event (a FIFO to the event
    // log's group; the 2000th is still in it: the slow group's last cycle was at tick
    // 1900), the ticker's channel (its group's snapshot, packed by the telemetry service).
    assert!(d.slow.comp.last > 1_800);
    assert_eq!(d.evlog.comp.counts()[Severity::ActivityLo as usize], 1);
    assert!(d.tlm_chan.comp.values_sent() > 0, "telemetry was packed");
    assert_eq!(
        total.load(Ordering::Relaxed),
        0,
        "allocations inside the groups' cycles"
    );
}

#[test]
fn pinning_and_memory_locking_take_effect_or_say_why_not() {
    let mut d = two_rates(Duration::ZERO);
    let rt = RtConfig {
        cpus: vec![0],
        lock_memory: true,
        ..RtConfig::default()
    };
    // On the 1 kHz group's thread, during its cycles: the CPUs it may run on.
    let mut seen: Option<Vec<usize>> = None;
    let mut on_fast = |_: &mut TwoRatesGroup0<'_>, phase: Phase, _k: u64| {
        if phase == Phase::Before && seen.is_none() {
            // SAFETY: a zeroed set filled by the kernel for the calling thread.
            let cpus = unsafe {
                let mut set: libc::cpu_set_t = std::mem::zeroed();
                assert_eq!(
                    libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set),
                    0
                );
                (0..libc::CPU_SETSIZE as usize)
                    .filter(|&c| libc::CPU_ISSET(c, &set))
                    .collect()
            };
            seen = Some(cpus);
        }
    };
    let mut hooks = TwoRatesHooks {
        g0: Some(&mut on_fast),
        ..TwoRatesHooks::default()
    };
    let report = d.run_threaded(&rt, Time::zero(TimeBase::Wall), 100, &mut hooks);
    let fast = &report.groups[0];
    match fast.cpu_error {
        None => {
            assert_eq!(fast.cpu, Some(0));
            assert_eq!(seen.as_deref(), Some(&[0][..]), "pinned to CPU 0 only");
        }
        Some(e) => assert_ne!(e, 0, "a refusal carries the OS error"),
    }
    // Locked, or the OS's reason why not (a memlock limit): never silently nothing.
    match report.memory_locked {
        Ok(locked) => assert!(locked),
        Err(e) => assert_ne!(e, 0),
    }
}
