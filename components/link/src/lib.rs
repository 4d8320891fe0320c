//! The ground link's security and scheduling on the flight side (specified in
//! `ground/LINK.md`):
//!
//! - [`frame`]: the secure frame (key id, 64-bit sequence number, time tag, HMAC-SHA256
//!   over header and payload), sealing and opening it, and the anti-replay window. The
//!   ground tool uses the same code.
//! - [`uplink::SecureUplink`]: frames in from the transport, authenticated, to the
//!   deframer; refusals counted by reason; loss of signal.
//! - [`downlink::SecureDownlink`]: the framer's packets out, by priority within a byte
//!   budget, sealed, to a bounded transmit queue the transport drains.
//!
//! Flight code: no allocation, no panics; the transport (LCM) lives outside, in the
//! runner.

pub mod downlink;
pub mod frame;
pub mod uplink;

pub use downlink::{DownlinkConfig, GroupRule, SecureDownlink, TlmGroups};
pub use frame::{Direction, FrameBuf, LinkKey, Reject, ReplayWindow};
pub use uplink::{SecureUplink, UplinkConfig};
