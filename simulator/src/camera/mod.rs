//! The vehicle's cameras: a DVS event camera and a depth camera over a ray-traced scene.
//!
//! Pure cores only (time is an argument; no I/O, no clock, no async): [`model`] is the pinhole
//! geometry and mount, [`scene`] what is seen, [`render`] the gates' ray caster over the
//! cached [`background`] (floor and walls, with [`texture`]; [`ring`] is the exact ray–torus
//! intersection, [`shade`] the tube's shading), [`span`] the runs of pixels a render changed,
//! [`rate`] how often to render, [`dvs`] the event emulator of the paper's eq. (1), [`batch`]
//! the time-ordered event batches, [`depth`] the depth sensor, [`bbox`] the gate boxes of the
//! ground truth, [`suite`] all of it stepped along a simulation, [`config`] the `[sensors]`
//! table. Publishing belongs to the shells.
//!
//! # Performance
//!
//! `cargo bench -p neuronav-sim --bench cameras` (one core; 1 s simulated per hover row, 0.2 s
//! per forward-flight row; gate 2 m ahead sliding at 4 m/s; realistic DVS preset; depth camera
//! 320×240 at 30 Hz) on a 2-core x86-64 VM (AMD EPYC with AVX-512), portable build with the
//! hot loops dispatched at run time ([`simd`]). `RTF` is simulated seconds per second of this
//! thread's CPU time. The figures are paired runs: this version and the previous one (the
//! background cache's tolerance at 0.02 px instead of 0.05, [`render::bg_cache`]) at the same
//! time, one per core, swapping cores, six pairs per hover row and four per forward row
//! (the range, then the median):
//!
//! | preset   | motion    | RTF                 | previous            | events / sim s | renders / s |
//! |----------|-----------|---------------------|---------------------|----------------|-------------|
//! | davis346 | hover     | 11.4–11.9× (11.4×)  | 10.7–11.4× (10.9×)  | 1.50 M         | 400         |
//! | vga640   | hover     | 3.7–4.1× (3.9×)     | 3.6–3.8× (3.7×)     | 5.12 M         | 400         |
//! | hd1280   | hover     | 0.90–0.99× (0.91×)  | 0.79–0.89× (0.83×)  | 18.8 M         | 451         |
//! | davis346 | fwd 1 m/s | 2.3–2.4×            | 2.0–2.3×            | 3.38 M         | 495         |
//! | vga640   | fwd 1 m/s | 0.56–0.66×          | 0.55–0.61×          | 12.3 M         | 510         |
//! | hd1280   | fwd 1 m/s | 0.13–0.14×          | 0.13–0.14×          | 41.0 M         | 670         |
//!
//! The machine is shared and has slow phases: run one after the other rather than paired,
//! the same builds ranged over 7.6–10.9× (davis346 hover) and 0.62–0.92× (hd1280 hover)
//! within a few minutes. Rechecked with the current position controller (the hover sinks by
//! ~3 mm/s instead of 5–6, so fewer background rows are re-rendered): paired against the
//! version before it, new/old 1.01 at 1280×720 hover (0.98–1.23, 10 pairs) and 1.01 at
//! 346×260 hover (1.00–1.10, 6 pairs); over those runs and three alone, hd1280 hover gave
//! 0.84–1.12× (median 0.95×, 13 runs) and davis346 hover 7.8–12.0× (median 11.2×, 6 runs).
//! So ≥ 1× at 1280×720 is reached in some runs but not at the median, and ≥ 20× at 346×260
//! is not met. A later recheck in a slow phase of the machine, paired against the build
//! before it (the same event counts), gave hd1280 hover 0.75–0.83× and
//! davis346 hover 8.6–9.3× (five runs of this build; the previous one, run in between,
//! gave 0.80–0.81× and 8.9×).
//! How the renders are spaced and what that costs in event fidelity:
//! - A gate's silhouette is timed within a sample ([`render::edge_timing`]), so renders may be
//!   up to 4 px of gate motion apart, but no more than 0.1 of the tube's apparent width,
//!   because the shading across the tube is interpolated linearly ([`rate`]). At 1280×720
//!   (tube 45 px) that is 4 px per sample, with per-pixel mean event times within 53 µs
//!   (median) / 181 µs (p90) of a stream sampled every 0.1 px; at 346×260 the 12 px tube
//!   allows only 1.2 px, so the tube sets the render rate there.
//! - The background cache is kept row by row ([`render::bg_cache`]): a row is re-rendered
//!   once the camera has moved it by 0.05 px. In the hover (the velocity hold still
//!   settling, sinking by ~3 mm/s) that is the floor below the camera now and then and,
//!   every ~100 ms, every row whose nearest surface is the far wall: at 1280×720 5 300 rows
//!   per second, and the DVS visits 120 k pixels per sample. (With the earlier position
//!   controller the hover sank by 5–6 mm/s: 9 900 rows per second and 132 k visits, and
//!   24 300 and 167 k at a 0.02 px tolerance.)
//!   In slow motion the background's events are late by at most that tolerance of motion,
//!   well under what sampling at 1 px of motion does to a fast-moving background (measured,
//!   [`render::bg_cache`]).
//! - Refractory-held crossings come out when the dead time ends, not at the next sample
//!   ([`dvs`]), so event counts hardly depend on the render rate.
//!
//! The work is spans of pixels end to end: [`render`] builds per-row candidate spans from the
//! projected ring (1.14× the pixels the ring covers), casts them in a vectorised f32 loop
//! (~4–5 ns per ray) and reports as changed only the pixels a gate covers; the DVS visits the
//! changed and the still-settling pixels in a vectorised pass (~1.5 ns per visit in cache, ~4 ns
//! in the pipeline) and handles only the crossing pixels in scalar code (~12 ns per event on a
//! clean edge, ~30 ns with the realistic preset's refractory period); the batcher sorts ~4–7 ns
//! per event; [`background`] costs ~5 ns per textured pixel. Profile at 1280×720 hover with
//! the previous tolerance (`perf`, by source line): DVS 45 % (the event pass and refractory
//! hold 18 %, the vectorised kernel and gain 20 %), hit loop 15 % (of which 10 % the write-back of the hits
//! over the cached background, where the frame's and the cache's rows are first touched),
//! batcher 9 % (mostly its scatter), background rows 9 %, edge timing 7 %.
//! What is left is the amount of work per sample and per event, not overhead: ~74 000 ring
//! pixels re-cast and re-visited at each of 451 samples per second (the tube's shading moves
//! with it), and 18.8 M events per second. Tried and dropped: parking settling pixels in the
//! DVS until their input changes (exact up to rounding, but at 4 px per sample the wake is
//! small: −3 to −7 % visits, no measurable gain). The events are the largest item: at
//! 1280×720 hover ~34 000 pixels fire per sample with 1.22 events each (75 % exactly one; 21 %
//! of the events are held to the end of a dead time), so an event pays nearly the whole
//! per-pixel cost of the event pass, ~18 ns, about a third of the run time. Also tried and
//! dropped there, each within the noise or slower: one reciprocal per firing pixel instead
//! of a division per crossing, last-event times as 4-byte offsets from a moving epoch (it
//! needs a second path for sample gaps over 2³¹ µs), a two-digit radix sort in the batcher
//! ([`batch`]), and `codegen-units = 1`. The micro-benchmarks `render_core`, `dvs_core` and
//! `background_core` print the per-item figures.

pub mod background;
pub mod batch;
pub mod bbox;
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

pub use bbox::gate_bbox_px;
pub use config::{CameraPreset, CameraSpec, DvsCameraConfig, DvsPreset, DvsSpec, SensorsConfig};
pub use depth::{DepthCamera, DepthConfig};
pub use dvs::{DvsConfig, DvsEmulator, RawEvent};
pub use model::{CameraModel, Intrinsics};
pub use render::{Changed, Frame, Renderer};
pub use scene::Scene;
pub use suite::{SensorError, SensorOutputs, SensorSuite};
