//! The vehicle's cameras: a DVS event camera and a depth camera over a ray-traced scene.
//!
//! Pure cores only (time is an argument; no I/O, no clock, no async): [`model`] is the pinhole
//! geometry and mount, [`scene`] what is seen, [`render`] the gates' ray caster over the
//! cached [`background`] (floor and walls, with [`texture`]; [`ring`] is the exact ray–torus
//! intersection, [`shade`] the tube's shading), [`span`] the runs of pixels a render changed,
//! [`rate`] how often to render, [`dvs`] the event emulator of the paper's eq. (1), [`batch`]
//! the time-ordered event batches, [`depth`] the depth sensor, [`suite`] all of it stepped
//! along a simulation, [`config`] the `[sensors]` table. Publishing belongs to the shells.
//!
//! # Performance
//!
//! `cargo bench -p neuronav-sim --bench cameras` (one core; 1 s simulated per hover row, 0.2 s
//! per forward-flight row; gate 2 m ahead sliding at 4 m/s; realistic DVS preset; depth camera
//! 320×240 at 30 Hz), on an otherwise idle 2-core x86-64 VM (AMD EPYC). `RTF` is simulated
//! seconds per second of this thread's CPU time, for the default build (baseline x86-64) and for
//! `RUSTFLAGS="-C target-cpu=x86-64-v3"` (AVX2 + FMA; what `target-cpu=native` gives here):
//!
//! | preset   | motion    | RTF    | RTF, x86-64-v3 | before the span rewrite | events / sim s | renders / s |
//! |----------|-----------|--------|----------------|-------------------------|----------------|-------------|
//! | davis346 | hover     | 6.6×   | 9.3×           | 1.0–1.2×                | 1.43 M         | 487         |
//! | vga640   | hover     | 1.1×   | 2.2×           | 0.25–0.30×              | 5.11 M         | 901         |
//! | hd1280   | hover     | 0.20×  | 0.39×          | 0.04–0.05×              | 19.0 M         | 1802        |
//! | davis346 | fwd 1 m/s | 0.79×  | 1.8×           | 0.09×                   | 3.25 M         | 580         |
//! | vga640   | fwd 1 m/s | 0.12×  | 0.30×          | 0.02×                   | 12.2 M         | 1075        |
//! | hd1280   | fwd 1 m/s | 0.02×  | 0.04×          | 0.004×                  | 41.1 M         | 2150        |
//!
//! The targets of ≥ 20× at 346×260 and ≥ 1× at 1280×720 are not met. The work is spans of
//! pixels end to end: [`render`] builds per-row candidate spans from the projected ring
//! (1.14× the pixels the ring covers) and casts them in an f32 loop the compiler vectorises
//! (~5–7 ns per ray with AVX2), the DVS visits the union of changed and still-settling spans in a
//! vectorised pass (~1.5 ns per visit in cache, ~6 ns in the full pipeline) and handles only
//! the crossing pixels in scalar code (~15 ns per event), the batcher sorts ~7 ns per event,
//! and [`background`] costs ~5.5 ns per textured pixel. What is left is the amount of work, not
//! its overhead: at 1280×720 every one of the ~74 000 ring pixels is re-cast and re-visited at
//! each of the 1802 samples per second that 1 px of image motion per sample needs (the tube's
//! shading moves with it), which alone is more than a second of one core. Meeting the targets
//! needs less work per sample, e.g. sampling the smooth interior of the tube less often than
//! its silhouette. The micro-benchmarks `render_core`, `dvs_core` and `background_core` print
//! the per-item figures.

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
pub mod simd;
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
