//! The ground's end of the link (specified in `ground/LINK.md`), as a library the ground
//! tool (`ground`, which re-exports these modules) and the test bed share:
//!
//! - [`keyfile`]: key generation and loading (mode 0600 enforced), the sequence numbers
//!   that survive the process.
//! - [`transport`]: one end of the link on an LCM bus (`FSW_UPLINK`, `FSW_DOWNLINK`).
//! - [`client`]: commands by name, downlink frames authenticated and decoded into JSON.
//! - [`delay`]: the delay line (delay, jitter, loss, duplication, reordering), in process
//!   or as `ground relay`.

pub mod client;
pub mod delay;
pub mod keyfile;
pub mod transport;
