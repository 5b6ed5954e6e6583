//! A gate's silhouette timed within a render interval ([`crate::camera::render::edge_timing`]):
//! against the exact geometry, and event streams sampled coarser against one sampled every 0.1 px.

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
                // Untimed, or a silhouette that moved ≤ 1 px crossed it mid-interval.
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
        // Measured: mean 0.004 and 0.005, p99 0.015 and 0.017 of the interval (the sub-steps
        // alone allow ±0.008).
        assert!(mean < 0.012 && p99 < 0.03, "{name}: crossing time error mean {mean:.4}, p99 {p99:.4}");
    }
}

/// How [`sweep`] samples the scene.
#[derive(Debug, Clone, Copy)]
struct Sampling {
    /// Image motion of the gate per sample, px (horizontal: 4 m/s at 2 m is `2·f_x` px/s).
    px_per_sample: f64,
    /// Silhouettes timed within a sample.
    timing: bool,
}

/// How long [`sweep`] lasts, µs.
const SWEEP_US: u64 = 60_000;

/// Clean-DVS events of `cam` seeing the gate slide (4 m/s) and sink (1 m/s) 2 m ahead for
/// [`SWEEP_US`], sampled as `s` says (and at the end). `flat`: the tube evenly lit (ambient
/// only), so that only its silhouettes make events.
fn sweep(cam: CameraModel, s: Sampling, flat: bool) -> (Vec<RawEvent>, u64) {
    let interval_us = ((s.px_per_sample / (2.0 * cam.intrinsics.fx) * 1e6) as u64).max(1);
    let pose = cam.pose_in_world(&hovering(Vector3::new(0.0, 0.0, -1.5)));
    let mut r = Renderer::new(cam, 0.02);
    r.set_edge_timing(s.timing);
    let mut dvs = DvsEmulator::new(DvsConfig::clean(), cam.width, cam.height, 1);
    let mut out = Vec::new();
    let times = (0..SWEEP_US).step_by(interval_us as usize).chain([SWEEP_US]);
    for t_us in times {
        let t = t_us as f64 * 1e-6;
        let mut scene = scene_at(-0.3 + 4.0 * t, -1.5 + 1.0 * t, Vector3::x());
        if flat {
            let l = &mut scene.lighting;
            (l.ambient, l.diffuse) = (l.ambient + 0.5 * l.diffuse, 0.0);
        }
        r.render(&pose, &scene);
        let (frame, changed) = r.output();
        dvs.process(t_us, frame, changed, &mut out);
    }
    (out, interval_us)
}

/// The mean event time of each pixel and polarity, µs: where its change is centred (the
/// first event's time also depends on how long the change is taken to last, which the
/// reference's point sampling shortens).
fn mean_times(events: &[RawEvent]) -> HashMap<(u16, u16, bool), u64> {
    let mut sums: HashMap<(u16, u16, bool), (u64, u64)> = HashMap::new();
    for e in events {
        let s = sums.entry((e.x, e.y, e.on)).or_default();
        *s = (s.0 + e.t_us, s.1 + 1);
    }
    sums.into_iter().map(|(k, (sum, n))| (k, sum / n)).collect()
}

/// How far `events` put each pixel's mean event time from `reference`'s, µs, sorted, over
/// the pixels of `reference`'s; at least 90 % of the reference's pixels must fire.
pub(super) fn pixel_errors(reference: &[RawEvent], events: &[RawEvent]) -> Vec<u64> {
    let want = mean_times(reference);
    let got = mean_times(events);
    let mut e: Vec<u64> = got.iter().filter_map(|(k, &t)| want.get(k).map(|&w| t.abs_diff(w))).collect();
    e.sort_unstable();
    assert!(e.len() * 10 > want.len() * 9, "{} of {} pixels fire in both", e.len(), want.len());
    e
}

/// Median and p90 of [`pixel_errors`], µs.
fn timing_errors(reference: &[RawEvent], events: &[RawEvent]) -> (u64, u64) {
    let e = pixel_errors(reference, events);
    (e[e.len() / 2], e[e.len() * 9 / 10])
}

/// A stream sampled every 0.1 px of gate motion, the reference of the tests below.
const FINE: Sampling = Sampling { px_per_sample: 0.1, timing: true };

#[test]
fn an_evenly_lit_gates_edges_are_timed_to_a_small_part_of_the_interval() {
    // The defaults sample 346×260 every ~1.2 px (a tenth of the 12-px tube) and 1280×720
    // every 4 px. With only silhouettes making events, every pixel changes by the same
    // amount however it is sampled, so what differs is when.
    for (cam, px) in [(CameraModel::davis346(), 1.2), (CameraModel::hd1280(), 4.0)] {
        let (reference, _) = sweep(cam, FINE, true);
        let (events, interval_us) = sweep(cam, Sampling { px_per_sample: px, timing: true }, true);
        let (median, p90) = timing_errors(&reference, &events);
        // Measured: 346×260 47 / 188 µs of a 2464 µs interval, 1280×720 23 / 102 µs of
        // 2220 µs. Ramps shifted inside the interval instead of centred on the crossing gave
        // 568 / 1093 and 54 / 287 µs.
        let (m, p) = (median as f64 / interval_us as f64, p90 as f64 / interval_us as f64);
        assert!(m < 0.04 && p < 0.15, "{}: {median} / {p90} µs of a {interval_us} µs interval", cam.width);
        let (n, n_ref) = (events.len() as f64, reference.len() as f64);
        assert!((n / n_ref - 1.0).abs() < 0.002, "{}: {n} events vs {n_ref}", cam.width);
    }
}

#[test]
fn events_keep_their_timing_at_four_pixels_of_motion_per_sample() {
    // 1280×720: ~1800 px/s of image motion, the tube 45 px wide and shaded, so pixels inside
    // it change too. The previous default sampled every ~1 px, the default now every ~4 px.
    let cam = CameraModel::hd1280();
    let (reference, _) = sweep(cam, FINE, false);
    let (one, _) = sweep(cam, Sampling { px_per_sample: 1.0, timing: true }, false);
    let (timed, interval_us) = sweep(cam, Sampling { px_per_sample: 4.0, timing: true }, false);
    let (untimed, _) = sweep(cam, Sampling { px_per_sample: 4.0, timing: false }, false);
    let (one_px, four_px) = (timing_errors(&reference, &one), timing_errors(&reference, &timed));
    let untimed_err = timing_errors(&reference, &untimed);
    // Measured (median, p90 of the per-pixel mean event time's error): 1 px 10/53 µs, 4 px
    // timed 53/181 µs, 4 px untimed 256/1083 µs (ramps shifted inside the interval instead of
    // centred on the crossing: 52/232 and 66/331 µs); the interval at 4 px is 2220 µs.
    assert!(
        four_px.0 * 25 < interval_us && four_px.1 * 8 < interval_us,
        "4 px timed: {four_px:?} µs of a {interval_us} µs interval"
    );
    assert!(one_px.0 <= four_px.0 && one_px.1 <= four_px.1, "finer is no worse: {one_px:?}, {four_px:?}");
    assert!(
        four_px.0 * 3 <= untimed_err.0 && four_px.1 * 3 <= untimed_err.1,
        "timing must help: {four_px:?} µs timed, {untimed_err:?} µs untimed"
    );
    // Coarser samples miss the brightness excursions within an interval (the shading of the
    // tube passing a pixel): measured −0.9 % of the reference's events at 1 px, −2.9 % at 4 px.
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
