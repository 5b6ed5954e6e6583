//! [`Airframe::validate`]: the checks an airframe file must pass before anything flies it.
//!
//! Every check is written as the condition that must hold (`x > 0.0`, never `x <= 0.0` as
//! the failure), so that NaN fails it: a NaN anywhere in a file, or in a figure derived
//! from it, is rejected here instead of surfacing mid-flight. This module only checks; it
//! changes nothing.

use std::ops::RangeInclusive;

use super::{Airframe, AirframeError};

/// Take-off masses accepted, kg: from a 10 g micro quad to a 100 kg heavy-lift multirotor.
/// Outside it the value is almost surely in the wrong unit.
pub const MASS_RANGE_KG: RangeInclusive<f64> = 0.01..=100.0;

/// Every principal moment of inertia must be at least this fraction of m·L² (L the arm
/// length). The motors alone sit at the arm ends: at a tenth of the mass they give
/// 0.05·m·L² about roll and pitch, so 0.01 still allows a very centre-heavy vehicle while
/// catching moments given in the wrong unit (g·cm² is 10⁻⁷ kg·m²).
pub const MIN_INERTIA_FRACTION_OF_M_L2: f64 = 0.01;

/// The ESC's phase current limit must be at least this many times the current one rotor
/// draws turning steadily at `rotor.max_speed_rad_s`. At exactly that current the ESC would
/// have no torque left near top speed to accelerate the rotor or to carry loads above the
/// hover-inflow model (a fast climb); 1.5 leaves a third of the limit for those.
pub const MIN_CURRENT_LIMIT_MARGIN: f64 = 1.5;

impl Airframe {
    /// Checks every value is finite and physically meaningful, the OCV curve is well formed,
    /// the vehicle can hover, and the ESCs (see [`MIN_CURRENT_LIMIT_MARGIN`]) and the battery
    /// can drive the rotors to max speed.
    pub fn validate(&self) -> Result<(), AirframeError> {
        let b = &self.body;
        positive("body.mass_kg", b.mass_kg)?;
        for v in b.inertia_kg_m2 {
            positive("body.inertia_kg_m2", v)?;
        }
        positive("body.arm_length_m", b.arm_length_m)?;
        let r = &self.rotor;
        positive("rotor.thrust_coefficient_n_s2_rad2", r.thrust_coefficient_n_s2_rad2)?;
        non_negative("rotor.moment_constant_m", r.moment_constant_m)?;
        positive("rotor.max_speed_rad_s", r.max_speed_rad_s)?;
        positive("rotor.inertia_kg_m2", r.inertia_kg_m2)?;
        positive("rotor.radius_m", r.radius_m)?;
        positive("aero.air_density_kg_m3", self.aero.air_density_kg_m3)?;
        self.validate_rotor_discs()?;
        self.validate_mass_and_inertia()?;
        let figure_of_merit_ok =
            self.rotor_induced_torque_coefficient_n_m_s2() <= self.rotor_torque_coefficient_n_m_s2();
        if !figure_of_merit_ok {
            return Err(invalid(
                "rotor.moment_constant_m",
                "is below the ideal induced power of momentum theory (figure of merit > 1)",
            ));
        }
        let m = &self.motor;
        positive("motor.resistance_ohm", m.resistance_ohm)?;
        positive("motor.kv_rpm_per_v", m.kv_rpm_per_v)?;
        non_negative("motor.viscous_friction_n_m_s_rad", m.viscous_friction_n_m_s_rad)?;
        let e = &self.esc;
        positive("esc.reference_time_constant_up_s", e.reference_time_constant_up_s)?;
        positive("esc.reference_time_constant_down_s", e.reference_time_constant_down_s)?;
        non_negative("esc.speed_gain_v_s_rad", e.speed_gain_v_s_rad)?;
        non_negative("esc.speed_integral_gain_v_rad", e.speed_integral_gain_v_rad)?;
        positive("esc.current_limit_a", e.current_limit_a)?;
        let i_max_speed_a = self.steady_motor_current_a(r.max_speed_rad_s);
        let enough_current = e.current_limit_a >= MIN_CURRENT_LIMIT_MARGIN * i_max_speed_a; // false for NaN
        if !enough_current {
            return Err(AirframeError::Invalid {
                field: "esc.current_limit_a",
                reason: format!(
                    "must be at least {MIN_CURRENT_LIMIT_MARGIN}× the {i_max_speed_a:.2} A a rotor draws \
                     steadily at rotor.max_speed_rad_s, got {} A",
                    e.current_limit_a
                ),
            });
        }
        positive("esc.dc_link_time_constant_s", e.dc_link_time_constant_s)?;
        self.validate_battery()?;
        let a = &self.aero;
        for (field, values) in [
            ("aero.linear_drag_n_s_m", a.linear_drag_n_s_m),
            ("aero.quadratic_drag_n_s2_m2", a.quadratic_drag_n_s2_m2),
            ("aero.angular_linear_drag_n_m_s_rad", a.angular_linear_drag_n_m_s_rad),
            ("aero.angular_quadratic_drag_n_m_s2_rad2", a.angular_quadratic_drag_n_m_s2_rad2),
        ] {
            for v in values {
                non_negative(field, v)?;
            }
        }
        non_negative("ground.friction_coefficient", self.ground.friction_coefficient)?;
        positive("ground.level_time_constant_s", self.ground.level_time_constant_s)?;

        let weight_n = self.weight_n();
        let max_thrust_n = 4.0 * self.max_thrust_per_rotor_n();
        let lifts = max_thrust_n > weight_n; // false for NaN
        if !lifts {
            return Err(AirframeError::CannotHover { max_thrust_n, weight_n });
        }
        // Steady state at max speed on all four rotors, fed from a half-charged pack.
        let required_v = self.steady_motor_voltage_v(r.max_speed_rad_s);
        let power_w = 4.0 * required_v * self.steady_motor_current_a(r.max_speed_rad_s);
        let ocv = self.battery_ocv_v(0.5);
        let disc = ocv * ocv - 4.0 * self.battery.internal_resistance_ohm * power_w;
        let available_v = if disc >= 0.0 { 0.5 * (ocv + disc.sqrt()) } else { 0.0 };
        let reachable = available_v >= required_v; // false for NaN
        if !reachable {
            return Err(AirframeError::MaxSpeedUnreachable { required_v, available_v });
        }
        Ok(())
    }

    /// No two rotor discs overlap: twice the radius is at most the distance between any two
    /// hubs. For the quad-X, whose neighbouring hubs are arm·√2 apart, that is
    /// r ≤ arm·sin 45°; it also keeps every disc clear of the centre (r < arm).
    fn validate_rotor_discs(&self) -> Result<(), AirframeError> {
        let r = self.rotor.radius_m;
        let hubs = self.rotor_positions_frd();
        let mut gap_m = f64::INFINITY;
        for (k, a) in hubs.iter().enumerate() {
            for b in &hubs[k + 1..] {
                gap_m = gap_m.min((a - b).norm());
            }
        }
        let clear = 2.0 * r <= gap_m; // false for NaN
        if !clear {
            let reason = format!(
                "= {r} m makes neighbouring rotor discs overlap: 2·r exceeds the {gap_m:.4} m between \
                 hubs (at most {:.4} m for body.arm_length_m = {} m)",
                0.5 * gap_m,
                self.body.arm_length_m
            );
            return Err(AirframeError::Invalid { field: "rotor.radius_m", reason });
        }
        Ok(())
    }

    /// Mass within [`MASS_RANGE_KG`]; principal moments that a rigid body can have (each at
    /// most the sum of the other two) and of plausible size: at least
    /// [`MIN_INERTIA_FRACTION_OF_M_L2`]·m·L², and at most m·(L + r)², which is what the whole
    /// mass would give at the propeller tips (r the rotor radius), farther out than any part
    /// of the vehicle.
    fn validate_mass_and_inertia(&self) -> Result<(), AirframeError> {
        let (m, inertia) = (self.body.mass_kg, self.body.inertia_kg_m2);
        if !MASS_RANGE_KG.contains(&m) {
            let reason = format!("must be within {MASS_RANGE_KG:?} kg, got {m}");
            return Err(AirframeError::Invalid { field: "body.mass_kg", reason });
        }
        let arm = self.body.arm_length_m;
        let lo = MIN_INERTIA_FRACTION_OF_M_L2 * m * arm * arm;
        let hi = m * (arm + self.rotor.radius_m).powi(2);
        for (k, &i) in inertia.iter().enumerate() {
            let others = inertia.iter().sum::<f64>() - i;
            // Relative slack for a flat body given with rounded decimals (I_zz = I_xx + I_yy).
            let rigid = i <= others * (1.0 + 1e-9);
            let reason = if !rigid {
                format!(
                    "[{k}] = {i} exceeds the sum of the other two principal moments ({others}), which no rigid body can"
                )
            } else if !(lo..=hi).contains(&i) {
                format!(
                    "[{k}] = {i} is outside {lo:.3e}..={hi:.3e} kg·m² ({MIN_INERTIA_FRACTION_OF_M_L2}·m·L² \
                     to m·(L + r)² for this mass, arm and rotor radius)"
                )
            } else {
                continue;
            };
            return Err(AirframeError::Invalid { field: "body.inertia_kg_m2", reason });
        }
        Ok(())
    }

    fn validate_battery(&self) -> Result<(), AirframeError> {
        let bat = &self.battery;
        if bat.cells_series == 0 {
            return Err(invalid("battery.cells_series", "must be at least 1"));
        }
        positive("battery.capacity_mah", bat.capacity_mah)?;
        non_negative("battery.internal_resistance_ohm", bat.internal_resistance_ohm)?;
        if !(0.0..=1.0).contains(&bat.initial_soc) {
            return Err(invalid("battery.initial_soc", "must be within 0..1"));
        }
        let (soc, v) = (&bat.ocv_soc, &bat.ocv_cell_v);
        if soc.len() < 2 || soc.len() != v.len() {
            return Err(invalid(
                "battery.ocv_soc",
                "and battery.ocv_cell_v must have the same length, at least 2",
            ));
        }
        for (field, table) in [("battery.ocv_soc", soc), ("battery.ocv_cell_v", v)] {
            if let Some(x) = table.iter().find(|x| !x.is_finite()) {
                let reason = format!("must hold finite values only, got {x}");
                return Err(AirframeError::Invalid { field, reason });
            }
        }
        let increasing = soc.windows(2).all(|w| w[1] > w[0]);
        if soc[0] != 0.0 || soc[soc.len() - 1] != 1.0 || !increasing {
            return Err(invalid("battery.ocv_soc", "must increase strictly from 0.0 to 1.0"));
        }
        for &x in v {
            positive("battery.ocv_cell_v", x)?;
        }
        if !v.windows(2).all(|w| w[1] >= w[0]) {
            return Err(invalid("battery.ocv_cell_v", "must not decrease with charge"));
        }
        Ok(())
    }
}

fn invalid(field: &'static str, reason: &str) -> AirframeError {
    AirframeError::Invalid { field, reason: reason.to_owned() }
}

fn positive(field: &'static str, v: f64) -> Result<(), AirframeError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(AirframeError::Invalid { field, reason: format!("must be finite and > 0, got {v}") })
    }
}

fn non_negative(field: &'static str, v: f64) -> Result<(), AirframeError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(AirframeError::Invalid { field, reason: format!("must be finite and >= 0, got {v}") })
    }
}
