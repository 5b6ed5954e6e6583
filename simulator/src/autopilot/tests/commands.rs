//! Command answers and mode rules.

use nalgebra::UnitQuaternion;

use super::*;

#[test]
fn arming_is_refused_when_prearm_fails_and_forced_arming_is_not() {
    let mut f = Flight::new();
    f.step();
    assert!(f.status().prearm_ok);
    assert_eq!(f.status().prearm_reason(), None);
    // A vehicle lying on its side.
    let mut s = VehicleState::at_rest(Vector3::zeros());
    s.att_frd_to_ned = UnitQuaternion::from_euler_angles(1.2, 0.0, 0.0);
    f.veh.reset_to(s);
    f.step();
    let st = f.status();
    assert!(!st.prearm_ok);
    assert_eq!(st.prearm_failure, Some(PrearmFailure::NotLevel));
    match f.cmd(AutopilotCommand::Arm { force: false }) {
        CommandOutcome::TemporarilyRejected(why) => assert!(why.contains("not level"), "{why}"),
        other => panic!("{other:?}"),
    }
    assert!(!f.status().armed);
    assert_eq!(f.cmd(AutopilotCommand::Arm { force: true }), CommandOutcome::Accepted);
    assert!(f.status().armed);
}

#[test]
fn arming_in_land_mode_is_refused() {
    let mut f = Flight::new();
    assert_eq!(f.cmd(AutopilotCommand::Land), CommandOutcome::Accepted);
    f.step();
    assert!(!f.status().prearm_ok);
    assert!(matches!(f.cmd(AutopilotCommand::Arm { force: false }), CommandOutcome::TemporarilyRejected(_)));
    assert_eq!(f.cmd(AutopilotCommand::SetMode(Px4Mode::AutoLoiter)), CommandOutcome::Accepted);
    f.step();
    assert_eq!(f.cmd(AutopilotCommand::Arm { force: false }), CommandOutcome::Accepted);
}

#[test]
fn offboard_needs_a_stream_of_more_than_a_second() {
    let mut f = Flight::new();
    let off = AutopilotCommand::SetMode(Px4Mode::Offboard);
    assert!(matches!(f.cmd(off), CommandOutcome::TemporarilyRejected(_)));
    f.stream(vel_sp([0.0; 3]));
    f.run(0.5);
    assert!(matches!(f.cmd(off), CommandOutcome::TemporarilyRejected(_)), "0.5 s is not enough");
    f.run(0.6);
    assert_eq!(f.cmd(off), CommandOutcome::Accepted);
    assert_eq!(f.status().mode, Px4Mode::Offboard);
    // A 1 Hz stream never qualifies.
    let mut g = Flight::new();
    g.stream_hz = 1.0;
    g.stream(vel_sp([0.0; 3]));
    g.run(5.0);
    assert!(matches!(g.cmd(off), CommandOutcome::TemporarilyRejected(_)));
}

#[test]
fn manual_position_and_mission_modes_are_refused() {
    let mut f = Flight::new();
    for m in [
        Px4Mode::Posctl,
        Px4Mode::Manual,
        Px4Mode::Stabilized,
        Px4Mode::Acro,
        Px4Mode::Altctl,
        Px4Mode::AutoMission,
        Px4Mode::AutoReady,
    ] {
        assert!(matches!(f.cmd(AutopilotCommand::SetMode(m)), CommandOutcome::TemporarilyRejected(_)), "{m}");
        assert_eq!(f.status().mode, Px4Mode::AutoLoiter);
    }
    // In the air as well: Position mode needs manual control input, which there is none of.
    f.airborne();
    assert!(matches!(
        f.cmd(AutopilotCommand::SetMode(Px4Mode::Posctl)),
        CommandOutcome::TemporarilyRejected(_)
    ));
    assert_eq!(f.status().mode, Px4Mode::AutoLoiter);
}

#[test]
fn disarm_in_the_air_needs_force() {
    let mut f = Flight::new();
    f.airborne();
    assert!(matches!(
        f.cmd(AutopilotCommand::Disarm { force: false }),
        CommandOutcome::TemporarilyRejected(_)
    ));
    assert!(f.status().armed);
    assert_eq!(f.cmd(AutopilotCommand::Disarm { force: true }), CommandOutcome::Accepted);
    assert!(!f.status().armed);
    f.run(0.2);
    assert!(f.state().vel_ned.z > 0.5, "falls with motors off");
    // Disarming a disarmed vehicle is fine, as is arming an armed one.
    assert_eq!(f.cmd(AutopilotCommand::Disarm { force: false }), CommandOutcome::Accepted);
}

#[test]
fn forced_rearm_in_the_air_keeps_home() {
    let mut f = Flight::new();
    f.airborne();
    let home = f.ap.home_ned();
    assert_eq!(f.cmd(AutopilotCommand::Disarm { force: true }), CommandOutcome::Accepted);
    f.run(0.05);
    assert_eq!(f.status().landed_state, LandedState::OnGround, "disarmed counts as landed");
    assert_eq!(f.cmd(AutopilotCommand::Arm { force: true }), CommandOutcome::Accepted);
    assert_eq!(f.ap.home_ned(), home, "home stays where the flight started");
    f.run(3.0);
    assert!(f.status().armed && f.alt() > 2.0, "flies on: {} m", f.alt());
    // Landing and arming again on the ground does set home there.
    f.ap.home_ned = Vector3::new(5.0, 5.0, 0.0);
    assert_eq!(f.cmd(AutopilotCommand::Land), CommandOutcome::Accepted);
    f.run_until(30.0, |f| !f.status().armed).expect("lands and disarms");
    f.step();
    assert_eq!(f.cmd(AutopilotCommand::Arm { force: false }), CommandOutcome::Accepted);
    assert!((f.ap.home_ned() - f.state().pos_ned).norm() < 1e-9);
}

#[test]
fn arming_on_the_ground_after_a_disarm_in_the_air_sets_home_there() {
    let mut f = Flight::new();
    f.airborne();
    f.ap.home_ned = Vector3::new(5.0, 5.0, 0.0);
    // Disarmed in the air: it falls, lands and lies still on the floor.
    assert_eq!(f.cmd(AutopilotCommand::Disarm { force: true }), CommandOutcome::Accepted);
    f.run(3.0);
    assert!(f.alt() < 0.05 && f.state().vel_ned.norm() < 0.01, "on the floor: {:?}", f.state());
    // (Forced: the check here is home, not whether the fall left it level.)
    assert_eq!(f.cmd(AutopilotCommand::Arm { force: true }), CommandOutcome::Accepted);
    assert!(
        (f.ap.home_ned() - f.state().pos_ned).norm() < 1e-9,
        "home {} at {}",
        f.ap.home_ned(),
        f.state().pos_ned
    );
}

#[test]
fn infinite_takeoff_altitude_is_denied() {
    let mut f = Flight::new();
    assert!(matches!(
        f.cmd(AutopilotCommand::Takeoff { altitude_m: Some(f64::INFINITY) }),
        CommandOutcome::Denied(_)
    ));
    assert_eq!(f.status().mode, Px4Mode::AutoLoiter);
}

#[test]
fn auto_disarm_if_no_takeoff_within_com_disarm_prflt() {
    let mut f = Flight::new();
    assert_eq!(f.cmd(AutopilotCommand::Arm { force: false }), CommandOutcome::Accepted);
    f.run(9.5);
    assert!(f.status().armed, "still armed before COM_DISARM_PRFLT");
    assert_eq!(f.status().landed_state, LandedState::OnGround);
    assert!(f.state().rotor_speed_rad_s.iter().all(|w| *w > 10.0), "idling");
    assert!(f.state().on_ground, "Hold on the ground does not take off");
    f.run(0.6);
    assert!(!f.status().armed, "disarmed after COM_DISARM_PRFLT");
    // Disabled with a non-positive value.
    let mut p = ParamTable::px4_defaults();
    p.set("COM_DISARM_PRFLT", ParamValue::F32(-1.0)).unwrap();
    let mut g = Flight::with_params(p);
    g.cmd(AutopilotCommand::Arm { force: false });
    g.run(15.0);
    assert!(g.status().armed);
}

#[test]
fn takeoff_armed_later_climbs_on_arming() {
    let mut f = Flight::new();
    assert_eq!(f.cmd(AutopilotCommand::Takeoff { altitude_m: Some(4.0) }), CommandOutcome::Accepted);
    f.run(1.0);
    assert!(f.state().on_ground, "no climb while disarmed");
    assert_eq!(f.cmd(AutopilotCommand::Arm { force: false }), CommandOutcome::Accepted);
    f.run_until(20.0, |f| f.status().mode == Px4Mode::AutoLoiter).expect("takeoff completes");
    f.run(5.0);
    assert!((f.alt() - 4.0).abs() < 0.05, "alt {}", f.alt());
}

#[test]
fn bad_setpoints_are_counted_and_never_reach_the_motors() {
    let mut f = Flight::new();
    f.airborne();
    f.offboard(vel_sp([0.0; 3]));
    for bad in [
        OffboardSetpoint::default(),
        vel_sp([f64::NAN, 0.0, 0.0]),
        OffboardSetpoint { yaw_rad: Some(f64::NAN), ..pos_sp([0.0, 0.0, -2.0], None) },
    ] {
        f.ap.set_offboard_setpoint(f.t(), bad);
    }
    assert_eq!(f.status().offboard_setpoints_rejected, 3);
    f.run(2.0);
    assert_eq!(f.status().mode, Px4Mode::Offboard);
    assert!(f.state().vel_ned.norm() < 0.1);
    // A NaN state never yields a NaN command.
    let mut s = *f.state();
    s.omega_frd.x = f64::NAN;
    s.vel_ned.y = f64::INFINITY;
    let m = f.ap.update(f.t(), &s, DT);
    assert!(m.0.iter().all(|c| c.is_finite()), "{m:?}");
    assert!(!f.ap.status().prearm_ok);
}
