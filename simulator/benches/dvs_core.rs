//! The DVS core alone: ns per pixel visit and ns per event (batching included).
//!
//! - `visit`: realistic preset, 1280×720, a 320×240 region whose log intensity changes
//!   slightly at every 1 ms sample (low-passed, it rarely fires); the renderer's spans are
//!   the region's rows. Figure: time per visited pixel. The `35-px spans` row visits two
//!   35-pixel spans per region row instead, at positions that move from row to row (the two
//!   edges of a ring, as in the `cameras` bench at 346×260): the per-span costs.
//! - `events`: a vertical dark→bright edge of ln contrast 2 sweeping across the 1280×720
//!   array at 1 px per 1 ms sample, spans of 4 px per row around it; every sample is also
//!   drained into 1 ms batches. Clean preset (10 events per crossed pixel) and realistic
//!   (refractory: fewer). Figure: time per event, DVS + batcher.
//! - `batch`: the batcher alone under the load of the `cameras` bench's hover rows: ~2900
//!   events every 2 ms (346×260) and ~41 700 every 2.2 ms (1280×720), in pixel order with
//!   scattered times, drained into 1 ms batches. Figure: time per event.
//!
//! Run: `cargo bench -p neuronav-sim --bench dvs_core` (prints the figures, then criterion's).

#![allow(clippy::print_stdout)]

use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use neuronav_sim::camera::batch::{EventBatcher, EventBatches};
use neuronav_sim::camera::span::Span;
use neuronav_sim::camera::{Changed, DvsConfig, DvsEmulator, Frame, RawEvent};

/// CPU time this thread has run, ns (Linux scheduler statistics), else wall time: on a
/// shared machine wall time includes waiting for a core.
fn cpu_ns() -> f64 {
    static START: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|t| t.split_whitespace().next()?.parse::<f64>().ok())
        .unwrap_or_else(|| START.get_or_init(Instant::now).elapsed().as_nanos() as f64)
}

const W: u32 = 1280;
const H: u32 = 720;

/// The region of the `visit` case: x 480..800, y 240..480.
const RX: (u32, u32) = (480, 800);
const RY: (u32, u32) = (240, 480);

/// Background log intensity with some texture, dark to bright (the low-pass gain varies).
fn background() -> Vec<f32> {
    (0..W * H).map(|i| -3.5 + 3.5 * (((i % W) * 7 + (i / W) * 13) % 97) as f32 / 97.0).collect()
}

/// Region variants cycled through, one per sample (precomputed: making frames costs more
/// than the DVS does).
const VARIANTS: usize = 4;

/// A state that changes the region slightly every sample.
struct Visit {
    dvs: DvsEmulator,
    frames: Vec<Frame>,
    spans: Vec<Span>,
    t_us: u64,
    out: Vec<RawEvent>,
}

impl Visit {
    /// `short`: instead of whole region rows, two 35-pixel spans per row at a position that
    /// moves from row to row (like the two edges of a ring), as in the `cameras` bench.
    fn new(cfg: DvsConfig, short: bool) -> Self {
        let base = background();
        let spans: Vec<Span> = (RY.0..RY.1)
            .flat_map(|y| {
                let row = y * W;
                if short {
                    let a = RX.0 + (y * 37) % 100;
                    let b = RX.1 - 35 - (y * 53) % 100;
                    vec![Span::new(row + a, row + a + 35), Span::new(row + b, row + b + 35)]
                } else {
                    vec![Span::new(row + RX.0, row + RX.1)]
                }
            })
            .collect();
        let frames: Vec<Frame> = (0..VARIANTS)
            .map(|k| {
                let mut log_i = base.clone();
                for i in spans.iter().flat_map(|s| s.range()) {
                    log_i[i] += 0.03 * (1.7 * k as f32 + (i % 31) as f32).sin();
                }
                Frame::from_log(W, H, log_i)
            })
            .collect();
        let mut dvs = DvsEmulator::new(cfg, W, H, 1);
        let mut out = Vec::new();
        dvs.process(0, &frames[0], Changed::All, &mut out);
        let mut v = Visit { dvs, frames, spans, t_us: 0, out };
        for _ in 0..50 {
            v.step(); // warm-up: the low-pass state reaches its steady wobble
        }
        v
    }

    fn step(&mut self) {
        self.t_us += 1000;
        let frame = &self.frames[(self.t_us / 1000) as usize % VARIANTS];
        self.out.clear();
        self.dvs.process(self.t_us, frame, Changed::Spans(&self.spans), &mut self.out);
    }

    fn time(&mut self, samples: u32) -> (f64, u64, u64) {
        let (px0, ev0) = (self.dvs.stats().pixels_processed, self.dvs.stats().signal_events);
        let t0 = cpu_ns();
        for _ in 0..samples {
            self.step();
        }
        let ns = cpu_ns() - t0;
        let st = self.dvs.stats();
        (ns, st.pixels_processed - px0, st.signal_events - ev0)
    }
}

/// A moving edge feeding the DVS and the batcher.
struct Edge {
    dvs: DvsEmulator,
    batcher: EventBatcher,
    frame: Frame,
    spans: Vec<Span>,
    t_us: u64,
    edge_px: u32,
    batches: EventBatches,
}

const DARK: f32 = -2.5;
const CONTRAST: f32 = 2.05;

impl Edge {
    fn new(cfg: DvsConfig) -> Self {
        let frame = Frame::from_log(W, H, vec![DARK; (W * H) as usize]);
        let mut dvs = DvsEmulator::new(cfg, W, H, 1);
        let mut out = Vec::new();
        dvs.process(0, &frame, Changed::All, &mut out);
        let batcher = EventBatcher::new(W as u16, H as u16, 1000, 0);
        Edge { dvs, batcher, frame, spans: Vec::new(), t_us: 0, edge_px: 0, batches: Vec::new() }
    }

    /// Moves the edge by one pixel (the pixel it leaves turns bright) and samples.
    fn step(&mut self) -> u64 {
        if self.edge_px + 2 >= W {
            // Start over on the other polarity's side: reset the whole image to dark.
            self.frame.log_i.fill(DARK);
            self.edge_px = 0;
            return self.sample(Changed::All);
        }
        let x = self.edge_px;
        self.spans.clear();
        for y in 0..H {
            self.frame.log_i[(y * W + x) as usize] = DARK + CONTRAST;
            let lo = x.saturating_sub(1);
            self.spans.push(Span::new(y * W + lo, y * W + x + 3));
        }
        self.edge_px += 1;
        let spans = std::mem::take(&mut self.spans);
        let n = self.sample(Changed::Spans(&spans));
        self.spans = spans;
        n
    }

    fn sample(&mut self, changed: Changed<'_>) -> u64 {
        self.t_us += 1000;
        self.batcher.recycle(&mut self.batches);
        self.dvs.process(self.t_us, &self.frame, changed, self.batcher.pending_mut());
        self.batcher.drain_complete(self.t_us, &mut self.batches);
        self.batches.iter().map(|b| b.1.len() as u64).sum()
    }

    fn time(&mut self, samples: u32) -> (f64, u64, u64) {
        let px0 = self.dvs.stats().pixels_processed;
        let t0 = cpu_ns();
        let mut events = 0;
        for _ in 0..samples {
            events += self.step();
        }
        (cpu_ns() - t0, events, self.dvs.stats().pixels_processed - px0)
    }
}

fn figures() {
    // `DVS_CORE_ONLY="visit realistic"` (say) runs only the rows whose name contains it.
    let only = std::env::var("DVS_CORE_ONLY").unwrap_or_default();
    let constant = DvsConfig { lowpass_intensity_dependent: false, ..DvsConfig::realistic() };
    for (name, cfg, short) in [
        ("lp-const", constant, false),
        ("realistic", DvsConfig::realistic(), false),
        ("clean", DvsConfig::clean(), false),
        ("realistic, 35-px spans", DvsConfig::realistic(), true),
    ] {
        if !format!("visit {name}").contains(only.as_str()) {
            continue;
        }
        let mut v = Visit::new(cfg, short);
        // Best of 3: the machine is shared.
        // Enough samples that the scheduler's CPU-time granularity (a few ms here) is < 1 %.
        const SAMPLES: u32 = 4000;
        let (ns, px, ev) = (0..3).map(|_| v.time(SAMPLES)).min_by(|a, b| a.0.total_cmp(&b.0)).expect("runs");
        println!(
            "\nvisit  {name:<9} 1280x720, {} px/sample: {:.2} ns per pixel visit ({:.1} µs per sample, {} events)",
            px / SAMPLES as u64,
            ns / px as f64,
            ns / SAMPLES as f64 / 1e3,
            ev
        );
    }
    for (name, cfg) in [("clean", DvsConfig::clean()), ("realistic", DvsConfig::realistic())] {
        if !format!("events {name}").contains(only.as_str()) {
            continue;
        }
        let mut e = Edge::new(cfg);
        e.time(50);
        let (ns, events, px) = (0..3).map(|_| e.time(1000)).min_by(|a, b| a.0.total_cmp(&b.0)).expect("runs");
        println!(
            "events {name:<9} moving edge: {:.2} ns per event incl. batching ({:.0} events/sample, {:.0} px/sample)",
            ns / events as f64,
            events as f64 / 1000.0,
            px as f64 / 1000.0
        );
    }
    if "batch".contains(only.as_str()) || only.is_empty() {
        // As the `cameras` bench's hover at 346×260 and at 1280×720 drives it.
        for (name, load) in [("346x260", BatcherLoad::DAVIS346), ("1280x720", BatcherLoad::HD1280)] {
            let samples = 32_000_000 / load.per_sample;
            let (ns, events) =
                (0..3).map(|_| batcher(load, samples)).min_by(|a, b| a.0.total_cmp(&b.0)).expect("runs");
            println!(
                "batch  {name:<9} {:.1} ms samples, 1 ms batches: {:.2} ns per event ({:.0} events/sample)",
                load.dt_us as f64 * 1e-3,
                ns / events as f64,
                events as f64 / samples as f64
            );
        }
    }
    println!();
}

/// What a sample brings the batcher: `per_sample` events spread over its interval of `dt_us`
/// in pixel (not time) order, on a `width`-pixel-wide sensor.
#[derive(Debug, Clone, Copy)]
struct BatcherLoad {
    per_sample: u64,
    dt_us: u64,
    width: u16,
    height: u16,
}

impl BatcherLoad {
    /// The `cameras` bench's davis346 hover: ~2900 events every 2 ms (at most 2.5 ms).
    const DAVIS346: BatcherLoad = BatcherLoad { per_sample: 2900, dt_us: 2000, width: 346, height: 260 };
    /// Its hd1280 hover: 18.8 M events/s at 451 samples/s.
    const HD1280: BatcherLoad = BatcherLoad { per_sample: 41_700, dt_us: 2217, width: 1280, height: 720 };
}

/// The batcher alone: a sample every `dt_us` brings its events, then the complete batches
/// (1 ms) are drained, so each drain completes two or three and later events stay pending.
/// Returns (CPU ns, events).
fn batcher(load: BatcherLoad, samples: u64) -> (f64, u64) {
    let BatcherLoad { per_sample, dt_us, width, height } = load;
    let mut b = EventBatcher::new(width, height, 1000, 0);
    let mut out: EventBatches = Vec::new();
    let mut events = 0;
    // One sample's pattern, shifted in time per sample (the copy stands for the emulator's
    // pushes and is timed with the rest).
    let raw: Vec<RawEvent> = (0..per_sample)
        .map(|j| RawEvent {
            t_us: (j * 2_654_435_761) % dt_us,
            x: (j % width as u64) as u16,
            y: (j / width as u64 % height as u64) as u16,
            on: j % 3 == 0,
        })
        .collect();
    let c0 = cpu_ns();
    for k in 0..samples {
        let t0 = k * dt_us + 700;
        b.pending_mut().extend(raw.iter().map(|e| RawEvent { t_us: e.t_us + t0, ..*e }));
        b.drain_complete(t0 + dt_us, &mut out);
        events += out.iter().map(|o| o.1.len() as u64).sum::<u64>();
        b.recycle(&mut out);
    }
    let ns = cpu_ns() - c0;
    (ns, events)
}

fn bench(c: &mut Criterion) {
    // `cargo bench` passes `--bench`; `cargo test --benches` runs the criterion cases once.
    if std::env::args().any(|a| a == "--bench") {
        figures();
    }
    let mut v = Visit::new(DvsConfig::realistic(), false);
    c.bench_function("dvs visit 76.8k px (realistic, 1280x720)", |b| b.iter(|| v.step()));
    let mut e = Edge::new(DvsConfig::clean());
    c.bench_function("dvs edge sample + batch (clean, 1280x720)", |b| b.iter(|| e.step()));
}

criterion_group!(benches, bench);
criterion_main!(benches);
