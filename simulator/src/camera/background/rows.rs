//! The geometry of one image row: nearest surface (floor or wall face) and its depth.
//!
//! Along a row the ray direction is affine in the column's normalised coordinate,
//! `d(x) = r + c·x` (`r` the row's centre direction, `c` the camera's right axis, both NED,
//! scaled so that `d`'s optical-axis component is 1: the ray parameter *is* the z-depth). The
//! kernels below work on slices of the row in f32 so that LLVM vectorises them (8 lanes with
//! AVX2, 4 on SSE2; compare-and-select instead of branches): depth to ~3e-7 relative, far inside the
//! 1e-5 the renderer promises, and ~4 µm at 10 m. Which columns can hit a box is decided
//! exactly beforehand, per row, in f64 ([`BoxRows::x_range`]), so the per-pixel slab test runs only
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
#[inline(always)]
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
#[inline(always)]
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
#[inline(always)]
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
#[inline(always)]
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

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn axpy(a: [f64; 3], y: f64, b: [f64; 3]) -> [f64; 3] {
    [a[0] + y * b[0], a[1] + y * b[1], a[2] + y * b[2]]
}

/// Where the line `u·c` (through the ray origin) meets a box, as far as [`BoxRows::x_range`]
/// cares: the row's rays reach the box at `x → +∞` (`u > 0`), `x → −∞` (`u < 0`), both.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Line {
    Misses,
    Pos,
    Neg,
    /// The origin is (nearly) in the box: every ray meets it.
    All,
}

/// One box against a family of rows: row `y` holds the rays `t·(r0 + y·r1 + c·x)`, `t > 0`
/// (the image rows: `r0` the optical axis, `r1` the down axis, `c` the right axis). Set up
/// once per render; [`BoxRows::x_range`] then gives each row's range of `x`, f64.
///
/// Row `y`'s rays fill the plane through the origin spanned by `r = r0 + y·r1` and `c`, with
/// coordinates `(t, u = t·x)`; the box cuts it in a convex polygon whose vertices lie on the
/// box's 12 edges, and `x = u/t` is extreme at the vertices with `t > 0`, or unbounded where
/// the polygon reaches `t = 0`. That happens only on the plane's line `t = 0`, the line through
/// the origin along `c`, which is the same for every row: a slab test of one line, per render.
/// With `n = r × c` the plane's normal, corner `p_i`'s signed distance `s_i = n·p_i` and
/// (up to a common positive factor `1/|n|²`) its coordinates `t_i = (c × n)·p_i`,
/// `u_i = (n × r)·p_i`, the vertex on edge `(i, j)` (`s_i`, `s_j` of opposite sign) has
/// `x = (s_i·u_j − s_j·u_i)/(s_i·t_j − s_j·t_i)`: one division. `s` and `t` are affine in `y`,
/// `u` quadratic: their coefficients per corner are the per-render part. Corners within
/// rounding of the plane count as vertices too (a plane touching an edge).
#[derive(Debug, Clone, Copy)]
pub struct BoxRows {
    /// Per corner (bit k of the index set: coordinate k from `hi`), coefficients in `y`.
    s: [[f64; 8]; 2],
    t: [[f64; 8]; 2],
    u: [[f64; 8]; 3],
    /// `|p_i|₁`, for the on-plane tolerance.
    size: [f64; 8],
    n0: [f64; 3],
    n1: [f64; 3],
    line: Line,
}

impl BoxRows {
    /// `lo`, `hi`: the box's corners relative to the rays' origin, m.
    pub fn new(r0: [f64; 3], r1: [f64; 3], c: [f64; 3], lo: [f64; 3], hi: [f64; 3]) -> Self {
        // n = r × c, c × n = r·|c|² − c·(c·r), n × r = c·|r|² − r·(r·c), expanded in y.
        let (n0, n1) = (cross(r0, c), cross(r1, c));
        let (t0, t1) = (cross(c, n0), cross(c, n1));
        let (u0, u1, u2) = (cross(n0, r0), axpy(cross(n0, r1), 1.0, cross(n1, r0)), cross(n1, r1));
        let mut rows = BoxRows {
            s: [[0.0; 8]; 2],
            t: [[0.0; 8]; 2],
            u: [[0.0; 8]; 3],
            size: [0.0; 8],
            n0,
            n1,
            line: Line::Misses,
        };
        for i in 0..8 {
            let p: [f64; 3] = std::array::from_fn(|k| if i >> k & 1 == 1 { hi[k] } else { lo[k] });
            rows.s[0][i] = dot(n0, p);
            rows.s[1][i] = dot(n1, p);
            rows.t[0][i] = dot(t0, p);
            rows.t[1][i] = dot(t1, p);
            rows.u[0][i] = dot(u0, p);
            rows.u[1][i] = dot(u1, p);
            rows.u[2][i] = dot(u2, p);
            rows.size[i] = p[0].abs() + p[1].abs() + p[2].abs();
        }
        // The line u·c against the box, widened by 1e-9 of the box's coordinates.
        let (mut ua, mut ub) = (f64::NEG_INFINITY, f64::INFINITY);
        for k in 0..3 {
            let tol = 1e-9 * (1.0 + lo[k].abs() + hi[k].abs());
            let (a, b) = (lo[k] - tol, hi[k] + tol);
            if c[k] != 0.0 {
                let (p, q) = (a / c[k], b / c[k]);
                ua = ua.max(p.min(q));
                ub = ub.min(p.max(q));
            } else if a > 0.0 || b < 0.0 {
                ua = f64::INFINITY;
            }
        }
        rows.line = if ua > ub {
            Line::Misses
        } else if ua <= 0.0 && ub >= 0.0 {
            Line::All
        } else if ub > 0.0 {
            Line::Pos
        } else {
            Line::Neg
        };
        rows
    }

    /// The range of `x` for which row `y`'s rays meet the box; `None` if none does. Exact up
    /// to a relative tolerance of 1e-9 (the range is never too small by more).
    pub fn x_range(&self, y: f64) -> Option<(f64, f64)> {
        let (mut x_lo, mut x_hi) = match self.line {
            Line::All => return Some((f64::NEG_INFINITY, f64::INFINITY)),
            Line::Misses => (f64::INFINITY, f64::NEG_INFINITY),
            Line::Pos => (f64::INFINITY, f64::INFINITY),
            Line::Neg => (f64::NEG_INFINITY, f64::NEG_INFINITY),
        };
        let n = axpy(self.n0, y, self.n1);
        let n_abs = dot(n, n).sqrt();
        let (mut s, mut t, mut u, mut on) = ([0.0; 8], [0.0; 8], [0.0; 8], [false; 8]);
        for i in 0..8 {
            s[i] = self.s[0][i] + y * self.s[1][i];
            t[i] = self.t[0][i] + y * self.t[1][i];
            u[i] = self.u[0][i] + y * (self.u[1][i] + y * self.u[2][i]);
            on[i] = s[i].abs() <= 1e-12 * n_abs * self.size[i];
        }
        let (pos, neg) = (s.iter().any(|&v| v > 0.0), s.iter().any(|&v| v < 0.0));
        let meets = (pos && neg) || on.iter().any(|&o| o);
        if !meets {
            // The plane misses the box (only the line at t = 0 may touch it).
            return (self.line != Line::Misses).then_some((x_lo, x_hi));
        }
        let mut any = self.line != Line::Misses;
        let mut take = |x: f64| {
            x_lo = x_lo.min(x);
            x_hi = x_hi.max(x);
            any = true;
        };
        for i in 0..8 {
            if on[i] && t[i] > 0.0 {
                take(u[i] / t[i]);
            }
            for bit in [1, 2, 4] {
                let j = i | bit;
                if i & bit != 0 || (s[i] > 0.0) == (s[j] > 0.0) || s[i] == 0.0 || s[j] == 0.0 {
                    continue;
                }
                let (nt, nu) = (s[i] * t[j] - s[j] * t[i], s[i] * u[j] - s[j] * u[i]);
                // The vertex's t = nt / (s_i − s_j) (times a positive factor) > 0.
                if (nt > 0.0) == (s[i] > s[j]) && nt != 0.0 {
                    take(nu / nt);
                }
            }
        }
        if !any {
            return None;
        }
        // Infinite ends stay infinite (∞ − ∞ would be NaN).
        let widen = |x: f64| if x.is_finite() { 1e-9 * (1.0 + x.abs()) } else { 0.0 };
        Some((x_lo - widen(x_lo), x_hi + widen(x_hi)))
    }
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
            // The same row as a member of a family r0 + y·r1.
            let (r1, y) = ([rnd(), rnd(), rnd()], rnd() * 2.0);
            let r0 = axpy(r, -y, r1);
            let range = BoxRows::new(r0, r1, c, lo, hi).x_range(y);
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
