//! Contact bookkeeping for the scorer: which contacts are new, the instant each began (found
//! within the step), and the latest instant the vehicle was in contact with anything. Not
//! for geometry (that is [`crate::world::sweep`]).

use nalgebra::Vector3;

use super::{Collision, CollisionKind};
use crate::world::sweep::{self, Chord, Sweep};

/// Contact bookkeeping, kept apart so it can be updated while the gate tracks are borrowed.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct ContactLog {
    pub(super) first: Option<Collision>,
    pub(super) count: u32,
    /// The latest instant the vehicle was in contact with anything, s.
    pub(super) last_touch_s: Option<f64>,
}

impl ContactLog {
    /// A new contact that began at `t_s` at `pos_ned`.
    pub(super) fn record(&mut self, t_s: f64, kind: CollisionKind, pos_ned: Vector3<f64>, speed_m_s: f64) {
        self.count += 1;
        self.touch(t_s);
        // The earliest, whatever order a step's contacts are booked in.
        if self.first.is_none_or(|f| t_s < f.t_s) {
            let p = pos_ned;
            self.first = Some(Collision { t_s, kind, pos_ned_m: [p.x, p.y, p.z], speed_m_s });
        }
        tracing::debug!(t_s, ?kind, "contact");
    }

    /// In contact (new or continuing) at `t_s`.
    fn touch(&mut self, t_s: f64) {
        self.last_touch_s = Some(self.last_touch_s.map_or(t_s, |l| l.max(t_s)));
    }

    /// Books one step's sweep against one solid whose clearance at time t is `clearance(t)`;
    /// `touching` says whether it was touched at the end of the previous step and becomes
    /// whether it is at the end of this one. Returns whether a new contact began.
    pub(super) fn book(
        &mut self,
        sweep: &Sweep,
        touching: &mut bool,
        kind: CollisionKind,
        motion: &Motion,
        clearance: impl Fn(f64) -> f64,
    ) -> bool {
        let was_touching = std::mem::replace(touching, sweep.end_m < 0.0);
        let Some((_, t_min)) = sweep.min.filter(|(m, _)| *m < 0.0) else { return false };
        let (t0, t1) = (motion.chord.t0_s, motion.chord.t1_s);
        let last = if *touching { t1 } else { sweep::boundary(&clearance, t_min, t1) };
        self.touch(last);
        if was_touching {
            return false;
        }
        let began = if clearance(t0) < 0.0 { t0 } else { sweep::boundary(&clearance, t_min, t0) };
        self.record(began, kind, motion.chord.at(began), motion.speed_at(began));
        true
    }
}

/// The vehicle over one step: its centre's chord and its velocity at both ends.
#[derive(Debug, Clone, Copy)]
pub(super) struct Motion {
    pub(super) chord: Chord,
    pub(super) vel0_ned: Vector3<f64>,
    pub(super) vel1_ned: Vector3<f64>,
}

impl Motion {
    fn speed_at(&self, t_s: f64) -> f64 {
        let f = self.chord.fraction(t_s);
        (self.vel0_ned + (self.vel1_ned - self.vel0_ned) * f).norm()
    }
}
