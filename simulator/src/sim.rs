//! The headless simulator: one scenario's vehicle, autopilot, world and scorer, advanced in
//! fixed steps on simulated time. No sockets, no async runtime, no wall clock: this is what
//! sweeps and batch evaluations drive directly (on as many threads as they like; `Sim` is
//! `Send`), and what the MAVLink and Zenoh shells wrap.
//!
//! One [`Sim::step`]: `autopilot.update(t) → vehicle.step(dt) → t += dt →
//! world.advance_to(t) → scorer.update(t)`. Time is an integer count of steps of a whole
//! number of microseconds, so it never drifts; [`Sim::time_s`] is derived from it. A step
//! allocates nothing.

use crate::airframe::Airframe;
use crate::autopilot::{
    Autopilot, AutopilotCommand, CommandOutcome, OffboardSetpoint, ParamError, ParamTable, ParamValue,
};
use crate::scenario::{Scenario, ScenarioError};
use crate::vehicle::{MotorCommand, Vehicle, VehicleState};
use crate::world::scoring::{FlightScore, Scorer, SegmentStart};
use crate::world::{World, WorldError};
use neuronav_protocol::px4::Px4Mode;

/// Why a simulation could not be built.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error(transparent)]
    World(#[from] WorldError),
    #[error("invalid scenario: autopilot.{name}: {reason}")]
    Param { name: String, reason: String },
}

/// How [`Sim::run_until`] ended; `t_s` is the simulated time then, s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RunOutcome {
    /// The predicate held.
    Reached { t_s: f64 },
    /// The simulated time limit passed first.
    TimedOut { t_s: f64 },
    /// The timeout was NaN or negative: nothing was run and the predicate was not asked.
    InvalidTimeout { t_s: f64 },
}

impl RunOutcome {
    /// Whether the predicate held.
    pub fn reached(&self) -> bool {
        matches!(self, RunOutcome::Reached { .. })
    }
}

/// One simulated flight.
#[derive(Debug, Clone)]
pub struct Sim {
    scenario: Scenario,
    vehicle: Vehicle,
    autopilot: Autopilot,
    world: World,
    scorer: Scorer,
    steps: u64,
    dt_us: u64,
    dt_s: f64,
    last_motor_command: MotorCommand,
}

/// The autopilot parameters a scenario asks for: PX4 defaults, `MIS_TAKEOFF_ALT` at the
/// scenario's start altitude, then the `[autopilot]` overrides (typed like the table).
pub fn scenario_params(scenario: &Scenario) -> Result<ParamTable, SimError> {
    let mut params = ParamTable::px4_defaults();
    let err = |name: &str, reason: String| SimError::Param { name: name.to_owned(), reason };
    params
        .set("MIS_TAKEOFF_ALT", ParamValue::F32(scenario.start_altitude_m() as f32))
        .map_err(|e| err("MIS_TAKEOFF_ALT", format!("start altitude: {e}")))?;
    for (name, &value) in &scenario.autopilot {
        let typed = match params.get(name) {
            None => return Err(err(name, "no such autopilot parameter".into())),
            Some(ParamValue::I32(_)) => {
                if value.fract() != 0.0 || value.abs() > f64::from(i32::MAX) {
                    return Err(err(name, format!("is an integer parameter, got {value}")));
                }
                ParamValue::I32(value as i32)
            }
            Some(ParamValue::F32(_)) => ParamValue::F32(value as f32),
        };
        params.set(name, typed).map_err(|e: ParamError| err(name, e.to_string()))?;
    }
    Ok(params)
}

impl Sim {
    /// Builds the flight at t = 0: vehicle at rest on the floor at the scenario's start,
    /// autopilot disarmed with the scenario's parameters, gates at their phase.
    pub fn new(scenario: &Scenario) -> Result<Sim, SimError> {
        scenario.validate()?;
        let airframe: Airframe = scenario.airframe()?;
        let params = scenario_params(scenario)?;
        let world = World::new(&scenario.world_config())?;
        let vehicle = Vehicle::new(airframe, VehicleState::at_rest(scenario.start_pos_ned()));
        let autopilot = Autopilot::new(vehicle.airframe(), params);
        let scorer = Scorer::new(
            &scenario.scoring,
            scenario.vehicle.bounding_radius_m,
            &world,
            vehicle.state(),
            0.0,
            vehicle.energy_j(),
        )
        .with_label(&scenario.name, scenario.seed);
        let dt_us = scenario.physics.dt_us();
        Ok(Sim {
            scenario: scenario.clone(),
            vehicle,
            autopilot,
            world,
            scorer,
            steps: 0,
            dt_us,
            dt_s: dt_us as f64 / 1e6,
            last_motor_command: MotorCommand::default(),
        })
    }

    /// Advances one physics step.
    pub fn step(&mut self) {
        let t = self.time_s();
        // The autopilot sees the pack's state of charge, as PX4's battery_status.
        self.autopilot.set_battery_remaining(self.vehicle.battery().remaining);
        self.last_motor_command = self.autopilot.update(t, self.vehicle.state(), self.dt_s);
        self.vehicle.step(&self.last_motor_command, self.dt_s);
        self.steps += 1;
        let t = self.time_s();
        self.world.advance_to(t);
        if self.scorer.config().segment_start == SegmentStart::Offboard
            && !self.scorer.segment_started()
            && self.autopilot.status().mode == Px4Mode::Offboard
        {
            self.scorer.start_segment();
        }
        self.scorer.update(t, self.vehicle.state(), self.vehicle.energy_j(), &self.world);
    }

    /// Steps until `done(self)` holds (checked before the first step and after each) or
    /// `timeout_s` of simulated time has passed (rounded to whole steps). `f64::INFINITY`
    /// means no limit; a NaN or negative timeout gives [`RunOutcome::InvalidTimeout`].
    pub fn run_until(&mut self, timeout_s: f64, mut done: impl FnMut(&Sim) -> bool) -> RunOutcome {
        if timeout_s.is_nan() || timeout_s < 0.0 {
            tracing::warn!(timeout_s, "run_until: timeout must be >= 0 s; nothing run");
            return RunOutcome::InvalidTimeout { t_s: self.time_s() };
        }
        let max_steps = if timeout_s == f64::INFINITY { u64::MAX } else { self.steps_for(timeout_s) };
        let limit = self.steps.saturating_add(max_steps);
        loop {
            if done(self) {
                return RunOutcome::Reached { t_s: self.time_s() };
            }
            if self.steps >= limit {
                return RunOutcome::TimedOut { t_s: self.time_s() };
            }
            self.step();
        }
    }

    /// Steps for `duration_s` of simulated time (rounded to whole steps). A duration that is
    /// not finite or not positive runs nothing.
    pub fn run_for(&mut self, duration_s: f64) {
        for _ in 0..self.steps_for(duration_s) {
            self.step();
        }
    }

    /// Whole steps in `duration_s` (0 unless finite and positive; saturates at `u64::MAX`).
    fn steps_for(&self, duration_s: f64) -> u64 {
        if duration_s.is_finite() && duration_s > 0.0 {
            // A float-to-integer `as` saturates: 1e300 s gives u64::MAX steps.
            (duration_s * 1e6 / self.dt_us as f64).round() as u64
        } else {
            0
        }
    }

    /// Sends a command to the autopilot, stamped with the current time and state.
    pub fn command(&mut self, cmd: AutopilotCommand) -> CommandOutcome {
        let t = self.time_s();
        self.autopilot.handle_command(t, self.vehicle.state(), cmd)
    }

    /// Hands an offboard setpoint to the autopilot, stamped with the current time.
    pub fn set_offboard_setpoint(&mut self, sp: OffboardSetpoint) {
        let t = self.time_s();
        self.autopilot.set_offboard_setpoint(t, sp);
    }

    /// Starts the scored segment now (for `segment_start = "manual"`; no effect once started).
    pub fn mark_segment_start(&mut self) {
        self.scorer.start_segment();
    }

    /// Simulated time, s (exactly `time_us() / 1e6`).
    pub fn time_s(&self) -> f64 {
        self.time_us() as f64 / 1e6
    }

    /// Simulated time, µs.
    pub fn time_us(&self) -> u64 {
        self.steps * self.dt_us
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    pub fn dt_us(&self) -> u64 {
        self.dt_us
    }

    pub fn vehicle(&self) -> &Vehicle {
        &self.vehicle
    }

    pub fn state(&self) -> &VehicleState {
        self.vehicle.state()
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    pub fn autopilot(&self) -> &Autopilot {
        &self.autopilot
    }

    pub fn autopilot_mut(&mut self) -> &mut Autopilot {
        &mut self.autopilot
    }

    /// The motor command applied in the latest step.
    pub fn last_motor_command(&self) -> &MotorCommand {
        &self.last_motor_command
    }

    pub fn scorer(&self) -> &Scorer {
        &self.scorer
    }

    /// The flight's figures so far.
    pub fn score(&self) -> FlightScore {
        self.scorer.score()
    }

    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }
}

// Batch evaluation moves sims across threads.
const _: () = {
    const fn assert_send<T: Send>() {}
    assert_send::<Sim>();
};

#[cfg(test)]
#[path = "sim_tests.rs"]
mod tests;
