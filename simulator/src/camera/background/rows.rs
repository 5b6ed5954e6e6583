//! The geometry of one image row: nearest surface (floor or wall face) and its depth.
//!
//! Along a row the ray direction is affine in the column's normalised coordinate,
//! `d(x) = r + c·x` (`r` the row's centre direction, `c` the camera's right axis, both NED,
//! scaled so that `d`'s optical-axis component is 1: the ray parameter *is* the z-depth). The
//! kernels below work on slices of the row in f32 so that LLVM vectorises them (4 lanes on
//! SSE2, compare-and-select instead of branches): depth to ~3e-7 relative, far inside the
//! 1e-5 the renderer promises, and ~4 µm at 10 m. Which columns can hit a box is decided
//! exactly beforehand, per row, in f64 ([`x_range`]), so the per-pixel slab test runs only
//! over those columns (plus a margin).
//!
//! Surface codes: 0 = nothing (sky), 1 = floor, `2 + 6·k + 2·axis + neg` = wall `k` entered
//! through its face normal to `axis`, on the `+axis` side when `neg` (the ray goes towards −axis).
//! The slab pass only records the box (`2 + 6·k`); the face is found afterwards for the
//! pixels that box won, and only when the image is textured (the depth camera needs no face).

/// `min` / `max` as a compare and a select, which map to `minps` / `maxps` (the std methods'
/// NaN rules cost extra instructions). NaN only arises from `0·∞` for a ray exactly parallel
/// to a face through the camera; the slab compares then reject or accept deterministically.
#[inline(always)]
fn mn(a: f32, b: f32) -> f32 {
    if a < b { a } else { b }
}

#[inline(always)]
fn mx(a: f32, b: f32) -> f32 {
    if a > b { a } else { b }
}

/// Per row: reciprocal direction components and the floor as the first candidate surface.
/// `floor_h` = floor height below the camera (m, > 0), `None` if the camera is not above it.
#[allow(clippy::too_many_arguments)]
pub fn start_row(
    r: [f32; 3],
    c: [f32; 3],
    xn: &[f32],
    floor_h: Option<f32>,
    inv: &mut [Vec<f32>; 3],
    t: &mut [f32],
    code: &mut [u32],
) {
    let [ix, iy, iz] = inv;
    let n = xn.len();
    let (ix, iy, iz) = (&mut ix[..n], &mut iy[..n], &mut iz[..n]);
    let (t, code) = (&mut t[..n], &mut code[..n]);
    let (h, has_floor) = (floor_h.unwrap_or(0.0), floor_h.is_some());
    for i in 0..n {
        let x = xn[i];
        let (dx, dy, dz) = (r[0] + c[0] * x, r[1] + c[1] * x, r[2] + c[2] * x);
        ix[i] = 1.0 / dx;
        iy[i] = 1.0 / dy;
        iz[i] = 1.0 / dz;
        let floor = has_floor & (dz > 1e-12);
        t[i] = if floor { h * iz[i] } else { f32::INFINITY };
        code[i] = floor as u32;
    }
}

/// One box against a run of columns: where its entry point is nearer than `t`, `t` takes
/// it and `code` becomes `box_code` (the box's face `2 + 6·k`; which face is decided later,
/// by [`entry_face`], for the pixels the box wins). `lo`, `hi`: the box's corners relative
/// to the camera, m.
pub fn box_pass(
    inv: [&[f32]; 3],
    lo: [f32; 3],
    hi: [f32; 3],
    box_code: u32,
    t: &mut [f32],
    code: &mut [u32],
) {
    let n = t.len().min(code.len());
    let (ix, iy, iz) = (&inv[0][..n], &inv[1][..n], &inv[2][..n]);
    let (t, code) = (&mut t[..n], &mut code[..n]);
    for i in 0..n {
        let (ax, bx) = (lo[0] * ix[i], hi[0] * ix[i]);
        let (ay, by) = (lo[1] * iy[i], hi[1] * iy[i]);
        let (az, bz) = (lo[2] * iz[i], hi[2] * iz[i]);
        let tin = mx(mx(mn(ax, bx), mn(ay, by)), mn(az, bz));
        let tout = mn(mn(mx(ax, bx), mx(ay, by)), mx(az, bz));
        let hit = (tin <= tout) & (tin > 0.0) & (tin < t[i]);
        t[i] = if hit { tin } else { t[i] };
        code[i] = if hit { box_code } else { code[i] };
    }
}

/// For a run of columns that all see one box: adds to `code` (the box's `2 + 6·k`) its entry
/// face's `2·axis + neg`, chosen as the reference does (x, unless y enters strictly later,
/// unless z does; `neg` when the ray goes towards −axis, i.e. enters the `+axis` face).
pub fn entry_face(inv: [&[f32]; 3], lo: [f32; 3], hi: [f32; 3], code: &mut [u32]) {
    let n = code.len();
    let (ix, iy, iz) = (&inv[0][..n], &inv[1][..n], &inv[2][..n]);
    for i in 0..n {
        let t0x = mn(lo[0] * ix[i], hi[0] * ix[i]);
        let t0y = mn(lo[1] * iy[i], hi[1] * iy[i]);
        let t0z = mn(lo[2] * iz[i], hi[2] * iz[i]);
        let c1 = t0y > t0x;
        let tin = if c1 { t0y } else { t0x };
        let fx = (ix[i] < 0.0) as u32;
        let fy = 2 + (iy[i] < 0.0) as u32;
        let fz = 4 + (iz[i] < 0.0) as u32;
        let face = if c1 { fy } else { fx };
        let face = if t0z > tin { fz } else { face };
        code[i] += face;
    }
}

/// Smallest value of a slice (∞ if empty), vectorised with 8 independent lanes.
pub fn min_of(v: &[f32]) -> f32 {
    let mut m = [f32::INFINITY; 8];
    let mut chunks = v.chunks_exact(8);
    for ch in &mut chunks {
        for k in 0..8 {
            m[k] = mn(ch[k], m[k]);
        }
    }
    let mut out = chunks.remainder().iter().fold(f32::INFINITY, |a, &b| mn(b, a));
    for x in m {
        out = mn(x, out);
    }
    out
}

/// The range of `x` for which the ray `t·(r + c·x)`, `t > 0`, meets the box
/// `lo ≤ p ≤ hi` (corners relative to the ray origin), in f64; `None` if no ray of the row
/// does. Exact up to a relative tolerance of 1e-9 (the range is never too small by more).
///
/// With `u = t·x`, the hits are the polygon `lo_k ≤ r_k·t + c_k·u ≤ hi_k`, `t ≥ 0` in the
/// `(t, u)` plane (bounded: `r` and `c` are independent) and `x = u/t` is extreme at its
/// vertices; a vertex on `t = 0` means the row's rays reach the box at `x → ±∞`.
pub fn x_range(r: [f64; 3], c: [f64; 3], lo: [f64; 3], hi: [f64; 3]) -> Option<(f64, f64)> {
    // Lines a·t + b·u = v: the strips' edges and t = 0.
    let mut lines = [(0.0, 0.0, 0.0); 7];
    let mut n = 0;
    let mut strip = [false; 3];
    for k in 0..3 {
        if r[k].abs() + c[k].abs() < 1e-300 {
            // The row's rays are all parallel to this slab: inside it or never.
            if lo[k] > 0.0 || hi[k] < 0.0 {
                return None;
            }
            continue;
        }
        strip[k] = true;
        lines[n] = (r[k], c[k], lo[k]);
        lines[n + 1] = (r[k], c[k], hi[k]);
        n += 2;
    }
    lines[n] = (1.0, 0.0, 0.0);
    n += 1;
    let feasible = |t: f64, u: f64| {
        t >= -1e-12 * (1.0 + u.abs())
            && (0..3).all(|k| {
                let v = r[k] * t + c[k] * u;
                let tol = 1e-9 * (1.0 + lo[k].abs() + hi[k].abs() + (r[k] * t).abs() + (c[k] * u).abs());
                !strip[k] || (v >= lo[k] - tol && v <= hi[k] + tol)
            })
    };
    let (mut x_lo, mut x_hi, mut any) = (f64::INFINITY, f64::NEG_INFINITY, false);
    for p in 0..n {
        for q in p + 1..n {
            let (ap, bp, vp) = lines[p];
            let (aq, bq, vq) = lines[q];
            let det = ap * bq - aq * bp;
            if det.abs() <= 1e-12 * (ap.abs() + bp.abs()) * (aq.abs() + bq.abs()) {
                continue;
            }
            let t = (vp * bq - vq * bp) / det;
            let u = (ap * vq - aq * vp) / det;
            if !(t.is_finite() && u.is_finite() && feasible(t, u)) {
                continue;
            }
            any = true;
            if t > 1e-9 * (1.0 + u.abs()) {
                x_lo = x_lo.min(u / t);
                x_hi = x_hi.max(u / t);
            } else if u > 0.0 {
                x_hi = f64::INFINITY;
            } else if u < 0.0 {
                x_lo = f64::NEG_INFINITY;
            } else {
                return Some((f64::NEG_INFINITY, f64::INFINITY));
            }
        }
    }
    // Only vertices on t = 0 leave (∞, ∞) or (−∞, −∞): no finite column hits.
    any.then_some((x_lo, x_hi))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reference slab test in f64.
    fn hits(r: [f64; 3], c: [f64; 3], x: f64, lo: [f64; 3], hi: [f64; 3]) -> bool {
        let (mut t_in, mut t_out) = (f64::NEG_INFINITY, f64::INFINITY);
        for k in 0..3 {
            let d = r[k] + c[k] * x;
            let (a, b) = (lo[k] / d, hi[k] / d);
            t_in = t_in.max(a.min(b));
            t_out = t_out.min(a.max(b));
        }
        t_in <= t_out && t_in > 0.0
    }

    #[test]
    fn x_range_contains_every_hit_and_is_tight() {
        // Deterministic pseudo-random rows and boxes, some behind, some straddling the camera.
        let mut s = 0x1234_5678_9abc_def0_u64;
        let mut rnd = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let mut checked = 0;
        for _ in 0..400 {
            let r = [rnd(), rnd(), rnd()];
            let c = [rnd(), rnd(), rnd()];
            let a = [rnd() * 6.0, rnd() * 6.0, rnd() * 6.0];
            let e = [rnd().abs() * 3.0 + 0.01, rnd().abs() * 3.0 + 0.01, rnd().abs() * 3.0 + 0.01];
            let lo = a;
            let hi = [a[0] + e[0], a[1] + e[1], a[2] + e[2]];
            let range = x_range(r, c, lo, hi);
            let mut hit_lo = f64::INFINITY;
            let mut hit_hi = f64::NEG_INFINITY;
            for k in -2000..=2000 {
                let x = k as f64 * 0.002;
                if hits(r, c, x, lo, hi) {
                    hit_lo = hit_lo.min(x);
                    hit_hi = hit_hi.max(x);
                    let (l, h) = range.expect("a hit row has a range");
                    assert!(x >= l - 1e-9 && x <= h + 1e-9, "{x} outside {l}..{h}");
                    checked += 1;
                }
            }
            if let (Some((l, h)), true) = (range, hit_lo <= hit_hi) {
                // Tight: the range does not reach far beyond the sampled hits inside [-4, 4].
                assert!(
                    l.max(-4.0) > hit_lo - 0.01 && h.min(4.0) < hit_hi + 0.01,
                    "{l}..{h} vs {hit_lo}..{hit_hi}"
                );
            }
        }
        assert!(checked > 10_000, "enough hits sampled: {checked}");
    }

    #[test]
    fn slab_kernel_picks_the_entry_face() {
        // Camera at the origin, looking +x at a box 2..3 m ahead and 0.5..1.5 m to the side.
        let (r, c) = ([1.0f32, 0.0, 0.0], [0.0f32, 1.0, 0.0]);
        let xn = [0.0f32, 0.2, 0.3, 2.0];
        let mut inv = [vec![0.0; 4], vec![0.0; 4], vec![0.0; 4]];
        let mut t = [0.0f32; 4];
        let mut code = [0u32; 4];
        start_row(r, c, &xn, None, &mut inv, &mut t, &mut code);
        let (lo, hi) = ([2.0, 0.5, -1.0], [3.0, 1.5, 1.0]);
        box_pass([&inv[0], &inv[1], &inv[2]], lo, hi, 10, &mut t, &mut code);
        assert_eq!(code, [0, 10, 10, 0]);
        entry_face([&inv[0][1..3], &inv[1][1..3], &inv[2][1..3]], lo, hi, &mut code[1..3]);
        // Missed straight ahead and far right; entered through the −y face at x = 0.2 (2.5 m)
        // and through the −x face at x = 0.3 (2 m).
        assert_eq!(code, [0, 12, 10, 0]);
        assert!((t[1] - 2.5).abs() < 1e-6 && (t[2] - 2.0).abs() < 1e-6, "{t:?}");
        assert_eq!(t[0], f32::INFINITY);
        assert_eq!(min_of(&t), t[2]);
    }
}
