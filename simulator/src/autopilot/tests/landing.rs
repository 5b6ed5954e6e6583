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
    // Descent rates around the vertical-movement threshold (0.315 m/s by default).
    let mut min_thrust = f64::INFINITY;
    for vz in [0.35, 0.32, 0.40] {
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
        "slow descents 0.32-0.40 m/s from 6 m: lowest thrust {min_thrust:.3}, ended at {:.2} m",
        f.alt()
    );
    assert!(f.alt() > 1.5 && f.status().landed_state == LandedState::InAir);
    assert!((f.state().vel_ned.z - 0.40).abs() < 0.05, "follows the setpoint: {}", f.state().vel_ned.z);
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
    for vz in [0.7, 1.0] {
        let (t_landed, t_disarm) = offboard_touchdown(vz);
        eprintln!(
            "offboard descent at {vz} m/s: landed {t_landed:.2} s after touchdown, disarmed {t_disarm:.2} s later"
        );
        assert!(t_landed < 2.0, "{vz}: {t_landed}");
        assert!((1.9..2.2).contains(&t_disarm), "{vz}: COM_DISARM_LAND {t_disarm}");
    }
}
