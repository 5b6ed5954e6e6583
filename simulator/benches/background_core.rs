//! Micro-benchmark of the static-scene renderer and the depth camera's per-pixel work.
//!
//! Rows: a full background render (floor + walls of the default room, seen from a hovering
//! vehicle 1.5 m up, looking north along the course) at 346×260 and 1280×720, with texture
//! and log intensity (DVS) and depth only (as the depth camera renders it); then the depth
//! camera's per-pixel work at 320×240 (noise, dropout, mm conversion) alone and as part of a
//! capture of a still scene (no background re-render, but the renderer's per-frame work).
//! Prints CPU ns per pixel for each row (this thread's CPU time, so that a busy machine
//! inflates it less), then criterion's own (wall-clock) figures.
//!
//! Run: `cargo bench -p neuronav-sim --bench background_core` (a name filter such as
//! `hd1280` restricts both kinds of rows).
//!
//! `BG_BENCH_CALLS=N` makes each ns/pixel row a fixed N calls and skips criterion (for
//! `perf record` and for quick repeated runs: take the best of several on a busy machine).
//!
//! Measured (CPU ns per pixel, best of five to seven, shared 2-core x86-64-v3 VM; before →
//! round 1 (row-wise f32 renderer, lattice tables, counter-based depth noise) → round 2
//! (AVX2; branch-free table copy pass, per-render box/row set-up, vectorised run search)):
//!
//! | row                              | before | round 1 | round 2 |
//! |----------------------------------|--------|---------|---------|
//! | background davis346 texture + ln | 74     | 12      | 5.5     |
//! | background davis346 depth only   | 28     | 4.1     | 1.4     |
//! | background hd1280 texture + ln   | 78     | 11      | 5.4     |
//! | background hd1280 depth only     | 26     | 3.0     | 1.3     |
//! | depth 320×240 noise + mm         | –      | 1.5     | 0.9     |
//! | depth 320×240 capture, still     | 15     | 2.2     | 1.5     |
//!
//! (Round 1 figures were taken on the SSE2 baseline; with AVX2 alone, before the round-2
//! changes, the background rows read about 10–11, 3, 8 and 1.5; the depth rows' code did not
//! change in round 2, their gain is AVX2's.)

#![allow(clippy::print_stdout)]

use std::hint::black_box;
use std::time::Instant;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::{UnitQuaternion, Vector3};
use neuronav_sim::camera::background::Background;
use neuronav_sim::camera::depth::noise::{DepthNoise, NoiseParams};
use neuronav_sim::camera::{CameraModel, DepthCamera, DepthConfig, Frame, Scene};
use neuronav_sim::vehicle::VehicleState;
use neuronav_sim::world::{GateConfig, RoomConfig, World, WorldConfig};

fn room() -> Scene {
    let world = World::new(&WorldConfig {
        gates: vec![GateConfig::at_depth(2.0)],
        room: Some(RoomConfig::default()),
        walls: vec![],
        texture_seed: 1,
    })
    .expect("world");
    Scene::from_world_at(&world, 0.0)
}

fn pose(cam: &CameraModel) -> (Vector3<f64>, UnitQuaternion<f64>) {
    let mut st = VehicleState::at_rest(Vector3::new(0.0, 0.0, -1.5));
    st.on_ground = false;
    // A little roll, pitch and yaw, as in hover: no axis-aligned special cases.
    st.att_frd_to_ned = UnitQuaternion::from_euler_angles(0.01, -0.02, 0.03);
    cam.pose_in_world(&st)
}

fn frame(cam: &CameraModel) -> Frame {
    Frame::from_log(cam.width, cam.height, vec![0.0; cam.pixel_count()])
}

/// CPU time this thread has run, s (Linux scheduler statistics; wall-clock time elsewhere):
/// on a machine shared with builds, waiting for a core does not count.
fn cpu_s() -> f64 {
    static T0: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
    let wall = || T0.get_or_init(Instant::now).elapsed().as_secs_f64();
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<f64>().ok())
        .map_or_else(wall, |ns| ns * 1e-9)
}

/// Mean CPU ns per call of `f` over about 0.3 s (one call when run as a test, without
/// `--bench`).
fn ns_per_call(mut f: impl FnMut()) -> f64 {
    f();
    // A fixed number of calls, for `perf stat` (cycles do not depend on what else runs).
    if let Some(n) = std::env::var("BG_BENCH_CALLS").ok().and_then(|v| v.parse::<u64>().ok()) {
        let t0 = cpu_s();
        for _ in 0..n {
            f();
        }
        return (cpu_s() - t0) * 1e9 / n.max(1) as f64;
    }
    if !std::env::args().any(|a| a == "--bench") {
        let t0 = cpu_s();
        f();
        return (cpu_s() - t0) * 1e9;
    }
    let mut n = 1u64;
    loop {
        let t0 = cpu_s();
        for _ in 0..n {
            f();
        }
        let dt = cpu_s() - t0;
        if dt > 0.3 {
            return dt * 1e9 / n as f64;
        }
        n *= 2;
    }
}

/// Criterion's name filter (first free argument), applied to the ns/pixel rows too.
fn selected(name: &str) -> bool {
    let filter = std::env::args().skip(1).find(|a| !a.starts_with('-') && a != "--bench");
    filter.is_none_or(|f| name.contains(f.as_str()))
}

fn bench(c: &mut Criterion) {
    let fixed = std::env::var("BG_BENCH_CALLS").is_ok();
    let scene = room();
    let mut g = c.benchmark_group("background");
    for (name, cam) in [("davis346", CameraModel::davis346()), ("hd1280", CameraModel::hd1280())] {
        let p = pose(&cam);
        let mut bg = Background::new(&cam);
        let mut out = frame(&cam);
        let px = cam.pixel_count() as f64;
        for depth_only in [false, true] {
            let what = if depth_only { "depth only" } else { "texture + ln" };
            if !selected(&format!("background/{name} {what}")) {
                continue;
            }
            let ns = ns_per_call(|| {
                black_box(bg.render(&p, &scene, depth_only, &mut out));
            });
            println!("background {name} {what}: {:.2} ns/pixel ({:.3} ms/render)", ns / px, ns * 1e-6);
            if fixed {
                continue;
            }
            g.throughput(Throughput::Elements(px as u64));
            g.bench_function(format!("{name} {what}"), |b| {
                b.iter(|| black_box(bg.render(&p, &scene, depth_only, &mut out)))
            });
        }
    }
    g.finish();

    let cfg = DepthConfig::default();
    if selected("depth/320x240 noise + mm") {
        // The per-pixel work alone, on the depths of the room.
        let model = cfg.camera.model().expect("depth model");
        let mut bg = Background::new(&model);
        let mut f = frame(&model);
        bg.render(&pose(&model), &scene, true, &mut f);
        let noise = DepthNoise::new(5);
        let params = NoiseParams {
            range_min_m: cfg.range_min_m,
            range_max_m: cfg.range_max_m,
            noise_k_per_m: cfg.noise_k_per_m,
            dropout_prob: cfg.dropout_prob,
        };
        let mut img = Vec::new();
        let mut seq = 0u32;
        let px = model.pixel_count() as f64;
        let ns = ns_per_call(|| {
            seq += 1;
            noise.apply(seq, &f.depth_m, &params, &mut img);
            black_box(&img);
        });
        println!("depth 320x240 noise + mm: {:.2} ns/pixel", ns / px);
        let mut g = c.benchmark_group("depth");
        g.throughput(Throughput::Elements(px as u64));
        g.bench_function("320x240 noise + mm", |b| {
            b.iter(|| {
                seq += 1;
                noise.apply(seq, &f.depth_m, &params, &mut img);
                black_box(&img);
            })
        });
        g.finish();
    }
    if !selected("depth/320x240 capture, still scene") {
        return;
    }
    let mut cam = DepthCamera::new(&cfg, 5).expect("depth camera");
    let p = pose(cam.model());
    let px = cam.model().pixel_count() as f64;
    let mut img = Vec::new();
    let mut t_us = 0;
    // The first capture renders the background; later ones at the same pose only add noise.
    cam.capture(0, &p, &scene, &mut img);
    let ns = ns_per_call(|| {
        t_us += 33_333;
        black_box(cam.capture(t_us, &p, &scene, &mut img));
    });
    println!("depth 320x240 capture (no re-render): {:.2} ns/pixel", ns / px);
    let mut g = c.benchmark_group("depth");
    g.throughput(Throughput::Elements(px as u64));
    g.bench_function("320x240 capture, still scene", |b| {
        b.iter(|| {
            t_us += 33_333;
            black_box(cam.capture(t_us, &p, &scene, &mut img))
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
