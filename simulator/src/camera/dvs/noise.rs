//! Shot noise and leak events: Poisson processes per pixel, drawn for the whole array per
//! sample interval (cost ∝ number of noise events).
//!
//! A noise event is a firing of the pixel, so it respects the refractory period on both
//! sides: it is drawn before the interval's signal pass and kept only if it is clear of the
//! pixel's last earlier event, then, after the pass, only if it is clear of the pixel's
//! signal events of the interval (the signal events are not moved: noise fills the time the
//! pixel is free) and of the pixel's other noise events.

use rand::Rng;
use rand_distr::{Distribution, Poisson};

use super::{DvsEmulator, RawEvent};
use crate::camera::render::Frame;

/// A noise event drawn for the current interval, not yet checked against its signal events.
#[derive(Debug, Clone, Copy)]
pub(super) struct Candidate {
    /// Row-major pixel index.
    i: u32,
    t_us: u64,
    on: bool,
}

impl DvsEmulator {
    /// Draws the noise events of the interval of `dt_us` from `t0` (µs), before its signal
    /// pass: those in the dead time of the pixel's last event are refused (counted), the
    /// others wait in pixel and time order for [`Self::admit_noise`].
    pub(super) fn draw_noise(&mut self, t0: u64, dt_us: u64, frame: &Frame) {
        self.noise.clear();
        let n_px = self.l_ref.len() as f64;
        let dt_s = dt_us as f64 * 1e-6;
        let dead_us = self.cfg.refractory_us as u64;
        for (rate, leak) in [(self.cfg.shot_noise_rate_hz, false), (self.cfg.leak_rate_hz, true)] {
            let lambda = rate * n_px * dt_s;
            if lambda <= 0.0 {
                continue;
            }
            let count = Poisson::new(lambda).map(|p| p.sample(&mut self.rng) as u64).unwrap_or(0);
            for _ in 0..count {
                let i = self.rng.random_range(0..self.l_ref.len());
                let t = t0 + self.rng.random_range(0..dt_us);
                let on = leak || self.rng.random_bool(0.5);
                if !leak {
                    // v2e: shot noise is 25 % rarer in the brightest pixels than in the darkest.
                    let bright = frame.log_i[i].exp().clamp(0.0, 1.0) as f64;
                    if self.rng.random::<f64>() > 1.0 - 0.25 * bright {
                        continue;
                    }
                }
                if (t as i64).abs_diff(self.last_ev_us[i]) < dead_us {
                    self.stats.refractory_suppressed += 1;
                    continue;
                }
                self.noise.push(Candidate { i: i as u32, t_us: t, on });
            }
        }
        self.noise.sort_unstable_by_key(|c| (c.i, c.t_us));
    }

    /// After the interval's signal pass, whose events are `out[signal_from..]` (in pixel
    /// order, each pixel's in time order): appends to `out` the drawn noise events clear of the pixel's
    /// signal events and of its previous noise event, and counts the others as refused.
    pub(super) fn admit_noise(&mut self, signal_from: usize, out: &mut Vec<RawEvent>) {
        let w = self.width;
        let dead_us = self.cfg.refractory_us as u64;
        let signal_to = out.len();
        let mut prev: Option<(u32, u64)> = None;
        for k in 0..self.noise.len() {
            let c = self.noise[k];
            let (x, y) = ((c.i % w) as u16, (c.i / w) as u16);
            // The signal events only (the noise admitted so far follows them).
            let signal = &out[signal_from..signal_to];
            let first = signal.partition_point(|e| (e.y, e.x) < (y, x));
            let clear_of_signal = signal[first..]
                .iter()
                .take_while(|e| (e.y, e.x) == (y, x))
                .all(|e| e.t_us.abs_diff(c.t_us) >= dead_us);
            let clear_of_noise = prev.is_none_or(|(i, t)| i != c.i || c.t_us - t >= dead_us);
            if !(clear_of_signal && clear_of_noise) {
                self.stats.refractory_suppressed += 1;
                continue;
            }
            prev = Some((c.i, c.t_us));
            let last = &mut self.last_ev_us[c.i as usize];
            *last = (*last).max(c.t_us as i64);
            self.stats.noise_events += 1;
            out.push(RawEvent { t_us: c.t_us, x, y, on: c.on });
        }
    }
}
