//! Texture and log intensity of a run of pixels that see the same surface.
//!
//! A texture function is one seeded texture on one family of parallel planes (the floor;
//! wall `k`'s faces normal to one axis, which share coordinates and seed). Per render,
//! [`TexFunc::prepare`] makes its two octave tables ([`LatticeTable`]) cover every point where
//! the octave's level-of-detail weight can be non-zero and expresses the camera position in
//! lattice units split into integer and fraction, so that per pixel only camera-relative
//! offsets (metres, small where texture is visible) are needed: f32 keeps the surface point to
//! ~1 µm at 10 m from the camera, wherever the camera is in the world.
//!
//! Region where an octave of cell `c` is active (weight > 0 ⟺ footprint < c/2): a pixel seeing
//! a plane at perpendicular distance `h` from distance `ρ` has footprint `ρ²/(fx·h)` (floor
//! and wall formulas of the reference alike), so the region is the disc of radius
//! `√(h·c·fx/2 − h²)` around the camera's foot point; the walls' grazing-angle clamp
//! (`cos ≥ 1e-3`) adds points within `c·fx/2000` of the camera. Tables cover that (with 1 %
//! and one cell of margin) intersected with the face; a region too large to tabulate sends
//! the function's pixels down the exact per-pixel path instead.
//!
//! Per chunk of up to 128 pixels, in passes so that the arithmetic vectorises: offsets and
//! inverse footprint; the checkerboard; per octave active anywhere in the chunk (an octave
//! inactive at the chunk's finest footprint is skipped, exactly) its cell indices, smoothstepped
//! fractions and weights, then its cells copied out of the table (one 16-byte load and store
//! per pixel: the only scalar pass) and evaluated from the copy; then `fast_ln(albedo) +
//! ln(shade)`. Keeping the table loads in a pass of their own is faster than fusing them
//! with the arithmetic (measured: ~5.8 vs ~8.5 ns/pixel at 346×260).

use nalgebra::Vector3;

use super::super::texture::lattice::{CellWindow, LatticeTable};
use super::super::texture::{
    ALBEDO_MAX, ALBEDO_MIN, CHECKER_AMP, CHECKER_M, COARSE_AMP, COARSE_CELL_M, FINE_AMP, FINE_CELL_M,
    FINE_SEED_XOR, fast_ln,
};

const CELLS: [f64; 2] = [COARSE_CELL_M, FINE_CELL_M];
const AMPS: [f64; 2] = [COARSE_AMP, FINE_AMP];
/// Pixels per chunk of the per-pixel passes (scratch: 4 arrays × 0.5 kB).
const CHUNK: usize = 128;

/// Where an octave's table sits relative to the camera this render.
#[derive(Debug, Clone, Copy, Default)]
struct OctaveView {
    /// Camera position in lattice units minus its floor, along s and t.
    frac: [f32; 2],
    /// Table column / row of the camera's lattice cell.
    off: [f32; 2],
    /// Row stride (cells).
    stride: f32,
    inv_cell: f32,
    cell: f32,
}

/// One texture function; see the module docs.
#[derive(Debug, Clone, Default)]
pub struct TexFunc {
    /// Indices of the plane coordinates `(s, t)` and of the normal among NED x, y, z.
    pub axes: [usize; 3],
    /// False when a table could not be built: use the exact texture for these pixels.
    pub tabulated: bool,
    pub seed: u64,
    tables: [LatticeTable; 2],
    views: [OctaveView; 2],
    /// Checkerboard: camera position (checker units) minus its floor, and the parity of that floor.
    check_frac: [f32; 2],
    check_parity: f32,
}

/// Shading constants of one face.
#[derive(Debug, Clone, Copy, Default)]
pub struct Face {
    /// Index into the texture functions.
    pub func: usize,
    /// The footprint's grazing-angle clamp: `cos ≥ clamp` (0 for the floor, 1e-3 for walls).
    pub clamp: f32,
    /// ln(ambient + diffuse·max(n·l, 0)).
    pub shade_log: f32,
}

impl TexFunc {
    /// Readies the function for a render from `o`: `heights` are the perpendicular distances
    /// of its planes from the camera (m), `extent` the face's `[s0, s1] × [t0, t1]` (m; `None`
    /// = unbounded), `fx` the focal length (px).
    pub fn prepare(
        &mut self,
        seed: u64,
        axes: [usize; 3],
        o: &Vector3<f64>,
        heights: &[f64],
        extent: Option<[[f64; 2]; 2]>,
        fx: f64,
    ) {
        self.seed = seed;
        self.axes = axes;
        let (os, ot) = (o[axes[0]], o[axes[1]]);
        self.tabulated = true;
        for k in 0..2 {
            let cell = CELLS[k];
            let inv_cell = 1.0 / cell;
            let r_disc = heights
                .iter()
                .map(|&h| (h * cell * fx / 2.0 - h * h).max(0.0).sqrt())
                .fold(cell * fx / 2000.0, f64::max);
            let r = r_disc * 1.01 + cell;
            let [[s0, s1], [t0, t1]] =
                extent.unwrap_or([[f64::NEG_INFINITY, f64::INFINITY], [f64::NEG_INFINITY, f64::INFINITY]]);
            let (mut a0, mut a1) = ((os - r).max(s0 - cell), (os + r).min(s1 + cell));
            let (mut b0, mut b1) = ((ot - r).max(t0 - cell), (ot + r).min(t1 + cell));
            if a0 > a1 || b0 > b1 {
                // Never active: any one cell keeps the lookups in bounds.
                (a0, a1, b0, b1) = (os.clamp(s0, s1), os.clamp(s0, s1), ot.clamp(t0, t1), ot.clamp(t0, t1));
            }
            let need = CellWindow::covering(a0 * inv_cell, a1 * inv_cell, b0 * inv_cell, b1 * inv_cell, 1);
            let seed_k = if k == 0 { seed } else { seed ^ FINE_SEED_XOR };
            let ok = need.is_some_and(|w| self.tables[k].ensure(seed_k, AMPS[k], &w));
            if !ok {
                self.tabulated = false;
                return;
            }
            let (i0, j0, stride) = self.tables[k].origin();
            let (us, ut) = (os * inv_cell, ot * inv_cell);
            let (bs, bt) = (us.floor(), ut.floor());
            self.views[k] = OctaveView {
                frac: [(us - bs) as f32, (ut - bt) as f32],
                off: [(bs as i64 - i0) as f32, (bt as i64 - j0) as f32],
                stride: stride as f32,
                inv_cell: inv_cell as f32,
                cell: cell as f32,
            };
        }
        let (cs, ct) = ((os / CHECKER_M).floor(), (ot / CHECKER_M).floor());
        self.check_frac = [(os / CHECKER_M - cs) as f32, (ot / CHECKER_M - ct) as f32];
        self.check_parity = ((cs as i64 + ct as i64) & 1) as f32;
    }
}

/// `x.floor()` for |x| ≤ 2²², vectorisable: with SSE4.1 (x86-64-v2 and later) `floor` is one
/// rounding instruction; on the SSE2 baseline it would be a libm call, so there it is done in
/// float arithmetic: adding and subtracting 1.5·2²³ rounds to the nearest integer. Both are
/// exact in that range, so the result does not depend on the target. Callers keep
/// |x| < 2²² (offsets clamped to 400 km, cells ≥ 0.12 m).
#[inline(always)]
fn floor32(x: f32) -> f32 {
    if cfg!(target_feature = "sse4.1") { x.floor() } else { floor_by_rounding(x) }
}

/// [`floor32`]'s SSE2 form.
#[inline(always)]
fn floor_by_rounding(x: f32) -> f32 {
    const ROUND: f32 = 12_582_912.0;
    let r = (x + ROUND) - ROUND;
    if r > x { r - 1.0 } else { r }
}

/// `x` limited to `[lo, hi]` as two compare-and-selects (`f32::clamp` carries a panic path
/// for `lo > hi`, which keeps loops from vectorising).
#[inline(always)]
fn clamp(x: f32, lo: f32, hi: f32) -> f32 {
    let x = if x > lo { x } else { lo };
    if x < hi { x } else { hi }
}

#[inline(always)]
fn lod(cell: f32, inv_fp: f32) -> f32 {
    clamp((cell * inv_fp - 2.0) * 0.5, 0.0, 1.0)
}

/// One octave at camera-relative surface offsets `(ps, pt)` (m): table index, smoothstepped
/// fractions (in [0, 1): `floor32` is exact in its range) and level-of-detail weight.
///
/// Where the weight is non-zero the cell lies inside the table's window by construction
/// ([`TexFunc::prepare`]); elsewhere the index may be anything (the lookup then reads some
/// cell or a zero cell, weighted by 0), so it is not clamped.
#[inline(always)]
fn octave(v: &OctaveView, ps: f32, pt: f32, inv_fp: f32) -> (u32, f32, f32, f32) {
    let (u, q) = (v.frac[0] + ps * v.inv_cell, v.frac[1] + pt * v.inv_cell);
    let (fu, fq) = (floor32(u), floor32(q));
    let (au, aq) = (u - fu, q - fq);
    let (col, row) = (fu + v.off[0], fq + v.off[1]);
    // In the window the index is an integer < 2²⁰ in f32 (exact); adding 2²³ puts it in the
    // mantissa bits, an integer conversion that vectorises (Rust's saturating casts do not).
    let index = (col + row * v.stride + 8_388_608.0).to_bits() & 0x7F_FFFF;
    (index, au * au * (3.0 - 2.0 * au), aq * aq * (3.0 - 2.0 * aq), lod(v.cell, inv_fp))
}

/// Per-chunk scratch of [`shade_run`] (kept by the caller: no zeroing per chunk).
#[derive(Debug, Clone)]
pub struct Scratch {
    ps: [f32; CHUNK],
    pt: [f32; CHUNK],
    ifp: [f32; CHUNK],
    v: [f32; CHUNK],
    idx: [u32; CHUNK],
    sx: [f32; CHUNK],
    sy: [f32; CHUNK],
    w: [f32; CHUNK],
    /// The pixels' cells of one octave, copied out of its table.
    cell: [[f32; 4]; CHUNK],
}

impl Default for Scratch {
    fn default() -> Self {
        let z = [0.0; CHUNK];
        Scratch { ps: z, pt: z, ifp: z, v: z, idx: [0; CHUNK], sx: z, sy: z, w: z, cell: [[0.0; 4]; CHUNK] }
    }
}

/// Log intensity of the pixels of one row run that all see `face`: `xn` the columns'
/// normalised coordinates, `t` their depths, `d(x) = r + c·x` the ray directions (NED, `rc`
/// = `(r, c)`); writes `out` (same length).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn shade_run(
    func: &TexFunc,
    face: &Face,
    rc: ([f32; 3], [f32; 3]),
    fx: f32,
    xn: &[f32],
    t: &[f32],
    scratch: &mut Scratch,
    out: &mut [f32],
) {
    let (r, c) = rc;
    let Scratch { ps, pt, ifp, v, idx, sx, sy, w, cell } = scratch;
    let [s_ax, t_ax, n_ax] = func.axes;
    let (rs, cs, rt, ct, rn, cn) = (r[s_ax], c[s_ax], r[t_ax], c[t_ax], r[n_ax], c[n_ax]);
    let clamp2 = face.clamp * face.clamp;
    let (chk_s, chk_t, chk_p) = (func.check_frac[0], func.check_frac[1], func.check_parity);
    let range = (ALBEDO_MAX - ALBEDO_MIN) as f32;
    let mut start = 0;
    while start < out.len() {
        let n = CHUNK.min(out.len() - start);
        let (xs, ts, os) = (&xn[start..start + n], &t[start..start + n], &mut out[start..start + n]);
        // Pass 1 (vectorised): camera-relative surface offsets and inverse footprint. Every
        // slice has length n, so the loops have no bounds checks.
        let (ps, pt, ifp) = (&mut ps[..n], &mut pt[..n], &mut ifp[..n]);
        for i in 0..n {
            let (x, tt) = (xs[i], ts[i]);
            let (dx, dy, dz) = (r[0] + c[0] * x, r[1] + c[1] * x, r[2] + c[2] * x);
            let dd = dx * dx + dy * dy + dz * dz;
            let (ds, dt, dn) = (rs + cs * x, rt + ct * x, rn + cn * x);
            // Offsets beyond 400 km are clamped (lattice coordinates stay within floor32's
            // range); such points are far outside every active region.
            ps[i] = clamp(ds * tt, -4e5, 4e5);
            pt[i] = clamp(dt * tt, -4e5, 4e5);
            // Footprint t·|d|²/(fx·max(|d_n|, clamp·|d|)), as its inverse.
            let dn2 = dn * dn;
            let den2 = if dn2 > clamp2 * dd { dn2 } else { clamp2 * dd };
            ifp[i] = fx * den2.sqrt() / (tt * dd);
        }
        // An octave whose weight is 0 at the chunk's finest footprint is 0 at every pixel of
        // the chunk (the weight grows with the inverse footprint): skip it (exactly).
        let max_ifp = max_of(ifp);
        let v = &mut v[..n];
        v.fill(0.5);
        if CHECKER_M as f32 * max_ifp > 2.0 {
            for i in 0..n {
                let sum = floor32(chk_s + ps[i]) + floor32(chk_t + pt[i]) + chk_p;
                let odd = sum - 2.0 * floor32(sum * 0.5);
                v[i] += lod(CHECKER_M as f32, ifp[i]) * (CHECKER_AMP as f32 * (1.0 - 2.0 * odd));
            }
        }
        // Pass 2, per octave active anywhere in the chunk: cell, smoothstepped fractions,
        // weight, the cell's table entry (loads into vectors) and its weighted value.
        for k in 0..2 {
            let view = &func.views[k];
            if view.cell * max_ifp > 2.0 {
                let (idx, sx, sy, w) = (&mut idx[..n], &mut sx[..n], &mut sy[..n], &mut w[..n]);
                for i in 0..n {
                    (idx[i], sx[i], sy[i], w[i]) = octave(view, ps[i], pt[i], ifp[i]);
                }
                accumulate(func.tables[k].cells(), idx, sx, sy, w, &mut cell[..n], v);
            }
        }
        // Pass 4 (vectorised): log intensity.
        for i in 0..n {
            os[i] = fast_ln(ALBEDO_MIN as f32 + range * clamp(v[i], 0.0, 1.0)) + face.shade_log;
        }
        start += n;
    }
}

/// `v += w·eval(cell, sx, sy)` of one octave over a chunk (see [`octave`]). An index past the
/// table's end (only where the weight is 0) is clamped to its last cell, which adds
/// `0·finite = 0`: the same as a zero cell, without a branch, so that the loop vectorises
/// (the table loads go lane by lane into vectors).
#[inline(always)]
fn accumulate(
    cells: &[[f32; 4]],
    idx: &[u32],
    sx: &[f32],
    sy: &[f32],
    w: &[f32],
    cell: &mut [[f32; 4]],
    v: &mut [f32],
) {
    let n = v.len();
    let (idx, sx, sy, w, cell) = (&idx[..n], &sx[..n], &sy[..n], &w[..n], &mut cell[..n]);
    let Some(last) = cells.len().checked_sub(1) else { return };
    // Copy out (one 16-byte load and store per pixel), then evaluate from the copy
    // (vectorised, the four coefficients de-interleaved by shuffles).
    for i in 0..n {
        cell[i] = cells[(idx[i] as usize).min(last)];
    }
    for i in 0..n {
        let k = &cell[i];
        let (x, y) = (sx[i], sy[i]);
        v[i] += w[i] * (k[0] + k[1] * x + (k[2] + k[3] * x) * y);
    }
}

/// Largest value of a slice (−∞ if empty), vectorised with 8 independent lanes.
fn max_of(v: &[f32]) -> f32 {
    let mut m = [f32::NEG_INFINITY; 8];
    let mut chunks = v.chunks_exact(8);
    for ch in &mut chunks {
        for k in 0..8 {
            m[k] = if ch[k] > m[k] { ch[k] } else { m[k] };
        }
    }
    let rest = chunks.remainder().iter().fold(f32::NEG_INFINITY, |a, &b| if b > a { b } else { a });
    m.iter().fold(rest, |a, &b| if b > a { b } else { a })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_floors_are_exact_in_their_range() {
        let mut checked = 0;
        // A dense stretch around 0 and powers of two up to 2²² (where the rounding trick is
        // most fragile), with their neighbours.
        let dense = (0..20_000).map(|k| (k as f32 - 10_000.0) * 0.0371);
        let wide = (0..=22).flat_map(|e| [1.5f32, 1.0, 0.75].map(|m| m * (1u32 << e) as f32));
        for x in dense.chain(wide) {
            for v in [x, -x, x + 0.5, x.next_up(), x.next_down()] {
                assert_eq!(floor32(v), v.floor(), "{v}");
                assert_eq!(floor_by_rounding(v), v.floor(), "{v}");
                checked += 1;
            }
        }
        for v in [0.0f32, -0.0, 1e-30, -1e-30, 0.999_999_9, -0.999_999_9, 1.0, -1.0] {
            assert_eq!(floor32(v), v.floor(), "{v}");
            assert_eq!(floor_by_rounding(v), v.floor(), "{v}");
        }
        assert!(checked > 10_000, "{checked}");
    }

    #[test]
    fn accumulate_treats_an_index_past_the_table_as_a_zero_cell() {
        let cells = [[0.1f32, 0.2, 0.3, 0.4], [-0.2, 0.1, 0.05, -0.3]];
        let idx = [0u32, 1, 2, 7_000_000, 1, 0];
        let sx = [0.0f32, 0.5, 0.25, 0.75, 1.0, 0.3];
        let sy = [0.0f32, 0.5, 0.75, 0.25, 0.0, 0.9];
        // Out-of-table cells only ever get weight 0.
        let w = [1.0f32, 0.5, 0.0, 0.0, 0.25, 1.0];
        let mut cell = [[0.0f32; 4]; 6];
        let mut v = [0.5f32; 6];
        accumulate(&cells, &idx, &sx, &sy, &w, &mut cell, &mut v);
        for i in 0..6 {
            let k = cells.get(idx[i] as usize).copied().unwrap_or([0.0; 4]);
            let want = 0.5 + w[i] * (k[0] + k[1] * sx[i] + (k[2] + k[3] * sx[i]) * sy[i]);
            assert_eq!(v[i].to_bits(), want.to_bits(), "{i}");
        }
    }
}
