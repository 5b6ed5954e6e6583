//! A PX4-like multicopter autopilot as a pure core: arming and prearm checks, flight modes
//! (Takeoff, Hold, Land, Return, Offboard; no manual modes), PX4's offboard rules and failsafe,
//! land detection, and the cascaded controllers down to motor commands.
//!
//! No I/O and no clock: every call carries the simulated time `t_s` (seconds) and the
//! vehicle state (true state stands in for PX4's estimator). The MAVLink shell turns
//! messages into [`AutopilotCommand`]s and [`OffboardSetpoint`]s and reports
//! [`AutopilotStatus`]; the simulator calls [`Autopilot::update`] every physics step.
//!
//! Sub-modules: [`params`] (parameter table), [`commander`] (commands, prearm, arming),
//! [`modes`] (what each mode flies), [`offboard`] (setpoints and their stream),
//! [`failsafe`] (actions and severity), [`land_detector`], [`control`] (the cascade).

pub mod commander;
pub mod control;
pub mod failsafe;
pub mod land_detector;
pub mod modes;
pub mod offboard;
pub mod params;
mod status;

#[cfg(test)]
mod tests;

use nalgebra::Vector3;
use neuronav_protocol::px4::Px4Mode;

use crate::airframe::Airframe;
use crate::vehicle::{MotorCommand, VehicleState};

pub use commander::{AutopilotCommand, CommandOutcome, PrearmFailure};
pub use failsafe::{BatteryWarning, FailsafeAction};
pub use land_detector::LandedState;
pub use offboard::OffboardSetpoint;
pub use params::{ParamError, ParamTable, ParamValue};
pub use status::{AutopilotStatus, mav_state};

use commander::{ArmingState, prearm_check};
use control::{ControlFlags, Controller};
use land_detector::{ControlFeedback, LandDetector};
use modes::{NavEvent, Task};
use offboard::OffboardStream;
use params::Param;

/// A landed vehicle takes off when its setpoint asks for this much climb (m, m/s), as PX4.
const TAKEOFF_TRIGGER_ALT_M: f64 = 0.2;
const TAKEOFF_TRIGGER_VEL_M_S: f64 = 0.3;

/// A vehicle disarmed in the air that has since been still (prearm's "not moving") this
/// long, s, lies on the ground: the next arming sets home again.
const STILL_ON_GROUND_S: f64 = 1.0;

/// The autopilot of one vehicle.
#[derive(Debug, Clone)]
pub struct Autopilot {
    params: ParamTable,
    controller: Controller,
    land: LandDetector,
    arming: ArmingState,
    offboard: OffboardStream,
    mode: Px4Mode,
    task: Task,
    failsafe: Option<FailsafeAction>,
    /// Highest battery warning acted on in this flight. Each level triggers its action once:
    /// after a user mode change only a worse level triggers again (PX4's user takeover).
    battery_handled: BatteryWarning,
    prearm: Result<(), PrearmFailure>,
    home_ned: Vector3<f64>,
    feedback: ControlFeedback,
    /// Start of the ground takeoff ramp (landed → airborne), if one is running.
    takeoff_ramp_start_s: Option<f64>,
    nav_taking_off: bool,
    nav_landing: bool,
    /// Battery remaining (0..1) as last reported, NaN if never.
    battery_remaining: f64,
    home_set: bool,
    /// The last disarm happened in the air (the land detector then reports landed only
    /// because the vehicle is disarmed): arming again must not move home. Cleared once the
    /// disarmed vehicle has lain still for [`STILL_ON_GROUND_S`] (then it is on the ground).
    disarmed_in_air: bool,
    /// Since when the disarmed vehicle has been still (for clearing `disarmed_in_air`).
    still_since_s: Option<f64>,
    /// Flight termination happened: motors stay off and commands are refused until the
    /// autopilot is restarted or `MAV_CMD_DO_FLIGHTTERMINATION` p1 = 0 clears it (as PX4).
    terminated: bool,
    /// Altitude of the last takeoff command, kept for a Takeoff armed later.
    takeoff_alt_m: Option<f64>,
    last_t_s: f64,
}

impl Autopilot {
    /// A disarmed autopilot in Hold, home at the origin.
    pub fn new(airframe: &Airframe, params: ParamTable) -> Self {
        let controller = Controller::new(airframe);
        let feedback = ControlFeedback {
            thrust_frac: 0.0,
            hover_thrust_frac: controller.hover_thrust_frac(),
            min_thrust_frac: params.f(Param::MPC_THR_MIN),
            vel_sp_down_m_s: f64::NAN,
        };
        Self {
            params,
            controller,
            land: LandDetector::default(),
            arming: ArmingState::default(),
            offboard: OffboardStream::default(),
            mode: Px4Mode::AutoLoiter,
            task: Task::Hold { point: Vector3::zeros(), yaw: 0.0, brake: None },
            failsafe: None,
            battery_handled: BatteryWarning::None,
            prearm: Ok(()),
            home_ned: Vector3::zeros(),
            feedback,
            takeoff_ramp_start_s: None,
            nav_taking_off: false,
            nav_landing: false,
            takeoff_alt_m: None,
            battery_remaining: f64::NAN,
            home_set: false,
            disarmed_in_air: false,
            still_since_s: None,
            terminated: false,
            last_t_s: 0.0,
        }
    }

    pub fn params(&self) -> &ParamTable {
        &self.params
    }

    /// Parameters may be changed at any time; controllers read them every step.
    pub fn params_mut(&mut self) -> &mut ParamTable {
        &mut self.params
    }

    /// Home position (set on arming), local NED, m.
    pub fn home_ned(&self) -> Vector3<f64> {
        self.home_ned
    }

    /// The controller cascade (rate gains are tunable through it).
    pub fn controller_mut(&mut self) -> &mut Controller {
        &mut self.controller
    }

    /// A snapshot for telemetry.
    pub fn status(&self) -> AutopilotStatus {
        let landed_state = if self.land.landed() {
            LandedState::OnGround
        } else if self.nav_taking_off || self.takeoff_ramp_start_s.is_some() {
            LandedState::Takeoff
        } else if self.nav_landing {
            LandedState::Landing
        } else {
            LandedState::InAir
        };
        AutopilotStatus {
            armed: self.arming.armed(),
            mode: self.mode,
            landed_state,
            prearm_ok: self.prearm.is_ok(),
            prearm_failure: self.prearm.err(),
            failsafe: self.failsafe,
            home_ned: self.home_ned,
            offboard_stream_ok: self.offboard.established(self.last_t_s),
            offboard_setpoints_received: self.offboard.received(),
            offboard_setpoints_rejected: self.offboard.rejected(),
            battery_warning: self.battery_warning(),
            thrust_frac: self.feedback.thrust_frac,
        }
    }

    /// Report the battery's remaining charge (0..1) for the battery failsafe and the
    /// prearm check (`BAT_*_THR`, `COM_LOW_BAT_ACT`). Without it no battery check runs.
    pub fn set_battery_remaining(&mut self, remaining: f64) {
        self.battery_remaining = remaining;
    }

    fn battery_warning(&self) -> failsafe::BatteryWarning {
        failsafe::BatteryWarning::from_remaining(self.battery_remaining, &self.params)
    }

    /// Record an offboard setpoint received at `t_s`. Invalid setpoints (nothing to
    /// track, NaN or infinite fields) are counted in the status and otherwise ignored.
    pub fn set_offboard_setpoint(&mut self, t_s: f64, sp: OffboardSetpoint) {
        if let Err(why) = self.offboard.receive(t_s, sp) {
            tracing::debug!(?why, t_s, "offboard setpoint rejected");
        }
    }

    /// Execute a command at time `t_s` with the current vehicle state.
    pub fn handle_command(
        &mut self,
        t_s: f64,
        state: &VehicleState,
        cmd: AutopilotCommand,
    ) -> CommandOutcome {
        let outcome = self.command(t_s, state, cmd);
        tracing::debug!(?cmd, ?outcome, mode = %self.mode, "autopilot command");
        outcome
    }

    fn command(&mut self, t_s: f64, state: &VehicleState, cmd: AutopilotCommand) -> CommandOutcome {
        // Termination commands are obeyed even while terminated (they are how it is cleared),
        // and a disarm (a terminated vehicle is disarmed already); nothing else is.
        let obeyed_when_terminated =
            matches!(cmd, AutopilotCommand::FlightTermination { .. } | AutopilotCommand::Disarm { .. });
        if self.terminated && !obeyed_when_terminated {
            return CommandOutcome::Denied(PrearmFailure::FlightTerminated.as_str().into());
        }
        match cmd {
            AutopilotCommand::FlightTermination { terminate } => self.flight_termination(t_s, terminate),
            AutopilotCommand::Arm { force } => {
                if self.arming.armed() {
                    return CommandOutcome::Accepted;
                }
                let check =
                    prearm_check(state, self.mode, self.offboard.established(t_s), self.battery_warning());
                if let (false, Err(why)) = (force, check) {
                    return CommandOutcome::TemporarilyRejected(why.as_str().to_owned());
                }
                self.arm(t_s, state);
                CommandOutcome::Accepted
            }
            AutopilotCommand::Disarm { force } => {
                if !self.arming.armed() {
                    return CommandOutcome::Accepted;
                }
                if !force && !self.land.landed() {
                    return CommandOutcome::TemporarilyRejected("Disarming denied: not landed".into());
                }
                self.disarm();
                CommandOutcome::Accepted
            }
            AutopilotCommand::Takeoff { altitude_m } => {
                let altitude_m = altitude_m.filter(|a| !a.is_nan());
                if altitude_m.is_some_and(|a| a.is_infinite()) {
                    return CommandOutcome::Denied("takeoff altitude must be finite".into());
                }
                self.failsafe = None;
                self.takeoff_alt_m = altitude_m;
                self.enter_mode(Px4Mode::AutoTakeoff, state);
                CommandOutcome::Accepted
            }
            AutopilotCommand::Reposition { target_ned, yaw_rad, speed_m_s } => {
                if !self.arming.armed() || self.land.landed() {
                    return CommandOutcome::TemporarilyRejected("Reposition: not flying".into());
                }
                // A user command, like a mode change: it takes over any failsafe.
                self.failsafe = None;
                self.mode = Px4Mode::AutoLoiter;
                self.task =
                    modes::goto_task(state, &self.home_ned, &target_ned, yaw_rad, speed_m_s, &self.params);
                CommandOutcome::Accepted
            }
            AutopilotCommand::Land => self.select_mode(t_s, state, Px4Mode::AutoLand),
            AutopilotCommand::ReturnToLaunch => self.select_mode(t_s, state, Px4Mode::AutoRtl),
            AutopilotCommand::SetMode(Px4Mode::AutoTakeoff) if self.mode != Px4Mode::AutoTakeoff => {
                self.command(t_s, state, AutopilotCommand::Takeoff { altitude_m: None })
            }
            AutopilotCommand::SetMode(mode) => self.select_mode(t_s, state, mode),
        }
    }

    /// `MAV_CMD_DO_FLIGHTTERMINATION`: terminate, or clear a termination.
    fn flight_termination(&mut self, t_s: f64, terminate: bool) -> CommandOutcome {
        if terminate {
            tracing::warn!(t_s, "flight termination commanded");
            self.terminate();
        } else if self.terminated {
            tracing::info!(t_s, "flight termination cleared");
            self.terminated = false;
            self.failsafe = None;
        }
        CommandOutcome::Accepted
    }

    /// Motors off until cleared or restarted (reported as the Terminate failsafe).
    fn terminate(&mut self) {
        self.terminated = true;
        self.failsafe = Some(FailsafeAction::Terminate);
        self.disarm();
    }

    /// A user mode change: checked, clears any failsafe (the user takes over; a battery
    /// failsafe comes back only if the battery gets worse, offboard loss only in OFFBOARD).
    fn select_mode(&mut self, t_s: f64, state: &VehicleState, mode: Px4Mode) -> CommandOutcome {
        if let Err(refusal) = commander::mode_selectable(mode, self.offboard.established(t_s)) {
            return refusal;
        }
        self.failsafe = None;
        if mode != self.mode {
            self.enter_mode(mode, state);
        }
        CommandOutcome::Accepted
    }

    fn enter_mode(&mut self, mode: Px4Mode, state: &VehicleState) {
        let p = &self.params;
        self.task = match mode {
            Px4Mode::AutoTakeoff => modes::takeoff_task(state, &self.home_ned, self.takeoff_alt_m, p),
            Px4Mode::AutoLand => modes::land_task(state, p),
            Px4Mode::AutoRtl => modes::rtl_task(state, &self.home_ned, self.land.landed(), p),
            Px4Mode::Offboard => Task::Offboard { yaw: control::attitude::yaw_of(&state.att_frd_to_ned) },
            _ => modes::hold_task(state, &self.home_ned, p),
        };
        self.mode = mode;
    }

    fn arm(&mut self, t_s: f64, state: &VehicleState) {
        self.arming.arm(t_s);
        self.failsafe = None;
        self.battery_handled = BatteryWarning::None;
        if self.land.landed() && !self.disarmed_in_air {
            self.home_ned = state.pos_ned;
            self.home_set = true;
        }
        self.disarmed_in_air = false;
        // Arming restarts the current mode from here (a Takeoff armed on the ground climbs).
        let mode = self.mode;
        self.enter_mode(mode, state);
        tracing::info!(t_s, mode = %self.mode, "armed");
    }

    fn disarm(&mut self) {
        self.disarmed_in_air = !self.land.landed();
        self.arming.disarm();
        self.takeoff_ramp_start_s = None;
        // Land and Return cannot be armed in: fall back to Hold for the next flight.
        if matches!(self.mode, Px4Mode::AutoLand | Px4Mode::AutoRtl) {
            self.mode = Px4Mode::AutoLoiter;
        }
        tracing::info!(mode = %self.mode, "disarmed");
    }

    /// One control step at time `t_s`, `dt_s` after the previous one.
    pub fn update(&mut self, t_s: f64, state: &VehicleState, dt_s: f64) -> MotorCommand {
        let dt = if dt_s.is_finite() && dt_s > 0.0 { dt_s } else { 0.0 };
        self.last_t_s = t_s;
        let armed = self.arming.armed();
        self.land.update(dt, armed, state, &self.feedback, &self.params);
        if !self.home_set {
            self.home_ned = state.pos_ned;
            self.home_set = true;
        }
        self.prearm = if self.terminated {
            Err(PrearmFailure::FlightTerminated)
        } else {
            prearm_check(state, self.mode, self.offboard.established(t_s), self.battery_warning())
        };
        if let Some(why) = self.arming.update(t_s, self.land.landed(), &self.params) {
            tracing::info!(?why, t_s, "auto-disarm");
            self.disarm();
        }
        self.settle_after_disarm_in_air(t_s, state);
        self.check_failsafes(t_s, state);
        self.feedback.min_thrust_frac = self.params.f(Param::MPC_THR_MIN);
        self.feedback.hover_thrust_frac = self.controller.hover_thrust_frac();
        if !self.arming.armed() {
            self.nav_taking_off = false;
            self.nav_landing = false;
            self.feedback.thrust_frac = 0.0;
            self.feedback.vel_sp_down_m_s = f64::NAN;
            return self.controller.stop();
        }

        let on_ground = self.land.landed() || self.takeoff_ramp_start_s.is_some();
        let nav =
            self.task.step(dt, t_s, on_ground, state, &self.home_ned, self.offboard.latest(), &self.params);
        self.nav_taking_off = nav.taking_off;
        self.nav_landing = nav.landing;
        if let Some(NavEvent::TakeoffDone { hold_point, yaw }) = nav.event {
            self.mode = Px4Mode::AutoLoiter;
            self.task = Task::Hold { point: hold_point, yaw, brake: None };
        }

        // On the ground: idle until the setpoint asks to climb, then ramp the climb rate.
        let mut flags = ControlFlags {
            auto_mode: nav.auto_mode,
            cruise_m_s: nav.cruise_m_s,
            ground_contact: self.land.ground_contact(),
            min_thrust: false,
            vel_up_limit_m_s: f64::INFINITY,
        };
        if let Some(target) = nav.attitude {
            // Offboard attitude: thrust is the client's; on the ground it lifts off once it
            // asks for more than hover thrust (after the spool-up).
            self.takeoff_ramp_start_s = None;
            let spooled = t_s - self.arming.armed_at_s() >= self.params.f(Param::COM_SPOOLUP_TIME);
            if self.land.landed() && !(spooled && target.thrust_frac > self.controller.hover_thrust_frac()) {
                self.feedback.thrust_frac = 0.0;
                self.feedback.vel_sp_down_m_s = f64::NAN;
                return self.controller.idle();
            }
            let out = self.controller.update_attitude(dt, state, &target, &self.params);
            self.feedback.thrust_frac = out.thrust_frac;
            self.feedback.vel_sp_down_m_s = f64::NAN;
            return out.command;
        }
        if self.land.landed() && self.takeoff_ramp_start_s.is_none() {
            let spooled = t_s - self.arming.armed_at_s() >= self.params.f(Param::COM_SPOOLUP_TIME);
            if !(spooled && wants_takeoff(&nav.sp, state)) {
                self.feedback.thrust_frac = 0.0;
                self.feedback.vel_sp_down_m_s = nav.sp.vel_ned.z;
                return self.controller.idle();
            }
            self.takeoff_ramp_start_s = Some(t_s);
        }
        if let Some(t0) = self.takeoff_ramp_start_s {
            let ramp_t = self.params.f(Param::MPC_TKO_RAMP_T);
            let frac = if ramp_t > 0.0 { (t_s - t0) / ramp_t } else { 1.0 };
            if frac >= 1.0 {
                self.takeoff_ramp_start_s = None;
            } else {
                let target = if nav.sp.pos_ned.z.is_finite() || !nav.sp.vel_ned.z.is_finite() {
                    self.params.f(Param::MPC_TKO_SPEED)
                } else {
                    (-nav.sp.vel_ned.z).max(TAKEOFF_TRIGGER_VEL_M_S)
                };
                flags.vel_up_limit_m_s = frac.max(0.0) * target;
                flags.ground_contact = false;
            }
        }
        // Touching down: stop pushing so that the land detector can confirm.
        flags.min_thrust = flags.ground_contact && nav.sp.vel_ned.z > 0.0 && !nav.sp.pos_ned.z.is_finite();

        let out = self.controller.update(dt, state, &nav.sp, &self.params, flags);
        self.feedback.thrust_frac = out.thrust_frac;
        self.feedback.vel_sp_down_m_s = out.vel_sp_ned.z;
        out.command
    }

    fn check_failsafes(&mut self, t_s: f64, state: &VehicleState) {
        if !self.arming.armed() {
            return;
        }
        let offboard_loss = (self.mode == Px4Mode::Offboard
            && self.offboard.lost(t_s, self.params.f(Param::COM_OF_LOSS_T)))
        .then(|| FailsafeAction::from_com_obl_rc_act(self.params.i(Param::COM_OBL_RC_ACT)));
        // A battery level acted on before (and perhaps taken over by the user) only warns.
        let warning = self.battery_warning();
        let battery = match warning.action(self.params.i(Param::COM_LOW_BAT_ACT)) {
            Some(action) if warning > self.battery_handled => Some(action),
            Some(_) => Some(FailsafeAction::Warn),
            None => None,
        };
        self.battery_handled = self.battery_handled.max(warning);
        let Some(mut action) = failsafe::most_severe([offboard_loss, battery]) else {
            return;
        };
        // Already landing: a Return would climb away on a failing battery; it only warns
        // (PX4's failsafe framework does the same).
        if action == FailsafeAction::Rtl && self.mode == Px4Mode::AutoLand {
            action = FailsafeAction::Warn;
        }
        if self.failsafe.is_some_and(|f| f >= action) || self.mode_is_action(action) {
            return;
        }
        tracing::warn!(?action, t_s, mode = %self.mode, "failsafe");
        self.failsafe = Some(action);
        match action {
            FailsafeAction::Warn => {}
            FailsafeAction::Disarm => self.disarm(),
            FailsafeAction::Terminate => self.terminate(),
            FailsafeAction::Hold | FailsafeAction::Rtl | FailsafeAction::Land => {
                if let Some(mode) = action.mode() {
                    self.enter_mode(mode, state);
                }
            }
        }
    }
}

impl Autopilot {
    /// Clears `disarmed_in_air` once the disarmed vehicle has been still for
    /// [`STILL_ON_GROUND_S`]: it has come down (a forced re-arm while it still falls keeps
    /// home; one after it lies on the floor sets home there).
    fn settle_after_disarm_in_air(&mut self, t_s: f64, state: &VehicleState) {
        if self.arming.armed() || !self.disarmed_in_air {
            self.still_since_s = None;
            return;
        }
        let still = state.vel_ned.norm() <= commander::MAX_ARM_SPEED_M_S
            && state.omega_frd.norm() <= commander::MAX_ARM_RATE_RAD_S;
        if !still {
            self.still_since_s = None;
            return;
        }
        let since = *self.still_since_s.get_or_insert(t_s);
        if t_s - since >= STILL_ON_GROUND_S {
            self.disarmed_in_air = false;
            self.still_since_s = None;
        }
    }

    /// True when the vehicle already does what `action` asks (e.g. lands when told to land).
    fn mode_is_action(&self, action: FailsafeAction) -> bool {
        action.mode().is_some_and(|m| m == self.mode)
    }
}

/// PX4's takeoff trigger: the setpoint asks to climb by more than a little.
fn wants_takeoff(sp: &control::TrajectorySetpoint, state: &VehicleState) -> bool {
    (sp.pos_ned.z.is_finite() && sp.pos_ned.z < state.pos_ned.z - TAKEOFF_TRIGGER_ALT_M)
        || (!sp.pos_ned.z.is_finite() && sp.vel_ned.z.is_finite() && sp.vel_ned.z < -TAKEOFF_TRIGGER_VEL_M_S)
        || (!sp.pos_ned.z.is_finite() && !sp.vel_ned.z.is_finite() && sp.acc_ned.z < -TAKEOFF_TRIGGER_VEL_M_S)
}
