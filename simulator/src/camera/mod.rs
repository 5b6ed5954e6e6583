//! The vehicle's cameras: a DVS event camera and a depth camera over a ray-traced scene.
//!
//! Pure cores only (time is an argument; no I/O, no clock, no async): [`model`] is the pinhole
//! geometry and mount, [`scene`] what is seen, [`render`] the ray caster (with [`ring`] for
//! the gates and [`texture`] for the floor and walls), [`rate`] how often to render, [`dvs`]
//! the event emulator of the paper's eq. (1), [`batch`] the time-ordered event batches,
//! [`depth`] the depth sensor, [`suite`] all of it stepped along a simulation, [`config`] the
//! `[sensors]` table. Publishing belongs to the shells.
//!
//! # Performance
//!
//! `cargo bench -p neuronav-sim --bench cameras` (one core, 1 s simulated per hover row,
//! 0.2 s per forward-flight row; gate 2 m ahead sliding at 4 m/s; realistic DVS preset; depth
//! camera 320×240 at 30 Hz). Median of three runs on a 2-core x86-64 VM that was busy with
//! another build at the time (an idle machine gave about 10 % more, e.g. 1.12× at 346×260):
//!
//! | preset   | motion    | real-time factor | events / simulated s | renders / s |
//! |----------|-----------|------------------|----------------------|-------------|
//! | davis346 | hover     | 1.02×            | 1.50 M               | 1000        |
//! | vga640   | hover     | 0.25×            | 5.14 M               | 1000        |
//! | hd1280   | hover     | 0.04×            | 18.9 M               | 2000        |
//! | davis346 | fwd 1 m/s | 0.09×            | 3.36 M               | 1000        |
//! | vga640   | fwd 1 m/s | 0.02×            | 12.2 M               | 2000        |
//! | hd1280   | fwd 1 m/s | 0.004×           | 41.1 M               | 3000        |
//!
//! The targets of ≥ 20× at 346×260 and ≥ 1× at 1280×720 are not met. Where the time goes at
//! 346×260 hover (perf): the ring's ~11 000 candidate rays per render (~30 ns each in
//! [`ring`]) about a third, the DVS update of the ~10 000 pixels the ring touches per render
//! plus the events about a third, background and depth re-renders (hover jitter exceeds
//! `bg_tolerance_px`) and candidate stamping the rest. `render.sample_at_batch_end = true`
//! (the default) doubles the render rate at 346×260 (1000/s instead of the 487/s the image
//! motion needs): with `CAMERAS_BENCH_LAZY=1` the same row runs at 1.37×.

pub mod background;
pub mod batch;
pub mod config;
pub mod depth;
pub mod dvs;
pub mod model;
pub mod rate;
pub mod render;
pub mod ring;
pub mod scene;
pub mod shade;
pub mod span;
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
