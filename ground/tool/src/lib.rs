//! The ground side of the link (specified in `ground/LINK.md`):
//!
//! - [`keyfile`], [`transport`], [`client`], [`delay`]: the link's ground end (re-exported
//!   from the `groundlink` crate, which the test bed shares): keys, the LCM transport,
//!   commands by name and the downlink decoded by name, the delay line.
//! - [`dict`]: the dictionary the tool works with (built in, or a file from
//!   `flight dictionary`), its hash, nearest-name suggestions, argument checks.
//! - [`session`]: a ground session on a link: sends commands and data products, receives
//!   and authenticates the downlink, measures the one-way delay, records the traffic.
//! - [`seq`]: sequence files checked against the dictionary and uplinked to the
//!   on-board sequencer.
//! - [`teleop`]: operator motion scripts and the local predictive model of the robot.
//! - [`log`]: LCM event logs of the link: record, play, export to CSV.
//! - [`demo`]: the whole system in one process (flight software, simulated robot, delayed
//!   link, this tool).
//! - [`state`]: the ground's model of the link (latest values, events, command history,
//!   link statistics, series, the teleoperation view).
//! - [`monitor`]: the terminal UI drawing a [`state::GroundState`].
//! - [`plot`]: figures (SVG, PNG) from a log of the link or from a state's series.

pub use groundlink::{client, delay, keyfile, transport};

pub mod cmd;
pub mod demo;
pub mod dict;
pub mod log;
pub mod monitor;
pub mod plot;
pub mod seq;
pub mod session;
pub mod state;
pub mod teleop;
