//! The ground side of the link (specified in `ground/LINK.md`):
//!
//! - [`keyfile`]: key generation and loading (mode 0600 enforced), the sequence numbers
//!   that survive the process.
//! - [`transport`]: one end of the link on an LCM bus (`FSW_UPLINK`, `FSW_DOWNLINK`).
//! - [`client`]: commands by name, downlink frames authenticated and decoded into JSON.
//! - [`delay`]: the delay line (delay, jitter, loss, duplication, reordering), in process
//!   or as `ground relay`.
//! - [`state`]: the ground's model of the link (latest values, events, command history,
//!   link statistics, series, the teleoperation view).
//! - [`monitor`]: the terminal UI drawing a [`state::GroundState`].
//! - [`plot`]: figures (SVG, PNG) from a log of the link or from a state's series.

pub mod client;
pub mod delay;
pub mod keyfile;
pub mod monitor;
pub mod plot;
pub mod state;
pub mod transport;
