//! The renderer puts things where the camera model says.

use nalgebra::Vector3;

use super::{hovering, ring_scene};
use crate::camera::bbox::gate_bbox_px;
use crate::camera::model::CameraModel;
use crate::camera::render::ring_span::{CHUNK_PX, RingRays, RowLanes};
use crate::camera::render::{Changed, Frame, Renderer};
use crate::camera::ring::LocalTorus;
use crate::camera::scene::{Lighting, Scene, SceneGate, Wall};
use crate::camera::shade::GateShade;
use crate::camera::span::{is_normalized, pixel_count};
use crate::world::geometry::Aabb;
use crate::world::geometry::Torus;

/// Ring pixels (centre coordinates and depth): depth within the tube's depth range at `d` m.
/// A frame's image (the ramps describe the interval since the previous render, which a
/// fresh renderer does not have).
fn image(f: &Frame) -> (&[f32], &[f32]) {
    (&f.log_i, &f.depth_m)
}

fn ring_pixels(cam: &CameraModel, r: &Renderer, d: f32) -> Vec<(f64, f64, f32)> {
    let f = r.frame();
    let mut pix = Vec::new();
    for y in 0..cam.height {
        for x in 0..cam.width {
            let z = f.depth(x, y);
            if (d - 0.1..=d + 0.06).contains(&z) {
                pix.push((x as f64 + 0.5, y as f64 + 0.5, z));
            }
        }
    }
    pix
}

#[test]
fn ring_appears_at_its_projected_centre_and_radius() {
    for cam in [CameraModel::davis346(), CameraModel::hd1280()] {
        // On the optical axis, 3 m ahead: a symmetric annulus around the image centre.
        let st = hovering(Vector3::new(0.0, 0.0, -1.5));
        let pose = cam.pose_in_world(&st);
        let center = Vector3::new(3.0, 0.0, -1.5);
        let mut r = Renderer::new(cam, 0.0);
        let mut scene = ring_scene(center);
        scene.floor_down_m = 1e3; // keep the floor out of the depth window
        r.render(&pose, &scene);
        let pix = ring_pixels(&cam, &r, 3.0);
        let n = pix.len() as f64;
        let (uc, vc) = cam.project(&center, &pose).unwrap();
        let mu = pix.iter().map(|p| p.0).sum::<f64>() / n;
        let mv = pix.iter().map(|p| p.1).sum::<f64>() / n;
        assert!((mu - uc).abs() < 0.05 && (mv - vc).abs() < 0.05, "centroid ({mu},{mv}) vs ({uc},{vc})");
        let fx = cam.intrinsics.fx;
        let mean_r = pix.iter().map(|p| (p.0 - uc).hypot(p.1 - vc)).sum::<f64>() / n;
        // Tube front at 2.95..3 m: the mean image radius sits between fx·0.85/3 and fx·0.85/2.95.
        assert!(mean_r > fx * 0.85 / 3.0 * 0.99 && mean_r < fx * 0.85 / 2.95 * 1.01, "radius {mean_r}");
        // Area of the annulus between the tangents from the optical centre to the tube's
        // cross-section (in image-plane units tan θ): 2π·mean radius·width.
        let (th, half) = (0.85f64.atan2(3.0), (0.05 / 0.85f64.hypot(3.0)).asin());
        let (t_in, t_out) = ((th - half).tan(), (th + half).tan());
        let area = std::f64::consts::PI * (t_out * t_out - t_in * t_in) * fx * fx;
        assert!((n / area - 1.0).abs() < 0.01, "area {n} vs {area}");

        // Off axis (0.3 m right): the row through the centre crosses the tube where the
        // tangents from the optical centre to the tube's cross-sections say.
        let center = Vector3::new(2.0, 0.3, -1.5);
        let scene = ring_scene(center);
        r.render(&pose, &scene);
        let pix = ring_pixels(&cam, &r, 2.0);
        let row = cam.height as f64 / 2.0 + 0.5;
        let xs: Vec<f64> = pix.iter().filter(|p| p.1 == row).map(|p| p.0).collect();
        let split = xs.windows(2).position(|w| w[1] - w[0] > 2.0).expect("two runs");
        let got = [xs[0], xs[split], xs[split + 1], xs[xs.len() - 1]];
        let tangents = |x_m: f64| {
            let (th, half) = (x_m.atan2(2.0), (0.05 / x_m.hypot(2.0)).asin());
            [(th - half).tan() * fx + cam.intrinsics.cx, (th + half).tan() * fx + cam.intrinsics.cx]
        };
        let [a, b] = tangents(0.3 - 0.85);
        let [c, d] = tangents(0.3 + 0.85);
        for (g, w) in got.iter().zip([a, b, c, d]) {
            assert!((g - w).abs() <= 1.0, "{}: row crossings {got:?} vs {:?}", cam.width, [a, b, c, d]);
        }
        // The truth box contains every ring pixel and is tight.
        let b = gate_bbox_px(&cam, &pose, &scene.gates[0].torus).unwrap();
        let (x0, x1) = pix.iter().fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p.0), a.1.max(p.0)));
        let (y0, y1) = pix.iter().fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p.1), a.1.max(p.1)));
        assert!(b.x_min <= x0 && b.x_max >= x1 && b.y_min <= y0 && b.y_max >= y1, "{b:?}");
        let slack = [x0 - b.x_min, b.x_max - x1, y0 - b.y_min, b.y_max - y1];
        assert!(slack.iter().all(|s| *s < 3.0), "{b:?} vs {x0}..{x1}, {y0}..{y1}");
    }
}

#[test]
fn depth_of_a_wall_at_known_distance() {
    let cam = CameraModel::vga640();
    let st = hovering(Vector3::new(0.0, 0.0, -1.5));
    let pose = cam.pose_in_world(&st);
    let mut scene = ring_scene(Vector3::new(50.0, 0.0, -1.5));
    scene.walls.push(Wall {
        aabb: Aabb { min_ned: Vector3::new(4.0, -20.0, -10.0), max_ned: Vector3::new(4.5, 20.0, 0.0) },
        texture_seed: 3,
    });
    let mut r = Renderer::new(cam, 0.0);
    r.render(&pose, &scene);
    let f = r.frame();
    // A plane perpendicular to the optical axis has the same z everywhere it is seen.
    for (x, y) in [(320, 240), (10, 10), (600, 100), (330, 200)] {
        assert!((f.depth(x, y) - 4.0).abs() < 1e-4, "({x},{y}): {}", f.depth(x, y));
    }
    // Floor below the horizon: z = h·fy/(v - cy) for a level camera 1.5 m up.
    let v = 470.5;
    let z_floor = 1.5 * cam.intrinsics.fy / (v - cam.intrinsics.cy);
    assert!(z_floor < 4.0);
    assert!((f.depth(320, 470) as f64 - z_floor).abs() < 1e-4, "{} vs {z_floor}", f.depth(320, 470));
    // Wall and floor are textured: neighbouring pixels differ.
    assert_ne!(f.log_i[240 * 640 + 320], f.log_i[240 * 640 + 340]);
}

#[test]
fn incremental_render_equals_full_render() {
    let cam = CameraModel::davis346();
    let st = hovering(Vector3::new(0.0, 0.0, -1.5));
    let pose = cam.pose_in_world(&st);
    let mut inc = Renderer::new(cam, 0.02);
    for k in 0..40 {
        let scene = ring_scene(Vector3::new(2.0, -0.5 + 0.004 * k as f64, -1.5));
        let full = inc.render(&pose, &scene);
        assert_eq!(full, k == 0, "only the first render is full for a still camera");
        let mut fresh = Renderer::new(cam, 0.0);
        fresh.render(&pose, &scene);
        assert_eq!(image(inc.frame()), image(fresh.frame()), "step {k}");
    }
    let s = inc.stats();
    assert_eq!((s.full_renders, s.incremental_renders), (1, 39));
    assert!(s.ring_rays < 40 * cam.pixel_count() as u64 / 4, "culling works: {} rays", s.ring_rays);
}

#[test]
fn ring_close_to_the_camera_and_edge_on_still_renders() {
    let cam = CameraModel::davis346();
    let pose = cam.pose_in_world(&hovering(Vector3::new(0.0, 0.0, -1.5)));
    // The tube passes 8 cm in front of the lens, through the optical axis.
    let scene = ring_scene(Vector3::new(0.08, -0.85, -1.5));
    let mut r = Renderer::new(cam, 0.0);
    r.render(&pose, &scene);
    let z = r.frame().depth(173, 130);
    assert!((z - 0.03).abs() < 2e-3, "tube front 3 cm ahead, got {z}");
    // Seen edge-on from the side (camera looking east at a north-facing ring).
    let mut st = hovering(Vector3::new(2.0, -3.0, -1.5));
    st.att_frd_to_ned = nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2);
    let pose = cam.pose_in_world(&st);
    let scene = ring_scene(Vector3::new(2.0, 0.0, -1.5));
    r.render(&pose, &scene);
    let z = r.frame().depth(173, 130);
    assert!((z - (3.0 - 0.9)).abs() < 2e-3, "edge-on: near tube at 2.1 m, got {z}");
}

/// Every pixel whose ray the exact f64 intersection finds hitting a gate, by brute force.
fn exact_hits(
    cam: &CameraModel,
    pose: &(Vector3<f64>, nalgebra::UnitQuaternion<f64>),
    scene: &Scene,
) -> Vec<u32> {
    let q_ned_to_cam = pose.1.inverse();
    let mut hits = Vec::new();
    for g in &scene.gates {
        let c = q_ned_to_cam * (g.torus.center_ned - pose.0);
        let a = q_ned_to_cam * g.torus.axis_ned.into_inner();
        // Any frame around the axis will do: the torus is symmetric about it.
        let e1 = a.cross(&Vector3::new(0.3, 0.9, 0.1)).normalize();
        let e2 = a.cross(&e1);
        let to_local = |v: &Vector3<f64>| Vector3::new(v.dot(&e1), v.dot(&e2), v.dot(&a));
        let torus = LocalTorus { major_m: g.torus.major_radius_m, minor_m: g.torus.minor_radius_m };
        let o = to_local(&(-c));
        for y in 0..cam.height {
            for x in 0..cam.width {
                let d = to_local(&cam.ray(x as f64 + 0.5, y as f64 + 0.5));
                if torus.intersect(&o, &d).is_some() {
                    hits.push(y * cam.width + x);
                }
            }
        }
    }
    hits.sort_unstable();
    hits.dedup();
    hits
}

fn gate(center_ned: Vector3<f64>, axis_ned: Vector3<f64>) -> SceneGate {
    SceneGate {
        id: 0,
        torus: Torus {
            center_ned,
            axis_ned: nalgebra::Unit::new_normalize(axis_ned),
            major_radius_m: 0.85,
            minor_radius_m: 0.05,
        },
        vel_ned: Vector3::zeros(),
    }
}

#[test]
fn candidate_spans_contain_every_pixel_the_exact_intersection_hits() {
    let x = Vector3::x();
    let tilted = Vector3::new(40f64.to_radians().cos(), 40f64.to_radians().sin(), 0.0);
    let cases: Vec<(&str, Vec<SceneGate>)> = vec![
        ("head-on at 2 m", vec![gate(Vector3::new(2.0, 0.0, -1.5), x)]),
        ("near the top-right corner, partly outside", vec![gate(Vector3::new(3.0, 1.3, -2.6), x)]),
        ("tilted 40°", vec![gate(Vector3::new(2.5, -0.3, -1.4), tilted)]),
        ("at 0.5 m, tube through the image centre", vec![gate(Vector3::new(0.5, 0.85, -1.5), x)]),
        ("mostly outside on the left", vec![gate(Vector3::new(2.0, -2.0, -1.5), x)]),
        (
            "two gates",
            vec![gate(Vector3::new(2.0, -0.5, -1.5), x), gate(Vector3::new(3.5, 0.6, -1.2), tilted)],
        ),
    ];
    for cam in [CameraModel::davis346(), CameraModel::vga640()] {
        let pose = cam.pose_in_world(&hovering(Vector3::new(0.0, 0.0, -1.5)));
        for (name, gates) in &cases {
            let mut scene = ring_scene(Vector3::zeros());
            scene.gates = gates.clone();
            // Second render of a still scene: incremental, changed = last ∪ this render's spans.
            let mut r = Renderer::new(cam, 1.0);
            r.render(&pose, &scene);
            assert!(!r.render(&pose, &scene), "{name}: incremental");
            let Changed::Spans(spans) = r.output().1 else { panic!("{name}: spans expected") };
            assert!(is_normalized(spans), "{name}: {spans:?}");
            let hits = exact_hits(&cam, &pose, &scene);
            assert!(hits.len() > 300, "{name}: the gate is in view ({} hits)", hits.len());
            let mut k = 0;
            for &p in &hits {
                while k < spans.len() && spans[k].end <= p {
                    k += 1;
                }
                assert!(
                    k < spans.len() && spans[k].start <= p,
                    "{name} ({}): hit pixel ({}, {}) not a candidate",
                    cam.width,
                    p % cam.width,
                    p / cam.width
                );
            }
            // Each gate's candidates are ray-cast (and counted) separately; the changed spans
            // are their union trimmed to the pixels a gate covers.
            let rays = r.stats().ring_rays / 2;
            let changed = pixel_count(spans);
            assert!(rays as usize >= changed, "{name}: {changed} changed, {rays} candidates");
            if *name == "head-on at 2 m" {
                let ratio = rays as f64 / hits.len() as f64;
                assert!(ratio < 1.3, "{name}: {rays} candidates for {} hits", hits.len());
                // Trimmed: a row's span ends are hits, so only its interior misses remain.
                let trimmed = changed as f64 / hits.len() as f64;
                assert!(trimmed < 1.02, "{name}: {changed} changed pixels for {} hits", hits.len());
            }
        }
    }
}

#[test]
fn fast_path_agrees_with_the_exact_path_over_a_dense_fan() {
    let cam = CameraModel::hd1280();
    let k = cam.intrinsics;
    let shade = GateShade::new(&Lighting::default());
    let light = Vector3::new(-0.3, -0.4, -1.0).normalize();
    // Camera frame = torus frame rotated by `tilt` about x; ring centre in camera coordinates.
    let cases = [
        ("head-on at 2 m", Vector3::new(0.1, 0.05, 2.0), 0.0),
        ("off-axis at 3 m", Vector3::new(1.2, -0.6, 3.0), 0.0),
        ("tilted 30° at 2.5 m", Vector3::new(-0.2, 0.1, 2.5), 30.0),
        ("at 0.5 m", Vector3::new(0.0, 0.85, 0.5), 0.0),
        ("tilted 50° at 1.5 m", Vector3::new(0.3, 0.0, 1.5), 50.0),
    ];
    for (name, c, tilt_deg) in cases {
        let rot = nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), f64::to_radians(tilt_deg));
        // Local axes (torus frame) of the camera's x, y, z and of the camera centre.
        let (lx, ly, lz) = (rot * Vector3::x(), rot * Vector3::y(), rot * Vector3::z());
        let rays = RingRays {
            torus: LocalTorus { major_m: 0.85, minor_m: 0.05 },
            o: rot * (-c),
            d00: lx * ((0.5 - k.cx) / k.fx) + ly * ((0.5 - k.cy) / k.fy) + lz,
            d_col: lx / k.fx,
            d_row: ly / k.fy,
            light,
        };
        let (mut fast_hits, mut flagged_hits, mut misses) = (0, 0, 0);
        let mut flags = [0.0f32; CHUNK_PX];
        for y in (0..cam.height).step_by(3) {
            for x0 in (0..cam.width).step_by(CHUNK_PX) {
                let n = CHUNK_PX.min((cam.width - x0) as usize);
                let (mut depth, mut log_i) = (vec![f32::INFINITY; n], vec![0.0f32; n]);
                rays.fast_chunk::<true>(x0, y, None, &mut depth, &mut log_i, &shade, &mut flags[..n]);
                for i in 0..n {
                    let exact = rays.exact(x0 + i as u32, y, &shade);
                    if flags[i] != 0.0 {
                        flagged_hits += usize::from(exact.is_some());
                        continue;
                    }
                    match exact {
                        None => {
                            assert_eq!(
                                depth[i],
                                f32::INFINITY,
                                "{name}: ({}, {y}) fast hit, exact miss",
                                x0 + i as u32
                            );
                            misses += 1;
                        }
                        Some((t, li)) => {
                            fast_hits += 1;
                            let tol = (1e-4 * t).max(1e-4);
                            assert!(
                                (depth[i] - t).abs() <= tol,
                                "{name}: ({}, {y}) depth {} vs {t}",
                                x0 + i as u32,
                                depth[i]
                            );
                            assert!(
                                (log_i[i] - li).abs() <= 1e-4,
                                "{name}: ({}, {y}) log_i {} vs {li}",
                                x0 + i as u32,
                                log_i[i]
                            );
                        }
                    }
                }
            }
        }
        assert!(fast_hits > 2000 && misses > 2000, "{name}: {fast_hits} fast hits, {misses} misses");
        if tilt_deg == 0.0 {
            // Seen from in front, only a sliver at the silhouette is left to the exact path.
            assert!(flagged_hits * 50 < fast_hits, "{name}: {flagged_hits} flagged vs {fast_hits} fast hits");
        }
    }
}

#[test]
fn incremental_render_equals_full_render_with_two_overlapping_gates() {
    let cam = CameraModel::davis346();
    let pose = cam.pose_in_world(&hovering(Vector3::new(0.0, 0.0, -1.5)));
    let tilted = Vector3::new(1.0, 0.5, 0.2);
    let mut inc = Renderer::new(cam, 0.02);
    for k in 0..30 {
        let mut scene = ring_scene(Vector3::zeros());
        scene.gates = vec![
            gate(Vector3::new(2.0, -0.4 + 0.01 * k as f64, -1.5), Vector3::x()),
            gate(Vector3::new(3.0, 0.5 - 0.02 * k as f64, -1.3), tilted),
        ];
        inc.render(&pose, &scene);
        let mut fresh = Renderer::new(cam, 0.0);
        fresh.render(&pose, &scene);
        assert_eq!(image(inc.frame()), image(fresh.frame()), "step {k}");
        // Moving away: a step with one gate only, then none.
        if k == 29 {
            scene.gates.truncate(1);
            inc.render(&pose, &scene);
            let mut fresh = Renderer::new(cam, 0.0);
            fresh.render(&pose, &scene);
            assert_eq!(image(inc.frame()), image(fresh.frame()), "one gate left");
            scene.gates.clear();
            inc.render(&pose, &scene);
            let mut fresh = Renderer::new(cam, 0.0);
            fresh.render(&pose, &scene);
            assert_eq!(image(inc.frame()), image(fresh.frame()), "no gate left");
        }
    }
}

#[test]
fn row_streams_agree_with_the_span_by_span_cast_and_the_exact_path() {
    let cam = CameraModel::hd1280();
    let k = cam.intrinsics;
    let shade = GateShade::new(&Lighting::default());
    let light = Vector3::new(-0.3, -0.4, -1.0).normalize();
    let cases = [
        ("head-on at 2 m", Vector3::new(0.1, 0.05, 2.0), 0.0),
        ("off-axis at 3 m", Vector3::new(1.2, -0.6, 3.0), 0.0),
        ("tilted 30° at 2.5 m", Vector3::new(-0.2, 0.1, 2.5), 30.0),
        ("at 0.5 m", Vector3::new(0.0, 0.85, 0.5), 0.0),
    ];
    let w = cam.width;
    for (name, c, tilt_deg) in cases {
        let rot = nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), f64::to_radians(tilt_deg));
        let (lx, ly, lz) = (rot * Vector3::x(), rot * Vector3::y(), rot * Vector3::z());
        let rays = RingRays {
            torus: LocalTorus { major_m: 0.85, minor_m: 0.05 },
            o: rot * (-c),
            d00: lx * ((0.5 - k.cx) / k.fx) + ly * ((0.5 - k.cy) / k.fy) + lz,
            d_col: lx / k.fx,
            d_row: ly / k.fy,
            light,
        };
        let mut lanes = RowLanes::default();
        let mut flags = [0.0f32; CHUNK_PX];
        let (mut streams, mut hits, mut compared) = (0, 0, 0);
        for y in (0..cam.height).step_by(5) {
            // Runs of several lengths (1 to 90 px: partial blocks of 8, 16 and 32 lanes) from
            // one edge of the image to the other, with gaps.
            let mut cols = Vec::new();
            let mut x = (y * 7) % 13;
            let mut len = 1 + (y % 9);
            while x + len <= w {
                cols.push((x, x + len));
                x += len + 3 + (len * 5) % 11;
                len = 1 + (len * 37 + 11) % 90;
            }
            let (first, last) = (cols[0].0, cols[cols.len() - 1].1);
            streams += usize::from(rays.row_is_one_stream(y, first, last));
            // Over a background at 9.5 m (`base`) and over a frame at 9 m.
            let base_d = vec![9.5f32; w as usize];
            let base_l = vec![-1.0f32; w as usize];
            for with_base in [false, true] {
                let (mut d_row, mut l_row) = (vec![9.0f32; w as usize], vec![-2.0f32; w as usize]);
                let (mut d_span, mut l_span) = (d_row.clone(), l_row.clone());
                let base = with_base.then_some((&base_d[..], &base_l[..]));
                rays.cast_row::<true>(y, &cols, base, &mut d_row, &mut l_row, &shade, &mut lanes);
                for &(a, b) in &cols {
                    let r = a as usize..b as usize;
                    let bs = base.map(|(d, l)| (&d[r.clone()], &l[r.clone()]));
                    rays.cast::<true>(a, y, bs, &mut d_span[r.clone()], &mut l_span[r], &shade, &mut flags);
                }
                let inside = |x: u32| cols.iter().any(|&(a, b)| a <= x && x < b);
                for x in 0..w {
                    let i = x as usize;
                    if !inside(x) {
                        assert_eq!((d_row[i], l_row[i]), (9.0, -2.0), "{name}: ({x}, {y}) outside the runs");
                        continue;
                    }
                    let (d0, l0) = if with_base { (9.5, -1.0) } else { (9.0, -2.0) };
                    let want = rays.exact(x, y, &shade).filter(|h| h.0 < d0).unwrap_or((d0, l0));
                    hits += usize::from(d_row[i] != d0);
                    // Either cast within the tolerances of the fast path; the two within f32
                    // rounding of each other (a silhouette ray may be decided by either path).
                    for (got_d, got_l) in [(d_row[i], l_row[i]), (d_span[i], l_span[i])] {
                        let ok = (got_d - want.0).abs() <= (1e-4 * want.0).max(1e-4)
                            && (got_l - want.1).abs() <= 1e-4;
                        assert!(ok, "{name}: ({x}, {y}) got {:?}, exact {want:?}", (got_d, got_l));
                    }
                    if (d_row[i] == d0) == (d_span[i] == d0) {
                        compared += 1;
                        assert!(
                            (d_row[i] - d_span[i]).abs() <= 2e-6 * d_span[i]
                                && (l_row[i] - l_span[i]).abs() <= 5e-5,
                            "{name}: ({x}, {y}) row {:?} vs span {:?}",
                            (d_row[i], l_row[i]),
                            (d_span[i], l_span[i])
                        );
                    }
                }
            }
        }
        assert!(hits > 1000 && compared > 10_000, "{name}: {hits} hits, {compared} compared");
        if name == "head-on at 2 m" {
            assert!(streams > 100, "{name}: rows cast as one stream: {streams}");
        }
    }
}

#[test]
fn a_drifting_camera_re_renders_the_near_rows_of_the_background_first() {
    use crate::world::{GateConfig, World, WorldConfig};
    let world = World::new(&WorldConfig {
        gates: vec![GateConfig { speed_m_s: 4.0, ..GateConfig::at_depth(2.0) }],
        room: Some(Default::default()),
        walls: vec![],
        texture_seed: 4,
    })
    .expect("world");
    let cam = CameraModel::davis346();
    let mut scene = Scene::default();
    let mut r = Renderer::new(cam, 0.02);
    let (w, h) = (cam.width as usize, cam.height as usize);
    let mut refreshed = vec![0u32; h];
    let mut prev: Option<Frame> = None;
    for k in 0..200 {
        let t = k as f64 * 2e-3;
        scene.update_from_world(&world, t);
        // Sinking 50 µm per render: 0.02 px of the floor below every ~4 renders.
        let pose = cam.pose_in_world(&hovering(Vector3::new(0.0, 0.0, -1.5 + 5e-5 * k as f64)));
        let full = r.render(&pose, &scene);
        assert_eq!(full, k == 0, "render {k}: full only the first time");
        let (frame, changed) = r.output();
        let mut fresh = Renderer::new(cam, 0.0);
        fresh.render(&pose, &scene);
        if let (Some(p), Changed::Spans(spans)) = (&prev, changed) {
            let inside = |i: usize| spans.iter().any(|s| s.start as usize <= i && i < s.end as usize);
            for (y, count) in refreshed.iter_mut().enumerate() {
                let row = y * w..(y + 1) * w;
                let whole_row =
                    spans.iter().any(|s| s.start as usize <= row.start && row.end <= s.end as usize);
                if whole_row {
                    // Re-rendered: exactly what a fresh render from here gives.
                    *count += 1;
                    assert_eq!(
                        frame.log_i[row.clone()],
                        fresh.frame().log_i[row.clone()],
                        "render {k}, row {y}"
                    );
                    assert_eq!(frame.depth_m[row.clone()], fresh.frame().depth_m[row.clone()]);
                }
                // The DVS is told about every pixel that changed.
                for i in row {
                    if frame.log_i[i] != p.log_i[i] || frame.depth_m[i] != p.depth_m[i] {
                        assert!(inside(i), "render {k}: pixel {i} changed outside the changed spans");
                    }
                }
            }
        }
        prev = Some(frame.clone());
    }
    let stats = r.stats();
    assert_eq!(stats.full_renders, 1);
    assert!(stats.bg_rows > 0, "background rows re-rendered");
    // The floor at the bottom is nearer than the ceiling at the top: refreshed more often, and
    // the rows in between are not all refreshed together.
    let (bottom, top) = (refreshed[h - 1], refreshed[0]);
    assert!(bottom > top && top > 0, "bottom row {bottom}×, top row {top}×");
    assert!(stats.bg_rows < (bottom as u64) * h as u64 * 3 / 4, "{} rows in all", stats.bg_rows);
}

/// A non-finite pose renders nothing useful, but once the pose is finite again the image is
/// what a fresh renderer gives: the cache must not keep the non-finite pose as up to date.
#[test]
fn a_non_finite_pose_does_not_freeze_the_background() {
    let cam = CameraModel::davis346();
    let scene = ring_scene(Vector3::new(3.0, 0.0, -1.5));
    let good = cam.pose_in_world(&hovering(Vector3::new(0.0, 0.0, -1.5)));
    let mut fresh = Renderer::new(cam, 0.05);
    fresh.render(&good, &scene);
    let mut r = Renderer::new(cam, 0.05);
    r.render(&cam.pose_in_world(&hovering(Vector3::new(f64::NAN, 0.0, -1.5))), &scene);
    for _ in 0..3 {
        r.render(&good, &scene);
    }
    let finite = |f: &Frame| f.depth_m.iter().filter(|d| d.is_finite()).count();
    assert!(finite(fresh.frame()) > 10_000, "the floor is in view");
    assert_eq!(image(r.frame()), image(fresh.frame()));
}
