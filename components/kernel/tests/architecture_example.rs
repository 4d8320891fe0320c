//! The example of ARCHITECTURE.md's "How to add a component", compiled and run: the
//! block between the markers below is the one the document shows (a test compares them).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use kernel::harness::Harness;
use kernel::{CmdStatus, Component, ComponentKind, Ctx, PortNum};

// example:begin
kernel::commands! {
    /// Commands of the scaler.
    pub enum ScalerCmd {
        /// Resets the count.
        Reset = 0x00 {},
    }
}
kernel::telemetry! {
    /// Channels of the scaler.
    pub enum ScalerTlm {
        /// The last output.
        Output = 0x00: f64 in "N",
    }
}
kernel::params! {
    /// Parameters of the scaler.
    pub enum ScalerParam {
        /// The gain.
        Gain = 0x00: f64 = 1.0, range(0.0, 10.0),
    }
}
kernel::ports! {
    impl Scaler {
        sched [schedule],
        inputs {
            /// A value to scale.
            sync on_value: f64 [1],
        }
        /// Output ports of the scaler.
        #[derive(Clone, Copy, Debug, PartialEq)]
        outputs ScalerOut {
            /// The scaled value.
            Scaled: f64 [1],
        }
    }
}
/// Scales what it receives by its gain.
pub struct Scaler {
    p: ScalerParams,
    last: f64,
}
impl Scaler {
    /// Input port: a value to scale.
    pub fn on_value(&mut self, ctx: &mut Ctx<'_, Self>, _port: PortNum, v: &f64) {
        self.last = self.p.gain * v;
        ctx.send(ScalerOut::Scaled(0, self.last));
    }
}
impl Component for Scaler {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = ScalerOut;
    type Cmd = ScalerCmd;
    type Event = kernel::NoEvents;
    type Tlm = ScalerTlm;
    type Param = ScalerParam;
    fn schedule(&mut self, ctx: &mut Ctx<'_, Self>) {
        ctx.tlm(ScalerTlm::Output(self.last));
    }
    fn set_param(&mut self, _ctx: &mut Ctx<'_, Self>, p: ScalerParam) -> Result<(), CmdStatus> {
        self.p.apply(p);
        Ok(())
    }
}
// example:end

#[test]
fn the_example_component_builds_and_works() {
    let mut h = Harness::new(Scaler {
        p: ScalerParams::default(),
        last: 0.0,
    });
    h.load_defaults();
    h.port(Scaler::on_value, 0, &2.0);
    assert!(matches!(h.sent()[..], [ScalerOut::Scaled(0, v)] if *v == 2.0));
    assert_eq!(h.set_param(ScalerParam::Gain(3.0)), CmdStatus::Ok);
    h.port(Scaler::on_value, 0, &2.0);
    h.schedule();
    assert_eq!(h.tlm(ScalerTlm::Output), Some(6.0));
    assert_eq!(
        h.command(ScalerCmd::Reset {}),
        Some(CmdStatus::InvalidOpcode)
    );
    use kernel::Ports;
    assert_eq!(Scaler::INPUTS[0].name, "on_value");
}

#[test]
fn architecture_md_shows_this_example() {
    let src = include_str!("architecture_example.rs");
    let (_, rest) = src.split_once("// example:begin\n").unwrap();
    let (code, _) = rest.split_once("// example:end").unwrap();
    let doc = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../ARCHITECTURE.md"
    ))
    .unwrap();
    let shown: String = code
        .lines()
        .map(|l| {
            if l.is_empty() {
                String::new()
            } else {
                format!("   {l}")
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    assert!(
        doc.contains(&format!("   ```rust\n{shown}\n   ```")),
        "ARCHITECTURE.md's component example differs from tests/architecture_example.rs"
    );
}
