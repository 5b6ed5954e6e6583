//! Land detection in closed loop: slow descents in the air are flown, touchdowns detected.

use super::*;

fn thrust_floor(f: &Flight) -> f64 {
    f.ap.params().f(Param::MPC_THR_MIN) + 0.02
}

#[test]
fn slow_offboard_descents_in_the_air_keep_thrust() {
    let mut f = Flight::new();
    assert_eq!(f.cmd(AutopilotCommand::Arm { force: false }), CommandOutcome::Accepted);
    assert_eq!(f.cmd(AutopilotCommand::Takeoff { altitude_m: Some(6.0) }), CommandOutcome::Accepted);
    f.run_until(30.0, |f| f.status().mode == Px4Mode::AutoLoiter).expect("takeoff finishes");
    f.run(3.0);
    f.offboard(vel_sp([0.0; 3]));
    f.run(1.0);
    // Descent rates just above the commanded-descent threshold (1.1·LNDMC_Z_VEL_MAX =
    // 0.275 m/s) and around the old one (0.315 m/s).
    let mut min_thrust = f64::INFINITY;
    for vz in [0.35, 0.32, 0.40, 0.28] {
        f.stream(vel_sp([0.0, 0.0, vz]));
        let t0 = f.t();
        while f.t() - t0 < 2.0 {
            f.step();
            assert!(!f.ap.land.ground_contact(), "ground contact at {:.2} m, descending at {vz}", f.alt());
            let thrust = f.status().thrust_frac;
            assert!(thrust > thrust_floor(&f), "thrust {thrust} at {:.2} m, descending at {vz}", f.alt());
            min_thrust = min_thrust.min(thrust);
        }
    }
    eprintln!(
        "slow descents 0.28-0.40 m/s from 6 m: lowest thrust {min_thrust:.3}, ended at {:.2} m",
        f.alt()
    );
    assert!(f.alt() > 1.5 && f.status().landed_state == LandedState::InAir);
    assert!((f.state().vel_ned.z - 0.28).abs() < 0.05, "follows the setpoint: {}", f.state().vel_ned.z);
}

/// Descend in offboard at `vz` m/s onto the floor; returns (touchdown to landed, landed to
/// disarmed) in s.
fn offboard_touchdown(vz: f64) -> (f64, f64) {
    let mut f = Flight::new();
    f.airborne();
    f.offboard(vel_sp([0.0, 0.0, vz]));
    f.run_until(20.0, |f| f.state().on_ground).expect("touches down");
    let t_landed = f.run_until(10.0, |f| f.status().landed_state == LandedState::OnGround).expect("landed");
    let t_disarm = f.run_until(10.0, |f| !f.status().armed).expect("disarms");
    (t_landed, t_disarm)
}

#[test]
fn offboard_descent_to_the_floor_is_detected() {
    // From just above the commanded-descent threshold (0.275 m/s) on.
    for vz in [0.3, 0.5, 0.7, 1.0] {
        let (t_landed, t_disarm) = offboard_touchdown(vz);
        eprintln!(
            "offboard descent at {vz} m/s: landed {t_landed:.2} s after touchdown, disarmed {t_disarm:.2} s later"
        );
        // A slow descent winds the thrust down more slowly once the floor stops it (the
        // velocity error that does it is smaller): 3.7 s at 0.3 m/s, under 2 s from 0.7 on.
        let limit_s = if vz >= 0.7 { 2.0 } else { 5.0 };
        assert!(t_landed < limit_s, "{vz}: {t_landed}");
        assert!((1.9..2.2).contains(&t_disarm), "{vz}: COM_DISARM_LAND {t_disarm}");
    }
}

#[test]
fn land_mode_lands_whatever_the_descent_speed_limits() {
    // The descent is clamped by MPC_Z_VEL_MAX_DN / MPC_Z_V_AUTO_DN, or faster than usual
    // (MPC_LAND_SPEED): every legal combination must still end on the floor, disarmed.
    for (name, value) in [
        ("MPC_Z_VEL_MAX_DN", 0.5),
        ("MPC_Z_V_AUTO_DN", 0.5),
        ("MPC_LAND_SPEED", 2.0),
        ("MPC_LAND_SPEED", 0.2),
    ] {
        let mut p = ParamTable::px4_defaults();
        p.set(name, ParamValue::F32(value)).unwrap();
        let mut f = Flight::with_params(p);
        f.airborne();
        assert_eq!(f.cmd(AutopilotCommand::Land), CommandOutcome::Accepted);
        f.run_until(40.0, |f| f.state().on_ground)
            .unwrap_or_else(|| panic!("{name} = {value}: touches down"));
        let t = f.run_until(10.0, |f| !f.status().armed);
        assert!(t.is_some(), "{name} = {value}: landed and disarmed (mode {:?})", f.status().mode);
    }
}
