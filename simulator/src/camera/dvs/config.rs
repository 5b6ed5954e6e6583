//! The pixel model's parameters, with the `clean` and `realistic` presets (v2e's defaults).

use serde::{Deserialize, Serialize};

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
        let non_neg = |name: &str, v: f64| {
            if v.is_finite() && v >= 0.0 { Ok(()) } else { Err(format!("{name} must be ≥ 0, got {v}")) }
        };
        // Below THRESHOLD_MIN a step of C can vanish in f32 rounding (`L_ref + C == L_ref`):
        // a pixel would then give its MAX_CROSSINGS events at every change.
        for (name, c) in [("threshold_on", self.threshold_on), ("threshold_off", self.threshold_off)] {
            if !(c.is_finite() && c >= THRESHOLD_MIN) {
                return Err(format!("{name} must be ≥ {THRESHOLD_MIN} (ln units), got {c}"));
            }
        }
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
