//! `neuronav-sim dvs-stats`: compares the event statistics of a real DAVIS346 recording
//! (AEDAT4) with those of the DVS emulator in a comparable scene. It reports; it does not
//! tune the emulator.
//!
//! - [`stats`]: the statistics (pure).
//! - [`aedat_layout`]: the AEDAT4 file's layout, checked before it is decoded.
//! - [`aedat_file`]: the AEDAT4 reader.
//! - [`shipped_recording`]: where the DAVIS346 recording shipped in the `aedat` crate is.
//! - [`emulated`]: the emulator in comparable scenes.
//! - [`cli`]: the command (table, JSON).

pub mod aedat_file;
pub mod aedat_layout;
#[cfg(test)]
pub(crate) mod aedat_testfiles;
pub mod cli;
pub mod emulated;
pub mod shipped_recording;
pub mod stats;

pub use aedat_file::{AedatEvents, AedatSummary};
pub use aedat_layout::Truncation;
pub use cli::{Comparison, DvsStatsArgs};
pub use emulated::{Layout, SceneSpec};
pub use stats::{EventStats, Percentiles, PoissonIntervals, StatsBuilder};
