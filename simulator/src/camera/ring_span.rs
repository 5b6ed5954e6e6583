//! The gates' hit loop: a run of pixels of one image row against one ring, in f32, in a loop
//! LLVM vectorises; only the rays the fast path cannot vouch for go through the exact f64
//! [`LocalTorus::intersect`].
//!
//! It is the one-step straight-cylinder path of [`crate::camera::ring`], rewritten so that f32 is
//! enough. Along a row the ray direction is affine in the column. The pixels are taken in
//! chunks of up to [`CHUNK_PX`]; the chunk's middle ray is set up in f64: where it crosses the
//! ring plane (`Q`), and how the crossing moves with the column (`q = Q + λ·V`, `λ = k/d_z`
//! for column offset `k`). The quantity everything hinges on, the crossing's radial offset
//! from the centre circle `e = ρ − R`, is then `(c0 + λ(c1 + λc2))/(ρ + R)` with `c0 = |Q|² − R²`
//! small and exact from f64: no f32 rounding of metre-sized coordinates (~6e-8 m) enters it,
//! only of their differences within the chunk. With `u` the radial unit vector and `d_r = d·u`,
//! the ray meets the tangent cylinder where `a·s² + 2e·d_r·s + e² − r² = 0` (`s` = ray
//! parameter from the crossing, `a = d_r² + d_z²`), discriminant `a·r² − (d_z·e)²` with no
//! cancellation of large terms.
//!
//! A ray is flagged for the exact path when it is not clearly inside the one-step regime
//! (more than 60° from the ring axis, or the straight-cylinder error bound over
//! `ONE_STEP_TOL_M`, with a 1e-5 relative margin so that f32 and f64 never disagree about
//! it), when its discriminant is within `SILHOUETTE_FRAC·a·r²` of zero (the silhouette,
//! where the hit/miss decision and the normal are sensitive to rounding; ~1e-3 of the tube
//! width), or when the hit is nearer than `T_MIN_M`. Flagged rays are rare for a gate seen
//! from in front.

use nalgebra::Vector3;

use crate::camera::ring::{LocalTorus, ONE_STEP_TOL_M};
use crate::camera::shade::GateShade;

/// Longest run of pixels that share one f64 reference ray.
pub const CHUNK_PX: usize = 64;
/// Fraction of `a·r²` around a zero discriminant left to the exact path.
const SILHOUETTE_FRAC: f32 = 1e-3;
/// Hits nearer than this go to the exact path, m.
const T_MIN_M: f32 = 1e-3;
/// Largest `|c0| + |λ·c1| + λ²·c2` (m²) for which a chunk's f32 arithmetic is trusted.
const DELTA_SCALE_MAX: f64 = 1.0;

/// One ring as the rays of one camera see it, in the torus' local frame (axis z), f64.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RingRays {
    pub torus: LocalTorus,
    /// Camera centre, m.
    pub o: Vector3<f64>,
    /// Ray direction (z-depth parametrisation: `t` is the depth) of pixel centre (0, 0), and
    /// its change per column and per row.
    pub d00: Vector3<f64>,
    pub d_col: Vector3<f64>,
    pub d_row: Vector3<f64>,
    /// Unit vector towards the light.
    pub light: Vector3<f64>,
}

/// Pixels computed together (the last block of a chunk may compute a few unused lanes).
const LANES: usize = 16;

/// Column offsets 0, 1, 2, … as f32 (the loop's only per-pixel input).
static IOTA: [f32; CHUNK_PX + LANES] = {
    let mut a = [0.0f32; CHUNK_PX + LANES];
    let mut i = 0;
    while i < CHUNK_PX + LANES {
        a[i] = i as f32;
        i += 1;
    }
    a
};

impl RingRays {
    /// Ray direction of pixel `(x, y)`.
    #[inline]
    pub fn dir(&self, x: u32, y: u32) -> Vector3<f64> {
        self.d00 + self.d_col * x as f64 + self.d_row * y as f64
    }

    /// The fast path can be used at all: the camera is outside the tube's slab.
    pub fn fast_ok(&self) -> bool {
        self.o.z.abs() > self.torus.minor_m
    }

    /// The exact f64 answer for pixel `(x, y)`: depth and log intensity.
    pub fn exact(&self, x: u32, y: u32, shade: &GateShade) -> Option<(f32, f32)> {
        let hit = self.torus.intersect(&self.o, &self.dir(x, y))?;
        Some((hit.t as f32, shade.log_i(hit.normal.dot(&self.light) as f32)))
    }

    /// Ray-casts pixels `x0 .. x0 + depth.len()` of row `y`, writing depth (and, when `SHADE`,
    /// log intensity) wherever the ring is hit in front of what is there: of what `depth` and
    /// `log_i` hold, or, with `base = Some((depth, log_i))` (same length), of that, every
    /// pixel being written (which saves copying the background in first). `flags` is scratch
    /// of at least [`CHUNK_PX`]. Returns how many rays took the exact path.
    #[allow(clippy::too_many_arguments)]
    pub fn cast<const SHADE: bool>(
        &self,
        x0: u32,
        y: u32,
        base: Option<(&[f32], &[f32])>,
        depth: &mut [f32],
        log_i: &mut [f32],
        shade: &GateShade,
        flags: &mut [f32],
    ) -> usize {
        let mut exact = 0;
        let fast = self.fast_ok();
        for (c, (dc, lc)) in depth.chunks_mut(CHUNK_PX).zip(log_i.chunks_mut(CHUNK_PX)).enumerate() {
            let xc = x0 + (c * CHUNK_PX) as u32;
            let n = dc.len();
            let range = c * CHUNK_PX..c * CHUNK_PX + n;
            let base_c = base.map(|(d, l)| (&d[range.clone()], &l[range.clone()]));
            let flagged = if fast {
                self.fast_chunk::<SHADE>(xc, y, base_c, dc, lc, shade, &mut flags[..n])
            } else {
                if let Some((bd, bl)) = base_c {
                    dc.copy_from_slice(bd);
                    lc.copy_from_slice(bl);
                }
                n
            };
            if flagged == 0 {
                continue;
            }
            exact += flagged;
            for k in 0..n {
                if fast && flags[k] == 0.0 {
                    continue;
                }
                if let Some((t, li)) = self.exact(xc + k as u32, y, shade)
                    && t < dc[k]
                {
                    dc[k] = t;
                    if SHADE {
                        lc[k] = li;
                    }
                }
            }
        }
        exact
    }

    /// The f32 fast path over pixels `x0 .. x0 + depth.len()` (at most [`CHUNK_PX`]) of row
    /// `y`: writes the rays it vouches for (over `base` if given, as in [`Self::cast`]), sets
    /// `flags[k] = 1` for the others and returns their number.
    #[allow(clippy::too_many_arguments)]
    pub fn fast_chunk<const SHADE: bool>(
        &self,
        x0: u32,
        y: u32,
        base: Option<(&[f32], &[f32])>,
        depth: &mut [f32],
        log_i: &mut [f32],
        shade: &GateShade,
        flags: &mut [f32],
    ) -> usize {
        let n = depth.len();
        debug_assert!(n <= CHUNK_PX && log_i.len() == n && flags.len() == n);
        let (big_r, r) = (self.torus.major_m, self.torus.minor_m);
        // Reference: the chunk's middle ray, in f64.
        let k_ref = (n / 2) as u32;
        let d = self.dir(x0 + k_ref, y);
        let g = self.d_col;
        let o = self.o;
        let inv = 1.0 / d.z;
        let tp0 = -o.z * inv;
        let (qx, qy) = (o.x + d.x * tp0, o.y + d.y * tp0);
        // q(k) − Q = (k/d_z(k))·V, V = −o_z·(g − d·g_z/d_z).
        let (vx, vy) = (-o.z * (g.x - d.x * g.z * inv), -o.z * (g.y - d.y * g.z * inv));
        let c0 = qx * qx + qy * qy - big_r * big_r;
        let c1 = 2.0 * (qx * vx + qy * vy);
        let c2 = vx * vx + vy * vy;
        // |λ| ≤ (n/2 + 1)/|d_z(k)| ≤ 2(n/2 + 1)/|d_z| while d_z changes by less than half.
        let half = n as f64 / 2.0 + 1.0;
        let lam_max = 2.0 * half * inv.abs();
        let scale = c0.abs() + c1.abs() * lam_max + c2 * lam_max * lam_max;
        if !(tp0 > 0.0 && scale <= DELTA_SCALE_MAX && half * g.z.abs() < 0.5 * d.z.abs()) {
            if let Some((bd, bl)) = base {
                depth.copy_from_slice(bd);
                log_i.copy_from_slice(bl);
            }
            flags.fill(1.0);
            return n;
        }
        // f32 from here on: all that remains is relative to the reference (see module docs).
        let (drx, dry, drz) = (d.x as f32, d.y as f32, d.z as f32);
        let (gx, gy, gz) = (g.x as f32, g.y as f32, g.z as f32);
        let (qx, qy, vx, vy) = (qx as f32, qy as f32, vx as f32, vy as f32);
        let (c0, c1, c2) = (c0 as f32, c1 as f32, c2 as f32);
        let (r2, big_rf) = ((r * r) as f32, big_r as f32);
        let big_r2 = (big_r * big_r) as f32;
        let inv_r = (1.0 / r) as f32;
        let oz = o.z as f32;
        let lim = (2.0 * big_r * ONE_STEP_TOL_M * (1.0 - 1e-5)) as f32;
        let (lx, ly, lz) = (self.light.x as f32, self.light.y as f32, self.light.z as f32);
        let k_ref = k_ref as f32;
        // The rays within a cone around the axis form a convex set, and so do those heading for
        // the ring plane: if both end rays of the chunk are in (with a margin over the lanes'
        // 1e-5), so is every ray between, and the lanes need not check.
        let in_regime = |d: &Vector3<f64>| {
            let (dxy2, dz2) = (d.x * d.x + d.y * d.y, d.z * d.z);
            3.0 * dz2 >= dxy2 * (1.0 + 2e-5)
                && r * r * dxy2 < 2.0 * big_r * ONE_STEP_TOL_M * (1.0 - 2e-5) * dz2
                && o.z * d.z < 0.0
        };
        let all_eligible = in_regime(&self.dir(x0, y)) && in_regime(&self.dir(x0 + n as u32 - 1, y));
        let mut flagged = 0usize;
        for b in (0..n).step_by(LANES) {
            let m = LANES.min(n - b);
            // Fixed-width block: no remainder loop, every pass vectorises. The work is split
            // into passes, each with at most one chain of divisions or square roots, so that
            // the lanes' long-latency operations overlap instead of queueing one behind the
            // other.
            let mut dx = [0.0f32; LANES];
            let mut dy = [0.0f32; LANES];
            let mut dz = [0.0f32; LANES];
            let mut inv_dz = [0.0f32; LANES];
            for i in 0..LANES {
                let kk = IOTA[b + i] - k_ref;
                dz[i] = drz + kk * gz;
                dx[i] = drx + kk * gx;
                dy[i] = dry + kk * gy;
                inv_dz[i] = 1.0 / dz[i];
            }
            let mut qxs = [0.0f32; LANES];
            let mut qys = [0.0f32; LANES];
            let mut delta = [0.0f32; LANES];
            let mut rho = [0.0f32; LANES];
            for i in 0..LANES {
                let kk = IOTA[b + i] - k_ref;
                let lam = kk * inv_dz[i];
                qxs[i] = qx + lam * vx;
                qys[i] = qy + lam * vy;
                delta[i] = c0 + lam * (c1 + lam * c2);
                rho[i] = (big_r2 + delta[i]).max(0.0).sqrt();
            }
            let mut e = [0.0f32; LANES];
            let mut dr = [0.0f32; LANES];
            let mut lu = [0.0f32; LANES];
            let mut inv_a = [0.0f32; LANES];
            let mut disc = [0.0f32; LANES];
            for i in 0..LANES {
                // One division for 1/(ρ(ρ + R)) and 1/a, with a·ρ² = (d·q)² + d_z²ρ².
                let rho2 = rho[i] * rho[i];
                let rr = rho[i] * (rho[i] + big_rf);
                let dq = dx[i] * qxs[i] + dy[i] * qys[i];
                let a_rho2 = dq * dq + dz[i] * dz[i] * rho2;
                let inv = 1.0 / (rr * a_rho2);
                let inv_rr = a_rho2 * inv;
                inv_a[i] = rho2 * rr * inv;
                let inv_rho = (rho[i] + big_rf) * inv_rr;
                e[i] = delta[i] * rho[i] * inv_rr;
                dr[i] = dq * inv_rho;
                lu[i] = (qxs[i] * lx + qys[i] * ly) * inv_rho;
                let a = dr[i] * dr[i] + dz[i] * dz[i];
                let dze = dz[i] * e[i];
                disc[i] = a * r2 - dze * dze;
            }
            let mut eligible = [true; LANES];
            if !all_eligible {
                for i in 0..LANES {
                    let dz2 = dz[i] * dz[i];
                    let dxy2 = dx[i] * dx[i] + dy[i] * dy[i];
                    eligible[i] =
                        (3.0 * dz2 >= dxy2 * (1.0 + 1e-5)) & (r2 * dxy2 < lim * dz2) & (oz * dz[i] < 0.0);
                }
            }
            let mut t_hit = [0.0f32; LANES];
            let mut cos = [0.0f32; LANES];
            let mut flag_out = [0u32; LANES];
            for i in 0..LANES {
                let (dz, dz2) = (dz[i], dz[i] * dz[i]);
                let margin = (dr[i] * dr[i] + dz2) * r2 * SILHOUETTE_FRAC;
                let eligible = eligible[i];
                let s = -(e[i] * dr[i] + disc[i].max(0.0).sqrt()) * inv_a[i];
                let t = -oz * inv_dz[i] + s;
                let sure_hit = disc[i] >= margin;
                let sure_miss = disc[i] <= -margin;
                let near = t < T_MIN_M;
                t_hit[i] = if eligible & sure_hit & !near { t } else { f32::INFINITY };
                flag_out[i] = u32::from(!eligible | !(sure_hit | sure_miss) | (sure_hit & near));
                let n_r = (e[i] + dr[i] * s) * inv_r;
                let n_z = dz * s * inv_r;
                cos[i] = n_r * lu[i] + n_z * lz;
            }
            let mut li_out = [0.0f32; LANES];
            if SHADE {
                shade.log_i_block(&cos, &mut li_out);
            }
            let range = b..b + m;
            let (depth, log_i, flags) =
                (&mut depth[range.clone()], &mut log_i[range.clone()], &mut flags[range.clone()]);
            let base = base.map(|(d, l)| (&d[range.clone()], &l[range]));
            // Fixed-length copies of full blocks let the write-back vectorise too.
            match (base, m == LANES) {
                (None, true) => write_back::<SHADE, LANES>(
                    None,
                    depth.try_into().expect("block"),
                    log_i.try_into().expect("block"),
                    flags.try_into().expect("block"),
                    &t_hit,
                    &li_out,
                    &flag_out,
                ),
                (Some((bd, bl)), true) => write_back::<SHADE, LANES>(
                    Some((bd.try_into().expect("block"), bl.try_into().expect("block"))),
                    depth.try_into().expect("block"),
                    log_i.try_into().expect("block"),
                    flags.try_into().expect("block"),
                    &t_hit,
                    &li_out,
                    &flag_out,
                ),
                (base, false) => {
                    for i in 0..m {
                        let (d0, l0) = base.map_or((depth[i], log_i[i]), |(bd, bl)| (bd[i], bl[i]));
                        let write = t_hit[i] < d0;
                        depth[i] = if write { t_hit[i] } else { d0 };
                        if SHADE {
                            log_i[i] = if write { li_out[i] } else { l0 };
                        } else if base.is_some() {
                            log_i[i] = l0;
                        }
                        flags[i] = flag_out[i] as f32;
                    }
                }
            }
            flagged += flag_out[..m].iter().sum::<u32>() as usize;
        }
        flagged
    }
}

/// Writes a full block's hits that are in front of what is there (or of `base`), and its
/// flags.
#[inline(always)]
fn write_back<const SHADE: bool, const N: usize>(
    base: Option<(&[f32; N], &[f32; N])>,
    depth: &mut [f32; N],
    log_i: &mut [f32; N],
    flags: &mut [f32; N],
    t_hit: &[f32; N],
    li: &[f32; N],
    flag: &[u32; N],
) {
    match base {
        None => {
            for i in 0..N {
                let write = t_hit[i] < depth[i];
                depth[i] = if write { t_hit[i] } else { depth[i] };
                if SHADE {
                    log_i[i] = if write { li[i] } else { log_i[i] };
                }
                flags[i] = flag[i] as f32;
            }
        }
        Some((bd, bl)) => {
            for i in 0..N {
                let write = t_hit[i] < bd[i];
                depth[i] = if write { t_hit[i] } else { bd[i] };
                log_i[i] = if SHADE && write { li[i] } else { bl[i] };
                flags[i] = flag[i] as f32;
            }
        }
    }
}
