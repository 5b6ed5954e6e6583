//! The depth camera: z-depth of the same scene, with a stereo-like noise model.
//!
//! Each frame is a full render at the depth camera's own resolution (default 320×240, 87°
//! horizontal field of view as an Intel RealSense D435's depth stream, 30 Hz). Depth along
//! the optical axis gets Gaussian noise of σ = k·z² (stereo: σ_z = z²·σ_disparity/(f·b); a
//! D435 at 848 px, 50 mm baseline and 0.08 px disparity noise gives k ≈ 0.0025 /m, the
//! default), is rounded to millimetres and marked [`DEPTH_INVALID`](neuronav_protocol::depth::DEPTH_INVALID) where nothing is hit,
//! where it falls outside `[range_min_m, range_max_m]`, and at random dropout pixels. Seeded:
//! the same seed and scene give the same image. Not modelled: edge flying pixels, IR speckle.
//!
//! The per-pixel work ([`noise`]: a counter-based hash per pixel, a Gaussian from an
//! exact-variance quantile table, f32 arithmetic) costs ~0.9 ns per pixel with AVX2 (1.5 on
//! SSE2), a still-scene capture ~1.5 ns per pixel (was ~15 ns with a ChaCha8 stream and
//! `StandardNormal`); the depth-only background render it follows when the camera moved is
//! [`super::background`]'s (~1.4 ns per pixel at 346×260).

pub mod noise;

use nalgebra::{UnitQuaternion, Vector3};
use neuronav_protocol::depth::{CameraIntrinsics, CameraPose, DepthImageHeader};
use serde::{Deserialize, Serialize};

use super::config::{CameraPreset, CameraSpec};
use super::model::CameraModel;
use super::render::Renderer;
use super::scene::Scene;
use noise::{DepthNoise, NoiseParams};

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
    noise: DepthNoise,
    seq: u32,
}

impl DepthCamera {
    /// A depth camera for `cfg`, or why `cfg` is invalid ([`DepthConfig::validate`]).
    pub fn new(cfg: &DepthConfig, seed: u64) -> Result<Self, String> {
        cfg.validate()?;
        let model = cfg.camera.model()?;
        let mut renderer = Renderer::new(model, cfg.bg_tolerance_px);
        renderer.set_depth_only(true);
        Ok(DepthCamera { cfg: cfg.clone(), renderer, noise: DepthNoise::new(seed), seq: 0 })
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
        let params = NoiseParams {
            range_min_m: self.cfg.range_min_m,
            range_max_m: self.cfg.range_max_m,
            noise_k_per_m: self.cfg.noise_k_per_m,
            dropout_prob: self.cfg.dropout_prob,
        };
        self.noise.apply(self.seq, &self.renderer.frame().depth_m, &params, depth_mm);
        let m = self.renderer.model();
        // The wire format puts pixel centres at integers (OpenCV).
        let k = m.intrinsics.to_opencv();
        let q = pose.1.quaternion();
        let header = DepthImageHeader {
            width: m.width as u16,
            height: m.height as u16,
            seq: self.seq,
            t_us,
            intrinsics: CameraIntrinsics {
                fx: k.fx as f32,
                fy: k.fy as f32,
                cx: k.cx as f32,
                cy: k.cy as f32,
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

#[cfg(test)]
mod tests {
    use nalgebra::Vector3;
    use neuronav_protocol::depth::DEPTH_INVALID;

    use super::*;
    use crate::vehicle::VehicleState;
    use crate::world::Wall;
    use crate::world::geometry::Aabb;

    /// A wall across the whole view `z_m` ahead (no floor in view).
    fn wall_scene(z_m: f64) -> Scene {
        Scene {
            walls: vec![Wall {
                aabb: Aabb {
                    min_ned: Vector3::new(z_m, -100.0, -100.0),
                    max_ned: Vector3::new(z_m + 1.0, 100.0, 100.0),
                },
                texture_seed: 1,
            }],
            floor_down_m: 1e3,
            ..Scene::default()
        }
    }

    #[test]
    fn an_invalid_config_is_refused() {
        // 65.535 m is the most a u16 of millimetres holds: a longer range would wrap.
        let cfg = DepthConfig { range_max_m: 100.0, ..DepthConfig::default() };
        assert!(DepthCamera::new(&cfg, 1).unwrap_err().contains("range"));
        let cfg = DepthConfig { noise_k_per_m: f64::NAN, ..DepthConfig::default() };
        assert!(DepthCamera::new(&cfg, 1).is_err());
    }

    /// Back-projecting the published pixels as the wire format says (pixel centres at
    /// integer coordinates) puts a wall's vertical edge where it is: the first pixel on the
    /// wall lands on it, the one before it off it.
    #[test]
    fn published_intrinsics_back_project_pixels_where_the_scene_is() {
        let cfg = DepthConfig { noise_k_per_m: 0.0, dropout_prob: 0.0, ..DepthConfig::default() };
        let mut cam = DepthCamera::new(&cfg, 2).unwrap();
        let st = VehicleState::at_rest(Vector3::new(0.0, 0.0, -1.5));
        let pose = cam.model().pose_in_world(&st);
        let k = cam.model().intrinsics;
        // The wall's left edge 4 m ahead, a quarter pixel left of a pixel's centre: column
        // 170's ray (centre u = 170.5 in the renderer's coordinates) is the first to hit it.
        let z = 4.0;
        let edge_east_m = (170.25 - k.cx) / k.fx * z;
        let scene = Scene {
            walls: vec![Wall {
                aabb: Aabb {
                    // Thin, so that its side face (seen from the camera's left) is not in view.
                    min_ned: Vector3::new(z, edge_east_m, -100.0),
                    max_ned: Vector3::new(z + 1e-3, 100.0, 100.0),
                },
                texture_seed: 1,
            }],
            floor_down_m: 1e3,
            ..Scene::default()
        };
        let mut img = Vec::new();
        let h = cam.capture(0, &pose, &scene, &mut img);
        let w = h.width as usize;
        assert_eq!((h.intrinsics.cx, h.intrinsics.cy), (159.5, 119.5), "centred: ((w − 1)/2, (h − 1)/2)");
        let row = &img[120 * w..121 * w];
        let first = row.iter().position(|&d| d != DEPTH_INVALID).unwrap();
        assert_eq!(first, 170);
        let east_at = |col: usize| {
            let p = h.intrinsics.unproject(col as f32, 120.0, z as f32);
            let q = &h.pose.q_cam_to_ned_wxyz;
            let r = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]));
            (r * Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64)).y + h.pose.pos_ned_m[1]
        };
        let (on, off) = (east_at(first), east_at(first - 1));
        assert!(off < edge_east_m && edge_east_m <= on, "edge at {edge_east_m} m: pixels at {off}, {on}");
    }

    #[test]
    fn noise_sigma_and_dropout_fraction_on_a_flat_wall() {
        let cfg = DepthConfig { dropout_prob: 0.05, ..DepthConfig::default() };
        let mut cam = DepthCamera::new(&cfg, 11).unwrap();
        let st = VehicleState::at_rest(Vector3::new(0.0, 0.0, -1.5));
        let pose = cam.model().pose_in_world(&st);
        let z = 3.0;
        let scene = wall_scene(z);
        let (mut valid, mut total, mut sum, mut sum2) = (0usize, 0usize, 0.0, 0.0);
        let mut img = Vec::new();
        let mut first = Vec::new();
        for f in 0..4 {
            cam.capture(f * 33_333, &pose, &scene, &mut img);
            if f == 0 {
                first = img.clone();
            }
            total += img.len();
            for &d in img.iter().filter(|&&d| d != DEPTH_INVALID) {
                valid += 1;
                let e = d as f64 / 1000.0 - z;
                sum += e;
                sum2 += e * e;
            }
        }
        assert_ne!(first, img, "each frame draws new noise");
        let drop = 1.0 - valid as f64 / total as f64;
        // Binomial: sd of the fraction = √(p(1−p)/n) ≈ 4e-4 for n = 307 200.
        assert!((drop - 0.05).abs() < 2e-3, "dropout fraction {drop}");
        let mean = sum / valid as f64;
        let sd = (sum2 / valid as f64 - mean * mean).sqrt();
        let sigma = cfg.noise_k_per_m * z * z;
        // mm rounding adds 1/12 mm² of variance: √(σ² + 1e-6/12).
        let want = (sigma * sigma + 1e-6 / 12.0).sqrt();
        assert!(mean.abs() < 2e-4, "mean error {mean}");
        assert!((sd / want - 1.0).abs() < 0.01, "sd {sd} vs {want}");
    }

    #[test]
    fn same_seed_same_images_and_no_noise_without_k_or_dropout() {
        let cfg = DepthConfig { noise_k_per_m: 0.0, dropout_prob: 0.0, ..DepthConfig::default() };
        let st = VehicleState::at_rest(Vector3::new(0.0, 0.0, -1.5));
        let scene = wall_scene(2.5);
        let mut cam = DepthCamera::new(&cfg, 3).unwrap();
        let pose = cam.model().pose_in_world(&st);
        let mut img = Vec::new();
        cam.capture(0, &pose, &scene, &mut img);
        assert!(img.iter().all(|&d| d == 2500), "exact depth, mm");
        let noisy = DepthConfig::default();
        let (mut a, mut b) = (Vec::new(), Vec::new());
        DepthCamera::new(&noisy, 3).unwrap().capture(0, &pose, &scene, &mut a);
        DepthCamera::new(&noisy, 3).unwrap().capture(0, &pose, &scene, &mut b);
        assert_eq!(a, b);
    }
}
