//! Airframe parameters: everything physical about one vehicle type, in SI units, loaded
//! from one TOML file per airframe (`simulator/airframes/*.toml`), with its sources.
//!
//! This module holds data and the closed-form relations a mixer or a planner needs (thrust
//! against rotor speed, hover speed, steady motor voltage). It does not integrate anything;
//! the dynamics live in [`crate::vehicle`]. The checks a file must pass are in
//! [`Airframe::validate`] (its own file, `airframe_validate.rs`).

use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// Standard gravity, m/s².
pub const GRAVITY_M_S2: f64 = 9.80665;

/// The shipped Bebop 2-like airframe file.
pub const BEBOP2_TOML: &str = include_str!("../airframes/bebop2.toml");

/// Spin direction of each rotor seen from above, PX4 quad-X order: 1 FR CCW, 2 RL CCW,
/// 3 FL CW, 4 RR CW. `+1.0` = counter-clockwise. A CCW rotor's drag pushes the body to yaw
/// clockwise seen from above, i.e. positive yaw about FRD `z`; so this is also the sign of
/// each rotor's yaw torque on the body.
pub const ROTOR_YAW_SIGN: [f64; 4] = [1.0, 1.0, -1.0, -1.0];

/// Why an airframe file was rejected.
#[derive(Debug, thiserror::Error)]
pub enum AirframeError {
    /// The file could not be read.
    #[error("cannot read airframe file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The text is not a valid airframe TOML (syntax, unknown or missing field).
    #[error("invalid airframe TOML: {0}")]
    Parse(#[from] toml::de::Error),
    /// A value is out of its physical range.
    #[error("airframe parameter `{field}` {reason}")]
    Invalid {
        /// Dotted name of the offending field.
        field: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// The battery cannot drive the rotors to `rotor.max_speed_rad_s`.
    #[error(
        "the motors need {required_v:.2} V to hold all rotors at max speed but the battery gives \
         {available_v:.2} V at 50 % charge under that load"
    )]
    MaxSpeedUnreachable {
        /// Motor terminal voltage needed at max speed, V.
        required_v: f64,
        /// Battery terminal voltage at 50 % charge while delivering that power, V.
        available_v: f64,
    },
    /// The rotors at max speed cannot lift the vehicle.
    #[error("max total thrust {max_thrust_n:.2} N does not exceed the weight {weight_n:.2} N")]
    CannotHover {
        /// Four rotors at max speed, N.
        max_thrust_n: f64,
        /// m·g, N.
        weight_n: f64,
    },
}

/// Rigid-body parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodyParams {
    /// Take-off mass, kg.
    pub mass_kg: f64,
    /// Principal moments of inertia about body F, R, D, kg·m².
    pub inertia_kg_m2: [f64; 3],
    /// Centre of mass to rotor axis, m (arms at ±45°, quad-X).
    pub arm_length_m: f64,
}

/// Propeller parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotorParams {
    /// k_f in T = k_f·ω², N/(rad/s)².
    pub thrust_coefficient_n_s2_rad2: f64,
    /// Q = moment_constant·T, m.
    pub moment_constant_m: f64,
    /// Speed that `MotorCommand` 1.0 asks for, rad/s.
    pub max_speed_rad_s: f64,
    /// Rotating inertia (propeller and motor bell), kg·m².
    pub inertia_kg_m2: f64,
    /// Propeller radius, m (momentum-theory inflow; neighbouring discs must not overlap).
    pub radius_m: f64,
}

/// Brushless motor parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorParams {
    /// Winding resistance R, Ω.
    pub resistance_ohm: f64,
    /// Speed constant Kv, rpm/V; K_E = K_T = 60/(2π·Kv).
    pub kv_rpm_per_v: f64,
    /// Viscous friction b, N·m·s/rad.
    pub viscous_friction_n_m_s_rad: f64,
}

/// Speed-controlling ESC parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EscParams {
    /// Reference shaping time constant for rising speed, s.
    pub reference_time_constant_up_s: f64,
    /// Reference shaping time constant for falling speed, s.
    pub reference_time_constant_down_s: f64,
    /// Proportional speed gain, V per rad/s of error.
    pub speed_gain_v_s_rad: f64,
    /// Integral speed gain, V per rad of accumulated error.
    pub speed_integral_gain_v_rad: f64,
    /// Phase current limit (drive and brake), A.
    pub current_limit_a: f64,
    /// Time constant of the ESC input voltage following the pack terminal voltage, s.
    pub dc_link_time_constant_s: f64,
}

/// Battery parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BatteryParams {
    /// Cells in series.
    pub cells_series: u32,
    /// Rated capacity, mAh.
    pub capacity_mah: f64,
    /// Pack internal resistance, Ω.
    pub internal_resistance_ohm: f64,
    /// State of charge at start, 0..1.
    pub initial_soc: f64,
    /// State-of-charge breakpoints of the open-circuit voltage curve, strictly increasing, 0 to 1.
    pub ocv_soc: Vec<f64>,
    /// Open-circuit voltage of one cell at each breakpoint, V, non-decreasing.
    pub ocv_cell_v: Vec<f64>,
}

/// Aerodynamic drag of the body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AeroParams {
    /// Air density, kg/m³.
    pub air_density_kg_m3: f64,
    /// Linear drag per body axis, N/(m/s).
    pub linear_drag_n_s_m: [f64; 3],
    /// Quadratic drag per body axis (times |v|), N/(m/s)².
    pub quadratic_drag_n_s2_m2: [f64; 3],
    /// Linear rotational drag per body axis, N·m/(rad/s).
    pub angular_linear_drag_n_m_s_rad: [f64; 3],
    /// Quadratic rotational drag per body axis (times |Ω|), N·m/(rad/s)².
    pub angular_quadratic_drag_n_m_s2_rad2: [f64; 3],
}

/// Contact with the floor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroundParams {
    /// Coulomb friction coefficient of the feet.
    pub friction_coefficient: f64,
    /// Time constant with which resting feet level the vehicle, s.
    pub level_time_constant_s: f64,
}

/// All physical parameters of one airframe (see `simulator/airframes/bebop2.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Airframe {
    /// Short name, e.g. `bebop2`.
    pub name: String,
    /// Rigid body.
    pub body: BodyParams,
    /// Propellers.
    pub rotor: RotorParams,
    /// Motors.
    pub motor: MotorParams,
    /// ESCs.
    pub esc: EscParams,
    /// Battery.
    pub battery: BatteryParams,
    /// Body drag.
    pub aero: AeroParams,
    /// Floor contact.
    pub ground: GroundParams,
}

impl Airframe {
    /// The shipped Bebop 2-like airframe (`simulator/airframes/bebop2.toml`).
    pub fn bebop2() -> Self {
        // The shipped file is checked by the tests; failing here is a build defect.
        Self::from_toml_str(BEBOP2_TOML).expect("shipped airframes/bebop2.toml is valid")
    }

    /// Parses and validates an airframe from TOML text.
    pub fn from_toml_str(text: &str) -> Result<Self, AirframeError> {
        let airframe: Airframe = toml::from_str(text)?;
        airframe.validate()?;
        Ok(airframe)
    }

    /// Reads, parses and validates an airframe file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, AirframeError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path)
            .map_err(|source| AirframeError::Io { path: path.to_path_buf(), source })?;
        Self::from_toml_str(&text)
    }

    /// Mass, kg.
    pub fn mass_kg(&self) -> f64 {
        self.body.mass_kg
    }

    /// Weight m·g, N.
    pub fn weight_n(&self) -> f64 {
        self.body.mass_kg * GRAVITY_M_S2
    }

    /// Inertia tensor in FRD (diagonal), kg·m².
    pub fn inertia_frd(&self) -> Matrix3<f64> {
        Matrix3::from_diagonal(&Vector3::from(self.body.inertia_kg_m2))
    }

    /// Rotor hub positions in FRD relative to the centre of mass, PX4 quad-X order, m.
    pub fn rotor_positions_frd(&self) -> [Vector3<f64>; 4] {
        let d = self.body.arm_length_m * std::f64::consts::FRAC_1_SQRT_2;
        [
            Vector3::new(d, d, 0.0),   // 1 front right
            Vector3::new(-d, -d, 0.0), // 2 rear left
            Vector3::new(d, -d, 0.0),  // 3 front left
            Vector3::new(-d, d, 0.0),  // 4 rear right
        ]
    }

    /// Rotor drag torque coefficient k_m = moment_constant·k_f, N·m/(rad/s)².
    pub fn rotor_torque_coefficient_n_m_s2(&self) -> f64 {
        self.rotor.moment_constant_m * self.rotor.thrust_coefficient_n_s2_rad2
    }

    /// Part of k_m that is ideal induced power at hover: k_f^1.5 / sqrt(2·ρ·A), N·m/(rad/s)².
    /// The rest, `k_m − k_i`, is profile power.
    pub fn rotor_induced_torque_coefficient_n_m_s2(&self) -> f64 {
        let area = std::f64::consts::PI * self.rotor.radius_m * self.rotor.radius_m;
        let k_f = self.rotor.thrust_coefficient_n_s2_rad2;
        k_f * (k_f / (2.0 * self.aero.air_density_kg_m3 * area)).sqrt()
    }

    /// Hover induced velocity per rad/s of rotor speed, v_h/ω = sqrt(k_f / (2·ρ·A)), m/rad.
    pub fn rotor_induced_velocity_per_speed_m_rad(&self) -> f64 {
        self.rotor_induced_torque_coefficient_n_m_s2() / self.rotor.thrust_coefficient_n_s2_rad2
    }

    /// Thrust of one rotor at `omega_rad_s`, N (k_f·ω²; negative speeds count as 0).
    pub fn thrust_for_rotor_speed(&self, omega_rad_s: f64) -> f64 {
        let w = omega_rad_s.max(0.0);
        self.rotor.thrust_coefficient_n_s2_rad2 * w * w
    }

    /// Rotor speed that gives `thrust_n` on one rotor, rad/s, within `[0, max_speed]`.
    /// Non-positive or NaN thrust gives 0.
    pub fn rotor_speed_for_thrust(&self, thrust_n: f64) -> f64 {
        if thrust_n.is_nan() || thrust_n <= 0.0 {
            return 0.0;
        }
        (thrust_n / self.rotor.thrust_coefficient_n_s2_rad2).sqrt().min(self.rotor.max_speed_rad_s)
    }

    /// Thrust of one rotor at max speed, N.
    pub fn max_thrust_per_rotor_n(&self) -> f64 {
        self.thrust_for_rotor_speed(self.rotor.max_speed_rad_s)
    }

    /// Rotor speed at which four rotors carry the weight, rad/s.
    pub fn hover_rotor_speed_rad_s(&self) -> f64 {
        self.rotor_speed_for_thrust(0.25 * self.weight_n())
    }

    /// Normalised motor command (fraction of max speed) for a rotor speed, within `[0, 1]`.
    pub fn command_for_rotor_speed(&self, omega_rad_s: f64) -> f64 {
        let c = omega_rad_s / self.rotor.max_speed_rad_s;
        if c > 0.0 { c.min(1.0) } else { 0.0 }
    }

    /// Motor command that holds hover (same on all four rotors).
    pub fn hover_command(&self) -> f64 {
        self.command_for_rotor_speed(self.hover_rotor_speed_rad_s())
    }

    /// Back-EMF constant K_E (= torque constant K_T in SI), V·s/rad.
    pub fn back_emf_constant_v_s_rad(&self) -> f64 {
        60.0 / (2.0 * std::f64::consts::PI * self.motor.kv_rpm_per_v)
    }

    /// Load torque of one rotor turning steadily at `omega_rad_s`: k_m·ω² + b·ω, N·m.
    pub fn steady_load_torque_n_m(&self, omega_rad_s: f64) -> f64 {
        let w = omega_rad_s.max(0.0);
        self.rotor_torque_coefficient_n_m_s2() * w * w + self.motor.viscous_friction_n_m_s_rad * w
    }

    /// Motor current that holds `omega_rad_s` steadily, A.
    pub fn steady_motor_current_a(&self, omega_rad_s: f64) -> f64 {
        self.steady_load_torque_n_m(omega_rad_s) / self.back_emf_constant_v_s_rad()
    }

    /// Terminal voltage that holds `omega_rad_s` steadily: e = R·i + K_E·ω, V.
    pub fn steady_motor_voltage_v(&self, omega_rad_s: f64) -> f64 {
        self.motor.resistance_ohm * self.steady_motor_current_a(omega_rad_s)
            + self.back_emf_constant_v_s_rad() * omega_rad_s.max(0.0)
    }

    /// Electrical power e·i of one rotor turning steadily at `omega_rad_s`, W.
    pub fn steady_motor_power_w(&self, omega_rad_s: f64) -> f64 {
        self.steady_motor_voltage_v(omega_rad_s) * self.steady_motor_current_a(omega_rad_s)
    }

    /// Open-circuit pack voltage at state of charge `soc` (clamped to 0..1), V.
    pub fn battery_ocv_v(&self, soc: f64) -> f64 {
        let bat = &self.battery;
        let s = if soc > 0.0 { soc.min(1.0) } else { 0.0 };
        let (xs, ys) = (&bat.ocv_soc, &bat.ocv_cell_v);
        let mut cell = ys[ys.len() - 1];
        for k in 1..xs.len() {
            if s <= xs[k] {
                let f = (s - xs[k - 1]) / (xs[k] - xs[k - 1]);
                cell = ys[k - 1] + f * (ys[k] - ys[k - 1]);
                break;
            }
        }
        cell * f64::from(bat.cells_series)
    }
}

#[path = "airframe_validate.rs"]
mod validate;
pub use validate::{MASS_RANGE_KG, MIN_CURRENT_LIMIT_MARGIN, MIN_INERTIA_FRACTION_OF_M_L2};

#[cfg(test)]
#[path = "airframe_tests.rs"]
mod tests;
