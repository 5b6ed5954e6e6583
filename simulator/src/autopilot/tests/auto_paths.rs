//! The auto modes' trajectories: takeoff and return are flown at their speeds, smoothly,
//! and stop at their goals.

use super::*;
use modes::RtlPhase;

fn rtl_phase(f: &Flight) -> Option<RtlPhase> {
    match f.ap.task {
        modes::Task::Rtl { phase, .. } => Some(phase),
        _ => None,
    }
}

/// Sum of the four motor commands' changes from `a` to `b`.
fn command_change(a: &MotorCommand, b: &MotorCommand) -> f64 {
    a.0.iter().zip(b.0.iter()).map(|(x, y)| (x - y).abs()).sum()
}

#[test]
fn takeoff_to_10_m_climbs_at_mpc_tko_speed_and_stops_there() {
    let mut f = Flight::new();
    let tko_speed = f.ap.params().f(Param::MPC_TKO_SPEED);
    assert_eq!(f.cmd(AutopilotCommand::Arm { force: false }), CommandOutcome::Accepted);
    assert_eq!(f.cmd(AutopilotCommand::Takeoff { altitude_m: Some(10.0) }), CommandOutcome::Accepted);
    let (mut max_climb, mut max_alt): (f64, f64) = (0.0, 0.0);
    let t0 = f.t();
    while f.t() - t0 < 20.0 {
        f.step();
        max_climb = max_climb.max(-f.state().vel_ned.z);
        max_alt = max_alt.max(f.alt());
    }
    eprintln!(
        "takeoff to 10 m: peak climb {max_climb:.3} m/s (MPC_TKO_SPEED {tko_speed}), overshoot {:.3} m, at {:.3} m after 20 s",
        max_alt - 10.0,
        f.alt()
    );
    assert_eq!(f.status().mode, Px4Mode::AutoLoiter);
    assert!(max_climb <= 1.05 * tko_speed, "climb {max_climb}");
    assert!(max_climb > 0.95 * tko_speed, "climb {max_climb}");
    assert!(max_alt - 10.0 < 0.15, "overshoot {}", max_alt - 10.0);
    assert!((f.alt() - 10.0).abs() < 0.05, "alt {}", f.alt());
}

#[test]
fn return_leg_is_smooth_reaches_cruise_speed_and_stops_at_home() {
    let mut p = ParamTable::px4_defaults();
    p.set("RTL_RETURN_ALT", ParamValue::F32(5.0)).unwrap();
    p.set("RTL_LAND_DELAY", ParamValue::F32(5.0)).unwrap();
    let mut f = Flight::with_params(p);
    let cruise = f.ap.params().f(Param::MPC_XY_CRUISE);
    f.airborne();
    f.offboard(pos_sp([20.0, 0.0, -5.0], None));
    f.run(15.0);
    assert_eq!(f.cmd(AutopilotCommand::ReturnToLaunch), CommandOutcome::Accepted);
    f.run_until(10.0, |f| rtl_phase(f) == Some(RtlPhase::Return)).expect("return leg");
    // The return leg, the stop above home and the wait there, up to the landing.
    let (mut variation, mut max_change, mut max_speed, mut overshoot): (f64, f64, f64, f64) =
        (0.0, 0.0, 0.0, 0.0);
    let mut prev = f.last_cmd;
    let t0 = f.t();
    loop {
        assert!(f.t() - t0 < 30.0, "lands in the end");
        f.step();
        if rtl_phase(&f) == Some(RtlPhase::Land) {
            break;
        }
        let change = command_change(&f.last_cmd, &prev);
        prev = f.last_cmd;
        variation += change;
        max_change = max_change.max(change);
        max_speed = max_speed.max(f.state().vel_ned.xy().norm());
        // Home is at the origin; the return is flown towards -x.
        overshoot = overshoot.max(-f.state().pos_ned.x);
    }
    let rate = variation / (f.t() - t0);
    eprintln!(
        "return leg 20 m: peak speed {max_speed:.2} m/s (cruise {cruise}), overshoot {overshoot:.3} m, motor command variation {rate:.3} /s, largest step {max_change:.4}, {:.1} s to the landing",
        f.t() - t0
    );
    assert!(max_speed > 0.95 * cruise && max_speed < 1.05 * cruise, "speed {max_speed}");
    assert!(overshoot < 0.3, "overshoot {overshoot}");
    assert!(rate < 0.5, "motor command variation {rate} /s");
    assert!(max_change < 0.01, "motor command step {max_change}");
    assert!(f.state().pos_ned.xy().norm() < 0.1, "above home: {}", f.state().pos_ned);
}
