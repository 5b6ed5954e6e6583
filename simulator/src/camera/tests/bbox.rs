//! The truth's gate box is the box of the ring pixels the renderer draws, wherever the ring
//! is: whole in view, leaving the image, partly behind the camera, or around the field of
//! view just before the camera flies through it.

use nalgebra::{UnitQuaternion, Vector3};

use super::{hovering, ring_scene};
use crate::camera::bbox::gate_bbox_px;
use crate::camera::model::CameraModel;
use crate::camera::render::Renderer;
use crate::camera::scene::Scene;

/// Centres of the pixels whose ray the ring changes (rendered with and without it).
fn ring_pixel_centres(cam: &CameraModel, scene: &Scene) -> Vec<(f64, f64)> {
    let pose = cam.pose_in_world(&hovering(Vector3::new(0.0, 0.0, -1.5)));
    let mut with = Renderer::new(*cam, 0.0);
    with.render(&pose, scene);
    let mut without = Renderer::new(*cam, 0.0);
    without.render(&pose, &Scene { gates: vec![], ..scene.clone() });
    let (a, b) = (&with.frame().depth_m, &without.frame().depth_m);
    let w = cam.width as usize;
    (0..a.len()).filter(|&i| a[i] != b[i]).map(|i| ((i % w) as f64 + 0.5, (i / w) as f64 + 0.5)).collect()
}

/// A ring of radius 0.85 m (tube 0.05 m) centred at `center_ned`, its axis turned `yaw_deg`
/// from north, seen by a level camera at 1.5 m facing north.
fn check(cam: &CameraModel, center_ned: Vector3<f64>, yaw_deg: f64) -> Option<[f64; 4]> {
    let mut scene = ring_scene(center_ned);
    let yaw = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw_deg.to_radians());
    scene.gates[0].torus.axis_ned = yaw * Vector3::x_axis();
    let pose = cam.pose_in_world(&hovering(Vector3::new(0.0, 0.0, -1.5)));
    let got = gate_bbox_px(cam, &pose, &scene.gates[0].torus);
    let pix = ring_pixel_centres(cam, &scene);
    let what = format!("ring at {center_ned:?}, yaw {yaw_deg}°");
    let Some(b) = got else {
        assert!(pix.is_empty(), "{what}: no box, but {} ring pixels", pix.len());
        return None;
    };
    assert!(!pix.is_empty(), "{what}: box {b:?} but no ring pixel");
    let (x0, x1) = pix.iter().fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p.0), a.1.max(p.0)));
    let (y0, y1) = pix.iter().fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p.1), a.1.max(p.1)));
    // Contains every ring pixel's centre, and ends within a pixel of the silhouette (which
    // lies up to a pixel beyond the outermost centres), plus the tube polygon's slack.
    let slack = [x0 - b.x_min, b.x_max - x1, y0 - b.y_min, b.y_max - y1];
    assert!(slack.iter().all(|s| (0.0..1.5).contains(s)), "{what}: {b:?} vs pixels {x0}..{x1}, {y0}..{y1}");
    Some([b.x_min, b.y_min, b.x_max, b.y_max])
}

#[test]
fn a_ring_around_the_field_of_view_has_no_box() {
    let cam = CameraModel::davis346();
    // 0.5 m ahead the image spans ±0.36 × ±0.27 m: all of it inside the ring's hole.
    assert_eq!(check(&cam, Vector3::new(0.5, 0.0, -1.5), 0.0), None);
    assert_eq!(check(&cam, Vector3::new(0.2, 0.05, -1.45), 0.0), None);
}

#[test]
fn a_ring_leaving_the_image_is_boxed_where_it_is_in_view() {
    let cam = CameraModel::davis346();
    // 0.69 m ahead and 1.06 m to the left the ring projects as a circle of ~300 px around a
    // point ~370 px left of the image: only an arc through x ≈ 50–120 is in view, from the
    // top to the bottom border; the ring's off-image parts would reach x = 0.
    let b = check(&cam, Vector3::new(0.69, -1.06, -1.5), 0.0).expect("in view");
    assert!(b[0] > 30.0 && b[2] < 130.0 && b[1] == 0.0 && b[3] == 260.0, "{b:?}");
    // Centred, 1.2 m ahead: its arcs cross all four borders, so the box is the image.
    let b = check(&cam, Vector3::new(1.2, 0.0, -1.5), 0.0).expect("in view");
    assert_eq!(b, [0.0, 0.0, 346.0, 260.0]);
    // Off to one side and low: one arc in a corner.
    check(&cam, Vector3::new(1.5, 1.2, -0.9), 0.0).expect("in view");
    // Seen obliquely, whole.
    check(&cam, Vector3::new(3.0, 0.4, -1.3), 55.0).expect("in view");
}

#[test]
fn a_ring_partly_behind_the_camera_is_boxed_where_it_is_in_view() {
    let cam = CameraModel::davis346();
    // Its plane contains the optical axis' direction: the ring runs from 0.35 m behind the
    // camera to 1.35 m ahead, 0.6 m to the right.
    check(&cam, Vector3::new(0.5, 0.6, -1.5), 90.0).expect("in view");
    check(&cam, Vector3::new(0.2, -0.5, -1.4), 90.0).expect("in view");
}
