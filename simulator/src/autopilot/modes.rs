//! What each flight mode flies: the navigator. Given the mode, the vehicle state and home,
//! it produces the controller's [`TrajectorySetpoint`] and reports milestones (takeoff
//! altitude reached). Takeoff climbs at `MPC_TKO_SPEED` to the takeoff altitude; Hold keeps
//! the point where the vehicle can stop; Land descends at the `MPC_LAND_*` profile; Return
//! climbs to `RTL_RETURN_ALT`, flies home at `MPC_XY_CRUISE`, descends to
//! `RTL_DESCEND_ALT`, waits `RTL_LAND_DELAY` and lands. Offboard passes the companion's
//! setpoint through.
//!
//! Moves are flown as a [`Carrot`]: a position setpoint with velocity and (smoothed)
//! acceleration feed-forward that travels in a straight line to the goal, speeding up at the
//! mode's acceleration limit (`MPC_ACC_HOR`, `MPC_ACC_UP_MAX`, `MPC_ACC_DOWN_MAX`) and
//! braking gently enough to stop at the goal without overshoot. It slows down and waits when
//! it gets too far ahead of the vehicle. On the ground and during the takeoff ramp a takeoff
//! is a plain climb-rate setpoint; its carrot starts from the vehicle once the ramp is over.
//! Hold, Land and Return entered at speed first [`Brake`]: the setpoint follows the vehicle's
//! own path, decelerating at the acceleration limits, to the point where it can stop.

use nalgebra::{Vector2, Vector3};

use crate::vehicle::VehicleState;

use super::control::attitude::yaw_of;
use super::control::{AttitudeTarget, TrajectorySetpoint};
use super::offboard::OffboardSetpoint;
use super::params::{Param, ParamTable};

/// Horizontal arrival radius above home, m (bounded by `NAV_ACC_RAD`).
const HOME_ARRIVAL_M: f64 = 1.0;

/// Phases of a return.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RtlPhase {
    Climb,
    Return,
    Descend,
    Loiter { until_s: f64 },
    Land,
}

/// The navigator's current task.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Task {
    /// Hold `point` (Hold), after braking to it.
    Hold { point: Vector3<f64>, yaw: f64, brake: Option<Brake> },
    /// Climb to `target` along `carrot`.
    Takeoff { target: Vector3<f64>, carrot: Carrot, yaw: f64 },
    /// Descend above `xy`, after braking to it.
    Land { xy: Vector2<f64>, yaw: f64, brake: Option<Brake> },
    /// Return to launch, after braking.
    Rtl { phase: RtlPhase, carrot: Carrot, goal: Vector3<f64>, yaw: f64, brake: Option<Brake> },
    /// Fly the offboard setpoint; `yaw` is the held (or yaw-rate integrated) heading.
    Offboard { yaw: f64 },
    /// Fly to `goal` along `carrot` at up to `speed_m_s` along the path (`ground_speed_m_s`
    /// horizontally), after braking, and hold there (Hold mode after a reposition).
    Goto {
        carrot: Carrot,
        goal: Vector3<f64>,
        yaw: f64,
        speed_m_s: f64,
        ground_speed_m_s: f64,
        brake: Option<Brake>,
    },
}

/// A milestone the autopilot acts on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NavEvent {
    /// Takeoff altitude reached: switch to Hold at this point.
    TakeoffDone { hold_point: Vector3<f64>, yaw: f64 },
}

/// One navigator step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NavOutput {
    pub sp: TrajectorySetpoint,
    /// Auto mode (the auto descent rate applies).
    pub auto_mode: bool,
    /// The mode's own cruise speed, if not `MPC_XY_CRUISE`, m/s.
    pub cruise_m_s: Option<f64>,
    /// An offboard attitude target to fly instead of `sp`.
    pub attitude: Option<AttitudeTarget>,
    /// Climbing out after takeoff (reported as `MAV_LANDED_STATE_TAKEOFF`).
    pub taking_off: bool,
    /// Descending to land (reported as `MAV_LANDED_STATE_LANDING`).
    pub landing: bool,
    pub event: Option<NavEvent>,
}

/// Below this speed (m/s, horizontal or vertical) a mode starts where the vehicle is,
/// without braking.
const BRAKE_MIN_SPEED_M_S: f64 = 0.05;

/// A stop along one axis from speed `v0` (m/s): the deceleration ramps up at `jerk` (m/s³)
/// to `acc` (m/s²), holds, and ramps down to reach rest (an S-curve, symmetric in time, so
/// its distance is `v0·T/2`); a short stop never reaches `acc`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct StopProfile {
    v0: f64,
    jerk: f64,
    /// Peak deceleration, m/s².
    peak: f64,
    /// Duration of each ramp and of the constant part, s.
    t_ramp: f64,
    t_const: f64,
}

impl StopProfile {
    fn new(v0: f64, acc: f64, jerk: f64) -> Self {
        let (acc, jerk) = (acc.max(0.1), jerk.max(0.1));
        let peak = acc.min((v0 * jerk).sqrt());
        let t_ramp = peak / jerk;
        let t_const = if peak > 0.0 { (v0 / peak - t_ramp).max(0.0) } else { 0.0 };
        Self { v0, jerk, peak, t_ramp, t_const }
    }

    fn duration_s(&self) -> f64 {
        2.0 * self.t_ramp + self.t_const
    }

    fn distance_m(&self) -> f64 {
        0.5 * self.v0 * self.duration_s()
    }

    /// Distance, speed and deceleration `t` into the stop.
    fn at(&self, t: f64) -> (f64, f64, f64) {
        let (j, p, t1) = (self.jerk, self.peak, self.t_ramp);
        let total = self.duration_s();
        if t <= 0.0 {
            (0.0, self.v0, 0.0)
        } else if t < t1 {
            (self.v0 * t - j * t.powi(3) / 6.0, self.v0 - 0.5 * j * t * t, j * t)
        } else if t < t1 + self.t_const {
            let (d1, v1) = (self.v0 * t1 - j * t1.powi(3) / 6.0, self.v0 - 0.5 * j * t1 * t1);
            let u = t - t1;
            (d1 + v1 * u - 0.5 * p * u * u, v1 - p * u, p)
        } else if t < total {
            // Mirror of the first ramp, counted from the end.
            let r = total - t;
            (self.distance_m() - j * r.powi(3) / 6.0, 0.5 * j * r * r, j * r)
        } else {
            (self.distance_m(), 0.0, 0.0)
        }
    }
}

/// Stopping from the velocity a mode is entered with: the setpoint moves on along the
/// vehicle's path and comes to rest at the stopping point, with velocity and acceleration
/// feed-forward, as PX4's auto modes do. Horizontally it decelerates at up to `MPC_ACC_HOR`,
/// vertically at up to `MPC_ACC_UP_MAX` when climbing or `MPC_ACC_DOWN_MAX` when descending
/// (the limit of the direction of motion, as PX4), the deceleration ramping at
/// `MPC_JERK_AUTO`: a step in it would leave the vehicle behind (it tilts at a finite rate)
/// and carry it past the point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Brake {
    start: Vector3<f64>,
    /// Unit direction of the horizontal motion and its stop.
    dir_h: Vector2<f64>,
    horizontal: StopProfile,
    /// Direction of the vertical motion (NED, +1 down) and its stop.
    sign_z: f64,
    vertical: StopProfile,
    elapsed_s: f64,
}

impl Brake {
    /// A stop from `state`'s velocity (its vertical part only if `vertical`); `None` when the
    /// vehicle is (nearly) at rest.
    pub fn new(state: &VehicleState, params: &ParamTable, vertical: bool) -> Option<Self> {
        let v = state.vel_ned;
        let speed_h = v.xy().norm();
        let vel_z = if vertical { v.z } else { 0.0 };
        if !(speed_h.is_finite() && vel_z.is_finite())
            || (speed_h < BRAKE_MIN_SPEED_M_S && vel_z.abs() < BRAKE_MIN_SPEED_M_S)
        {
            return None;
        }
        let jerk = params.f(Param::MPC_JERK_AUTO);
        let acc_z =
            if vel_z < 0.0 { params.f(Param::MPC_ACC_UP_MAX) } else { params.f(Param::MPC_ACC_DOWN_MAX) };
        Some(Brake {
            start: state.pos_ned,
            dir_h: if speed_h > 0.0 { v.xy() / speed_h } else { Vector2::zeros() },
            horizontal: StopProfile::new(speed_h, params.f(Param::MPC_ACC_HOR), jerk),
            sign_z: vel_z.signum(),
            vertical: StopProfile::new(vel_z.abs(), acc_z, jerk),
            elapsed_s: 0.0,
        })
    }

    /// Position, velocity and acceleration setpoints `t` into the stop.
    fn at(&self, t: f64) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let (d_h, s_h, a_h) = self.horizontal.at(t);
        let (d_z, s_z, a_z) = self.vertical.at(t);
        let along = |h: f64, z: f64| Vector3::new(self.dir_h.x * h, self.dir_h.y * h, self.sign_z * z);
        (self.start + along(d_h, d_z), along(s_h, s_z), -along(a_h, a_z))
    }

    /// Where the stop ends.
    pub fn end(&self) -> Vector3<f64> {
        self.at(f64::INFINITY).0
    }

    /// Advances the stop by `dt`: position, velocity and acceleration setpoints, or `None`
    /// once the vehicle is meant to be at rest at [`Brake::end`].
    pub fn step(&mut self, dt: f64) -> Option<(Vector3<f64>, Vector3<f64>, Vector3<f64>)> {
        self.elapsed_s += dt;
        let t_end = self.horizontal.duration_s().max(self.vertical.duration_s());
        (self.elapsed_s < t_end).then(|| self.at(self.elapsed_s))
    }
}

/// The setpoint of a [`Brake`] step.
fn braking_sp(pos: Vector3<f64>, vel: Vector3<f64>, acc: Vector3<f64>, yaw: f64) -> TrajectorySetpoint {
    TrajectorySetpoint { pos_ned: pos, vel_ned: vel, acc_ned: acc, yaw_rad: yaw, yaw_rate_rad_s: 0.0 }
}

/// Lowest height above home a vertical stop may end at, m: a descent that cannot stop above
/// it is left to the position loop at the current height (its full authority), so that a
/// Hold near the ground does not press into it.
const BRAKE_FLOOR_M: f64 = 0.3;

/// A stop from `state`'s velocity (see [`Brake`]) whose vertical part ends at least
/// [`BRAKE_FLOOR_M`] above `home`, or is dropped.
fn brake_above_floor(state: &VehicleState, home: &Vector3<f64>, params: &ParamTable) -> Option<Brake> {
    let brake = Brake::new(state, params, true)?;
    if brake.end().z > home.z - BRAKE_FLOOR_M && state.vel_ned.z > 0.0 {
        return Brake::new(state, params, false);
    }
    Some(brake)
}

/// Start holding: brake to where the vehicle can stop, then hold there.
pub fn hold_task(state: &VehicleState, home: &Vector3<f64>, params: &ParamTable) -> Task {
    let brake = brake_above_floor(state, home, params);
    Task::Hold { point: brake.map_or(state.pos_ned, |b| b.end()), yaw: yaw_of(&state.att_frd_to_ned), brake }
}

/// Start a takeoff to `altitude_m` above `home` (raised to `MIS_TAKEOFF_ALT`).
pub fn takeoff_task(
    state: &VehicleState,
    home: &Vector3<f64>,
    altitude_m: Option<f64>,
    params: &ParamTable,
) -> Task {
    let min_alt = params.f(Param::MIS_TAKEOFF_ALT);
    let alt = altitude_m.filter(|a| a.is_finite()).map_or(min_alt, |a| a.max(min_alt));
    // Already higher: the takeoff is done where the vehicle is.
    let target_z = (home.z - alt).min(state.pos_ned.z);
    Task::Takeoff {
        target: Vector3::new(state.pos_ned.x, state.pos_ned.y, target_z),
        carrot: Carrot::at(state.pos_ned),
        yaw: yaw_of(&state.att_frd_to_ned),
    }
}

/// Start landing: brake horizontally to where the vehicle can stop and descend there (the
/// landing's descent rate applies from the start).
pub fn land_task(state: &VehicleState, params: &ParamTable) -> Task {
    let brake = Brake::new(state, params, false);
    Task::Land {
        xy: brake.map_or(state.pos_ned, |b| b.end()).xy(),
        yaw: yaw_of(&state.att_frd_to_ned),
        brake,
    }
}

/// Start a return to `home`: brake, then climb from where the vehicle stopped; on the ground
/// it just lands (and so disarms).
pub fn rtl_task(state: &VehicleState, home: &Vector3<f64>, landed: bool, params: &ParamTable) -> Task {
    let brake = if landed { None } else { brake_above_floor(state, home, params) };
    let stop = brake.map_or(state.pos_ned, |b| b.end());
    let climb_z = (home.z - params.f(Param::RTL_RETURN_ALT)).min(stop.z);
    Task::Rtl {
        phase: if landed { RtlPhase::Land } else { RtlPhase::Climb },
        carrot: Carrot::at(stop),
        goal: Vector3::new(stop.x, stop.y, climb_z),
        yaw: yaw_of(&state.att_frd_to_ned),
        brake,
    }
}

/// Start a reposition to `target_ned` (NaN components: where the vehicle would stop) at the
/// ground speed `speed_m_s` (default `MPC_XY_CRUISE`, at most `MPC_XY_VEL_MAX`), facing
/// `yaw_rad` (default: as now). A vehicle already moving towards the goal (a new "go here"
/// while flying to the last one) carries its speed into the move; otherwise it brakes first.
pub fn goto_task(
    state: &VehicleState,
    home: &Vector3<f64>,
    target_ned: &Vector3<f64>,
    yaw_rad: Option<f64>,
    speed_m_s: Option<f64>,
    params: &ParamTable,
) -> Task {
    let brake = brake_above_floor(state, home, params);
    let stop = brake.map_or(state.pos_ned, |b| b.end());
    let goal = Vector3::from_fn(|i, _| if target_ned[i].is_finite() { target_ned[i] } else { stop[i] });
    let ground_speed =
        speed_m_s.unwrap_or_else(|| params.f(Param::MPC_XY_CRUISE)).min(params.f(Param::MPC_XY_VEL_MAX));
    let to_goal = goal - state.pos_ned;
    let dir = if to_goal.norm() > 1e-9 { to_goal / to_goal.norm() } else { Vector3::zeros() };
    let towards = state.vel_ned.dot(&dir);
    let (carrot, brake) = if towards > 0.0 && towards.is_finite() {
        (Carrot { pos: state.pos_ned, speed: towards, accel: Vector3::zeros() }, None)
    } else {
        (Carrot::at(stop), brake)
    };
    let path = goal - carrot.pos;
    Task::Goto {
        carrot,
        goal,
        yaw: yaw_rad.filter(|y| y.is_finite()).unwrap_or_else(|| yaw_of(&state.att_frd_to_ned)),
        speed_m_s: path_speed(&path, ground_speed, params),
        ground_speed_m_s: ground_speed,
        brake,
    }
}

/// Speed along the straight line `path` that flies `ground_speed` horizontally, within the
/// climb (`MPC_Z_VEL_MAX_UP`) or auto descent (`MPC_Z_V_AUTO_DN`) rate vertically.
fn path_speed(path: &Vector3<f64>, ground_speed: f64, params: &ParamTable) -> f64 {
    let len = path.norm();
    if len < 1e-9 {
        return ground_speed;
    }
    let (horizontal, vertical) = (path.xy().norm() / len, path.z.abs() / len);
    let vz_max =
        if path.z < 0.0 { params.f(Param::MPC_Z_VEL_MAX_UP) } else { params.f(Param::MPC_Z_V_AUTO_DN) };
    let by_ground = if horizontal > 1e-9 { ground_speed / horizontal } else { f64::INFINITY };
    let by_vertical = if vertical > 1e-9 { vz_max / vertical } else { f64::INFINITY };
    by_ground.min(by_vertical)
}

/// Descent rate of the landing profile at `alt_m` above home.
pub fn land_speed(alt_m: f64, params: &ParamTable) -> f64 {
    let slow = params.f(Param::MPC_LAND_SPEED);
    let fast = params.f(Param::MPC_Z_V_AUTO_DN).max(slow);
    let (a1, a2) = (params.f(Param::MPC_LAND_ALT1), params.f(Param::MPC_LAND_ALT2));
    if alt_m <= a2 || a1 <= a2 {
        if alt_m <= a2 { slow } else { fast }
    } else if alt_m >= a1 {
        fast
    } else {
        slow + (fast - slow) * (alt_m - a2) / (a1 - a2)
    }
}

/// The carrot slows down when it leads the vehicle by more than this, m ...
const LEAD_SLOW_M: f64 = 1.0;
/// ... and waits when it leads by this much, m.
const LEAD_STOP_M: f64 = 2.0;
/// The carrot reaches its goal even when the vehicle is there first: it brakes as if the
/// vehicle were at least this far from the goal, m.
const CREEP_M: f64 = 0.05;
/// The carrot is at its goal once this close, m.
const ARRIVAL_M: f64 = 0.001;
/// Share of the acceleration limit a carrot plans to brake with.
const BRAKE_SHARE: f64 = 0.3;
/// Time constant that smooths the carrot's acceleration into a feed-forward, s.
const ACCEL_FF_SMOOTHING_S: f64 = 0.25;

/// A setpoint travelling in a straight line to a goal: the auto modes' trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Carrot {
    /// Where the setpoint is, local NED, m.
    pub pos: Vector3<f64>,
    /// How fast it travels towards the goal, m/s.
    pub speed: f64,
    /// Acceleration feed-forward: the carrot's acceleration, smoothed, NED, m/s².
    pub accel: Vector3<f64>,
}

/// Limits of one carrot move.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CarrotLimits {
    pub speed_m_s: f64,
    pub acc_m_s2: f64,
}

impl Carrot {
    /// A carrot at rest at `pos`.
    pub fn at(pos: Vector3<f64>) -> Self {
        Self { pos, speed: 0.0, accel: Vector3::zeros() }
    }

    /// Travel towards `goal` for `dt`: speed up at the acceleration limit to the speed
    /// limit and brake in time to stop at the goal. It slows down and waits when it leads
    /// the vehicle at `pos` by more than [`LEAD_SLOW_M`]. Returns the velocity and
    /// acceleration feed-forward.
    pub fn advance(
        &mut self,
        goal: &Vector3<f64>,
        pos: &Vector3<f64>,
        lim: &CarrotLimits,
        dt: f64,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let to_goal = goal - self.pos;
        let dist = to_goal.norm();
        let acc = lim.acc_m_s2.max(0.1);
        let dir = if dist > 1e-9 { to_goal / dist } else { Vector3::zeros() };
        let lead = (self.pos - pos).dot(&dir);
        let follow = ((LEAD_STOP_M - lead) / (LEAD_STOP_M - LEAD_SLOW_M)).clamp(0.0, 1.0);
        // Brake for the goal from whichever is closer to it, carrot or vehicle (the carrot
        // still creeps the last few centimetres), at a share of the acceleration limit: the
        // rest is left to the position loop, to take up the vehicle's lag and its velocity
        // integrator letting go of the drag it compensated.
        let brake_dist = dist.min((goal - pos).dot(&dir).max(0.0) + CREEP_M);
        let stop_speed = (2.0 * BRAKE_SHARE * acc * brake_dist).sqrt();
        let target = lim.speed_m_s.max(0.0).min(stop_speed) * follow;
        let speed = target.min(self.speed + acc * dt);
        if dt > 0.0 {
            let raw = dir * ((speed - self.speed) / dt).clamp(-2.0 * acc, acc);
            self.accel += (raw - self.accel) * (dt / ACCEL_FF_SMOOTHING_S.max(dt));
        }
        self.speed = speed;
        let step = self.speed * dt;
        if step >= dist || dist - step < ARRIVAL_M {
            self.pos = *goal;
            self.speed = 0.0;
        } else {
            self.pos += dir * step;
        }
        (dir * self.speed, self.accel)
    }
}

/// Limits of a move at the `speed` and `acc` parameters.
fn carrot_limits(params: &ParamTable, speed: Param, acc: Param) -> CarrotLimits {
    CarrotLimits { speed_m_s: params.f(speed), acc_m_s2: params.f(acc) }
}

fn landing_sp(
    xy: Vector2<f64>,
    yaw: f64,
    state: &VehicleState,
    home: &Vector3<f64>,
    params: &ParamTable,
) -> TrajectorySetpoint {
    let vz = land_speed(home.z - state.pos_ned.z, params);
    TrajectorySetpoint {
        pos_ned: Vector3::new(xy.x, xy.y, f64::NAN),
        vel_ned: Vector3::new(0.0, 0.0, vz),
        acc_ned: Vector3::zeros(),
        yaw_rad: yaw,
        yaw_rate_rad_s: 0.0,
    }
}

impl Task {
    /// One navigator step. `on_ground` is true while the vehicle is landed or in its takeoff
    /// ramp: a takeoff then asks for a climb rate and its carrot waits with the vehicle.
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &mut self,
        dt_s: f64,
        t_s: f64,
        on_ground: bool,
        state: &VehicleState,
        home: &Vector3<f64>,
        offboard: Option<&OffboardSetpoint>,
        params: &ParamTable,
    ) -> NavOutput {
        let mut out = NavOutput {
            sp: TrajectorySetpoint::hold(state.pos_ned, yaw_of(&state.att_frd_to_ned)),
            auto_mode: true,
            cruise_m_s: None,
            attitude: None,
            taking_off: false,
            landing: false,
            event: None,
        };
        match self {
            Task::Hold { point, yaw, brake } => {
                out.sp = match brake.as_mut().and_then(|b| b.step(dt_s)) {
                    Some((pos, vel, acc)) => braking_sp(pos, vel, acc, *yaw),
                    None => {
                        *brake = None;
                        TrajectorySetpoint::hold(*point, *yaw)
                    }
                };
            }
            Task::Takeoff { target, carrot, yaw } => {
                let speed = params.f(Param::MPC_TKO_SPEED);
                out.taking_off = true;
                if on_ground && carrot.pos != *target {
                    // Climb-rate takeoff (the autopilot ramps it), never faster than the
                    // carrot could stop for; the carrot starts from the vehicle, at its
                    // climb rate, once the ramp is over.
                    let to_go = (state.pos_ned.z - target.z).max(0.0);
                    let brake = BRAKE_SHARE * params.f(Param::MPC_ACC_UP_MAX).max(0.1);
                    let climb = speed.min((2.0 * brake * to_go).sqrt());
                    *carrot = Carrot {
                        pos: Vector3::new(target.x, target.y, state.pos_ned.z),
                        speed: (-state.vel_ned.z).clamp(0.0, climb),
                        accel: Vector3::zeros(),
                    };
                    out.sp = TrajectorySetpoint {
                        pos_ned: Vector3::new(target.x, target.y, f64::NAN),
                        vel_ned: Vector3::new(0.0, 0.0, -climb),
                        ..TrajectorySetpoint::hold(*target, *yaw)
                    };
                    return out;
                }
                let lim = carrot_limits(params, Param::MPC_TKO_SPEED, Param::MPC_ACC_UP_MAX);
                let (vel, acc) = carrot.advance(target, &state.pos_ned, &lim, dt_s);
                out.sp = TrajectorySetpoint {
                    vel_ned: vel,
                    acc_ned: acc,
                    ..TrajectorySetpoint::hold(carrot.pos, *yaw)
                };
                let reached = (state.pos_ned.z - target.z).abs() < params.f(Param::NAV_MC_ALT_RAD);
                if reached && carrot.pos == *target {
                    out.event = Some(NavEvent::TakeoffDone { hold_point: *target, yaw: *yaw });
                }
            }
            Task::Land { xy, yaw, brake } => {
                out.sp = landing_sp(*xy, *yaw, state, home, params);
                out.landing = true;
                match brake.as_mut().and_then(|b| b.step(dt_s)) {
                    Some((pos, vel, acc)) => {
                        (out.sp.pos_ned.x, out.sp.pos_ned.y) = (pos.x, pos.y);
                        (out.sp.vel_ned.x, out.sp.vel_ned.y) = (vel.x, vel.y);
                        (out.sp.acc_ned.x, out.sp.acc_ned.y) = (acc.x, acc.y);
                    }
                    None => *brake = None,
                }
            }
            Task::Rtl { brake: brake @ Some(_), yaw, .. } => {
                match brake.as_mut().and_then(|b| b.step(dt_s)) {
                    Some((pos, vel, acc)) => out.sp = braking_sp(pos, vel, acc, *yaw),
                    None => {
                        *brake = None;
                        return self.step(dt_s, t_s, on_ground, state, home, offboard, params);
                    }
                }
            }
            Task::Rtl { phase, carrot, goal, yaw, brake: None } => {
                let (next, (vel, acc)) = rtl_step(phase, carrot, goal, dt_s, t_s, state, home, params);
                if let Some(p) = next {
                    *phase = p;
                }
                if *phase == RtlPhase::Land {
                    out.sp = landing_sp(goal.xy(), *yaw, state, home, params);
                    out.landing = true;
                } else {
                    out.sp = TrajectorySetpoint {
                        vel_ned: vel,
                        acc_ned: acc,
                        ..TrajectorySetpoint::hold(carrot.pos, *yaw)
                    };
                }
            }
            Task::Goto { brake: brake @ Some(_), yaw, .. } => match brake.as_mut().and_then(|b| b.step(dt_s))
            {
                Some((pos, vel, acc)) => out.sp = braking_sp(pos, vel, acc, *yaw),
                None => {
                    *brake = None;
                    return self.step(dt_s, t_s, on_ground, state, home, offboard, params);
                }
            },
            Task::Goto { carrot, goal, yaw, speed_m_s, ground_speed_m_s, brake: None } => {
                out.cruise_m_s = Some(*ground_speed_m_s);
                let lim = CarrotLimits { speed_m_s: *speed_m_s, acc_m_s2: params.f(Param::MPC_ACC_HOR) };
                let (vel, acc) = carrot.advance(goal, &state.pos_ned, &lim, dt_s);
                out.sp = TrajectorySetpoint {
                    vel_ned: vel,
                    acc_ned: acc,
                    ..TrajectorySetpoint::hold(carrot.pos, *yaw)
                };
            }
            Task::Offboard { yaw } => {
                out.auto_mode = false;
                if let Some(att) = offboard.and_then(|sp| sp.attitude) {
                    // The heading to keep if a position or velocity setpoint follows.
                    *yaw = yaw_of(&state.att_frd_to_ned);
                    out.attitude = Some(att);
                } else if let Some(sp) = offboard {
                    if sp.yaw_rad.is_none()
                        && let Some(rate) = sp.yaw_rate_rad_s
                    {
                        *yaw = wrap_pi(*yaw + rate * dt_s);
                    } else if let Some(y) = sp.yaw_rad {
                        *yaw = y;
                    }
                    out.sp = sp.to_trajectory(*yaw);
                }
            }
        }
        out
    }
}

#[allow(clippy::too_many_arguments)]
fn rtl_step(
    phase: &RtlPhase,
    carrot: &mut Carrot,
    goal: &mut Vector3<f64>,
    dt_s: f64,
    t_s: f64,
    state: &VehicleState,
    home: &Vector3<f64>,
    params: &ParamTable,
) -> (Option<RtlPhase>, (Vector3<f64>, Vector3<f64>)) {
    let alt_rad = params.f(Param::NAV_MC_ALT_RAD);
    let mut fly = |speed: Param, acc: Param| {
        carrot.advance(goal, &state.pos_ned, &carrot_limits(params, speed, acc), dt_s)
    };
    match *phase {
        RtlPhase::Climb => {
            let ff = fly(Param::MPC_Z_VEL_MAX_UP, Param::MPC_ACC_UP_MAX);
            if carrot.pos == *goal && (state.pos_ned.z - goal.z).abs() < alt_rad {
                *goal = Vector3::new(home.x, home.y, goal.z);
                return (Some(RtlPhase::Return), ff);
            }
            (None, ff)
        }
        RtlPhase::Return => {
            let ff = fly(Param::MPC_XY_CRUISE, Param::MPC_ACC_HOR);
            let radius = params.f(Param::NAV_ACC_RAD).min(HOME_ARRIVAL_M);
            if carrot.pos == *goal && (state.pos_ned.xy() - goal.xy()).norm() < radius {
                let descend_z = (home.z - params.f(Param::RTL_DESCEND_ALT)).max(goal.z);
                *goal = Vector3::new(goal.x, goal.y, descend_z);
                return (Some(RtlPhase::Descend), ff);
            }
            (None, ff)
        }
        RtlPhase::Descend => {
            let ff = fly(Param::MPC_Z_V_AUTO_DN, Param::MPC_ACC_DOWN_MAX);
            if carrot.pos == *goal && (state.pos_ned.z - goal.z).abs() < alt_rad {
                let delay = params.f(Param::RTL_LAND_DELAY);
                let until_s = if delay < 0.0 { f64::INFINITY } else { t_s + delay };
                return (Some(RtlPhase::Loiter { until_s }), ff);
            }
            (None, ff)
        }
        RtlPhase::Loiter { until_s } => {
            // At the goal: the carrot stays, its acceleration feed-forward fades out.
            let ff = fly(Param::MPC_XY_CRUISE, Param::MPC_ACC_HOR);
            (if t_s >= until_s { Some(RtlPhase::Land) } else { None }, ff)
        }
        RtlPhase::Land => (None, (Vector3::zeros(), Vector3::zeros())),
    }
}

/// Angle wrapped to (-π, π].
pub fn wrap_pi(a: f64) -> f64 {
    let w = (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI;
    if w <= -std::f64::consts::PI { w + 2.0 * std::f64::consts::PI } else { w }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn land_speed_profile() {
        let p = ParamTable::px4_defaults();
        assert!((land_speed(1.0, &p) - 0.7).abs() < 1e-6);
        assert!((land_speed(20.0, &p) - 1.5).abs() < 1e-6);
        let mid = land_speed(7.5, &p);
        assert!((mid - 1.1).abs() < 1e-6);
    }

    #[test]
    fn takeoff_target_uses_mis_takeoff_alt() {
        let p = ParamTable::px4_defaults();
        let s = VehicleState::at_rest(Vector3::new(1.0, 2.0, 0.0));
        let home = Vector3::zeros();
        for (req, want) in [(None, -2.5), (Some(f64::NAN), -2.5), (Some(1.0), -2.5), (Some(4.0), -4.0)] {
            match takeoff_task(&s, &home, req, &p) {
                Task::Takeoff { target, .. } => {
                    assert_eq!(target, Vector3::new(1.0, 2.0, want), "{req:?}")
                }
                t => panic!("{t:?}"),
            }
        }
    }

    const LIM: CarrotLimits = CarrotLimits { speed_m_s: 5.0, acc_m_s2: 3.0 };

    #[test]
    fn carrot_speeds_up_cruises_and_stops_at_the_goal_within_its_limits() {
        let goal = Vector3::new(20.0, 0.0, -5.0);
        let mut c = Carrot::at(Vector3::new(0.0, 0.0, -5.0));
        let (mut max_speed, mut max_acc, mut max_jerk, mut max_dv) = (0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64);
        let (mut prev_vel, mut prev_acc) = (Vector3::zeros(), Vector3::zeros());
        let mut steps = 0;
        while c.pos != goal && steps < 100_000 {
            // A vehicle sitting on the carrot.
            let pos = c.pos;
            let (vel, acc) = c.advance(&goal, &pos, &LIM, 0.001);
            assert!(vel.y == 0.0 && vel.z == 0.0 && vel.x >= 0.0 && acc.y == 0.0 && acc.z == 0.0);
            max_speed = max_speed.max(vel.x);
            max_acc = max_acc.max(acc.x.abs());
            if vel.x > 0.2 {
                max_dv = max_dv.max((vel - prev_vel).norm() / 0.001);
            }
            max_jerk = max_jerk.max((acc - prev_acc).norm() / 0.001);
            (prev_vel, prev_acc) = (vel, acc);
            steps += 1;
        }
        let t = f64::from(steps) * 0.001;
        assert_eq!(c.pos, goal);
        assert!((max_speed - 5.0).abs() < 1e-9, "{max_speed}");
        assert!(max_dv <= 3.0 + 1e-6, "speed changes at most at the acceleration limit: {max_dv}");
        assert!(max_acc <= 3.0 + 1e-9, "{max_acc}");
        assert!(max_jerk <= 3.0 * 3.0 / ACCEL_FF_SMOOTHING_S + 1e-6, "smooth feed-forward: {max_jerk}");
        assert!(prev_vel.norm() < 0.1, "arrives at rest: {prev_vel}");
        // 20 m at 5 m/s: speeding up at 3 m/s² (1.67 s, 4.2 m), cruising (0.39 s, 1.9 m)
        // and braking at 0.9 m/s² (5.56 s, 13.9 m): 7.6 s.
        assert!((t - 7.6).abs() < 0.1, "{t}");
        // At the goal the feed-forward fades out.
        let (vel, acc) = c.advance(&goal, &goal, &LIM, 0.001);
        assert_eq!(vel, Vector3::zeros());
        assert!(acc.norm() <= prev_acc.norm());
    }

    #[test]
    fn carrot_waits_for_the_vehicle() {
        let goal = Vector3::new(0.0, 0.0, -10.0);
        let mut c = Carrot::at(Vector3::zeros());
        let pos = Vector3::zeros();
        for _ in 0..20_000 {
            c.advance(&goal, &pos, &LIM, 0.001);
            assert!(c.pos.z >= -LEAD_STOP_M, "{c:?}");
        }
        assert!(c.pos.z < -LEAD_SLOW_M, "{c:?}");
        assert!(c.speed < 0.01, "{c:?}");
    }

    #[test]
    fn a_stop_profile_is_continuous_within_its_limits_and_ends_at_rest_where_it_says() {
        // Long enough to reach the limit (10 m/s at 3 m/s², 4 m/s³) and too short to (1 m/s).
        for (v0, reaches) in [(10.0, true), (1.0, false)] {
            let p = StopProfile::new(v0, 3.0, 4.0);
            assert_eq!(p.peak == 3.0, reaches, "{p:?}");
            let dt = 1e-4;
            let (mut d, mut prev) = (0.0, p.at(0.0));
            let mut t = 0.0;
            while t < p.duration_s() + 0.1 {
                t += dt;
                let now = p.at(t);
                // Speed integrates to distance, deceleration to the speed lost.
                d += 0.5 * (prev.1 + now.1) * dt;
                assert!((now.0 - d).abs() < 1e-6, "distance at {t}: {now:?} vs {d}");
                assert!((prev.1 - now.1 - 0.5 * (prev.2 + now.2) * dt).abs() < 1e-6, "speed at {t}");
                assert!(now.2 <= 3.0 + 1e-12 && (now.2 - prev.2).abs() <= 4.0 * dt + 1e-12, "jerk at {t}");
                prev = now;
            }
            assert_eq!(prev, (p.distance_m(), 0.0, 0.0));
        }
        // 10 m/s: 0.75 s ramps, 2.58 s at 3 m/s², 4.08 s in all, 20.4 m.
        let p = StopProfile::new(10.0, 3.0, 4.0);
        assert!((p.duration_s() - (10.0 / 3.0 + 0.75)).abs() < 1e-12);
        assert!((p.distance_m() - 5.0 * (10.0 / 3.0 + 0.75)).abs() < 1e-12);
    }

    #[test]
    fn a_brake_follows_the_velocity_and_needs_one() {
        let p = ParamTable::px4_defaults();
        let mut s = VehicleState::at_rest(Vector3::new(1.0, 2.0, -3.0));
        assert_eq!(Brake::new(&s, &p, true), None, "at rest");
        s.vel_ned = Vector3::new(3.0, -4.0, -1.0);
        let b = Brake::new(&s, &p, true).unwrap();
        let e = b.end() - s.pos_ned;
        // Along the horizontal velocity, and up (climbing).
        assert!((e.x / e.y + 0.75).abs() < 1e-12 && e.x > 0.0 && e.z < 0.0, "{e}");
        let flat = Brake::new(&s, &p, false).unwrap();
        assert_eq!(flat.end().z, s.pos_ned.z, "Land brakes horizontally only");
        let mut b2 = b;
        let (pos, vel, acc) = b2.step(1e-3).unwrap();
        assert!((pos - s.pos_ned).norm() < 0.01 && (vel - s.vel_ned).norm() < 0.01 && acc.norm() < 0.01);
        let mut steps = 1;
        while b2.step(1e-3).is_some() {
            steps += 1;
        }
        assert!((1500..3000).contains(&steps), "{steps} ms");
    }

    #[test]
    fn wrap() {
        assert!((wrap_pi(3.5) - (3.5 - 2.0 * std::f64::consts::PI)).abs() < 1e-12);
        assert_eq!(wrap_pi(0.5), 0.5);
    }
}
