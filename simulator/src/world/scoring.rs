//! Judging a flight: pass-through, contact, clearance, flight time, path length, energy.
//!
//! A pure core fed once per physics step with the vehicle's state, its cumulative electrical
//! energy and the world at the same instant. Definitions (also in the scenario docs):
//!
//! - The vehicle is a sphere of `bounding_radius_m` around its centre of mass, whose centre
//!   moves along the straight chord between two steps.
//! - **Crossing** a gate: the centre goes from behind the gate plane (relative to the moving
//!   gate, along its axis) to on or beyond it between two steps; the crossing instant, point,
//!   energy and path length are interpolated linearly within the step, and the ring is placed
//!   where it is at that instant (exactly, even if it turned at a bound within the step). The
//!   first forward crossing of each gate is the one that counts; it is **inside** when the
//!   centre's radial distance from the ring centre at that instant is below the opening
//!   radius.
//! - **Contact** and **clearance** are judged over the whole of every step, not only at its
//!   ends (see [`super::sweep`]): sphere vs ring (torus signed distance < radius, in the
//!   ring's moving frame), sphere vs wall (box signed distance < radius), and the floor when
//!   the vehicle touches down too fast (vertical or horizontal speed over the limits on the
//!   step before ground contact). Resting on the floor and a normal landing are not contact.
//!   Each new contact is counted, at the instant it began; the first is kept.
//! - **Passed**: every gate crossed inside its opening and no ring contact at any time. The
//!   **passage** is the crossing of the last gate to be crossed. Neither depends on the
//!   segment.
//! - **Segment** (what `flight_time_s`, `path_length_m` and `energy_j` cover): from the start
//!   event (leaving the ground by default, or a mark such as the start of offboard flight) to
//!   the passage; while that has not happened (or if the segment began only after it), up to
//!   the latest step.
//! - **Stopped safely**: after passing, the speed stayed below `rest_speed_m_s` for
//!   `rest_dwell_s` (hover or landed), and the vehicle was in contact with nothing at or
//!   after the passage (a contact that began earlier and lasted past it counts).
//!
//! Not for: deciding anything about the flight (the autopilot and companion do that).

mod config;
mod contact;
mod report;

pub use config::{ScoringConfig, SegmentStart};
pub use report::{Collision, CollisionKind, FlightScore, GateCrossing, GateScore};

use super::World;
use super::sweep::{self, Chord};
use crate::vehicle::VehicleState;
use contact::{ContactLog, Motion};

#[derive(Debug, Clone, Copy)]
struct Track {
    touching: bool,
    score: GateScore,
}

/// Time, cumulative energy and cumulative path length at one instant.
#[derive(Debug, Clone, Copy)]
struct Mark {
    t_s: f64,
    energy_j: f64,
    path_m: f64,
}

/// The running judge of one flight. Allocates only at construction and in [`Scorer::score`].
#[derive(Debug, Clone)]
pub struct Scorer {
    cfg: ScoringConfig,
    radius_m: f64,
    scenario: String,
    seed: u64,
    tracks: Vec<Track>,
    wall_touching: Vec<bool>,
    ground_contact: bool,
    prev: VehicleState,
    prev_t_s: f64,
    prev_energy_j: f64,
    energy0_j: f64,
    contacts: ContactLog,
    min_wall_clearance_m: f64,
    seg_start: Option<Mark>,
    seg_end: Option<Mark>,
    passage: Option<Mark>,
    path_m: f64,
    max_speed_m_s: f64,
    rest_since_s: Option<f64>,
    stopped_at_s: Option<f64>,
}

impl Scorer {
    /// Starts judging at `t_s` from `initial`, whose cumulative energy so far is `energy_j`.
    pub fn new(
        cfg: &ScoringConfig,
        bounding_radius_m: f64,
        world: &World,
        initial: &VehicleState,
        t_s: f64,
        energy_j: f64,
    ) -> Self {
        let tracks = world
            .gates()
            .iter()
            .map(|g| Track {
                touching: false,
                score: GateScore { id: g.id, crossing: None, min_clearance_m: f64::INFINITY, contact: false },
            })
            .collect();
        let mut s = Self {
            cfg: *cfg,
            radius_m: bounding_radius_m,
            scenario: String::new(),
            seed: 0,
            tracks,
            wall_touching: vec![false; world.walls().len()],
            ground_contact: initial.on_ground,
            prev: *initial,
            prev_t_s: t_s,
            prev_energy_j: energy_j,
            energy0_j: energy_j,
            contacts: ContactLog::default(),
            min_wall_clearance_m: f64::INFINITY,
            seg_start: None,
            seg_end: None,
            passage: None,
            path_m: 0.0,
            max_speed_m_s: initial.vel_ned.norm(),
            rest_since_s: None,
            stopped_at_s: None,
        };
        let p = initial.pos_ned;
        let at_rest = Chord { t0_s: t_s, t1_s: t_s, p0_ned: p, p1_ned: p };
        s.check_contacts(
            &Motion { chord: at_rest, vel0_ned: initial.vel_ned, vel1_ned: initial.vel_ned },
            world,
        );
        if cfg.segment_start == SegmentStart::LeaveGround && !initial.on_ground {
            s.start_segment();
        }
        s
    }

    /// Names the scenario and seed the score will carry.
    pub fn with_label(mut self, scenario: &str, seed: u64) -> Self {
        self.scenario = scenario.to_owned();
        self.seed = seed;
        self
    }

    pub fn config(&self) -> &ScoringConfig {
        &self.cfg
    }

    pub fn bounding_radius_m(&self) -> f64 {
        self.radius_m
    }

    /// Starts the scored segment at the latest scored instant (no effect once started).
    pub fn start_segment(&mut self) {
        if self.seg_start.is_none() {
            self.seg_start =
                Some(Mark { t_s: self.prev_t_s, energy_j: self.prev_energy_j, path_m: self.path_m });
        }
    }

    /// Whether the scored segment has begun.
    pub fn segment_started(&self) -> bool {
        self.seg_start.is_some()
    }

    /// Scores the step that ends at `t_s`; `world` must already be advanced to `t_s` and
    /// `energy_j` is the vehicle's cumulative electrical energy.
    pub fn update(&mut self, t_s: f64, state: &VehicleState, energy_j: f64, world: &World) {
        let p0 = self.prev.pos_ned;
        let p1 = state.pos_ned;
        let step_m = (p1 - p0).norm();
        let speed = state.vel_ned.norm();
        self.max_speed_m_s = self.max_speed_m_s.max(speed);
        if self.cfg.segment_start == SegmentStart::LeaveGround && !state.on_ground {
            self.start_segment();
        }

        // Gate plane crossings, relative to the moving gate, interpolated within the step.
        let chord = Chord { t0_s: self.prev_t_s, t1_s: t_s, p0_ned: p0, p1_ned: p1 };
        let mut crossed_at: Option<f64> = None;
        for (i, track) in self.tracks.iter_mut().enumerate() {
            let (Some(g0), Some(g1)) = (world.gate_at(i, chord.t0_s), world.gate_at(i, t_s)) else {
                continue;
            };
            let axis = g1.axis_ned.into_inner();
            let s0 = (p0 - g0.center_ned).dot(&axis);
            let s1 = (p1 - g1.center_ned).dot(&axis);
            if track.score.crossing.is_none() && s0 < 0.0 && s1 >= 0.0 {
                let f = s0 / (s0 - s1);
                let t = self.prev_t_s + (t_s - self.prev_t_s) * f;
                let p = p0 + (p1 - p0) * f;
                let gate = world.gate_at(i, t).unwrap_or(g1);
                let rel = p - gate.center_ned;
                let radial = (rel - axis * rel.dot(&axis)).norm();
                track.score.crossing = Some(GateCrossing {
                    t_s: t,
                    pos_ned_m: [p.x, p.y, p.z],
                    radial_offset_m: radial,
                    inside_opening: radial < gate.opening_radius_m(),
                });
                crossed_at = Some(crossed_at.map_or(f, |g| g.max(f)));
            }
        }
        if let (Some(f), None) = (crossed_at, self.passage)
            && self.tracks.iter().all(|t| t.score.crossing.is_some())
        {
            self.passage = Some(Mark {
                t_s: self.prev_t_s + (t_s - self.prev_t_s) * f,
                energy_j: self.prev_energy_j + (energy_j - self.prev_energy_j) * f,
                path_m: self.path_m + step_m * f,
            });
            if self.seg_start.is_some() {
                self.seg_end = self.passage;
            }
        }

        // Touchdown: judged on the velocity of the step before the floor took the weight.
        if state.on_ground && !self.ground_contact {
            let v = self.prev.vel_ned;
            if v.z > self.cfg.max_touchdown_down_speed_m_s
                || v.xy().norm() > self.cfg.max_touchdown_horizontal_speed_m_s
            {
                self.contacts.record(t_s, CollisionKind::Ground, self.prev.pos_ned, v.norm());
            }
        }
        self.ground_contact = state.on_ground;
        self.check_contacts(&Motion { chord, vel0_ned: self.prev.vel_ned, vel1_ned: state.vel_ned }, world);

        // Coming to rest after passing.
        if self.passed_at_s().is_some() && self.stopped_at_s.is_none() {
            if speed < self.cfg.rest_speed_m_s {
                let since = *self.rest_since_s.get_or_insert(t_s);
                if t_s - since >= self.cfg.rest_dwell_s {
                    self.stopped_at_s = Some(since);
                }
            } else {
                self.rest_since_s = None;
            }
        }

        self.path_m += step_m;
        self.prev = *state;
        self.prev_t_s = t_s;
        self.prev_energy_j = energy_j;
    }

    /// Clearances and sphere contacts with rings and walls over one step.
    fn check_contacts(&mut self, motion: &Motion, world: &World) {
        let (chord, r) = (&motion.chord, self.radius_m);
        for (i, track) in self.tracks.iter_mut().enumerate() {
            let score = &mut track.score;
            let sw = sweep::ring(world, i, chord, r, score.min_clearance_m.max(0.0));
            if let Some((min_m, _)) = sw.min {
                score.min_clearance_m = score.min_clearance_m.min(min_m);
            }
            let kind = CollisionKind::Gate { id: score.id };
            let clearance = |t: f64| sweep::ring_clearance(world, i, chord, r, t);
            if self.contacts.book(&sw, &mut track.touching, kind, motion, clearance) {
                score.contact = true;
            }
        }
        for (i, (touching, wall)) in self.wall_touching.iter_mut().zip(world.walls()).enumerate() {
            let sw = sweep::wall(&wall.aabb, chord, r, self.min_wall_clearance_m.max(0.0));
            if let Some((min_m, _)) = sw.min {
                self.min_wall_clearance_m = self.min_wall_clearance_m.min(min_m);
            }
            let kind = CollisionKind::Wall { index: i as u32 };
            let clearance = |t: f64| wall.aabb.signed_distance(&chord.at(t)) - r;
            self.contacts.book(&sw, touching, kind, motion, clearance);
        }
    }

    /// When every gate had been crossed inside its opening with no ring contact so far.
    fn passed_at_s(&self) -> Option<f64> {
        let end = self.passage?;
        let clean = !self.tracks.is_empty()
            && self
                .tracks
                .iter()
                .all(|t| !t.score.contact && t.score.crossing.is_some_and(|c| c.inside_opening));
        clean.then_some(end.t_s)
    }

    /// Whether the flight has passed every gate (see the module docs).
    pub fn passed(&self) -> bool {
        self.passed_at_s().is_some()
    }

    /// The first contact, if any.
    pub fn collision(&self) -> Option<&Collision> {
        self.contacts.first.as_ref()
    }

    /// The figures so far.
    pub fn score(&self) -> FlightScore {
        let passed_at = self.passed_at_s();
        let passed = passed_at.is_some();
        let stopped_safely = match (passed_at, self.stopped_at_s) {
            (Some(p), Some(_)) => self.contacts.last_touch_s.is_none_or(|c| c < p),
            _ => false,
        };
        let now = Mark { t_s: self.prev_t_s, energy_j: self.prev_energy_j, path_m: self.path_m };
        let (flight_time_s, path_length_m, energy_j) = match self.seg_start {
            Some(s) => {
                let e = self.seg_end.unwrap_or(now);
                (e.t_s - s.t_s, e.path_m - s.path_m, e.energy_j - s.energy_j)
            }
            None => (0.0, 0.0, 0.0),
        };
        let min_clearance_m = self.tracks.iter().map(|t| t.score.min_clearance_m).reduce(f64::min);
        FlightScore {
            scenario: self.scenario.clone(),
            seed: self.seed,
            passed,
            stopped_safely,
            success: passed && stopped_safely && self.contacts.count == 0,
            collision: self.contacts.first,
            collision_count: self.contacts.count,
            gates: self.tracks.iter().map(|t| t.score).collect(),
            min_clearance_m,
            min_wall_clearance_m: self.min_wall_clearance_m.is_finite().then_some(self.min_wall_clearance_m),
            segment_start_s: self.seg_start.map(|m| m.t_s),
            segment_end_s: self.seg_end.map(|m| m.t_s),
            flight_time_s,
            path_length_m,
            energy_j,
            total_energy_j: self.prev_energy_j - self.energy0_j,
            total_path_length_m: self.path_m,
            max_speed_m_s: self.max_speed_m_s,
            stopped_at_s: self.stopped_at_s,
            elapsed_s: self.prev_t_s,
        }
    }
}

#[cfg(test)]
#[path = "scoring_tests.rs"]
mod tests;
