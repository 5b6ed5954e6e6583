//! What each flight mode flies: the navigator. Given the mode, the vehicle state and home,
//! it produces the controller's [`TrajectorySetpoint`] and reports milestones (takeoff
//! altitude reached). Takeoff climbs at `MPC_TKO_SPEED` to the takeoff altitude; Hold keeps
//! the point where the vehicle can stop; Land descends at the `MPC_LAND_*` profile; Return
//! climbs to `RTL_RETURN_ALT`, flies home at `MPC_XY_CRUISE`, descends to
//! `RTL_DESCEND_ALT`, waits `RTL_LAND_DELAY` and lands. Offboard passes the companion's
//! setpoint through.
//!
//! Moves are flown as a "carrot": the setpoint travels towards the goal at the mode's speed
//! with a velocity feed-forward, and waits when it gets too far ahead of the vehicle.

use nalgebra::{Vector2, Vector3};

use crate::vehicle::VehicleState;

use super::control::TrajectorySetpoint;
use super::control::attitude::yaw_of;
use super::offboard::OffboardSetpoint;
use super::params::{Param, ParamTable};

/// How far the carrot may lead the vehicle, m.
const MAX_LEAD_M: f64 = 1.0;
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
    /// Hold `point` (Hold, Position).
    Hold { point: Vector3<f64>, yaw: f64 },
    /// Climb to `target`; `carrot_z` is the moving altitude setpoint.
    Takeoff { target: Vector3<f64>, carrot_z: f64, yaw: f64 },
    /// Descend above `xy`.
    Land { xy: Vector2<f64>, yaw: f64 },
    /// Return to launch.
    Rtl { phase: RtlPhase, carrot: Vector3<f64>, goal: Vector3<f64>, yaw: f64 },
    /// Fly the offboard setpoint; `yaw` is the held (or yaw-rate integrated) heading.
    Offboard { yaw: f64 },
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
    /// Auto mode (cruise speed and `MPC_ACC_HOR` apply).
    pub auto_mode: bool,
    /// Climbing out after takeoff (reported as `MAV_LANDED_STATE_TAKEOFF`).
    pub taking_off: bool,
    /// Descending to land (reported as `MAV_LANDED_STATE_LANDING`).
    pub landing: bool,
    pub event: Option<NavEvent>,
}

/// Where a vehicle with this state can stop with horizontal deceleration `acc_m_s2`.
pub fn stopping_point(state: &VehicleState, acc_m_s2: f64) -> Vector3<f64> {
    let v = state.vel_ned.xy();
    let brake = v * v.norm() / (2.0 * acc_m_s2.max(0.1));
    Vector3::new(state.pos_ned.x + brake.x, state.pos_ned.y + brake.y, state.pos_ned.z)
}

/// Start holding where the vehicle can stop.
pub fn hold_task(state: &VehicleState, params: &ParamTable) -> Task {
    Task::Hold {
        point: stopping_point(state, params.f(Param::MPC_ACC_HOR)),
        yaw: yaw_of(&state.att_frd_to_ned),
    }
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
        carrot_z: state.pos_ned.z,
        yaw: yaw_of(&state.att_frd_to_ned),
    }
}

/// Start landing where the vehicle can stop.
pub fn land_task(state: &VehicleState, params: &ParamTable) -> Task {
    Task::Land {
        xy: stopping_point(state, params.f(Param::MPC_ACC_HOR)).xy(),
        yaw: yaw_of(&state.att_frd_to_ned),
    }
}

/// Start a return to `home`; on the ground it just lands (and so disarms).
pub fn rtl_task(state: &VehicleState, home: &Vector3<f64>, landed: bool, params: &ParamTable) -> Task {
    let stop = stopping_point(state, params.f(Param::MPC_ACC_HOR));
    let climb_z = (home.z - params.f(Param::RTL_RETURN_ALT)).min(state.pos_ned.z);
    Task::Rtl {
        phase: if landed { RtlPhase::Land } else { RtlPhase::Climb },
        carrot: Vector3::new(stop.x, stop.y, state.pos_ned.z),
        goal: Vector3::new(stop.x, stop.y, climb_z),
        yaw: yaw_of(&state.att_frd_to_ned),
    }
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

/// Move `carrot` towards `goal` at `speed`, not leading `pos` by more than [`MAX_LEAD_M`].
/// Returns the feed-forward velocity.
fn advance(
    carrot: &mut Vector3<f64>,
    goal: &Vector3<f64>,
    pos: &Vector3<f64>,
    speed: f64,
    dt: f64,
) -> Vector3<f64> {
    let to_goal = goal - *carrot;
    let dist = to_goal.norm();
    if dist < 1e-9 {
        *carrot = *goal;
        return Vector3::zeros();
    }
    if (*carrot - pos).norm() > MAX_LEAD_M {
        return Vector3::zeros();
    }
    let dir = to_goal / dist;
    let step = (speed * dt).min(dist);
    *carrot += dir * step;
    if step < dist { dir * speed } else { Vector3::zeros() }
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
    /// One navigator step.
    pub fn step(
        &mut self,
        dt_s: f64,
        t_s: f64,
        state: &VehicleState,
        home: &Vector3<f64>,
        offboard: Option<&OffboardSetpoint>,
        params: &ParamTable,
    ) -> NavOutput {
        let mut out = NavOutput {
            sp: TrajectorySetpoint::hold(state.pos_ned, yaw_of(&state.att_frd_to_ned)),
            auto_mode: true,
            taking_off: false,
            landing: false,
            event: None,
        };
        match self {
            Task::Hold { point, yaw } => out.sp = TrajectorySetpoint::hold(*point, *yaw),
            Task::Takeoff { target, carrot_z, yaw } => {
                let mut carrot = Vector3::new(target.x, target.y, *carrot_z);
                let speed = params.f(Param::MPC_TKO_SPEED);
                let ff = advance(&mut carrot, target, &state.pos_ned, speed, dt_s);
                *carrot_z = carrot.z;
                out.sp = TrajectorySetpoint { vel_ned: ff, ..TrajectorySetpoint::hold(carrot, *yaw) };
                out.taking_off = true;
                let reached = (state.pos_ned.z - target.z).abs() < params.f(Param::NAV_MC_ALT_RAD);
                if reached && carrot == *target {
                    out.event = Some(NavEvent::TakeoffDone { hold_point: *target, yaw: *yaw });
                }
            }
            Task::Land { xy, yaw } => {
                out.sp = landing_sp(*xy, *yaw, state, home, params);
                out.landing = true;
            }
            Task::Rtl { phase, carrot, goal, yaw } => {
                let (next, ff) = rtl_step(phase, carrot, goal, dt_s, t_s, state, home, params);
                if let Some(p) = next {
                    *phase = p;
                }
                if *phase == RtlPhase::Land {
                    out.sp = landing_sp(goal.xy(), *yaw, state, home, params);
                    out.landing = true;
                } else {
                    out.sp = TrajectorySetpoint { vel_ned: ff, ..TrajectorySetpoint::hold(*carrot, *yaw) };
                }
            }
            Task::Offboard { yaw } => {
                out.auto_mode = false;
                if let Some(sp) = offboard {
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
    carrot: &mut Vector3<f64>,
    goal: &mut Vector3<f64>,
    dt_s: f64,
    t_s: f64,
    state: &VehicleState,
    home: &Vector3<f64>,
    params: &ParamTable,
) -> (Option<RtlPhase>, Vector3<f64>) {
    let alt_rad = params.f(Param::NAV_MC_ALT_RAD);
    match *phase {
        RtlPhase::Climb => {
            let ff = advance(carrot, goal, &state.pos_ned, params.f(Param::MPC_Z_VEL_MAX_UP), dt_s);
            if carrot == goal && (state.pos_ned.z - goal.z).abs() < alt_rad {
                *goal = Vector3::new(home.x, home.y, goal.z);
                return (Some(RtlPhase::Return), ff);
            }
            (None, ff)
        }
        RtlPhase::Return => {
            let speed = params.f(Param::MPC_XY_CRUISE);
            let ff = advance(carrot, goal, &state.pos_ned, speed, dt_s);
            let radius = params.f(Param::NAV_ACC_RAD).min(HOME_ARRIVAL_M);
            if carrot == goal && (state.pos_ned.xy() - goal.xy()).norm() < radius {
                let descend_z = (home.z - params.f(Param::RTL_DESCEND_ALT)).max(goal.z);
                *goal = Vector3::new(goal.x, goal.y, descend_z);
                return (Some(RtlPhase::Descend), ff);
            }
            (None, ff)
        }
        RtlPhase::Descend => {
            let speed = params.f(Param::MPC_Z_V_AUTO_DN);
            let ff = advance(carrot, goal, &state.pos_ned, speed, dt_s);
            if carrot == goal && (state.pos_ned.z - goal.z).abs() < alt_rad {
                let delay = params.f(Param::RTL_LAND_DELAY);
                let until_s = if delay < 0.0 { f64::INFINITY } else { t_s + delay };
                return (Some(RtlPhase::Loiter { until_s }), ff);
            }
            (None, ff)
        }
        RtlPhase::Loiter { until_s } => {
            *carrot = *goal;
            (if t_s >= until_s { Some(RtlPhase::Land) } else { None }, Vector3::zeros())
        }
        RtlPhase::Land => (None, Vector3::zeros()),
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

    #[test]
    fn carrot_waits_for_the_vehicle() {
        let mut c = Vector3::zeros();
        let goal = Vector3::new(0.0, 0.0, -10.0);
        let pos = Vector3::zeros();
        for _ in 0..10_000 {
            advance(&mut c, &goal, &pos, 1.5, 0.001);
        }
        assert!(c.z < -0.99 && c.z > -1.01, "{c}");
    }

    #[test]
    fn stopping_point_is_ahead() {
        let mut s = VehicleState::at_rest(Vector3::new(0.0, 0.0, -3.0));
        s.vel_ned = Vector3::new(3.0, 0.0, 0.0);
        let p = stopping_point(&s, 3.0);
        assert!((p.x - 1.5).abs() < 1e-9 && p.z == -3.0);
    }

    #[test]
    fn wrap() {
        assert!((wrap_pi(3.5) - (3.5 - 2.0 * std::f64::consts::PI)).abs() < 1e-12);
        assert_eq!(wrap_pi(0.5), 0.5);
    }
}
