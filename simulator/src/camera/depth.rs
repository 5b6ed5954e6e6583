//! The depth camera: z-depth of the same scene, with a stereo-like noise model.
//!
//! Each frame is a full render at the depth camera's own resolution (default 320×240, 87°
//! horizontal field of view as an Intel RealSense D435's depth stream, 30 Hz). Depth along
//! the optical axis gets Gaussian noise of σ = k·z² (stereo: σ_z = z²·σ_disparity/(f·b); a
//! D435 at 848 px, 50 mm baseline and 0.08 px disparity noise gives k ≈ 0.0025 /m, the
//! default), is rounded to millimetres and marked [`DEPTH_INVALID`] where nothing is hit,
//! where it falls outside `[range_min_m, range_max_m]`, and at random dropout pixels. Seeded:
//! the same seed and scene give the same image. Not modelled: edge flying pixels, IR speckle.

use nalgebra::{UnitQuaternion, Vector3};
use neuronav_protocol::depth::{CameraIntrinsics, CameraPose, DEPTH_INVALID, DepthImageHeader};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use super::config::{CameraPreset, CameraSpec};
use super::model::CameraModel;
use super::render::Renderer;
use super::scene::Scene;

/// Depth camera settings (`[sensors.depth]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DepthConfig {
    /// Produce depth images at all (default true).
    pub enabled: bool,
    /// Frame rate, Hz (default 30).
    pub rate_hz: f64,
    /// Geometry (default preset `depth320`: 320×240, 87° HFoV, forward-looking).
    pub camera: CameraSpec,
    /// Closest valid depth, m (default 0.2).
    pub range_min_m: f64,
    /// Farthest valid depth, m (default 10).
    pub range_max_m: f64,
    /// Noise σ = `noise_k_per_m`·z², m (default 0.0025 /m).
    pub noise_k_per_m: f64,
    /// Probability a pixel is dropped (default 0.01).
    pub dropout_prob: f64,
    /// Camera motion below which the static scene is not re-rendered, px (default 0.02; the
    /// depth error this allows is far below the noise).
    pub bg_tolerance_px: f64,
}

impl Default for DepthConfig {
    fn default() -> Self {
        DepthConfig {
            enabled: true,
            rate_hz: 30.0,
            camera: CameraSpec { preset: CameraPreset::Depth320, ..CameraSpec::default() },
            range_min_m: 0.2,
            range_max_m: 10.0,
            noise_k_per_m: 0.0025,
            dropout_prob: 0.01,
            bg_tolerance_px: 0.02,
        }
    }
}

impl DepthConfig {
    pub fn validate(&self) -> Result<(), String> {
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz <= 1000.0) {
            return Err(format!("depth.rate_hz must be in (0, 1000], got {}", self.rate_hz));
        }
        if !(self.range_min_m.is_finite() && self.range_min_m >= 0.0 && self.range_max_m > self.range_min_m) {
            return Err(format!(
                "depth range must satisfy 0 ≤ range_min_m < range_max_m, got {}..{}",
                self.range_min_m, self.range_max_m
            ));
        }
        if self.range_max_m > 65.0 {
            return Err(format!(
                "depth.range_max_m must be ≤ 65 (u16 millimetres), got {}",
                self.range_max_m
            ));
        }
        if !(self.noise_k_per_m.is_finite() && self.noise_k_per_m >= 0.0) {
            return Err(format!("depth.noise_k_per_m must be ≥ 0, got {}", self.noise_k_per_m));
        }
        if !(self.bg_tolerance_px.is_finite() && self.bg_tolerance_px >= 0.0) {
            return Err(format!("depth.bg_tolerance_px must be ≥ 0, got {}", self.bg_tolerance_px));
        }
        if !(0.0..=1.0).contains(&self.dropout_prob) {
            return Err(format!("depth.dropout_prob must be in [0, 1], got {}", self.dropout_prob));
        }
        self.camera.model().map(|_| ()).map_err(|e| format!("depth.camera: {e}"))
    }
}

/// The depth sensor.
#[derive(Debug, Clone)]
pub struct DepthCamera {
    cfg: DepthConfig,
    renderer: Renderer,
    rng: ChaCha8Rng,
    seq: u32,
}

impl DepthCamera {
    /// `cfg` must have passed [`DepthConfig::validate`].
    pub fn new(cfg: &DepthConfig, seed: u64) -> Result<Self, String> {
        let model = cfg.camera.model()?;
        let mut renderer = Renderer::new(model, cfg.bg_tolerance_px);
        renderer.set_depth_only(true);
        Ok(DepthCamera { cfg: cfg.clone(), renderer, rng: ChaCha8Rng::seed_from_u64(seed), seq: 0 })
    }

    pub fn model(&self) -> &CameraModel {
        self.renderer.model()
    }

    pub fn config(&self) -> &DepthConfig {
        &self.cfg
    }

    /// Renders one image at `t_us` from the camera pose into `depth_mm` (resized, reused).
    pub fn capture(
        &mut self,
        t_us: u64,
        pose: &(Vector3<f64>, UnitQuaternion<f64>),
        scene: &Scene,
        depth_mm: &mut Vec<u16>,
    ) -> DepthImageHeader {
        self.renderer.render(pose, scene);
        let frame = self.renderer.frame();
        depth_mm.clear();
        let (lo, hi, k, drop) =
            (self.cfg.range_min_m, self.cfg.range_max_m, self.cfg.noise_k_per_m, self.cfg.dropout_prob);
        depth_mm.extend(frame.depth_m.iter().map(|&z| {
            let z = z as f64;
            if !z.is_finite() || (drop > 0.0 && self.rng.random::<f64>() < drop) {
                return DEPTH_INVALID;
            }
            let n: f64 = if k > 0.0 { StandardNormal.sample(&mut self.rng) } else { 0.0 };
            let noisy = z + k * z * z * n;
            if noisy < lo || noisy > hi { DEPTH_INVALID } else { ((noisy * 1000.0).round() as u16).max(1) }
        }));
        let m = self.renderer.model();
        let q = pose.1.quaternion();
        let header = DepthImageHeader {
            width: m.width as u16,
            height: m.height as u16,
            seq: self.seq,
            t_us,
            intrinsics: CameraIntrinsics {
                fx: m.intrinsics.fx as f32,
                fy: m.intrinsics.fy as f32,
                cx: m.intrinsics.cx as f32,
                cy: m.intrinsics.cy as f32,
            },
            pose: CameraPose {
                pos_ned_m: [pose.0.x, pose.0.y, pose.0.z],
                q_cam_to_ned_wxyz: [q.w, q.i, q.j, q.k],
            },
        };
        self.seq = self.seq.wrapping_add(1);
        header
    }
}
