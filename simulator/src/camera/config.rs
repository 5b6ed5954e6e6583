//! `[sensors]` configuration: typed, unknown keys rejected, every default documented.
//!
//! ```toml
//! [sensors.dvs]
//! camera = { preset = "hd1280", mount_rpy_deg = [0.0, 10.0, 0.0] }   # 10° nose-up mount
//! model = { preset = "realistic", shot_noise_rate_hz = 0.1 }           # preset + overrides
//! batch_span_us = 1000
//! render = { max_px_per_step = 1.0, max_gate_px_per_step = 4.0 }
//! [sensors.depth]
//! rate_hz = 30.0
//! camera = { preset = "depth320" }
//! ```

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::depth::DepthConfig;
use super::dvs::DvsConfig;
use super::model::{CameraModel, DVS_PRESET_HFOV_DEG, Intrinsics};
use super::rate::RenderRateConfig;

/// Named camera geometries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum CameraPreset {
    /// DAVIS346: 346×260, 70.8° HFoV (4.5 mm lens).
    #[default]
    Davis346,
    /// 640×480, 70.8° HFoV.
    Vga640,
    /// 1280×720 (IMX636-class), 70.8° HFoV.
    Hd1280,
    /// Depth stream, 320×240, 87° HFoV (RealSense D435-like).
    Depth320,
}

impl CameraPreset {
    fn size_and_hfov(self) -> (u32, u32, f64) {
        match self {
            CameraPreset::Davis346 => (346, 260, DVS_PRESET_HFOV_DEG),
            CameraPreset::Vga640 => (640, 480, DVS_PRESET_HFOV_DEG),
            CameraPreset::Hd1280 => (1280, 720, DVS_PRESET_HFOV_DEG),
            CameraPreset::Depth320 => (320, 240, 87.0),
        }
    }
}

/// A camera: a preset plus optional overrides, and the mount.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct CameraSpec {
    /// Base geometry (default `davis346`).
    pub preset: CameraPreset,
    /// Override the preset's width, px.
    pub width: Option<u32>,
    /// Override the preset's height, px.
    pub height: Option<u32>,
    /// Override the horizontal field of view, degrees (square pixels, centred).
    pub hfov_deg: Option<f64>,
    /// Full intrinsics, px, as a calibration gives them (OpenCV: the centre of the top-left
    /// pixel is `(0, 0)`, so a centred principal point is `((width − 1)/2, (height − 1)/2)`);
    /// take precedence over `hfov_deg`.
    pub intrinsics: Option<Intrinsics>,
    /// Optical centre in the body frame FRD, m (default `[0, 0, 0]`).
    pub mount_offset_frd_m: [f64; 3],
    /// Mount rotation roll, pitch (positive = looking up), yaw (positive = right), degrees,
    /// applied to the forward-looking default (default `[0, 0, 0]`).
    pub mount_rpy_deg: [f64; 3],
}

impl CameraSpec {
    /// The camera model this describes, or why it is invalid.
    pub fn model(&self) -> Result<CameraModel, String> {
        let (w0, h0, hfov0) = self.preset.size_and_hfov();
        let (w, h) = (self.width.unwrap_or(w0), self.height.unwrap_or(h0));
        if !(2..=8192).contains(&w) || !(2..=8192).contains(&h) {
            return Err(format!("image size must be 2..=8192 px per side, got {w}×{h}"));
        }
        let hfov = self.hfov_deg.unwrap_or(hfov0);
        if !(hfov.is_finite() && hfov > 1.0 && hfov < 170.0) {
            return Err(format!("hfov_deg must be in (1, 170), got {hfov}"));
        }
        let k =
            self.intrinsics.map(Intrinsics::from_opencv).unwrap_or_else(|| Intrinsics::from_hfov(w, h, hfov));
        if !(k.fx.is_finite()
            && k.fx > 0.0
            && k.fy.is_finite()
            && k.fy > 0.0
            && k.cx.is_finite()
            && k.cy.is_finite())
        {
            return Err(format!("intrinsics must be finite with fx, fy > 0, got {k:?}"));
        }
        if self.mount_offset_frd_m.iter().chain(&self.mount_rpy_deg).any(|v| !v.is_finite()) {
            return Err("mount offset and rotation must be finite".into());
        }
        let mut m = CameraModel::new(w, h, k);
        m.offset_frd_m = Vector3::from(self.mount_offset_frd_m);
        let [r, p, y] = self.mount_rpy_deg.map(f64::to_radians);
        m.mount_frd = UnitQuaternion::from_euler_angles(r, p, y);
        Ok(m)
    }
}

/// Named pixel models.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum DvsPreset {
    /// [`DvsConfig::clean`].
    Clean,
    /// [`DvsConfig::realistic`] (default).
    #[default]
    Realistic,
}

/// A pixel model: a preset plus optional overrides of any of its fields.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct DvsSpec {
    pub preset: DvsPreset,
    pub threshold_on: Option<f64>,
    pub threshold_off: Option<f64>,
    pub threshold_sigma: Option<f64>,
    pub refractory_us: Option<u32>,
    pub shot_noise_rate_hz: Option<f64>,
    pub leak_rate_hz: Option<f64>,
    pub lowpass_cutoff_hz: Option<f64>,
    pub lowpass_intensity_dependent: Option<bool>,
}

impl DvsSpec {
    /// The resolved pixel model.
    pub fn resolve(&self) -> DvsConfig {
        let b = match self.preset {
            DvsPreset::Clean => DvsConfig::clean(),
            DvsPreset::Realistic => DvsConfig::realistic(),
        };
        DvsConfig {
            threshold_on: self.threshold_on.unwrap_or(b.threshold_on),
            threshold_off: self.threshold_off.unwrap_or(b.threshold_off),
            threshold_sigma: self.threshold_sigma.unwrap_or(b.threshold_sigma),
            refractory_us: self.refractory_us.unwrap_or(b.refractory_us),
            shot_noise_rate_hz: self.shot_noise_rate_hz.unwrap_or(b.shot_noise_rate_hz),
            leak_rate_hz: self.leak_rate_hz.unwrap_or(b.leak_rate_hz),
            lowpass_cutoff_hz: self.lowpass_cutoff_hz.unwrap_or(b.lowpass_cutoff_hz),
            lowpass_intensity_dependent: self
                .lowpass_intensity_dependent
                .unwrap_or(b.lowpass_intensity_dependent),
        }
    }
}

/// The event camera (`[sensors.dvs]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DvsCameraConfig {
    /// Produce events at all (default true).
    pub enabled: bool,
    /// Geometry (default preset `davis346`, forward-looking at the body origin).
    pub camera: CameraSpec,
    /// Pixel model (default preset `realistic`).
    pub model: DvsSpec,
    /// Simulated time per event batch, µs (default 1000).
    pub batch_span_us: u32,
    /// Render scheduling (defaults: 200 Hz–10 kHz, ≤ 1 px of background and ≤ 4 px of gate
    /// motion per sample, the gates' silhouettes timed within it, and ≤ 0.1 of a tube's width).
    pub render: RenderRateConfig,
}

impl Default for DvsCameraConfig {
    fn default() -> Self {
        DvsCameraConfig {
            enabled: true,
            camera: CameraSpec::default(),
            model: DvsSpec::default(),
            batch_span_us: 1000,
            render: RenderRateConfig::default(),
        }
    }
}

/// Everything under `[sensors]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct SensorsConfig {
    pub dvs: DvsCameraConfig,
    pub depth: DepthConfig,
}

impl SensorsConfig {
    /// Defaults with the DVS geometry of preset `name` (`davis346`, `vga640`, `hd1280`) and the
    /// pixel model `clean` or `realistic` when `name` has the suffix `_clean` / `_realistic`.
    pub fn preset(name: &str) -> Option<SensorsConfig> {
        let (cam, model) = match name.rsplit_once('_') {
            Some((c, "clean")) => (c, DvsPreset::Clean),
            Some((c, "realistic")) => (c, DvsPreset::Realistic),
            _ => (name, DvsPreset::Realistic),
        };
        let preset = match cam {
            "davis346" => CameraPreset::Davis346,
            "vga640" => CameraPreset::Vga640,
            "hd1280" => CameraPreset::Hd1280,
            _ => return None,
        };
        let mut c = SensorsConfig::default();
        c.dvs.camera.preset = preset;
        c.dvs.model.preset = model;
        Some(c)
    }

    /// Parses a `[sensors]` table from TOML text and validates it.
    pub fn from_toml_str(text: &str) -> Result<SensorsConfig, String> {
        let c: SensorsConfig = toml::from_str(text).map_err(|e| e.to_string())?;
        c.validate()?;
        Ok(c)
    }

    /// Checks every field; the error names the offending one.
    pub fn validate(&self) -> Result<(), String> {
        let d = &self.dvs;
        d.camera.model().map_err(|e| format!("sensors.dvs.camera: {e}"))?;
        d.model.resolve().validate().map_err(|e| format!("sensors.dvs.model: {e}"))?;
        d.render.validate().map_err(|e| format!("sensors.dvs.render: {e}"))?;
        if d.batch_span_us == 0 || d.batch_span_us > 1_000_000 {
            return Err(format!("sensors.dvs.batch_span_us must be in 1..=1000000, got {}", d.batch_span_us));
        }
        self.depth.validate().map_err(|e| format!("sensors.{e}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_parse_from_empty_and_overrides_apply() {
        let c = SensorsConfig::from_toml_str("").unwrap();
        assert_eq!(c, SensorsConfig::default());
        assert_eq!(c.dvs.model.resolve(), DvsConfig::realistic());
        let c = SensorsConfig::from_toml_str(
            "[dvs]\ncamera = { preset = \"hd1280\", mount_rpy_deg = [0.0, 10.0, 0.0] }\n\
             model = { preset = \"clean\", refractory_us = 100 }\n[depth]\nrate_hz = 15.0\n",
        )
        .unwrap();
        let m = c.dvs.camera.model().unwrap();
        assert_eq!((m.width, m.height), (1280, 720));
        let r = c.dvs.model.resolve();
        assert_eq!((r.refractory_us, r.shot_noise_rate_hz), (100, 0.0));
        assert_eq!(c.depth.rate_hz, 15.0);
        let c = SensorsConfig::from_toml_str(
            "[dvs.render]\nmax_gate_px_per_step = 2.5\nmax_tube_fraction_per_step = 0.2\n",
        )
        .unwrap();
        assert_eq!((c.dvs.render.max_gate_px_per_step, c.dvs.render.max_tube_fraction_per_step), (2.5, 0.2));
        assert_eq!(c.dvs.render.max_px_per_step, 1.0, "the others keep their defaults");
        assert_eq!(SensorsConfig::preset("vga640_clean").unwrap().dvs.camera.preset, CameraPreset::Vga640);
        assert!(SensorsConfig::preset("vga641").is_none());
    }

    #[test]
    fn configured_intrinsics_are_read_with_pixel_centres_at_integers() {
        let text = "[dvs.camera]\nintrinsics = { fx = 243.0, fy = 243.0, cx = 172.5, cy = 129.5 }\n";
        let m = SensorsConfig::from_toml_str(text).unwrap().dvs.camera.model().unwrap();
        // A calibration's centred principal point is the image's centre.
        assert_eq!((m.intrinsics.cx, m.intrinsics.cy), (173.0, 130.0));
        assert_eq!(m.intrinsics.to_opencv(), Intrinsics { fx: 243.0, fy: 243.0, cx: 172.5, cy: 129.5 });
    }

    #[test]
    fn bad_configs_are_rejected_with_the_field_name() {
        for (text, field) in [
            ("[dvs]\nbogus = 1\n", "bogus"),
            ("[dvs]\nbatch_span_us = 0\n", "batch_span_us"),
            ("[dvs.model]\nthreshold_on = -0.2\n", "threshold_on"),
            // f32 steps of 1e-8 vanish: a pixel would fire 10 000 times per change.
            ("[dvs.model]\nthreshold_off = 1e-8\n", "threshold_off"),
            ("[dvs.camera]\nwidth = 1\n", "image size"),
            ("[dvs.render]\nmin_rate_hz = 0.0\n", "min_rate_hz"),
            ("[dvs.render]\nmax_gate_px_per_step = 0.0\n", "max_gate_px_per_step"),
            ("[dvs.render]\nmax_tube_fraction_per_step = 2.0\n", "max_tube_fraction_per_step"),
            ("[dvs.render]\nmax_gate_px = 2.0\n", "max_gate_px"),
            ("[depth]\nrange_min_m = 5.0\nrange_max_m = 1.0\n", "depth range"),
            ("[depth]\ndropout_prob = 2.0\n", "dropout_prob"),
        ] {
            let err = SensorsConfig::from_toml_str(text).unwrap_err();
            assert!(err.contains(field), "{text}: {err}");
        }
    }
}
