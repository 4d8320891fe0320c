//! The link's transport over LCM: uplink frames on `FSW_UPLINK`, downlink frames on
//! `FSW_DOWNLINK`, each LCM message exactly one secure frame (see `ground/LINK.md`).

use lcm::{Lcm, Publisher};
use std::time::Duration;

/// The default uplink channel.
pub const UPLINK: &str = "FSW_UPLINK";
/// The default downlink channel.
pub const DOWNLINK: &str = "FSW_DOWNLINK";

/// One end of the link on an LCM bus: receives on one channel, publishes on another.
#[derive(Debug)]
pub struct LcmEnd {
    lcm: Lcm,
    tx: Publisher,
    tx_channel: String,
    /// Sends that failed.
    pub send_errors: u64,
}

impl LcmEnd {
    /// An end on bus `url` receiving `rx_channel` and sending on `tx_channel`.
    pub fn new(url: &str, rx_channel: &str, tx_channel: &str) -> Result<Self, String> {
        let lcm = Lcm::new(url).map_err(|e| format!("{url}: {e}"))?;
        let tx = lcm.publisher().map_err(|e| e.to_string())?;
        Self::with(lcm, tx, rx_channel, tx_channel)
    }

    /// An end receiving from `lcm` and sending through `tx` (in process: another memq
    /// instance's publisher).
    pub fn with(
        mut lcm: Lcm,
        tx: Publisher,
        rx_channel: &str,
        tx_channel: &str,
    ) -> Result<Self, String> {
        lcm.subscribe(&regex_escape(rx_channel))
            .map_err(|e| e.to_string())?;
        Ok(Self {
            lcm,
            tx,
            tx_channel: tx_channel.to_string(),
            send_errors: 0,
        })
    }

    /// Sends through `tx` from now on (in process: a peer's memq publisher).
    pub fn set_publisher(&mut self, tx: Publisher) {
        self.tx = tx;
    }

    /// A publisher into this end's bus (for an in-process peer).
    pub fn publisher(&self) -> Result<Publisher, String> {
        self.lcm.publisher().map_err(|e| e.to_string())
    }

    /// Sends one frame.
    pub fn send(&mut self, frame: &[u8]) {
        if self.tx.publish(&self.tx_channel, frame).is_err() {
            self.send_errors += 1;
        }
    }

    /// Receives at most `max` frames waiting up to `timeout` for the first, each passed
    /// to `f`; returns how many.
    pub fn recv(&mut self, timeout: Duration, max: usize, f: &mut dyn FnMut(&[u8])) -> usize {
        let mut n = 0;
        let mut wait = Some(timeout);
        while n < max {
            match self.lcm.recv_with(wait, |m| f(m.data)) {
                Ok(true) => n += 1,
                _ => break,
            }
            wait = Some(Duration::ZERO);
        }
        n
    }
}

/// A channel name as an exact-match subscription pattern.
pub fn regex_escape(s: &str) -> String {
    s.chars()
        .flat_map(|c| {
            let esc = !c.is_ascii_alphanumeric() && c != '_';
            esc.then_some('\\').into_iter().chain(std::iter::once(c))
        })
        .collect()
}
