//! `neuronav-sim dvs-stats`: compares the event statistics of a real DAVIS346 recording
//! (AEDAT4) with those of the DVS emulator in a comparable scene. It reports; it does not
//! tune the emulator.
//!
//! - [`stats`]: the statistics (pure).
//! - [`aedat_file`]: the AEDAT4 reader.
//! - [`emulated`]: the emulator in a comparable scene.
//! - [`cli`]: the command (table, JSON).

pub mod aedat_file;
pub mod cli;
pub mod emulated;
pub mod stats;

pub use aedat_file::{AedatEvents, AedatSummary};
pub use cli::{Comparison, DvsStatsArgs};
pub use emulated::SceneSpec;
pub use stats::{EventStats, Percentiles, StatsBuilder};
