//! The quadrotor as a physical object: rigid body, rotors, motor electrics, battery.
//!
//! Frames: world is local NED (origin at the take-off point, floor at `down = 0`), body is
//! FRD. Rotors are numbered as PX4's quad-X: 1 front-right (CCW seen from above),
//! 2 rear-left (CCW), 3 front-left (CW), 4 rear-right (CW).
//!
//! This is a pure core: [`Vehicle::step`] advances by a fixed step given as an argument
//! (1 ms by default in the simulator), uses no clock, allocates nothing and is bit-for-bit
//! deterministic. It is not a controller: the autopilot decides the [`MotorCommand`].
//!
//! # Model (SI units throughout)
//!
//! Per rotor `j` (ω_j rad/s, i_j A, e_j V), with K_E = K_T (V·s/rad = N·m/A):
//! - ESC: reference `ω_ref` follows the setpoint `c_j·ω_max` with a first-order lag
//!   (τ_up rising, τ_down falling); terminal voltage `e = e_ff + K_p·(ω_ref − ω) + K_i·∫(ω_ref − ω)dt`
//!   with `e_ff = K_E·ω_ref + R·(k_m·ω_ref² + b·ω_ref + J_r·dω_ref/dt)/K_T` (what the nominal
//!   hover-load model needs), limited to `[0, V_bus]` and `|i| ≤ i_max`; `V_bus` is the pack
//!   terminal voltage through a first-order DC-link lag. Below the back-EMF the ESC brakes
//!   by shorting the winding (no regeneration: `e·i ≥ 0`). Measured small-step response:
//!   63 % in 12.2 ms rising, 24.7 ms falling (RotorS: 12.5 / 25 ms).
//! - Electrics: `e = R·i + K_E·ω`.
//! - Rotor: `J_r·dω/dt = K_T·i − Q − b·ω`; thrust `T = k_f·ω²` along −z_FRD; air torque
//!   from momentum theory, `Q·ω = k_p·ω³ + T·(v_i + max(V_c, 0))`: profile power plus
//!   induced power plus the work of climbing along the rotor axis at `V_c`, with `v_i` from
//!   Glauert's relation `v_i = v_h² / sqrt(V_x² + (V_c + v_i)²)`, `v_h² = T/(2ρA)` (in-plane
//!   speed `V_x` gives translational lift). `k_p` is set so that in hover `Q = k_m·ω²`,
//!   `k_m = moment_constant·k_f` (RotorS). Axial descent is treated as hover (vortex ring).
//! - Energy: `E = ∫ Σ_j e_j·i_j dt` ([`Vehicle::energy_j`]); the battery supplies it at its
//!   terminal voltage `V = OCV(soc) − R_int·I` (`V·I = Σ e·i`: lossless ESCs), and
//!   `dsoc/dt = −I / capacity`.
//!
//! Rigid body (m kg, I = diag kg·m², R(q) body → NED, v NED m/s, Ω FRD rad/s):
//! - `m·dv/dt = R(q)·(F_rotors + F_drag) + m·g·e_down`, with
//!   `F_drag = −(c_lin + c_quad·|v_b|) ∘ v_b`, `v_b = R(q)ᵀ·v` (still air).
//! - `I·dΩ/dt = τ_rotors + τ_drag − Ω × (I·Ω + h_rotors)`, where
//!   `τ_rotors = Σ r_j × (0, 0, −T_j) + (0, 0, Σ s_j·(K_T·i_j − b·ω_j))`, `s_j = +1` for CCW
//!   rotors, `h_rotors = (0, 0, −Σ s_j·J_r·ω_j)`, `τ_drag = −(d_lin + d_quad·|Ω|) ∘ Ω`.
//! - `dq/dt = ½·q ⊗ (0, Ω)`.
//! - Floor at `down = 0`: inelastic contact with Coulomb friction (see `ground`).
//!
//! Numerics: rotor electrics by backward Euler in sub-steps of ≤ 0.25 ms, rigid body by RK4
//! with the rotor wrench held over the step (steps longer than 2 ms are split).
//! Because the shaft pays `T·V_c` for every metre the thrust moves the vehicle along the rotor
//! axis, the shaft work always covers the mechanical work done by the thrust.
//! Not modelled: thrust changes with inflow (thrust is `k_f·ω²` at any airspeed), blade
//! flapping, the windmill-brake state, ground effect, wind, ESC and wiring losses.

mod battery;
mod body;
#[cfg(test)]
mod flight_tests;
mod ground;
mod rotor;
#[cfg(test)]
mod tests;

pub use battery::BatteryState;
pub use rotor::{MAX_MOTOR_SUBSTEP_S, RotorReading};

use nalgebra::{UnitQuaternion, Vector3};

use crate::airframe::{Airframe, GRAVITY_M_S2, ROTOR_YAW_SIGN};
use battery::Battery;
use body::{BodyConstants, RotorWrench};
use ground::GroundConstants;
use rotor::{DriveConstants, EscState, RotorFlow};

/// Longest rigid-body step, s; longer `dt_s` are split into equal parts.
pub const MAX_BODY_STEP_S: f64 = 2.0e-3;
/// Longest `dt_s` that [`Vehicle::step`] accepts, s.
pub const MAX_STEP_S: f64 = 1.0;
/// Shortest `dt_s` that [`Vehicle::step`] accepts, s: a millionth of the default step. The
/// step divides by `dt_s` (mean power, acceleration), which for a step near the smallest
/// doubles (e.g. 1e-320) overflows to infinity or NaN.
pub const MIN_STEP_S: f64 = 1.0e-9;

/// Full physical state of the vehicle, in SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleState {
    /// Position of the centre of mass, local NED, m.
    pub pos_ned: Vector3<f64>,
    /// Velocity of the centre of mass, local NED, m/s.
    pub vel_ned: Vector3<f64>,
    /// Attitude: rotation taking body FRD vectors to NED.
    pub att_frd_to_ned: UnitQuaternion<f64>,
    /// Angular velocity in body FRD, rad/s.
    pub omega_frd: Vector3<f64>,
    /// Specific force (what an accelerometer reads) in body FRD, m/s².
    pub specific_force_frd: Vector3<f64>,
    /// Rotor speeds (always ≥ 0), rad/s, PX4 quad-X order.
    pub rotor_speed_rad_s: [f64; 4],
    /// True while resting on the floor (ground contact supports the weight).
    pub on_ground: bool,
}

impl VehicleState {
    /// At rest on the floor at `pos_ned`, level, facing north, rotors stopped.
    pub fn at_rest(pos_ned: Vector3<f64>) -> Self {
        Self {
            pos_ned,
            vel_ned: Vector3::zeros(),
            att_frd_to_ned: UnitQuaternion::identity(),
            omega_frd: Vector3::zeros(),
            specific_force_frd: Vector3::new(0.0, 0.0, -crate::airframe::GRAVITY_M_S2),
            rotor_speed_rad_s: [0.0; 4],
            on_ground: true,
        }
    }

    fn is_finite(&self) -> bool {
        self.pos_ned.iter().all(|x| x.is_finite())
            && self.vel_ned.iter().all(|x| x.is_finite())
            && self.att_frd_to_ned.coords.iter().all(|x| x.is_finite())
            && self.omega_frd.iter().all(|x| x.is_finite())
            && self.specific_force_frd.iter().all(|x| x.is_finite())
            && self.rotor_speed_rad_s.iter().all(|x| x.is_finite())
    }
}

/// What the autopilot sends to the ESCs: one normalised command per rotor in `[0, 1]`
/// (PX4 quad-X order), the fraction of the maximum rotor speed the ESC should hold.
/// Values outside `[0, 1]` or NaN are clamped/treated as 0 by the vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MotorCommand(pub [f64; 4]);

/// Where the electrical energy went, cumulative since start or [`Vehicle::reset_to`], J.
///
/// Exact per step: `electrical = copper + friction + rotor_aero + numerical + ΔKE_rotors`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EnergyLedger {
    /// ∫ Σ e·i dt, all rotors.
    pub electrical_j: f64,
    /// ∫ e·i dt per rotor.
    pub electrical_per_rotor_j: [f64; 4],
    /// Winding losses ∫ Σ R·i² dt (including braking, paid from the rotors' kinetic energy).
    pub copper_loss_j: f64,
    /// Bearing losses ∫ Σ b·ω² dt.
    pub friction_loss_j: f64,
    /// Shaft work into the air ∫ Σ Q·ω dt (profile, induced and climb power).
    pub rotor_aero_j: f64,
    /// Numerical dissipation of the rotor integrator.
    pub numerical_j: f64,
    /// Work done against body drag (translational and rotational).
    pub body_drag_j: f64,
    /// Mechanical energy removed by floor contact (impacts, friction).
    pub contact_loss_j: f64,
}

/// The simulated quadrotor (see the module docs for the equations).
#[derive(Debug, Clone)]
pub struct Vehicle {
    airframe: Airframe,
    body: BodyConstants,
    drive: DriveConstants,
    ground: GroundConstants,
    rotor_pos_frd: [Vector3<f64>; 4],
    state: VehicleState,
    esc: [EscState; 4],
    rotors: [RotorReading; 4],
    battery: Battery,
    ledger: EnergyLedger,
    rejected_steps: u64,
    numerical_faults: u64,
}

impl Vehicle {
    /// A vehicle of `airframe` in state `initial`; the ESCs start holding the initial rotor
    /// speeds and the battery at `battery.initial_soc`. Non-finite fields of `initial` are
    /// replaced by rest values.
    pub fn new(airframe: Airframe, initial: VehicleState) -> Self {
        let state = sanitize(initial);
        Self {
            body: BodyConstants::new(&airframe),
            drive: DriveConstants::new(&airframe),
            ground: GroundConstants::new(&airframe),
            rotor_pos_frd: airframe.rotor_positions_frd(),
            esc: state.rotor_speed_rad_s.map(EscState::holding),
            rotors: [RotorReading::default(); 4],
            battery: Battery::new(&airframe),
            ledger: EnergyLedger::default(),
            rejected_steps: 0,
            numerical_faults: 0,
            state,
            airframe,
        }
    }

    /// Starts a new flight from `s`: state, ESCs, energy counters and battery are reset.
    pub fn reset_to(&mut self, s: VehicleState) {
        *self = Self::new(self.airframe.clone(), s);
    }

    /// Advances the vehicle by `dt_s` seconds with `cmd` held. Deterministic. A `dt_s` that
    /// is not finite or outside [`MIN_STEP_S`]..=[`MAX_STEP_S`] is rejected (counted in
    /// [`Vehicle::rejected_steps`], no change). A step that would leave anything non-finite
    /// is undone as a whole: state, ESCs, rotor readings, battery and energy ledger are as
    /// before it (counted in [`Vehicle::numerical_faults`]).
    pub fn step(&mut self, cmd: &MotorCommand, dt_s: f64) {
        let dt_ok = (MIN_STEP_S..=MAX_STEP_S).contains(&dt_s); // false for NaN
        if !dt_ok {
            self.rejected_steps += 1;
            tracing::warn!(dt_s, "vehicle step rejected: dt out of range");
            return;
        }
        let omega_max = self.airframe.rotor.max_speed_rad_s;
        let setpoint = cmd.0.map(|c| sanitize_command(c) * omega_max);
        let n_body = (dt_s / MAX_BODY_STEP_S).ceil().max(1.0);
        let h = dt_s / n_body;
        let n_motor = (h / MAX_MOTOR_SUBSTEP_S).ceil().max(1.0);
        // The drive's sub-step constants are set from `dt_s` at every step, so they need no
        // undoing; everything else a sub-step changes is in the snapshot.
        self.drive.set_substeps(n_motor as u32, h / n_motor);
        let before = self.snapshot();
        for _ in 0..n_body as u32 {
            self.substep(&setpoint, h);
            if !self.snapshot().is_finite() {
                // Cannot happen with a validated airframe; never hand out NaN if it does.
                self.numerical_faults += 1;
                tracing::error!(dt_s, "vehicle state became non-finite; step undone");
                self.restore(before);
                return;
            }
        }
    }

    fn snapshot(&self) -> StepSnapshot {
        StepSnapshot {
            state: self.state,
            esc: self.esc,
            rotors: self.rotors,
            battery: self.battery,
            ledger: self.ledger,
        }
    }

    fn restore(&mut self, s: StepSnapshot) {
        self.state = s.state;
        self.esc = s.esc;
        self.rotors = s.rotors;
        self.battery = s.battery;
        self.ledger = s.ledger;
    }

    fn substep(&mut self, setpoint: &[f64; 4], h: f64) {
        let vel_before_ned = self.state.vel_ned;
        let v_bus = self.battery.bus_voltage_v();
        let j_rotor = self.airframe.rotor.inertia_kg_m2;
        let mut force_z = 0.0;
        let mut torque = Vector3::zeros();
        let mut h_z = 0.0;
        let mut electrical_j = 0.0;
        let v_frd = self.state.att_frd_to_ned.inverse_transform_vector(&self.state.vel_ned);
        for j in 0..4 {
            let v_rotor = v_frd + self.state.omega_frd.cross(&self.rotor_pos_frd[j]);
            let flow = RotorFlow::new(&self.drive, self.state.rotor_speed_rad_s[j], &v_rotor);
            let en = rotor::step_rotor(
                &self.drive,
                &flow,
                setpoint[j],
                v_bus,
                &mut self.state.rotor_speed_rad_s[j],
                &mut self.esc[j],
                &mut self.rotors[j],
            );
            let l = &mut self.ledger;
            l.electrical_per_rotor_j[j] += en.electrical_j;
            l.copper_loss_j += en.copper_j;
            l.friction_loss_j += en.friction_j;
            l.rotor_aero_j += en.aero_j;
            l.numerical_j += en.numerical_j;
            electrical_j += en.electrical_j;
            let r = &self.rotors[j];
            let p = &self.rotor_pos_frd[j];
            // r × (0, 0, −T) = (−y·T, x·T, 0); drag reaction about z with the spin sign.
            torque +=
                Vector3::new(-p.y * r.thrust_n, p.x * r.thrust_n, ROTOR_YAW_SIGN[j] * r.reaction_torque_n_m);
            force_z -= r.thrust_n;
            h_z -= ROTOR_YAW_SIGN[j] * j_rotor * self.state.rotor_speed_rad_s[j];
        }
        self.ledger.electrical_j += electrical_j;
        self.battery.draw(&self.airframe, electrical_j / h, h);

        let wrench = RotorWrench {
            force_frd: Vector3::new(0.0, 0.0, force_z),
            torque_frd: torque,
            h_rotors_frd: Vector3::new(0.0, 0.0, h_z),
        };
        self.ledger.body_drag_j += body::rk4_step(&self.body, &wrench, &mut self.state, h);
        let e_free = self.body.mechanical_energy_j(&self.state);
        self.state.on_ground = ground::resolve_floor(&self.ground, &mut self.state, h);
        if self.state.on_ground {
            let e_after = self.body.mechanical_energy_j(&self.state);
            self.ledger.contact_loss_j += (e_free - e_after).max(0.0);
        }
        let accel_ned = (self.state.vel_ned - vel_before_ned) / h;
        let sf_ned = accel_ned - Vector3::new(0.0, 0.0, GRAVITY_M_S2);
        self.state.specific_force_frd = self.state.att_frd_to_ned.inverse_transform_vector(&sf_ned);
    }

    /// The current state.
    pub fn state(&self) -> &VehicleState {
        &self.state
    }

    /// The airframe this vehicle was built from.
    pub fn airframe(&self) -> &Airframe {
        &self.airframe
    }

    /// Electrical energy drawn by the motors, ∫ Σ e_j·i_j dt, J.
    pub fn energy_j(&self) -> f64 {
        self.ledger.electrical_j
    }

    /// The battery (voltage, current, consumed charge and energy, remaining).
    pub fn battery(&self) -> &BatteryState {
        self.battery.state()
    }

    /// Where the energy went.
    pub fn ledger(&self) -> &EnergyLedger {
        &self.ledger
    }

    /// Per-rotor electrical and mechanical readings of the last step.
    pub fn rotors(&self) -> &[RotorReading; 4] {
        &self.rotors
    }

    /// Kinetic + potential energy of the body (zero at rest on the floor), J.
    pub fn mechanical_energy_j(&self) -> f64 {
        self.body.mechanical_energy_j(&self.state)
    }

    /// Kinetic energy stored in the spinning rotors, J.
    pub fn rotor_kinetic_energy_j(&self) -> f64 {
        let j = self.airframe.rotor.inertia_kg_m2;
        self.state.rotor_speed_rad_s.iter().map(|w| 0.5 * j * w * w).sum()
    }

    /// Steps rejected because `dt_s` was out of range.
    pub fn rejected_steps(&self) -> u64 {
        self.rejected_steps
    }

    /// Steps undone because something became non-finite (should stay 0).
    pub fn numerical_faults(&self) -> u64 {
        self.numerical_faults
    }
}

/// Everything a step changes, to undo a step that went non-finite.
#[derive(Debug, Clone, Copy)]
struct StepSnapshot {
    state: VehicleState,
    esc: [EscState; 4],
    rotors: [RotorReading; 4],
    battery: Battery,
    ledger: EnergyLedger,
}

impl StepSnapshot {
    fn is_finite(&self) -> bool {
        let l = &self.ledger;
        let ledger = [
            l.electrical_j,
            l.copper_loss_j,
            l.friction_loss_j,
            l.rotor_aero_j,
            l.numerical_j,
            l.body_drag_j,
            l.contact_loss_j,
        ];
        self.state.is_finite()
            && self.esc.iter().all(|e| e.speed_ref_rad_s.is_finite() && e.integral_v.is_finite())
            && self.rotors.iter().all(RotorReading::is_finite)
            && self.battery.is_finite()
            && ledger.iter().chain(&l.electrical_per_rotor_j).all(|x| x.is_finite())
    }
}

/// NaN → 0, clamped to `[0, 1]`.
fn sanitize_command(c: f64) -> f64 {
    if c > 0.0 { c.min(1.0) } else { 0.0 }
}

fn sanitize(mut s: VehicleState) -> VehicleState {
    let fix = |v: &mut Vector3<f64>| {
        if !v.iter().all(|x| x.is_finite()) {
            *v = Vector3::zeros();
        }
    };
    fix(&mut s.pos_ned);
    fix(&mut s.vel_ned);
    fix(&mut s.omega_frd);
    if !s.att_frd_to_ned.coords.iter().all(|x| x.is_finite()) {
        s.att_frd_to_ned = UnitQuaternion::identity();
    }
    if !s.specific_force_frd.iter().all(|x| x.is_finite()) {
        s.specific_force_frd = Vector3::new(0.0, 0.0, -GRAVITY_M_S2);
    }
    for w in &mut s.rotor_speed_rad_s {
        *w = if w.is_finite() && *w > 0.0 { *w } else { 0.0 };
    }
    s
}
