//! Autopilot tests: command and mode rules, and closed-loop flights against the real
//! vehicle physics at 1 kHz.

mod auto_paths;
mod commands;
mod failsafes;
mod flight;
mod landing;
mod steps;

use nalgebra::Vector3;

use super::*;
use crate::vehicle::Vehicle;

/// Physics and control step, s.
pub const DT: f64 = 1e-3;

/// An autopilot flying a simulated Bebop 2, stepped in lock-step.
pub struct Flight {
    pub ap: Autopilot,
    pub veh: Vehicle,
    steps: u64,
    /// Setpoint streamed at `stream_hz` while `Some`.
    pub stream: Option<OffboardSetpoint>,
    pub stream_hz: f64,
    next_sp_t: f64,
    /// The motor command of the last step.
    pub last_cmd: MotorCommand,
}

impl Flight {
    pub fn new() -> Self {
        Self::with_params(ParamTable::px4_defaults())
    }

    pub fn with_params(params: ParamTable) -> Self {
        let af = Airframe::bebop2();
        Self {
            ap: Autopilot::new(&af, params),
            veh: Vehicle::new(af, VehicleState::at_rest(Vector3::zeros())),
            steps: 0,
            stream: None,
            stream_hz: 20.0,
            next_sp_t: 0.0,
            last_cmd: MotorCommand([0.0; 4]),
        }
    }

    pub fn t(&self) -> f64 {
        self.steps as f64 * DT
    }

    pub fn state(&self) -> &VehicleState {
        self.veh.state()
    }

    pub fn alt(&self) -> f64 {
        -self.state().pos_ned.z
    }

    pub fn status(&self) -> AutopilotStatus {
        self.ap.status()
    }

    pub fn cmd(&mut self, c: AutopilotCommand) -> CommandOutcome {
        let (t, s) = (self.t(), *self.veh.state());
        self.ap.handle_command(t, &s, c)
    }

    /// Start streaming `sp` now.
    pub fn stream(&mut self, sp: OffboardSetpoint) {
        if self.stream.is_none() {
            self.next_sp_t = self.t();
        }
        self.stream = Some(sp);
    }

    pub fn step(&mut self) {
        let t = self.t();
        if let Some(sp) = self.stream
            && t >= self.next_sp_t - 1e-9
        {
            self.ap.set_offboard_setpoint(t, sp);
            self.next_sp_t += 1.0 / self.stream_hz;
        }
        let s = *self.veh.state();
        let m = self.ap.update(t, &s, DT);
        assert!(m.0.iter().all(|c| c.is_finite() && (0.0..=1.0).contains(c)), "bad command {m:?} at {t}");
        self.veh.step(&m, DT);
        self.last_cmd = m;
        self.steps += 1;
    }

    pub fn run(&mut self, secs: f64) {
        let n = (secs / DT).round() as u64;
        for _ in 0..n {
            self.step();
        }
    }

    /// Step until `pred` holds; returns the time it took, `None` after `timeout_s`.
    pub fn run_until(&mut self, timeout_s: f64, pred: impl Fn(&Self) -> bool) -> Option<f64> {
        let t0 = self.t();
        while self.t() - t0 < timeout_s {
            if pred(self) {
                return Some(self.t() - t0);
            }
            self.step();
        }
        None
    }

    /// Arm and take off to MIS_TAKEOFF_ALT; returns when Hold is reached and settled.
    pub fn airborne(&mut self) {
        assert_eq!(self.cmd(AutopilotCommand::Arm { force: false }), CommandOutcome::Accepted);
        assert_eq!(self.cmd(AutopilotCommand::Takeoff { altitude_m: None }), CommandOutcome::Accepted);
        self.run_until(20.0, |f| f.status().mode == Px4Mode::AutoLoiter).expect("takeoff finishes");
        self.run(4.0);
    }

    /// Stream `sp` long enough and switch to OFFBOARD.
    pub fn offboard(&mut self, sp: OffboardSetpoint) {
        self.stream(sp);
        self.run(1.2);
        assert_eq!(self.cmd(AutopilotCommand::SetMode(Px4Mode::Offboard)), CommandOutcome::Accepted);
    }
}

pub fn vel_sp(v: [f64; 3]) -> OffboardSetpoint {
    OffboardSetpoint { vel_ned: Some(Vector3::from(v)), ..Default::default() }
}

pub fn pos_sp(p: [f64; 3], yaw: Option<f64>) -> OffboardSetpoint {
    OffboardSetpoint { pos_ned: Some(Vector3::from(p)), yaw_rad: yaw, ..Default::default() }
}
