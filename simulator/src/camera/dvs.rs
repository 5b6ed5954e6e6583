//! The DVS pixel array: the paper's eq. (1) applied to rendered log intensity.
//!
//! Each pixel keeps a reference log intensity `L_ref`. Between two render samples the
//! (optionally low-passed) log intensity is taken to move linearly from `L0` to `L1`; every
//! time it crosses `L_ref ± C` an event is emitted at the interpolated time (µs) and `L_ref`
//! moves by `±C`, so one interval can hold several events of a pixel. On top of that, each
//! configurable (defaults from v2e, `v2ecore/v2e_args.py`, see [`DvsConfig::realistic`]):
//! - threshold mismatch: `C_on`, `C_off` drawn once per pixel from N(C, σ_C), clipped ≥ 0.01;
//! - refractory period: a crossing within `refractory_us` of the pixel's last event is not
//!   emitted and `L_ref` stays put (as in v2e), so the change is reported when it ends;
//! - photoreceptor low-pass: first order, cutoff `lowpass_cutoff_hz`, optionally slowed in
//!   dim light like v2e (`f_eff = f_c·clamp(I, 0.05, 1)` with `I` the linear intensity);
//! - shot noise (ON and OFF with equal probability) and leak events (ON): Poisson processes
//!   per pixel at the configured rates, drawn for the whole array per interval (cost ∝ number
//!   of noise events, not of pixels). Shot noise is up to 25 % rarer in bright pixels (v2e's
//!   intensity factor). They do not move `L_ref`: a leak event is the drift of the reference
//!   and its reset together, a shot-noise event a transient; both respect the refractory period.
//!
//! Events come out unsorted across pixels; [`super::batch`] orders them by time. This module
//! is not a model of the bias generator, the arbiter's bandwidth limit or hot pixels.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, Poisson};
use serde::{Deserialize, Serialize};

use super::render::{Changed, Frame};

/// Parameters of the pixel model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DvsConfig {
    /// Mean ON threshold, ln units.
    pub threshold_on: f64,
    /// Mean OFF threshold, ln units.
    pub threshold_off: f64,
    /// Per-pixel standard deviation of both thresholds, ln units.
    pub threshold_sigma: f64,
    /// Dead time after an event, µs.
    pub refractory_us: u32,
    /// Shot-noise rate per pixel (ON + OFF), Hz, in the darkest pixels.
    pub shot_noise_rate_hz: f64,
    /// Leak (ON) event rate per pixel, Hz.
    pub leak_rate_hz: f64,
    /// Photoreceptor low-pass 3 dB cutoff, Hz; 0 = off.
    pub lowpass_cutoff_hz: f64,
    /// Scale the cutoff by the pixel's intensity (dim pixels are slower).
    pub lowpass_intensity_dependent: bool,
}

/// Lower clip of per-pixel thresholds (v2e's).
pub const THRESHOLD_MIN: f64 = 0.01;

impl DvsConfig {
    /// An ideal sensor: C = 0.2 everywhere, no dead time, no noise, no low-pass.
    pub fn clean() -> Self {
        DvsConfig {
            threshold_on: 0.2,
            threshold_off: 0.2,
            threshold_sigma: 0.0,
            refractory_us: 0,
            shot_noise_rate_hz: 0.0,
            leak_rate_hz: 0.0,
            lowpass_cutoff_hz: 0.0,
            lowpass_intensity_dependent: false,
        }
    }

    /// v2e's command-line defaults: thresholds 0.2 ± 0.03, refractory 0.5 ms, low-pass
    /// 300 Hz (intensity dependent), leak 0.01 Hz, shot noise 0.001 Hz per pixel — the values
    /// v2e gives for a DAVIS in good lighting.
    pub fn realistic() -> Self {
        DvsConfig {
            threshold_on: 0.2,
            threshold_off: 0.2,
            threshold_sigma: 0.03,
            refractory_us: 500,
            shot_noise_rate_hz: 0.001,
            leak_rate_hz: 0.01,
            lowpass_cutoff_hz: 300.0,
            lowpass_intensity_dependent: true,
        }
    }

    pub fn validate(&self) -> Result<(), String> {
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 { Ok(()) } else { Err(format!("{name} must be > 0, got {v}")) }
        };
        let non_neg = |name: &str, v: f64| {
            if v.is_finite() && v >= 0.0 { Ok(()) } else { Err(format!("{name} must be ≥ 0, got {v}")) }
        };
        pos("threshold_on", self.threshold_on)?;
        pos("threshold_off", self.threshold_off)?;
        non_neg("threshold_sigma", self.threshold_sigma)?;
        non_neg("shot_noise_rate_hz", self.shot_noise_rate_hz)?;
        non_neg("leak_rate_hz", self.leak_rate_hz)?;
        non_neg("lowpass_cutoff_hz", self.lowpass_cutoff_hz)?;
        if self.shot_noise_rate_hz > 1e4 || self.leak_rate_hz > 1e4 {
            return Err("noise rates above 10 kHz per pixel are not a sensor".into());
        }
        Ok(())
    }
}

impl Default for DvsConfig {
    fn default() -> Self {
        Self::realistic()
    }
}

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

/// Never had an event.
const NEVER: i64 = i64::MIN / 2;
/// Low-passed pixels closer than this to their input are settled and snap to it (ln units;
/// 1 % of the default threshold).
const SETTLED: f32 = 2e-3;

/// One pixel: reference and last (low-passed) log intensity, thresholds, last event time.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PixelState {
    l_ref: f32,
    l_mem: f32,
    c_on: f32,
    c_off: f32,
    last_ev_us: i64,
}

/// The pixel array's state.
#[derive(Debug, Clone)]
pub struct DvsEmulator {
    cfg: DvsConfig,
    width: u32,
    height: u32,
    /// Per-pixel state, 24 bytes (the hot loop touches pixels in scattered order, so keeping
    /// a pixel's fields together matters).
    px: Vec<PixelState>,
    /// Visit stamps, apart from `px` so that de-duplicating the work list stays in cache.
    stamps: Vec<u32>,
    active: Vec<u32>,
    work: Vec<u32>,
    stamp_id: u32,
    rng: ChaCha8Rng,
    t_last_us: Option<u64>,
    stats: DvsStats,
    /// Low-pass gain per sample as a function of log intensity, for `lut_dt_us`.
    lut: Vec<f32>,
    lut_dt_us: u64,
}

/// Log-intensity range of the intensity-dependent low-pass table: below ln(0.05) the
/// cutoff is 5 % of nominal, above ln(1) = 0 it is nominal.
const LUT_LO: f32 = -2.995_732_3;
const LUT_N: usize = 512;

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
        let px = c_on
            .iter()
            .zip(&c_off)
            .map(|(&c_on, &c_off)| PixelState { l_ref: 0.0, l_mem: 0.0, c_on, c_off, last_ev_us: NEVER })
            .collect();
        DvsEmulator {
            cfg,
            width,
            height,
            px,
            stamps: vec![0; n],
            active: Vec::new(),
            work: Vec::new(),
            stamp_id: 0,
            rng,
            t_last_us: None,
            stats: DvsStats::default(),
            lut: vec![0.0; LUT_N + 1],
            lut_dt_us: 0,
        }
    }

    pub fn config(&self) -> &DvsConfig {
        &self.cfg
    }

    pub fn stats(&self) -> DvsStats {
        self.stats
    }

    /// Per-pixel thresholds `(C_on, C_off)` at `(x, y)`.
    pub fn thresholds(&self, x: u32, y: u32) -> (f32, f32) {
        let i = (y * self.width + x) as usize;
        (self.px[i].c_on, self.px[i].c_off)
    }

    /// Takes the render sample `frame` at `t_us` and appends the events of the interval since
    /// the previous sample to `out`. The first call only initialises the references.
    /// `changed` says which pixels may differ from the previous sample.
    pub fn process(&mut self, t_us: u64, frame: &Frame, changed: Changed<'_>, out: &mut Vec<RawEvent>) {
        assert_eq!((frame.width, frame.height), (self.width, self.height), "frame size");
        let Some(t0) = self.t_last_us else {
            for (p, &l) in self.px.iter_mut().zip(&frame.log_i) {
                p.l_ref = l;
                p.l_mem = l;
            }
            self.t_last_us = Some(t_us);
            return;
        };
        if t_us <= t0 {
            return;
        }
        self.t_last_us = Some(t_us);
        let dt_us = t_us - t0;
        let lowpass = self.cfg.lowpass_cutoff_hz > 0.0;
        // dt/τ of the low-pass at full intensity.
        let k_lp = (std::f64::consts::TAU * self.cfg.lowpass_cutoff_hz * dt_us as f64 * 1e-6) as f32;
        let alpha_const = 1.0 - (-k_lp).exp();
        if lowpass && self.cfg.lowpass_intensity_dependent && self.lut_dt_us != dt_us {
            for (j, a) in self.lut.iter_mut().enumerate() {
                let l = LUT_LO * (1.0 - j as f32 / LUT_N as f32);
                *a = 1.0 - (-k_lp * l.exp().clamp(0.05, 1.0)).exp();
            }
            self.lut_dt_us = dt_us;
        }
        match changed {
            Changed::All => {
                self.active.clear();
                for i in 0..self.px.len() {
                    self.pixel(i, t0, dt_us, frame, lowpass, alpha_const, out);
                }
                self.stats.pixels_processed += self.px.len() as u64;
            }
            Changed::Spans(spans) => {
                self.stamp_id = self.stamp_id.wrapping_add(1);
                if self.stamp_id == 0 {
                    self.stamps.fill(0);
                    self.stamp_id = 1;
                }
                let id = self.stamp_id;
                let mut work = std::mem::take(&mut self.work);
                work.clear();
                for p in spans.iter().flat_map(|s| s.start..s.end).chain(self.active.iter().copied()) {
                    if self.stamps[p as usize] != id {
                        self.stamps[p as usize] = id;
                        work.push(p);
                    }
                }
                self.active.clear();
                for &p in &work {
                    self.pixel(p as usize, t0, dt_us, frame, lowpass, alpha_const, out);
                }
                self.stats.pixels_processed += work.len() as u64;
                self.work = work;
            }
        }
        self.noise(t0, dt_us, frame, out);
    }

    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn pixel(
        &mut self,
        i: usize,
        t0: u64,
        dt_us: u64,
        frame: &Frame,
        lowpass: bool,
        alpha_const: f32,
        out: &mut Vec<RawEvent>,
    ) {
        let input = frame.log_i[i];
        let x0 = self.px[i].l_mem;
        let x1 = if lowpass {
            let alpha = if self.cfg.lowpass_intensity_dependent {
                // Table lookup with linear interpolation (|error| < 1e-5 of the exact gain).
                let pos = ((1.0 - input / LUT_LO) * LUT_N as f32).clamp(0.0, LUT_N as f32);
                let j = (pos as usize).min(LUT_N - 1);
                let f = pos - j as f32;
                self.lut[j] + (self.lut[j + 1] - self.lut[j]) * f
            } else {
                alpha_const
            };
            let mut x = x0 + alpha * (input - x0);
            if (input - x).abs() < SETTLED {
                x = input;
            } else {
                self.active.push(i as u32);
            }
            x
        } else {
            input
        };
        let refractory_us = self.cfg.refractory_us as i64;
        let st = &mut self.px[i];
        st.l_mem = x1;
        let diff = x1 - st.l_ref;
        let (c, on) = if diff > 0.0 { (st.c_on, true) } else { (st.c_off, false) };
        if diff.abs() < c {
            return;
        }
        let n = ((diff.abs() / c) as u32).min(10_000);
        let sign = if on { 1.0 } else { -1.0 };
        let span = x1 - x0;
        let (x, y) = ((i % self.width as usize) as u16, (i / self.width as usize) as u16);
        for _ in 0..n {
            let level = st.l_ref + sign * c;
            let frac = if span.abs() > 1e-12 { ((level - x0) / span).clamp(0.0, 1.0) } else { 1.0 };
            // frac·dt ≥ 0, so adding ½ and truncating rounds to the nearest µs.
            let t = t0 + (frac as f64 * dt_us as f64 + 0.5) as u64;
            if (t as i64) - st.last_ev_us < refractory_us {
                self.stats.refractory_suppressed += 1;
                break;
            }
            st.last_ev_us = t as i64;
            st.l_ref = level;
            self.stats.signal_events += 1;
            out.push(RawEvent { t_us: t, x, y, on });
        }
    }

    fn noise(&mut self, t0: u64, dt_us: u64, frame: &Frame, out: &mut Vec<RawEvent>) {
        let n_px = self.px.len() as f64;
        let dt_s = dt_us as f64 * 1e-6;
        for (rate, leak) in [(self.cfg.shot_noise_rate_hz, false), (self.cfg.leak_rate_hz, true)] {
            let lambda = rate * n_px * dt_s;
            if lambda <= 0.0 {
                continue;
            }
            let count = Poisson::new(lambda).map(|p| p.sample(&mut self.rng) as u64).unwrap_or(0);
            for _ in 0..count {
                let i = self.rng.random_range(0..self.px.len());
                let t = t0 + self.rng.random_range(0..dt_us);
                let on = leak || self.rng.random_bool(0.5);
                if !leak {
                    // v2e: shot noise is 25 % rarer in the brightest pixels than in the darkest.
                    let bright = frame.log_i[i].exp().clamp(0.0, 1.0) as f64;
                    if self.rng.random::<f64>() > 1.0 - 0.25 * bright {
                        continue;
                    }
                }
                let last = self.px[i].last_ev_us;
                if (t as i64) - last < self.cfg.refractory_us as i64 && (t as i64) >= last {
                    self.stats.refractory_suppressed += 1;
                    continue;
                }
                self.px[i].last_ev_us = last.max(t as i64);
                self.stats.noise_events += 1;
                let w = self.width as usize;
                out.push(RawEvent { t_us: t, x: (i % w) as u16, y: (i / w) as u16, on });
            }
        }
    }
}
