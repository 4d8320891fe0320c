//! The monitor on a real link (`ground monitor`): downlink frames from an LCM bus into
//! the state; the stop key sends `ctrl.STOP`. Jogging needs the teleop model (the
//! `teleop` module), which a caller plugs in with its own [`MonitorLink`].

use super::{MonitorLink, OperatorAction};
use crate::client::{DownlinkReceiver, encode_command, seal_packet};
use crate::keyfile::{TxSeq, unix_us};
use crate::state::GroundState;
use crate::transport::LcmEnd;
use kernel::packet::Body;
use std::time::Duration;

/// A [`MonitorLink`] on an LCM bus, ground time in Unix seconds.
pub struct LcmLink {
    end: LcmEnd,
    rx: DownlinkReceiver,
    key: link::LinkKey,
    seq: TxSeq,
}

impl LcmLink {
    /// The monitor's link: `end` on the bus, `rx` authenticating the downlink, `key` and
    /// its file (`key_path`, for the uplink's persistent sequence numbers).
    pub fn new(
        end: LcmEnd,
        rx: DownlinkReceiver,
        key: link::LinkKey,
        key_path: &std::path::Path,
    ) -> Self {
        Self {
            end,
            rx,
            key,
            seq: TxSeq::open(key_path),
        }
    }

    /// Sends command `name` now, recording it in `state`.
    pub fn send_command(
        &mut self,
        name: &str,
        args: &[String],
        state: &mut GroundState,
    ) -> Result<u32, String> {
        let n = self.seq.take()?;
        let cseq = (n & 0x7FFF_FFFF) as u32;
        let c = encode_command(name, args, cseq)?;
        let op = c.opcode;
        let now = unix_us();
        let frame = seal_packet(&self.key, n, now, Body::Command(c))?;
        state.on_command_queued(cseq, op, args, now as f64 * 1e-6);
        self.end.send(&frame);
        state.on_command_sent(cseq, unix_us() as f64 * 1e-6);
        Ok(cseq)
    }
}

impl MonitorLink for LcmLink {
    fn poll(&mut self, state: &mut GroundState, wait: Duration) {
        let rx = &mut self.rx;
        self.end.recv(wait, 256, &mut |b| {
            let now = unix_us();
            state.on_downlink_frame(rx, b, now, now as f64 * 1e-6);
        });
        state.tick(unix_us() as f64 * 1e-6);
    }

    fn act(&mut self, action: OperatorAction, state: &mut GroundState) -> String {
        match action {
            OperatorAction::Stop => match self.send_command("ctrl.STOP", &[], state) {
                Ok(seq) => {
                    let when = state
                        .teleop
                        .stop_effect_in_s
                        .map_or(String::from("after the uplink delay"), |d| {
                            format!("in {d:.1} s")
                        });
                    format!("ctrl.STOP sent (seq {seq}), takes effect {when}")
                }
                Err(e) => format!("ctrl.STOP not sent: {e}"),
            },
            OperatorAction::Jog { .. } => {
                "jogging needs the teleop model: use `ground teleop` or `ground demo`".into()
            }
            OperatorAction::Quit => String::new(),
        }
    }
}
