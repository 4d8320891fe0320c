//! The README's example: a component and its unit test through the harness.
#![allow(clippy::unwrap_used)]

use kernel::component::{CmdReply, CmdToken, Ctx, PortNum};
use kernel::harness::Harness;
use kernel::{CmdStatus, Component, ComponentKind};

kernel::commands! {
    /// Commands of the heater.
    pub enum HeaterCmd {
        /// Turns the heater on or off.
        Enable = 0x00 { on: bool },
    }
}
kernel::events! {
    /// Events of the heater.
    pub enum HeaterEvent {
        /// The temperature passed the limit: the heater turned itself off.
        OverTemp = 0x00 { temp: f64 } WarningHi "over temperature: {} C" throttle 5,
    }
}
kernel::telemetry! {
    /// Channels of the heater.
    pub enum HeaterTlm {
        /// Heater power.
        Power = 0x00: f64 in "W" [on_change],
    }
}
kernel::params! {
    /// Parameters of the heater.
    pub enum HeaterParam {
        /// Above this the heater turns off.
        Limit = 0x00: f64 = 40.0, range(0.0, 80.0) in "C",
    }
}

/// Output ports of the heater.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum HeaterOut {
    /// The power command to the hardware.
    Power(PortNum, f64),
}

/// A heater controller: a sync input (temperature), an output port (power).
#[derive(Default)]
pub struct Heater {
    on: bool,
    limit: f64,
}

impl Heater {
    /// Sync input port: a temperature reading.
    pub fn on_temp(&mut self, ctx: &mut Ctx<'_, Self>, _port: PortNum, temp: &f64) {
        if self.on && *temp > self.limit {
            self.on = false;
            ctx.event(HeaterEvent::OverTemp { temp: *temp });
        }
        let power = if self.on { 10.0 } else { 0.0 };
        ctx.send(HeaterOut::Power(0, power));
        ctx.tlm(HeaterTlm::Power(power));
    }
}

impl Component for Heater {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = HeaterOut;
    type Cmd = HeaterCmd;
    type Event = HeaterEvent;
    type Tlm = HeaterTlm;
    type Param = HeaterParam;

    fn command(&mut self, _ctx: &mut Ctx<'_, Self>, cmd: HeaterCmd, _t: CmdToken) -> CmdReply {
        match cmd {
            HeaterCmd::Enable { on } => self.on = on,
        }
        CmdReply::Done(CmdStatus::Ok)
    }

    fn set_param(&mut self, _ctx: &mut Ctx<'_, Self>, p: HeaterParam) -> Result<(), CmdStatus> {
        match p {
            HeaterParam::Limit(l) => self.limit = l,
        }
        Ok(())
    }
}

#[test]
fn the_heater_turns_itself_off_above_its_limit() {
    let mut h = Harness::new(Heater::default());
    h.load_defaults();
    assert_eq!(
        h.command(HeaterCmd::Enable { on: true }),
        Some(CmdStatus::Ok)
    );
    assert_eq!(
        h.set_param(HeaterParam::Limit(90.0)),
        CmdStatus::ValidationError
    );
    // Refused before the component saw it, with the kernel's COMMAND_ARG_INVALID event.
    let refused = h.arg_invalid();
    assert_eq!(
        (refused.len(), refused[0].value, refused[0].max),
        (1, 90.0, 80.0)
    );

    h.port(Heater::on_temp, 0, &35.0);
    h.port(Heater::on_temp, 0, &41.0);

    assert_eq!(
        h.sent(),
        [&HeaterOut::Power(0, 10.0), &HeaterOut::Power(0, 0.0)]
    );
    assert_eq!(
        kernel::assert_event!(h, HeaterEvent::OverTemp { temp } => temp),
        41.0
    );
    assert_eq!(h.tlm_history(HeaterTlm::Power), [10.0, 0.0]);
    assert_eq!(h.tlm(HeaterTlm::Power), Some(0.0));
    kernel::assert_no_event!(h, HeaterEvent::OverTemp { temp } if temp < 40.0);
}
