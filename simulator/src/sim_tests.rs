//! End-to-end headless flights: scenario → arm → takeoff → offboard velocity setpoints
//! steered with the true gate motion → scored. These use the real vehicle and autopilot.

use super::*;
use crate::world::scoring::CollisionKind;
use nalgebra::Vector3;
use std::path::Path;

fn shipped(name: &str) -> Scenario {
    Scenario::load(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios").join(format!("{name}.toml")))
        .unwrap()
}

/// Setpoint stream rate of the test pilot: 50 Hz, as a companion would send.
const SP_PERIOD_S: f64 = 0.02;

fn vel_sp(vel_ned: Vector3<f64>) -> OffboardSetpoint {
    OffboardSetpoint { vel_ned: Some(vel_ned), yaw_rad: Some(0.0), ..OffboardSetpoint::default() }
}

/// Arms, takes off to the scenario's start altitude, streams setpoints and enters offboard.
fn take_off_into_offboard(sim: &mut Sim) {
    assert_eq!(sim.command(AutopilotCommand::Arm { force: false }), CommandOutcome::Accepted);
    assert_eq!(sim.command(AutopilotCommand::Takeoff { altitude_m: None }), CommandOutcome::Accepted);
    let alt = sim.scenario().start_altitude_m();
    let r =
        sim.run_until(20.0, |s| (s.state().pos_ned.z + alt).abs() < 0.05 && s.state().vel_ned.norm() < 0.05);
    assert!(r.reached(), "no stable hover at {alt} m: {:?}", sim.state());
    for _ in 0..60 {
        sim.set_offboard_setpoint(vel_sp(Vector3::zeros()));
        sim.run_for(SP_PERIOD_S);
    }
    assert_eq!(sim.command(AutopilotCommand::SetMode(Px4Mode::Offboard)), CommandOutcome::Accepted);
}

/// Flies North through gate 0 at `cruise_m_s`, steering so that the centre crosses the plane
/// `aim_east_m` East of where the gate will be then (the truth), then stops and hovers 3 s.
fn fly_through(sim: &mut Sim, cruise_m_s: f64, aim_east_m: f64) {
    let depth = sim.world().gate_configs()[0].depth_m;
    let deadline = sim.time_s() + 20.0;
    while sim.time_s() < deadline && sim.state().pos_ned.x < depth + 1.0 {
        let s = *sim.state();
        let t_go = (depth - s.pos_ned.x).max(0.0) / s.vel_ned.x.max(0.5 * cruise_m_s);
        let gate = sim.world().gate_at(0, sim.time_s() + t_go).unwrap();
        let east_err = gate.center_ned.y + aim_east_m - s.pos_ned.y;
        let vel_east = if t_go > 0.05 { east_err / t_go.max(0.3) } else { gate.vel_ned.y };
        let vel_down = 2.0 * (gate.center_ned.z - s.pos_ned.z);
        sim.set_offboard_setpoint(vel_sp(Vector3::new(cruise_m_s, vel_east.clamp(-3.0, 3.0), vel_down)));
        sim.run_for(SP_PERIOD_S);
    }
    assert!(sim.state().pos_ned.x >= depth + 1.0, "never got past the gate: {:?}", sim.state());
    for _ in 0..150 {
        sim.set_offboard_setpoint(vel_sp(Vector3::zeros()));
        sim.run_for(SP_PERIOD_S);
    }
}

fn hover_power_w(sim: &Sim) -> f64 {
    let af = sim.vehicle().airframe();
    4.0 * af.steady_motor_power_w(af.hover_rotor_speed_rad_s())
}

#[test]
fn flies_through_the_moving_gate_and_stops() {
    let mut sim = Sim::new(&shipped("default")).unwrap();
    take_off_into_offboard(&mut sim);
    fly_through(&mut sim, 2.0, 0.0);
    let s = sim.score();
    assert!(s.passed, "{s:#?}");
    assert!(s.collision.is_none() && s.stopped_safely && s.success, "{s:#?}");
    let crossing = s.gates[0].crossing.unwrap();
    assert!(crossing.radial_offset_m < 0.3, "{crossing:?}");
    assert!(s.min_clearance_m.unwrap() > 0.2);
    // Segment from lift-off to the gate: takeoff, offboard entry and ~3 s of approach.
    assert!(s.flight_time_s > 3.0 && s.flight_time_s < 20.0, "{}", s.flight_time_s);
    assert!(s.path_length_m > 5.5 && s.path_length_m < 10.0, "{}", s.path_length_m);
    // Energy is physics: above 80 % of steady hover power (the approach works harder than
    // hover) and below three times it.
    let p_avg = s.energy_j / s.flight_time_s;
    let p_hover = hover_power_w(&sim);
    assert!(p_avg > 0.8 * p_hover && p_avg < 3.0 * p_hover, "{p_avg} W vs hover {p_hover} W");
    assert!(s.total_energy_j > s.energy_j && s.total_energy_j <= sim.vehicle().energy_j() + 1e-9);
    assert_eq!((s.scenario.as_str(), s.seed), ("default", 1));
}

#[test]
fn far_and_fast_gates_can_be_passed_with_perfect_knowledge() {
    for (name, cruise) in [("paper", 2.5), ("far", 3.0)] {
        let mut sim = Sim::new(&shipped(name)).unwrap();
        take_off_into_offboard(&mut sim);
        fly_through(&mut sim, cruise, 0.0);
        let s = sim.score();
        assert!(s.success, "{name}: {s:#?}");
    }
}

#[test]
fn flying_into_the_ring_is_a_collision() {
    let mut scenario = shipped("default");
    scenario.gates[0].speed_m_s = 0.0;
    let mut sim = Sim::new(&scenario).unwrap();
    take_off_into_offboard(&mut sim);
    // Aim at the tube's centre line on the East side.
    fly_through(&mut sim, 2.0, 0.85);
    let s = sim.score();
    assert!(!s.passed && !s.success);
    let c = s.collision.unwrap();
    assert_eq!(c.kind, CollisionKind::Gate { id: 0 });
    assert!((c.pos_ned_m[0] - 4.0).abs() < 0.3, "{c:?}");
    assert!(s.min_clearance_m.unwrap() < -0.1);
    assert!(s.gates[0].contact);
}

#[test]
fn offboard_segment_starts_when_offboard_is_engaged() {
    let mut scenario = shipped("default");
    scenario.scoring.segment_start = SegmentStart::Offboard;
    let mut sim = Sim::new(&scenario).unwrap();
    take_off_into_offboard(&mut sim);
    let engaged = sim.time_s();
    sim.step();
    let s = sim.score();
    assert_eq!(s.segment_start_s, Some(engaged));
    fly_through(&mut sim, 2.0, 0.0);
    let s = sim.score();
    assert!(s.passed, "{s:#?}");
    // The approach alone: 4 m at up to 2 m/s from a hover.
    assert!(s.flight_time_s > 2.0 && s.flight_time_s < 4.5, "{}", s.flight_time_s);
}

/// A full flight's results, compared bit for bit.
fn flight(scenario: &Scenario) -> (FlightScore, VehicleState, f64) {
    let mut sim = Sim::new(scenario).unwrap();
    take_off_into_offboard(&mut sim);
    fly_through(&mut sim, 2.0, 0.0);
    (sim.score(), *sim.state(), sim.vehicle().energy_j())
}

#[test]
fn sims_on_threads_are_deterministic() {
    let base = shipped("default");
    let ranges = crate::scenario::RandomRanges {
        gate_speed_m_s: [0.5, 1.0],
        depth_m: [3.0, 6.0],
        ..Default::default()
    };
    let a = base.randomized(21, &ranges).unwrap();
    let b = base.randomized(22, &ranges).unwrap();
    let jobs = [a.clone(), b.clone(), a.clone(), b];
    let results: Vec<_> = std::thread::scope(|scope| {
        let handles: Vec<_> = jobs.iter().map(|s| scope.spawn(move || flight(s))).collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert_eq!(results[0], results[2]);
    assert_eq!(results[1], results[3]);
    assert_ne!(results[0].1, results[1].1);
    // And the same as on this thread.
    assert_eq!(flight(&a), results[0]);
}

#[test]
fn time_is_exact_and_the_world_follows_it() {
    let mut scenario = shipped("default");
    scenario.physics.dt_s = 0.0004;
    let mut sim = Sim::new(&scenario).unwrap();
    assert_eq!((sim.dt_us(), sim.time_us()), (400, 0));
    sim.run_for(10.0);
    assert_eq!(sim.steps(), 25_000);
    assert_eq!(sim.time_us(), 10_000_000);
    assert_eq!(sim.time_s(), 10.0);
    assert_eq!(sim.world().time_s(), 10.0);
    // 0.8 m/s for 10 s from East 0: out to +2, back to −2, and to 0 again.
    assert!(sim.world().gates()[0].center_ned.y.abs() < 1e-9);
    // Disarmed on the floor: nothing moved and no energy drawn.
    assert_eq!(sim.state().pos_ned, scenario.start_pos_ned());
    assert_eq!(sim.score().segment_start_s, None);
    let r = sim.run_until(0.5, |s| s.time_s() > 100.0);
    assert_eq!(r, RunOutcome::TimedOut { t_s: 10.5 });
}

#[test]
fn run_until_takes_any_timeout() {
    let mut sim = Sim::new(&shipped("default")).unwrap();
    // No limit: runs until the predicate holds.
    let r = sim.run_until(f64::INFINITY, |s| s.steps() >= 5);
    assert_eq!((r, sim.steps()), (RunOutcome::Reached { t_s: sim.time_s() }, 5));
    // A limit too far to count in steps saturates instead of overflowing.
    let r = sim.run_until(1e300, |s| s.steps() >= 8);
    assert_eq!((r, sim.steps()), (RunOutcome::Reached { t_s: sim.time_s() }, 8));
    let t_s = sim.time_s();
    // Zero: the predicate is asked once, nothing is run.
    assert_eq!(sim.run_until(0.0, |_| false), RunOutcome::TimedOut { t_s });
    // NaN or negative: rejected without running or asking the predicate.
    for bad in [f64::NAN, -1.0, f64::NEG_INFINITY] {
        let r = sim.run_until(bad, |_| panic!("predicate asked for timeout {bad}"));
        assert_eq!(r, RunOutcome::InvalidTimeout { t_s }, "{bad}");
        assert!(!r.reached());
    }
    assert_eq!(sim.steps(), 8);
}

#[test]
fn scenario_parameters_reach_the_autopilot() {
    let sim = Sim::new(&shipped("paper")).unwrap();
    assert_eq!(sim.autopilot().params().get("MPC_XY_VEL_MAX"), Some(ParamValue::F32(8.0)));
    let offset = Sim::new(&shipped("offset_start")).unwrap();
    assert_eq!(offset.autopilot().params().get("MIS_TAKEOFF_ALT"), Some(ParamValue::F32(2.3)));
    assert_eq!(offset.state().pos_ned, Vector3::new(0.0, 1.5, 0.0));

    let mut s = shipped("default");
    s.autopilot.insert("NOT_A_PARAM".into(), 1.0);
    let err = Sim::new(&s).unwrap_err().to_string();
    assert!(err.contains("autopilot.NOT_A_PARAM"), "{err}");
    let mut s = shipped("default");
    s.autopilot.insert("COM_OBL_RC_ACT".into(), 1.5);
    assert!(Sim::new(&s).unwrap_err().to_string().contains("integer"));
    let mut s = shipped("default");
    s.autopilot.insert("MPC_XY_VEL_MAX".into(), 1000.0);
    assert!(Sim::new(&s).unwrap_err().to_string().contains("MPC_XY_VEL_MAX"));
}

#[test]
fn offset_start_takes_off_where_it_stands() {
    let mut sim = Sim::new(&shipped("offset_start")).unwrap();
    take_off_into_offboard(&mut sim);
    let p = sim.state().pos_ned;
    assert!((p - Vector3::new(0.0, 1.5, -2.3)).norm() < 0.15, "{p:?}");
    fly_through(&mut sim, 2.0, 0.0);
    assert!(sim.score().passed, "{:#?}", sim.score());
}

#[test]
fn landing_after_the_gate_is_safe_and_a_fall_is_a_crash() {
    let mut sim = Sim::new(&shipped("default")).unwrap();
    take_off_into_offboard(&mut sim);
    fly_through(&mut sim, 2.0, 0.0);
    assert_eq!(sim.command(AutopilotCommand::Land), CommandOutcome::Accepted);
    let r = sim.run_until(30.0, |s| !s.autopilot().status().armed);
    assert!(r.reached(), "did not land and disarm: {:?}", sim.state());
    let s = sim.score();
    assert!(sim.state().on_ground && s.collision.is_none() && s.success, "{s:#?}");

    // Motors cut at 1.5 m: a 5 m/s impact.
    let mut sim = Sim::new(&shipped("default")).unwrap();
    take_off_into_offboard(&mut sim);
    assert_eq!(sim.command(AutopilotCommand::Disarm { force: true }), CommandOutcome::Accepted);
    let r = sim.run_until(5.0, |s| s.state().on_ground);
    assert!(r.reached());
    let c = sim.score().collision.unwrap();
    assert_eq!(c.kind, CollisionKind::Ground);
    assert!(c.speed_m_s > 4.0, "{c:?}");
}

#[test]
fn the_autopilot_sees_the_battery_charge() {
    use crate::autopilot::BatteryWarning;
    let dir = tempfile::tempdir().unwrap();
    let airframe = crate::airframe::BEBOP2_TOML.replace("initial_soc = 1.0", "initial_soc = 0.10");
    assert_ne!(airframe, crate::airframe::BEBOP2_TOML, "the shipped airframe sets initial_soc = 1.0");
    let path = dir.path().join("low.toml");
    std::fs::write(&path, airframe).unwrap();
    let text =
        format!("name = \"low battery\"\nseed = 1\n[vehicle]\nairframe = {:?}\n", path.display().to_string());
    let mut sim = Sim::new(&Scenario::from_toml_str(&text).unwrap()).unwrap();
    sim.run_for(0.01);
    // 10 % is below PX4's BAT_LOW_THR (15 %): the warning reaches the autopilot...
    assert_ne!(sim.autopilot().status().battery_warning, BatteryWarning::None);
    // ... and a full pack gives none.
    let mut full = Sim::new(&shipped("default")).unwrap();
    full.run_for(0.01);
    assert_eq!(full.autopilot().status().battery_warning, BatteryWarning::None);
}
