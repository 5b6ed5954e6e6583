//! Shading of the gates' tube as a log intensity, through a small table.
//!
//! The renderer needs `ln(albedo·(ambient + diffuse·max(n·l, 0)))` for every tube pixel of
//! every render; the table turns the logarithm into two loads and a multiply-add. Not a
//! general shading model: constant lighting, Lambertian tube only.

use super::scene::Lighting;

/// `ln(albedo·(ambient + diffuse·max(cos, 0)))` of the gates as a table over `cos ∈ [0, 1]`
/// with linear interpolation, rebuilt when the lighting changes. Linear interpolation of
/// `ln(a + b·x)` with step `h` is off by at most `h²·b²/(8a²)`; the table is used only when
/// that bound is below `SHADE_LUT_MAX_ERR` (1e-6 ln units, 1/200000 of a DVS threshold;
/// 1e-7 for the default lighting), otherwise the logarithm is taken exactly.
#[derive(Debug, Clone, Default)]
pub struct ShadeLut {
    key: Option<(f64, f64, f64)>,
    usable: bool,
    table: Vec<f32>,
}

const SHADE_LUT_N: usize = 2048;
const SHADE_LUT_MAX_ERR: f64 = 1e-6;

impl ShadeLut {
    pub fn exact(lt: &Lighting, cos: f64) -> f32 {
        ((lt.gate_albedo * (lt.ambient + lt.diffuse * cos.max(0.0))) as f32).ln()
    }

    pub fn prepare(&mut self, lt: &Lighting) {
        let key = (lt.gate_albedo, lt.ambient, lt.diffuse);
        if self.key == Some(key) {
            return;
        }
        self.key = Some(key);
        let h = 1.0 / SHADE_LUT_N as f64;
        let bound = h * h * lt.diffuse * lt.diffuse / (8.0 * lt.ambient * lt.ambient);
        self.usable = lt.ambient > 0.0 && lt.diffuse >= 0.0 && bound < SHADE_LUT_MAX_ERR;
        self.table.clear();
        if self.usable {
            self.table.extend((0..=SHADE_LUT_N + 1).map(|j| Self::exact(lt, (j as f64 * h).min(1.0))));
        }
    }

    #[inline(always)]
    pub fn log_i(&self, lt: &Lighting, cos: f64) -> f32 {
        if !self.usable {
            return Self::exact(lt, cos);
        }
        let pos = (cos.clamp(0.0, 1.0) * SHADE_LUT_N as f64) as f32;
        let j = (pos as usize).min(SHADE_LUT_N);
        let f = pos - j as f32;
        self.table[j] + (self.table[j + 1] - self.table[j]) * f
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_matches_the_exact_logarithm_within_its_bound() {
        let lt = Lighting::default();
        let mut lut = ShadeLut::default();
        lut.prepare(&lt);
        assert!(lut.usable, "default lighting is tabulated");
        let mut worst: f64 = 0.0;
        // cos = n·l of unit vectors: ≤ 1 (the table clamps there), negative values shade as 0.
        for k in -100..=10_000 {
            let cos = k as f64 / 10_000.0;
            let err = (lut.log_i(&lt, cos) - ShadeLut::exact(&lt, cos)).abs() as f64;
            worst = worst.max(err);
        }
        // The interpolation bound plus f32 rounding of values near ln(0.33).
        assert!(worst < SHADE_LUT_MAX_ERR + 4e-7, "worst error {worst}");
    }

    #[test]
    fn dark_ambient_falls_back_to_exact_and_lighting_changes_rebuild() {
        let mut lt = Lighting { ambient: 0.0, diffuse: 1.0, ..Lighting::default() };
        let mut lut = ShadeLut::default();
        lut.prepare(&lt);
        assert!(!lut.usable);
        assert_eq!(lut.log_i(&lt, 0.3), ShadeLut::exact(&lt, 0.3));
        lt.ambient = 0.5;
        lut.prepare(&lt);
        assert!(lut.usable);
        assert!((lut.log_i(&lt, 0.3) - ShadeLut::exact(&lt, 0.3)).abs() < 1e-6);
    }
}
