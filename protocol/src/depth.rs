//! Depth image v1: one depth frame with the camera's intrinsics and pose, binary,
//! little-endian.
//!
//! This module encodes and decodes the payload of `neuronav/<id>/sensors/depth`. It does
//! not render or filter depth (the simulator's depth camera or a driver does) and does no
//! geometry beyond the pinhole back-projection in [`CameraIntrinsics::unproject`].
//!
//! # Layout
//!
//! A message is a 96-byte header followed by `width * height` depth values. All fields are
//! little-endian; floats are IEEE 754. The total length is exactly `96 + 2 * width * height`,
//! computed without overflow ([`encoded_len`], in `u64`), also on 32-bit targets.
//!
//! | offset | size | type | field | meaning and constraint |
//! |---:|---:|---|---|---|
//! | 0 | 4 | `[u8; 4]` | magic | `b"NVDP"` (`4E 56 44 50`) |
//! | 4 | 2 | `u16` | version | `1` |
//! | 6 | 2 | `u16` | header_len | `96`, offset of the first depth value |
//! | 8 | 2 | `u16` | width | image width in pixels, `>= 1` |
//! | 10 | 2 | `u16` | height | image height in pixels, `>= 1` |
//! | 12 | 4 | `u32` | seq | frame sequence number, `+1` per frame, wraps |
//! | 16 | 8 | `u64` | t_us | capture time, µs (sensor clock: sim time or hardware time) |
//! | 24 | 4 | `f32` | fx | focal length along x, pixels, finite, `> 0` |
//! | 28 | 4 | `f32` | fy | focal length along y, pixels, finite, `> 0` |
//! | 32 | 4 | `f32` | cx | principal point x, pixels, finite |
//! | 36 | 4 | `f32` | cy | principal point y, pixels, finite |
//! | 40 | 24 | `f64 x 3` | pos_ned_m | camera optical centre in the world frame (local NED), m, finite |
//! | 64 | 32 | `f64 x 4` | q_cam_to_ned_wxyz | rotation camera → NED as a quaternion `(w, x, y, z)`, finite, norm within `1e-6` of 1 |
//! | 96 | `2 * width * height` | `u16` | depth_mm | row-major (row 0 = top, column 0 = left), millimetres along the optical axis (z) |
//!
//! The camera frame is the optical frame "RDF" (OpenCV): x right, y down, z forward. A point
//! `(x, y, z)` in it projects to `u = fx * x / z + cx`, `v = fy * y / z + cy`, where pixel
//! `(col, row)` has its centre at `(u, v) = (col, row)`. A point in the camera frame maps to
//! the world as `p_ned = pos_ned_m + R(q_cam_to_ned) * p_cam`.
//!
//! Depth values are the z coordinate (not the ray length) in millimetres, `1..=65535`
//! (1 mm to 65.535 m); `0` ([`DEPTH_INVALID`]) means no measurement (out of range, no
//! return, masked). No other value is special.
//!
//! With `struct`: header `struct.unpack_from("<4sHHHHIQ4f3d4d", buf, 0)`; with numpy:
//! `np.frombuffer(buf, dtype="<u2", count=width * height, offset=96).reshape(height, width)`.
//!
//! A decoder rejects, with [`ProtocolError`], any message that breaks one of these rules.
//! [`DepthImageView::parse`] reads the values in place, without copying.
//!
//! # Example
//!
//! ```
//! use neuronav_protocol::depth::*;
//!
//! let header = DepthImageHeader {
//!     width: 2, height: 1, seq: 0, t_us: 5_000,
//!     intrinsics: CameraIntrinsics { fx: 100.0, fy: 100.0, cx: 0.5, cy: 0.0 },
//!     pose: CameraPose { pos_ned_m: [0.0, 0.0, -1.5], q_cam_to_ned_wxyz: [0.5, 0.5, 0.5, 0.5] },
//! };
//! let mut buf = Vec::new();
//! encode_depth_image(&header, &[DEPTH_INVALID, 2_500], &mut buf)?;
//! let image = DepthImageView::parse(&buf)?;
//! assert_eq!((image.depth_m(0, 0), image.depth_m(1, 0)), (None, Some(2.5)));
//! # Ok::<(), neuronav_protocol::ProtocolError>(())
//! ```

use crate::ProtocolError;
use crate::error::WireFormat;

/// `b"NVDP"`.
pub const DEPTH_IMAGE_MAGIC: [u8; 4] = *b"NVDP";
/// The version this module writes and reads.
pub const DEPTH_IMAGE_VERSION: u16 = 1;
/// Header size of version 1, bytes.
pub const DEPTH_IMAGE_HEADER_LEN: usize = 96;
/// The depth value meaning "no measurement".
pub const DEPTH_INVALID: u16 = 0;
/// Largest accepted deviation of the pose quaternion's norm from 1.
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-6;

const FORMAT: WireFormat = WireFormat::DepthImage;

/// Pinhole intrinsics, pixels (no distortion: images are rectified).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CameraIntrinsics {
    pub fx: f32,
    pub fy: f32,
    pub cx: f32,
    pub cy: f32,
}

impl CameraIntrinsics {
    /// Back-projects pixel coordinates `(u, v)` at depth `z_m` to a point in the camera's
    /// optical (RDF) frame, metres.
    pub fn unproject(&self, u: f32, v: f32, z_m: f32) -> [f32; 3] {
        [(u - self.cx) / self.fx * z_m, (v - self.cy) / self.fy * z_m, z_m]
    }
}

/// Camera pose in the world frame at capture time.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CameraPose {
    /// Optical centre, local NED, m.
    pub pos_ned_m: [f64; 3],
    /// Rotation from the camera's optical frame (RDF) to NED, `(w, x, y, z)`, unit norm.
    pub q_cam_to_ned_wxyz: [f64; 4],
}

/// Everything in a depth image except the values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthImageHeader {
    pub width: u16,
    pub height: u16,
    /// Frame sequence number, +1 per frame, wrapping.
    pub seq: u32,
    /// Capture time, µs.
    pub t_us: u64,
    pub intrinsics: CameraIntrinsics,
    pub pose: CameraPose,
}

impl DepthImageHeader {
    /// Number of pixels, `width * height`.
    pub fn pixel_count(&self) -> usize {
        usize::from(self.width) * usize::from(self.height)
    }

    /// Checks the header rules of the layout (sizes, intrinsics, pose); the encoder and the
    /// decoder both apply it.
    pub fn validate(&self) -> Result<(), ProtocolError> {
        let reject = |field, value: String, limit: &str| ProtocolError::FieldOutOfRange {
            format: FORMAT,
            field,
            value,
            limit: limit.to_owned(),
        };
        if self.width == 0 {
            return Err(reject("width", "0".into(), "must be at least 1"));
        }
        if self.height == 0 {
            return Err(reject("height", "0".into(), "must be at least 1"));
        }
        let k = &self.intrinsics;
        for (field, v) in [("fx", k.fx), ("fy", k.fy)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(reject(field, v.to_string(), "must be finite and > 0"));
            }
        }
        for (field, v) in [("cx", k.cx), ("cy", k.cy)] {
            if !v.is_finite() {
                return Err(reject(field, v.to_string(), "must be finite"));
            }
        }
        let p = &self.pose;
        const POS: [&str; 3] = ["pos_ned_m[0]", "pos_ned_m[1]", "pos_ned_m[2]"];
        for (field, v) in POS.into_iter().zip(p.pos_ned_m) {
            if !v.is_finite() {
                return Err(reject(field, v.to_string(), "must be finite"));
            }
        }
        const Q: [&str; 4] =
            ["q_cam_to_ned_wxyz[0]", "q_cam_to_ned_wxyz[1]", "q_cam_to_ned_wxyz[2]", "q_cam_to_ned_wxyz[3]"];
        for (field, v) in Q.into_iter().zip(p.q_cam_to_ned_wxyz) {
            if !v.is_finite() {
                return Err(reject(field, v.to_string(), "must be finite"));
            }
        }
        let norm = p.q_cam_to_ned_wxyz.iter().map(|c| c * c).sum::<f64>().sqrt();
        if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
            return Err(reject(
                "q_cam_to_ned_wxyz (norm)",
                norm.to_string(),
                "must be within 1e-6 of 1 (a unit quaternion)",
            ));
        }
        Ok(())
    }
}

/// Bytes an encoded image of `width x height` takes, `96 + 2 * width * height`.
///
/// In `u64`, where it cannot overflow (at most `96 + 2 * 65535^2`, about 8.6 GB): in a 32-bit
/// `usize` it would wrap for large sizes.
pub const fn encoded_len(width: u16, height: u16) -> u64 {
    DEPTH_IMAGE_HEADER_LEN as u64 + 2 * (width as u64) * (height as u64)
}

/// Encodes a depth image (values row-major, millimetres) into `out`, which is cleared
/// first; its capacity is reused. Checks the same rules as [`DepthImageView::parse`]; on
/// error `out` is left empty.
pub fn encode_depth_image(
    h: &DepthImageHeader,
    depth_mm: &[u16],
    out: &mut Vec<u8>,
) -> Result<(), ProtocolError> {
    out.clear();
    h.validate()?;
    if depth_mm.len() != h.pixel_count() {
        return Err(ProtocolError::LengthMismatch {
            format: FORMAT,
            field: "width * height",
            value: h.pixel_count() as u64,
            expected: h.pixel_count() as u64,
            actual: depth_mm.len() as u64,
            unit: "depth values",
        });
    }
    out.reserve(DEPTH_IMAGE_HEADER_LEN + std::mem::size_of_val(depth_mm));
    out.extend_from_slice(&DEPTH_IMAGE_MAGIC);
    out.extend_from_slice(&DEPTH_IMAGE_VERSION.to_le_bytes());
    out.extend_from_slice(&(DEPTH_IMAGE_HEADER_LEN as u16).to_le_bytes());
    out.extend_from_slice(&h.width.to_le_bytes());
    out.extend_from_slice(&h.height.to_le_bytes());
    out.extend_from_slice(&h.seq.to_le_bytes());
    out.extend_from_slice(&h.t_us.to_le_bytes());
    let k = &h.intrinsics;
    for v in [k.fx, k.fy, k.cx, k.cy] {
        out.extend_from_slice(&v.to_le_bytes());
    }
    for v in h.pose.pos_ned_m.iter().chain(&h.pose.q_cam_to_ned_wxyz) {
        out.extend_from_slice(&v.to_le_bytes());
    }
    for v in depth_mm {
        out.extend_from_slice(&v.to_le_bytes());
    }
    Ok(())
}

/// A validated depth image, borrowing the message bytes.
#[derive(Debug, Clone, Copy)]
pub struct DepthImageView<'a> {
    header: DepthImageHeader,
    values: &'a [[u8; 2]],
}

impl<'a> DepthImageView<'a> {
    /// Checks every rule of the layout (see the module docs).
    pub fn parse(bytes: &'a [u8]) -> Result<Self, ProtocolError> {
        let header = parse_header(bytes)?;
        let (values, rest) = bytes[DEPTH_IMAGE_HEADER_LEN..].as_chunks::<2>();
        debug_assert!(rest.is_empty() && values.len() == header.pixel_count());
        Ok(DepthImageView { header, values })
    }

    pub fn header(&self) -> &DepthImageHeader {
        &self.header
    }

    pub fn width(&self) -> u16 {
        self.header.width
    }

    pub fn height(&self) -> u16 {
        self.header.height
    }

    /// Raw value at column `x`, row `y`, millimetres ([`DEPTH_INVALID`] = no measurement),
    /// or `None` outside the image.
    pub fn get(&self, x: u16, y: u16) -> Option<u16> {
        if x >= self.header.width || y >= self.header.height {
            return None;
        }
        let i = usize::from(y) * usize::from(self.header.width) + usize::from(x);
        Some(u16::from_le_bytes(self.values[i]))
    }

    /// Raw value at column `x`, row `y`, millimetres ([`DEPTH_INVALID`] = no measurement).
    ///
    /// # Panics
    /// If `x >= width` or `y >= height`, like slice indexing; use [`Self::get`] otherwise.
    pub fn get_mm(&self, x: u16, y: u16) -> u16 {
        match self.get(x, y) {
            Some(v) => v,
            None => panic!(
                "pixel ({x}, {y}) outside the {}x{} depth image",
                self.header.width, self.header.height
            ),
        }
    }

    /// Depth at column `x`, row `y` in metres; `None` if invalid or outside the image.
    pub fn depth_m(&self, x: u16, y: u16) -> Option<f32> {
        match self.get(x, y) {
            None | Some(DEPTH_INVALID) => None,
            Some(mm) => Some(f32::from(mm) / 1000.0),
        }
    }

    /// Every value, row-major.
    pub fn iter(&self) -> DepthValues<'a> {
        DepthValues { inner: self.values.iter() }
    }

    /// Row `y` (top = 0), or `None` outside the image.
    pub fn row(&self, y: u16) -> Option<DepthValues<'a>> {
        let w = usize::from(self.header.width);
        let start = usize::from(y) * w;
        self.values.get(start..start + w).map(|r| DepthValues { inner: r.iter() })
    }

    /// The rows, top to bottom.
    pub fn rows(&self) -> impl ExactSizeIterator<Item = DepthValues<'a>> + use<'a> {
        self.values.chunks_exact(usize::from(self.header.width)).map(|r| DepthValues { inner: r.iter() })
    }

    /// Copies the values (row-major, mm) into `out`, clearing it first.
    pub fn copy_to(&self, out: &mut Vec<u16>) {
        out.clear();
        out.extend(self.iter());
    }
}

/// Depth values in millimetres, decoded on the fly.
#[derive(Debug, Clone)]
pub struct DepthValues<'a> {
    inner: std::slice::Iter<'a, [u8; 2]>,
}

impl Iterator for DepthValues<'_> {
    type Item = u16;
    #[inline]
    fn next(&mut self) -> Option<u16> {
        self.inner.next().map(|b| u16::from_le_bytes(*b))
    }
    #[inline]
    fn size_hint(&self) -> (usize, Option<usize>) {
        self.inner.size_hint()
    }
}

impl DoubleEndedIterator for DepthValues<'_> {
    fn next_back(&mut self) -> Option<u16> {
        self.inner.next_back().map(|b| u16::from_le_bytes(*b))
    }
}

impl ExactSizeIterator for DepthValues<'_> {}
impl std::iter::FusedIterator for DepthValues<'_> {}

fn bytes_at<const N: usize>(b: &[u8], at: usize) -> [u8; N] {
    let mut a = [0u8; N];
    a.copy_from_slice(&b[at..at + N]);
    a
}

fn f64_at(b: &[u8], at: usize) -> f64 {
    f64::from_le_bytes(bytes_at(b, at))
}

fn f32_at(b: &[u8], at: usize) -> f32 {
    f32::from_le_bytes(bytes_at(b, at))
}

fn parse_header(b: &[u8]) -> Result<DepthImageHeader, ProtocolError> {
    if b.len() < DEPTH_IMAGE_HEADER_LEN {
        return Err(ProtocolError::Truncated { format: FORMAT, len: b.len(), min: DEPTH_IMAGE_HEADER_LEN });
    }
    let magic: [u8; 4] = bytes_at(b, 0);
    if magic != DEPTH_IMAGE_MAGIC {
        return Err(ProtocolError::BadMagic { format: FORMAT, found: magic, expected: DEPTH_IMAGE_MAGIC });
    }
    let version = u16::from_le_bytes(bytes_at(b, 4));
    if version != DEPTH_IMAGE_VERSION {
        return Err(ProtocolError::UnsupportedVersion {
            format: FORMAT,
            found: version,
            supported: DEPTH_IMAGE_VERSION,
        });
    }
    let header_len = u16::from_le_bytes(bytes_at(b, 6));
    if usize::from(header_len) != DEPTH_IMAGE_HEADER_LEN {
        return Err(ProtocolError::BadHeaderLen {
            format: FORMAT,
            found: header_len,
            expected: DEPTH_IMAGE_HEADER_LEN as u16,
        });
    }
    let header = DepthImageHeader {
        width: u16::from_le_bytes(bytes_at(b, 8)),
        height: u16::from_le_bytes(bytes_at(b, 10)),
        seq: u32::from_le_bytes(bytes_at(b, 12)),
        t_us: u64::from_le_bytes(bytes_at(b, 16)),
        intrinsics: CameraIntrinsics {
            fx: f32_at(b, 24),
            fy: f32_at(b, 28),
            cx: f32_at(b, 32),
            cy: f32_at(b, 36),
        },
        pose: CameraPose {
            pos_ned_m: [f64_at(b, 40), f64_at(b, 48), f64_at(b, 56)],
            q_cam_to_ned_wxyz: [f64_at(b, 64), f64_at(b, 72), f64_at(b, 80), f64_at(b, 88)],
        },
    };
    header.validate()?;
    let expected = encoded_len(header.width, header.height);
    if b.len() as u64 != expected {
        return Err(ProtocolError::LengthMismatch {
            format: FORMAT,
            field: "width * height",
            value: header.pixel_count() as u64,
            expected,
            actual: b.len() as u64,
            unit: "bytes",
        });
    }
    Ok(header)
}
