//! The MAVLink parameter protocol over the autopilot's [`ParamTable`].
//!
//! PARAM_VALUE carries every value in a float field. Like PX4, integer parameters are
//! encoded *bytewise* (the int32's bits in the float; `MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE`
//! is advertised), which is what MAVSDK and QGroundControl expect from PX4. Incoming
//! PARAM_SET values for integer parameters are accepted both bytewise and as a plain
//! numeric cast (what pymavlink scripts tend to send), see [`decode_set_value`].

use mavlink::dialects::common::{MavMessage, MavParamType, PARAM_VALUE_DATA};
use mavlink::types::CharArray;

use crate::autopilot::{ParamTable, ParamValue};

/// Builds PARAM_VALUE for the parameter at `index`, or `None` when out of range.
pub fn param_value_at(table: &ParamTable, index: usize) -> Option<MavMessage> {
    let (name, value) = table.by_index(index)?;
    Some(param_value(name, value, index, table.len()))
}

/// Builds PARAM_VALUE for a named parameter, or `None` when it does not exist.
pub fn param_value_named(table: &ParamTable, name: &str) -> Option<MavMessage> {
    let index = table.index_of(name)?;
    param_value_at(table, index)
}

/// PARAM_VALUE for one parameter with the table's count and this parameter's index.
pub fn param_value(name: &str, value: ParamValue, index: usize, count: usize) -> MavMessage {
    let (param_value, param_type) = encode_value(value);
    MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
        param_value,
        param_count: count.min(u16::MAX as usize) as u16,
        param_index: index.min(u16::MAX as usize) as u16,
        param_id: param_id(name),
        param_type,
    })
}

/// Wire encoding of a value: REAL32 as is, INT32 bytewise.
pub fn encode_value(value: ParamValue) -> (f32, MavParamType) {
    match value {
        ParamValue::F32(v) => (v, MavParamType::MAV_PARAM_TYPE_REAL32),
        ParamValue::I32(v) => (f32::from_bits(v as u32), MavParamType::MAV_PARAM_TYPE_INT32),
    }
}

/// A parameter name as the 16-byte, NUL-padded `param_id` field.
pub fn param_id(name: &str) -> CharArray<16> {
    CharArray::from(name)
}

/// The name in a `param_id` field: up to the first NUL, `None` if not ASCII.
pub fn param_name(id: &CharArray<16>) -> Option<String> {
    let raw: &[u8] = &id[..];
    let end = raw.iter().position(|&b| b == 0).unwrap_or(raw.len());
    let name = &raw[..end];
    (!name.is_empty() && name.iter().all(|b| b.is_ascii_graphic()))
        .then(|| String::from_utf8_lossy(name).into_owned())
}

/// Interprets a PARAM_SET value for a parameter whose current value is `current` (the
/// table's type wins over the message's `param_type`). For integer parameters a value that
/// is a small bit pattern (zero or subnormal as a float) is taken bytewise, otherwise an
/// integral float is cast; anything else is refused.
pub fn decode_set_value(current: ParamValue, wire: f32) -> Option<ParamValue> {
    match current {
        ParamValue::F32(_) => wire.is_finite().then_some(ParamValue::F32(wire)),
        ParamValue::I32(_) => {
            if wire == 0.0 || wire.is_subnormal() || (wire.is_nan() && bytewise_is_plausible(wire)) {
                Some(ParamValue::I32(wire.to_bits() as i32))
            } else if wire.is_finite()
                && wire.fract() == 0.0
                && (i32::MIN as f32..=i32::MAX as f32).contains(&wire)
            {
                Some(ParamValue::I32(wire as i32))
            } else {
                None
            }
        }
    }
}

/// Small negative integers encoded bytewise are NaN bit patterns; accept those.
fn bytewise_is_plausible(wire: f32) -> bool {
    let i = wire.to_bits() as i32;
    (-1_000_000..=1_000_000).contains(&i)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ints_are_bytewise_and_floats_plain() {
        let (v, t) = encode_value(ParamValue::I32(3));
        assert_eq!(t, MavParamType::MAV_PARAM_TYPE_INT32);
        assert_eq!(v.to_bits(), 3);
        let (v, t) = encode_value(ParamValue::F32(2.5));
        assert_eq!((v, t), (2.5, MavParamType::MAV_PARAM_TYPE_REAL32));
    }

    #[test]
    fn set_values_decode_both_ways_for_ints() {
        let int = ParamValue::I32(0);
        assert_eq!(decode_set_value(int, f32::from_bits(2)), Some(ParamValue::I32(2)));
        assert_eq!(decode_set_value(int, 2.0), Some(ParamValue::I32(2)));
        assert_eq!(decode_set_value(int, 0.0), Some(ParamValue::I32(0)));
        assert_eq!(decode_set_value(int, f32::from_bits((-1i32) as u32)), Some(ParamValue::I32(-1)));
        assert_eq!(decode_set_value(int, -1.0), Some(ParamValue::I32(-1)));
        assert_eq!(decode_set_value(int, 2.5), None);
        let float = ParamValue::F32(1.0);
        assert_eq!(decode_set_value(float, 4.5), Some(ParamValue::F32(4.5)));
        assert_eq!(decode_set_value(float, f32::NAN), None);
    }

    #[test]
    fn names_round_trip_and_bad_names_are_refused() {
        let id = param_id("MIS_TAKEOFF_ALT");
        assert_eq!(param_name(&id).as_deref(), Some("MIS_TAKEOFF_ALT"));
        let id16 = param_id("ABCDEFGHIJKLMNOP");
        assert_eq!(param_name(&id16).as_deref(), Some("ABCDEFGHIJKLMNOP"));
        assert_eq!(param_name(&param_id("")), None);
        assert_eq!(param_name(&CharArray::new([0xFFu8; 16])), None);
    }

    #[test]
    fn param_value_has_count_and_index() {
        let table = ParamTable::px4_defaults();
        let i = table.index_of("MIS_TAKEOFF_ALT").expect("parameter exists");
        let Some(MavMessage::PARAM_VALUE(p)) = param_value_named(&table, "MIS_TAKEOFF_ALT") else {
            panic!("no PARAM_VALUE");
        };
        assert_eq!(usize::from(p.param_index), i);
        assert_eq!(usize::from(p.param_count), table.len());
        assert_eq!(param_name(&p.param_id).as_deref(), Some("MIS_TAKEOFF_ALT"));
        assert!(param_value_at(&table, table.len()).is_none());
        assert!(param_value_named(&table, "NO_SUCH_PARAM").is_none());
    }
}
