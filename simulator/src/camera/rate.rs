//! How often to render: the fastest image motion in view, from the camera's and the gates'
//! velocities (ESIM-style adaptive sampling).
//!
//! Between two render samples the DVS interpolates log intensity linearly, so a texture edge
//! that jumps several pixels between samples fires all of them at the same interpolated
//! times, a visible staircase in the event stream. Rendering so that the background moves no
//! more than `max_px_per_step` (default 1 px) between samples keeps the stream gap-free. A
//! gate's silhouette is timed within the interval instead ([`super::render::edge_timing`]:
//! each pixel it sweeps gets the time the silhouette crossed it), so gates may move up to
//! `max_gate_px_per_step` (default 4 px). The shading across the tube in between is
//! interpolated linearly over the interval, which is only as good as the tube is wide: a
//! gate also moves at most `max_tube_fraction_per_step` (default 0.1) of its tube's apparent
//! width per sample. With both, the per-pixel mean event time of a clean DVS at 1280×720
//! (the gate at 2 m, 4 px per sample) is within 53 µs (median) / 181 µs (p90) of a stream
//! sampled every 0.1 px, against 10 / 53 µs at 1 px per sample and 256 / 1083 µs at 4 px
//! without the timing (`camera::tests::edge_timing`); coarser samples also miss some of the
//! brightness excursions inside the tube (2.9 % fewer events than the reference at 4 px, 0.9 %
//! at 1 px).
//!
//! The tube limit is what sets the rate at 346×260 (1.2 px per sample of a 12-px tube, 400
//! samples per second for the benchmark's gate). Relaxing it trades event fidelity for speed
//! (`CAMERAS_BENCH_TUBE_FRACTION` in the `cameras` bench; fidelity from the `edge_timing`
//! sweep at 346×260, clean / realistic preset, against a stream sampled every 0.1 px; RTF
//! measured with the background cache's tolerance at its previous 0.02 px):
//!
//! | `max_tube_fraction_per_step` | samples/s | RTF_cpu, hover | mean event time error, median / p90 | events vs reference |
//! |---|---|---|---|---|
//! | 0.1 (default) | 400 | 10.4–10.9× | 70 / 321 µs; 574 / 801 µs | −3.1 %; −0.9 % |
//! | 0.2 | 200 | 12.5–14.9× | 184 / 1030 µs; 694 / 1445 µs | −5.6 %; −3.1 % |
//!
//! Past 0.2 the 200 Hz floor (`min_rate_hz`) binds. Either way the 20× target is not met.
//!
//! The background speed is estimated from a coarse grid of background pixels
//! (with their rendered depth) under the camera's own motion, the gates' from points on each
//! ring under the relative motion. For the benchmark's gate at 2 m crossing at 4 m/s the
//! ring moves fx·4/2 px/s: 486 px/s on the DAVIS346 preset (fx 243), 900 on VGA (fx 450),
//! 1800 on HD (fx 900); its tube (0.1 m) is 12, 22 and 45 px wide.

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::model::CameraModel;
use super::render::Frame;
use super::scene::Scene;

/// Render scheduling.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RenderRateConfig {
    /// Lowest render rate, Hz (default 200: a still scene needs few samples; motion raises
    /// the rate until nothing moves more than `max_px_per_step`).
    pub min_rate_hz: f64,
    /// Highest render rate, Hz (default 10000).
    pub max_rate_hz: f64,
    /// Largest motion of the background's image between samples, px (default 1.0).
    pub max_px_per_step: f64,
    /// Largest motion of a gate's image between samples, px (default 4.0): its silhouette is
    /// timed within a sample.
    pub max_gate_px_per_step: f64,
    /// Largest motion of a gate's image between samples as a fraction of its tube's apparent
    /// width (default 0.1): the shading across the tube is interpolated linearly in between.
    pub max_tube_fraction_per_step: f64,
    /// Image motion below which a row of the cached background is reused, px (default 0.05:
    /// in slow motion the background's events come up to this much motion late, which is
    /// still well under what sampling at `max_px_per_step` does to a fast-moving background;
    /// see `render::bg_cache`).
    pub bg_tolerance_px: f64,
    /// Also sample at every event-batch end, so each batch is released by the physics step
    /// that completes it (default false). With false, samples fall only where the image motion
    /// needs them and a batch comes out with the first sample at or after its end: up to one
    /// render interval late (≤ 2.1 ms for the 4 m/s gate at 2 m on a DAVIS346, ≤ 5 ms in a
    /// still scene at the 200 Hz floor). True removes that latency at the cost of extra
    /// renders whenever the render interval exceeds the batch span (twice as many at 346×260).
    pub sample_at_batch_end: bool,
}

impl Default for RenderRateConfig {
    fn default() -> Self {
        RenderRateConfig {
            min_rate_hz: 200.0,
            max_rate_hz: 10_000.0,
            max_px_per_step: 1.0,
            max_gate_px_per_step: 4.0,
            max_tube_fraction_per_step: 0.1,
            bg_tolerance_px: 0.05,
            sample_at_batch_end: false,
        }
    }
}

impl RenderRateConfig {
    pub fn validate(&self) -> Result<(), String> {
        if !(self.min_rate_hz.is_finite() && self.min_rate_hz > 0.0) {
            return Err(format!("min_rate_hz must be > 0, got {}", self.min_rate_hz));
        }
        if !(self.max_rate_hz.is_finite() && self.max_rate_hz >= self.min_rate_hz && self.max_rate_hz <= 1e6)
        {
            return Err(format!("max_rate_hz must be in [min_rate_hz, 1e6], got {}", self.max_rate_hz));
        }
        if !(self.max_px_per_step.is_finite() && self.max_px_per_step > 0.0) {
            return Err(format!("max_px_per_step must be > 0, got {}", self.max_px_per_step));
        }
        if !(self.max_gate_px_per_step.is_finite() && self.max_gate_px_per_step > 0.0) {
            return Err(format!("max_gate_px_per_step must be > 0, got {}", self.max_gate_px_per_step));
        }
        let f = self.max_tube_fraction_per_step;
        if !(f.is_finite() && f > 0.0 && f <= 1.0) {
            return Err(format!("max_tube_fraction_per_step must be in (0, 1], got {f}"));
        }
        if !(self.bg_tolerance_px.is_finite() && self.bg_tolerance_px >= 0.0) {
            return Err(format!("bg_tolerance_px must be ≥ 0, got {}", self.bg_tolerance_px));
        }
        Ok(())
    }

    /// Render interval for the image motion `m`, µs (≥ 1).
    pub fn interval_us(&self, m: &ImageMotion) -> u64 {
        let gate_step_px = self.max_gate_px_per_step.min(m.gate_tube_px * self.max_tube_fraction_per_step);
        let dt = (self.max_px_per_step / m.background_px_s.max(1e-9))
            .min(gate_step_px / m.gate_px_s.max(1e-9))
            .clamp(1.0 / self.max_rate_hz, 1.0 / self.min_rate_hz);
        ((dt * 1e6).floor() as u64).max(1)
    }
}

/// The fastest image motion in view.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImageMotion {
    /// Of the background under the camera's motion, px/s.
    pub background_px_s: f64,
    /// Of the gates' rings under the relative motion, px/s.
    pub gate_px_s: f64,
    /// The narrowest apparent tube width of the gates in view, px (`INFINITY` without).
    pub gate_tube_px: f64,
}

/// Motion of the camera: pose, linear velocity (NED) and angular velocity (optical frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraMotion {
    pub pos_ned: Vector3<f64>,
    pub q_cam_to_ned: UnitQuaternion<f64>,
    pub vel_ned: Vector3<f64>,
    pub omega_cam: Vector3<f64>,
}

#[inline]
fn image_speed(model: &CameraModel, p: &Vector3<f64>, p_dot: &Vector3<f64>) -> f64 {
    if p.z <= 0.05 {
        return 0.0;
    }
    let k = &model.intrinsics;
    let z2 = p.z * p.z;
    let du = k.fx * (p_dot.x * p.z - p.x * p_dot.z) / z2;
    let dv = k.fy * (p_dot.y * p.z - p.y * p_dot.z) / z2;
    du.hypot(dv)
}

/// Peak image speeds over the background grid and the gates.
pub fn image_motion(model: &CameraModel, m: &CameraMotion, scene: &Scene, frame: &Frame) -> ImageMotion {
    let to_cam = m.q_cam_to_ned.inverse();
    let v_cam = to_cam * m.vel_ned;
    let mut peak: f64 = 0.0;
    const GX: u32 = 9;
    const GY: u32 = 7;
    for gy in 0..GY {
        for gx in 0..GX {
            let x = (gx * (model.width - 1)) / (GX - 1);
            let y = (gy * (model.height - 1)) / (GY - 1);
            let z = (frame.depth(x, y) as f64).min(1e3);
            let p = model.ray(x as f64 + 0.5, y as f64 + 0.5) * z;
            let p_dot = -v_cam - m.omega_cam.cross(&p);
            peak = peak.max(image_speed(model, &p, &p_dot));
        }
    }
    let mut out = ImageMotion { background_px_s: peak, gate_px_s: 0.0, gate_tube_px: f64::INFINITY };
    for g in &scene.gates {
        let t = &g.torus;
        let c = to_cam * (t.center_ned - m.pos_ned);
        let a = to_cam * t.axis_ned.into_inner();
        let e1 =
            a.cross(&Vector3::y()).try_normalize(1e-9).unwrap_or_else(|| a.cross(&Vector3::x()).normalize());
        let e2 = a.cross(&e1);
        let v_rel = to_cam * (g.vel_ned - m.vel_ned);
        for s in 0..16 {
            let phi = std::f64::consts::TAU * s as f64 / 16.0;
            let p = c + (e1 * phi.cos() + e2 * phi.sin()) * (t.major_radius_m + t.minor_radius_m);
            let p_dot = v_rel - m.omega_cam.cross(&p);
            out.gate_px_s = out.gate_px_s.max(image_speed(model, &p, &p_dot));
            if p.z > 0.05 {
                let tube_px = 2.0 * t.minor_radius_m * model.intrinsics.fx.min(model.intrinsics.fy) / p.z;
                out.gate_tube_px = out.gate_tube_px.min(tube_px);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_interval_follows_the_tighter_of_the_background_and_gate_limits() {
        let rate = RenderRateConfig::default();
        let still = ImageMotion { background_px_s: 0.0, gate_px_s: 0.0, gate_tube_px: f64::INFINITY };
        // Nothing moves: the 200 Hz floor.
        assert_eq!(rate.interval_us(&still), 5000);
        // Background at 2000 px/s: 1 px per sample.
        let bg = ImageMotion { background_px_s: 2000.0, ..still };
        assert_eq!(rate.interval_us(&bg), 500);
        // A gate at 1800 px/s with a 45 px tube: 4 px per sample (the tube allows 4.5).
        let gate = ImageMotion { gate_px_s: 1800.0, gate_tube_px: 45.0, ..still };
        assert_eq!(rate.interval_us(&gate), 2222);
        // With a 12 px tube the tube limit wins: 1.2 px.
        let thin = ImageMotion { gate_tube_px: 12.0, ..gate };
        assert_eq!(rate.interval_us(&thin), 666);
        // Both moving: the tighter one.
        let both = ImageMotion { background_px_s: 2000.0, ..gate };
        assert_eq!(rate.interval_us(&both), 500);
        // Very fast: the 10 kHz ceiling.
        let fast = ImageMotion { background_px_s: 1e9, ..still };
        assert_eq!(rate.interval_us(&fast), 100);
    }

    #[test]
    fn bad_limits_are_rejected() {
        let ok = RenderRateConfig::default();
        assert!(ok.validate().is_ok());
        for bad in [
            RenderRateConfig { max_gate_px_per_step: 0.0, ..ok },
            RenderRateConfig { max_gate_px_per_step: f64::NAN, ..ok },
            RenderRateConfig { max_tube_fraction_per_step: 0.0, ..ok },
            RenderRateConfig { max_tube_fraction_per_step: 1.5, ..ok },
            RenderRateConfig { max_px_per_step: -1.0, ..ok },
        ] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
    }
}
