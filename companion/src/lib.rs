//! # neuronav-companion
//!
//! The companion-computer service: it watches the autopilot over MAVLink and (as the
//! perception and planning cores land) turns event-camera and depth input into velocity
//! setpoints. Pure cores take time as an argument; the shells in [`link`] and [`daemon`]
//! own the sockets and the tokio runtime.

pub mod config;
pub mod daemon;
pub mod link;

pub use config::{CompanionConfig, ConfigError};
