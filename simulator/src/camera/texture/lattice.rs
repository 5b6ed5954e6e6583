//! Value-noise octaves as tables of their lattice cells, for the background renderer.
//!
//! [`super::albedo`] hashes the four lattice corners of each octave at every pixel (eight
//! 64-bit hashes per pixel). A [`LatticeTable`] hashes each lattice point of a rectangular
//! window once and stores every cell as the four coefficients of its bilinear form in the
//! smoothstepped fractions, `v = k0 + k1·sx + k2·sy + k3·sx·sy` (already scaled by the
//! octave's amplitude and centred on 0), so that a pixel costs one 16-byte load per octave.
//! The values are the same lattice values (rounded to f32: 6e-8 relative), so the pattern is
//! the same as the reference's. The window is chosen by the caller to cover every point where
//! the octave's level-of-detail weight is non-zero; tables are rebuilt only when that region
//! leaves the window (which has a margin), and their contents depend only on the seed and the
//! lattice points, never on the history, so rendering stays deterministic.

use super::hash2;

/// Largest table, cells (16 MB); larger regions fall back to the exact per-pixel texture.
pub const MAX_CELLS: usize = 1 << 20;

/// An inclusive rectangle of lattice cells (cell `(i, j)` spans `[i, i+1) × [j, j+1)` in
/// lattice units).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CellWindow {
    pub i0: i64,
    pub i1: i64,
    pub j0: i64,
    pub j1: i64,
}

impl CellWindow {
    /// The cells covering `[s0, s1] × [t0, t1]` (lattice units, finite) plus `margin` cells on
    /// every side; `None` if that is empty or absurdly large.
    pub fn covering(s0: f64, s1: f64, t0: f64, t1: f64, margin: i64) -> Option<Self> {
        if !(s0 <= s1 && t0 <= t1) || [s0, s1, t0, t1].iter().any(|v| !v.is_finite() || v.abs() > 1e15) {
            return None;
        }
        Some(CellWindow {
            i0: s0.floor() as i64 - margin,
            i1: s1.floor() as i64 + margin,
            j0: t0.floor() as i64 - margin,
            j1: t1.floor() as i64 + margin,
        })
    }

    pub fn cells(&self) -> u128 {
        (self.i1 - self.i0 + 1) as u128 * (self.j1 - self.j0 + 1) as u128
    }

    pub fn contains(&self, o: &CellWindow) -> bool {
        self.i0 <= o.i0 && o.i1 <= self.i1 && self.j0 <= o.j0 && o.j1 <= self.j1
    }

    fn grown(&self, by: i64) -> CellWindow {
        CellWindow { i0: self.i0 - by, i1: self.i1 + by, j0: self.j0 - by, j1: self.j1 + by }
    }
}

/// One octave of one seeded surface texture over a window of lattice cells.
#[derive(Debug, Clone, Default)]
pub struct LatticeTable {
    key: Option<(u64, u64)>,
    window: Option<CellWindow>,
    cells: Vec<[f32; 4]>,
    corners: Vec<f64>,
}

impl LatticeTable {
    /// Makes the table cover `need` for lattice seed `seed` and amplitude `amp` (rebuilding
    /// with a margin if it does not); false if `need` is larger than [`MAX_CELLS`].
    pub fn ensure(&mut self, seed: u64, amp: f64, need: &CellWindow) -> bool {
        let key = (seed, amp.to_bits());
        if self.key == Some(key) && self.window.is_some_and(|w| w.contains(need)) {
            return true;
        }
        if need.cells() > MAX_CELLS as u128 {
            self.key = None;
            self.window = None;
            return false;
        }
        // Margin: a quarter of the larger side (at least 4 cells), so a camera drifting across
        // the texture rebuilds rarely; not beyond the size cap.
        let side = (need.i1 - need.i0).max(need.j1 - need.j0) + 1;
        let mut win = need.grown((side / 4).max(4));
        if win.cells() > MAX_CELLS as u128 {
            win = *need;
        }
        self.build(seed, amp, win);
        self.key = Some(key);
        self.window = Some(win);
        true
    }

    fn build(&mut self, seed: u64, amp: f64, w: CellWindow) {
        let (ni, nj) = ((w.i1 - w.i0 + 1) as usize, (w.j1 - w.j0 + 1) as usize);
        self.corners.clear();
        for j in 0..=nj as i64 {
            self.corners.extend((0..=ni as i64).map(|i| hash2(seed, w.i0 + i, w.j0 + j)));
        }
        self.cells.clear();
        let row = ni + 1;
        for j in 0..nj {
            for i in 0..ni {
                let a = self.corners[j * row + i];
                let b = self.corners[j * row + i + 1];
                let c = self.corners[(j + 1) * row + i];
                let d = self.corners[(j + 1) * row + i + 1];
                self.cells.push([
                    (amp * (a - 0.5)) as f32,
                    (amp * (b - a)) as f32,
                    (amp * (c - a)) as f32,
                    (amp * (a - b - c + d)) as f32,
                ]);
            }
        }
    }

    /// The cells, row-major over the window (`j` rows of `i`).
    pub fn cells(&self) -> &[[f32; 4]] {
        &self.cells
    }

    /// `(i0, j0, row stride)` of the window.
    pub fn origin(&self) -> (i64, i64, i64) {
        match self.window {
            Some(w) => (w.i0, w.j0, w.i1 - w.i0 + 1),
            None => (0, 0, 0),
        }
    }
}

/// The octave's value `amp·(noise − 0.5)` at a point of cell `cell` with smoothstepped
/// fractions `(sx, sy)`.
#[inline(always)]
pub fn eval(cell: &[f32; 4], sx: f32, sy: f32) -> f32 {
    cell[0] + cell[1] * sx + (cell[2] + cell[3] * sx) * sy
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_reproduce_the_bilinear_smoothstep_of_the_corner_hashes() {
        let mut t = LatticeTable::default();
        let need = CellWindow { i0: -3, i1: 4, j0: 10, j1: 12 };
        assert!(t.ensure(77, 0.6, &need));
        let (i0, j0, stride) = t.origin();
        for (i, j, sx, sy) in [(-3i64, 10i64, 0.0f32, 0.0f32), (4, 12, 0.999, 0.5), (0, 11, 0.25, 0.75)] {
            let cell = &t.cells()[((j - j0) * stride + (i - i0)) as usize];
            let (a, b, c, d) =
                (hash2(77, i, j), hash2(77, i + 1, j), hash2(77, i, j + 1), hash2(77, i + 1, j + 1));
            let (sx64, sy64) = (sx as f64, sy as f64);
            let top = a + (b - a) * sx64;
            let bottom = c + (d - c) * sx64;
            let want = 0.6 * (top + (bottom - top) * sy64 - 0.5);
            assert!((eval(cell, sx, sy) as f64 - want).abs() < 1e-6, "{i},{j}");
        }
        // Covered windows are not rebuilt; a different seed or a window outside are.
        let before = t.origin();
        assert!(t.ensure(77, 0.6, &CellWindow { i0: -2, i1: 3, j0: 10, j1: 11 }));
        assert_eq!(t.origin(), before);
        assert!(t.ensure(78, 0.6, &need));
        let far = CellWindow { i0: 1000, i1: 1001, j0: 0, j1: 0 };
        assert!(t.ensure(78, 0.6, &far));
        assert!(t.origin().0 <= 1000);
        let huge = CellWindow { i0: 0, i1: 1 << 12, j0: 0, j1: 1 << 12 };
        assert!(!t.ensure(78, 0.6, &huge), "too large to tabulate");
    }
}
