//! Body-rate control, as PX4's `RateControl`: PID on the body-rate error (derivative on the
//! measurement, low-pass filtered), integrator frozen on axes the mixer saturated, output
//! as a physical torque (FRD, N·m) using the vehicle's inertia and the gyroscopic term.
//!
//! The gains are angular-acceleration gains (1/s, 1/s², dimensionless), so they do not
//! change with the airframe's inertia; they are not PX4's normalised `MC_*RATE_*` values.

use nalgebra::{Matrix3, Vector3};

/// Gains, per body axis (roll, pitch, yaw).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateGains {
    pub p: Vector3<f64>,
    pub i: Vector3<f64>,
    pub d: Vector3<f64>,
    /// Integrator limit, rad/s².
    pub i_max: Vector3<f64>,
    /// Cut-off of the derivative low-pass, Hz.
    pub d_cutoff_hz: f64,
}

impl Default for RateGains {
    /// Gains tuned for a Bebop-2-class quad (motor time constant ≈ 12–25 ms) at 1 kHz.
    fn default() -> Self {
        Self {
            p: Vector3::new(20.0, 20.0, 8.0),
            i: Vector3::new(20.0, 20.0, 5.0),
            d: Vector3::new(0.1, 0.1, 0.0),
            i_max: Vector3::new(15.0, 15.0, 5.0),
            d_cutoff_hz: 40.0,
        }
    }
}

/// Rate-controller state.
#[derive(Debug, Clone, Default)]
pub struct RateControl {
    integral: Vector3<f64>,
    omega_prev: Option<Vector3<f64>>,
    omega_dot_lp: Vector3<f64>,
}

impl RateControl {
    /// Forget integrator and derivative history.
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// The integrator, rad/s² (diagnostics).
    pub fn integrator(&self) -> Vector3<f64> {
        self.integral
    }

    /// One step: torque (FRD, N·m) for rate setpoint `rate_sp` at measured rate `omega`.
    /// `saturated[i]` freezes the integrator of axis `i` in the direction that made the
    /// mixer saturate last step (sign of the request); 0 means not saturated.
    pub fn update(
        &mut self,
        dt_s: f64,
        omega: &Vector3<f64>,
        rate_sp: &Vector3<f64>,
        inertia: &Matrix3<f64>,
        gains: &RateGains,
        saturated: &[i8; 3],
    ) -> Vector3<f64> {
        let omega_dot = match self.omega_prev {
            Some(prev) if dt_s > 0.0 => (omega - prev) / dt_s,
            _ => Vector3::zeros(),
        };
        self.omega_prev = Some(*omega);
        let alpha = 1.0 - (-2.0 * std::f64::consts::PI * gains.d_cutoff_hz * dt_s).exp();
        self.omega_dot_lp += (omega_dot - self.omega_dot_lp) * alpha;

        let err = rate_sp - omega;
        let mut acc_sp = Vector3::zeros();
        for i in 0..3 {
            acc_sp[i] = gains.p[i] * err[i] + self.integral[i] - gains.d[i] * self.omega_dot_lp[i];
            let push = err[i].signum() as i8;
            if saturated[i] == 0 || saturated[i] != push {
                self.integral[i] =
                    (self.integral[i] + gains.i[i] * err[i] * dt_s).clamp(-gains.i_max[i], gains.i_max[i]);
            }
        }
        inertia * acc_sp + omega.cross(&(inertia * omega))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn torque_has_the_sign_of_the_error_and_integrates() {
        let j = Matrix3::from_diagonal(&Vector3::new(1.8e-3, 1.8e-3, 3.3e-3));
        let g = RateGains::default();
        let mut rc = RateControl::default();
        let tau = rc.update(0.001, &Vector3::zeros(), &Vector3::new(1.0, -1.0, 0.5), &j, &g, &[0; 3]);
        assert!(tau.x > 0.0 && tau.y < 0.0 && tau.z > 0.0);
        for _ in 0..100 {
            rc.update(0.001, &Vector3::zeros(), &Vector3::new(1.0, 0.0, 0.0), &j, &g, &[0; 3]);
        }
        assert!(rc.integrator().x > 0.0);
        // Saturated in the direction of the error: the integrator stops.
        let before = rc.integrator().x;
        rc.update(0.001, &Vector3::zeros(), &Vector3::new(1.0, 0.0, 0.0), &j, &g, &[1, 0, 0]);
        assert_eq!(rc.integrator().x, before);
        // ... but may unwind.
        rc.update(0.001, &Vector3::zeros(), &Vector3::new(-1.0, 0.0, 0.0), &j, &g, &[1, 0, 0]);
        assert!(rc.integrator().x < before);
    }
}
