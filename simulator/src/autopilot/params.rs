//! The autopilot's parameter table: PX4 names, types, defaults and ranges.
//!
//! Parameters live in one table with a fixed, stable index order (the order of the
//! definitions below), which is what `PARAM_VALUE.param_index` / `param_count` report.
//! Values are typed like PX4's (`F32` or `I32`); [`ParamTable::set`] validates the type and
//! the range and says clearly why a value was refused. The controllers read parameters on
//! every update through [`Param`] (an array index, no string look-up), so a change made at
//! run time takes effect on the next control step.
//!
//! Units follow PX4's parameter definitions (degrees where PX4 uses degrees); the
//! controllers convert to SI. This module does not know MAVLink's float/int byte encoding.

use thiserror::Error;

/// A parameter value, typed like PX4's (`MAV_PARAM_TYPE_REAL32` / `MAV_PARAM_TYPE_INT32`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ParamValue {
    F32(f32),
    I32(i32),
}

impl ParamValue {
    /// The value as `f64`, whatever its type.
    pub fn as_f64(self) -> f64 {
        match self {
            ParamValue::F32(v) => f64::from(v),
            ParamValue::I32(v) => f64::from(v),
        }
    }

    fn type_name(self) -> &'static str {
        match self {
            ParamValue::F32(_) => "F32",
            ParamValue::I32(_) => "I32",
        }
    }
}

/// Why a parameter could not be set.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ParamError {
    #[error("unknown parameter {0:?}")]
    Unknown(String),
    #[error("parameter {name} is {expected}, got a {got} value")]
    WrongType { name: &'static str, expected: &'static str, got: &'static str },
    #[error("parameter {name} = {value} is not a finite number")]
    NotFinite { name: &'static str, value: f64 },
    #[error("parameter {name} = {value} is outside its range [{min}, {max}]")]
    OutOfRange { name: &'static str, value: f64, min: f64, max: f64 },
}

/// Static description of one parameter.
#[derive(Debug, Clone, Copy)]
pub struct ParamDef {
    pub name: &'static str,
    pub default: ParamValue,
    pub min: f64,
    pub max: f64,
    pub unit: &'static str,
    pub description: &'static str,
}

macro_rules! params {
    ($( $name:ident : $ty:ident = $def:expr, [$min:expr, $max:expr], $unit:expr, $desc:expr; )*) => {
        /// Typed handle of a parameter: its index in the table.
        #[allow(non_camel_case_types, clippy::upper_case_acronyms)]
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        #[repr(usize)]
        pub enum Param { $( $name, )* }

        /// Every parameter definition, in index order.
        pub const DEFS: &[ParamDef] = &[ $( ParamDef {
            name: stringify!($name),
            default: ParamValue::$ty($def),
            min: $min as f64,
            max: $max as f64,
            unit: $unit,
            description: $desc,
        }, )* ];
    };
}

params! {
    // Identity.
    MAV_SYS_ID: I32 = 1, [1, 250], "", "MAVLink system id: the run config's mavlink.system_id (set there; setting the parameter changes nothing)";
    MAV_TYPE: I32 = 2, [2, 2], "", "MAV_TYPE reported in HEARTBEAT: 2, quadrotor (the simulated airframe)";
    SYS_AUTOSTART: I32 = 4001, [0, 9_999_999], "", "Airframe id (4001 = generic quadrotor x)";
    // Commander: arming, disarming, offboard.
    COM_DISARM_LAND: F32 = 2.0, [-1.0, 20.0], "s", "Disarm this long after landing (<= 0 disables)";
    COM_DISARM_PRFLT: F32 = 10.0, [-1.0, 20.0], "s", "Disarm if armed this long without taking off (<= 0 disables)";
    COM_SPOOLUP_TIME: F32 = 1.0, [0.0, 5.0], "s", "Delay after arming before a takeoff may start";
    COM_OF_LOSS_T: F32 = 1.0, [0.0, 60.0], "s", "Offboard setpoint loss timeout";
    COM_OBL_RC_ACT: I32 = 0, [0, 7], "", "Offboard loss action: 0 Position, 1 Altitude, 2 Manual, 3 Return, 4 Land, 5 Hold, 6 Terminate, 7 Disarm";
    COM_LOW_BAT_ACT: I32 = 0, [0, 3], "", "Battery failsafe: 0 Warning, 1 Return, 2 Land, 3 Return at critical then land at emergency";
    // Battery levels (fraction of capacity remaining).
    BAT_LOW_THR: F32 = 0.15, [0.12, 0.5], "", "Low battery level (warning)";
    BAT_CRIT_THR: F32 = 0.07, [0.05, 0.25], "", "Critical battery level (COM_LOW_BAT_ACT; arming refused)";
    BAT_EMERGEN_THR: F32 = 0.05, [0.03, 0.1], "", "Emergency battery level";
    // Mission / navigator.
    MIS_TAKEOFF_ALT: F32 = 2.5, [0.0, 80.0], "m", "Takeoff altitude above home";
    NAV_ACC_RAD: F32 = 10.0, [0.05, 200.0], "m", "Horizontal acceptance radius of a waypoint";
    NAV_MC_ALT_RAD: F32 = 0.8, [0.05, 5.0], "m", "Vertical acceptance radius (takeoff done)";
    RTL_RETURN_ALT: F32 = 60.0, [0.0, 150.0], "m", "Return altitude above home";
    RTL_DESCEND_ALT: F32 = 30.0, [2.0, 100.0], "m", "Altitude above home to descend to before landing";
    RTL_LAND_DELAY: F32 = 0.0, [-1.0, 300.0], "s", "Loiter time above home before landing (< 0: loiter)";
    // Multicopter position control.
    MPC_XY_P: F32 = 0.95, [0.0, 2.0], "1/s", "Horizontal position gain";
    MPC_Z_P: F32 = 1.0, [0.0, 1.5], "1/s", "Vertical position gain";
    MPC_XY_VEL_P_ACC: F32 = 1.8, [1.2, 5.0], "1/s", "Horizontal velocity P gain";
    MPC_XY_VEL_I_ACC: F32 = 0.4, [0.0, 60.0], "1/s^2", "Horizontal velocity I gain";
    MPC_XY_VEL_D_ACC: F32 = 0.2, [0.0, 2.0], "", "Horizontal velocity D gain";
    MPC_Z_VEL_P_ACC: F32 = 4.0, [2.0, 15.0], "1/s", "Vertical velocity P gain";
    MPC_Z_VEL_I_ACC: F32 = 2.0, [0.2, 3.0], "1/s^2", "Vertical velocity I gain";
    MPC_Z_VEL_D_ACC: F32 = 0.0, [0.0, 2.0], "", "Vertical velocity D gain";
    MPC_XY_VEL_MAX: F32 = 12.0, [0.0, 20.0], "m/s", "Maximum horizontal velocity";
    MPC_XY_CRUISE: F32 = 5.0, [3.0, 20.0], "m/s", "Horizontal velocity in auto modes";
    MPC_Z_VEL_MAX_UP: F32 = 3.0, [0.5, 8.0], "m/s", "Maximum climb rate";
    MPC_Z_VEL_MAX_DN: F32 = 1.5, [0.5, 4.0], "m/s", "Maximum descent rate";
    MPC_Z_V_AUTO_DN: F32 = 1.5, [0.5, 4.0], "m/s", "Descent rate in auto modes (high above ground)";
    MPC_TILTMAX_AIR: F32 = 45.0, [20.0, 89.0], "deg", "Maximum tilt in the air";
    MPC_ACC_HOR: F32 = 3.0, [2.0, 15.0], "m/s^2", "Horizontal acceleration of the auto modes' trajectories";
    MPC_ACC_UP_MAX: F32 = 4.0, [2.0, 15.0], "m/s^2", "Upward acceleration of the auto modes' trajectories";
    MPC_ACC_DOWN_MAX: F32 = 3.0, [2.0, 15.0], "m/s^2", "Downward acceleration of the auto modes' trajectories";
    MPC_JERK_AUTO: F32 = 4.0, [1.0, 80.0], "m/s^3", "Jerk of the auto modes' stops (Hold, Land and Return entered at speed)";
    MPC_ACC_HOR_MAX: F32 = 5.0, [2.0, 15.0], "m/s^2", "Horizontal acceleration of manual Position mode (unused: no manual input)";
    MPC_THR_MIN: F32 = 0.12, [0.05, 0.5], "", "Minimum collective thrust in the air (fraction of maximum)";
    MPC_THR_MAX: F32 = 1.0, [0.0, 1.0], "", "Maximum collective thrust (fraction of maximum)";
    MPC_LAND_SPEED: F32 = 0.7, [0.2, 3.0], "m/s", "Landing descent rate (low)";
    MPC_LAND_ALT1: F32 = 10.0, [0.0, 122.0], "m", "Below this altitude the descent slows down";
    MPC_LAND_ALT2: F32 = 5.0, [0.0, 122.0], "m", "Below this altitude descend at MPC_LAND_SPEED";
    MPC_TKO_SPEED: F32 = 1.5, [1.0, 5.0], "m/s", "Takeoff climb rate";
    MPC_TKO_RAMP_T: F32 = 3.0, [0.0, 5.0], "s", "Takeoff velocity ramp time";
    // Multicopter attitude control.
    MC_ROLL_P: F32 = 6.5, [0.0, 12.0], "1/s", "Roll attitude gain";
    MC_PITCH_P: F32 = 6.5, [0.0, 12.0], "1/s", "Pitch attitude gain";
    MC_YAW_P: F32 = 2.8, [0.0, 5.0], "1/s", "Yaw attitude gain";
    MC_YAW_WEIGHT: F32 = 0.4, [0.0, 1.0], "", "Yaw weight in the attitude error (roll/pitch first)";
    MC_ROLLRATE_MAX: F32 = 220.0, [0.0, 1800.0], "deg/s", "Maximum roll rate";
    MC_PITCHRATE_MAX: F32 = 220.0, [0.0, 1800.0], "deg/s", "Maximum pitch rate";
    MC_YAWRATE_MAX: F32 = 200.0, [0.0, 1800.0], "deg/s", "Maximum yaw rate";
    // Land detector.
    LNDMC_Z_VEL_MAX: F32 = 0.25, [0.1, 10.0], "m/s", "Vertical speed below which the vehicle may be landed (a descent from 1.1 times it on is a commanded one)";
    LNDMC_XY_VEL_MAX: F32 = 1.5, [0.1, 10.0], "m/s", "Horizontal speed below which the vehicle may be landed";
    LNDMC_ROT_MAX: F32 = 20.0, [5.0, 360.0], "deg/s", "Rotation rate below which the vehicle may be landed";
    LNDMC_TRIG_TIME: F32 = 1.0, [0.1, 10.0], "s", "Time the landed conditions must hold";
}

/// The parameter values of one autopilot. Cheap to clone; no allocation after creation.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamTable {
    values: Vec<ParamValue>,
}

impl Default for ParamTable {
    fn default() -> Self {
        Self::px4_defaults()
    }
}

impl ParamTable {
    /// Every parameter at its PX4 default.
    pub fn px4_defaults() -> Self {
        Self { values: DEFS.iter().map(|d| d.default).collect() }
    }

    /// Number of parameters (`param_count`).
    pub fn len(&self) -> usize {
        self.values.len()
    }

    /// Always false: the table is never empty.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// Index of a parameter by its PX4 name (exact, case-sensitive, as PX4).
    pub fn index_of(&self, name: &str) -> Option<usize> {
        DEFS.iter().position(|d| d.name == name)
    }

    /// The definition (range, unit, description) of a parameter by name.
    pub fn def(&self, name: &str) -> Option<&'static ParamDef> {
        DEFS.iter().find(|d| d.name == name)
    }

    /// Value by name.
    pub fn get(&self, name: &str) -> Option<ParamValue> {
        self.index_of(name).map(|i| self.values[i])
    }

    /// Name and value at an index (`PARAM_REQUEST_READ` by index, `PARAM_REQUEST_LIST`).
    pub fn by_index(&self, i: usize) -> Option<(&'static str, ParamValue)> {
        Some((DEFS.get(i)?.name, *self.values.get(i)?))
    }

    /// Iterate over `(name, value)` in index order.
    pub fn iter(&self) -> impl Iterator<Item = (&'static str, ParamValue)> + '_ {
        DEFS.iter().zip(self.values.iter()).map(|(d, v)| (d.name, *v))
    }

    /// Set a parameter by name after checking its type, finiteness and range. Returns the
    /// value now stored.
    pub fn set(&mut self, name: &str, value: ParamValue) -> Result<ParamValue, ParamError> {
        let i = self.index_of(name).ok_or_else(|| ParamError::Unknown(name.to_owned()))?;
        let def = &DEFS[i];
        if std::mem::discriminant(&def.default) != std::mem::discriminant(&value) {
            return Err(ParamError::WrongType {
                name: def.name,
                expected: def.default.type_name(),
                got: value.type_name(),
            });
        }
        let v = value.as_f64();
        if !v.is_finite() {
            return Err(ParamError::NotFinite { name: def.name, value: v });
        }
        // A REAL32 value is checked against its bounds as REAL32 (what PARAM_SET carries):
        // a range end written in decimal must itself be accepted.
        let out_of_range = match value {
            ParamValue::F32(x) => x < def.min as f32 || x > def.max as f32,
            ParamValue::I32(_) => v < def.min || v > def.max,
        };
        if out_of_range {
            return Err(ParamError::OutOfRange { name: def.name, value: v, min: def.min, max: def.max });
        }
        self.values[i] = value;
        Ok(value)
    }

    /// Fast typed read for the controllers, as `f64` whatever the stored type.
    #[inline]
    pub fn f(&self, p: Param) -> f64 {
        self.values[p as usize].as_f64()
    }

    /// Fast typed read of an integer parameter (floats are truncated).
    #[inline]
    pub fn i(&self, p: Param) -> i32 {
        match self.values[p as usize] {
            ParamValue::I32(v) => v,
            ParamValue::F32(v) => v as i32,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_match_px4() {
        let t = ParamTable::px4_defaults();
        assert_eq!(t.get("MIS_TAKEOFF_ALT"), Some(ParamValue::F32(2.5)));
        assert_eq!(t.get("COM_OF_LOSS_T"), Some(ParamValue::F32(1.0)));
        assert_eq!(t.get("COM_OBL_RC_ACT"), Some(ParamValue::I32(0)));
        assert_eq!(t.get("COM_DISARM_LAND"), Some(ParamValue::F32(2.0)));
        assert_eq!(t.get("COM_DISARM_PRFLT"), Some(ParamValue::F32(10.0)));
        assert_eq!(t.get("MAV_SYS_ID"), Some(ParamValue::I32(1)));
        assert_eq!(t.get("MPC_LAND_SPEED"), Some(ParamValue::F32(0.7)));
        assert_eq!(t.get("no_such"), None);
        assert_eq!(t.f(Param::MPC_TILTMAX_AIR), 45.0);
    }

    #[test]
    fn index_order_is_stable_and_consistent() {
        let t = ParamTable::px4_defaults();
        assert_eq!(t.len(), DEFS.len());
        for (i, (name, value)) in t.iter().enumerate() {
            assert_eq!(t.index_of(name), Some(i));
            assert_eq!(t.by_index(i), Some((name, value)));
        }
        assert_eq!(t.by_index(t.len()), None);
        assert_eq!(t.index_of("MAV_SYS_ID"), Some(0));
        assert_eq!(DEFS[Param::MIS_TAKEOFF_ALT as usize].name, "MIS_TAKEOFF_ALT");
        // Names are unique and fit MAVLink's 16-byte param_id.
        for (i, d) in DEFS.iter().enumerate() {
            assert!(d.name.len() <= 16, "{}", d.name);
            assert_eq!(t.index_of(d.name), Some(i), "duplicate {}", d.name);
            let v = d.default.as_f64();
            assert!(v >= d.min && v <= d.max, "default of {} out of range", d.name);
        }
    }

    #[test]
    fn set_validates_type_range_and_finiteness() {
        let mut t = ParamTable::px4_defaults();
        assert_eq!(t.set("MIS_TAKEOFF_ALT", ParamValue::F32(5.0)), Ok(ParamValue::F32(5.0)));
        assert_eq!(t.f(Param::MIS_TAKEOFF_ALT), 5.0);
        assert!(matches!(t.set("MIS_TAKEOFF_ALT", ParamValue::I32(5)), Err(ParamError::WrongType { .. })));
        assert!(matches!(
            t.set("MIS_TAKEOFF_ALT", ParamValue::F32(f32::NAN)),
            Err(ParamError::NotFinite { .. })
        ));
        let err = t.set("COM_OBL_RC_ACT", ParamValue::I32(9)).unwrap_err();
        assert!(matches!(err, ParamError::OutOfRange { .. }));
        assert!(err.to_string().contains("COM_OBL_RC_ACT"));
        assert!(matches!(t.set("NOPE", ParamValue::I32(1)), Err(ParamError::Unknown(_))));
        // Just outside the range, as REAL32.
        assert!(matches!(t.set("BAT_LOW_THR", ParamValue::F32(0.1199)), Err(ParamError::OutOfRange { .. })));
        assert!(matches!(
            t.set("BAT_EMERGEN_THR", ParamValue::F32(0.1001)),
            Err(ParamError::OutOfRange { .. })
        ));
        // Refused values leave the old value in place.
        assert_eq!(t.get("COM_OBL_RC_ACT"), Some(ParamValue::I32(0)));
        assert_eq!(t.get("MIS_TAKEOFF_ALT"), Some(ParamValue::F32(5.0)));
    }

    #[test]
    fn range_ends_are_accepted_as_sent() {
        for d in DEFS {
            let mut t = ParamTable::px4_defaults();
            let (lo, hi) = match d.default {
                ParamValue::F32(_) => (ParamValue::F32(d.min as f32), ParamValue::F32(d.max as f32)),
                ParamValue::I32(_) => (ParamValue::I32(d.min as i32), ParamValue::I32(d.max as i32)),
            };
            assert_eq!(t.set(d.name, lo), Ok(lo), "{} min", d.name);
            assert_eq!(t.set(d.name, hi), Ok(hi), "{} max", d.name);
        }
    }
}
