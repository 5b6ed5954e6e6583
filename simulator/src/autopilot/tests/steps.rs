//! Step responses of the cascade at 1 kHz: position, yaw and a hard velocity step that
//! runs into the tilt and speed limits.

use nalgebra::Vector3;

use super::*;

fn tilt_deg(s: &VehicleState) -> f64 {
    s.att_frd_to_ned.transform_vector(&Vector3::z()).z.clamp(-1.0, 1.0).acos().to_degrees()
}

#[test]
fn lateral_position_step_settles() {
    let mut f = Flight::new();
    f.airborne();
    let start = f.state().pos_ned;
    let goal = start + Vector3::new(0.0, 1.0, 0.0);
    f.offboard(pos_sp(goal.into(), Some(0.0)));
    let t0 = f.t();
    let (mut max_y, mut t90) = (f64::MIN, None);
    while f.t() - t0 < 8.0 {
        f.step();
        let y = f.state().pos_ned.y - start.y;
        max_y = max_y.max(y);
        if t90.is_none() && y >= 0.9 {
            t90 = Some(f.t() - t0);
        }
    }
    let err = (f.state().pos_ned - goal).norm();
    eprintln!(
        "1 m lateral step: 90 % after {:.2} s, overshoot {:.1} %, error after 8 s {err:.4} m",
        t90.unwrap_or(f64::NAN),
        (max_y - 1.0).max(0.0) * 100.0
    );
    assert!(t90.is_some_and(|t| t < 4.0));
    assert!(max_y < 1.15, "overshoot {max_y}");
    assert!(err < 0.02);
}

#[test]
fn yaw_step_settles() {
    let mut f = Flight::new();
    f.airborne();
    let p: [f64; 3] = f.state().pos_ned.into();
    f.offboard(pos_sp(p, Some(std::f64::consts::FRAC_PI_2)));
    let t0 = f.t();
    let mut max_yaw = f64::MIN;
    let mut worst_pos: f64 = 0.0;
    while f.t() - t0 < 6.0 {
        f.step();
        max_yaw = max_yaw.max(control::attitude::yaw_of(&f.state().att_frd_to_ned));
        worst_pos = worst_pos.max((f.state().pos_ned - Vector3::from(p)).norm());
    }
    let yaw = control::attitude::yaw_of(&f.state().att_frd_to_ned);
    eprintln!(
        "90 deg yaw step: overshoot {:.2} deg, final error {:.3} deg, position disturbed by {worst_pos:.3} m",
        (max_yaw - std::f64::consts::FRAC_PI_2).to_degrees(),
        (yaw - std::f64::consts::FRAC_PI_2).to_degrees()
    );
    assert!((yaw - std::f64::consts::FRAC_PI_2).abs() < 0.01);
    assert!(max_yaw - std::f64::consts::FRAC_PI_2 < 0.1);
    assert!(worst_pos < 0.1);
}

#[test]
fn hard_velocity_step_respects_tilt_and_speed_limits() {
    let mut p = ParamTable::px4_defaults();
    p.set("MPC_TILTMAX_AIR", ParamValue::F32(35.0)).unwrap();
    p.set("MPC_XY_VEL_MAX", ParamValue::F32(8.0)).unwrap();
    let mut f = Flight::with_params(p);
    f.airborne();
    let z0 = f.state().pos_ned.z;
    f.offboard(vel_sp([15.0, 0.0, 0.0]));
    let (mut max_tilt, mut max_v, mut max_dz): (f64, f64, f64) = (0.0, 0.0, 0.0);
    let t0 = f.t();
    while f.t() - t0 < 8.0 {
        f.step();
        let s = f.state();
        max_tilt = max_tilt.max(tilt_deg(s));
        max_v = max_v.max(s.vel_ned.xy().norm());
        max_dz = max_dz.max((s.pos_ned.z - z0).abs());
    }
    eprintln!(
        "velocity step to 15 m/s (limit 8, tilt 35 deg): max tilt {max_tilt:.1} deg, max speed {max_v:.2} m/s, altitude change {max_dz:.3} m"
    );
    assert!(max_tilt < 37.0, "tilt {max_tilt}");
    assert!(max_tilt > 33.0, "the tilt limit, not an acceleration limit, bounds the step: {max_tilt}");
    assert!(max_v < 8.2 && max_v > 7.5, "speed {max_v}");
    assert!(max_dz < 0.5, "altitude {max_dz}");
    // Stop hard. The velocity integrator holds the drag compensation of 8 m/s (about
    // 2 m/s²); with PX4's MPC_XY_VEL_I_ACC = 0.4 it unwinds with a time constant of
    // P/I = 4.5 s, so the last few tenths of a m/s take a while.
    f.stream(vel_sp([0.0; 3]));
    let mut worst_tilt: f64 = 0.0;
    for _ in 0..5000 {
        f.step();
        worst_tilt = worst_tilt.max(tilt_deg(f.state()));
    }
    let v5 = f.state().vel_ned.norm();
    f.run(15.0);
    let v20 = f.state().vel_ned.norm();
    eprintln!("stop from 8 m/s: speed {v5:.3} m/s after 5 s, {v20:.4} m/s after 20 s");
    assert!(worst_tilt < 37.0);
    assert!(v5 < 0.4, "{v5}");
    assert!(v20 < 0.05, "{v20}");
    assert!(tilt_deg(f.state()) < 1.0);
}

#[test]
fn offboard_velocity_reaches_12_m_s_with_default_limits() {
    let mut f = Flight::new();
    f.airborne();
    let z0 = f.state().pos_ned.z;
    f.offboard(vel_sp([12.0, 0.0, 0.0]));
    let (mut max_tilt, mut max_dz, mut max_vz): (f64, f64, f64) = (0.0, 0.0, 0.0);
    let t0 = f.t();
    let mut t11 = None;
    while f.t() - t0 < 15.0 {
        f.step();
        max_tilt = max_tilt.max(tilt_deg(f.state()));
        max_dz = max_dz.max((f.state().pos_ned.z - z0).abs());
        max_vz = max_vz.max(f.state().vel_ned.z.abs());
        if t11.is_none() && f.state().vel_ned.x > 11.0 {
            t11 = Some(f.t() - t0);
        }
    }
    let v = f.state().vel_ned.x;
    let int = f.ap.controller.position_integrator().xy().norm();
    eprintln!(
        "offboard 12 m/s, default limits: {v:.2} m/s after 15 s (11 m/s after {:.2} s), max tilt {max_tilt:.1} deg, integrator {int:.2} m/s^2, vertical speed up to {max_vz:.2} m/s, altitude change {max_dz:.2} m",
        t11.unwrap_or(f64::NAN)
    );
    assert!(v > 11.5, "speed {v}");
    assert!(max_tilt < 46.0, "tilt {max_tilt}");
    // A velocity-only setpoint holds the vertical speed, not the altitude.
    assert!(max_vz < 0.5, "vertical speed {max_vz}");
}
