//! One rotor's drive train: a speed-controlling ESC, a brushless DC motor with the
//! `e = R·i + K_E·ω` electrics, and the propeller load: thrust `k_f·ω²` and air torque
//! `Q = k_q·ω² + k_f·V_c⁺·ω` (see [`RotorFlow`]); in hover `Q = k_m·ω²`.
//!
//! The ESC shapes the commanded speed into a reference (first order, separate rise and fall
//! time constants), and sets the terminal voltage to the voltage the nominal (hover-load)
//! model needs to follow that reference, plus a proportional-integral correction. It either drives (`0 ≤ e ≤ V_bus`, `i ≥ 0`) or
//! brakes by shorting the winding for a fraction `d` of each PWM period. Braking returns
//! nothing to the battery: the rotor's kinetic energy is burnt in the winding, so the bus
//! power `e·i` is never negative (no regeneration, deliberately). The phase current is
//! limited to `esc.current_limit_a` both ways.
//!
//! The rotor speed is integrated with backward Euler in sub-steps (linearising `k_m·ω²` about
//! the sub-step's start), which is unconditionally stable for the motor's fast electrical
//! pole and keeps `ω ≥ 0` exactly.

use crate::airframe::Airframe;

/// Longest motor sub-step, s. At 1 kHz physics the motor runs 4 sub-steps per step.
pub const MAX_MOTOR_SUBSTEP_S: f64 = 0.25e-3;

/// What one rotor did over the last physics step (means over the step).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RotorReading {
    /// The ESC's shaped speed reference at the end of the step, rad/s.
    pub speed_ref_rad_s: f64,
    /// Mean motor terminal voltage e (PWM-averaged), V.
    pub voltage_v: f64,
    /// Mean phase current i (negative while braking), A.
    pub current_a: f64,
    /// Mean electrical power drawn from the bus, e·i (never negative), W.
    pub power_w: f64,
    /// Mean thrust, N.
    pub thrust_n: f64,
    /// Mean torque the rotor exerts on the body about its axis, K_T·i − b·ω, N·m;
    /// positive = opposite to the rotor's spin.
    pub reaction_torque_n_m: f64,
}

impl RotorReading {
    pub(crate) fn is_finite(&self) -> bool {
        let r = self;
        [r.speed_ref_rad_s, r.voltage_v, r.current_a, r.power_w, r.thrust_n, r.reaction_torque_n_m]
            .iter()
            .all(|x| x.is_finite())
    }
}

/// Energy that went through one rotor during one step, J.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct RotorEnergy {
    /// ∫ e·i dt.
    pub electrical_j: f64,
    /// ∫ R·i² dt (PWM-averaged).
    pub copper_j: f64,
    /// ∫ b·ω² dt.
    pub friction_j: f64,
    /// ∫ Q·ω dt, the shaft power into the air.
    pub aero_j: f64,
    /// Numerical dissipation of backward Euler, ½·J·Δω² per sub-step.
    pub numerical_j: f64,
}

/// The air torque of one rotor for the next step, from momentum theory:
/// `Q·ω = P_profile + T·(v_i + V_c⁺)`, with the induced velocity `v_i = λ·v_h`, `λ` the
/// Glauert solution of `λ·sqrt(μ_x² + (μ_c + λ)²) = 1` (`μ = V/v_h`, in-plane speed `V_x`,
/// climb speed along the rotor axis `V_c`). Axial descent (`V_c < 0`) is treated as hover
/// (vortex-ring region). Held over one step; `λ` is frozen so `v_i` scales with `ω`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RotorFlow {
    /// `k_q = k_profile + λ·k_i`, N·m/(rad/s)²; equals k_m in hover.
    pub k_q: f64,
    /// `k_f·max(V_c, 0)`, N·m/(rad/s): thrust power along the axis.
    pub k_c: f64,
}

impl RotorFlow {
    /// Flow of a rotor turning at `omega` with velocity `v_frd` (m/s) relative to still air.
    pub(crate) fn new(c: &DriveConstants, omega: f64, v_frd: &nalgebra::Vector3<f64>) -> Self {
        let v_c = -v_frd.z;
        let v_h = c.vh_per_omega * omega;
        let lambda =
            if v_h > 1e-6 { glauert_lambda(v_frd.x.hypot(v_frd.y) / v_h, v_c.max(0.0) / v_h) } else { 1.0 };
        Self { k_q: c.k_profile + lambda * c.k_induced, k_c: c.k_f * v_c.max(0.0) }
    }
}

/// Solves `λ·sqrt(μx² + (μc + λ)²) = 1` for `λ > 0` (`μc ≥ 0`) by Newton from `λ = 1`, which
/// lies right of the root of this convex increasing function: monotone convergence.
fn glauert_lambda(mu_x: f64, mu_c: f64) -> f64 {
    let mut l = 1.0_f64;
    for _ in 0..8 {
        let s = (mu_x * mu_x + (mu_c + l) * (mu_c + l)).sqrt();
        let f = l * s - 1.0;
        let df = s + l * (mu_c + l) / s;
        l -= f / df;
    }
    if l.is_finite() && l > 0.0 { l.min(1.0) } else { 1.0 }
}

/// Motor constants in the form the integrator uses (derived once from the airframe).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct DriveConstants {
    r: f64,
    k_e: f64,
    b: f64,
    j: f64,
    k_f: f64,
    k_m: f64,
    k_profile: f64,
    k_induced: f64,
    vh_per_omega: f64,
    kp: f64,
    ki: f64,
    i_max: f64,
    tau_up: f64,
    tau_down: f64,
    /// Sub-steps per physics step, their length and the reference filter gains for it.
    n: u32,
    h: f64,
    alpha_up: f64,
    alpha_down: f64,
}

impl DriveConstants {
    pub(crate) fn new(af: &Airframe) -> Self {
        let mut c = Self {
            r: af.motor.resistance_ohm,
            k_e: af.back_emf_constant_v_s_rad(),
            b: af.motor.viscous_friction_n_m_s_rad,
            j: af.rotor.inertia_kg_m2,
            k_f: af.rotor.thrust_coefficient_n_s2_rad2,
            k_m: af.rotor_torque_coefficient_n_m_s2(),
            k_profile: af.rotor_torque_coefficient_n_m_s2() - af.rotor_induced_torque_coefficient_n_m_s2(),
            k_induced: af.rotor_induced_torque_coefficient_n_m_s2(),
            vh_per_omega: af.rotor_induced_velocity_per_speed_m_rad(),
            kp: af.esc.speed_gain_v_s_rad,
            ki: af.esc.speed_integral_gain_v_rad,
            i_max: af.esc.current_limit_a,
            tau_up: af.esc.reference_time_constant_up_s,
            tau_down: af.esc.reference_time_constant_down_s,
            n: 1,
            h: 0.0,
            alpha_up: 0.0,
            alpha_down: 0.0,
        };
        c.set_substeps(1, MAX_MOTOR_SUBSTEP_S);
        c
    }

    /// Prepares `n` sub-steps of `h` seconds each (exact first-order filter gains).
    pub(crate) fn set_substeps(&mut self, n: u32, h: f64) {
        self.n = n.max(1);
        if h != self.h {
            self.h = h;
            self.alpha_up = 1.0 - (-h / self.tau_up).exp();
            self.alpha_down = 1.0 - (-h / self.tau_down).exp();
        }
    }

    /// Steady-state terminal voltage for `w`: K_E·ω + R·(k_m·ω² + b·ω)/K_T.
    fn feedforward_v(&self, w: f64) -> f64 {
        self.k_e * w + self.r * (self.k_m * w * w + self.b * w) / self.k_e
    }
}

/// The ESC's controller state.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct EscState {
    /// Shaped speed reference, rad/s.
    pub speed_ref_rad_s: f64,
    /// Integral of the speed error times the integral gain, V.
    pub integral_v: f64,
}

impl EscState {
    /// Holding `omega` steadily.
    pub(crate) fn holding(omega: f64) -> Self {
        Self { speed_ref_rad_s: omega, integral_v: 0.0 }
    }
}

/// Advances one rotor by the prepared sub-steps towards `setpoint_rad_s`, with
/// `v_bus` available to the ESC. Updates `omega` and the ESC state, returns the step's means in
/// `reading` and its energy.
pub(crate) fn step_rotor(
    c: &DriveConstants,
    flow: &RotorFlow,
    setpoint_rad_s: f64,
    v_bus: f64,
    omega: &mut f64,
    esc: &mut EscState,
    reading: &mut RotorReading,
) -> RotorEnergy {
    let (n, h) = (c.n, c.h);
    let kt = c.k_e; // K_T = K_E in SI units
    let v_bus = v_bus.max(0.0);
    let mut en = RotorEnergy::default();
    let (mut sum_e, mut sum_i, mut sum_t, mut sum_q) = (0.0, 0.0, 0.0, 0.0);
    let mut w = *omega;
    let mut w_ref = esc.speed_ref_rad_s;
    let mut integral = esc.integral_v;
    for _ in 0..n {
        let alpha = if setpoint_rad_s > w_ref { c.alpha_up } else { c.alpha_down };
        let dw_ref = alpha * (setpoint_rad_s - w_ref);
        w_ref += dw_ref;
        let err = w_ref - w;
        // Steady voltage of the reference, the voltage its acceleration needs (R·J·ω̇/K_T),
        // and the PI correction.
        let back_emf = c.k_e * w;
        let mut u = c.feedforward_v(w_ref) + c.r * c.j * dw_ref / (h * kt) + c.kp * err + integral;
        if setpoint_rad_s <= 0.0 {
            // Zero command: the ESC stops driving and forgets its integral; it only brakes.
            integral = 0.0;
            u = u.min(back_emf);
        }
        // Backward Euler: J(w1 - w)/h = K_T·i(w1) - k_q·w·(2·w1 - w) - (k_c + b)·w1.
        let lhs = c.j / h + 2.0 * flow.k_q * w + flow.k_c + c.b;
        let rhs = c.j * w / h + flow.k_q * w * w;
        let (w1, i, e, p_bus, copper);
        if u > back_emf && v_bus > back_emf {
            // Drive: terminal voltage e, current (e - K_E·w1)/R, limited to i_max.
            let e_cmd = u.min(v_bus);
            if u < v_bus && (e_cmd - back_emf) / c.r <= c.i_max {
                // Not saturated: integrate (conditional integration is the anti-windup).
                integral += c.ki * err * h;
            }
            if (e_cmd - back_emf) / c.r <= c.i_max {
                w1 = (rhs + kt * e_cmd / c.r) / (lhs + kt * c.k_e / c.r);
                i = ((e_cmd - c.k_e * w1) / c.r).max(0.0);
                e = c.r * i + c.k_e * w1;
            } else {
                i = c.i_max;
                w1 = (rhs + kt * i) / lhs;
                e = c.r * i + c.k_e * w1;
            }
            p_bus = e * i;
            copper = c.r * i * i;
        } else {
            // Brake: short the winding for a fraction d of the period; e·i = 0 in both phases.
            // (If the ESC wants to drive but the bus is below the back-EMF, it can only coast.)
            let d = if back_emf > 0.0 && u < back_emf {
                let d_max = (c.i_max * c.r / back_emf).min(1.0);
                ((back_emf - u.max(0.0)) / back_emf).clamp(0.0, d_max)
            } else {
                0.0
            };
            if d > 0.0 && d < (c.i_max * c.r / back_emf).min(1.0) {
                integral += c.ki * err * h;
            }
            w1 = rhs / (lhs + d * kt * c.k_e / c.r);
            let i_short = c.k_e * w1 / c.r;
            i = -d * i_short;
            e = (1.0 - d) * c.k_e * w1; // mean of 0 (shorted) and the open-circuit back-EMF
            p_bus = 0.0;
            copper = d * c.r * i_short * i_short;
        }
        en.electrical_j += p_bus * h;
        en.copper_j += copper * h;
        en.friction_j += c.b * w1 * w1 * h;
        en.aero_j += (flow.k_q * w * (2.0 * w1 - w) + flow.k_c * w1) * w1 * h;
        en.numerical_j += 0.5 * c.j * (w1 - w) * (w1 - w);
        sum_e += e;
        sum_i += i;
        sum_t += c.k_f * w1 * w1;
        sum_q += kt * i - c.b * w1;
        integral = integral.clamp(-v_bus, v_bus);
        w = w1;
    }
    let inv_n = 1.0 / f64::from(n);
    *omega = w;
    esc.speed_ref_rad_s = w_ref;
    esc.integral_v = integral;
    *reading = RotorReading {
        speed_ref_rad_s: w_ref,
        voltage_v: sum_e * inv_n,
        current_a: sum_i * inv_n,
        power_w: en.electrical_j / (h * f64::from(n)),
        thrust_n: sum_t * inv_n,
        reaction_torque_n_m: sum_q * inv_n,
    };
    en
}
