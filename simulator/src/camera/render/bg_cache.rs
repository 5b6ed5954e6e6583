//! Which rows of the cached background image are still good enough from the camera's pose.
//!
//! The background (floor, walls) is cached and re-rendered only where the camera has moved by
//! more than `bg_tolerance_px` of image motion since it was rendered. That bound is kept row
//! by row: a row's pixels move by at most `f·(θ + |Δp|/z_min)` px when the camera turns by
//! `θ` and moves by `Δp` (`f` the larger focal length, `z_min` the row's nearest depth), so a
//! camera that drifts a little re-renders only its near rows (the floor below it) and keeps
//! the far ones, instead of the whole image. Rows rendered together share their pose (an
//! *epoch*); the bound is evaluated once per epoch and row, a few operations each.
//!
//! # The tolerance and event timing
//!
//! A row's change is taken to happen within the interval of the sample that re-renders it,
//! so in slow motion its events come late, by up to the tolerance `δ` of image motion. That
//! is measured against re-rendering every row at every sample (`camera::tests::bg_staleness`:
//! a 2.4 px/s turn in the default room, clean DVS, samples 2.5 ms apart) and compared with
//! what sampling does to a fast-moving background, whose log intensity is interpolated
//! linearly over the `max_px_per_step` = 1 px of motion between samples (against samples
//! 0.1 px apart). Per-pixel mean event time error, in px of image motion (mean / median /
//! p90):
//!
//! | case | 346×260 | 1280×720 |
//! |---|---|---|
//! | slow, δ = 0.02 px (the previous default) | 0.009 / 0.008 / 0.018 | 0.006 / 0.006 / 0.018 |
//! | slow, δ = 0.05 px (default) | 0.029 / 0.028 / 0.045 | 0.030 / 0.030 / 0.043 |
//! | slow, δ = 0.2 px | 0.10 / 0.10 / 0.18 | 0.11 / 0.10 / 0.18 |
//! | fast, 1 px per sample | 0.25 / 0.044 / 0.32 | 0.071 / 0.007 / 0.27 |
//!
//! At the default the staleness costs less than a third of the sampling's error in the mean
//! and a sixth in the p90; only the fast case's median is smaller at 1280×720 (most pixels'
//! log intensity is near-linear over a pixel of motion, a tenth far from it). Events are
//! late, not lost (−1.3 % and −0.3 % at δ = 0.05 over the 1 s turn: its last partial step
//! is never rendered). In the `cameras` bench's hover (the velocity hold still settling, sinking by
//! a few mm/s) every row whose nearest surface is the far wall 6 m ahead goes stale at the
//! same moment, and at 1280×720 the background rows re-rendered per simulated second went
//! from 24 300 at δ = 0.02 px to 9 900, the DVS's pixel visits per sample from 167 k to
//! 132 k (measured while the hover sank by 5–6 mm/s; it now sinks by ~3 mm/s, and at
//! δ = 0.05 px the figures are 5 300 rows per second and 120 k visits).

use nalgebra::{UnitQuaternion, Vector3};

/// A camera pose: position (NED, m) and attitude.
pub type Pose = (Vector3<f64>, UnitQuaternion<f64>);

/// At most this many poses are kept; past it the next refresh renders every row.
pub const MAX_EPOCHS: usize = 64;

/// The poses the cached rows were rendered from.
#[derive(Debug, Clone, Default)]
pub struct BgCache {
    /// Nothing cached.
    empty: bool,
    poses: Vec<Pose>,
    /// Rows per pose.
    live: Vec<u32>,
    /// Per row: its pose (index into `poses`) and nearest depth, m.
    row_epoch: Vec<u16>,
    /// Per row: the nearest depth of the background in it, m (written by the renderer).
    pub row_min_depth_m: Vec<f32>,
    /// Per pose, for one [`Self::stale_rows`]: turn (rad), move (m), same pose.
    terms: Vec<(f64, f64, bool)>,
}

impl BgCache {
    /// A cache of `rows` rows, empty.
    pub fn new(rows: u32) -> Self {
        BgCache {
            empty: true,
            row_epoch: vec![0; rows as usize],
            row_min_depth_m: vec![0.0; rows as usize],
            ..BgCache::default()
        }
    }

    /// Forgets every row.
    pub fn invalidate(&mut self) {
        self.empty = true;
    }

    /// True if nothing is cached.
    pub fn is_empty(&self) -> bool {
        self.empty
    }

    /// Poses in use.
    pub fn epochs(&self) -> usize {
        self.poses.len()
    }

    /// The rows (ranges `first..end` into `out`, cleared first) whose pixels have moved by
    /// more than `tol_px` since they were rendered (with `tol_px` = 0: whose pose differs
    /// from `pose`), seen from `pose` by a camera of focal length `f_px`; returns how many.
    /// Every row when nothing is cached.
    pub fn stale_rows(&mut self, pose: &Pose, f_px: f64, tol_px: f64, out: &mut Vec<(u32, u32)>) -> u32 {
        out.clear();
        let rows = self.row_epoch.len() as u32;
        if self.empty {
            out.push((0, rows));
            return rows;
        }
        self.terms.clear();
        self.terms.extend(
            self.poses
                .iter()
                .map(|(p, q)| (q.angle_to(&pose.1), (pose.0 - p).norm(), p == &pose.0 && q == &pose.1)),
        );
        let mut count = 0;
        for (j, (&e, &z)) in self.row_epoch.iter().zip(&self.row_min_depth_m).enumerate() {
            let (angle, moved, same) = self.terms[e as usize];
            let px = f_px * (angle + moved / (z as f64).max(1e-3));
            // NaN (a non-finite pose, cached or new) counts as stale.
            if px.is_nan() || px > tol_px || (tol_px == 0.0 && !same) {
                count += 1;
                let j = j as u32;
                match out.last_mut() {
                    Some((_, end)) if *end == j => *end = j + 1,
                    _ => out.push((j, j + 1)),
                }
            }
        }
        count
    }

    /// Records that `rows` (ranges) were rendered from `pose`; every row if the cache was
    /// empty (then `rows` must be all of them).
    pub fn rendered(&mut self, pose: &Pose, rows: &[(u32, u32)]) {
        let n = self.row_epoch.len() as u32;
        if self.empty || rows == [(0, n)] {
            self.empty = false;
            self.poses.clear();
            self.poses.push(*pose);
            self.live.clear();
            self.live.push(n);
            self.row_epoch.fill(0);
            return;
        }
        let e = self.poses.len() as u16;
        self.poses.push(*pose);
        self.live.push(0);
        for &(first, end) in rows {
            for j in first..end {
                let old = std::mem::replace(&mut self.row_epoch[j as usize], e);
                self.live[old as usize] -= 1;
                self.live[e as usize] += 1;
            }
        }
        if self.live.contains(&0) {
            // Drop the poses no row uses any more.
            debug_assert!(self.poses.len() <= MAX_EPOCHS + 1, "the renderer refreshes fully first");
            let mut remap = [0u16; MAX_EPOCHS + 1];
            let mut k = 0;
            for (i, slot) in remap.iter_mut().enumerate().take(self.poses.len()) {
                if self.live[i] > 0 {
                    *slot = k as u16;
                    self.poses[k] = self.poses[i];
                    self.live[k] = self.live[i];
                    k += 1;
                }
            }
            self.poses.truncate(k);
            self.live.truncate(k);
            for e in &mut self.row_epoch {
                *e = remap[*e as usize];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(x: f64, yaw: f64) -> Pose {
        (Vector3::new(x, 0.0, 0.0), UnitQuaternion::from_euler_angles(0.0, 0.0, yaw))
    }

    #[test]
    fn near_rows_go_stale_first_and_a_turn_makes_every_row_stale() {
        let mut c = BgCache::new(4);
        let mut out = Vec::new();
        assert_eq!(c.stale_rows(&pose(0.0, 0.0), 100.0, 0.1, &mut out), 4, "empty");
        assert_eq!(out, [(0, 4)]);
        c.row_min_depth_m.copy_from_slice(&[10.0, 10.0, 1.0, 2.0]);
        c.rendered(&pose(0.0, 0.0), &out);
        // 1.5 mm: 0.15 px at 1 m, 0.075 at 2 m, 0.015 at 10 m.
        assert_eq!(c.stale_rows(&pose(0.0015, 0.0), 100.0, 0.1, &mut out), 1);
        assert_eq!(out, [(2, 3)]);
        c.rendered(&pose(0.0015, 0.0), &out);
        assert_eq!(c.epochs(), 2);
        // 3 mm from the start: row 3 (2 m) is now 0.15 px off; row 2, rendered at 1.5 mm, too.
        assert_eq!(c.stale_rows(&pose(0.003, 0.0), 100.0, 0.1, &mut out), 2);
        assert_eq!(out, [(2, 4)]);
        c.rendered(&pose(0.003, 0.0), &out);
        assert_eq!(c.epochs(), 2, "the pose no row uses is dropped");
        // A turn of 2 mrad moves every pixel by 0.2 px.
        assert_eq!(c.stale_rows(&pose(0.003, 0.002), 100.0, 0.1, &mut out), 4);
        // Zero tolerance: any change.
        assert_eq!(c.stale_rows(&pose(0.003, 0.0), 100.0, 0.0, &mut out), 2);
        assert_eq!(c.stale_rows(&pose(0.003 + 1e-12, 0.0), 100.0, 0.0, &mut out), 4);
        c.invalidate();
        assert_eq!(c.stale_rows(&pose(0.003, 0.0), 100.0, 0.1, &mut out), 4);
    }
}
