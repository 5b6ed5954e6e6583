//! Monitoring messages: JSON round trips of every type, forward compatibility (unknown
//! fields ignored, missing optional fields are `None`), and errors for bad JSON.

use std::collections::BTreeMap;

use neuronav_protocol::ProtocolError;
use neuronav_protocol::keys::{Topic, VehicleId};
use neuronav_protocol::monitor::{
    BBoxPx, GateEstimate, GateTruth, Health, MonitorMessage, Plan, Setpoint, Status, Truth, VehicleTruth,
    from_json, to_json, try_to_json,
};
use proptest::prelude::*;
use serde::de::DeserializeOwned;

/// Every finite f64, including subnormals and both zeros.
fn f() -> impl Strategy<Value = f64> {
    prop::num::f64::NORMAL | prop::num::f64::SUBNORMAL | prop::num::f64::ZERO
}

fn v3() -> impl Strategy<Value = [f64; 3]> {
    [f(), f(), f()]
}

fn bbox() -> impl Strategy<Value = BBoxPx> {
    (f(), f(), f(), f()).prop_map(|(x_min, y_min, x_max, y_max)| BBoxPx { x_min, y_min, x_max, y_max })
}

fn truth() -> impl Strategy<Value = Truth> {
    let vehicle = (v3(), v3(), [f(), f(), f(), f()], v3()).prop_map(|(p, v, q, w)| VehicleTruth {
        pos_ned_m: p,
        vel_ned_m_s: v,
        q_frd_to_ned_wxyz: q,
        omega_frd_rad_s: w,
    });
    let gate = (any::<u32>(), v3(), v3(), v3(), f(), f(), proptest::option::of(bbox())).prop_map(
        |(id, c, v, a, r, t, bbox_px)| GateTruth {
            id,
            center_ned_m: c,
            vel_ned_m_s: v,
            axis_ned: a,
            major_radius_m: r,
            minor_radius_m: t,
            bbox_px,
        },
    );
    (any::<u64>(), vehicle, proptest::collection::vec(gate, 0..4), f())
        .prop_map(|(t_us, vehicle, gates, energy_j)| Truth { t_us, vehicle, gates, energy_j })
}

fn gate_estimate() -> impl Strategy<Value = GateEstimate> {
    (
        any::<u64>(),
        proptest::option::of(bbox()),
        proptest::option::of([f(), f()]),
        f(),
        any::<u64>(),
        proptest::option::of(v3()),
        proptest::option::of(v3()),
    )
        .prop_map(|(t_us, bbox_px, center_px, confidence, spike_count, p, v)| GateEstimate {
            t_us,
            bbox_px,
            center_px,
            confidence,
            spike_count,
            gate_pos_ned_m: p,
            gate_vel_ned_m_s: v,
        })
}

fn plan() -> impl Strategy<Value = Plan> {
    (any::<u64>(), f(), f(), f(), v3(), any::<bool>()).prop_map(|(t_us, t, v, y, target, bounce)| Plan {
        t_us,
        t_traj_s: t,
        v_opt_m_s: v,
        gate_y_star_m: y,
        target_ned_m: target,
        bounce,
    })
}

fn setpoint() -> impl Strategy<Value = Setpoint> {
    (any::<u64>(), v3(), proptest::option::of(f())).prop_map(|(t_us, vel_ned_m_s, yaw_rad)| Setpoint {
        t_us,
        vel_ned_m_s,
        yaw_rad,
    })
}

fn health() -> impl Strategy<Value = Health> {
    let counters = proptest::collection::btree_map(any::<String>(), any::<u64>(), 0..6);
    (any::<u64>(), any::<String>(), f(), counters, any::<String>()).prop_map(
        |(t_us, node, uptime_s, counters, status)| Health { t_us, node, uptime_s, counters, status },
    )
}

fn status() -> impl Strategy<Value = Status> {
    let info = proptest::collection::btree_map(any::<String>(), any::<String>(), 0..4);
    let vehicle = "[a-zA-Z0-9_.-]{1,64}".prop_map(|s| VehicleId::new(&s).unwrap());
    (any::<String>(), any::<String>(), vehicle, any::<String>(), any::<u64>(), f(), info).prop_map(
        |(node, version, vehicle, mode, t_us, uptime_s, info)| Status {
            node,
            version,
            vehicle,
            mode,
            t_us,
            uptime_s,
            info,
        },
    )
}

fn round_trips<T: MonitorMessage + PartialEq + std::fmt::Debug>(msg: &T) -> Result<(), TestCaseError> {
    let bytes = to_json(msg);
    prop_assert!(std::str::from_utf8(&bytes).is_ok());
    prop_assert_eq!(&from_json::<T>(&bytes).unwrap(), msg);
    prop_assert_eq!(try_to_json(msg).unwrap(), bytes);
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1_000))]

    #[test] fn truth_round_trips(m in truth()) { round_trips(&m)?; }
    #[test] fn gate_estimate_round_trips(m in gate_estimate()) { round_trips(&m)?; }
    #[test] fn plan_round_trips(m in plan()) { round_trips(&m)?; }
    #[test] fn setpoint_round_trips(m in setpoint()) { round_trips(&m)?; }
    #[test] fn health_round_trips(m in health()) { round_trips(&m)?; }
    #[test] fn status_round_trips(m in status()) { round_trips(&m)?; }
}

fn decode_all(bytes: &[u8]) {
    fn one<T: DeserializeOwned>(b: &[u8]) {
        if let Err(e) = from_json::<T>(b) {
            assert!(matches!(e, ProtocolError::Json { .. }));
        }
    }
    one::<Truth>(bytes);
    one::<GateEstimate>(bytes);
    one::<Plan>(bytes);
    one::<Setpoint>(bytes);
    one::<Health>(bytes);
    one::<Status>(bytes);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(10_000))]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
        decode_all(&bytes);
    }

    /// Nearly-valid JSON: a real message with a few bytes changed.
    #[test]
    fn corrupted_json_never_panics(
        m in truth(),
        flips in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..4),
    ) {
        let mut bytes = to_json(&m);
        for (at, b) in flips {
            let i = at.index(bytes.len());
            bytes[i] = b;
        }
        decode_all(&bytes);
    }
}

#[test]
fn wire_names_are_the_field_names() {
    let sp = Setpoint { t_us: 5, vel_ned_m_s: [1.0, -0.5, 0.0], yaw_rad: None };
    assert_eq!(
        String::from_utf8(to_json(&sp)).unwrap(),
        r#"{"t_us":5,"vel_ned_m_s":[1.0,-0.5,0.0],"yaw_rad":null}"#
    );
    let mut counters = BTreeMap::new();
    counters.insert("rx_events".to_owned(), 12u64);
    let h = Health { t_us: 1, node: "sim".into(), uptime_s: 2.5, counters, status: "ok".into() };
    assert_eq!(
        String::from_utf8(to_json(&h)).unwrap(),
        r#"{"t_us":1,"node":"sim","uptime_s":2.5,"counters":{"rx_events":12},"status":"ok"}"#
    );
}

#[test]
fn unknown_fields_are_ignored_and_missing_options_are_none() {
    let json = br#"{"t_us":7,"vel_ned_m_s":[0,0,1],"added_in_a_later_version":{"x":[1,2]}}"#;
    let sp: Setpoint = from_json(json).unwrap();
    assert_eq!(sp, Setpoint { t_us: 7, vel_ned_m_s: [0.0, 0.0, 1.0], yaw_rad: None });
    let g: GateEstimate = from_json(br#"{"t_us":1,"confidence":0.5,"spike_count":3,"extra":true}"#).unwrap();
    assert_eq!((g.bbox_px, g.center_px, g.gate_pos_ned_m, g.gate_vel_ned_m_s), (None, None, None, None));
}

#[test]
fn bad_json_is_a_protocol_error_naming_the_type_and_problem() {
    let e = from_json::<Setpoint>(br#"{"t_us":7}"#).unwrap_err();
    match &e {
        ProtocolError::Json { message_type, detail } => {
            assert_eq!(*message_type, "Setpoint");
            assert!(detail.contains("missing field `vel_ned_m_s`"), "{detail}");
        }
        other => panic!("{other}"),
    }
    assert!(e.to_string().starts_with("JSON Setpoint: "), "{e}");
    let e = from_json::<Plan>(br#"{"t_us":-1}"#).unwrap_err();
    assert!(e.to_string().contains("Plan"), "{e}");
    // A vehicle id that is not a valid key chunk is rejected on decode too.
    let bad = br#"{"node":"c","version":"0","vehicle":"a/b","mode":"idle","t_us":0,"uptime_s":0,"info":{}}"#;
    let e = from_json::<Status>(bad).unwrap_err();
    assert!(e.to_string().contains("invalid vehicle id"), "{e}");
    assert!(from_json::<Truth>(b"").is_err());
    assert!(from_json::<Truth>(b"null").is_err());
}

#[test]
fn non_finite_floats_do_not_decode() {
    let sp = Setpoint { t_us: 0, vel_ned_m_s: [f64::NAN, 0.0, 0.0], yaw_rad: None };
    assert!(from_json::<Setpoint>(&to_json(&sp)).is_err());
}

#[test]
fn each_message_names_its_topic() {
    assert_eq!(Truth::TOPIC, Topic::Truth);
    assert_eq!(GateEstimate::TOPIC, Topic::PerceptionGate);
    assert_eq!(Plan::TOPIC, Topic::PlannerPlan);
    assert_eq!(Setpoint::TOPIC, Topic::ControlSetpoint);
    assert_eq!(Health::TOPIC, Topic::Health);
    assert_eq!(Status::TOPIC, Topic::Status);
    let b = BBoxPx { x_min: 1.0, y_min: 2.0, x_max: 3.0, y_max: 6.0 };
    assert_eq!(b.center(), [2.0, 4.0]);
}
