//! The battery: open-circuit voltage against state of charge, a series internal resistance
//! and a capacity. It supplies whatever power the ESCs draw (ideal, lossless ESCs), and its
//! terminal voltage sags under load; the ESCs see it through a first-order DC-link lag.
//! Below 0 % charge the pack keeps its 0 % voltage (`remaining` stays 0). Not modelled:
//! temperature, recovery, ageing and the energy in the DC-link capacitors.

use crate::airframe::Airframe;

/// The battery as reported to the autopilot (BATTERY_STATUS) and to the scorer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatteryState {
    /// Terminal voltage, V.
    pub voltage_v: f64,
    /// Open-circuit voltage at the present state of charge, V.
    pub ocv_v: f64,
    /// Current out of the pack over the last step, A (never negative: no regeneration).
    pub current_a: f64,
    /// Charge drawn since start, mAh.
    pub consumed_mah: f64,
    /// Energy drawn from the cells since start, ∫ OCV·I dt, J (delivered + internal loss).
    pub consumed_j: f64,
    /// Energy delivered at the terminals since start, ∫ V·I dt, J.
    pub delivered_j: f64,
    /// Energy lost in the internal resistance since start, J.
    pub internal_loss_j: f64,
    /// Remaining state of charge, 0..1.
    pub remaining: f64,
    /// Steps in which the load asked for more power than the pack can give (the pack then
    /// delivers its maximum power, OCV²/4R).
    pub overload_steps: u64,
}

/// Battery model state and parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Battery {
    r_int: f64,
    capacity_as: f64,
    tau_link: f64,
    /// The ESCs' input voltage (follows the terminal voltage), V.
    v_link: f64,
    state: BatteryState,
}

impl Battery {
    pub(crate) fn new(af: &Airframe) -> Self {
        let soc = af.battery.initial_soc;
        let ocv = af.battery_ocv_v(soc);
        Self {
            r_int: af.battery.internal_resistance_ohm,
            capacity_as: af.battery.capacity_mah * 3.6,
            tau_link: af.esc.dc_link_time_constant_s,
            v_link: ocv,
            state: BatteryState {
                voltage_v: ocv,
                ocv_v: ocv,
                current_a: 0.0,
                consumed_mah: 0.0,
                consumed_j: 0.0,
                delivered_j: 0.0,
                internal_loss_j: 0.0,
                remaining: soc,
                overload_steps: 0,
            },
        }
    }

    pub(crate) fn state(&self) -> &BatteryState {
        &self.state
    }

    /// Whether every quantity that evolves is finite (the constants are validated).
    pub(crate) fn is_finite(&self) -> bool {
        let s = &self.state;
        let evolving = [
            s.voltage_v,
            s.ocv_v,
            s.current_a,
            s.consumed_mah,
            s.consumed_j,
            s.delivered_j,
            s.internal_loss_j,
            s.remaining,
            self.v_link,
        ];
        evolving.iter().all(|x| x.is_finite())
    }

    /// Voltage at the ESCs' input now, V: the terminal voltage under the recent load,
    /// through the DC-link lag.
    pub(crate) fn bus_voltage_v(&self) -> f64 {
        self.v_link
    }

    /// Draws `power_w` (≥ 0) at the terminals for `dt_s` seconds.
    pub(crate) fn draw(&mut self, af: &Airframe, power_w: f64, dt_s: f64) {
        let s = &mut self.state;
        let ocv = af.battery_ocv_v(s.remaining);
        let p = power_w.max(0.0);
        // P = (OCV − R·I)·I  →  I = 2P / (OCV + sqrt(OCV² − 4RP)), the low-current root.
        let disc = ocv * ocv - 4.0 * self.r_int * p;
        let current = if disc >= 0.0 {
            let denom = ocv + disc.sqrt();
            if denom > 0.0 { 2.0 * p / denom } else { 0.0 }
        } else {
            s.overload_steps += 1;
            ocv / (2.0 * self.r_int)
        };
        let v_term = ocv - self.r_int * current;
        s.ocv_v = ocv;
        s.voltage_v = v_term;
        s.current_a = current;
        s.consumed_mah += current * dt_s / 3.6;
        s.consumed_j += ocv * current * dt_s;
        s.delivered_j += v_term * current * dt_s;
        s.internal_loss_j += self.r_int * current * current * dt_s;
        s.remaining = (s.remaining - current * dt_s / self.capacity_as).max(0.0);
        self.v_link += (1.0 - (-dt_s / self.tau_link).exp()) * (v_term - self.v_link);
    }
}
