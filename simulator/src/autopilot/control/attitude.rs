//! Attitude control, as PX4's `AttitudeControl`: thrust vector + yaw → attitude setpoint,
//! then a quaternion-error P controller that turns roll/pitch first and yaw with a lower
//! weight, giving a body-rate setpoint (FRD, rad/s) with yaw-rate feed-forward and limits.

use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3};

/// Gains and limits, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeGains {
    /// Roll, pitch, yaw P gains, 1/s.
    pub p: Vector3<f64>,
    /// Share of the yaw error corrected with the roll/pitch gain (`MC_YAW_WEIGHT`).
    pub yaw_weight: f64,
    /// Body-rate limits, rad/s.
    pub rate_max: Vector3<f64>,
}

/// Heading (rad) of an FRD→NED attitude: the angle of the body x axis from north.
pub fn yaw_of(q: &UnitQuaternion<f64>) -> f64 {
    let x = q.transform_vector(&Vector3::x());
    x.y.atan2(x.x)
}

/// Attitude whose body z axis points along `body_z_ned` (unit, NED) and whose heading is
/// `yaw_rad` (PX4 `bodyzToAttitude`).
pub fn attitude_from_body_z(body_z_ned: &Vector3<f64>, yaw_rad: f64) -> UnitQuaternion<f64> {
    let z = body_z_ned.normalize();
    let y_c = Vector3::new(-yaw_rad.sin(), yaw_rad.cos(), 0.0);
    let mut x = if z.z.abs() > 1e-6 {
        let x = y_c.cross(&z);
        if z.z < 0.0 { -x } else { x }
    } else {
        // Thrust horizontal: keep the nose up.
        Vector3::new(0.0, 0.0, 1.0)
    };
    if x.norm() < 1e-9 {
        x = Vector3::new(yaw_rad.cos(), yaw_rad.sin(), 0.0);
    }
    let x = x.normalize();
    let y = z.cross(&x);
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    UnitQuaternion::from_rotation_matrix(&r)
}

/// Body-rate setpoint (FRD, rad/s) that turns attitude `q` towards `q_sp`, plus a yaw rate
/// feed-forward about the world vertical.
pub fn rate_setpoint(
    q: &UnitQuaternion<f64>,
    q_sp: &UnitQuaternion<f64>,
    yaw_rate_ff_rad_s: f64,
    gains: &AttitudeGains,
) -> Vector3<f64> {
    let e3 = Vector3::z();
    let e_z = q.transform_vector(&e3);
    let e_z_d = q_sp.transform_vector(&e3);
    // Reduced attitude: same heading behaviour as now, thrust axis as desired.
    let qd_red = match UnitQuaternion::rotation_between(&e_z, &e_z_d) {
        Some(r) => r * q,
        None => *q_sp,
    };
    // Mix in the yaw part of the full setpoint with the yaw weight.
    let mut q_mix = (qd_red.inverse() * q_sp).into_inner();
    if q_mix.w < 0.0 {
        q_mix = -q_mix;
    }
    let w = q_mix.w.clamp(-1.0, 1.0);
    let z = q_mix.k.clamp(-1.0, 1.0);
    let yw = gains.yaw_weight.clamp(0.0, 1.0);
    let yaw_part = UnitQuaternion::from_quaternion(Quaternion::new(
        (yw * w.acos()).cos(),
        0.0,
        0.0,
        (yw * z.asin()).sin(),
    ));
    let qd = qd_red * yaw_part;
    let mut qe = (q.inverse() * qd).into_inner();
    if qe.w < 0.0 {
        qe = -qe;
    }
    let eq = 2.0 * qe.vector();
    // Compensate the yaw weight so that MC_YAW_P keeps its meaning.
    let p_yaw = if yw > 1e-4 { gains.p.z / yw } else { 0.0 };
    let mut rate = Vector3::new(gains.p.x * eq.x, gains.p.y * eq.y, p_yaw * eq.z);
    rate += q.inverse_transform_vector(&e3) * yaw_rate_ff_rad_s;
    for i in 0..3 {
        rate[i] = rate[i].clamp(-gains.rate_max[i], gains.rate_max[i]);
    }
    rate
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gains() -> AttitudeGains {
        AttitudeGains { p: Vector3::new(6.5, 6.5, 2.8), yaw_weight: 0.4, rate_max: Vector3::repeat(4.0) }
    }

    #[test]
    fn body_z_and_yaw_round_trip() {
        for yaw in [-3.0, -1.0, 0.0, 0.5, 2.5_f64] {
            let z = Vector3::new(0.2, -0.1, 1.0).normalize();
            let q = attitude_from_body_z(&z, yaw);
            assert!((q.transform_vector(&Vector3::z()) - z).norm() < 1e-9);
            let dyaw = (yaw_of(&q) - yaw).sin().abs();
            assert!(dyaw < 0.05, "yaw {yaw} -> {}", yaw_of(&q));
        }
    }

    #[test]
    fn level_at_setpoint_gives_zero_rate() {
        let q = UnitQuaternion::from_euler_angles(0.0, 0.0, 0.7);
        let r = rate_setpoint(&q, &q, 0.0, &gains());
        assert!(r.norm() < 1e-12);
    }

    #[test]
    fn error_signs_are_right() {
        let q = UnitQuaternion::identity();
        // Want to roll right (positive roll about body x): positive roll rate.
        let sp = UnitQuaternion::from_euler_angles(0.1, 0.0, 0.0);
        let r = rate_setpoint(&q, &sp, 0.0, &gains());
        assert!(r.x > 0.5 && r.y.abs() < 1e-9);
        // Want to yaw right: positive yaw rate, gain MC_YAW_P for small errors.
        let sp = UnitQuaternion::from_euler_angles(0.0, 0.0, 0.1);
        let r = rate_setpoint(&q, &sp, 0.0, &gains());
        assert!((r.z - 0.28).abs() < 0.01, "{r}");
        // Limits apply.
        let sp = UnitQuaternion::from_euler_angles(0.0, 1.5, 0.0);
        let r = rate_setpoint(&q, &sp, 0.0, &gains());
        assert!((r.y - 4.0).abs() < 1e-12);
    }
}
