//! Gate rendering speed: incremental renders of a ring gate 2 m ahead, head-on, sliding
//! sideways at 4 m/s (2 mm per render, 2000 renders/s), camera still, for the DAVIS346 and
//! 1280×720 presets, with shading (DVS renderer) and depth only (depth-camera renderer).
//!
//! Run: `cargo bench -p neuronav-sim --bench render_core`. Criterion times one render; before
//! that, a plain timed loop prints per render: candidate (ray-cast) pixels, pixels the gate
//! covers, their ratio, ns per render and ns per candidate ray (spans + hit loop + writes +
//! restoring the previous render's pixels; best of five runs).

#![allow(clippy::print_stdout)]

use std::hint::black_box;
use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{UnitQuaternion, Vector3};
use neuronav_sim::camera::render::gate_spans::{GateSpans, RingView};
use neuronav_sim::camera::render::ring_span::{RingRays, RowLanes};
use neuronav_sim::camera::ring::LocalTorus;
use neuronav_sim::camera::scene::{Lighting, Scene, SceneGate};
use neuronav_sim::camera::shade::GateShade;
use neuronav_sim::camera::span::pixel_count;
use neuronav_sim::camera::{CameraModel, Renderer};
use neuronav_sim::vehicle::VehicleState;
use neuronav_sim::world::geometry::Torus;

type Pose = (Vector3<f64>, UnitQuaternion<f64>);

/// Best of five timings of `f`, s: the machine may be shared, and the fastest run is the
/// one least disturbed by others.
fn best_of_5(mut f: impl FnMut()) -> f64 {
    (0..5)
        .map(|_| {
            let t0 = Instant::now();
            f();
            t0.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

fn scene_at(y_m: f64) -> Scene {
    Scene {
        gates: vec![SceneGate {
            id: 0,
            torus: Torus {
                center_ned: Vector3::new(2.0, y_m, -1.5),
                axis_ned: Vector3::x_axis(),
                major_radius_m: 0.85,
                minor_radius_m: 0.05,
            },
            vel_ned: Vector3::new(0.0, 4.0, 0.0),
        }],
        walls: vec![],
        floor_down_m: 0.0,
        floor_texture_seed: 11,
        lighting: Lighting::default(),
    }
}

/// Gate position of render `k`: 2 mm per render, bouncing between ±0.6 m.
fn slide_m(k: u64) -> f64 {
    let phase = (k % 1200) as f64 * 0.002;
    if phase < 1.2 { phase - 0.6 } else { 1.8 - phase }
}

fn setup(cam: CameraModel, depth_only: bool) -> (Renderer, Pose) {
    let st = VehicleState { on_ground: false, ..VehicleState::at_rest(Vector3::new(0.0, 0.0, -1.5)) };
    let pose = cam.pose_in_world(&st);
    let mut r = Renderer::new(cam, 0.02);
    r.set_depth_only(depth_only);
    r.render(&pose, &scene_at(slide_m(0)));
    (r, pose)
}

/// Pixels whose depth differs from the gate-less image.
fn covered(cam: CameraModel, pose: &Pose, r: &Renderer) -> usize {
    let mut empty = Renderer::new(cam, 0.0);
    let mut scene = scene_at(0.0);
    scene.gates.clear();
    empty.render(pose, &scene);
    r.frame().depth_m.iter().zip(&empty.frame().depth_m).filter(|(a, b)| a != b).count()
}

fn report(name: &str, cam: CameraModel, depth_only: bool) {
    let (mut r, pose) = setup(cam, depth_only);
    let n = 1200u64;
    let rays0 = r.stats().ring_rays;
    let mut hit_sum = 0usize;
    for k in 1..=50 {
        r.render(&pose, &scene_at(slide_m(k * 24)));
        hit_sum += covered(cam, &pose, &r);
    }
    let rays_per_render_sample = (r.stats().ring_rays - rays0) as f64 / 50.0;
    let (rays0, exact0) = (r.stats().ring_rays, r.stats().exact_rays);
    let scenes: Vec<Scene> = (1..=n).map(|k| scene_at(slide_m(k))).collect();
    let ns = best_of_5(|| {
        for s in &scenes {
            r.render(&pose, black_box(s));
        }
    }) * 1e9
        / n as f64;
    let rays = (r.stats().ring_rays - rays0) as f64 / (5 * n) as f64;
    let exact = (r.stats().exact_rays - exact0) as f64 / (5 * n) as f64;
    println!(
        "{name:<22} {rays:>9.0} rays/render  {:>9.0} covered  ratio {:>5.3}  {ns:>10.0} ns/render  {:>6.2} ns/ray  {exact:>7.0} exact",
        hit_sum as f64 / 50.0,
        rays_per_render_sample / (hit_sum as f64 / 50.0),
        ns / rays
    );
}

/// The hit loop alone: the gate's candidate spans of one render, cast again and again.
fn report_kernel(name: &str, cam: CameraModel) {
    let k = cam.intrinsics;
    let c = Vector3::new(0.1, 0.05, 2.0);
    let (e1, e2) = (Vector3::x(), Vector3::y());
    let mut spans = Vec::new();
    let view = RingView { center: c, e1, e2, major_m: 0.85, minor_m: 0.05 };
    let reps = 200;
    let mut gs = GateSpans::default();
    let spans_ns = best_of_5(|| {
        for _ in 0..reps {
            spans.clear();
            gs.build(&view, &k, cam.width, cam.height, &mut spans);
        }
    }) * 1e9
        / reps as f64;
    let rays = RingRays {
        torus: LocalTorus { major_m: 0.85, minor_m: 0.05 },
        o: -c,
        d00: Vector3::new((0.5 - k.cx) / k.fx, (0.5 - k.cy) / k.fy, 1.0),
        d_col: Vector3::new(1.0 / k.fx, 0.0, 0.0),
        d_row: Vector3::new(0.0, 1.0 / k.fy, 0.0),
        light: Vector3::new(-0.3, -0.4, -1.0).normalize(),
    };
    let shade = GateShade::new(&Lighting::default());
    let n = cam.pixel_count();
    let (mut depth, mut log_i, mut flags) = (vec![f32::INFINITY; n], vec![0.0f32; n], vec![0.0f32; 64]);
    let w = cam.width;
    // Span by span (chunks around one reference ray each) and row by row (one stream of
    // lanes per row), interleaved so that both see the same machine load.
    let mut rows: Vec<(u32, Vec<(u32, u32)>)> = Vec::new();
    for s in &spans {
        let (y, x0) = (s.start / w, s.start % w);
        match rows.last_mut() {
            Some((ry, cols)) if *ry == y => cols.push((x0, x0 + s.len() as u32)),
            _ => rows.push((y, vec![(x0, x0 + s.len() as u32)])),
        }
    }
    let mut lanes = RowLanes::default();
    let (mut span_ns, mut row_ns) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..3 {
        span_ns = span_ns.min(best_of_5(|| {
            for _ in 0..reps {
                for s in &spans {
                    depth[s.range()].fill(f32::INFINITY);
                    let (y, x0) = (s.start / w, s.start % w);
                    rays.cast::<true>(
                        x0,
                        y,
                        None,
                        &mut depth[s.range()],
                        &mut log_i[s.range()],
                        &shade,
                        &mut flags,
                    );
                }
            }
        }));
        row_ns = row_ns.min(best_of_5(|| {
            for _ in 0..reps {
                for (y, cols) in &rows {
                    let row = (y * w) as usize..((y + 1) * w) as usize;
                    for &(a, b) in cols {
                        depth[row.start + a as usize..row.start + b as usize].fill(f32::INFINITY);
                    }
                    rays.cast_row::<true>(
                        *y,
                        cols,
                        None,
                        &mut depth[row.clone()],
                        &mut log_i[row],
                        &shade,
                        &mut lanes,
                    );
                }
            }
        }));
    }
    let (span_ns, row_ns) = (span_ns * 1e9 / reps as f64, row_ns * 1e9 / reps as f64);
    let px = pixel_count(&spans) as f64;
    println!(
        "{name:<22} kernel: {px:>7.0} rays, spans {spans_ns:>8.0} ns ({:.2} ns/ray), cast by span {span_ns:>9.0} ns ({:.2} ns/ray), by row {row_ns:>9.0} ns ({:.2} ns/ray)",
        spans_ns / px,
        span_ns / px,
        row_ns / px
    );
}

fn bench(c: &mut Criterion) {
    let presets = [("davis346", CameraModel::davis346()), ("hd1280", CameraModel::hd1280())];
    println!();
    for (name, cam) in presets {
        report_kernel(name, cam);
        report(&format!("{name} shaded"), cam, false);
        report(&format!("{name} depth-only"), cam, true);
    }
    for (name, cam) in presets {
        let (mut r, pose) = setup(cam, false);
        let mut k = 0u64;
        c.bench_function(&format!("render_gate_2m_sliding/{name}"), |b| {
            b.iter(|| {
                k += 1;
                r.render(&pose, black_box(&scene_at(slide_m(k))))
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
