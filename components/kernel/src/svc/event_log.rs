//! The event log: receives every event of the deployment, counts them by severity, keeps
//! the most recent ones, and forwards those at or above a severity filter to the downlink.

use crate::bus::EventRecord;
use crate::component::{CmdReply, CmdToken, Component, ComponentKind, Ctx};
use crate::defs::{CmdStatus, NoParams, Severity};
use crate::queue::Queue;
use crate::svc::EventService;

/// How many recent events the log keeps.
pub const HISTORY: usize = 32;

crate::commands! {
    /// Commands of the event log.
    pub enum EventLogCmd {
        /// Forward only events at least this severe (0 FATAL .. 6 DIAGNOSTIC).
        SetFilter = 0x00 { least_severe: u8 },
    }
}

crate::events! {
    /// Events of the event log.
    pub enum EventLogEvent {
        /// Events were lost because the event bus was full.
        EventsDropped = 0x00 { total: u32 } WarningHi "{} events lost (event bus full)" throttle 10,
    }
}

crate::telemetry! {
    /// Channels of the event log.
    pub enum EventLogTlm {
        /// FATAL events seen.
        Fatal = 0x00: u32 [on_change],
        /// WARNING_HI events seen.
        WarningHi = 0x01: u32 [on_change],
        /// WARNING_LO events seen.
        WarningLo = 0x02: u32 [on_change],
        /// COMMAND events seen.
        Command = 0x03: u32 [on_change],
        /// ACTIVITY_HI events seen.
        ActivityHi = 0x04: u32 [on_change],
        /// ACTIVITY_LO events seen.
        ActivityLo = 0x05: u32 [on_change],
        /// DIAGNOSTIC events seen.
        Diagnostic = 0x06: u32 [on_change],
        /// Events lost on the bus.
        Dropped = 0x07: u32 [on_change],
    }
}

crate::ports! {
    impl EventLog {
        sched [schedule],
        inputs {}
        /// Output ports of the event log.
        #[derive(Clone, Debug, PartialEq)]
        outputs EventLogOut {
            /// An event for the downlink.
            Event: EventRecord [1],
        }
    }
}

/// The event log.
#[derive(Debug)]
pub struct EventLog {
    counts: [u32; 7],
    least_severe: Severity,
    recent: Queue<EventRecord, HISTORY>,
    reported_drops: u32,
}

impl Default for EventLog {
    fn default() -> Self {
        Self::new()
    }
}

impl EventLog {
    /// A log that forwards everything.
    pub fn new() -> Self {
        Self {
            counts: [0; 7],
            least_severe: Severity::Diagnostic,
            recent: Queue::new(),
            reported_drops: 0,
        }
    }

    /// How many events of each severity were seen, indexed like [`Severity::ALL`].
    pub fn counts(&self) -> [u32; 7] {
        self.counts
    }

    /// The most recent events, oldest first.
    pub fn recent(&self) -> impl Iterator<Item = &EventRecord> {
        self.recent.iter()
    }
}

impl Component for EventLog {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = EventLogOut;
    type Cmd = EventLogCmd;
    type Event = EventLogEvent;
    type Tlm = EventLogTlm;
    type Param = NoParams;

    fn command(&mut self, _ctx: &mut Ctx<'_, Self>, cmd: EventLogCmd, _t: CmdToken) -> CmdReply {
        match cmd {
            EventLogCmd::SetFilter { least_severe } => {
                match Severity::ALL.get(usize::from(least_severe)) {
                    Some(&s) => {
                        self.least_severe = s;
                        CmdReply::Done(CmdStatus::Ok)
                    }
                    None => CmdReply::Done(CmdStatus::ValidationError),
                }
            }
        }
    }

    fn schedule(&mut self, ctx: &mut Ctx<'_, Self>) {
        let c = self.counts;
        ctx.tlm(EventLogTlm::Fatal(c[0]));
        ctx.tlm(EventLogTlm::WarningHi(c[1]));
        ctx.tlm(EventLogTlm::WarningLo(c[2]));
        ctx.tlm(EventLogTlm::Command(c[3]));
        ctx.tlm(EventLogTlm::ActivityHi(c[4]));
        ctx.tlm(EventLogTlm::ActivityLo(c[5]));
        ctx.tlm(EventLogTlm::Diagnostic(c[6]));
        let dropped = ctx.bus().events.dropped();
        ctx.tlm(EventLogTlm::Dropped(dropped));
        if dropped != self.reported_drops {
            self.reported_drops = dropped;
            ctx.event(EventLogEvent::EventsDropped { total: dropped });
        }
    }
}

impl EventService for EventLog {
    fn on_event(&mut self, ctx: &mut Ctx<'_, Self>, e: &EventRecord) {
        let i = e.severity as usize;
        if let Some(c) = self.counts.get_mut(i) {
            *c = c.saturating_add(1);
        }
        if self.recent.len() == HISTORY {
            let _ = self.recent.pop();
        }
        self.recent.push(e.clone());
        if e.severity <= self.least_severe {
            ctx.send(EventLogOut::Event(0, e.clone()));
        }
    }
}
