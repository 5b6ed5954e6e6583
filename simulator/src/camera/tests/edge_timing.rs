//! A gate's silhouette timed within a render interval ([`crate::camera::render::edge_timing`]):
//! against the exact geometry, and event streams sampled 16× coarser against a fine one.

use std::collections::HashMap;

use nalgebra::{Unit, Vector3};

use super::{hovering, ring_scene};
use crate::camera::dvs::{DvsConfig, DvsEmulator, RawEvent};
use crate::camera::model::CameraModel;
use crate::camera::render::Renderer;
use crate::camera::scene::Scene;

/// The ring 2 m ahead at `(east, down)`, its axis `axis_ned`.
fn scene_at(east_m: f64, down_m: f64, axis_ned: Vector3<f64>) -> Scene {
    let mut s = ring_scene(Vector3::new(2.0, east_m, down_m));
    s.gates[0].torus.axis_ned = Unit::new_normalize(axis_ned);
    s
}

/// Per pixel: the gate is nearer than the background.
fn covered(depth: &[f32], bg: &[f32]) -> Vec<bool> {
    depth.iter().zip(bg).map(|(d, b)| d < b).collect()
}

#[test]
fn swept_pixels_are_timed_where_the_exact_silhouette_crosses_them() {
    let cam = CameraModel::davis346();
    let pose = cam.pose_in_world(&hovering(Vector3::new(0.0, 0.0, -1.5)));
    for (name, axis, motion_m) in [
        ("head-on, sideways", Vector3::x(), Vector3::new(1.0, 0.0, 0.0)),
        ("tilted, diagonal", Vector3::new(1.0, 0.4, 0.15), Vector3::new(0.8, 0.6, 0.0)),
    ] {
        // About 4 px of image motion at 2 m.
        let step = motion_m * (4.0 * 2.0 / cam.intrinsics.fx);
        let at = |f: f64| scene_at(-0.3 + step.x * f, -1.5 + step.y * f, axis);
        let mut bare = Renderer::new(cam, 0.0);
        let mut empty = at(0.0);
        empty.gates.clear();
        bare.render(&pose, &empty);
        let bg = bare.frame().depth_m.clone();
        // The exact coverage at 64 sub-steps: when each pixel first changes.
        const SUB: usize = 64;
        let mut fine = Renderer::new(cam, 0.0);
        fine.render(&pose, &at(0.0));
        let start = covered(&fine.frame().depth_m, &bg);
        let mut flip = vec![None; start.len()];
        for k in 1..=SUB {
            fine.render(&pose, &at(k as f64 / SUB as f64));
            for (i, now) in covered(&fine.frame().depth_m, &bg).into_iter().enumerate() {
                if now != start[i] && flip[i].is_none() {
                    flip[i] = Some(k);
                }
            }
        }
        // Two renders a whole step apart.
        let mut r = Renderer::new(cam, 0.02);
        r.render(&pose, &at(0.0));
        let before = r.stats();
        r.render(&pose, &at(1.0));
        let (f, after) = (r.frame(), r.stats());
        let end = covered(&f.depth_m, &bg);
        let (mut swept, mut whole, mut errors) = (0u64, 0u64, Vec::new());
        for i in 0..end.len() {
            if end[i] == start[i] {
                assert_eq!((f.ramp_start[i], f.ramp_end[i]), (0.0, 1.0), "{name}: pixel {i} not swept");
                continue;
            }
            swept += 1;
            let (a, b) = (f.ramp_start[i] as f64, f.ramp_end[i] as f64);
            if (a, b) == (0.0, 1.0) {
                // Untimed, or a silhouette that moved ≤ 1 px across this pixel.
                whole += 1;
                continue;
            }
            let k = flip[i].expect("a swept pixel changes on the way");
            // The change happened between sub-steps k − 1 and k.
            let (lo, hi) = ((k - 1) as f64 / SUB as f64, k as f64 / SUB as f64);
            assert!(
                lo <= b + 0.02 && a - 0.02 <= hi,
                "{name}: pixel {i}: ramp {a}..{b}, crossed in {lo}..{hi}"
            );
            if a > 0.0 && b < 1.0 {
                errors.push(((a + b) / 2.0 - (lo + hi) / 2.0).abs());
            }
        }
        assert_eq!(after.swept_px - before.swept_px, swept, "{name}: swept pixels counted");
        let untimed = after.untimed_px - before.untimed_px;
        assert!(swept > 1000, "{name}: {swept} swept pixels");
        assert!(untimed * 100 <= swept, "{name}: {untimed} of {swept} swept pixels untimed");
        assert!(whole * 20 <= swept, "{name}: {whole} of {swept} swept pixels over the whole interval");
        errors.sort_by(f64::total_cmp);
        let p99 = errors[errors.len() * 99 / 100];
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        // Measured: mean 0.006 and 0.006, p99 0.018 and 0.019 of the interval (the sub-steps
        // alone allow ±0.008).
        assert!(mean < 0.012 && p99 < 0.03, "{name}: crossing time error mean {mean:.4}, p99 {p99:.4}");
    }
}

/// Clean-DVS events of `cam` seeing the gate slide (4 m/s) and sink (1 m/s) 2 m ahead for
/// 40 ms, rendered every `interval_us`, with or without edge timing.
fn sweep_events_on(cam: CameraModel, interval_us: u64, timing: bool) -> Vec<RawEvent> {
    let pose = cam.pose_in_world(&hovering(Vector3::new(0.0, 0.0, -1.5)));
    let mut r = Renderer::new(cam, 0.02);
    r.set_edge_timing(timing);
    let mut dvs = DvsEmulator::new(DvsConfig::clean(), cam.width, cam.height, 1);
    let mut out = Vec::new();
    for t_us in (0..=40_000).step_by(interval_us as usize) {
        let t = t_us as f64 * 1e-6;
        r.render(&pose, &scene_at(-0.3 + 4.0 * t, -1.5 + 1.0 * t, Vector3::x()));
        let (frame, changed) = r.output();
        dvs.process(t_us, frame, changed, &mut out);
    }
    out
}

/// The mean event time of each pixel and polarity, µs: where its change is centred (the
/// first event's time also depends on how long the change is taken to last, which the
/// reference's point sampling at 0.25 px shortens).
fn mean_times(events: &[RawEvent]) -> HashMap<(u16, u16, bool), u64> {
    let mut sums: HashMap<(u16, u16, bool), (u64, u64)> = HashMap::new();
    for e in events {
        let s = sums.entry((e.x, e.y, e.on)).or_default();
        *s = (s.0 + e.t_us, s.1 + 1);
    }
    sums.into_iter().map(|(k, (sum, n))| (k, sum / n)).collect()
}

#[test]
fn events_keep_their_timing_at_four_pixels_of_motion_per_sample() {
    // 1280×720: ~1850 px/s of image motion, the tube 45 px wide. The reference samples every
    // 0.28 px; the previous default every ~1 px; the default now every ~4 px.
    let cam = CameraModel::hd1280();
    let reference = sweep_events_on(cam, 150, true);
    let want = mean_times(&reference);
    let errors = |events: &[RawEvent]| {
        let got = mean_times(events);
        let mut e: Vec<u64> = got.iter().filter_map(|(k, &t)| want.get(k).map(|&w| t.abs_diff(w))).collect();
        e.sort_unstable();
        assert!(e.len() * 10 > want.len() * 9, "{} of {} pixels fire in both", e.len(), want.len());
        (e[e.len() / 2], e[e.len() * 9 / 10])
    };
    let one = sweep_events_on(cam, 550, true);
    let one_px = errors(&one);
    let timed = sweep_events_on(cam, 2200, true);
    let four_px = errors(&timed);
    let untimed = errors(&sweep_events_on(cam, 2200, false));
    // Measured (median, p90 of the per-pixel mean event time's error): 1 px 51/235 µs, 4 px
    // timed 62/338 µs, 4 px untimed 250/1081 µs.
    assert!(
        four_px.0 * 2 <= one_px.0 * 3 && four_px.1 <= one_px.1 * 2,
        "4 px timed {four_px:?} µs against 1 px {one_px:?} µs"
    );
    assert!(
        four_px.0 * 3 <= untimed.0 && four_px.1 * 2 <= untimed.1,
        "timing must help: {four_px:?} µs timed, {untimed:?} µs untimed"
    );
    // Coarser samples miss the brightness excursions within an interval (the shading of the
    // tube passing a pixel): measured −1.6 % of the reference's events at 1 px, −3.5 % at 4 px.
    let (n_ref, n) = (reference.len() as f64, timed.len() as f64);
    assert!(n < n_ref && n > 0.95 * n_ref, "{n} events vs {n_ref} in the reference");
    assert!(n > 0.97 * one.len() as f64, "{n} events vs {} at 1 px", one.len());
}

#[test]
fn timing_can_be_switched_off_and_on_again() {
    let cam = CameraModel::davis346();
    let pose = cam.pose_in_world(&hovering(Vector3::new(0.0, 0.0, -1.5)));
    let step = 4.0 * 2.0 / cam.intrinsics.fx;
    let at = |k: f64| scene_at(-0.3 + step * k, -1.5, Vector3::x());
    let timed_px = |r: &Renderer| {
        let f = r.frame();
        f.ramp_start.iter().zip(&f.ramp_end).filter(|&(&a, &b)| (a, b) != (0.0, 1.0)).count()
    };
    let mut r = Renderer::new(cam, 0.02);
    r.render(&pose, &at(0.0));
    r.render(&pose, &at(1.0));
    assert!(timed_px(&r) > 1000, "timed");
    r.set_edge_timing(false);
    r.render(&pose, &at(2.0));
    assert_eq!(timed_px(&r), 0, "off: every pixel over the whole interval");
    r.set_edge_timing(true);
    let before = r.stats();
    r.render(&pose, &at(3.0));
    assert_eq!(timed_px(&r), 0, "nothing to compare with yet");
    assert_eq!(r.stats().swept_px - before.swept_px, r.stats().untimed_px - before.untimed_px);
    r.render(&pose, &at(4.0));
    // The same sweep as the first one, four steps on.
    let mut fresh = Renderer::new(cam, 0.02);
    fresh.render(&pose, &at(3.0));
    fresh.render(&pose, &at(4.0));
    assert_eq!(r.frame().ramp_start, fresh.frame().ramp_start);
    assert_eq!(r.frame().ramp_end, fresh.frame().ramp_end);
}
