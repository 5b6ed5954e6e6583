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

/// Flies offboard at `vel` (NED, m/s) until it settles, then selects `mode`; returns the
/// vehicle's stopping point as the mode plans it (the brake's end), the farthest it got
/// along the entry velocity past it (m), the largest horizontal acceleration on the way
/// (m/s²), where it ended after `settle_s` and the peak altitude change (m).
fn stop_from(
    vel: [f64; 3],
    mode: AutopilotCommand,
    settle_s: f64,
) -> (Vector3<f64>, f64, f64, Vector3<f64>, f64) {
    let mut f = Flight::new();
    f.airborne();
    f.offboard(vel_sp(vel));
    f.run(6.0);
    let v0 = f.state().vel_ned;
    let alt0 = f.alt();
    assert_eq!(f.cmd(mode), CommandOutcome::Accepted);
    f.stream = None;
    let planned = match f.ap.task {
        modes::Task::Hold { point, .. } => point,
        modes::Task::Land { xy, .. } => Vector3::new(xy.x, xy.y, f.state().pos_ned.z),
        modes::Task::Rtl { carrot, .. } => carrot.pos,
        t => panic!("{t:?}"),
    };
    let dir = v0.xy().normalize();
    let (mut farthest, mut max_acc, mut max_dalt) = (f64::NEG_INFINITY, 0.0_f64, 0.0_f64);
    let mut prev_v = v0;
    let t0 = f.t();
    while f.t() - t0 < settle_s && f.status().armed {
        f.step();
        let s = *f.state();
        farthest = farthest.max((s.pos_ned.xy() - planned.xy()).dot(&dir));
        if f.alt() > 0.3 {
            // (Not the touchdown's friction.)
            max_acc = max_acc.max(((s.vel_ned - prev_v) / DT).xy().norm());
        }
        max_dalt = max_dalt.max(f.alt() - alt0);
        prev_v = s.vel_ned;
    }
    eprintln!(
        "{mode:?} from {v0:.2?}: planned stop {planned:.2?}, farthest {farthest:.3} m past it, peak horizontal acceleration {max_acc:.2} m/s², ended at {:.2?}, peak climb {max_dalt:.2} m",
        f.state().pos_ned
    );
    (planned, farthest, max_acc, f.state().pos_ned, max_dalt)
}

// Measured: Hold from 2.0 / 4.9 / 7.7 / 11.1 m/s goes 0.26 / 0.69 / 1.20 / 1.88 m past its
// stopping point (the velocity integrator still holds the drag it compensated at speed) and
// comes back to it, braking at no more than 2.6 / 3.0 / 3.1 / 3.4 m/s²; Land from 9.4 m/s
// touches down 1.55 m past it, braking at 3.3 m/s². When the setpoint jumped to the stopping
// point instead, Hold went 0.55 m past it from 2 m/s and 0.9 m from 5 m/s, braking at up to
// 6.5 m/s² from 11.65 m/s, and Land 1.27 m at 6.1 m/s².

#[test]
fn hold_entered_at_speed_brakes_to_its_stopping_point() {
    let acc_hor = ParamTable::px4_defaults().f(Param::MPC_ACC_HOR);
    for speed in [2.0, 5.0, 12.0] {
        let (planned, farthest, max_acc, end, _) =
            stop_from([speed, 0.0, 0.0], AutopilotCommand::SetMode(Px4Mode::AutoLoiter), 20.0);
        assert!(max_acc < 1.25 * acc_hor, "{speed} m/s: braked at {max_acc} m/s²");
        assert!(farthest < 0.2 * speed, "{speed} m/s: {farthest} m past the stopping point");
        assert!((end - planned).norm() < 0.1, "{speed} m/s: holds {end} for {planned}");
    }
}

#[test]
fn land_and_return_entered_at_speed_brake_first() {
    let acc_hor = ParamTable::px4_defaults().f(Param::MPC_ACC_HOR);
    let (planned, farthest, max_acc, end, _) = stop_from([10.0, 0.0, 0.0], AutopilotCommand::Land, 30.0);
    assert!(max_acc < 1.25 * acc_hor && farthest < 2.0, "land: {farthest} m past, {max_acc} m/s²");
    assert!((end.xy() - planned.xy()).norm() < 2.0, "lands at {end} for {planned}");
    let (_, farthest, max_acc, _, _) = stop_from([10.0, 0.0, 0.0], AutopilotCommand::ReturnToLaunch, 6.0);
    assert!(max_acc < 1.25 * acc_hor && farthest < 2.0, "return: {farthest} m past, {max_acc} m/s²");
}

#[test]
fn hold_entered_while_climbing_stops_the_climb_at_its_stopping_point() {
    let mut f = Flight::new();
    f.airborne();
    f.offboard(vel_sp([0.0, 0.0, -3.0]));
    f.run(4.0);
    assert_eq!(f.cmd(AutopilotCommand::SetMode(Px4Mode::AutoLoiter)), CommandOutcome::Accepted);
    f.stream = None;
    let modes::Task::Hold { point, .. } = f.ap.task else { panic!("{:?}", f.ap.task) };
    let mut peak = f.alt();
    for _ in 0..10_000 {
        f.step();
        peak = peak.max(f.alt());
    }
    eprintln!("hold entered climbing at 3 m/s: peak {:.3} m above the hold point", peak + point.z);
    // Measured 0.16 m; 1.03 m when the hold point was the altitude the climb was at.
    assert!(peak + point.z < 0.25, "climbed {} m past the hold point", peak + point.z);
    assert!((f.state().pos_ned - point).norm() < 0.05, "holds {} for {point}", f.state().pos_ned);
}

#[test]
fn reposition_flies_to_the_point_at_its_speed_and_holds_there() {
    let mut f = Flight::new();
    let here = Vector3::new(f64::NAN, f64::NAN, -5.0);
    let go = |target_ned, speed_m_s| AutopilotCommand::Reposition { target_ned, yaw_rad: None, speed_m_s };
    assert!(matches!(f.cmd(go(here, None)), CommandOutcome::TemporarilyRejected(_)), "on the ground");
    f.airborne();
    let cruise = f.ap.params().f(Param::MPC_XY_CRUISE);
    for (target, speed) in [(Vector3::new(15.0, 2.0, -5.5), None), (Vector3::new(5.0, 2.0, -5.5), Some(2.0))]
    {
        assert_eq!(f.cmd(go(target, speed)), CommandOutcome::Accepted);
        assert_eq!(f.status().mode, Px4Mode::AutoLoiter);
        let mut peak = 0.0_f64;
        for _ in 0..20_000 {
            f.step();
            peak = peak.max(f.state().vel_ned.norm());
        }
        let limit = speed.unwrap_or(cruise);
        eprintln!("reposition to {target}: peak {peak:.2} m/s (limit {limit}), at {:.3}", f.state().pos_ned);
        // (Measured 4.96 and 2.15 m/s: the velocity loop overshoots its capped setpoint a
        // little, as on the return leg.)
        assert!(peak < limit + 0.25 && peak > 0.9 * limit, "peak {peak} for {limit}");
        assert!((f.state().pos_ned - target).norm() < 0.1, "holds {} for {target}", f.state().pos_ned);
    }
    // A heading: the vehicle turns to it.
    let east = AutopilotCommand::Reposition {
        target_ned: f.state().pos_ned,
        yaw_rad: Some(std::f64::consts::FRAC_PI_2),
        speed_m_s: None,
    };
    assert_eq!(f.cmd(east), CommandOutcome::Accepted);
    f.run(5.0);
    let yaw = crate::autopilot::control::attitude::yaw_of(&f.state().att_frd_to_ned);
    assert!((yaw - std::f64::consts::FRAC_PI_2).abs() < 0.05, "yaw {yaw}");
    // Only the height given: the vehicle stays over its point.
    let xy = f.state().pos_ned.xy();
    assert_eq!(f.cmd(go(here, None)), CommandOutcome::Accepted);
    f.run(10.0);
    assert!(
        (f.state().pos_ned.xy() - xy).norm() < 0.1 && (f.alt() - 5.0).abs() < 0.1,
        "{}",
        f.state().pos_ned
    );
}

#[test]
fn a_reposition_while_flying_to_the_last_one_carries_the_speed_on() {
    let mut f = Flight::new();
    f.airborne();
    let cruise = f.ap.params().f(Param::MPC_XY_CRUISE);
    let go = |target_ned| AutopilotCommand::Reposition { target_ned, yaw_rad: None, speed_m_s: None };
    let ahead = |f: &Flight| f.state().pos_ned + Vector3::new(30.0, 0.0, 0.0);
    // Up to cruise speed first, far from braking for the goal.
    let far = f.state().pos_ned + Vector3::new(100.0, 0.0, 0.0);
    assert_eq!(f.cmd(go(far)), CommandOutcome::Accepted);
    f.run(6.0);
    // Following a moving point: a new "go here" every 0.5 s, always 30 m ahead.
    let mut slowest = f64::INFINITY;
    for _ in 0..12 {
        assert_eq!(f.cmd(go(ahead(&f))), CommandOutcome::Accepted);
        for _ in 0..500 {
            f.step();
            slowest = slowest.min(f.state().vel_ned.x);
        }
    }
    assert!(slowest > 0.9 * cruise, "slowed to {slowest} m/s between repositions (cruise {cruise})");
}

#[test]
fn hold_entered_descending_near_the_ground_does_not_aim_below_it() {
    let mut f = Flight::new();
    f.airborne();
    f.offboard(vel_sp([0.0, 0.0, 1.5]));
    f.run_until(10.0, |f| f.alt() < 0.8).expect("descends");
    assert_eq!(f.cmd(AutopilotCommand::SetMode(Px4Mode::AutoLoiter)), CommandOutcome::Accepted);
    f.stream = None;
    let modes::Task::Hold { point, .. } = f.ap.task else { panic!("{:?}", f.ap.task) };
    assert!(-point.z > 0.3, "hold point {point} above the floor");
    let mut lowest = f.alt();
    for _ in 0..5000 {
        f.step();
        lowest = lowest.min(f.alt());
    }
    eprintln!("hold entered at 1.5 m/s down, 0.8 m up: lowest {lowest:.3} m, holds {:.3} m", f.alt());
    assert!(lowest > 0.1 && f.status().armed, "touched down: lowest {lowest} m");
    assert!((f.alt() + point.z).abs() < 0.1, "holds {} m for {}", f.alt(), -point.z);
}
