//! The pinhole camera: intrinsics, image size and the rigid mount on the vehicle.
//!
//! Frames: the optical frame is "RDF" (x right, y down, z forward, OpenCV); a point
//! `(x, y, z)` with `z > 0` lands on pixel `u = fx·x/z + cx`, `v = fy·y/z + cy`, pixel
//! centres at integer + 0.5 (pixel `(0, 0)` covers `u ∈ [0, 1)`). Calibration files, OpenCV
//! and the wire format (`neuronav_protocol::depth`) put pixel centres at integers instead:
//! [`Intrinsics::from_opencv`] and [`Intrinsics::to_opencv`] convert. The mount places the
//! optical centre at `offset_frd_m` in the body frame and orients the camera by a rotation
//! applied on top of the forward-looking default (optical axis = body forward, image right =
//! body right). This module only does geometry; it knows nothing of pixels' contents.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::vehicle::VehicleState;

/// Pinhole intrinsics, pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Intrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl Intrinsics {
    /// Square pixels, principal point at the image centre, horizontal field of view `hfov_deg`.
    pub fn from_hfov(width: u32, height: u32, hfov_deg: f64) -> Self {
        let f = (width as f64 / 2.0) / (hfov_deg.to_radians() / 2.0).tan();
        Intrinsics { fx: f, fy: f, cx: width as f64 / 2.0, cy: height as f64 / 2.0 }
    }

    /// From intrinsics whose pixel centres are at integers (OpenCV, calibration files): the
    /// principal point moves by half a pixel.
    pub fn from_opencv(k: Intrinsics) -> Self {
        Intrinsics { cx: k.cx + 0.5, cy: k.cy + 0.5, ..k }
    }

    /// The same camera with pixel centres at integers (OpenCV, the wire format).
    pub fn to_opencv(&self) -> Intrinsics {
        Intrinsics { cx: self.cx - 0.5, cy: self.cy - 0.5, ..*self }
    }
}

/// Rotation taking optical RDF vectors to body FRD vectors for a forward-looking camera.
pub fn rdf_to_frd() -> UnitQuaternion<f64> {
    // Columns: images of cam x (right → FRD y), cam y (down → FRD z), cam z (fwd → FRD x).
    let m = Matrix3::new(0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m))
}

/// A pinhole camera rigidly mounted on the vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraModel {
    pub width: u32,
    pub height: u32,
    pub intrinsics: Intrinsics,
    /// Optical centre in the body frame, m.
    pub offset_frd_m: Vector3<f64>,
    /// Extra mount rotation in the body frame (identity = looking forward, upright).
    pub mount_frd: UnitQuaternion<f64>,
}

/// Horizontal field of view shared by the DVS presets, degrees: a DAVIS346 (18.5 µm pixels,
/// 6.4 mm wide array) behind a 4.5 mm lens sees 2·atan(3.2/4.5) = 70.8°. The other presets
/// keep the same field of view so results compare across resolutions.
pub const DVS_PRESET_HFOV_DEG: f64 = 70.8;

impl CameraModel {
    /// Forward-looking camera at the body origin.
    pub fn new(width: u32, height: u32, intrinsics: Intrinsics) -> Self {
        CameraModel {
            width,
            height,
            intrinsics,
            offset_frd_m: Vector3::zeros(),
            mount_frd: UnitQuaternion::identity(),
        }
    }

    /// iniVation DAVIS346: 346×260, 18.5 µm pixels, 4.5 mm lens (fx ≈ 243 px, 70.8° × 56.3°).
    pub fn davis346() -> Self {
        Self::new(346, 260, Intrinsics::from_hfov(346, 260, DVS_PRESET_HFOV_DEG))
    }

    /// A 640×480 sensor (DVXplorer-class), same field of view (fx ≈ 450 px).
    pub fn vga640() -> Self {
        Self::new(640, 480, Intrinsics::from_hfov(640, 480, DVS_PRESET_HFOV_DEG))
    }

    /// A 1280×720 sensor (Sony IMX636-class, 4.86 µm pixels), same horizontal field of view
    /// (fx ≈ 900 px, i.e. a 4.4 mm lens).
    pub fn hd1280() -> Self {
        Self::new(1280, 720, Intrinsics::from_hfov(1280, 720, DVS_PRESET_HFOV_DEG))
    }

    /// Number of pixels.
    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// Rotation optical RDF → body FRD, mount included.
    pub fn cam_to_frd(&self) -> UnitQuaternion<f64> {
        self.mount_frd * rdf_to_frd()
    }

    /// The camera's pose in the world: optical centre (NED, m) and rotation cam(RDF) → NED.
    pub fn pose_in_world(&self, state: &VehicleState) -> (Vector3<f64>, UnitQuaternion<f64>) {
        let pos_ned = state.pos_ned + state.att_frd_to_ned * self.offset_frd_m;
        (pos_ned, state.att_frd_to_ned * self.cam_to_frd())
    }

    /// Pixel coordinates of a point given in the optical frame; `None` behind the camera.
    pub fn project_cam(&self, p_cam: &Vector3<f64>) -> Option<(f64, f64)> {
        if p_cam.z <= 1e-9 {
            return None;
        }
        let k = &self.intrinsics;
        Some((k.fx * p_cam.x / p_cam.z + k.cx, k.fy * p_cam.y / p_cam.z + k.cy))
    }

    /// Pixel coordinates of a world point seen from the camera pose `(pos_ned, q_cam_to_ned)`
    /// (as returned by [`Self::pose_in_world`]); `None` if behind the camera. Points outside
    /// the image still get coordinates (outside `0..width`, `0..height`).
    pub fn project(
        &self,
        p_ned: &Vector3<f64>,
        pose: &(Vector3<f64>, UnitQuaternion<f64>),
    ) -> Option<(f64, f64)> {
        self.project_cam(&(pose.1.inverse() * (p_ned - pose.0)))
    }

    /// Ray direction (optical frame, z = 1, not normalised) through image point `(u, v)`.
    pub fn ray(&self, u: f64, v: f64) -> Vector3<f64> {
        let k = &self.intrinsics;
        Vector3::new((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0)
    }

    /// True if the pixel coordinates fall inside the image.
    pub fn contains(&self, u: f64, v: f64) -> bool {
        u >= 0.0 && v >= 0.0 && u < self.width as f64 && v < self.height as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_have_the_documented_focal_lengths() {
        let d = CameraModel::davis346();
        assert!((d.intrinsics.fx - 243.2).abs() < 0.5, "{}", d.intrinsics.fx);
        assert!((CameraModel::hd1280().intrinsics.fx - 900.6).abs() < 1.0);
        assert_eq!(CameraModel::vga640().pixel_count(), 640 * 480);
    }

    #[test]
    fn forward_camera_looks_north_with_east_to_the_right() {
        let cam = CameraModel::davis346();
        let st = VehicleState::at_rest(Vector3::new(0.0, 0.0, -1.0));
        let pose = cam.pose_in_world(&st);
        let (u, v) = cam.project(&Vector3::new(5.0, 0.0, -1.0), &pose).unwrap();
        assert!((u - 173.0).abs() < 1e-9 && (v - 130.0).abs() < 1e-9);
        let (u, _) = cam.project(&Vector3::new(5.0, 1.0, -1.0), &pose).unwrap();
        assert!(u > 173.0, "east is to the right");
        let (_, v) = cam.project(&Vector3::new(5.0, 0.0, -2.0), &pose).unwrap();
        assert!(v < 130.0, "up is up in the image");
        assert!(cam.project(&Vector3::new(-5.0, 0.0, -1.0), &pose).is_none());
    }

    #[test]
    fn ray_inverts_projection_and_mount_offset_rotates_with_the_body() {
        let mut cam = CameraModel::vga640();
        cam.offset_frd_m = Vector3::new(0.1, 0.0, 0.0);
        let mut st = VehicleState::at_rest(Vector3::new(1.0, 2.0, -3.0));
        st.att_frd_to_ned = UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        let pose = cam.pose_in_world(&st);
        assert!((pose.0 - Vector3::new(1.0, 2.1, -3.0)).norm() < 1e-12, "yawed east");
        let p = pose.0 + pose.1 * (cam.ray(100.5, 50.25) * 4.0);
        let (u, v) = cam.project(&p, &pose).unwrap();
        assert!((u - 100.5).abs() < 1e-9 && (v - 50.25).abs() < 1e-9);
    }
}
