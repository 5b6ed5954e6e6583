//! Monitoring messages: what the nodes tell the world about themselves, as JSON.
//!
//! These are the payloads of the JSON topics in [`crate::keys`] (truth, gate estimate,
//! plan, setpoint, health, status). They are for people and tools (a Zenoh tap, a recorder,
//! a plot, the end-to-end tests), so they are plain serde structs published as UTF-8 JSON
//! objects whose keys are the field names below. They are not for high-rate sensor data:
//! that is binary, see [`crate::events`] and [`crate::depth`].
//!
//! Units and frames are in the field names: `_ned_m` is a position in local NED, metres;
//! `_ned_m_s` a velocity in NED, m/s; `_frd` the body frame (forward, right, down); `_px`
//! image pixels (column `x` to the right, row `y` down); `t_us` a timestamp in µs on the
//! sensor clock (simulated time in the simulator).
//!
//! On the wire, for example (`control/setpoint`, then `health`):
//!
//! ```text
//! {"t_us":5,"vel_ned_m_s":[1.0,-0.5,0.0],"yaw_rad":null}
//! {"t_us":1,"node":"sim","uptime_s":2.5,"counters":{"rx_events":12},"status":"ok"}
//! ```
//!
//! # Forward compatibility
//!
//! Decoding ignores unknown fields on purpose (no `deny_unknown_fields`): a newer node may
//! add a field, and an older reader (or a dashboard) keeps working. Fields of type
//! `Option` may be missing and decode as `None`; every other field is required. (Config
//! files are the opposite: there an unknown key is a typo and is rejected.)
//!
//! Floats are written with the shortest representation that reads back to the same value
//! and are parsed exactly (`serde_json` with `float_roundtrip`), so a message decodes to
//! the very numbers that were sent (as Python's `json` does too).
//!
//! Every float of a message is finite. JSON has no NaN or infinity, so [`try_to_json`]
//! rejects a message holding one anywhere (a field, inside an `Option`, an array or a
//! `Vec`), naming the field, and [`to_json`] panics on it. (Written as `null`, as
//! `serde_json` alone would, a NaN `yaw_rad` of a [`Setpoint`] would decode as `None`,
//! "keep the current yaw": a different command, not an error.) A decoder accepts `null`
//! only for an `Option` field, meaning `None`, and rejects numbers beyond the range of
//! `f64` (`1e400`), so every float it returns is finite too.

use std::collections::BTreeMap;

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::ProtocolError;
use crate::keys::{Topic, VehicleId};

mod finite;

/// A JSON monitoring message and the topic it is published on.
pub trait MonitorMessage: Serialize + DeserializeOwned {
    /// The topic whose payload this type is.
    const TOPIC: Topic;
}

/// An axis-aligned box in image pixels; `x` to the right, `y` down, `min <= max` (the
/// producer's promise: decoding checks only that the numbers are finite). The
/// coordinates are those of pixel areas: pixel `(col, row)` (an event's `(x, y)`) covers
/// `[col, col + 1) × [row, row + 1)`, so the whole image is `(0, 0)`–`(width, height)` and the
/// box of a set of pixels runs from their smallest index to their largest index + 1. (Camera
/// intrinsics, as in the depth image, put pixel centres at integers instead: pixel
/// `(col, row)`'s centre is `(col + 0.5, row + 0.5)` here.)
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BBoxPx {
    pub x_min: f64,
    pub y_min: f64,
    pub x_max: f64,
    pub y_max: f64,
}

impl BBoxPx {
    /// Centre `(x, y)` in pixels.
    pub fn center(&self) -> [f64; 2] {
        [0.5 * (self.x_min + self.x_max), 0.5 * (self.y_min + self.y_max)]
    }
}

/// The simulated vehicle's true state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VehicleTruth {
    pub pos_ned_m: [f64; 3],
    pub vel_ned_m_s: [f64; 3],
    /// Attitude, body (FRD) → NED, `(w, x, y, z)`.
    pub q_frd_to_ned_wxyz: [f64; 4],
    pub omega_frd_rad_s: [f64; 3],
}

/// One gate's true state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GateTruth {
    pub id: u32,
    /// Centre of the ring.
    pub center_ned_m: [f64; 3],
    pub vel_ned_m_s: [f64; 3],
    /// Unit normal of the ring's plane (the direction to fly through it).
    pub axis_ned: [f64; 3],
    /// Ring radius (centre of the tube), m.
    pub major_radius_m: f64,
    /// Tube radius, m.
    pub minor_radius_m: f64,
    /// Where the gate appears in the event camera's image, if it is in view.
    pub bbox_px: Option<BBoxPx>,
}

/// Simulator ground truth on `sim/truth`, for evaluation and plots only; the companion must
/// never use it to fly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Truth {
    pub t_us: u64,
    pub vehicle: VehicleTruth,
    pub gates: Vec<GateTruth>,
    /// Electrical energy drawn by the motors since the start, J.
    pub energy_j: f64,
}

/// The perception's estimate of the gate on `perception/gate`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GateEstimate {
    /// Time of the newest sensor data used.
    pub t_us: u64,
    /// Gate box in the event camera's image; `None` when not detected.
    pub bbox_px: Option<BBoxPx>,
    /// Gate centre in the image; `None` when not detected.
    pub center_px: Option<[f64; 2]>,
    /// Detection confidence, `0..=1` (the producer's promise; not checked on decoding).
    pub confidence: f64,
    /// Output spikes of the detector behind this estimate.
    pub spike_count: u64,
    /// Estimated gate centre in the world, if depth (or tracking) is known.
    pub gate_pos_ned_m: Option<[f64; 3]>,
    /// Estimated gate velocity in the world, if tracked long enough.
    pub gate_vel_ned_m_s: Option<[f64; 3]>,
}

/// The planner's current plan on `planner/plan`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    pub t_us: u64,
    /// Planned time to reach the gate plane, s (the PgNN's energy-optimal flight time).
    pub t_traj_s: f64,
    /// Planned mean speed, m/s.
    pub v_opt_m_s: f64,
    /// Predicted East position of the gate centre at crossing time, m (the paper's y*).
    pub gate_y_star_m: f64,
    /// Point the trajectory aims at (the predicted gate centre), NED, m.
    pub target_ned_m: [f64; 3],
    /// True if the gate is predicted to bounce (turn around) before the crossing.
    pub bounce: bool,
}

/// The velocity setpoint sent to the autopilot, on `control/setpoint`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Setpoint {
    pub t_us: u64,
    pub vel_ned_m_s: [f64; 3],
    /// Yaw (heading from North, clockwise), rad; `None` = keep the current yaw.
    pub yaw_rad: Option<f64>,
}

/// Periodic health report of one node, on `health`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Health {
    pub t_us: u64,
    /// Which node reports (`"companion"`, `"sim"`, ...).
    pub node: String,
    /// Time since the node started, s (wall clock).
    pub uptime_s: f64,
    /// Monotonic counters: messages received, rejected, dropped, ... by name.
    pub counters: BTreeMap<String, u64>,
    /// Free-form state, e.g. `"ok"` or what is degraded.
    pub status: String,
}

/// Reply of the `status` queryable.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Status {
    /// Which node replies.
    pub node: String,
    /// The node's software version.
    pub version: String,
    pub vehicle: VehicleId,
    /// What the node is doing (`"idle"`, `"flying"`, `"OFFBOARD"`, ...), free-form.
    pub mode: String,
    pub t_us: u64,
    pub uptime_s: f64,
    /// Any further key/value facts (config file, seed, peers, ...).
    pub info: BTreeMap<String, String>,
}

impl MonitorMessage for Truth {
    const TOPIC: Topic = Topic::Truth;
}
impl MonitorMessage for GateEstimate {
    const TOPIC: Topic = Topic::PerceptionGate;
}
impl MonitorMessage for Plan {
    const TOPIC: Topic = Topic::PlannerPlan;
}
impl MonitorMessage for Setpoint {
    const TOPIC: Topic = Topic::ControlSetpoint;
}
impl MonitorMessage for Health {
    const TOPIC: Topic = Topic::Health;
}
impl MonitorMessage for Status {
    const TOPIC: Topic = Topic::Status;
}

/// Encodes a message as compact JSON.
///
/// # Panics
/// If the message holds a float that is not finite (NaN or ±infinity), or if `T`'s
/// `Serialize` implementation fails, which the types of this module never do (all their
/// maps have string keys). Use [`try_to_json`] where a number may not be finite.
pub fn to_json<T: Serialize>(msg: &T) -> Vec<u8> {
    match try_to_json(msg) {
        Ok(v) => v,
        Err(e) => panic!("{e}"),
    }
}

/// Encodes a message as compact JSON.
///
/// A float that is not finite anywhere in the message (a field, inside an `Option`, an
/// array, a `Vec` or a map) is a [`ProtocolError::Json`] naming the first such field, e.g.
/// `JSON Setpoint: yaw_rad = NaN is not a finite number ...`; so is a failing `Serialize`
/// implementation. On error nothing is encoded.
pub fn try_to_json<T: Serialize>(msg: &T) -> Result<Vec<u8>, ProtocolError> {
    let mut buf = Vec::new();
    try_write_json(msg, &mut buf)?;
    Ok(buf)
}

/// [`try_to_json`] appending to `buf` (a recycled buffer, say); on error `buf` is as it was.
pub fn try_write_json<T: Serialize>(msg: &T, buf: &mut Vec<u8>) -> Result<(), ProtocolError> {
    if let Err(finite::Found::NonFinite { path, value }) = finite::check(msg) {
        return Err(ProtocolError::Json {
            message_type: short_type_name::<T>(),
            detail: format!(
                "{path} = {value} is not a finite number; JSON has none (it would be sent as null, \
                 which means \"absent\" for an optional field)"
            ),
        });
    }
    let len = buf.len();
    serde_json::to_writer(&mut *buf, msg).map_err(|e| {
        buf.truncate(len);
        json_error::<T>(&e)
    })
}

/// Decodes a message; any JSON or schema error becomes [`ProtocolError::Json`].
pub fn from_json<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, ProtocolError> {
    serde_json::from_slice(bytes).map_err(|e| json_error::<T>(&e))
}

fn json_error<T>(e: &serde_json::Error) -> ProtocolError {
    ProtocolError::Json { message_type: short_type_name::<T>(), detail: e.to_string() }
}

fn short_type_name<T>() -> &'static str {
    let full = std::any::type_name::<T>();
    full.rsplit("::").next().unwrap_or(full)
}
