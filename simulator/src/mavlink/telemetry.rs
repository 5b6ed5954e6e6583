//! Builds the telemetry messages a PX4 autopilot streams, from a plain snapshot of the sim.
//!
//! [`Snapshot`] is the MAVLink boundary's view of one instant (SI units, local NED);
//! each builder turns it into one `common` message with MAVLink units and PX4 conventions
//! (custom_mode packing, sensor health bits, battery units). Pure functions, no I/O.

use mavlink::dialects::common::*;
use nalgebra::{UnitQuaternion, Vector3};
use neuronav_protocol::px4::{BASE_MODE_CUSTOM_MODE_ENABLED, BASE_MODE_SAFETY_ARMED, Px4Mode};

use super::geo::Geodetic;
use crate::autopilot::{FailsafeAction, mav_state};

/// `MAV_LANDED_STATE` as the autopilot reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Landed {
    OnGround,
    Takeoff,
    InAir,
    Landing,
}

/// Battery as reported on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BatterySnapshot {
    pub voltage_v: f64,
    pub current_a: f64,
    pub consumed_mah: f64,
    /// Electrical energy drawn from the battery, J.
    pub consumed_j: f64,
    /// Remaining charge, 0..1.
    pub remaining: f64,
}

/// Everything the telemetry streams report, at one simulated instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Snapshot {
    /// Simulated time since boot, µs.
    pub time_us: u64,
    pub pos_ned: Vector3<f64>,
    pub vel_ned: Vector3<f64>,
    pub att_frd_to_ned: UnitQuaternion<f64>,
    pub omega_frd: Vector3<f64>,
    pub armed: bool,
    pub mode: Px4Mode,
    pub landed: Landed,
    pub prearm_ok: bool,
    /// The failsafe action in force, if any (with `armed`, the HEARTBEAT's `MAV_STATE`).
    pub failsafe: Option<FailsafeAction>,
    pub battery: BatterySnapshot,
    pub home_ned: Vector3<f64>,
}

impl Snapshot {
    /// A vehicle at rest at the origin, disarmed in Hold; for tests and start-up.
    pub fn at_rest() -> Self {
        Self {
            time_us: 0,
            pos_ned: Vector3::zeros(),
            vel_ned: Vector3::zeros(),
            att_frd_to_ned: UnitQuaternion::identity(),
            omega_frd: Vector3::zeros(),
            armed: false,
            mode: Px4Mode::AutoLoiter,
            landed: Landed::OnGround,
            prearm_ok: true,
            failsafe: None,
            battery: BatterySnapshot { voltage_v: 12.6, remaining: 1.0, ..BatterySnapshot::default() },
            home_ned: Vector3::zeros(),
        }
    }

    fn time_boot_ms(&self) -> u32 {
        (self.time_us / 1000) as u32
    }
}

/// PX4 firmware version reported in AUTOPILOT_VERSION: v1.15.0, release (type 255).
pub const FLIGHT_SW_VERSION: u32 = (1 << 24) | (15 << 16) | (0xFF);

/// The `base_mode` flags PX4 sets for a mode besides CUSTOM_MODE_ENABLED and SAFETY_ARMED
/// (`get_mavlink_navigation_mode`): auto modes and offboard are AUTO | STABILIZE | GUIDED,
/// the manual ones MANUAL_INPUT with STABILIZE (and GUIDED for Position).
fn mode_flags(mode: Px4Mode) -> u8 {
    use MavModeFlag as F;
    let auto =
        F::MAV_MODE_FLAG_AUTO_ENABLED | F::MAV_MODE_FLAG_STABILIZE_ENABLED | F::MAV_MODE_FLAG_GUIDED_ENABLED;
    let manual = F::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED;
    let flags = match mode {
        Px4Mode::Acro => manual,
        Px4Mode::Manual | Px4Mode::Stabilized | Px4Mode::Altctl => {
            manual | F::MAV_MODE_FLAG_STABILIZE_ENABLED
        }
        Px4Mode::Posctl => manual | F::MAV_MODE_FLAG_STABILIZE_ENABLED | F::MAV_MODE_FLAG_GUIDED_ENABLED,
        Px4Mode::AutoReady
        | Px4Mode::AutoTakeoff
        | Px4Mode::AutoLoiter
        | Px4Mode::AutoMission
        | Px4Mode::AutoRtl
        | Px4Mode::AutoLand
        | Px4Mode::Offboard => auto,
    };
    flags.bits()
}

/// HEARTBEAT: quadrotor, PX4, custom mode packed as PX4 does with PX4's `base_mode` flags,
/// armed flag, system state.
pub fn heartbeat(s: &Snapshot) -> MavMessage {
    let mut base = BASE_MODE_CUSTOM_MODE_ENABLED | mode_flags(s.mode);
    if s.armed {
        base |= BASE_MODE_SAFETY_ARMED;
    }
    let system_status = match mav_state(s.armed, s.failsafe) {
        7 => MavState::MAV_STATE_FLIGHT_TERMINATION,
        5 => MavState::MAV_STATE_CRITICAL,
        4 => MavState::MAV_STATE_ACTIVE,
        _ => MavState::MAV_STATE_STANDBY,
    };
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: s.mode.custom_mode(),
        mavtype: MavType::MAV_TYPE_QUADROTOR,
        autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
        base_mode: MavModeFlag::from_bits_retain(base),
        system_status,
        mavlink_version: 3,
    })
}

/// The sensors and controllers the simulated vehicle has, all enabled and healthy.
pub fn sensors_present() -> MavSysStatusSensor {
    use MavSysStatusSensor as S;
    S::MAV_SYS_STATUS_SENSOR_3D_GYRO
        | S::MAV_SYS_STATUS_SENSOR_3D_ACCEL
        | S::MAV_SYS_STATUS_SENSOR_3D_MAG
        | S::MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
        | S::MAV_SYS_STATUS_SENSOR_GPS
        | S::MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
        | S::MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
        | S::MAV_SYS_STATUS_SENSOR_YAW_POSITION
        | S::MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
        | S::MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
        | S::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
        | S::MAV_SYS_STATUS_AHRS
        | S::MAV_SYS_STATUS_SENSOR_BATTERY
        | S::MAV_SYS_STATUS_PREARM_CHECK
}

/// SYS_STATUS: sensor bits (PREARM_CHECK healthy only when prearm checks pass, always when
/// armed, as PX4 does) and the battery.
pub fn sys_status(s: &Snapshot) -> MavMessage {
    let present = sensors_present();
    let mut health = present;
    if !(s.prearm_ok || s.armed) {
        health.remove(MavSysStatusSensor::MAV_SYS_STATUS_PREARM_CHECK);
    }
    MavMessage::SYS_STATUS(SYS_STATUS_DATA {
        onboard_control_sensors_present: present,
        onboard_control_sensors_enabled: present,
        onboard_control_sensors_health: health,
        load: 100,
        voltage_battery: volts_to_mv(s.battery.voltage_v),
        current_battery: amps_to_ca(s.battery.current_a),
        battery_remaining: percent(s.battery.remaining),
        drop_rate_comm: 0,
        errors_comm: 0,
        errors_count1: 0,
        errors_count2: 0,
        errors_count3: 0,
        errors_count4: 0,
        // Spelled out: the generated DEFAULT of a bitflags type is its first flag, not empty.
        onboard_control_sensors_present_extended: MavSysStatusSensorExtended::empty(),
        onboard_control_sensors_enabled_extended: MavSysStatusSensorExtended::empty(),
        onboard_control_sensors_health_extended: MavSysStatusSensorExtended::empty(),
    })
}

/// EXTENDED_SYS_STATE: landed state (what MAVSDK's `in_air` reads).
pub fn extended_sys_state(s: &Snapshot) -> MavMessage {
    let landed_state = match s.landed {
        Landed::OnGround => MavLandedState::MAV_LANDED_STATE_ON_GROUND,
        Landed::Takeoff => MavLandedState::MAV_LANDED_STATE_TAKEOFF,
        Landed::InAir => MavLandedState::MAV_LANDED_STATE_IN_AIR,
        Landed::Landing => MavLandedState::MAV_LANDED_STATE_LANDING,
    };
    MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
        vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
        landed_state,
    })
}

/// LOCAL_POSITION_NED, m and m/s.
pub fn local_position_ned(s: &Snapshot) -> MavMessage {
    MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
        time_boot_ms: s.time_boot_ms(),
        x: s.pos_ned.x as f32,
        y: s.pos_ned.y as f32,
        z: s.pos_ned.z as f32,
        vx: s.vel_ned.x as f32,
        vy: s.vel_ned.y as f32,
        vz: s.vel_ned.z as f32,
    })
}

/// Heading in centidegrees, 0..35999.
fn heading_cdeg(att: &UnitQuaternion<f64>) -> u16 {
    let (_, _, yaw) = att.euler_angles();
    (yaw.to_degrees().rem_euclid(360.0) * 100.0).round().min(35_999.0) as u16
}

fn cm_s(v: f64) -> i16 {
    (v * 100.0).round().clamp(i16::MIN as f64, i16::MAX as f64) as i16
}

/// GLOBAL_POSITION_INT: position through the flat-earth origin, altitude relative to home.
pub fn global_position_int(s: &Snapshot, origin: &Geodetic) -> MavMessage {
    let g = origin.offset_ned(&s.pos_ned);
    MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
        time_boot_ms: s.time_boot_ms(),
        lat: g.lat_e7(),
        lon: g.lon_e7(),
        alt: g.alt_mm(),
        relative_alt: ((s.home_ned.z - s.pos_ned.z) * 1e3).round() as i32,
        vx: cm_s(s.vel_ned.x),
        vy: cm_s(s.vel_ned.y),
        vz: cm_s(s.vel_ned.z),
        hdg: heading_cdeg(&s.att_frd_to_ned),
    })
}

/// ATTITUDE: roll, pitch, yaw (rad, ZYX) and body rates (rad/s).
pub fn attitude(s: &Snapshot) -> MavMessage {
    let (roll, pitch, yaw) = s.att_frd_to_ned.euler_angles();
    MavMessage::ATTITUDE(ATTITUDE_DATA {
        time_boot_ms: s.time_boot_ms(),
        roll: roll as f32,
        pitch: pitch as f32,
        yaw: yaw as f32,
        rollspeed: s.omega_frd.x as f32,
        pitchspeed: s.omega_frd.y as f32,
        yawspeed: s.omega_frd.z as f32,
    })
}

/// ATTITUDE_QUATERNION: FRD→NED rotation as (w, x, y, z).
pub fn attitude_quaternion(s: &Snapshot) -> MavMessage {
    let q = s.att_frd_to_ned.quaternion();
    MavMessage::ATTITUDE_QUATERNION(ATTITUDE_QUATERNION_DATA {
        time_boot_ms: s.time_boot_ms(),
        q1: q.w as f32,
        q2: q.i as f32,
        q3: q.j as f32,
        q4: q.k as f32,
        rollspeed: s.omega_frd.x as f32,
        pitchspeed: s.omega_frd.y as f32,
        yawspeed: s.omega_frd.z as f32,
        repr_offset_q: [0.0; 4],
    })
}

/// GPS_RAW_INT: a 3D fix with 12 satellites and sub-metre accuracy.
pub fn gps_raw_int(s: &Snapshot, origin: &Geodetic) -> MavMessage {
    let g = origin.offset_ned(&s.pos_ned);
    let ground_speed = s.vel_ned.xy().norm();
    let cog = if ground_speed > 0.1 {
        (s.vel_ned.y.atan2(s.vel_ned.x).to_degrees().rem_euclid(360.0) * 100.0).round() as u16
    } else {
        u16::MAX
    };
    MavMessage::GPS_RAW_INT(GPS_RAW_INT_DATA {
        time_usec: s.time_us,
        lat: g.lat_e7(),
        lon: g.lon_e7(),
        alt: g.alt_mm(),
        eph: 70,
        epv: 100,
        vel: (ground_speed * 100.0).round().min(65_534.0) as u16,
        cog,
        fix_type: GpsFixType::GPS_FIX_TYPE_3D_FIX,
        satellites_visible: 12,
        alt_ellipsoid: g.alt_mm(),
        h_acc: 300,
        v_acc: 500,
        vel_acc: 100,
        hdg_acc: 0,
        yaw: 0,
    })
}

/// HOME_POSITION: home in local NED and through the flat-earth origin.
pub fn home_position(s: &Snapshot, origin: &Geodetic) -> MavMessage {
    let g = origin.offset_ned(&s.home_ned);
    MavMessage::HOME_POSITION(HOME_POSITION_DATA {
        latitude: g.lat_e7(),
        longitude: g.lon_e7(),
        altitude: g.alt_mm(),
        x: s.home_ned.x as f32,
        y: s.home_ned.y as f32,
        z: s.home_ned.z as f32,
        q: [1.0, 0.0, 0.0, 0.0],
        approach_x: 0.0,
        approach_y: 0.0,
        approach_z: 0.0,
        time_usec: s.time_us,
    })
}

/// BATTERY_STATUS: voltage, current, consumed charge (mAh) and energy (hJ) from the motor
/// model.
pub fn battery_status(s: &Snapshot) -> MavMessage {
    let mut voltages = [u16::MAX; 10];
    voltages[0] = volts_to_mv(s.battery.voltage_v);
    MavMessage::BATTERY_STATUS(BATTERY_STATUS_DATA {
        current_consumed: s.battery.consumed_mah.round() as i32,
        energy_consumed: (s.battery.consumed_j / 100.0).round() as i32,
        temperature: i16::MAX,
        voltages,
        current_battery: amps_to_ca(s.battery.current_a),
        id: 0,
        battery_function: MavBatteryFunction::MAV_BATTERY_FUNCTION_ALL,
        mavtype: MavBatteryType::MAV_BATTERY_TYPE_LIPO,
        battery_remaining: percent(s.battery.remaining),
        time_remaining: 0,
        charge_state: MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_OK,
        voltages_ext: [0; 4],
        mode: MavBatteryMode::MAV_BATTERY_MODE_UNKNOWN,
        fault_bitmask: MavBatteryFault::empty(),
    })
}

/// AUTOPILOT_VERSION: PX4-like capabilities (MAVLink 2, COMMAND_INT, bytewise parameters,
/// SET_POSITION_TARGET_LOCAL_NED) and a fixed version.
pub fn autopilot_version(uid: u64) -> MavMessage {
    use MavProtocolCapability as C;
    MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
        capabilities: C::MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | C::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | C::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
            | C::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED,
        uid,
        flight_sw_version: FLIGHT_SW_VERSION,
        middleware_sw_version: FLIGHT_SW_VERSION,
        os_sw_version: 0,
        board_version: 0,
        vendor_id: 0,
        product_id: 0,
        flight_custom_version: [0; 8],
        middleware_custom_version: [0; 8],
        os_custom_version: [0; 8],
        uid2: [0; 18],
    })
}

fn volts_to_mv(v: f64) -> u16 {
    if v.is_finite() && v >= 0.0 { (v * 1e3).round().min(65_534.0) as u16 } else { u16::MAX }
}

fn amps_to_ca(a: f64) -> i16 {
    if a.is_finite() { (a * 100.0).round().clamp(0.0, i16::MAX as f64) as i16 } else { -1 }
}

fn percent(frac: f64) -> i8 {
    if frac.is_finite() { (frac * 100.0).round().clamp(0.0, 100.0) as i8 } else { -1 }
}
