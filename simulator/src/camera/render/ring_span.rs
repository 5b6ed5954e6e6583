//! The gates' hit loop: a run of pixels of one image row against one ring, in f32, in a loop
//! LLVM vectorises; only the rays the fast path cannot vouch for go through the exact f64
//! [`LocalTorus::intersect`].
//!
//! It is the one-step straight-cylinder path of [`crate::camera::ring`], rewritten so that f32 is
//! enough. Along a row the ray direction is affine in the column. [`RingRays::cast_row`] takes
//! all of a row's candidate columns as one stream of lanes (blocks of 32, 16 and 8, so that
//! the ~12-px spans of a small sensor do not each pay for a set-up and a part-empty block)
//! around one reference ray, the middle of the row's extent, set up in f64: where it crosses
//! the ring plane (`Q`), and how the crossing moves with the column (`q = Q + λ·V`,
//! `λ = k/d_z` for column offset `k`). Where one reference cannot serve the whole row within
//! the f32 error budget ([`ROW_SCALE_MAX`]), [`RingRays::cast`] takes the spans in chunks of up
//! to [`CHUNK_PX`] around each chunk's middle ray instead.
//!
//! The quantity everything hinges on, the crossing's radial offset from the centre circle
//! `e = ρ − R`, is then `(c0 + λ(c1 + λc2))/(ρ + R)` with `c0 = |Q|² − R²` exact from f64: no
//! f32 rounding of metre-sized coordinates enters it, only a few ulps of the terms' size
//! (~1e-7 m² for a chunk, a few 1e-7 m² for a row: ≲ 5e-7 m in `e`, against a 5 cm tube).
//! With `u` the radial unit vector and `d_r = d·u`,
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
//!
//! # Performance
//!
//! `cargo bench -p neuronav-sim --bench render_core` (kernel: one render's candidate spans of a
//! gate head-on at 2 m, x86-64-v3, 2-core VM shared with other builds, best of 15, ±15 %):
//! davis346 6.6–6.9 ns/ray span by span, 5.2–5.5 ns/ray row by row; hd1280 5.2–5.5 and
//! 4.1–4.4 ns/ray. The lanes themselves cost ~4 ns each (~110 f32 operations, three
//! divisions and two square roots, no FMA): the ≤ 4 ns/ray target at 346×260 is not met.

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
/// The same for a whole row around one reference ray, m², and per m² of `R·r`. The f32
/// error of `δ = ρ² − R²` is a few ulps of the scale (`Δδ ≲ 4e-7·scale`, with that of `λ`),
/// that of `e = δ/(ρ + R)` is `Δe ≈ Δδ/2R`. Near the silhouette (`e ≈ r`) that moves the
/// discriminant by `2d_z²·r·Δe`, which `125·R·r` keeps under 1/20 of its margin
/// `SILHOUETTE_FRAC·a·r²` (`a ≥ d_z²`); the cap of 4 m² keeps the shading cosine within
/// ~1e-5 and the depth within ~5e-7 m for the default ring. Past them the row is cast chunk
/// by chunk (results then as before). A 0.85 m ring seen head-on needs ~1.5.
pub const ROW_SCALE_MAX: f64 = 4.0;
const ROW_SCALE_PER_RR: f64 = 125.0;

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
        // Reference: the chunk's middle ray.
        let k_ref = (n / 2) as u32;
        let Some(lanes) = self.reference(x0 + k_ref, y, n as f64 / 2.0 + 1.0, false, x0, x0 + n as u32 - 1)
        else {
            if let Some((bd, bl)) = base {
                depth.copy_from_slice(bd);
                log_i.copy_from_slice(bl);
            }
            flags.fill(1.0);
            return n;
        };
        let k_ref = k_ref as f32;
        let mut flagged = 0usize;
        for b in (0..n).step_by(LANES) {
            let m = LANES.min(n - b);
            let mut kk = [0.0f32; LANES];
            for i in 0..LANES {
                kk[i] = IOTA[b + i] - k_ref;
            }
            let mut t_hit = [0.0f32; LANES];
            let mut li_out = [0.0f32; LANES];
            let mut flag_out = [0u32; LANES];
            lanes.block::<SHADE, LANES>(&kk, shade, &mut t_hit, &mut li_out, &mut flag_out);
            let range = b..b + m;
            let (depth, log_i, flags) =
                (&mut depth[range.clone()], &mut log_i[range.clone()], &mut flags[range.clone()]);
            let base = base.map(|(d, l)| (&d[range.clone()], &l[range]));
            // Fixed-length copies of full blocks let the write-back vectorise too.
            if m == LANES {
                write_back::<SHADE, LANES>(
                    base.map(|(bd, bl)| (bd.try_into().expect("block"), bl.try_into().expect("block"))),
                    depth.try_into().expect("block"),
                    log_i.try_into().expect("block"),
                    flags.try_into().expect("block"),
                    &t_hit,
                    &li_out,
                    &flag_out,
                );
            } else {
                write_slice::<SHADE>(base, depth, log_i, flags, &t_hit[..m], &li_out[..m], &flag_out[..m]);
            }
            flagged += flag_out[..m].iter().sum::<u32>() as usize;
        }
        flagged
    }

    /// Ray-casts the spans `cols` (column ranges `x0..x1`, sorted, disjoint) of row `y` as one
    /// stream of lanes around a single reference ray for the row, as [`Self::cast`] does for
    /// each span: `depth`, `log_i` and `base` are the whole image row. Rows the single
    /// reference cannot serve (see [`ROW_SCALE_MAX`]) go through [`Self::cast`] span by span.
    /// Returns how many rays took the exact path.
    #[allow(clippy::too_many_arguments)]
    pub fn cast_row<const SHADE: bool>(
        &self,
        y: u32,
        cols: &[(u32, u32)],
        base: Option<(&[f32], &[f32])>,
        depth: &mut [f32],
        log_i: &mut [f32],
        shade: &GateShade,
        lanes: &mut RowLanes,
    ) -> usize {
        cast_row_simd::<SHADE>(self, y, cols, base, depth, log_i, shade, lanes)
    }

    /// Whether [`Self::cast_row`] casts columns `first..last` of row `y` around one reference
    /// ray (otherwise it goes chunk by chunk).
    pub fn row_is_one_stream(&self, y: u32, first: u32, last: u32) -> bool {
        self.row_reference(y, first, last).is_some()
    }

    fn row_reference(&self, y: u32, first: u32, last: u32) -> Option<Lanes> {
        let x_ref = (first + last - 1) / 2;
        let half = (x_ref - first).max(last - 1 - x_ref) as f64 + 1.0;
        if self.fast_ok() { self.reference(x_ref, y, half, true, first, last - 1) } else { None }
    }

    /// The f64 set-up of the lanes around the reference ray of pixel `(x_ref, y)`, for column
    /// offsets up to `half − 1` either way (`x_lo ..= x_hi` the end columns); `None` when its
    /// f32 arithmetic cannot be trusted there.
    #[inline(always)]
    fn reference(&self, x_ref: u32, y: u32, half: f64, row: bool, x_lo: u32, x_hi: u32) -> Option<Lanes> {
        let (big_r, r) = (self.torus.major_m, self.torus.minor_m);
        let d = self.dir(x_ref, y);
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
        let dz_ok = half * g.z.abs() < 0.5 * d.z.abs();
        let (lam_max, scale_max) = if row {
            // |λ| ≤ half/(|d_z| − half·|g_z|): the row's offsets are large, the bound tight.
            (half / (d.z.abs() - half * g.z.abs()), ROW_SCALE_MAX.min(ROW_SCALE_PER_RR * big_r * r))
        } else {
            // |λ| ≤ (n/2 + 1)/|d_z(k)| ≤ 2(n/2 + 1)/|d_z| while d_z changes by less than half.
            (2.0 * half * inv.abs(), DELTA_SCALE_MAX)
        };
        let scale = c0.abs() + c1.abs() * lam_max + c2 * lam_max * lam_max;
        if !(tp0 > 0.0 && dz_ok && scale <= scale_max) {
            return None;
        }
        // The rays within a cone around the axis form a convex set, and so do those heading for
        // the ring plane: if both end rays are in (with a margin over the lanes' 1e-5), so is
        // every ray between, and the lanes need not check.
        let in_regime = |d: &Vector3<f64>| {
            let (dxy2, dz2) = (d.x * d.x + d.y * d.y, d.z * d.z);
            3.0 * dz2 >= dxy2 * (1.0 + 2e-5)
                && r * r * dxy2 < 2.0 * big_r * ONE_STEP_TOL_M * (1.0 - 2e-5) * dz2
                && o.z * d.z < 0.0
        };
        // f32 from here on: all that remains is relative to the reference (see module docs).
        Some(Lanes {
            drx: d.x as f32,
            dry: d.y as f32,
            drz: d.z as f32,
            gx: g.x as f32,
            gy: g.y as f32,
            gz: g.z as f32,
            qx: qx as f32,
            qy: qy as f32,
            vx: vx as f32,
            vy: vy as f32,
            c0: c0 as f32,
            c1: c1 as f32,
            c2: c2 as f32,
            r2: (r * r) as f32,
            big_r: big_r as f32,
            big_r2: (big_r * big_r) as f32,
            inv_r: (1.0 / r) as f32,
            oz: o.z as f32,
            lim: (2.0 * big_r * ONE_STEP_TOL_M * (1.0 - 1e-5)) as f32,
            lx: self.light.x as f32,
            ly: self.light.y as f32,
            lz: self.light.z as f32,
            all_eligible: in_regime(&self.dir(x_lo, y)) && in_regime(&self.dir(x_hi, y)),
        })
    }
}

/// Scratch of [`RingRays::cast_row`], reused from row to row.
#[derive(Debug, Clone)]
pub struct RowLanes {
    kk: Vec<f32>,
    t_hit: Vec<f32>,
    li: Vec<f32>,
    flag: Vec<u32>,
    /// At least [`CHUNK_PX`] long.
    flags: Vec<f32>,
}

impl Default for RowLanes {
    fn default() -> Self {
        RowLanes {
            kk: Vec::new(),
            t_hit: Vec::new(),
            li: Vec::new(),
            flag: Vec::new(),
            flags: vec![0.0; CHUNK_PX],
        }
    }
}

/// The lanes' f32 constants: the reference ray `d_r`, its change per column `g`, its crossing
/// of the ring plane `Q` and that crossing's change `V` (see module docs), `c0..c2`, and the
/// ring, camera and light.
#[derive(Debug, Clone, Copy)]
struct Lanes {
    drx: f32,
    dry: f32,
    drz: f32,
    gx: f32,
    gy: f32,
    gz: f32,
    qx: f32,
    qy: f32,
    vx: f32,
    vy: f32,
    c0: f32,
    c1: f32,
    c2: f32,
    r2: f32,
    big_r: f32,
    big_r2: f32,
    inv_r: f32,
    oz: f32,
    lim: f32,
    lx: f32,
    ly: f32,
    lz: f32,
    all_eligible: bool,
}

impl Lanes {
    /// One block of `N` rays at column offsets `kk` from the reference: depth of a sure hit
    /// (`INFINITY` otherwise), its log intensity when `SHADE`, and 1 for the rays left to
    /// the exact path.
    #[inline(always)]
    fn block<const SHADE: bool, const N: usize>(
        &self,
        kk: &[f32; N],
        shade: &GateShade,
        t_hit: &mut [f32; N],
        li_out: &mut [f32; N],
        flag_out: &mut [u32; N],
    ) {
        let Lanes { drx, dry, drz, gx, gy, gz, qx, qy, vx, vy, c0, c1, c2, .. } = *self;
        let Lanes { r2, big_r: big_rf, big_r2, inv_r, oz, lim, lx, ly, lz, all_eligible, .. } = *self;
        // Fixed-width block: no remainder loop, every pass vectorises. The work is split
        // into passes, each with at most one chain of divisions or square roots, so that
        // the lanes' long-latency operations overlap instead of queueing one behind the
        // other.
        let mut dx = [0.0f32; N];
        let mut dy = [0.0f32; N];
        let mut dz = [0.0f32; N];
        let mut inv_dz = [0.0f32; N];
        for i in 0..N {
            dz[i] = drz + kk[i] * gz;
            dx[i] = drx + kk[i] * gx;
            dy[i] = dry + kk[i] * gy;
            inv_dz[i] = 1.0 / dz[i];
        }
        let mut qxs = [0.0f32; N];
        let mut qys = [0.0f32; N];
        let mut delta = [0.0f32; N];
        let mut rho = [0.0f32; N];
        for i in 0..N {
            let lam = kk[i] * inv_dz[i];
            qxs[i] = qx + lam * vx;
            qys[i] = qy + lam * vy;
            delta[i] = c0 + lam * (c1 + lam * c2);
            rho[i] = (big_r2 + delta[i]).max(0.0).sqrt();
        }
        let mut e = [0.0f32; N];
        let mut dr = [0.0f32; N];
        let mut lu = [0.0f32; N];
        let mut inv_a = [0.0f32; N];
        let mut disc = [0.0f32; N];
        for i in 0..N {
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
        let mut eligible = [true; N];
        if !all_eligible {
            for i in 0..N {
                let dz2 = dz[i] * dz[i];
                let dxy2 = dx[i] * dx[i] + dy[i] * dy[i];
                eligible[i] =
                    (3.0 * dz2 >= dxy2 * (1.0 + 1e-5)) & (r2 * dxy2 < lim * dz2) & (oz * dz[i] < 0.0);
            }
        }
        let mut cos = [0.0f32; N];
        for i in 0..N {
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
        if SHADE {
            shade.log_i_block(&cos, li_out);
        }
    }
}

crate::camera::simd::dispatch! {
    /// [`cast_row_body`], vectorised for this CPU ([`crate::camera::simd`]).
    #[allow(clippy::too_many_arguments)]
    fn cast_row_simd<const SHADE: bool>(
        rays: &RingRays,
        y: u32,
        cols: &[(u32, u32)],
        base: Option<(&[f32], &[f32])>,
        depth: &mut [f32],
        log_i: &mut [f32],
        shade: &GateShade,
        lanes: &mut RowLanes,
    ) -> usize => cast_row_body
}

/// The body of [`RingRays::cast_row`].
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn cast_row_body<const SHADE: bool>(
    rays: &RingRays,
    y: u32,
    cols: &[(u32, u32)],
    base: Option<(&[f32], &[f32])>,
    depth: &mut [f32],
    log_i: &mut [f32],
    shade: &GateShade,
    lanes: &mut RowLanes,
) -> usize {
    let (Some(&(first, _)), Some(&(_, last))) = (cols.first(), cols.last()) else { return 0 };
    let x_ref = (first + last - 1) / 2;
    let params = rays.row_reference(y, first, last);
    let Some(params) = params else {
        let mut exact = 0;
        for &(x0, x1) in cols {
            let r = x0 as usize..x1 as usize;
            let base = base.map(|(d, l)| (&d[r.clone()], &l[r.clone()]));
            exact += rays.cast::<SHADE>(
                x0,
                y,
                base,
                &mut depth[r.clone()],
                &mut log_i[r],
                shade,
                &mut lanes.flags,
            );
        }
        return exact;
    };
    // The lanes: column offsets from the reference (exact in f32), padded to whole blocks.
    let n: usize = cols.iter().map(|&(a, b)| (b - a) as usize).sum();
    let padded = n.div_ceil(8) * 8;
    if lanes.kk.len() < padded {
        lanes.kk.resize(padded, 0.0);
        lanes.t_hit.resize(padded, 0.0);
        lanes.li.resize(padded, 0.0);
        lanes.flag.resize(padded, 0);
    }
    let kk = &mut lanes.kk[..padded];
    let mut p = 0;
    for &(x0, x1) in cols {
        let d0 = x0 as i32 - x_ref as i32;
        for (i, v) in kk[p..p + (x1 - x0) as usize].iter_mut().enumerate() {
            *v = (d0 + i as i32) as f32;
        }
        p += (x1 - x0) as usize;
    }
    // Padding lanes: any offset will do (their results are not used).
    kk[n..].fill(0.0);
    let mut b = 0;
    while b < padded {
        let m = [32, 16, 8].into_iter().find(|&m| padded - b >= m).expect("padded to 8");
        let r = b..b + m;
        let (kk, t, li, fl) =
            (&kk[r.clone()], &mut lanes.t_hit[r.clone()], &mut lanes.li[r.clone()], &mut lanes.flag[r]);
        macro_rules! block {
            ($n:literal) => {
                params.block::<SHADE, $n>(
                    kk.try_into().expect("block"),
                    shade,
                    t.try_into().expect("block"),
                    li.try_into().expect("block"),
                    fl.try_into().expect("block"),
                )
            };
        }
        match m {
            32 => block!(32),
            16 => block!(16),
            _ => block!(8),
        }
        b += m;
    }
    // Back into the row, span by span; then the flagged rays, exactly.
    let mut exact = 0;
    let mut p = 0;
    for &(x0, x1) in cols {
        let len = (x1 - x0) as usize;
        let (r, l) = (x0 as usize..x1 as usize, p..p + len);
        let flag = &lanes.flag[l.clone()];
        let (dc, lc) = (&mut depth[r.clone()], &mut log_i[r.clone()]);
        let bc = base.map(|(d, li)| (&d[r.clone()], &li[r]));
        write_run::<SHADE>(bc, dc, lc, &lanes.t_hit[l.clone()], &lanes.li[l]);
        let flagged = flag.iter().sum::<u32>() as usize;
        if flagged > 0 {
            exact += flagged;
            for (k, _) in flag.iter().enumerate().filter(|(_, f)| **f != 0) {
                if let Some((t, li)) = rays.exact(x0 + k as u32, y, shade)
                    && t < dc[k]
                {
                    dc[k] = t;
                    if SHADE {
                        lc[k] = li;
                    }
                }
            }
        }
        p += len;
    }
    exact
}

/// Writes a run's hits that are in front of what is there (or of `base`), no flags.
#[inline(always)]
fn write_run<const SHADE: bool>(
    base: Option<(&[f32], &[f32])>,
    depth: &mut [f32],
    log_i: &mut [f32],
    t_hit: &[f32],
    li: &[f32],
) {
    let m = depth.len();
    let (log_i, t_hit, li) = (&mut log_i[..m], &t_hit[..m], &li[..m]);
    match base {
        None => {
            for i in 0..m {
                let write = t_hit[i] < depth[i];
                depth[i] = if write { t_hit[i] } else { depth[i] };
                if SHADE {
                    log_i[i] = if write { li[i] } else { log_i[i] };
                }
            }
        }
        Some((bd, bl)) => {
            let (bd, bl) = (&bd[..m], &bl[..m]);
            for i in 0..m {
                let write = t_hit[i] < bd[i];
                depth[i] = if write { t_hit[i] } else { bd[i] };
                log_i[i] = if SHADE && write { li[i] } else { bl[i] };
            }
        }
    }
}

/// [`write_back`] for a run of any length.
fn write_slice<const SHADE: bool>(
    base: Option<(&[f32], &[f32])>,
    depth: &mut [f32],
    log_i: &mut [f32],
    flags: &mut [f32],
    t_hit: &[f32],
    li: &[f32],
    flag: &[u32],
) {
    let m = depth.len();
    let (log_i, flags, t_hit, li, flag) =
        (&mut log_i[..m], &mut flags[..m], &t_hit[..m], &li[..m], &flag[..m]);
    match base {
        None => {
            for i in 0..m {
                let write = t_hit[i] < depth[i];
                depth[i] = if write { t_hit[i] } else { depth[i] };
                if SHADE {
                    log_i[i] = if write { li[i] } else { log_i[i] };
                }
                flags[i] = flag[i] as f32;
            }
        }
        Some((bd, bl)) => {
            let (bd, bl) = (&bd[..m], &bl[..m]);
            for i in 0..m {
                let write = t_hit[i] < bd[i];
                depth[i] = if write { t_hit[i] } else { bd[i] };
                log_i[i] = if SHADE && write { li[i] } else { bl[i] };
                flags[i] = flag[i] as f32;
            }
        }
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
