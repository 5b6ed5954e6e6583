//! Quad-X control allocation: collective thrust and body torque → four rotor thrusts →
//! normalised rotor-speed commands, with PX4-style desaturation (roll/pitch and thrust
//! first, yaw gives way), using the airframe's rotor geometry, yaw-moment constant and
//! thrust ↔ rotor-speed relation.
//!
//! Rotor numbering and spin are PX4's quad-X: 1 FR CCW, 2 RL CCW, 3 FL CW, 4 RR CW.

use nalgebra::{Matrix4, Vector3, Vector4};

use crate::airframe::{Airframe, ROTOR_YAW_SIGN};
use crate::vehicle::MotorCommand;

/// Rotor speed armed motors idle at, as a fraction of the maximum (PX4 spins armed motors
/// at a low idle; it also bounds how little thrust a rotor gives in the air).
pub const IDLE_SPEED_FRACTION: f64 = 0.1;

/// Result of one allocation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MixOutput {
    /// Rotor thrusts, N, PX4 order.
    pub thrust_n: [f64; 4],
    /// Per body axis (roll, pitch, yaw): the sign of the torque that could not be
    /// delivered in full, 0 if delivered.
    pub saturated: [i8; 3],
    /// The motor commands.
    pub command: MotorCommand,
}

/// The allocator for one airframe.
#[derive(Debug, Clone)]
pub struct Mixer {
    /// Columns: per-rotor thrust for 1 N collective, 1 N·m roll, pitch, yaw.
    alloc: Matrix4<f64>,
    thrust_min_n: f64,
    thrust_max_n: f64,
    k_f: f64,
    omega_max: f64,
}

impl Mixer {
    /// Build the allocation from the airframe's geometry.
    pub fn new(af: &Airframe) -> Self {
        let r = af.rotor_positions_frd();
        let km = af.rotor.moment_constant_m;
        // Effectiveness: [T, τx, τy, τz] = B · thrusts. A thrust T along −z at (x, y)
        // gives τ = r × (0, 0, −T) = (−y·T, x·T, 0); the drag torque is sign·k_m·T.
        let mut b = Matrix4::zeros();
        for i in 0..4 {
            b[(0, i)] = 1.0;
            b[(1, i)] = -r[i].y;
            b[(2, i)] = r[i].x;
            b[(3, i)] = ROTOR_YAW_SIGN[i] * km;
        }
        // The validated quad-X geometry is always invertible; fall back to the
        // pseudo-inverse rather than panic if a future airframe is degenerate.
        let alloc = b.try_inverse().or_else(|| b.pseudo_inverse(1e-12).ok()).unwrap_or_else(Matrix4::zeros);
        let omega_max = af.rotor.max_speed_rad_s;
        Self {
            alloc,
            thrust_min_n: af.thrust_for_rotor_speed(IDLE_SPEED_FRACTION * omega_max),
            thrust_max_n: af.max_thrust_per_rotor_n(),
            k_f: af.rotor.thrust_coefficient_n_s2_rad2,
            omega_max,
        }
    }

    /// Total thrust with all rotors at maximum, N.
    pub fn max_collective_n(&self) -> f64 {
        4.0 * self.thrust_max_n
    }

    /// Motors at idle (armed on the ground).
    pub fn idle(&self) -> MotorCommand {
        MotorCommand([IDLE_SPEED_FRACTION; 4])
    }

    /// Allocate `collective_n` (N, ≥ 0) and `torque_frd` (N·m).
    pub fn mix(&self, collective_n: f64, torque_frd: &Vector3<f64>) -> MixOutput {
        let col = |j: usize| self.alloc.column(j).into_owned();
        let (lo, hi) = (self.thrust_min_n, self.thrust_max_n);
        let span = hi - lo;
        let mut saturated = [0i8; 3];

        // Roll and pitch share the span with the collective; scale them down only if their
        // spread alone exceeds it, then shift the collective to fit.
        let mut rp: Vector4<f64> = col(1) * torque_frd.x + col(2) * torque_frd.y;
        let spread = rp.max() - rp.min();
        if spread > span {
            rp *= span / spread;
            saturated[0] = sign(torque_frd.x);
            saturated[1] = sign(torque_frd.y);
        }
        let mut base = col(0) * collective_n.max(0.0) + rp;
        if base.max() > hi {
            base.add_scalar_mut(hi - base.max());
        }
        if base.min() < lo {
            base.add_scalar_mut(lo - base.min());
        }

        // Yaw takes what is left.
        let yaw: Vector4<f64> = col(3) * torque_frd.z;
        let mut k: f64 = 1.0;
        for i in 0..4 {
            if yaw[i] > 1e-12 {
                k = k.min((hi - base[i]) / yaw[i]);
            } else if yaw[i] < -1e-12 {
                k = k.min((lo - base[i]) / yaw[i]);
            }
        }
        let k = k.clamp(0.0, 1.0);
        if k < 1.0 {
            saturated[2] = sign(torque_frd.z);
        }
        let u = base + yaw * k;

        let mut thrust_n = [0.0; 4];
        let mut cmd = [0.0; 4];
        for i in 0..4 {
            let t = if u[i].is_finite() { u[i].clamp(lo, hi) } else { lo };
            thrust_n[i] = t;
            let omega = (t / self.k_f).sqrt().min(self.omega_max);
            cmd[i] = (omega / self.omega_max).clamp(0.0, 1.0);
        }
        MixOutput { thrust_n, saturated, command: MotorCommand(cmd) }
    }
}

fn sign(x: f64) -> i8 {
    if x > 0.0 {
        1
    } else if x < 0.0 {
        -1
    } else {
        0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn torques(af: &Airframe, t: &[f64; 4]) -> (f64, Vector3<f64>) {
        let r = af.rotor_positions_frd();
        let km = af.rotor.moment_constant_m;
        let mut tau = Vector3::zeros();
        for i in 0..4 {
            tau += Vector3::new(-r[i].y * t[i], r[i].x * t[i], ROTOR_YAW_SIGN[i] * km * t[i]);
        }
        (t.iter().sum(), tau)
    }

    #[test]
    fn unsaturated_allocation_is_exact() {
        let af = Airframe::bebop2();
        let m = Mixer::new(&af);
        let tau = Vector3::new(0.02, -0.01, 0.003);
        let out = m.mix(af.weight_n(), &tau);
        assert_eq!(out.saturated, [0; 3]);
        let (t, got) = torques(&af, &out.thrust_n);
        assert!((t - af.weight_n()).abs() < 1e-9);
        assert!((got - tau).norm() < 1e-9);
        // Hover: all four equal to the hover command.
        let out = m.mix(af.weight_n(), &Vector3::zeros());
        for c in out.command.0 {
            assert!((c - af.hover_command()).abs() < 1e-9);
        }
    }

    #[test]
    fn numbering_and_spin_are_px4_quad_x() {
        let af = Airframe::bebop2();
        let m = Mixer::new(&af);
        let w = af.weight_n();
        // Roll right (+x torque): left rotors (2 RL, 3 FL) push harder.
        let t = m.mix(w, &Vector3::new(0.02, 0.0, 0.0)).thrust_n;
        assert!(t[1] > t[0] && t[2] > t[3]);
        // Pitch up (+y torque): front rotors (1 FR, 3 FL) push harder.
        let t = m.mix(w, &Vector3::new(0.0, 0.02, 0.0)).thrust_n;
        assert!(t[0] > t[1] && t[2] > t[3]);
        // Yaw right (+z): the CCW rotors 1 and 2 speed up.
        let t = m.mix(w, &Vector3::new(0.0, 0.0, 0.005)).thrust_n;
        assert!(t[0] > t[2] && t[1] > t[3]);
    }

    #[test]
    fn yaw_gives_way_to_roll_pitch_and_thrust() {
        let af = Airframe::bebop2();
        let m = Mixer::new(&af);
        let w = af.weight_n();
        let tau = Vector3::new(0.15, 0.0, 0.5);
        let out = m.mix(w, &tau);
        assert_eq!(out.saturated[2], 1);
        assert_eq!(out.saturated[0], 0);
        let (t, got) = torques(&af, &out.thrust_n);
        assert!((got.x - tau.x).abs() < 1e-9, "roll kept: {got}");
        assert!((t - w).abs() < 1e-9, "thrust kept: {t}");
        assert!(got.z > 0.0 && got.z < tau.z);
        // Absurd demands stay within [0, 1] and finite.
        let out = m.mix(1e6, &Vector3::new(-1e6, 1e6, -1e6));
        assert!(out.command.0.iter().all(|c| (0.0..=1.0).contains(c)));
        let out = m.mix(f64::NAN, &Vector3::new(f64::NAN, 0.0, 1.0));
        assert!(out.command.0.iter().all(|c| c.is_finite()));
    }

    proptest::proptest! {
        #[test]
        fn any_demand_gives_valid_commands_and_exact_unsaturated_allocation(
            col in 0.0f64..30.0,
            tx in -0.5f64..0.5,
            ty in -0.5f64..0.5,
            tz in -0.2f64..0.2,
        ) {
            let af = Airframe::bebop2();
            let m = Mixer::new(&af);
            let tau = Vector3::new(tx, ty, tz);
            let out = m.mix(col, &tau);
            proptest::prop_assert!(out.command.0.iter().all(|c| c.is_finite() && (0.0..=1.0).contains(c)));
            let (t, got) = torques(&af, &out.thrust_n);
            if out.saturated == [0; 3] {
                // Roll/pitch/yaw delivered; the collective only moves to fit the limits.
                proptest::prop_assert!((got - tau).norm() < 1e-6, "{} vs {}", got, tau);
            }
            if out.saturated[0] == 0 && out.saturated[1] == 0 {
                proptest::prop_assert!((got.x - tx).abs() < 1e-6 && (got.y - ty).abs() < 1e-6);
            }
            proptest::prop_assert!(t <= m.max_collective_n() + 1e-9);
        }
    }
}
