//! Offboard setpoints and PX4's rules about their stream.
//!
//! An [`OffboardSetpoint`] is what the MAVLink shell makes of one
//! `SET_POSITION_TARGET_LOCAL_NED` after applying its `type_mask` (a field the mask ignores
//! is `None`). [`OffboardStream`] remembers when setpoints arrived and answers PX4's two
//! questions: has a stream been established (switching to OFFBOARD is allowed only after
//! at least [`STREAM_MIN_DURATION_S`] of setpoints at more than 2 Hz), and has it been lost
//! (no setpoint for `COM_OF_LOSS_T`). Turning a setpoint into a controller target is
//! [`OffboardSetpoint::to_trajectory`]; flying it is the controllers' job.

use nalgebra::Vector3;

use super::control::{AttitudeTarget, TrajectorySetpoint};

/// Setpoints must come closer together than this to count as streaming (more than 2 Hz).
pub const STREAM_MAX_GAP_S: f64 = 0.5;
/// How long setpoints must have been streaming before OFFBOARD may be engaged.
pub const STREAM_MIN_DURATION_S: f64 = 1.0;

/// One offboard setpoint in local NED, SI units. `None` fields are ignored, and so are NaN
/// components of a vector (an axis the setpoint does not give, as in PX4's
/// `trajectory_setpoint`).
///
/// Supported combinations (as PX4), per axis: position (+ velocity and/or acceleration
/// feed-forward), velocity (+ acceleration feed-forward), acceleration only; e.g. a height
/// with a horizontal velocity. Every axis needs one of them, and North and East must be
/// given alike (both positions or neither, both velocities or neither). Each with yaw, yaw
/// rate or neither (then the heading is held).
///
/// Or, instead of all of that, an attitude or body-rate target with a thrust
/// (`SET_ATTITUDE_TARGET`), which bypasses the position and velocity loops.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OffboardSetpoint {
    pub pos_ned: Option<Vector3<f64>>,
    pub vel_ned: Option<Vector3<f64>>,
    pub accel_ned: Option<Vector3<f64>>,
    pub yaw_rad: Option<f64>,
    pub yaw_rate_rad_s: Option<f64>,
    pub attitude: Option<AttitudeTarget>,
}

/// Why a setpoint was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SetpointRejection {
    /// Some axis has neither position, velocity nor acceleration.
    NothingToTrack,
    /// North and East are not given alike (one has a position or velocity, the other not).
    SplitHorizontal,
    /// A given component is infinite, or a given yaw or yaw rate is not a number.
    NotFinite,
    /// An attitude target comes with a position, velocity, acceleration or yaw, or its thrust
    /// is outside 0..=1, or its attitude or rates are not finite.
    BadAttitude,
}

/// `v`'s components, NaN where `v` is not given.
fn axes(v: Option<Vector3<f64>>) -> Vector3<f64> {
    v.unwrap_or_else(|| Vector3::repeat(f64::NAN))
}

impl OffboardSetpoint {
    /// Check that the setpoint can be flown.
    pub fn validate(&self) -> Result<(), SetpointRejection> {
        if let Some(att) = &self.attitude {
            let alone = self.pos_ned.is_none()
                && self.vel_ned.is_none()
                && self.accel_ned.is_none()
                && self.yaw_rad.is_none()
                && self.yaw_rate_rad_s.is_none();
            let finite = att.att_frd_to_ned.is_none_or(|q| q.coords.iter().all(|c| c.is_finite()))
                && att.rates_frd.iter().all(|c| c.is_finite());
            return if alone && finite && (0.0..=1.0).contains(&att.thrust_frac) {
                Ok(())
            } else {
                Err(SetpointRejection::BadAttitude)
            };
        }
        let (p, v, a) = (axes(self.pos_ned), axes(self.vel_ned), axes(self.accel_ned));
        let no_inf = |v: Vector3<f64>| v.iter().all(|c| !c.is_infinite());
        let f_ok = |v: Option<f64>| v.is_none_or(f64::is_finite);
        if !(no_inf(p) && no_inf(v) && no_inf(a) && f_ok(self.yaw_rad) && f_ok(self.yaw_rate_rad_s)) {
            return Err(SetpointRejection::NotFinite);
        }
        if (0..3).any(|i| !(p[i].is_finite() || v[i].is_finite() || a[i].is_finite())) {
            return Err(SetpointRejection::NothingToTrack);
        }
        if p.x.is_finite() != p.y.is_finite() || v.x.is_finite() != v.y.is_finite() {
            return Err(SetpointRejection::SplitHorizontal);
        }
        Ok(())
    }

    /// The controller target for this setpoint. `held_yaw_rad` is the heading to keep when
    /// the setpoint gives none (with a yaw rate it is the integrated heading). A yaw rate
    /// given with a yaw is its feed-forward, as in PX4's `trajectory_setpoint`.
    pub fn to_trajectory(&self, held_yaw_rad: f64) -> TrajectorySetpoint {
        let (pos, vel, acc) = (axes(self.pos_ned), axes(self.vel_ned), axes(self.accel_ned));
        // Per axis: a position without a velocity has a zero velocity feed-forward; no
        // acceleration is a zero one.
        let vel = Vector3::from_fn(|i, _| if vel[i].is_nan() && pos[i].is_finite() { 0.0 } else { vel[i] });
        TrajectorySetpoint {
            pos_ned: pos,
            vel_ned: vel,
            acc_ned: acc.map(|c| if c.is_nan() { 0.0 } else { c }),
            yaw_rad: self.yaw_rad.unwrap_or(held_yaw_rad),
            yaw_rate_rad_s: self.yaw_rate_rad_s.unwrap_or(0.0),
        }
    }
}

/// Arrival times of the setpoint stream.
#[derive(Debug, Clone, Default)]
pub struct OffboardStream {
    last: Option<OffboardSetpoint>,
    last_t_s: f64,
    stream_start_t_s: f64,
    received: u64,
    rejected: u64,
}

impl OffboardStream {
    /// Record a setpoint received at `t_s`. Invalid setpoints are counted and do not
    /// refresh the stream.
    pub fn receive(&mut self, t_s: f64, sp: OffboardSetpoint) -> Result<(), SetpointRejection> {
        if let Err(e) = sp.validate() {
            self.rejected += 1;
            return Err(e);
        }
        let continuing = self.last.is_some() && t_s - self.last_t_s < STREAM_MAX_GAP_S;
        if !continuing {
            self.stream_start_t_s = t_s;
        }
        self.last = Some(sp);
        self.last_t_s = t_s;
        self.received += 1;
        Ok(())
    }

    /// The most recent valid setpoint.
    pub fn latest(&self) -> Option<&OffboardSetpoint> {
        self.last.as_ref()
    }

    /// True if setpoints have been arriving at more than 2 Hz for at least
    /// [`STREAM_MIN_DURATION_S`] up to `t_s`: OFFBOARD may be engaged.
    pub fn established(&self, t_s: f64) -> bool {
        self.last.is_some()
            && t_s - self.last_t_s < STREAM_MAX_GAP_S
            && self.last_t_s - self.stream_start_t_s >= STREAM_MIN_DURATION_S
    }

    /// True if no setpoint arrived for longer than `timeout_s` (`COM_OF_LOSS_T`).
    pub fn lost(&self, t_s: f64, timeout_s: f64) -> bool {
        self.last.is_none() || t_s - self.last_t_s > timeout_s
    }

    /// Time of the last valid setpoint.
    pub fn last_t_s(&self) -> Option<f64> {
        self.last.map(|_| self.last_t_s)
    }

    /// Valid setpoints received.
    pub fn received(&self) -> u64 {
        self.received
    }

    /// Setpoints refused as invalid.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vel(v: [f64; 3]) -> OffboardSetpoint {
        OffboardSetpoint { vel_ned: Some(Vector3::from(v)), ..Default::default() }
    }

    #[test]
    fn stream_needs_more_than_a_second_at_2_hz() {
        let mut s = OffboardStream::default();
        assert!(!s.established(0.0));
        for i in 0..=10 {
            s.receive(f64::from(i) * 0.1, vel([1.0, 0.0, 0.0])).unwrap();
        }
        // 1.0 s of setpoints at 10 Hz.
        assert!(s.established(1.0));
        assert!(s.established(1.49));
        // Too old: nothing for half a second.
        assert!(!s.established(1.5));
        // A gap restarts the stream.
        s.receive(3.0, vel([0.0; 3])).unwrap();
        assert!(!s.established(3.0));
    }

    #[test]
    fn a_2_hz_stream_is_not_enough() {
        let mut s = OffboardStream::default();
        for i in 0..10 {
            let t = f64::from(i) * 0.5;
            s.receive(t, vel([0.0; 3])).unwrap();
            assert!(!s.established(t), "{t}");
        }
        // Just faster than 2 Hz is.
        let mut s = OffboardStream::default();
        for i in 0..10 {
            s.receive(f64::from(i) * 0.49, vel([0.0; 3])).unwrap();
        }
        assert!(s.established(9.0 * 0.49));
    }

    #[test]
    fn slow_stream_is_not_established() {
        let mut s = OffboardStream::default();
        for i in 0..10 {
            s.receive(f64::from(i) * 0.6, vel([0.0; 3])).unwrap();
            assert!(!s.established(f64::from(i) * 0.6));
        }
    }

    #[test]
    fn loss_after_timeout_not_before() {
        let mut s = OffboardStream::default();
        assert!(s.lost(0.0, 1.0));
        s.receive(2.0, vel([0.0; 3])).unwrap();
        assert!(!s.lost(2.9, 1.0));
        assert!(!s.lost(3.0, 1.0));
        assert!(s.lost(3.001, 1.0));
    }

    #[test]
    fn invalid_setpoints_are_counted_and_ignored() {
        let mut s = OffboardStream::default();
        assert_eq!(s.receive(0.0, OffboardSetpoint::default()), Err(SetpointRejection::NothingToTrack));
        assert_eq!(s.receive(0.0, vel([f64::INFINITY, 0.0, 0.0])), Err(SetpointRejection::NotFinite));
        let sp = OffboardSetpoint { yaw_rad: Some(f64::INFINITY), ..vel([0.0; 3]) };
        assert_eq!(s.receive(0.0, sp), Err(SetpointRejection::NotFinite));
        // An axis without anything, and North given without East.
        assert_eq!(s.receive(0.0, vel([1.0, 1.0, f64::NAN])), Err(SetpointRejection::NothingToTrack));
        let split =
            OffboardSetpoint { pos_ned: Some(Vector3::new(f64::NAN, 1.0, -2.0)), ..vel([1.0, 1.0, 0.0]) };
        assert_eq!(s.receive(0.0, split), Err(SetpointRejection::SplitHorizontal));
        assert_eq!(s.rejected(), 5);
        assert_eq!(s.received(), 0);
        assert!(s.latest().is_none());
    }

    #[test]
    fn trajectory_follows_type_mask_semantics() {
        // Velocity only: position axes free, heading held.
        let t = vel([1.0, 2.0, -0.5]).to_trajectory(0.3);
        assert!(t.pos_ned.iter().all(|c| c.is_nan()));
        assert_eq!(t.vel_ned, Vector3::new(1.0, 2.0, -0.5));
        assert_eq!(t.yaw_rad, 0.3);
        // Position + yaw: zero velocity feed-forward.
        let sp = OffboardSetpoint {
            pos_ned: Some(Vector3::new(1.0, 0.0, -2.0)),
            yaw_rad: Some(1.0),
            ..Default::default()
        };
        let t = sp.to_trajectory(0.0);
        assert_eq!(t.vel_ned, Vector3::zeros());
        assert_eq!(t.yaw_rad, 1.0);
        // Acceleration only: no position or velocity loop.
        let sp = OffboardSetpoint {
            accel_ned: Some(Vector3::new(0.5, 0.0, 0.0)),
            yaw_rate_rad_s: Some(0.2),
            ..Default::default()
        };
        let t = sp.to_trajectory(0.0);
        assert!(t.vel_ned.iter().all(|c| c.is_nan()));
        assert_eq!(t.acc_ned.x, 0.5);
        assert_eq!(t.yaw_rate_rad_s, 0.2);
        // Per axis: a height with a horizontal velocity.
        let sp = OffboardSetpoint {
            pos_ned: Some(Vector3::new(f64::NAN, f64::NAN, -3.0)),
            vel_ned: Some(Vector3::new(1.0, -1.0, f64::NAN)),
            ..Default::default()
        };
        sp.validate().unwrap();
        let t = sp.to_trajectory(0.0);
        assert!(t.pos_ned.x.is_nan() && t.pos_ned.y.is_nan() && t.pos_ned.z == -3.0);
        assert_eq!(t.vel_ned, Vector3::new(1.0, -1.0, 0.0), "zero feed-forward on the held height");
        assert_eq!(t.acc_ned, Vector3::zeros());
        // Yaw with a yaw rate: the heading to fly and its rate feed-forward.
        let sp = OffboardSetpoint { yaw_rad: Some(1.0), yaw_rate_rad_s: Some(0.3), ..vel([0.0; 3]) };
        let t = sp.to_trajectory(0.0);
        assert_eq!((t.yaw_rad, t.yaw_rate_rad_s), (1.0, 0.3));
    }
}
