//! The simulator's main loop: owns the [`Sim`], paces it with the clock, serves both
//! MAVLink links and feeds the [`StepObserver`]s, until a shutdown future resolves.
//!
//! Each turn of the loop drains the links' input into autopilot commands and setpoints,
//! takes the physics steps the [`Pacer`] says are due, calls every observer after every
//! step, and sends each telemetry stream at the step where it falls due in simulated time.
//! Reads and writes are non-blocking (the sockets' kernel buffers are the only queues), so
//! the loop never waits on a peer; it sleeps only between paced ticks. A turn stops taking
//! steps after [`MAX_TURN`] of wall time, so input and the shutdown signal are served at
//! least that often even when the machine cannot keep the requested pace (the steps left
//! are taken in the next turns, which follow at once, without a tick's sleep; the pacer
//! counts a slip if it falls too far behind). This is a shell:
//! physics and flight logic stay in `sim`, `autopilot` and `vehicle`.

use std::future::Future;
use std::net::SocketAddr;
use std::time::Duration;

use anyhow::Context;
use tokio::time::Instant;
use tracing::info;

use crate::autopilot::{
    AutopilotCommand, CommandOutcome, LandedState, OffboardSetpoint, ParamError, ParamTable, ParamValue,
};
use crate::clock::{ClockMode, Pacer};
use crate::config::RunConfig;
use crate::mavlink::geo::Geodetic;
use crate::mavlink::handler::{AutopilotPort, Handler, HandlerCounters};
use crate::mavlink::link::{Link, LinkCounters};
use crate::mavlink::telemetry::{BatterySnapshot, Landed, Snapshot};
use crate::sim::Sim;

/// Most wall time one turn of the loop spends stepping before it serves input again.
pub const MAX_TURN: Duration = Duration::from_millis(20);

/// Something that runs after every physics step (the Zenoh sensor publisher, recorders).
/// It must be quick: it runs inside the simulation loop.
pub trait StepObserver: Send {
    fn on_step(&mut self, sim: &Sim);
}

/// What a run did, for the log line at exit and for tests.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    pub clock: ClockMode,
    pub steps: u64,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
    /// Simulated seconds per wall second over the run.
    pub realtime_factor: f64,
    /// Times the paced clock fell too far behind and stopped catching up.
    pub clock_slips: u64,
    pub gcs: LinkCounters,
    pub api: LinkCounters,
    pub handler: HandlerCounters,
    /// Electrical energy drawn by the motors since the simulation was built, J (the run's,
    /// for a [`Sim`] that had not been stepped before).
    pub energy_j: f64,
}

impl AutopilotPort for Sim {
    fn command(&mut self, cmd: AutopilotCommand) -> CommandOutcome {
        Sim::command(self, cmd)
    }

    fn set_offboard_setpoint(&mut self, sp: OffboardSetpoint) {
        Sim::set_offboard_setpoint(self, sp)
    }

    fn params(&self) -> &ParamTable {
        self.autopilot().params()
    }

    fn set_param(&mut self, name: &str, value: ParamValue) -> Result<ParamValue, ParamError> {
        self.autopilot_mut().params_mut().set(name, value)
    }

    fn att_frd_to_ned(&self) -> nalgebra::UnitQuaternion<f64> {
        self.state().att_frd_to_ned
    }
}

/// The MAVLink boundary's view of the simulation now.
pub fn snapshot(sim: &Sim) -> Snapshot {
    let st = sim.state();
    let ap = sim.autopilot().status();
    let b = sim.vehicle().battery();
    Snapshot {
        time_us: sim.time_us(),
        pos_ned: st.pos_ned,
        vel_ned: st.vel_ned,
        att_frd_to_ned: st.att_frd_to_ned,
        omega_frd: st.omega_frd,
        armed: ap.armed,
        mode: ap.mode,
        landed: match ap.landed_state {
            LandedState::OnGround => Landed::OnGround,
            LandedState::Takeoff => Landed::Takeoff,
            LandedState::InAir => Landed::InAir,
            LandedState::Landing => Landed::Landing,
        },
        prearm_ok: ap.prearm_ok,
        failsafe: ap.failsafe,
        battery: BatterySnapshot {
            voltage_v: b.voltage_v,
            current_a: b.current_a,
            consumed_mah: b.consumed_mah,
            consumed_j: b.consumed_j,
            remaining: b.remaining,
        },
        home_ned: ap.home_ned,
    }
}

/// A simulator with its links bound, ready to run.
pub struct Runner {
    sim: Sim,
    cfg: RunConfig,
    observers: Vec<Box<dyn StepObserver>>,
    gcs: Link,
    api: Link,
    handler: Handler,
}

impl std::fmt::Debug for Runner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Runner")
            .field("gcs", &self.gcs.local_addr())
            .field("api", &self.api.local_addr())
            .field("observers", &self.observers.len())
            .finish_non_exhaustive()
    }
}

impl Runner {
    /// Binds both links (port 0 picks free ports; see [`Runner::gcs_addr`]).
    pub async fn bind(
        mut sim: Sim,
        cfg: &RunConfig,
        observers: Vec<Box<dyn StepObserver>>,
    ) -> anyhow::Result<Runner> {
        cfg.validate()?;
        let m = &cfg.mavlink;
        // MAV_SYS_ID reports the identity the links use (it is set in the run config).
        let sys_id = ParamValue::I32(i32::from(m.system_id));
        if let Err(e) = sim.autopilot_mut().params_mut().set("MAV_SYS_ID", sys_id) {
            tracing::warn!(error = %e, "MAV_SYS_ID cannot show the configured system id");
        }
        let ids = (m.system_id, m.component_id);
        let uid = 0x4E56_0000_0000_0000 | sim.scenario().seed;
        let gcs = Link::bind("gcs", m.gcs.bind, m.gcs.remote, &[m.api.remote], &m.streams, ids, uid)
            .await
            .with_context(|| format!("binding the GCS link on {}", m.gcs.bind))?;
        let api = Link::bind("api", m.api.bind, m.api.remote, &[m.gcs.remote], &m.streams, ids, uid)
            .await
            .with_context(|| format!("binding the API link on {}", m.api.bind))?;
        let handler = Handler::new(m.system_id, m.component_id, cfg.home);
        Ok(Runner { sim, cfg: cfg.clone(), observers, gcs, api, handler })
    }

    pub fn gcs_addr(&self) -> SocketAddr {
        self.gcs.local_addr()
    }

    pub fn api_addr(&self) -> SocketAddr {
        self.api.local_addr()
    }

    /// Runs until `shutdown` resolves; returns the summary.
    pub async fn run<F: Future>(mut self, shutdown: F) -> anyhow::Result<RunSummary> {
        let clock = &self.cfg.clock;
        let mode = clock.mode;
        let tick = Duration::from_secs_f64(clock.tick_ms / 1e3);
        let mut pacer = Pacer::new(mode, self.sim.time_s(), clock.max_lag_s, clock.afap_batch_steps);
        let log_every = self.cfg.log.counters_interval_s;
        let home: Geodetic = self.cfg.home;
        let start = Instant::now();
        let sim_start_s = self.sim.time_s();
        let steps_start = self.sim.steps();
        let mut next_tick = start + tick;
        let mut next_log_s = log_every;
        info!(clock = %mode, dt_s = self.sim.dt_s(), scenario = %self.sim.scenario().name, "simulation running");
        tokio::pin!(shutdown);
        loop {
            let snap = snapshot(&self.sim);
            self.gcs.poll_input(&mut self.handler, &mut self.sim, &snap, &home);
            self.api.poll_input(&mut self.handler, &mut self.sim, &snap, &home);

            let wall_s = start.elapsed().as_secs_f64();
            let due = pacer.steps_due(wall_s, self.sim.time_s(), self.sim.dt_s());
            let turn_start = Instant::now();
            let mut steps_left = false;
            for k in 0..due {
                if k > 0 && turn_start.elapsed() >= MAX_TURN {
                    steps_left = true;
                    break;
                }
                self.sim.step();
                for o in &mut self.observers {
                    o.on_step(&self.sim);
                }
                let now_us = self.sim.time_us();
                if self.gcs.streams_due(now_us) || self.api.streams_due(now_us) {
                    let snap = snapshot(&self.sim);
                    self.gcs.emit_streams(&snap, &home);
                    self.api.emit_streams(&snap, &home);
                }
            }

            if log_every > 0.0 && wall_s >= next_log_s {
                next_log_s = wall_s + log_every;
                self.log_counters(wall_s, pacer.slips());
            }

            if mode == ClockMode::AsFastAsPossible {
                tokio::select! {
                    biased;
                    _ = &mut shutdown => break,
                    _ = tokio::task::yield_now() => {}
                }
            } else {
                match after_turn(steps_left, &mut next_tick, Instant::now(), tick) {
                    AfterTurn::Yield => tokio::select! {
                        biased;
                        _ = &mut shutdown => break,
                        _ = tokio::task::yield_now() => {}
                    },
                    AfterTurn::SleepUntil(t) => tokio::select! {
                        biased;
                        _ = &mut shutdown => break,
                        _ = tokio::time::sleep_until(t) => {}
                    },
                }
            }
        }
        let wall_time_s = start.elapsed().as_secs_f64();
        let sim_time_s = self.sim.time_s() - sim_start_s;
        let summary = RunSummary {
            clock: mode,
            steps: self.sim.steps() - steps_start,
            sim_time_s,
            wall_time_s,
            realtime_factor: if wall_time_s > 0.0 { sim_time_s / wall_time_s } else { 0.0 },
            clock_slips: pacer.slips(),
            gcs: self.gcs.counters(),
            api: self.api.counters(),
            handler: self.handler.counters,
            energy_j: self.sim.vehicle().energy_j(),
        };
        Ok(summary)
    }

    fn log_counters(&self, wall_s: f64, slips: u64) {
        let (g, a, h) = (self.gcs.counters(), self.api.counters(), self.handler.counters);
        info!(
            wall_s,
            sim_s = self.sim.time_s(),
            gcs_peer = %self.gcs.remote_addr(),
            api_peer = %self.api.remote_addr(),
            rx_frames = g.decode.frames_ok + a.decode.frames_ok,
            tx_messages = g.messages_sent + a.messages_sent,
            send_errors = g.send_errors + a.send_errors,
            recv_errors = g.recv_errors + a.recv_errors,
            garbage_bytes = g.decode.garbage_bytes + a.decode.garbage_bytes,
            bad_crc = g.decode.bad_crc + a.decode.bad_crc,
            unknown_messages = g.decode.unknown_messages + a.decode.unknown_messages,
            malformed = g.decode.malformed + a.decode.malformed,
            truncated = g.decode.truncated + a.decode.truncated,
            foreign_target = h.foreign_target,
            commands = h.commands,
            commands_unsupported = h.commands_unsupported,
            setpoints = h.setpoints_accepted,
            setpoints_rejected = h.setpoints_rejected,
            param_errors = h.param_errors,
            param_lists_refused = h.param_lists_refused,
            clock_slips = slips,
            "mavlink counters"
        );
    }
}

/// How a paced loop waits after a turn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum AfterTurn {
    /// Steps are still due (the turn hit [`MAX_TURN`]): serve other tasks, then go on at once.
    Yield,
    /// Caught up: sleep until the next tick.
    SleepUntil(Instant),
}

/// The wait after a paced turn. A turn that stopped at [`MAX_TURN`] with steps left only
/// yields: sleeping a tick there would cap a machine that can only just keep the pace at
/// `MAX_TURN / (MAX_TURN + tick)` of its speed (~90 % with 2 ms ticks, which tokio rounds up
/// to whole ms). Otherwise the loop sleeps until `next_tick` (re-anchored to `now + tick` when
/// it has passed), and the tick after that is scheduled.
fn after_turn(steps_left: bool, next_tick: &mut Instant, now: Instant, tick: Duration) -> AfterTurn {
    if steps_left {
        *next_tick = now + tick;
        return AfterTurn::Yield;
    }
    if *next_tick <= now {
        *next_tick = now + tick;
    }
    let wake = *next_tick;
    *next_tick += tick;
    AfterTurn::SleepUntil(wake)
}

/// Binds the links and runs until `shutdown` resolves.
pub async fn run<F: Future>(
    sim: Sim,
    cfg: &RunConfig,
    observers: Vec<Box<dyn StepObserver>>,
    shutdown: F,
) -> anyhow::Result<RunSummary> {
    Runner::bind(sim, cfg, observers).await?.run(shutdown).await
}

#[cfg(test)]
#[path = "runner_tests.rs"]
mod tests;
