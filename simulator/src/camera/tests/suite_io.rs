//! The sensor suite over a real world: determinism, protocol round trips, depth noise.

use nalgebra::Vector3;
use neuronav_protocol::depth::{DEPTH_INVALID, DepthImageView, encode_depth_image};
use neuronav_protocol::events::{EventBatchView, encode_event_batch};

use super::hovering;
use crate::camera::bbox::gate_bbox_px;
use crate::camera::config::{DvsPreset, SensorsConfig};
use crate::camera::suite::{SensorOutputs, SensorSuite, SuiteStats};
use crate::world::{GateConfig, WallConfig, World, WorldConfig};

fn world(speed_m_s: f64, depth_m: f64) -> World {
    World::new(&WorldConfig {
        gates: vec![GateConfig { speed_m_s, ..GateConfig::at_depth(depth_m) }],
        room: None,
        walls: vec![],
        texture_seed: 4,
    })
    .unwrap()
}

/// Runs `n` physics steps of 1 ms with a hovering vehicle; returns every batch and depth image.
fn run(
    cfg: &SensorsConfig,
    seed: u64,
    w: &mut World,
    n: u32,
) -> (Vec<(neuronav_protocol::events::EventBatchHeader, Vec<neuronav_protocol::events::Event>)>, usize) {
    let st = hovering(Vector3::new(0.0, 0.0, -1.5));
    let mut suite = SensorSuite::new(cfg, seed).unwrap();
    let mut out = SensorOutputs::default();
    let mut all = Vec::new();
    let mut depth_frames = 0;
    for k in 0..=n {
        let t = k as f64 * 1e-3;
        w.advance_to(t);
        suite.step(t, &st, w, &mut out);
        all.extend(out.event_batches.iter().cloned());
        depth_frames += out.depth.is_some() as usize;
    }
    (all, depth_frames)
}

#[test]
fn still_camera_still_world_clean_gives_no_events_and_batches_tile_time() {
    let mut cfg = SensorsConfig::default();
    cfg.dvs.model.preset = DvsPreset::Clean;
    cfg.dvs.render.sample_at_batch_end = true;
    let (batches, depth) = run(&cfg, 1, &mut world(0.0, 3.0), 200);
    assert_eq!(batches.len(), 200);
    assert!(batches.iter().all(|b| b.1.is_empty()));
    for (k, (h, _)) in batches.iter().enumerate() {
        assert_eq!((h.seq, h.t_start_us, h.span_us), (k as u32, k as u64 * 1000, 1000));
    }
    assert_eq!(depth, 7, "30 Hz over 0.2 s: frames at 0, 33, 67, 100, 133, 167, 200 ms");
    // Sampling only as the motion needs (the default; 200 Hz here): batches still tile time,
    // some come out late.
    cfg.dvs.render.sample_at_batch_end = false;
    let (lazy, _) = run(&cfg, 1, &mut world(0.0, 3.0), 203);
    assert!((200..=203).contains(&lazy.len()), "{}", lazy.len());
    for (k, (h, _)) in lazy.iter().enumerate() {
        assert_eq!((h.seq, h.t_start_us), (k as u32, k as u64 * 1000));
    }
}

/// The realistic preset as shipped, a still camera in the textured room with a still gate:
/// every event is noise (leak and shot noise at their configured rates), none is signal.
#[test]
fn still_camera_still_world_realistic_gives_only_noise_at_its_rates() {
    let cfg = SensorsConfig::default();
    assert_eq!(cfg.dvs.model.preset, DvsPreset::Realistic);
    let mut w = World::new(&WorldConfig {
        gates: vec![GateConfig { speed_m_s: 0.0, ..GateConfig::at_depth(3.0) }],
        room: Some(Default::default()),
        walls: vec![],
        texture_seed: 4,
    })
    .unwrap();
    let st = hovering(Vector3::new(0.0, 0.0, -1.5));
    let mut suite = SensorSuite::new(&cfg, 5).unwrap();
    let mut out = SensorOutputs::default();
    let mut events = 0u64;
    let dur_s = 3.0;
    for k in 0..=(dur_s * 1000.0) as u32 {
        let t = k as f64 * 1e-3;
        w.advance_to(t);
        suite.step(t, &st, &w, &mut out);
        events += out.event_batches.iter().map(|b| b.1.len() as u64).sum::<u64>();
    }
    let s = suite.stats().dvs;
    assert_eq!(s.signal_events, 0, "a still scene gives no signal events");
    // Every event released is noise (the last ms or so may still wait in the batcher).
    assert!(
        events <= s.noise_events && s.noise_events - events < 20,
        "{events} released, {} noise",
        s.noise_events
    );
    // 346×260 pixels, leak 0.01 Hz, shot 0.001 Hz × (1 − 0.25·I) with I in [0, 1].
    let m = cfg.dvs.model.resolve();
    let px = (346 * 260) as f64;
    let (lo, hi) = (
        px * dur_s * (m.leak_rate_hz + 0.75 * m.shot_noise_rate_hz),
        px * dur_s * (m.leak_rate_hz + m.shot_noise_rate_hz),
    );
    // ±4 σ of a Poisson count of ~3 000.
    let n = s.noise_events as f64;
    assert!(
        n > lo - 4.0 * lo.sqrt() && n < hi + 4.0 * hi.sqrt(),
        "noise events {n}, expected {lo:.0}–{hi:.0}"
    );
}

#[test]
fn moving_gate_events_lie_on_the_ring_decode_and_are_deterministic() {
    let mut cfg = SensorsConfig::default();
    cfg.dvs.model.preset = DvsPreset::Clean;
    let mut w = world(4.0, 2.0);
    let (batches, _) = run(&cfg, 7, &mut w, 100);
    let total: usize = batches.iter().map(|b| b.1.len()).sum();
    assert!(total > 1000, "a gate at 2 m moving 4 m/s makes many events: {total}");
    let cam = cfg.dvs.camera.model().unwrap();
    let pose = cam.pose_in_world(&hovering(Vector3::new(0.0, 0.0, -1.5)));
    let mut w2 = world(4.0, 2.0);
    let mut buf = Vec::new();
    for (h, ev) in &batches {
        // Every event lies within (a pixel of) the ring's box at the batch's time.
        let mut lo: Option<neuronav_protocol::monitor::BBoxPx> = None;
        for t in [h.t_start_us, h.t_start_us + h.span_us as u64] {
            w2.advance_to(t as f64 * 1e-6);
            let b = gate_bbox_px(&cam, &pose, &w2.gates()[0].torus()).unwrap();
            lo = Some(match lo {
                None => b,
                Some(a) => neuronav_protocol::monitor::BBoxPx {
                    x_min: b.x_min.min(a.x_min),
                    y_min: b.y_min.min(a.y_min),
                    x_max: b.x_max.max(a.x_max),
                    y_max: b.y_max.max(a.y_max),
                },
            });
        }
        let b = lo.unwrap();
        for e in ev {
            let (x, y) = (e.x as f64 + 0.5, e.y as f64 + 0.5);
            assert!(
                x >= b.x_min - 1.0 && x <= b.x_max + 1.0 && y >= b.y_min - 1.0 && y <= b.y_max + 1.0,
                "{e:?} outside {b:?}"
            );
        }
        encode_event_batch(h, ev, &mut buf).unwrap();
        let view = EventBatchView::parse(&buf).unwrap();
        assert_eq!(view.header(), h);
        assert!(view.iter().eq(ev.iter().copied()));
    }
    // Both polarities: the leading edge brightens (bright ring over dimmer floor/sky), the
    // trailing edge darkens.
    let on = batches
        .iter()
        .flat_map(|b| &b.1)
        .filter(|e| e.polarity == neuronav_protocol::events::Polarity::On)
        .count();
    assert!(on > total / 5 && on < total * 4 / 5, "{on} ON of {total}");
    // Same seed → same stream; realistic noise with another seed → a different one.
    let (again, _) = run(&cfg, 7, &mut world(4.0, 2.0), 100);
    assert_eq!(batches, again);
    let real = SensorsConfig::default();
    let (a, _) = run(&real, 1, &mut world(4.0, 2.0), 50);
    let (b, _) = run(&real, 1, &mut world(4.0, 2.0), 50);
    let (c, _) = run(&real, 2, &mut world(4.0, 2.0), 50);
    assert_eq!(a, b);
    assert_ne!(a, c);
}

#[test]
fn depth_camera_reads_a_wall_within_the_noise_model_and_decodes() {
    let mut w = World::new(&WorldConfig {
        gates: vec![],
        room: None,
        walls: vec![WallConfig {
            min_ned: [4.0, -30.0, -20.0],
            max_ned: [4.5, 30.0, 0.0],
            texture_seed: Some(1),
        }],
        texture_seed: 4,
    })
    .unwrap();
    let mut cfg = SensorsConfig::default();
    cfg.dvs.enabled = false;
    cfg.depth.dropout_prob = 0.02;
    let st = hovering(Vector3::new(0.0, 0.0, -1.5));
    let mut suite = SensorSuite::new(&cfg, 3).unwrap();
    let mut out = SensorOutputs::default();
    w.advance_to(0.0);
    suite.step(0.0, &st, &w, &mut out);
    let (h, img) = out.depth.take().unwrap();
    let (wd, ht) = (h.width as usize, h.height as usize);
    // Upper half of the image: only the wall (the floor shows below the horizon).
    let wall: Vec<u16> = img[..wd * ht / 2].to_vec();
    let valid: Vec<f64> = wall.iter().filter(|&&d| d != DEPTH_INVALID).map(|&d| d as f64 / 1000.0).collect();
    let drop_frac = 1.0 - valid.len() as f64 / wall.len() as f64;
    assert!((drop_frac - 0.02).abs() < 0.006, "dropout {drop_frac}");
    let mean = valid.iter().sum::<f64>() / valid.len() as f64;
    let sd = (valid.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / valid.len() as f64).sqrt();
    let sigma = 0.0025 * 16.0;
    assert!((mean - 4.0).abs() < 0.003, "mean {mean}");
    assert!((sd / sigma - 1.0).abs() < 0.05, "sd {sd} vs σ = k·z² = {sigma}");
    // Round trip through the protocol, pose and intrinsics included.
    let mut buf = Vec::new();
    encode_depth_image(&h, &img, &mut buf).unwrap();
    let view = DepthImageView::parse(&buf).unwrap();
    assert_eq!(view.header(), &h);
    assert_eq!(h.pose.pos_ned_m, [0.0, 0.0, -1.5]);
    assert_eq!(view.get(5, 7), Some(img[7 * wd + 5]));
    // Beyond the range: all invalid.
    cfg.depth.range_max_m = 3.5;
    let mut suite = SensorSuite::new(&cfg, 3).unwrap();
    suite.step(0.0, &st, &w, &mut out);
    let (_, img) = out.depth.take().unwrap();
    assert!(img[..wd * ht / 2].iter().all(|&d| d == DEPTH_INVALID));
}

/// The dispatched (AVX2 / AVX-512 where the CPU has them) and the baseline SSE2 versions of
/// the hot loops give the same bits: events, their order and the depth images, over a flight
/// that re-renders the textured room (camera moving) and the gate (camera still).
#[test]
fn vector_versions_give_the_same_bits_as_the_baseline() {
    #[cfg(target_arch = "x86_64")]
    if !std::arch::is_x86_feature_detected!("avx2") {
        // The dispatched version would be the baseline itself: nothing to compare.
        eprintln!("vector_versions_give_the_same_bits_as_the_baseline: no AVX2 on this CPU, skipped");
        return;
    }
    let run_with = |baseline: bool| {
        crate::camera::simd::set_baseline_only(baseline);
        let mut cfg = SensorsConfig::default();
        cfg.depth.rate_hz = 200.0;
        let (mut events, mut depth) = (Vec::new(), Vec::new());
        let stats = super::room_flight(&cfg, 3, 120, 60, |out| {
            events.extend(out.event_batches.iter().flat_map(|b| b.1.iter().copied()));
            depth.extend(out.depth.as_ref().map(|d| d.1.clone()));
        });
        crate::camera::simd::set_baseline_only(false);
        (events, depth, stats)
    };
    let (ev_base, depth_base, st_base) = run_with(true);
    let (ev, depth, st) = run_with(false);
    assert!(st.render.full_renders >= 10 && st.render.incremental_renders >= 10, "{:?}", st.render);
    assert!(ev.len() > 1000, "{} events", ev.len());
    assert_eq!(st_base, st);
    assert_eq!(ev_base, ev, "events differ");
    assert_eq!(depth_base.len(), depth.len());
    assert!(depth_base == depth, "depth images differ");
}

/// Times that do not advance, are not finite, or come with a non-finite state are skipped
/// and counted; a gap longer than the sensors can follow restarts them, with the events so
/// far released, `seq` going on and no batch for the gap.
#[test]
fn bad_times_are_skipped_and_a_long_gap_restarts_the_sensors() {
    let cfg = SensorsConfig::default();
    let mut w = world(4.0, 2.0);
    let st = hovering(Vector3::new(0.0, 0.0, -1.5));
    let mut suite = SensorSuite::new(&cfg, 2).unwrap();
    let mut out = SensorOutputs::default();
    let mut batches = Vec::new();
    let mut step = |t: f64, s: &crate::vehicle::VehicleState, batches: &mut Vec<_>| {
        if t.is_finite() {
            w.advance_to(t);
        }
        suite.step(t, s, &w, &mut out);
        batches.extend(out.event_batches.iter().map(|(h, ev)| (*h, ev.len())));
        suite.stats()
    };
    for k in 0..=100 {
        step(k as f64 * 1e-3, &st, &mut batches);
    }
    let mut nan_state = st;
    nan_state.pos_ned.x = f64::NAN;
    let mut skipped = 0;
    for (t, s) in
        [(0.1, &st), (0.05, &st), (f64::NAN, &st), (f64::INFINITY, &st), (-1.0, &st), (0.101, &nan_state)]
    {
        skipped = step(t, s, &mut batches).skipped_steps;
    }
    assert_eq!(skipped, 6);
    let before = batches.len();
    // An hour later, then 100 ms more.
    let mut s = SuiteStats::default();
    for k in 0..=100 {
        s = step(3600.0 + k as f64 * 1e-3, &st, &mut batches);
    }
    assert_eq!(s.gaps, 1);
    assert!(batches.len() < before + 110, "no batches for the gap: {} then {}", before, batches.len());
    for (k, (h, _)) in batches.iter().enumerate() {
        assert_eq!(h.seq, k as u32, "seq goes on across the gap");
    }
    let after: Vec<_> = batches[before..].iter().filter(|(h, _)| h.t_start_us >= 3_600_000_000).collect();
    assert_eq!(after[0].0.t_start_us, 3_600_000_000, "batches start afresh at the restart");
    assert!(
        after.windows(2).all(|p| p[1].0.t_start_us == p[0].0.t_start_us + 1000),
        "and tile time from there"
    );
    assert!(after.iter().map(|(_, n)| n).sum::<usize>() > 100, "the moving gate makes events again");
    assert!(s.dvs.signal_events > 0 && s.depth_frames >= 8, "{s:?}");
}
