//! The renderer puts things where the camera model says.

use nalgebra::Vector3;

use super::{hovering, ring_scene};
use crate::camera::model::CameraModel;
use crate::camera::render::Renderer;
use crate::camera::scene::Wall;
use crate::camera::suite::gate_bbox_px;
use crate::world::geometry::Aabb;

/// Ring pixels (centre coordinates and depth): depth within the tube's depth range at `d` m.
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
        assert_eq!(inc.frame(), fresh.frame(), "step {k}");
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
