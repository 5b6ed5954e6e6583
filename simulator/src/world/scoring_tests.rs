//! Scoring against scripted trajectories whose right answers are known in closed form.

use super::*;
use crate::world::{GateConfig, RoomConfig, WallConfig, WorldConfig};
use nalgebra::Vector3;

const R: f64 = 0.2;
const DT: f64 = 1e-3;

fn world(gates: Vec<GateConfig>, room: bool) -> World {
    World::new(&WorldConfig { gates, room: room.then(RoomConfig::default), walls: vec![], texture_seed: 1 })
        .unwrap()
}

fn static_gate(depth: f64) -> GateConfig {
    GateConfig { speed_m_s: 0.0, ..GateConfig::at_depth(depth) }
}

fn state(pos: Vector3<f64>, vel: Vector3<f64>, on_ground: bool) -> VehicleState {
    VehicleState { pos_ned: pos, vel_ned: vel, on_ground, ..VehicleState::at_rest(pos) }
}

/// Flies `traj(t) -> (pos, vel, on_ground)` from 0 to `t_end`, drawing 10 W throughout.
fn fly(
    w: &mut World,
    cfg: &ScoringConfig,
    t_end: f64,
    traj: impl Fn(f64) -> (Vector3<f64>, Vector3<f64>, bool),
) -> FlightScore {
    fly_steps(w, cfg, DT, t_end, traj)
}

/// [`fly`] in steps of `dt`.
fn fly_steps(
    w: &mut World,
    cfg: &ScoringConfig,
    dt: f64,
    t_end: f64,
    traj: impl Fn(f64) -> (Vector3<f64>, Vector3<f64>, bool),
) -> FlightScore {
    let (p, v, g) = traj(0.0);
    let mut scorer = Scorer::new(cfg, R, w, &state(p, v, g), 0.0, 0.0).with_label("test", 9);
    let steps = (t_end / dt).round() as u64;
    for k in 1..=steps {
        let t = k as f64 * dt;
        w.advance_to(t);
        let (p, v, g) = traj(t);
        scorer.update(t, &state(p, v, g), 10.0 * t, w);
    }
    scorer.score()
}

/// Straight and level along North at `speed`, at East `east`, gate height.
fn straight(east: f64, speed: f64) -> impl Fn(f64) -> (Vector3<f64>, Vector3<f64>, bool) {
    move |t| (Vector3::new(-1.0 + speed * t, east, -1.5), Vector3::new(speed, 0.0, 0.0), false)
}

#[test]
fn centre_pass_is_passed_with_interpolated_figures() {
    let mut w = world(vec![static_gate(4.0)], true);
    let s = fly(&mut w, &ScoringConfig::default(), 3.0, straight(0.0, 2.0));
    assert!(s.passed, "{s:?}");
    let c = s.gates[0].crossing.unwrap();
    // Plane at North 4 reached at t = 2.5 s; 0.0333 s is not a multiple of the step.
    assert!((c.t_s - 2.5).abs() < 1e-9, "{}", c.t_s);
    assert!(c.radial_offset_m < 1e-12 && c.inside_opening);
    // Opening radius 0.8 m − sphere 0.2 m.
    assert!((s.min_clearance_m.unwrap() - 0.6).abs() < 1e-9);
    assert!(s.collision.is_none() && s.collision_count == 0);
    // Airborne from the start: the segment is 0 → 2.5 s, 5 m, 25 J.
    assert_eq!(s.segment_start_s, Some(0.0));
    assert!((s.flight_time_s - 2.5).abs() < 1e-9);
    assert!((s.path_length_m - 5.0).abs() < 1e-9);
    assert!((s.energy_j - 25.0).abs() < 1e-6);
    assert!((s.total_energy_j - 30.0).abs() < 1e-6);
    assert!((s.total_path_length_m - 6.0).abs() < 1e-9);
    assert!(!s.stopped_safely && !s.success, "never stopped");
    assert_eq!((s.scenario.as_str(), s.seed), ("test", 9));
    let json = serde_json::to_string(&s).unwrap();
    let back: FlightScore = serde_json::from_str(&json).unwrap();
    assert_eq!(back, s);
}

#[test]
fn grazing_the_ring_is_a_collision_not_a_pass() {
    let mut w = world(vec![static_gate(4.0)], false);
    // Centre 0.7 m off axis: inside the 0.8 m opening, but the 0.2 m sphere hits the tube.
    let s = fly(&mut w, &ScoringConfig::default(), 3.0, straight(0.7, 2.0));
    assert!(s.gates[0].crossing.unwrap().inside_opening);
    assert!(!s.passed && s.gates[0].contact);
    let c = s.collision.unwrap();
    assert_eq!(c.kind, CollisionKind::Gate { id: 0 });
    assert!(c.t_s < 2.5 && c.t_s > 2.3, "{}", c.t_s);
    assert!((s.min_clearance_m.unwrap() - (0.8 - 0.7 - 0.2)).abs() < 1e-9);
    assert_eq!(s.collision_count, 1, "one continuous contact is one event");
}

#[test]
fn going_round_the_ring_is_neither_pass_nor_collision() {
    let mut w = world(vec![static_gate(4.0)], false);
    let s = fly(&mut w, &ScoringConfig::default(), 3.0, straight(1.5, 2.0));
    let c = s.gates[0].crossing.unwrap();
    assert!(!c.inside_opening && (c.radial_offset_m - 1.5).abs() < 1e-9);
    assert!(!s.passed && s.collision.is_none());
    assert!((s.min_clearance_m.unwrap() - (1.5 - 0.9 - 0.2)).abs() < 1e-9);
}

#[test]
fn moving_gate_is_judged_where_it_is_at_the_crossing() {
    // Gate at 0.8 m/s from East 0; the vehicle waits at East 2.0 − is there when it arrives?
    let gate = GateConfig::at_depth(4.0);
    // Crossing at t = 2.5 s: the gate is at East 2.0 (bound) → radial 0.
    let mut w = world(vec![gate], false);
    let s = fly(&mut w, &ScoringConfig::default(), 3.0, straight(2.0, 2.0));
    assert!(s.passed, "{:?}", s.gates[0]);
    assert!(s.gates[0].crossing.unwrap().radial_offset_m < 1e-6);
    // The same line at East 0 finds the gate 2 m away: a miss.
    let mut w = world(vec![gate], false);
    let s = fly(&mut w, &ScoringConfig::default(), 3.0, straight(0.0, 2.0));
    assert!(!s.passed && !s.gates[0].crossing.unwrap().inside_opening);
}

#[test]
fn several_gates_must_all_be_passed_and_end_the_segment() {
    let mut w = world(vec![static_gate(2.0), static_gate(6.0)], false);
    let s = fly(&mut w, &ScoringConfig::default(), 4.0, straight(0.0, 2.0));
    assert!(s.passed);
    assert_eq!(s.segment_end_s.map(|t| (t * 1e6).round() / 1e6), Some(3.5));
    let mut w = world(vec![static_gate(2.0), GateConfig { phase_m: 1.5, ..static_gate(6.0) }], false);
    let s = fly(&mut w, &ScoringConfig::default(), 4.0, straight(0.0, 2.0));
    assert!(!s.passed && s.gates[0].crossing.unwrap().inside_opening);
}

#[test]
fn walls_are_hit_by_the_sphere() {
    let mut w = world(vec![], true);
    // Room's north wall inner face at North 0 + 4 = 4 m without gates; sphere touches at 3.8 m.
    let s = fly(&mut w, &ScoringConfig::default(), 3.0, straight(0.0, 2.0));
    let c = s.collision.unwrap();
    assert_eq!(c.kind, CollisionKind::Wall { index: 0 });
    assert!((c.pos_ned_m[0] - 3.8).abs() < 2.0 * DT * 2.0, "{:?}", c.pos_ned_m);
    assert!(s.min_clearance_m.is_none() && s.min_wall_clearance_m.unwrap() < 0.0);
}

/// The longest step a scenario accepts.
const LONG_DT: f64 = 0.02;

#[test]
fn a_step_through_the_tube_is_contact_though_both_ends_are_clear() {
    // 10 m/s, centre 0.62 m off axis; the steps end 0.1 m either side of the plane, where
    // the sphere is 0.0008 m clear, but in the plane it is 0.62 + 0.2 − 0.8 = 0.02 m into it.
    let mut w = world(vec![static_gate(4.0)], false);
    let traj = |t: f64| (Vector3::new(0.1 + 10.0 * t, 0.62, -1.5), Vector3::new(10.0, 0.0, 0.0), false);
    let s = fly_steps(&mut w, &ScoringConfig::default(), LONG_DT, 0.6, traj);
    assert!(s.gates[0].crossing.unwrap().inside_opening);
    assert!(s.gates[0].contact && !s.passed, "{s:?}");
    assert!((s.min_clearance_m.unwrap() + 0.02).abs() < 1e-9, "{:?}", s.min_clearance_m);
    // Counted once, from where the sphere first touches: 0.098 m before the plane.
    let c = s.collision.unwrap();
    let touch_n = 4.0 - (0.25f64.powi(2) - 0.23f64.powi(2)).sqrt();
    assert_eq!((s.collision_count, c.kind), (1, CollisionKind::Gate { id: 0 }));
    assert!((c.pos_ned_m[0] - touch_n).abs() < 1e-9, "{:?}", c.pos_ned_m);
    assert!((c.t_s - (touch_n - 0.1) / 10.0).abs() < 1e-9 && (c.speed_m_s - 10.0).abs() < 1e-12);
}

#[test]
fn a_ring_sweeping_over_a_waiting_vehicle_is_contact() {
    // A 30 m/s gate moves 0.6 m a step; the vehicle waits 0.2 m behind its plane, where a
    // tube passing within 0.15 m of it sideways touches it. Both sides of the ring pass it
    // between steps: at the steps they are 0.3 m, then 0.2 m, to either side.
    let gate = GateConfig { speed_m_s: 30.0, half_range_m: 10.0, ..GateConfig::at_depth(4.0) };
    let mut w = world(vec![gate], false);
    let traj = |_| (Vector3::new(4.2, 2.35, -1.5), Vector3::zeros(), false);
    let s = fly_steps(&mut w, &ScoringConfig::default(), LONG_DT, 0.3, traj);
    assert_eq!(s.collision_count, 2, "{s:?}");
    assert!((s.min_clearance_m.unwrap() - (0.2 - 0.05 - 0.2)).abs() < 1e-9, "{:?}", s.min_clearance_m);
    // The first touch: the tube's outer edge 0.15 m short of the vehicle, sideways.
    let first = s.collision.unwrap();
    let t_touch = (2.35 - (0.25f64.powi(2) - 0.04).sqrt() - 0.85) / 30.0;
    assert!((first.t_s - t_touch).abs() < 1e-9 && first.speed_m_s == 0.0, "{first:?}");
}

#[test]
fn a_gate_turning_within_a_step_is_followed() {
    // 4 m/s within ±2 m, at the +2 m bound at t = 0.41 s, halfway through a 20 ms step; the
    // vehicle waits beside the bound, 0.02 m into where the tube turns but 0.02 m clear of
    // where it is at both ends of the step.
    let gate = GateConfig { speed_m_s: 4.0, phase_m: 0.36, ..GateConfig::at_depth(4.0) };
    let mut w = world(vec![gate], false);
    let traj = |_| (Vector3::new(4.0, 2.0 + 0.85 + 0.05 + R - 0.02, -1.5), Vector3::zeros(), false);
    let s = fly_steps(&mut w, &ScoringConfig::default(), LONG_DT, 0.6, traj);
    assert!(s.gates[0].contact && s.collision_count == 1, "{s:?}");
    assert!((s.min_clearance_m.unwrap() + 0.02).abs() < 1e-9, "{:?}", s.min_clearance_m);
}

#[test]
fn the_crossing_finds_the_gate_where_it_turned() {
    // As above; the vehicle crosses the plane at East 2 just as the gate turns there. Between
    // the step's ends (gate at 1.96 m both times) a straight line would put it 0.04 m off.
    let gate = GateConfig { speed_m_s: 4.0, phase_m: 0.36, ..GateConfig::at_depth(4.0) };
    let mut w = world(vec![gate], false);
    let traj =
        |t: f64| (Vector3::new(4.0 + 10.0 * (t - 0.41), 2.0, -1.5), Vector3::new(10.0, 0.0, 0.0), false);
    let s = fly_steps(&mut w, &ScoringConfig::default(), LONG_DT, 0.6, traj);
    let c = s.gates[0].crossing.unwrap();
    assert!((c.t_s - 0.41).abs() < 1e-9, "{c:?}");
    assert!(c.radial_offset_m < 1e-9, "{c:?}");
}

#[test]
fn a_wall_corner_clipped_between_steps_is_contact() {
    // A 0.06 m thick fin whose edge is 0.19 m beside the line: each step's end is 0.07 m
    // short of or past it (0.0025 m clear), but alongside it the sphere is 0.01 m into it.
    let fin = WallConfig { min_ned: [1.97, 0.19, -3.0], max_ned: [2.03, 1.0, 0.0], texture_seed: None };
    let cfg = WorldConfig { gates: vec![], room: None, walls: vec![fin], texture_seed: 1 };
    let mut w = World::new(&cfg).unwrap();
    let traj = |t: f64| (Vector3::new(-0.1 + 10.0 * t, 0.0, -1.5), Vector3::new(10.0, 0.0, 0.0), false);
    let s = fly_steps(&mut w, &ScoringConfig::default(), LONG_DT, 0.4, traj);
    let c = s.collision.expect("the fin is hit");
    assert_eq!((c.kind, s.collision_count), (CollisionKind::Wall { index: 0 }, 1));
    assert!((s.min_wall_clearance_m.unwrap() + 0.01).abs() < 1e-9, "{:?}", s.min_wall_clearance_m);
}

#[test]
fn the_first_collision_is_the_earliest_of_a_step() {
    // In one 20 ms step the sphere meets a wall (at 0.0213 s) before the tube (0.0388 s);
    // gates are booked before walls, and the earlier contact must still be the first.
    let block = WallConfig { min_ned: [3.80, 0.3, -1.6], max_ned: [3.85, 0.5, -1.4], texture_seed: None };
    let cfg = WorldConfig { gates: vec![static_gate(4.0)], room: None, walls: vec![block], texture_seed: 1 };
    let mut w = World::new(&cfg).unwrap();
    let traj = |t: f64| (Vector3::new(3.32 + 15.0 * t, 0.62, -1.5), Vector3::new(15.0, 0.0, 0.0), false);
    let s = fly_steps(&mut w, &ScoringConfig::default(), LONG_DT, 0.06, traj);
    let c = s.collision.expect("contacts");
    assert_eq!(c.kind, CollisionKind::Wall { index: 0 }, "{s:?}");
    assert!(s.collision_count >= 2 && c.t_s < 0.03, "{c:?}");
}

#[test]
fn passing_does_not_wait_for_the_segment() {
    // A manual segment that is never started: the gate is still passed, with no segment.
    let mut w = world(vec![static_gate(4.0)], false);
    let cfg = ScoringConfig { segment_start: SegmentStart::Manual, ..ScoringConfig::default() };
    let s = fly(&mut w, &cfg, 3.0, straight(0.0, 2.0));
    assert!(s.gates[0].crossing.unwrap().inside_opening);
    assert!(s.passed, "{s:?}");
    assert_eq!((s.segment_start_s, s.segment_end_s, s.flight_time_s), (None, None, 0.0));
}

#[test]
fn a_contact_lasting_past_the_passage_spoils_the_stop() {
    // A box just beyond the plane, inside the opening: the sphere touches it 0.14 m before the
    // plane and the vehicle stops against it, 0.02 m beyond the plane.
    let block = WallConfig { min_ned: [4.06, -0.3, -1.8], max_ned: [4.3, 0.3, -1.2], texture_seed: None };
    let cfg = WorldConfig { gates: vec![static_gate(4.0)], room: None, walls: vec![block], texture_seed: 1 };
    let mut w = World::new(&cfg).unwrap();
    let traj = |t: f64| {
        let n = -1.0 + 2.0 * t;
        if n < 4.02 {
            (Vector3::new(n, 0.0, -1.5), Vector3::new(2.0, 0.0, 0.0), false)
        } else {
            (Vector3::new(4.02, 0.0, -1.5), Vector3::zeros(), false)
        }
    };
    let s = fly(&mut w, &ScoringConfig::default(), 4.0, traj);
    assert!(s.passed && s.stopped_at_s.is_some(), "{s:?}");
    let c = s.collision.unwrap();
    assert!(c.t_s < s.segment_end_s.unwrap(), "{c:?}");
    assert!(!s.stopped_safely && !s.success, "{s:?}");
}

/// Climbs from the floor, then descends at `sink` m/s and touches down at t = 2 s.
fn hop(sink: f64) -> impl Fn(f64) -> (Vector3<f64>, Vector3<f64>, bool) {
    move |t| {
        if t < 1.0 {
            (Vector3::new(0.0, 0.0, -0.0001 - t), Vector3::new(0.0, 0.0, -1.0), t == 0.0)
        } else if t < 2.0 {
            let h = sink * (2.0 - t);
            (Vector3::new(0.0, 0.0, -h), Vector3::new(0.0, 0.0, sink), false)
        } else {
            (Vector3::zeros(), Vector3::zeros(), true)
        }
    }
}

#[test]
fn soft_landing_is_fine_hard_landing_is_a_crash() {
    let mut w = world(vec![], false);
    let s = fly(&mut w, &ScoringConfig::default(), 3.0, hop(0.7));
    assert!(s.collision.is_none(), "{s:?}");
    let mut w = world(vec![], false);
    let s = fly(&mut w, &ScoringConfig::default(), 3.0, hop(3.0));
    let c = s.collision.unwrap();
    assert_eq!(c.kind, CollisionKind::Ground);
    assert!((c.t_s - 2.0).abs() < 1.5 * DT && (c.speed_m_s - 3.0).abs() < 1e-9);
    // Leaving the ground started the segment at the first airborne step.
    assert_eq!(s.segment_start_s, Some(0.0));
}

#[test]
fn manual_segment_and_safe_stop() {
    let mut w = world(vec![static_gate(4.0)], false);
    let cfg = ScoringConfig { segment_start: SegmentStart::Manual, ..ScoringConfig::default() };
    // Cruise at 2 m/s, then decelerate at 2 m/s² from t = 3 s to rest at t = 4 s and hover.
    let traj = |t: f64| {
        let (x, v) = if t < 3.0 {
            (-1.0 + 2.0 * t, 2.0)
        } else if t < 4.0 {
            let d = t - 3.0;
            (5.0 + 2.0 * d - d * d, 2.0 - 2.0 * d)
        } else {
            (6.0, 0.0)
        };
        (Vector3::new(x, 0.0, -1.5), Vector3::new(v, 0.0, 0.0), false)
    };
    let (p, v, g) = traj(0.0);
    let mut scorer = Scorer::new(&cfg, R, &w, &state(p, v, g), 0.0, 0.0);
    for k in 1..=6000u64 {
        let t = k as f64 * DT;
        if k == 1000 {
            assert!(!scorer.segment_started());
            scorer.start_segment();
        }
        w.advance_to(t);
        let (p, v, g) = traj(t);
        scorer.update(t, &state(p, v, g), 10.0 * t, &w);
    }
    let s = scorer.score();
    assert_eq!(s.segment_start_s, Some(0.999));
    assert!((s.flight_time_s - 1.501).abs() < 1e-9, "{}", s.flight_time_s);
    assert!(s.passed && s.stopped_safely && s.success, "{s:?}");
    let stop = s.stopped_at_s.unwrap();
    assert!(stop > 3.9 && stop <= 4.0, "{stop}");
}

#[test]
fn config_validation_names_fields() {
    let bad = ScoringConfig { rest_dwell_s: -1.0, ..ScoringConfig::default() };
    assert!(bad.validate().unwrap_err().to_string().contains("scoring.rest_dwell_s"));
    assert!(ScoringConfig::default().validate().is_ok());
}

proptest::proptest! {
    /// Straight lines through a gate moving without a bounce in the window: the interpolated
    /// crossing time and radial offset match the closed form to rounding.
    #[test]
    fn crossing_matches_closed_form(
        vn in 0.5f64..8.0, ve in -2.0f64..2.0, vd in -0.5f64..0.5,
        y0 in -1.0f64..1.0, z0 in -2.0f64..-1.0, gate_speed in 0.0f64..0.5,
    ) {
        let gate = GateConfig { speed_m_s: gate_speed, half_range_m: 10.0, ..GateConfig::at_depth(4.0) };
        let mut w = world(vec![gate], false);
        let traj = move |t: f64| {
            (Vector3::new(-1.0 + vn * t, y0 + ve * t, z0 + vd * t), Vector3::new(vn, ve, vd), false)
        };
        let t_cross = 5.0 / vn;
        let s = fly(&mut w, &ScoringConfig::default(), t_cross + 0.01, traj);
        let c = s.gates[0].crossing.expect("crossed");
        let radial = (y0 + ve * t_cross - gate_speed * t_cross).hypot(z0 + vd * t_cross + 1.5);
        proptest::prop_assert!((c.t_s - t_cross).abs() < 1e-9, "{} vs {}", c.t_s, t_cross);
        proptest::prop_assert!((c.radial_offset_m - radial).abs() < 1e-9);
        proptest::prop_assert_eq!(c.inside_opening, radial < 0.8);
        proptest::prop_assert!((s.flight_time_s - t_cross).abs() < 1e-9);
        proptest::prop_assert!((s.energy_j - 10.0 * t_cross).abs() < 1e-6);
    }
}
