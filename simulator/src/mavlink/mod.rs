//! The simulator's MAVLink endpoint: what makes it look like a PX4 autopilot on the wire.
//!
//! Pure pieces, each testable without sockets:
//! - [`codec`]: datagrams ↔ frames (rust-mavlink `common`, MAVLink 1 and 2 in, 2 out), with
//!   counters for everything rejected (noise, bad CRC, unknown ids, truncation).
//! - [`inbound`]: what a command (`DO_REPOSITION` included), mode request or offboard
//!   setpoint (`SET_POSITION_TARGET_LOCAL_NED`, `_GLOBAL_INT`, `SET_ATTITUDE_TARGET`) means to
//!   the autopilot; autopilot outcomes → `MAV_RESULT`.
//! - [`handler`]: applies decoded messages to the autopilot and a link's stream schedule,
//!   producing the replies (COMMAND_ACK, PARAM_VALUE, requested messages).
//! - [`params`]: the parameter protocol's encoding (PX4's bytewise integers).
//! - [`telemetry`]: simulator snapshot → streamed messages, PX4 conventions.
//! - [`streams`]: which stream is due, in simulated time; `SET_MESSAGE_INTERVAL`.
//! - [`geo`]: flat-earth local NED ↔ latitude/longitude.
//!
//! The only I/O is in [`link`] (one UDP socket per link). Physics and flight logic live
//! elsewhere (`autopilot`, `vehicle`, `sim`); this module only translates.

pub mod codec;
pub mod geo;
pub mod handler;
pub mod inbound;
pub mod link;
pub mod params;
pub mod streams;
pub mod telemetry;

#[cfg(test)]
mod codec_tests;
#[cfg(test)]
mod mapping_tests;
