//! The background cache's tolerance (`bg_tolerance_px`) against re-rendering every row at
//! every sample, and against how faithful the sampling itself is to a fast-moving background.
//!
//! A cached row is re-rendered once the camera has moved it by more than the tolerance
//! `δ`, and its change is then taken to happen within that sample's interval: in slow motion
//! its events come late, by up to `δ` of image motion. The sampling of a fast-moving
//! background (`max_px_per_step`, 1 px of motion per sample) misplaces events too, because
//! log intensity is interpolated linearly over that pixel of motion. Both errors are
//! measured here in pixels of image motion (the error in µs times the image speed), which is
//! what makes a slow and a fast stream comparable.

use nalgebra::{UnitQuaternion, Vector3};

use super::edge_timing::pixel_errors;
use super::hovering;
use crate::camera::dvs::{DvsConfig, DvsEmulator, RawEvent};
use crate::camera::model::CameraModel;
use crate::camera::rate::RenderRateConfig;
use crate::camera::render::Renderer;
use crate::camera::scene::Scene;
use crate::world::{World, WorldConfig};

/// The default room without gates.
fn room() -> Scene {
    let w = World::new(&WorldConfig {
        gates: vec![],
        room: Some(Default::default()),
        walls: vec![],
        texture_seed: 4,
    })
    .expect("world");
    Scene::from_world_at(&w, 0.0)
}

/// Clean-DVS events of `cam` hovering at 1.5 m and turning (yaw) at `px_s` pixels per second
/// of image motion at the image centre for `duration_us`, sampled every `interval_us` (and at
/// the end) with the background cache's tolerance `tol_px`.
fn turn(cam: CameraModel, tol_px: f64, px_s: f64, interval_us: u64, duration_us: u64) -> Vec<RawEvent> {
    let scene = room();
    let yaw_rad_s = px_s / cam.intrinsics.fx;
    let mut r = Renderer::new(cam, tol_px);
    let mut dvs = DvsEmulator::new(DvsConfig::clean(), cam.width, cam.height, 1);
    let mut out = Vec::new();
    for t_us in (0..duration_us).step_by(interval_us as usize).chain([duration_us]) {
        let mut st = hovering(Vector3::new(0.0, 0.0, -1.5));
        st.att_frd_to_ned = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw_rad_s * t_us as f64 * 1e-6);
        r.render(&cam.pose_in_world(&st), &scene);
        let (frame, changed) = r.output();
        dvs.process(t_us, frame, changed, &mut out);
    }
    out
}

/// How far `events` put each pixel's mean event time from `reference`'s, in px of image
/// motion at `px_s`: (mean, median, p90).
fn errors_px(reference: &[RawEvent], events: &[RawEvent], px_s: f64) -> (f64, f64, f64) {
    let e = pixel_errors(reference, events);
    let px = |us: u64| us as f64 * 1e-6 * px_s;
    let mean_us = e.iter().sum::<u64>() as f64 / e.len() as f64;
    (mean_us * 1e-6 * px_s, px(e[e.len() / 2]), px(e[e.len() * 9 / 10]))
}

#[test]
fn slow_motion_through_the_background_cache_is_timed_better_than_fast_motion_is_sampled() {
    let rate = RenderRateConfig::default();
    let tol = rate.bg_tolerance_px;
    // The samples of the benchmark's scene: the gate sets them ~2.5 ms apart.
    let interval_us = 2500;
    for (cam, fast_us) in [(CameraModel::davis346(), 100_000), (CameraModel::hd1280(), 50_000)] {
        let name = cam.width;
        // Slow: a 2.4 px/s turn for 1 s, re-rendered every ~20 ms at δ = 0.05 px.
        let slow_px_s = 2.43;
        let exact = turn(cam, 0.0, slow_px_s, interval_us, 1_000_000);
        let cached = turn(cam, tol, slow_px_s, interval_us, 1_000_000);
        let coarse = turn(cam, 4.0 * tol, slow_px_s, interval_us, 1_000_000);
        let slow = errors_px(&exact, &cached, slow_px_s);
        let slow_coarse = errors_px(&exact, &coarse, slow_px_s);
        // Fast: `max_px_per_step` of motion per sample against a tenth of it.
        let fast_px_s = rate.max_px_per_step / (interval_us as f64 * 1e-6);
        let fine = turn(cam, tol, fast_px_s, interval_us / 10, fast_us);
        let sampled = turn(cam, tol, fast_px_s, interval_us, fast_us);
        let fast = errors_px(&fine, &sampled, fast_px_s);
        // Measured (mean / median / p90, px), δ = 0.05: 346×260 slow 0.029 / 0.028 / 0.045
        // against fast 0.25 / 0.044 / 0.32; 1280×720 slow 0.030 / 0.030 / 0.043 against fast
        // 0.071 / 0.007 / 0.27 (the fast median is smaller: most pixels' log intensity is
        // near-linear over a pixel of motion, a tenth of them far from it). At 4δ: 0.10 /
        // 0.10 / 0.18 at both.
        assert!(
            slow.0 < 0.6 * fast.0 && slow.2 < 0.5 * fast.2,
            "{name}: slow {slow:?} px against fast {fast:?} px"
        );
        // No event is late by much more than δ of motion (the reference's own samples are
        // 0.006 px apart), and the error follows the tolerance.
        assert!(slow.2 < 1.2 * tol, "{name}: slow {slow:?} px with δ {tol} px");
        assert!(slow_coarse.0 > 2.0 * slow.0, "{name}: δ {tol}: {slow:?}, 4δ: {slow_coarse:?}");
        // Late, not lost: what is missing is the last partial step of the turn, not rendered.
        for (what, n) in [("δ", cached.len()), ("4δ", coarse.len())] {
            let ratio = n as f64 / exact.len() as f64;
            assert!((0.97..=1.0).contains(&ratio), "{name}: {what}: {n} events vs {}", exact.len());
        }
    }
}
