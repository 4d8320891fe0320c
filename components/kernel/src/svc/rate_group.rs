//! Rate groups: the topology runs groups of components at divisors of a base rate
//! (e.g. 1 kHz / 100 Hz / 10 Hz); this service records each group's execution time,
//! counts the cycles that overran their slot (a cycle slip) and raises an event for each.

use crate::component::{Component, ComponentKind, Ctx};
use crate::defs::{NoCommands, NoParams};
use crate::svc::RateGroupService;

/// The most rate groups a deployment has.
pub const MAX_GROUPS: usize = 4;

crate::events! {
    /// Events of the rate groups.
    pub enum RateGroupEvent {
        /// A group's cycle took longer than its slot.
        CycleSlip = 0x00 { group: u8, elapsed_us: u64, period_us: u64 } WarningHi "rate group {} slipped: ran {} us in a {} us slot" throttle 20,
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
    }
}

/// The rate-group service.
#[derive(Debug, Default)]
pub struct RateGroups {
    max_ns: [u64; MAX_GROUPS],
    slips: [u32; MAX_GROUPS],
    cycles: u64,
}

impl RateGroups {
    /// A service with nothing recorded.
    pub fn new() -> Self {
        Self::default()
    }

    /// The longest cycle of each group, in nanoseconds.
    pub fn max_ns(&self) -> [u64; MAX_GROUPS] {
        self.max_ns
    }

    /// The cycle slips of each group.
    pub fn slips(&self) -> [u32; MAX_GROUPS] {
        self.slips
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
    fn record(&mut self, ctx: &mut Ctx<'_, Self>, group: usize, elapsed_ns: u64, period_ns: u64) {
        self.cycles = self.cycles.saturating_add(1);
        let (Some(max), Some(slips)) = (self.max_ns.get_mut(group), self.slips.get_mut(group))
        else {
            return;
        };
        *max = (*max).max(elapsed_ns);
        if elapsed_ns > period_ns {
            *slips = slips.saturating_add(1);
            ctx.event(RateGroupEvent::CycleSlip {
                group: u8::try_from(group).unwrap_or(u8::MAX),
                elapsed_us: elapsed_ns / 1000,
                period_us: period_ns / 1000,
            });
        }
        ctx.tlm(RateGroupTlm::MaxTimeUs(self.max_ns.map(|ns| ns / 1000)));
        ctx.tlm(RateGroupTlm::Slips(self.slips.iter().sum()));
        ctx.tlm(RateGroupTlm::Cycles(self.cycles));
    }
}
