//! Rate groups: the topology runs groups of components at divisors of a base rate
//! (e.g. 1 kHz / 100 Hz / 10 Hz), each group on its own thread in real time
//! (`kernel::rt`). Each group records its cycles; this service, once a cycle of its own
//! group, reads every group's record and reports it: each group's longest cycle, the
//! cycles that overran their period (a cycle slip, one event each), the deadlines the
//! wall-clock driver skipped, and a group whose thread was refused real-time scheduling
//! (one WARNING_LO event: it runs at normal priority, and a slower group may delay it).

use crate::component::{Component, ComponentKind, Ctx};
use crate::defs::{NoCommands, NoParams};
use crate::svc::{GroupStats, RateGroupService};

/// The most rate groups a deployment has.
pub const MAX_GROUPS: usize = 4;

crate::events! {
    /// Events of the rate groups.
    pub enum RateGroupEvent {
        /// A group's cycle took longer than its slot.
        CycleSlip = 0x00 { group: u8, elapsed_us: u64, period_us: u64 } WarningHi "rate group {} slipped: ran {} us in a {} us slot" throttle 20,
        /// A group's thread asked for real-time (SCHED_FIFO) scheduling and was refused:
        /// it runs at normal priority, so slower groups and other processes may delay it.
        NoRealtime = 0x01 { group: u8, errno: i32 } WarningLo "rate group {} runs without real-time priority (OS error {})",
        /// The wall-clock driver skipped deadlines of a group (its thread woke a whole
        /// period late).
        DeadlinesMissed = 0x02 { group: u8, missed: u64 } WarningHi "rate group {} missed {} deadlines" throttle 20,
    }
}

crate::telemetry! {
    /// Channels of the rate groups.
    pub enum RateGroupTlm {
        /// Each group's longest cycle (index = group; unused groups stay 0).
        MaxTimeUs = 0x00: [u64; MAX_GROUPS] in "us" [on_change],
        /// Cycle slips of all groups.
        Slips = 0x04: u32 [on_change],
        /// Cycles run of all groups.
        Cycles = 0x05: u64,
        /// Deadlines the wall-clock driver skipped, all groups.
        DeadlineMisses = 0x06: u64 [on_change],
    }
}

/// The rate-group service.
#[derive(Debug, Default)]
pub struct RateGroups {
    seen: [GroupStats; MAX_GROUPS],
}

impl RateGroups {
    /// A service with nothing recorded.
    pub fn new() -> Self {
        Self::default()
    }

    /// The longest cycle of each group, in nanoseconds.
    pub fn max_ns(&self) -> [u64; MAX_GROUPS] {
        self.seen.map(|s| s.max_ns)
    }

    /// The cycle slips of each group.
    pub fn slips(&self) -> [u32; MAX_GROUPS] {
        self.seen.map(|s| s.slips)
    }

    /// What each group reported last.
    pub fn stats(&self) -> [GroupStats; MAX_GROUPS] {
        self.seen
    }
}

crate::ports! {
    impl RateGroups {
        sched [],
        inputs {}
        /// Output ports of the rate-group service (none).
        #[derive(Clone, Copy, Debug, PartialEq)]
        outputs NoOut {}
    }
}

impl Component for RateGroups {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = NoOut;
    type Cmd = NoCommands;
    type Event = RateGroupEvent;
    type Tlm = RateGroupTlm;
    type Param = NoParams;
}

impl RateGroupService for RateGroups {
    fn report(&mut self, ctx: &mut Ctx<'_, Self>, group: usize, now: GroupStats) {
        let Some(seen) = self.seen.get_mut(group) else {
            return;
        };
        let before = *seen;
        *seen = now;
        let g = u8::try_from(group).unwrap_or(u8::MAX);
        if now.slips > before.slips {
            ctx.event(RateGroupEvent::CycleSlip {
                group: g,
                elapsed_us: now.last_slip_ns / 1000,
                period_us: now.period_ns / 1000,
            });
        }
        if now.deadline_misses > before.deadline_misses {
            ctx.event(RateGroupEvent::DeadlinesMissed {
                group: g,
                missed: now.deadline_misses - before.deadline_misses,
            });
        }
        if now.realtime_refused != 0 && before.realtime_refused == 0 {
            ctx.event(RateGroupEvent::NoRealtime {
                group: g,
                errno: now.realtime_refused,
            });
        }
        if now == before {
            return;
        }
        ctx.tlm(RateGroupTlm::MaxTimeUs(self.max_ns().map(|ns| ns / 1000)));
        ctx.tlm(RateGroupTlm::Slips(self.slips().iter().sum()));
        ctx.tlm(RateGroupTlm::Cycles(
            self.seen.iter().map(|s| s.cycles).sum(),
        ));
        ctx.tlm(RateGroupTlm::DeadlineMisses(
            self.seen.iter().map(|s| s.deadline_misses).sum(),
        ));
    }
}
