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
//! 320×240 at 30 Hz) on a 2-core x86-64 VM (AMD EPYC with AVX-512). `RTF` is simulated seconds
//! per second of this thread's CPU time, the range of three runs of the portable build (baseline
//! x86-64, its hot loops dispatched to AVX-512 or AVX2 at run time, see [`simd`]), alternated
//! with three runs of the previous version of this module (spans, no dispatch) on the same
//! machine; the event counts of every row are identical in both:
//!
//! | preset   | motion    | RTF          | previous version | events / sim s | renders / s |
//! |----------|-----------|--------------|------------------|----------------|-------------|
//! | davis346 | hover     | 10.4×        | 6.8–7.6×         | 1.43 M         | 487         |
//! | vga640   | hover     | 2.4–2.6×     | 1.6×             | 5.11 M         | 901         |
//! | hd1280   | hover     | 0.43–0.49×   | 0.26–0.30×       | 19.0 M         | 1802        |
//! | davis346 | fwd 1 m/s | 2.1×         | 1.1×             | 3.25 M         | 580         |
//! | vga640   | fwd 1 m/s | 0.35×        | 0.19×            | 12.2 M         | 1075        |
//! | hd1280   | fwd 1 m/s | 0.05–0.06×   | 0.03×            | 41.1 M         | 2150        |
//!
//! (Before the span rewrite the hover rows ran at 1.0–1.2×, 0.25–0.30× and 0.04–0.05×.) A
//! `-C target-cpu=native` build adds little now (with the dispatch alone: ~+10 % at 346×260,
//! nothing measurable at 1280×720). The targets of ≥ 20× at
//! 346×260 and ≥ 1× at 1280×720 are not met. The work is spans of pixels end to end:
//! [`render`] builds per-row candidate spans from the projected ring (1.14× the pixels the
//! ring covers), casts them in a vectorised f32 loop (~4–5 ns per ray) and reports as changed
//! only the pixels a gate covers; the DVS visits the changed and the still-settling pixels in a
//! vectorised pass (~1.3 ns per visit in cache, ~4 ns in the full pipeline) and handles only
//! the crossing pixels in scalar code (~12 ns per event); the batcher sorts ~4 ns per event;
//! [`background`] costs ~5 ns per textured pixel. What is left is the amount of work, not its
//! overhead. At 1280×720 every one of the ~65 000 ring pixels is re-cast and re-visited at
//! each of the 1802 samples per second that 1 px of image motion per sample needs (the tube's
//! shading moves with it), and about 40 % of the DVS visits are the wake of pixels the gate
//! has just left, still settling (see [`dvs`]). Rendering less often does not close the gap on
//! its own: with `max_px_per_step = 4` (`CAMERAS_BENCH_PX_STEP=4`, events no longer
//! gap-free) the previous version ran 1.7× faster at 346×260 (the 200 Hz floor) and 2.5× at
//! 1280×720. Meeting the targets needs less work per sample and per pixel: timing the
//! silhouette's crossings within a sample so that samples can be further apart, and parking
//! settling pixels. The micro-benchmarks `render_core`, `dvs_core` and `background_core`
//! print the per-item figures.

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
