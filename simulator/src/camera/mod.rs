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
//! 320×240 at 30 Hz) on a 2-core x86-64 VM (AMD EPYC with AVX-512), portable build with the
//! hot loops dispatched at run time ([`simd`]). `RTF` is simulated seconds per second of this
//! thread's CPU time, the range of three runs (six for hd1280 hover) alternated with as many of
//! the previous version (every render ≤ 1 px of any image motion apart, the background
//! re-rendered whole) on the same machine:
//!
//! | preset   | motion    | RTF        | previous   | events / sim s (previous) | renders / s (previous) |
//! |----------|-----------|------------|------------|---------------------------|------------------------|
//! | davis346 | hover     | 10.4–10.9× | 9.6–10.4×  | 1.50 M (1.43 M)           | 400 (487)              |
//! | vga640   | hover     | 3.4–3.9×   | 2.3–2.5×   | 5.13 M (5.11 M)           | 400 (901)              |
//! | hd1280   | hover     | 0.66–0.93× | 0.40–0.48× | 18.8 M (19.0 M)           | 451 (1802)             |
//! | davis346 | fwd 1 m/s | 2.2–2.3×   | 2.1–2.2×   | 3.39 M (3.25 M)           | 495 (580)              |
//! | vga640   | fwd 1 m/s | 0.68–0.70× | 0.34–0.37× | 12.3 M (12.2 M)           | 510 (1075)             |
//! | hd1280   | fwd 1 m/s | 0.14–0.15× | 0.05–0.06× | 41.0 M (41.1 M)           | 670 (2150)             |
//!
//! The targets of ≥ 20× at 346×260 and ≥ 1× at 1280×720 are not met (the median of the six
//! hd1280 hover runs is 0.87×). What changed from the previous version:
//! - A gate's silhouette is timed within a sample ([`render::edge_timing`]), so renders may be
//!   up to 4 px of gate motion apart instead of 1 px, but no more than 0.1 of the tube's
//!   apparent width, because the shading across the tube is still interpolated linearly
//!   ([`rate`]). At 1280×720 (tube 45 px) that is 4× fewer renders with event times about as
//!   good as before (per-pixel mean event time within 62 µs median / 338 µs p90 of a stream
//!   sampled every 0.28 px, against 51 / 235 µs at 1 px per sample); at 346×260 the 12 px tube
//!   allows only 1.2 px, so the render rate barely drops there. (Since then each swept
//!   pixel's ramp is centred on its crossing, at no cost in speed: 53 / 181 µs at 4 px against
//!   a stream sampled every 0.1 px, [`rate`].)
//! - The background cache is kept row by row ([`render::bg_cache`]): the hover's slow
//!   vertical drift (the velocity hold still settling, 5–6 mm/s) re-renders the floor below
//!   the camera more often than the far wall and the ceiling (at 1280×720, 25 000 rows per
//!   second instead of 52 whole images).
//! - Refractory-held crossings come out when the dead time ends, not at the next sample
//!   ([`dvs`]), so event counts hardly depend on the render rate (hence the small changes
//!   in the events column).
//!
//! The work is spans of pixels end to end: [`render`] builds per-row candidate spans from the
//! projected ring (1.14× the pixels the ring covers), casts them in a vectorised f32 loop
//! (~4–5 ns per ray) and reports as changed only the pixels a gate covers; the DVS visits the
//! changed and the still-settling pixels in a vectorised pass (~1.5 ns per visit in cache, ~4 ns
//! in the pipeline) and handles only the crossing pixels in scalar code (~12 ns per event on a
//! clean edge, ~30 ns with the realistic preset's refractory period); the batcher sorts ~4–7 ns
//! per event; [`background`] costs ~5 ns per textured pixel. Profile at 1280×720 hover now
//! (`perf`): DVS 45 %, hit loop 16 %, background rows 11 %, batcher 8 %, edge timing 7 %.
//! What is left is the amount of work per sample and per event, not overhead: ~74 000 ring
//! pixels re-cast and re-visited at each of 451 samples per second (the tube's shading moves
//! with it), and 18.8 M events per second. Tried and dropped: parking settling pixels in the
//! DVS until their input changes (exact up to rounding, but at 4 px per sample the wake is
//! small: −3 to −7 % visits, no measurable gain). The micro-benchmarks `render_core`,
//! `dvs_core` and `background_core` print the per-item figures.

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
