//! Closed-loop flights with the real vehicle physics.

use super::*;

#[test]
fn takeoff_reaches_mis_takeoff_alt_and_holds() {
    let mut f = Flight::new();
    assert_eq!(f.status().landed_state, LandedState::OnGround);
    assert_eq!(f.cmd(AutopilotCommand::Arm { force: false }), CommandOutcome::Accepted);
    assert_eq!(f.cmd(AutopilotCommand::Takeoff { altitude_m: Some(f64::NAN) }), CommandOutcome::Accepted);
    assert_eq!(f.status().mode, Px4Mode::AutoTakeoff);
    let saw_takeoff = f.run_until(3.0, |f| f.status().landed_state == LandedState::Takeoff);
    assert!(saw_takeoff.is_some(), "reports TAKEOFF while climbing");
    let t_reach = f.run_until(15.0, |f| f.alt() >= 2.45).expect("reaches 2.45 m");
    let mut max_alt: f64 = 0.0;
    let t0 = f.t();
    while f.t() - t0 < 6.0 {
        f.step();
        max_alt = max_alt.max(f.alt());
    }
    assert_eq!(f.status().mode, Px4Mode::AutoLoiter, "switches to Hold");
    assert_eq!(f.status().landed_state, LandedState::InAir);
    // Hold: altitude and position kept.
    let mut worst: f64 = 0.0;
    for _ in 0..10_000 {
        f.step();
        let s = f.state();
        worst = worst.max((f.alt() - 2.5).abs()).max(s.pos_ned.xy().norm());
    }
    eprintln!(
        "takeoff: 2.45 m after {t_reach:.2} s (from the command, incl. 1 s spool-up), overshoot {:.3} m, hold error {worst:.4} m",
        max_alt - 2.5
    );
    assert!(max_alt - 2.5 < 0.15, "overshoot {max_alt}");
    assert!(worst < 0.05, "hold error {worst}");
}

#[test]
fn offboard_velocity_is_tracked() {
    let mut f = Flight::new();
    f.airborne();
    let z0 = f.state().pos_ned.z;
    f.offboard(vel_sp([2.0, 0.0, 0.0]));
    assert_eq!(f.status().mode, Px4Mode::Offboard);
    let t90 = f.run_until(5.0, |f| f.state().vel_ned.x > 1.8).expect("accelerates");
    f.run(3.0);
    let mut err: f64 = 0.0;
    let mut dz: f64 = 0.0;
    for _ in 0..2000 {
        f.step();
        err = err.max((f.state().vel_ned - Vector3::new(2.0, 0.0, 0.0)).norm());
        dz = dz.max((f.state().pos_ned.z - z0).abs());
    }
    eprintln!(
        "offboard velocity 2 m/s: 90 % after {t90:.2} s, steady-state error {err:.4} m/s, altitude drift {dz:.3} m"
    );
    assert!(err < 0.05, "velocity error {err}");
    assert!(dz < 0.3, "altitude drift {dz}");
    // Climb and sideways, then a yaw rate.
    f.stream(OffboardSetpoint { yaw_rate_rad_s: Some(0.5), ..vel_sp([0.0, -1.0, -0.5]) });
    f.run(4.0);
    let v = f.state().vel_ned;
    assert!((v - Vector3::new(0.0, -1.0, -0.5)).norm() < 0.05, "{v}");
    let y0 = control::attitude::yaw_of(&f.state().att_frd_to_ned);
    f.run(1.0);
    let y1 = control::attitude::yaw_of(&f.state().att_frd_to_ned);
    assert!((modes::wrap_pi(y1 - y0) - 0.5).abs() < 0.05, "yaw rate {}", y1 - y0);
}

#[test]
fn offboard_position_is_reached_with_yaw() {
    let mut f = Flight::new();
    f.airborne();
    let goal = Vector3::new(3.0, -2.0, -4.0);
    f.offboard(pos_sp([3.0, -2.0, -4.0], Some(1.0)));
    let t_in = f.run_until(15.0, |f| (f.state().pos_ned - goal).norm() < 0.1).expect("reaches the point");
    f.run(3.0);
    let e = (f.state().pos_ned - goal).norm();
    let yaw = control::attitude::yaw_of(&f.state().att_frd_to_ned);
    eprintln!(
        "offboard position 4.1 m away: within 0.1 m after {t_in:.2} s, final error {e:.4} m, yaw error {:.4} rad",
        yaw - 1.0
    );
    assert!(e < 0.03, "{e}");
    assert!((yaw - 1.0).abs() < 0.02, "yaw {yaw}");
    // Position with velocity and acceleration feed-forward: a circle.
    let (r, w) = (1.5_f64, 1.0_f64);
    let mut worst: f64 = 0.0;
    let t0 = f.t();
    for k in 0..12_000 {
        let tt = f.t() - t0;
        let c = Vector3::new(3.0, -2.0, -4.0);
        let p = c + Vector3::new(r * (w * tt).cos() - r, r * (w * tt).sin(), 0.0);
        let v = Vector3::new(-r * w * (w * tt).sin(), r * w * (w * tt).cos(), 0.0);
        let a = Vector3::new(-r * w * w * (w * tt).cos(), -r * w * w * (w * tt).sin(), 0.0);
        if k % 20 == 0 {
            let sp = OffboardSetpoint {
                pos_ned: Some(p),
                vel_ned: Some(v),
                accel_ned: Some(a),
                yaw_rad: Some(1.0),
                yaw_rate_rad_s: None,
                attitude: None,
            };
            f.ap.set_offboard_setpoint(f.t(), sp);
            f.stream = None;
        }
        f.step();
        if tt > 4.0 {
            worst = worst.max((f.state().pos_ned - p).norm());
        }
    }
    eprintln!("circle r 1.5 m at 1.5 m/s with feed-forward: worst tracking error {worst:.3} m");
    assert!(worst < 0.4, "{worst}");
}

#[test]
fn land_touches_down_and_disarms() {
    let mut f = Flight::new();
    f.airborne();
    assert_eq!(f.cmd(AutopilotCommand::Land), CommandOutcome::Accepted);
    f.run(0.5);
    assert_eq!(f.status().landed_state, LandedState::Landing);
    let t_touch = f.run_until(15.0, |f| f.state().on_ground).expect("touches down");
    let v_touch = f.state().vel_ned.z;
    let t_landed =
        f.run_until(5.0, |f| f.status().landed_state == LandedState::OnGround).expect("land detected");
    assert!(f.status().armed, "not disarmed before COM_DISARM_LAND");
    let t_disarm = f.run_until(5.0, |f| !f.status().armed).expect("disarms");
    eprintln!(
        "land from 2.5 m: touchdown after {t_touch:.2} s, detected {t_landed:.2} s later, disarmed {t_disarm:.2} s after that"
    );
    assert!((1.9..2.2).contains(&t_disarm), "COM_DISARM_LAND: {t_disarm}");
    assert!(t_landed < 2.0);
    assert!(v_touch < 1.0);
    assert_eq!(f.status().mode, Px4Mode::AutoLoiter, "ready for the next flight");
    f.run(1.0);
    assert!(f.veh.state().rotor_speed_rad_s.iter().all(|w| *w < 1.0), "motors off");
    // And it can fly again.
    f.airborne();
    assert!((f.alt() - 2.5).abs() < 0.1);
}

#[test]
fn offboard_arm_on_the_ground_takes_off_on_a_climb_setpoint() {
    let mut f = Flight::new();
    f.stream(vel_sp([0.0, 0.0, -1.0]));
    f.run(1.2);
    assert_eq!(f.cmd(AutopilotCommand::SetMode(Px4Mode::Offboard)), CommandOutcome::Accepted);
    assert_eq!(f.cmd(AutopilotCommand::Arm { force: false }), CommandOutcome::Accepted);
    f.run(6.0);
    assert!(!f.status().armed || f.alt() > 2.0, "alt {}", f.alt());
    assert!((f.state().vel_ned.z + 1.0).abs() < 0.05);
}

#[test]
fn return_to_launch_climbs_returns_and_lands() {
    let mut p = ParamTable::px4_defaults();
    p.set("RTL_RETURN_ALT", ParamValue::F32(5.0)).unwrap();
    p.set("RTL_DESCEND_ALT", ParamValue::F32(3.0)).unwrap();
    let mut f = Flight::with_params(p);
    f.airborne();
    f.offboard(pos_sp([6.0, 4.0, -3.0], None));
    f.run(10.0);
    assert_eq!(f.cmd(AutopilotCommand::ReturnToLaunch), CommandOutcome::Accepted);
    let landing = |f: &Flight| matches!(f.ap.task, modes::Task::Rtl { phase: modes::RtlPhase::Land, .. });
    let mut max_alt: f64 = 0.0;
    let t0 = f.t();
    while !landing(&f) {
        assert!(f.t() - t0 < 60.0, "starts landing");
        f.step();
        max_alt = max_alt.max(f.alt());
    }
    // Where the landing starts: above home, at RTL_DESCEND_ALT, (nearly) at rest.
    let (alt_land, s_land) = (f.alt(), *f.state());
    eprintln!(
        "return: peak {max_alt:.2} m (RTL_RETURN_ALT 5), landing starts at {alt_land:.2} m (RTL_DESCEND_ALT 3), {:.2} m from home, {:.2} m/s",
        s_land.pos_ned.xy().norm(),
        s_land.vel_ned.norm()
    );
    assert!((max_alt - 5.0).abs() < 0.3, "peak altitude {max_alt}");
    assert!((alt_land - 3.0).abs() < 0.3, "landing starts at {alt_land}");
    assert!(s_land.vel_ned.norm() < 0.3 && s_land.pos_ned.xy().norm() < 0.5, "hovers above home: {s_land:?}");
    let t = f.run_until(60.0, |f| !f.status().armed);
    assert!(t.is_some(), "lands and disarms");
    let s = f.state();
    assert!(s.pos_ned.xy().norm() < 0.5, "lands at home: {}", s.pos_ned);
    assert!(s.on_ground);
}

#[test]
fn rtl_reaches_return_altitude_first() {
    let mut p = ParamTable::px4_defaults();
    p.set("RTL_RETURN_ALT", ParamValue::F32(6.0)).unwrap();
    let mut f = Flight::with_params(p);
    f.airborne();
    f.offboard(pos_sp([8.0, 0.0, -3.0], None));
    f.run(10.0);
    f.cmd(AutopilotCommand::ReturnToLaunch);
    // Climbs over the point before going home.
    f.run_until(10.0, |f| f.alt() > 5.5).expect("climbs");
    assert!(f.state().pos_ned.x > 7.0, "climb first, then return: {}", f.state().pos_ned);
    f.run_until(20.0, |f| f.state().pos_ned.xy().norm() < 1.0).expect("returns");
    assert!((f.alt() - 6.0).abs() < 0.5, "returns at RTL_RETURN_ALT: {}", f.alt());
}

#[test]
fn runtime_param_change_takes_effect() {
    let mut f = Flight::new();
    f.airborne();
    f.offboard(vel_sp([3.0, 0.0, 0.0]));
    f.run(4.0);
    assert!(f.state().vel_ned.x > 2.9);
    f.ap.params_mut().set("MPC_XY_VEL_MAX", ParamValue::F32(1.0)).unwrap();
    f.run(4.0);
    assert!((f.state().vel_ned.x - 1.0).abs() < 0.05, "limited to 1 m/s: {}", f.state().vel_ned.x);
}

#[test]
fn flights_are_deterministic() {
    let fly = || {
        let mut f = Flight::new();
        f.airborne();
        f.offboard(vel_sp([1.0, 1.0, 0.0]));
        f.run(3.0);
        *f.state()
    };
    assert_eq!(fly(), fly());
}

#[test]
fn offboard_velocity_4_m_s_against_drag() {
    let mut f = Flight::new();
    f.airborne();
    f.offboard(vel_sp([4.0, 0.0, 0.0]));
    let t0 = f.t();
    let t95 = f.run_until(10.0, |f| f.state().vel_ned.x > 3.8).expect("reaches 95 %");
    let t99 = f.run_until(20.0, |f| f.state().vel_ned.x > 3.96).map(|t| t + t95);
    f.run_until(30.0, |f| f.t() - t0 >= 10.0);
    let e10 = (f.state().vel_ned.x - 4.0).abs();
    eprintln!(
        "offboard velocity 4 m/s: 95 % after {t95:.2} s, 99 % after {:.2} s, error at 10 s {e10:.3} m/s",
        t99.unwrap_or(f64::NAN)
    );
    assert!(t99.is_some());
    assert!(e10 < 0.05, "{e10}");
    f.stream(vel_sp([0.0; 3]));
    f.run(2.0);
    let v2 = f.state().vel_ned.norm();
    let p2 = f.state().pos_ned;
    f.run(8.0);
    let drift = (f.state().pos_ned - p2).norm();
    eprintln!("stop from 4 m/s: {v2:.3} m/s left after 2 s, then {drift:.3} m of creep over 8 s");
    assert!(v2 < 0.5 && f.state().vel_ned.norm() < 0.1);
}

#[test]
fn offboard_acceleration_only_accelerates() {
    let mut f = Flight::new();
    f.airborne();
    f.offboard(OffboardSetpoint { accel_ned: Some(Vector3::new(0.0, 1.0, 0.0)), ..Default::default() });
    f.run(2.0);
    let v = f.state().vel_ned;
    // 2 s at 1 m/s² less the body drag; no velocity loop holds the other axes.
    assert!(v.y > 1.5 && v.y < 2.05, "{v}");
    assert!(v.x.abs() < 0.2 && v.z.abs() < 0.3, "{v}");
    // Back to a velocity setpoint: stops.
    f.stream(vel_sp([0.0; 3]));
    f.run(4.0);
    assert!(f.state().vel_ned.norm() < 0.15, "{}", f.state().vel_ned);
}

#[test]
fn offboard_height_with_horizontal_velocity_is_flown_axis_by_axis() {
    let mut f = Flight::new();
    f.airborne();
    let nan = f64::NAN;
    f.offboard(OffboardSetpoint {
        pos_ned: Some(Vector3::new(nan, nan, -4.0)),
        vel_ned: Some(Vector3::new(1.0, 0.0, nan)),
        ..Default::default()
    });
    f.run(8.0);
    let s = f.state();
    assert_eq!(f.status().mode, Px4Mode::Offboard);
    assert!((f.alt() - 4.0).abs() < 0.1, "holds the height: {} m", f.alt());
    assert!((s.vel_ned.x - 1.0).abs() < 0.05 && s.vel_ned.y.abs() < 0.05, "flies North: {}", s.vel_ned);
}

/// An offboard attitude target with a thrust.
fn attitude_sp(
    att_frd_to_ned: Option<nalgebra::UnitQuaternion<f64>>,
    rates: [f64; 3],
    thrust_frac: f64,
) -> OffboardSetpoint {
    OffboardSetpoint {
        attitude: Some(control::AttitudeTarget {
            att_frd_to_ned,
            rates_frd: Vector3::from(rates),
            thrust_frac,
        }),
        ..Default::default()
    }
}

#[test]
fn offboard_attitude_and_body_rates_bypass_the_position_loop() {
    let mut f = Flight::new();
    f.airborne();
    let hover = f.ap.controller_mut().hover_thrust_frac();
    // Level at hover thrust: the height stays within a few decimetres for 2 s.
    f.offboard(attitude_sp(Some(nalgebra::UnitQuaternion::identity()), [0.0; 3], hover));
    let z0 = f.alt();
    f.run(2.0);
    assert_eq!(f.status().mode, Px4Mode::Offboard);
    assert!((f.alt() - z0).abs() < 0.3, "height {} from {z0}", f.alt());
    // Nose down 10° with thrust to carry the weight: it accelerates North.
    let pitch = -10f64.to_radians();
    let q = nalgebra::UnitQuaternion::from_euler_angles(0.0, pitch, 0.0);
    f.stream(attitude_sp(Some(q), [0.0; 3], hover / pitch.cos()));
    f.run(3.0);
    let (_, p, _) = f.state().att_frd_to_ned.euler_angles();
    assert!((p - pitch).abs() < 0.02, "pitch {p}");
    assert!(f.state().vel_ned.x > 3.0, "North at {} m/s", f.state().vel_ned.x);
    // Body rates only: 0.5 rad/s of yaw turns the heading.
    f.stream(attitude_sp(None, [0.0, 0.0, 0.5], hover));
    let yaw0 = control::attitude::yaw_of(&f.state().att_frd_to_ned);
    f.run(2.0);
    let turned = modes::wrap_pi(control::attitude::yaw_of(&f.state().att_frd_to_ned) - yaw0);
    assert!((turned - 1.0).abs() < 0.1, "turned {turned} rad in 2 s");
    // Back to a velocity setpoint: the position loop takes over again and stops it.
    // (The velocity loop restarts with its integrator at zero: it is reset while an attitude
    // target is flown. From ~5 m/s it then overshoots to -0.4 m/s and settles in ~10 s; a
    // vehicle that had been flying the velocity loop at 5 m/s, its integrator holding the
    // drag, stops without overshoot.)
    f.stream(vel_sp([0.0, 0.0, 0.0]));
    f.run(10.0);
    assert!(f.state().vel_ned.norm() < 0.15, "{}", f.state().vel_ned);
}
