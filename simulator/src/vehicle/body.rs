//! The free rigid body: Newton–Euler equations with gravity, rotor wrench, body drag and
//! the gyroscopic effect of the spinning rotors, integrated with classic RK4 (attitude as a
//! quaternion, re-normalised after each step). Contact with the floor is in `ground`.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use super::VehicleState;
use crate::airframe::{Airframe, GRAVITY_M_S2};

/// Body constants derived once from the airframe.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct BodyConstants {
    pub mass: f64,
    pub inertia: Vector3<f64>,
    inv_inertia: Vector3<f64>,
    lin: Vector3<f64>,
    quad: Vector3<f64>,
    ang_lin: Vector3<f64>,
    ang_quad: Vector3<f64>,
}

impl BodyConstants {
    pub(crate) fn new(af: &Airframe) -> Self {
        let inertia = Vector3::from(af.body.inertia_kg_m2);
        Self {
            mass: af.body.mass_kg,
            inertia,
            inv_inertia: inertia.map(|i| 1.0 / i),
            lin: Vector3::from(af.aero.linear_drag_n_s_m),
            quad: Vector3::from(af.aero.quadratic_drag_n_s2_m2),
            ang_lin: Vector3::from(af.aero.angular_linear_drag_n_m_s_rad),
            ang_quad: Vector3::from(af.aero.angular_quadratic_drag_n_m_s2_rad2),
        }
    }

    /// Translational + rotational kinetic energy plus potential energy (zero at the floor), J.
    pub(crate) fn mechanical_energy_j(&self, s: &VehicleState) -> f64 {
        0.5 * self.mass * s.vel_ned.norm_squared()
            + 0.5 * s.omega_frd.dot(&self.inertia.component_mul(&s.omega_frd))
            - self.mass * GRAVITY_M_S2 * s.pos_ned.z
    }
}

/// Forces and torques the rotors put on the body, held constant over one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RotorWrench {
    /// Total rotor force, FRD, N.
    pub force_frd: Vector3<f64>,
    /// Total rotor torque about the centre of mass, FRD, N·m.
    pub torque_frd: Vector3<f64>,
    /// Angular momentum of the spinning rotors, FRD, kg·m²/s.
    pub h_rotors_frd: Vector3<f64>,
}

#[derive(Clone, Copy)]
struct Deriv {
    dp: Vector3<f64>,
    dv: Vector3<f64>,
    dq: Quaternion<f64>,
    dw: Vector3<f64>,
    drag_power_w: f64,
}

fn deriv(
    c: &BodyConstants,
    u: &RotorWrench,
    v: &Vector3<f64>,
    q: &Quaternion<f64>,
    w: &Vector3<f64>,
) -> Deriv {
    let att = UnitQuaternion::from_quaternion(*q);
    let v_frd = att.inverse_transform_vector(v);
    let f_drag = -(c.lin + c.quad * v_frd.norm()).component_mul(&v_frd);
    let accel_ned =
        att.transform_vector(&((u.force_frd + f_drag) / c.mass)) + Vector3::new(0.0, 0.0, GRAVITY_M_S2);
    let tau_drag = -(c.ang_lin + c.ang_quad * w.norm()).component_mul(w);
    let h_total = c.inertia.component_mul(w) + u.h_rotors_frd;
    let dw = c.inv_inertia.component_mul(&(u.torque_frd + tau_drag - w.cross(&h_total)));
    let dq = q * Quaternion::new(0.0, w.x, w.y, w.z) * 0.5;
    Deriv { dp: *v, dv: accel_ned, dq, dw, drag_power_w: -(f_drag.dot(&v_frd) + tau_drag.dot(w)) }
}

/// Advances position, velocity, attitude and body rates by `h` seconds with RK4.
/// Returns the energy dissipated by body drag over the step, J (≥ 0).
pub(crate) fn rk4_step(c: &BodyConstants, u: &RotorWrench, s: &mut VehicleState, h: f64) -> f64 {
    let (p0, v0, q0, w0) = (s.pos_ned, s.vel_ned, *s.att_frd_to_ned.quaternion(), s.omega_frd);
    let k1 = deriv(c, u, &v0, &q0, &w0);
    let k2 = deriv(c, u, &(v0 + k1.dv * (0.5 * h)), &(q0 + k1.dq * (0.5 * h)), &(w0 + k1.dw * (0.5 * h)));
    let k3 = deriv(c, u, &(v0 + k2.dv * (0.5 * h)), &(q0 + k2.dq * (0.5 * h)), &(w0 + k2.dw * (0.5 * h)));
    let k4 = deriv(c, u, &(v0 + k3.dv * h), &(q0 + k3.dq * h), &(w0 + k3.dw * h));
    let h6 = h / 6.0;
    s.pos_ned = p0 + (k1.dp + (k2.dp + k3.dp) * 2.0 + k4.dp) * h6;
    s.vel_ned = v0 + (k1.dv + (k2.dv + k3.dv) * 2.0 + k4.dv) * h6;
    s.omega_frd = w0 + (k1.dw + (k2.dw + k3.dw) * 2.0 + k4.dw) * h6;
    let q1 = q0 + (k1.dq + (k2.dq + k3.dq) * 2.0 + k4.dq) * h6;
    s.att_frd_to_ned = UnitQuaternion::from_quaternion(q1);
    let drag = (k1.drag_power_w + 2.0 * (k2.drag_power_w + k3.drag_power_w) + k4.drag_power_w) * h6;
    drag.max(0.0)
}
