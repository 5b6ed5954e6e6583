//! The DVS pixel array: the paper's eq. (1) applied to rendered log intensity.
//!
//! Each pixel keeps a reference log intensity `L_ref`. Between two render samples the
//! (optionally low-passed) log intensity is taken to move linearly from `L0` to `L1`; every
//! time it crosses `L_ref ± C` an event is emitted at the interpolated time (µs) and `L_ref`
//! moves by `±C`, so one interval can hold several events of a pixel. Where a gate's
//! silhouette swept the pixel, the change happens within the part of the interval the
//! renderer gives it ([`super::render::Frame::ramp_start`]): the interpolation runs over
//! that part (to its end without a low-pass; to the interval's end with one, the low-pass
//! following the new input from the ramp's start). On top of that, each
//! configurable (defaults from v2e, `v2ecore/v2e_args.py`, see [`DvsConfig::realistic`]):
//! - threshold mismatch: `C_on`, `C_off` drawn once per pixel from N(C, σ_C), clipped ≥ 0.01;
//! - refractory period: a crossing within `refractory_us` of the pixel's last event waits,
//!   with `L_ref` put (as in v2e), and is emitted when the dead time ends: at that moment if
//!   it ends within the sample interval, otherwise in the next sample. So how many events a
//!   pixel gives does not depend on how often it is sampled (`cameras` bench: 1.3 % fewer at
//!   1280×720 with 4× fewer samples; 6.7 % fewer before, when a held crossing came out only
//!   at the next sample, at most one per sample);
//! - photoreceptor low-pass: first order, cutoff `lowpass_cutoff_hz`, optionally slowed in
//!   dim light like v2e (`f_eff = f_c·clamp(I, 0.05, 1)` with `I` the linear intensity);
//! - shot noise (ON and OFF with equal probability) and leak events (ON): Poisson processes
//!   per pixel at the configured rates, drawn for the whole array per interval (cost ∝ number
//!   of noise events, not of pixels). Shot noise is up to 25 % rarer in bright pixels (v2e's
//!   intensity factor). They do not move `L_ref`: a leak event is the drift of the reference
//!   and its reset together, a shot-noise event a transient; both respect the refractory period.
//!
//! Events come out in pixel order per sample (noise last); [`super::batch`] orders them by
//! time. This module is not a model of the bias generator, the arbiter's bandwidth limit or
//! hot pixels.
//!
//! This file holds the pixel array's state and the passes of one sample; its submodules are
//! the parameters and presets (`config`), the vectorised per-chunk update (`kernel`) and its
//! low-pass gain (`gain`), the event pass of one pixel (`events`), the work lists' padding
//! and active runs (`work`), and the noise (`noise`).
//!
//! # Work lists
//!
//! A sample visits the pixels the renderer reports changed plus the *active* ones: pixels
//! whose low-pass has not settled or which still have a crossing to report (a refractory
//! pixel; it fires once its dead time is over, as it would if every pixel were visited).
//! Every other pixel is quiescent: its state equals its input and it is below both
//! thresholds, so visiting it changes nothing. Hence processing the spans gives exactly the
//! events of processing the whole array (tested), and visiting a few quiescent pixels more
//! is harmless: each span of the work list is lengthened to whole chunks of 8 pixels, one
//! AVX2 vector (the scalar tail costs more than the extra lanes; 16 visited ~12 % more pixels
//! at 346×260 for no gain). Both lists are normalised [`Span`]s. Per span, a branch-free
//! vectorised pass (`kernel`) updates the state 32 pixels at a time (then 16, 8, and 1 at the
//! array's end) and returns lane masks of the crossing pixels and of the pixels that need a
//! visit at the next sample. A crossing chunk's last-event
//! times (a short sequential read, in cache for the event pass) then hold back the crossings
//! that fall in the dead time until the interval's end — counted as refractory-suppressed,
//! still active — which leaves the scalar event pass (several events per interval,
//! interpolated µs times, refractory) only the pixels that may fire; it runs every 64 queued
//! pixels while their state is in cache. A span's active chunks become active spans, split
//! where more than 32 quiescent pixels separate them and trimmed to their first and last
//! pixel that needs a visit (read off the chunks' lane masks, not by testing the state again
//! pixel by pixel).
//!
//! State is a structure of arrays (`l_ref`, `l_mem`, `c_on`, `c_off` as f32, contiguous, so
//! a span is a few sequential streams); the last event time (i64 µs) is touched only when a
//! pixel fires. f32 is enough for log intensities (rendered as f32, thresholds ~0.2, 1e-7
//! relative rounding); event times and their interpolation stay f64/u64 µs as before. The
//! intensity-dependent low-pass gain is a polynomial (`gain`), not a table lookup.
//!
//! # Performance
//!
//! `cargo bench -p neuronav-sim --bench dvs_core` (one core, 1280×720, thread CPU time, best
//! of 3, on a shared 2-core VM; the first column is the array-of-structs emulator this
//! replaced, the second round 1 (SSE2), the third round 2 (AVX2 build, held-back refractory
//! crossings, 8-pixel padding, no prefetch pass, one-pass batcher)):
//!
//! | per item                                           | AoS      | round 1  | round 2  |
//! |----------------------------------------------------|----------|----------|----------|
//! | pixel visit, realistic (intensity-dependent LP)    | 11.3 ns  | 2.5 ns   | 1.5 ns   |
//! | pixel visit, constant low-pass                     | 6.6 ns   | 0.9 ns   | 0.8 ns   |
//! | pixel visit, clean                                 | 4.3 ns   | 0.85 ns  | 0.8 ns   |
//! | event, clean moving edge, DVS + batcher            | 10–10.6  | 12.8–14  | see below|
//! | event, realistic moving edge (refractory), all in  | 31–34 ns | 32–34 ns | see below|
//!
//! The realistic visit is bound by the gain's two exponentials (~40 of its ~65 vector
//! operations). The micro-benchmark's "events" rows pay for 4-pixel spans padded to 8 and
//! for its state staying in cache; the figures that matter are the `cameras` bench's
//! (davis346 hover, perf share × CPU time per simulated second, shared machine, ±10 %):
//!
//! | per item                        | round 1 code, AVX2 build | round 2                 |
//! |---------------------------------|--------------------------|-------------------------|
//! | pixel visits per render         | 14.8 k                   | 12.7 k (8-px padding)   |
//! | `span` (visits + refractory hold)| ~5.3 ns per visit       | ~5.9 ns per visit       |
//! | `fire`, per emitted event       | ~21 ns                   | ~15 ns                  |
//! | batcher, per emitted event      | ~20 ns                   | ~7 ns                   |
//! | DVS + batcher, per sim. second  | ~99 ms                   | ~70 ms                  |
//!
//! (RTF_cpu 4.8× → 7.4× with the rest of the tree moving too.)
//!
//! Round 3 (AVX-512 machine, dispatched build; two builds of the same tree, before and after,
//! run alternately on a loaded 2-core VM, so ±10 %): active runs are trimmed from the
//! kernel's lane masks instead of re-testing the state pixel by pixel (+10 % RTF at
//! 346×260), and chunks are 32 lanes instead of 16 (+5–10 %). `dvs_core`, best of 2 runs,
//! before → after: realistic visit 1.43 → 1.27 ns, constant low-pass 1.08 → 0.79 ns, clean
//! 1.03 → 0.61 ns, realistic visit in 35-pixel spans (two per row, as in the `cameras`
//! bench; new row) 2.92 → 2.47 ns, event on the clean edge 12.2 → 12.2 ns, on the realistic
//! edge 33.4 → 28.3 ns. `cameras`, RTF_cpu: davis346 hover median 8.6× → 10.1× (best 9.7× →
//! 11.0×), hd1280 hover median 0.27× → 0.32× (best 0.34× → 0.43×). Tried and dropped for
//! no measurable gain: no second crossing test in the event pass, loading a chunk before
//! storing (no run-time alias checks), a branch-free first event per pixel, a branch-free
//! queue push, reading the state of the span two ahead (a software prefetch needs `unsafe`),
//! 16 or 256 queued pixels per event pass, 64-lane chunks. Not tried: interleaving the four
//! f32 state arrays per chunk (reading ahead did not help, so the cache lines are not what
//! a visit waits for). A visit in short spans is still ~2× one in long spans: the kernel's
//! latency per call and the firing branch, not memory; the event pass is the fired pixel's
//! chain of a division and three conversions plus mispredicted loop exits (a two-phase
//! version that first computed every first crossing branch-free was slower and was dropped).
//! The batcher's figures are in [`super::batch`].
//!
//! Parking settling pixels was tried (round 4) and dropped. A pixel whose input stays
//! constant follows a closed form, `x(t) = L + (x₀ − L)·e^{−(t−t₀)/τ(L)}`, and one that
//! cannot reach a threshold before it settles can be left off the active list and caught up
//! when its input next changes (equal to per-sample processing up to rounding: measured
//! state differences ≤ 2.2e-6, the same events). Once renders were ~4 px of gate motion
//! apart, though, that *wake* was small: at 1280×720 hover ~35 k of ~107 k visits per
//! incremental render were active pixels outside the changed spans, of which parking took
//! ~7 k; the saved visits cost about what the per-chunk bit tests added (RTF_cpu at
//! 1280×720 hover 0.65–0.75× with parking, 0.61–0.74× without: within the noise). The
//! earlier estimate of 40 % wake visits had counted the whole-image visits of the
//! background's full renders as active ones.
//!
//! # The low-pass between samples: a known limitation
//!
//! Each sample's low-pass takes the new input from the interval's start (from its ramp's
//! start where a silhouette swept the pixel): the input is held, not ramped. At the render
//! rates the scheduler picks (samples 2–2.5 ms apart for the benchmark's gate, against a
//! time constant of 0.53 ms at full intensity) that makes the realistic preset's events
//! early. Against a stream of the same scene sampled every 0.1 px (the sweep of
//! `camera::tests::edge_timing`, realistic preset without threshold mismatch and noise),
//! the per-pixel mean event time is off by a median / p90 of 574 / 801 µs at 346×260 and
//! 338 / 716 µs at 1280×720, on average 440 and 229 µs early; the clean preset's figures are
//! 70 / 321 and 53 / 181 µs. Two remedies were measured and not adopted:
//! - the filter's exact response to an input ramping from the previous sample's value
//!   (`x₁ = x₀ + α·(u₁ − x₀) − β·(u₁ − u₀)`, `β = α/κ − (1 − α)`), which needs each pixel's
//!   previous input as a fifth state array: medians 142 and 177 µs, but p90 539 and 950 µs
//!   (worse at 1280×720), and the realistic visit 1.45 → 2.2 ns (`dvs_core`);
//! - swept pixels stepping at their ramp's centre, with their events timed on the
//!   exponential approach instead of a straight line: the silhouettes alone improve (346×260,
//!   flat-lit tube: 340 / 742 → 124 / 299 µs), all pixels 574 / 801 → 422 / 743 µs at
//!   346×260 and unchanged at 1280×720, for +12–30 % per realistic visit.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::render::{Changed, Frame};
use super::span::{self, Span};

mod config;
mod events;
mod gain;
mod kernel;
mod noise;
mod work;

pub use config::{DvsConfig, THRESHOLD_MIN};
use events::{EventCounts, Interval, Pixel, events};
use kernel::{Chunk, Flags, LANES, LP_CONST, LP_INTENSITY, LP_OFF, Lowpass, TAIL_LANES};
use work::{ActiveRun, whole_chunks};

/// An event before batching: absolute time, µs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RawEvent {
    pub t_us: u64,
    pub x: u16,
    pub y: u16,
    pub on: bool,
}

/// Event counters since construction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DvsStats {
    pub signal_events: u64,
    pub noise_events: u64,
    pub refractory_suppressed: u64,
    pub pixels_processed: u64,
}

/// Pixels with a crossing collected before their event pass runs: few enough that their
/// state is still in cache (the pass per span would run on a few pixels at a time).
const FIRE_BATCH: usize = 64;

/// Never had an event.
const NEVER: i64 = i64::MIN / 2;

/// The pixel array's state.
#[derive(Debug, Clone)]
pub struct DvsEmulator {
    cfg: DvsConfig,
    width: u32,
    height: u32,
    /// Reference log intensity per pixel (row-major, like the frame).
    l_ref: Vec<f32>,
    /// Last (low-passed) log intensity per pixel.
    l_mem: Vec<f32>,
    /// Per-pixel thresholds, ln units.
    c_on: Vec<f32>,
    c_off: Vec<f32>,
    /// Time of the pixel's last event, µs ([`NEVER`] before the first); touched only by events.
    last_ev_us: Vec<i64>,
    /// Pixels to visit at the next sample whether or not they change (normalised).
    active: Vec<Span>,
    /// This sample's work list: changed ∪ active.
    work: Vec<Span>,
    /// Changed ∪ active before [`whole_chunks`].
    union: Vec<Span>,
    rng: ChaCha8Rng,
    t_last_us: Option<u64>,
    stats: DvsStats,
    fired: Fired,
    /// This interval's noise events, drawn before its signal pass.
    noise: Vec<noise::Candidate>,
}

/// The state arrays of one span (all the same length), borrowed apart from the rest.
struct SpanState<'a> {
    input: &'a [f32],
    ramp_start: &'a [f32],
    l_mem: &'a mut [f32],
    l_ref: &'a [f32],
    c_on: &'a [f32],
    c_off: &'a [f32],
    last_ev_us: &'a [i64],
    /// A pixel whose last event is later than this is in its dead time until the interval's
    /// end (`t1 − refractory`, µs).
    ready_before_us: i64,
    /// Crossings held back by the refractory period in this span.
    held: u64,
    /// Row-major index of the span's first pixel.
    start: u32,
}

/// Pixels with a crossing and their previous `l_mem`, queued for [`DvsEmulator::fire`].
type Fired = Vec<(u32, f32)>;

impl DvsEmulator {
    /// A `width`×`height` array; thresholds are drawn from `seed`.
    pub fn new(cfg: DvsConfig, width: u32, height: u32, seed: u64) -> Self {
        let n = width as usize * height as usize;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut draw = |mean: f64| -> Vec<f32> {
            if cfg.threshold_sigma > 0.0 {
                let d = Normal::new(mean, cfg.threshold_sigma).expect("validated sigma");
                (0..n).map(|_| d.sample(&mut rng).max(THRESHOLD_MIN) as f32).collect()
            } else {
                vec![mean as f32; n]
            }
        };
        let c_on = draw(cfg.threshold_on);
        let c_off = draw(cfg.threshold_off);
        DvsEmulator {
            cfg,
            width,
            height,
            l_ref: vec![0.0; n],
            l_mem: vec![0.0; n],
            c_on,
            c_off,
            last_ev_us: vec![NEVER; n],
            active: Vec::new(),
            work: Vec::new(),
            union: Vec::new(),
            rng,
            t_last_us: None,
            stats: DvsStats::default(),
            fired: Fired::default(),
            noise: Vec::new(),
        }
    }

    pub fn config(&self) -> &DvsConfig {
        &self.cfg
    }

    /// Forgets the last sample: the next [`Self::process`] only initialises the references,
    /// as the first one does (after a gap no interpolation can bridge). Thresholds, the
    /// noise's random stream and the counters stay.
    pub fn restart(&mut self) {
        self.t_last_us = None;
        self.active.clear();
        self.last_ev_us.fill(NEVER);
    }

    pub fn stats(&self) -> DvsStats {
        self.stats
    }

    /// Per-pixel thresholds `(C_on, C_off)` at `(x, y)`.
    pub fn thresholds(&self, x: u32, y: u32) -> (f32, f32) {
        let i = (y * self.width + x) as usize;
        (self.c_on[i], self.c_off[i])
    }

    /// The pixels that will be visited at the next sample even if they do not change.
    #[cfg(test)]
    pub(crate) fn active_spans(&self) -> &[Span] {
        &self.active
    }

    /// The pixel's current (low-passed) log intensity.
    #[cfg(test)]
    pub(crate) fn low_passed(&self, x: u32, y: u32) -> f32 {
        self.l_mem[(y * self.width + x) as usize]
    }

    /// Takes the render sample `frame` at `t_us` and appends the events of the interval since
    /// the previous sample to `out`. The first call only initialises the references.
    /// `changed` says which pixels may differ from the previous sample.
    pub fn process(&mut self, t_us: u64, frame: &Frame, changed: Changed<'_>, out: &mut Vec<RawEvent>) {
        assert_eq!((frame.width, frame.height), (self.width, self.height), "frame size");
        let Some(t0) = self.t_last_us else {
            self.l_ref.copy_from_slice(&frame.log_i);
            self.l_mem.copy_from_slice(&frame.log_i);
            self.t_last_us = Some(t_us);
            return;
        };
        if t_us <= t0 {
            return;
        }
        self.t_last_us = Some(t_us);
        let dt_us = t_us - t0;
        // dt/τ of the low-pass at full intensity.
        let k = (std::f64::consts::TAU * self.cfg.lowpass_cutoff_hz * dt_us as f64 * 1e-6) as f32;
        let lp = Lowpass { k, alpha: 1.0 - (-k).exp() };
        let mode = match (self.cfg.lowpass_cutoff_hz > 0.0, self.cfg.lowpass_intensity_dependent) {
            (false, _) => LP_OFF,
            (true, false) => LP_CONST,
            (true, true) => LP_INTENSITY,
        };
        let iv = Interval {
            t0_us: t0,
            dt_us,
            refractory_us: self.cfg.refractory_us as i64,
            width: self.width,
            inv_width: 1.0 / self.width as f64,
            dt_f64: dt_us as f64,
            lp_off: mode == LP_OFF,
        };
        let n = self.l_ref.len() as u32;
        let mut work = std::mem::take(&mut self.work);
        match changed {
            Changed::All => {
                work.clear();
                work.push(Span::new(0, n));
            }
            Changed::Spans(spans) => {
                debug_assert!(span::is_normalized(spans) && spans.last().is_none_or(|s| s.end <= n));
                span::union_into(spans, &self.active, &mut self.union);
                whole_chunks(&self.union, n, &mut work);
            }
        }
        self.active.clear();
        let ready_before_us = t_us as i64 - iv.refractory_us;
        self.draw_noise(t0, dt_us, frame);
        let signal_from = out.len();
        visit_work_simd(self, &work, mode, lp, ready_before_us, frame, &iv, out);
        self.stats.pixels_processed += span::pixel_count(&work) as u64;
        self.work = work;
        self.admit_noise(signal_from, out);
    }

    /// Processes the pixels of `s`: state update, events, and `s`'s share of the active list.
    #[inline(always)]
    fn span<const MODE: u8>(&mut self, s: Span, lp: Lowpass, ready_before_us: i64, frame: &Frame) {
        let r = s.range();
        let mut st = SpanState {
            input: &frame.log_i[r.clone()],
            ramp_start: &frame.ramp_start[r.clone()],
            l_mem: &mut self.l_mem[r.clone()],
            l_ref: &self.l_ref[r.clone()],
            c_on: &self.c_on[r.clone()],
            c_off: &self.c_off[r.clone()],
            last_ev_us: &self.last_ev_us[r],
            ready_before_us,
            held: 0,
            start: s.start,
        };
        let len = st.input.len();
        let mut run = ActiveRun::default();
        let active = &mut self.active;
        let mut base = 0;
        while base + LANES <= len {
            let f = chunk::<MODE, LANES>(&mut st, base, lp, &mut self.fired);
            run.add(base, LANES, f, st.start, active);
            base += LANES;
        }
        if base + LANES / 2 <= len {
            let f = chunk::<MODE, { LANES / 2 }>(&mut st, base, lp, &mut self.fired);
            run.add(base, LANES / 2, f, st.start, active);
            base += LANES / 2;
        }
        while base + TAIL_LANES <= len {
            let f = chunk::<MODE, TAIL_LANES>(&mut st, base, lp, &mut self.fired);
            run.add(base, TAIL_LANES, f, st.start, active);
            base += TAIL_LANES;
        }
        while base < len {
            let f = chunk::<MODE, 1>(&mut st, base, lp, &mut self.fired);
            run.add(base, 1, f, st.start, active);
            base += 1;
        }
        run.flush(st.start, active);
        self.stats.refractory_suppressed += st.held;
    }

    /// The event pass over the pixels the spans flagged since the last one, in pixel order.
    /// Their state was read by the span pass a moment ago (their last-event times included,
    /// see [`chunk`]), so it is in cache.
    #[inline(always)]
    fn fire(&mut self, iv: &Interval, frame: &Frame, out: &mut Vec<RawEvent>) {
        let mut counts = EventCounts::default();
        for &(i, x0) in &self.fired {
            let i = i as usize;
            let ramp = (frame.ramp_start[i], if iv.lp_off { frame.ramp_end[i] } else { 1.0 });
            let px = Pixel {
                l_mem: self.l_mem[i],
                l_ref: &mut self.l_ref[i],
                c_on: self.c_on[i],
                c_off: self.c_off[i],
                last_ev_us: &mut self.last_ev_us[i],
            };
            events(px, i as u32, x0, ramp, iv, &mut counts, out);
        }
        self.stats.signal_events += counts.signal;
        self.stats.refractory_suppressed += counts.suppressed;
        self.fired.clear();
    }
}

super::simd::dispatch! {
    /// [`visit_work_body`], vectorised for this CPU ([`super::simd`]).
    #[allow(clippy::too_many_arguments)]
    fn visit_work_simd(
        dvs: &mut DvsEmulator,
        work: &[Span],
        mode: u8,
        lp: Lowpass,
        ready_before_us: i64,
        frame: &Frame,
        iv: &Interval,
        out: &mut Vec<RawEvent>,
    ) => visit_work_body
}

/// The span and event passes of one sample over the work list.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn visit_work_body(
    dvs: &mut DvsEmulator,
    work: &[Span],
    mode: u8,
    lp: Lowpass,
    ready_before_us: i64,
    frame: &Frame,
    iv: &Interval,
    out: &mut Vec<RawEvent>,
) {
    for &s in work {
        match mode {
            LP_OFF => dvs.span::<LP_OFF>(s, lp, ready_before_us, frame),
            LP_CONST => dvs.span::<LP_CONST>(s, lp, ready_before_us, frame),
            _ => dvs.span::<LP_INTENSITY>(s, lp, ready_before_us, frame),
        }
        if dvs.fired.len() >= FIRE_BATCH {
            dvs.fire(iv, frame, out);
        }
    }
    dvs.fire(iv, frame, out);
}

/// Updates the `N` pixels of the span from `base` and queues the chunk's crossing pixels for
/// the event pass; returns the chunk's flags (`unsettled` also set if a pixel crosses).
#[inline(always)]
fn chunk<const MODE: u8, const N: usize>(
    st: &mut SpanState<'_>,
    base: usize,
    lp: Lowpass,
    fired: &mut Fired,
) -> Flags {
    let c = base..base + N;
    let ch = Chunk::<N> {
        input: st.input[c.clone()].try_into().expect("chunk"),
        ramp_start: st.ramp_start[c.clone()].try_into().expect("chunk"),
        l_mem: (&mut st.l_mem[c.clone()]).try_into().expect("chunk"),
        l_ref: st.l_ref[c.clone()].try_into().expect("chunk"),
        c_on: st.c_on[c.clone()].try_into().expect("chunk"),
        c_off: st.c_off[c].try_into().expect("chunk"),
    };
    let mut old = [0.0f32; N];
    let flags = kernel::update::<MODE, N>(lp, ch, &mut old);
    let mut fire = flags.fire;
    if fire == 0 {
        return flags;
    }
    // Crossings in the dead time until the interval's end are held back here, where the
    // chunk's last-event times are a short sequential read, rather than in the event pass.
    let last: &[i64; N] = st.last_ev_us[base..base + N].try_into().expect("chunk");
    let mut ready = 0u32;
    for (j, &l) in last.iter().enumerate() {
        ready |= ((l <= st.ready_before_us) as u32) << j;
    }
    st.held += (fire & !ready).count_ones() as u64;
    fire &= ready;
    // The event pass comes after the span (see [`DvsEmulator::fire`]); until then the
    // chunk counts as active (its pixels still cross).
    while fire != 0 {
        let j = fire.trailing_zeros() as usize;
        fire &= fire - 1;
        fired.push(((st.start as usize + base + j) as u32, old[j]));
    }
    Flags { unsettled: true, ..flags }
}
