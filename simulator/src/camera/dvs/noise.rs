//! Shot noise and leak events: Poisson processes per pixel, drawn for the whole array per
//! sample interval (cost ∝ number of noise events).

use rand::Rng;
use rand_distr::{Distribution, Poisson};

use super::{DvsEmulator, RawEvent};
use crate::camera::render::Frame;

impl DvsEmulator {
    /// Appends the noise events of the interval of `dt_us` from `t0` (µs) to `out`.
    pub(super) fn noise(&mut self, t0: u64, dt_us: u64, frame: &Frame, out: &mut Vec<RawEvent>) {
        let n_px = self.l_ref.len() as f64;
        let dt_s = dt_us as f64 * 1e-6;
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
                let last = self.last_ev_us[i];
                if (t as i64) - last < self.cfg.refractory_us as i64 && (t as i64) >= last {
                    self.stats.refractory_suppressed += 1;
                    continue;
                }
                self.last_ev_us[i] = last.max(t as i64);
                self.stats.noise_events += 1;
                let w = self.width as usize;
                out.push(RawEvent { t_us: t, x: (i % w) as u16, y: (i / w) as u16, on });
            }
        }
    }
}
