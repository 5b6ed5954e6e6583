//! The vehicle's cameras: a DVS event camera and a depth camera over a ray-traced scene.
//!
//! Pure cores only (time is an argument; no I/O, no clock, no async): [`model`] is the pinhole
//! geometry and mount, [`scene`] what is seen, [`render`] the ray caster (with [`ring`] for
//! the gates and [`texture`] for the floor and walls), [`rate`] how often to render, [`dvs`]
//! the event emulator of the paper's eq. (1), [`batch`] the time-ordered event batches,
//! [`depth`] the depth sensor, [`suite`] all of it stepped along a simulation, [`config`] the
//! `[sensors]` table. Publishing belongs to the shells.

pub mod batch;
pub mod config;
pub mod depth;
pub mod dvs;
pub mod model;
pub mod rate;
pub mod render;
pub mod ring;
pub mod scene;
pub mod suite;
pub mod texture;

#[cfg(test)]
mod tests;

pub use config::{CameraPreset, CameraSpec, DvsCameraConfig, DvsPreset, DvsSpec, SensorsConfig};
pub use depth::{DepthCamera, DepthConfig};
pub use dvs::{DvsConfig, DvsEmulator, RawEvent};
pub use model::{CameraModel, Intrinsics};
pub use render::{Changed, Frame, Renderer};
pub use scene::Scene;
pub use suite::{SensorError, SensorOutputs, SensorSuite, gate_bbox_px};
