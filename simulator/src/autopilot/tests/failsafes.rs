//! PX4's offboard-loss failsafe.

use super::*;

/// Fly offboard at 1 m/s east, then stop the stream; returns the time it stopped.
fn lose_offboard(f: &mut Flight) -> f64 {
    f.airborne();
    f.offboard(vel_sp([0.0, 1.0, 0.0]));
    f.run(3.0);
    f.stream = None;
    f.t()
}

/// With COM_OBL_RC_ACT = 4 (land): offboard lost and the landing failsafe acting.
fn landing_after_offboard_loss() -> Flight {
    let mut p = ParamTable::px4_defaults();
    p.set("COM_OBL_RC_ACT", ParamValue::I32(4)).unwrap();
    let mut f = Flight::with_params(p);
    lose_offboard(&mut f);
    f.run(1.5);
    assert_eq!(f.status().mode, Px4Mode::AutoLand);
    assert_eq!(f.status().failsafe, Some(FailsafeAction::Land));
    f
}

#[test]
fn setpoint_loss_switches_to_hold_after_com_of_loss_t_and_keeps_altitude() {
    let mut f = Flight::new();
    let t_stop = lose_offboard(&mut f);
    let last_sp = t_stop - 1.0 / f.stream_hz;
    f.run_until(2.0, |f| f.t() >= last_sp + 0.99);
    assert_eq!(f.status().mode, Px4Mode::Offboard, "not before COM_OF_LOSS_T");
    assert_eq!(f.status().failsafe, None);
    f.run_until(1.0, |f| f.status().mode == Px4Mode::AutoLoiter).expect("Hold");
    assert!(f.t() - last_sp <= 1.01, "at COM_OF_LOSS_T: {}", f.t() - last_sp);
    assert_eq!(f.status().failsafe, Some(FailsafeAction::Hold));
    let alt0 = f.alt();
    let mut worst: f64 = 0.0;
    for _ in 0..10_000 {
        f.step();
        worst = worst.max((f.alt() - alt0).abs());
    }
    eprintln!(
        "failsafe Hold: worst altitude deviation {worst:.4} m over 10 s, speed after {:.4} m/s",
        f.state().vel_ned.norm()
    );
    assert!(worst < 0.1, "altitude kept: {worst}");
    assert!(f.state().vel_ned.norm() < 0.05, "stopped");
    // The failsafe stays until the user picks a mode.
    assert_eq!(f.status().failsafe, Some(FailsafeAction::Hold));
    assert_eq!(f.cmd(AutopilotCommand::SetMode(Px4Mode::AutoLoiter)), CommandOutcome::Accepted);
    assert_eq!(f.status().failsafe, None);
}

#[test]
fn loss_timeout_follows_the_parameter() {
    let mut p = ParamTable::px4_defaults();
    p.set("COM_OF_LOSS_T", ParamValue::F32(3.0)).unwrap();
    let mut f = Flight::with_params(p);
    lose_offboard(&mut f);
    f.run(2.5);
    assert_eq!(f.status().mode, Px4Mode::Offboard);
    f.run(1.0);
    assert_eq!(f.status().mode, Px4Mode::AutoLoiter);
}

#[test]
fn com_obl_rc_act_land_lands_and_disarms() {
    let mut f = landing_after_offboard_loss();
    f.run_until(20.0, |f| !f.status().armed).expect("lands and disarms");
    assert!(f.state().on_ground);
}

#[test]
fn com_obl_rc_act_return_goes_home() {
    let mut p = ParamTable::px4_defaults();
    p.set("COM_OBL_RC_ACT", ParamValue::I32(3)).unwrap();
    p.set("RTL_RETURN_ALT", ParamValue::F32(4.0)).unwrap();
    let mut f = Flight::with_params(p);
    lose_offboard(&mut f);
    f.run(1.5);
    assert_eq!(f.status().mode, Px4Mode::AutoRtl);
    assert_eq!(f.status().failsafe, Some(FailsafeAction::Rtl));
    f.run_until(60.0, |f| !f.status().armed).expect("returns, lands and disarms");
    assert!(f.state().pos_ned.xy().norm() < 0.5);
}

#[test]
fn offboard_can_resume_after_the_failsafe() {
    let mut f = Flight::new();
    lose_offboard(&mut f);
    f.run(1.5);
    assert_eq!(f.status().mode, Px4Mode::AutoLoiter);
    // Stale stream: refused; fresh stream: accepted and failsafe cleared.
    assert!(matches!(
        f.cmd(AutopilotCommand::SetMode(Px4Mode::Offboard)),
        CommandOutcome::TemporarilyRejected(_)
    ));
    f.offboard(vel_sp([1.0, 0.0, 0.0]));
    assert_eq!(f.status().failsafe, None);
    f.run(3.0);
    assert!((f.state().vel_ned.x - 1.0).abs() < 0.05);
}

#[test]
fn the_most_severe_failsafe_wins() {
    let mut p = ParamTable::px4_defaults();
    p.set("COM_LOW_BAT_ACT", ParamValue::I32(2)).unwrap();
    let mut f = Flight::with_params(p);
    f.ap.set_battery_remaining(0.10);
    lose_offboard(&mut f);
    assert_eq!(f.status().failsafe, Some(FailsafeAction::Warn), "low battery only warns");
    assert_eq!(f.status().mode, Px4Mode::Offboard);
    f.run(1.5);
    assert_eq!(f.status().failsafe, Some(FailsafeAction::Hold), "offboard loss: Hold over Warn");
    let z = f.alt();
    f.ap.set_battery_remaining(0.06);
    f.run(0.1);
    assert_eq!(f.status().failsafe, Some(FailsafeAction::Land), "critical battery: Land over Hold");
    assert_eq!(f.status().mode, Px4Mode::AutoLand);
    f.run(1.0);
    assert!(f.alt() < z - 0.3, "descending");
    f.run_until(20.0, |f| !f.status().armed).expect("lands and disarms");
    // A critical battery also blocks arming.
    f.step();
    assert_eq!(f.status().prearm_failure, Some(PrearmFailure::BatteryLow));
    assert!(matches!(f.cmd(AutopilotCommand::Arm { force: false }), CommandOutcome::TemporarilyRejected(_)));
}

#[test]
fn both_at_once_the_more_severe_applies() {
    // Offboard loss and a critical battery (Return) become active in the same step; the
    // loss is milder (Hold) in one case and more severe (Land) in the other.
    for (obl_act, want, want_mode) in
        [(0, FailsafeAction::Rtl, Px4Mode::AutoRtl), (4, FailsafeAction::Land, Px4Mode::AutoLand)]
    {
        let mut p = ParamTable::px4_defaults();
        p.set("COM_LOW_BAT_ACT", ParamValue::I32(3)).unwrap();
        p.set("COM_OBL_RC_ACT", ParamValue::I32(obl_act)).unwrap();
        p.set("RTL_RETURN_ALT", ParamValue::F32(4.0)).unwrap();
        let mut f = Flight::with_params(p);
        lose_offboard(&mut f);
        let loss_t = f.ap.params().f(Param::COM_OF_LOSS_T);
        while !f.ap.offboard.lost(f.t(), loss_t) {
            f.step();
        }
        // The next update is the first to see the loss; the battery turns critical with it.
        assert_eq!(f.status().mode, Px4Mode::Offboard);
        assert_eq!(f.status().failsafe, None);
        f.ap.set_battery_remaining(0.06);
        f.step();
        assert_eq!(f.status().failsafe, Some(want), "COM_OBL_RC_ACT {obl_act}");
        assert_eq!(f.status().mode, want_mode, "COM_OBL_RC_ACT {obl_act}");
        assert_eq!(f.status().mav_state(), 5);
        // And it stays so (the milder one does not take over afterwards).
        f.run(1.0);
        assert_eq!(f.status().failsafe, Some(want), "COM_OBL_RC_ACT {obl_act}");
        assert_eq!(f.status().mode, want_mode, "COM_OBL_RC_ACT {obl_act}");
    }
}

#[test]
fn the_user_can_take_over_a_battery_failsafe_until_the_battery_gets_worse() {
    let mut p = ParamTable::px4_defaults();
    p.set("COM_LOW_BAT_ACT", ParamValue::I32(3)).unwrap();
    p.set("RTL_RETURN_ALT", ParamValue::F32(4.0)).unwrap();
    let mut f = Flight::with_params(p);
    f.airborne();
    f.ap.set_battery_remaining(0.06);
    f.run(0.1);
    assert_eq!(f.status().mode, Px4Mode::AutoRtl, "critical battery: Return");
    assert_eq!(f.status().failsafe, Some(FailsafeAction::Rtl));
    // The user takes over: the mode sticks while the battery stays critical.
    assert_eq!(f.cmd(AutopilotCommand::SetMode(Px4Mode::AutoLoiter)), CommandOutcome::Accepted);
    let t0 = f.t();
    while f.t() - t0 < 3.0 {
        f.step();
        assert_eq!(f.status().mode, Px4Mode::AutoLoiter, "taken back at {:.3} s", f.t() - t0);
    }
    assert_eq!(f.status().failsafe, Some(FailsafeAction::Warn), "still reported");
    // Emergency level: the failsafe comes back, with its own action.
    f.ap.set_battery_remaining(0.01);
    f.run(0.1);
    assert_eq!(f.status().mode, Px4Mode::AutoLand, "emergency battery: Land");
    assert_eq!(f.status().failsafe, Some(FailsafeAction::Land));
    // Taken over again, it stays taken over (no worse level left).
    assert_eq!(f.cmd(AutopilotCommand::SetMode(Px4Mode::AutoLoiter)), CommandOutcome::Accepted);
    f.run(2.0);
    assert_eq!(f.status().mode, Px4Mode::AutoLoiter);
    // A new flight starts afresh: arming again in the air re-arms the battery failsafe.
    assert_eq!(f.cmd(AutopilotCommand::Disarm { force: true }), CommandOutcome::Accepted);
    assert_eq!(f.cmd(AutopilotCommand::Arm { force: true }), CommandOutcome::Accepted);
    f.run(0.1);
    assert_eq!(f.status().mode, Px4Mode::AutoLand);
    assert_eq!(f.status().failsafe, Some(FailsafeAction::Land));
}

#[test]
fn a_battery_return_does_not_interrupt_a_landing() {
    let mut p = ParamTable::px4_defaults();
    p.set("COM_LOW_BAT_ACT", ParamValue::I32(3)).unwrap();
    let mut f = Flight::with_params(p);
    f.airborne();
    assert_eq!(f.cmd(AutopilotCommand::Land), CommandOutcome::Accepted);
    f.run(0.5);
    let alt = f.alt();
    // Critical battery while landing: Return is the action, but the landing goes on.
    f.ap.set_battery_remaining(0.06);
    let t0 = f.t();
    while f.status().armed && f.t() - t0 < 20.0 {
        f.step();
        if f.status().armed {
            assert_eq!(f.status().mode, Px4Mode::AutoLand, "at {:.3} s", f.t() - t0);
        }
        assert!(f.alt() <= alt + 0.05, "climbed to {} m from {alt} m", f.alt());
    }
    assert!(!f.status().armed, "landed and disarmed");
    assert_eq!(f.status().failsafe, Some(FailsafeAction::Warn), "the battery is still reported");
}

#[test]
fn a_mode_switch_after_offboard_loss_is_kept() {
    let mut f = landing_after_offboard_loss();
    assert_eq!(f.cmd(AutopilotCommand::SetMode(Px4Mode::AutoLoiter)), CommandOutcome::Accepted);
    let z = f.alt();
    f.run(3.0);
    assert_eq!(f.status().mode, Px4Mode::AutoLoiter);
    assert_eq!(f.status().failsafe, None);
    assert!((f.alt() - z).abs() < 0.3, "holds: {} -> {}", z, f.alt());
}

#[test]
fn flight_termination_is_latched() {
    let mut p = ParamTable::px4_defaults();
    p.set("COM_OBL_RC_ACT", ParamValue::I32(6)).unwrap();
    let mut f = Flight::with_params(p);
    lose_offboard(&mut f);
    f.run(1.5);
    assert!(!f.status().armed);
    assert_eq!(f.status().failsafe, Some(FailsafeAction::Terminate));
    assert_eq!(f.status().mav_state(), 7, "MAV_STATE_FLIGHT_TERMINATION");
    for cmd in [
        AutopilotCommand::Arm { force: true },
        AutopilotCommand::Arm { force: false },
        AutopilotCommand::SetMode(Px4Mode::AutoLoiter),
        AutopilotCommand::Takeoff { altitude_m: None },
        AutopilotCommand::Land,
    ] {
        assert!(matches!(f.cmd(cmd), CommandOutcome::Denied(_)), "{cmd:?}");
    }
    f.stream(vel_sp([0.0; 3]));
    f.run(5.0);
    assert!(matches!(f.cmd(AutopilotCommand::SetMode(Px4Mode::Offboard)), CommandOutcome::Denied(_)));
    let s = f.status();
    assert!(!s.armed && !s.prearm_ok);
    assert_eq!(s.prearm_failure, Some(PrearmFailure::FlightTerminated));
    assert_eq!((s.failsafe, s.mav_state()), (Some(FailsafeAction::Terminate), 7));
    assert!(f.state().on_ground && f.state().rotor_speed_rad_s.iter().all(|w| *w < 1.0), "motors off");
    assert_eq!(f.cmd(AutopilotCommand::Disarm { force: false }), CommandOutcome::Accepted);
    // DO_FLIGHTTERMINATION 0 clears it, as PX4: the vehicle may fly again.
    let clear = AutopilotCommand::FlightTermination { terminate: false };
    assert_eq!(f.cmd(clear), CommandOutcome::Accepted);
    f.run(0.1);
    let s = f.status();
    assert_eq!((s.failsafe, s.mav_state(), s.prearm_failure), (None, 3, None), "standby: {s:?}");
    assert_eq!(f.cmd(AutopilotCommand::SetMode(Px4Mode::AutoLoiter)), CommandOutcome::Accepted);
    assert_eq!(f.cmd(AutopilotCommand::Arm { force: false }), CommandOutcome::Accepted);
}

#[test]
fn flight_termination_can_be_commanded_in_the_air() {
    let mut f = Flight::new();
    f.airborne();
    assert_eq!(f.cmd(AutopilotCommand::FlightTermination { terminate: true }), CommandOutcome::Accepted);
    assert!(!f.status().armed);
    assert_eq!((f.status().failsafe, f.status().mav_state()), (Some(FailsafeAction::Terminate), 7));
    assert!(matches!(f.cmd(AutopilotCommand::Arm { force: true }), CommandOutcome::Denied(_)));
    f.run_until(10.0, |f| f.state().on_ground).expect("falls");
}
