//! Event-stream statistics that can be compared between a real sensor and the emulator:
//! rate, polarity balance, inter-event intervals (of the whole stream and per pixel), and how
//! the events spread over the pixel array.
//!
//! Next to the measured stream intervals stands what Poisson arrivals at the same rate would
//! give ([`PoissonIntervals`]), so that a difference in their shape can be told from a
//! difference in rate.
//!
//! Pure: events are pushed one by one in time order; nothing here reads files or clocks.

use serde::Serialize;

/// A summary of a distribution of intervals, µs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Percentiles {
    /// How many intervals were measured.
    pub count: u64,
    pub mean_us: f64,
    /// The shortest interval.
    pub min_us: f64,
    pub p10_us: f64,
    pub p50_us: f64,
    pub p90_us: f64,
    pub p99_us: f64,
}

impl Percentiles {
    /// Summary of `values` (reordered in place). Percentiles use the nearest-rank method on
    /// the sorted values: p-th percentile = value at rank ceil(p/100 · n).
    pub fn of(values: &mut [u64]) -> Percentiles {
        let n = values.len();
        if n == 0 {
            return Percentiles::default();
        }
        values.sort_unstable();
        let rank = |p: f64| {
            let r = ((p / 100.0) * n as f64).ceil() as usize;
            values[r.clamp(1, n) - 1] as f64
        };
        let mean_us = values.iter().map(|&v| v as f64).sum::<f64>() / n as f64;
        Percentiles {
            count: n as u64,
            mean_us,
            min_us: values[0] as f64,
            p10_us: rank(10.0),
            p50_us: rank(50.0),
            p90_us: rank(90.0),
            p99_us: rank(99.0),
        }
    }
}

/// The intervals of Poisson arrivals at a given rate, with timestamps truncated to whole
/// microseconds as both the sensor's and the emulator's are.
///
/// At λ events per µs, an arrival falls uniformly within its microsecond and the next one
/// follows after an exponential time, so the interval D between the truncated timestamps has
/// P(D ≤ k) = 1 − e^(−λk) · (1 − e^(−λ)) / λ for k = 0, 1, 2, … The percentiles are those of
/// this distribution taken the way [`Percentiles::of`] takes them (the smallest k with
/// P(D ≤ k) ≥ p); for λ ≪ 1 they are close to ln(1/(1 − p))/λ: p50 ≈ ln 2/λ, p90 ≈ ln 10/λ,
/// p99 ≈ ln 100/λ.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct PoissonIntervals {
    /// P(D = 0): the fraction of intervals of 0 µs.
    pub zero_fraction: f64,
    pub p10_us: f64,
    pub p50_us: f64,
    pub p90_us: f64,
    pub p99_us: f64,
}

impl PoissonIntervals {
    /// For `rate_ev_s` events per second (all zero for a rate that is not positive).
    pub fn at_rate(rate_ev_s: f64) -> PoissonIntervals {
        let lambda = rate_ev_s * 1e-6;
        if !(lambda.is_finite() && lambda > 0.0) {
            return PoissonIntervals::default();
        }
        // c = P(D ≥ 1) = (1 − e^(−λ)) / λ, computed without cancellation for small λ.
        let c = -(-lambda).exp_m1() / lambda;
        let quantile = |p: f64| ((c / (1.0 - p)).ln() / lambda).ceil().max(0.0);
        PoissonIntervals {
            zero_fraction: 1.0 - c,
            p10_us: quantile(0.1),
            p50_us: quantile(0.5),
            p90_us: quantile(0.9),
            p99_us: quantile(0.99),
        }
    }
}

/// Statistics of one event stream.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EventStats {
    /// Where the events came from (file name, scene name).
    pub source: String,
    pub width: u16,
    pub height: u16,
    pub events: u64,
    /// Time from the first to the last event, s.
    pub duration_s: f64,
    /// events / duration_s, events per second.
    pub rate_ev_s: f64,
    /// Fraction of ON events, 0..1 (0.5 = balanced).
    pub on_fraction: f64,
    /// Intervals between consecutive events of the whole stream.
    pub stream_iei: Percentiles,
    /// Fraction of the stream intervals that are 0 µs (events sharing a timestamp).
    pub stream_zero_fraction: f64,
    /// What the stream intervals would be for Poisson arrivals at `rate_ev_s`.
    pub stream_iei_poisson: PoissonIntervals,
    /// Intervals between consecutive events of the same pixel.
    pub pixel_iei: Percentiles,
    /// Pixels with at least one event.
    pub active_pixels: u64,
    /// active_pixels / (width · height).
    pub active_fraction: f64,
    /// events / active_pixels.
    pub events_per_active_pixel: f64,
    /// Events rejected: outside the array or earlier than the previous event.
    pub rejected: u64,
}

/// Accumulates [`EventStats`] from events pushed in time order.
#[derive(Debug, Clone)]
pub struct StatsBuilder {
    width: u16,
    height: u16,
    first_t_us: Option<i64>,
    last_t_us: i64,
    events: u64,
    on: u64,
    rejected: u64,
    per_pixel: Vec<u32>,
    last_at_pixel: Vec<i64>,
    stream_iei: Vec<u64>,
    pixel_iei: Vec<u64>,
}

impl StatsBuilder {
    /// For a `width × height` sensor.
    pub fn new(width: u16, height: u16) -> Self {
        let n = width as usize * height as usize;
        Self {
            width,
            height,
            first_t_us: None,
            last_t_us: i64::MIN,
            events: 0,
            on: 0,
            rejected: 0,
            per_pixel: vec![0; n],
            last_at_pixel: vec![i64::MIN; n],
            stream_iei: Vec::new(),
            pixel_iei: Vec::new(),
        }
    }

    /// Adds one event at absolute time `t_us`. Events outside the array, or earlier than the
    /// previous accepted event, are counted in `rejected` and otherwise ignored.
    pub fn push(&mut self, t_us: i64, x: i64, y: i64, on: bool) {
        if x < 0 || y < 0 || x >= self.width as i64 || y >= self.height as i64 || t_us < self.last_t_us {
            self.rejected += 1;
            return;
        }
        let i = y as usize * self.width as usize + x as usize;
        if self.first_t_us.is_some() {
            self.stream_iei.push((t_us - self.last_t_us) as u64);
        } else {
            self.first_t_us = Some(t_us);
        }
        let prev = self.last_at_pixel[i];
        if prev != i64::MIN {
            self.pixel_iei.push((t_us - prev) as u64);
        }
        self.last_at_pixel[i] = t_us;
        self.last_t_us = t_us;
        self.per_pixel[i] += 1;
        self.events += 1;
        self.on += u64::from(on);
    }

    /// The statistics of everything pushed so far.
    pub fn finish(mut self, source: &str) -> EventStats {
        let duration_s = match self.first_t_us {
            Some(t0) => (self.last_t_us - t0) as f64 * 1e-6,
            None => 0.0,
        };
        let active = self.per_pixel.iter().filter(|&&c| c > 0).count() as u64;
        let frac = |a: f64, b: f64| if b > 0.0 { a / b } else { 0.0 };
        let zeros = self.stream_iei.iter().filter(|&&v| v == 0).count();
        let rate_ev_s = frac(self.events as f64, duration_s);
        EventStats {
            source: source.to_owned(),
            width: self.width,
            height: self.height,
            events: self.events,
            duration_s,
            rate_ev_s,
            on_fraction: frac(self.on as f64, self.events as f64),
            stream_zero_fraction: frac(zeros as f64, self.stream_iei.len() as f64),
            stream_iei_poisson: PoissonIntervals::at_rate(rate_ev_s),
            stream_iei: Percentiles::of(&mut self.stream_iei),
            pixel_iei: Percentiles::of(&mut self.pixel_iei),
            active_pixels: active,
            active_fraction: frac(active as f64, self.per_pixel.len() as f64),
            events_per_active_pixel: frac(self.events as f64, active as f64),
            rejected: self.rejected,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_use_nearest_rank() {
        let mut v: Vec<u64> = (1..=100).rev().collect();
        let p = Percentiles::of(&mut v);
        assert_eq!((p.count, p.p10_us, p.p50_us, p.p90_us, p.p99_us), (100, 10.0, 50.0, 90.0, 99.0));
        assert!((p.mean_us - 50.5).abs() < 1e-12);
        assert_eq!(Percentiles::of(&mut []), Percentiles::default());
        assert_eq!(Percentiles::of(&mut [7]).p99_us, 7.0);
    }

    /// A synthetic stream with known statistics: 4 pixels of a 10×10 array, each firing
    /// every 100 µs, offset by 25 µs from each other, ON on pixels 0 and 1 only, for 1 s.
    #[test]
    fn a_synthetic_stream_gives_its_known_statistics() {
        let mut b = StatsBuilder::new(10, 10);
        let pixels = [(0, 0, true), (9, 0, true), (0, 9, false), (9, 9, false)];
        for k in 0..10_000i64 {
            for (j, &(x, y, on)) in pixels.iter().enumerate() {
                b.push(1_000 + k * 100 + j as i64 * 25, x, y, on);
            }
        }
        b.push(0, 1, 1, true); // earlier than the last event: rejected
        b.push(2_000_000, 10, 0, true); // outside: rejected
        let s = b.finish("synthetic");
        assert_eq!(s.events, 40_000);
        assert_eq!(s.rejected, 2);
        assert!((s.duration_s - (999_900.0 + 75.0) * 1e-6).abs() < 1e-12);
        assert!((s.rate_ev_s - 40_000.0 / s.duration_s).abs() < 1e-6);
        assert_eq!(s.on_fraction, 0.5);
        assert_eq!(s.active_pixels, 4);
        assert_eq!(s.active_fraction, 0.04);
        assert_eq!(s.events_per_active_pixel, 10_000.0);
        assert_eq!(s.stream_iei.count, 39_999);
        assert_eq!((s.stream_iei.p10_us, s.stream_iei.p50_us, s.stream_iei.p99_us), (25.0, 25.0, 25.0));
        assert_eq!(s.pixel_iei.count, 4 * 9_999);
        assert_eq!((s.pixel_iei.p50_us, s.pixel_iei.mean_us), (100.0, 100.0));
        assert_eq!((s.stream_iei.min_us, s.pixel_iei.min_us, s.stream_zero_fraction), (25.0, 100.0, 0.0));
    }

    #[test]
    fn events_sharing_a_timestamp_count_as_zero_intervals() {
        let mut b = StatsBuilder::new(4, 4);
        for (t, x) in [(10, 0), (10, 1), (10, 2), (12, 0), (20, 1)] {
            b.push(t, x, 0, true);
        }
        let s = b.finish("shared");
        assert_eq!((s.stream_iei.count, s.stream_zero_fraction, s.stream_iei.min_us), (4, 0.5, 0.0));
        assert_eq!((s.pixel_iei.count, s.pixel_iei.min_us), (2, 2.0));
    }

    #[test]
    fn the_poisson_reference_has_the_exponential_quantiles() {
        // λ = 0.001 per µs: close to the continuous quantiles ln(1/(1 − p))/λ.
        let p = PoissonIntervals::at_rate(1_000.0);
        assert_eq!((p.p10_us, p.p50_us, p.p90_us, p.p99_us), (105.0, 693.0, 2303.0, 4605.0));
        assert!((p.zero_fraction - 0.0005).abs() < 1e-6, "{}", p.zero_fraction);
        // At one event per µs on average, most intervals are 0 or 1 µs.
        let p = PoissonIntervals::at_rate(1e6);
        assert!((p.zero_fraction - (-1f64).exp()).abs() < 1e-12, "{}", p.zero_fraction);
        assert_eq!((p.p10_us, p.p50_us), (0.0, 1.0));
        assert_eq!(PoissonIntervals::at_rate(0.0), PoissonIntervals::default());
        assert_eq!(PoissonIntervals::at_rate(f64::NAN), PoissonIntervals::default());
    }

    /// Simulated Poisson arrivals with whole-µs timestamps give what the reference predicts, at
    /// the recording's rate and at ten times it.
    #[test]
    fn simulated_poisson_arrivals_match_the_reference() {
        use rand::{Rng, SeedableRng};
        for rate_ev_s in [33_400.0, 351_000.0] {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
            let exp = rand_distr::Exp::new(rate_ev_s * 1e-6).unwrap();
            let mut b = StatsBuilder::new(346, 260);
            let mut t = 0.0f64;
            for i in 0..300_000i64 {
                t += rng.sample(exp);
                b.push(t.floor() as i64, i % 346, (i / 346) % 260, true);
            }
            let s = b.finish("poisson");
            let (m, p) = (s.stream_iei, s.stream_iei_poisson);
            assert!((s.stream_zero_fraction - p.zero_fraction).abs() < 0.005, "{rate_ev_s}: {s:?}");
            for (measured, predicted) in [(m.p10_us, p.p10_us), (m.p50_us, p.p50_us), (m.p90_us, p.p90_us)] {
                assert!((measured - predicted).abs() <= 1.0, "{rate_ev_s}: {measured} vs {predicted}");
            }
            assert!((m.p99_us - p.p99_us).abs() <= 0.03 * p.p99_us + 1.0, "{rate_ev_s}: {m:?} {p:?}");
        }
    }

    #[test]
    fn an_empty_stream_has_zero_rates_not_nan() {
        let s = StatsBuilder::new(4, 4).finish("empty");
        assert_eq!((s.events, s.rate_ev_s, s.on_fraction, s.events_per_active_pixel), (0, 0.0, 0.0, 0.0));
        assert!(serde_json::to_string(&s).unwrap().contains("\"events\":0"));
    }
}
