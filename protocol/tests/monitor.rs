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

/// Every finite f64, of either sign, including subnormals and both zeros (without a sign
/// flag proptest draws positive values only).
fn f() -> impl Strategy<Value = f64> {
    prop::num::f64::POSITIVE
        | prop::num::f64::NEGATIVE
        | prop::num::f64::NORMAL
        | prop::num::f64::SUBNORMAL
        | prop::num::f64::ZERO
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
fn a_nan_yaw_is_an_error_not_keep_the_current_yaw() {
    let sp = Setpoint { t_us: 0, vel_ned_m_s: [1.0, 0.0, 0.0], yaw_rad: Some(f64::NAN) };
    match try_to_json(&sp) {
        Err(ProtocolError::Json { message_type: "Setpoint", detail }) => {
            assert!(detail.starts_with("yaw_rad = NaN is not a finite number"), "{detail}");
        }
        Ok(bytes) => panic!("encoded as {}", String::from_utf8_lossy(&bytes)),
        Err(other) => panic!("{other}"),
    }
    let panic = std::panic::catch_unwind(|| to_json(&sp)).expect_err("to_json must not encode it");
    let text = panic.downcast_ref::<String>().map_or("", String::as_str);
    assert!(text.contains("JSON Setpoint: yaw_rad = NaN"), "{text}");
}

/// Sets one float of a message.
type Slot<T> = (&'static str, fn(&mut T, f64));

/// Every slot poisoned with each non-finite value is rejected, naming that slot; the slots
/// are all the floats of `base` (counted in its JSON form).
fn every_non_finite_float_is_rejected<T: MonitorMessage + Clone>(name: &str, base: &T, slots: &[Slot<T>]) {
    let value = serde_json::to_value(base).unwrap();
    fn floats(v: &serde_json::Value) -> usize {
        match v {
            serde_json::Value::Number(n) => usize::from(n.is_f64()),
            serde_json::Value::Array(a) => a.iter().map(floats).sum(),
            serde_json::Value::Object(o) => o.values().map(floats).sum(),
            _ => 0,
        }
    }
    assert_eq!(floats(&value), slots.len(), "{name}: a float of the message has no slot in the test");
    for &(path, set) in slots {
        let mut ok = base.clone();
        set(&mut ok, -2.5);
        assert!(try_to_json(&ok).is_ok(), "{name}.{path}: a finite value is fine");
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut m = base.clone();
            set(&mut m, bad);
            match try_to_json(&m) {
                Err(ProtocolError::Json { message_type, detail }) => {
                    assert_eq!(message_type, name);
                    assert!(
                        detail.starts_with(&format!("{path} = {bad} is not a finite number")),
                        "{detail}"
                    );
                }
                other => panic!("{name}.{path} = {bad}: {other:?}"),
            }
        }
    }
}

#[test]
fn every_float_of_every_message_must_be_finite_to_encode() {
    let bbox = Some(BBoxPx { x_min: 1.0, y_min: 2.0, x_max: 3.0, y_max: 4.0 });
    let sp = Setpoint { t_us: 1, vel_ned_m_s: [0.5; 3], yaw_rad: Some(0.5) };
    every_non_finite_float_is_rejected(
        "Setpoint",
        &sp,
        &[
            ("vel_ned_m_s[0]", |m, v| m.vel_ned_m_s[0] = v),
            ("vel_ned_m_s[1]", |m, v| m.vel_ned_m_s[1] = v),
            ("vel_ned_m_s[2]", |m, v| m.vel_ned_m_s[2] = v),
            ("yaw_rad", |m, v| m.yaw_rad = Some(v)),
        ],
    );
    let gate = GateTruth {
        id: 3,
        center_ned_m: [0.5; 3],
        vel_ned_m_s: [0.5; 3],
        axis_ned: [0.5; 3],
        major_radius_m: 0.5,
        minor_radius_m: 0.5,
        bbox_px: bbox,
    };
    let truth = Truth {
        t_us: 1,
        vehicle: VehicleTruth {
            pos_ned_m: [0.5; 3],
            vel_ned_m_s: [0.5; 3],
            q_frd_to_ned_wxyz: [0.5; 4],
            omega_frd_rad_s: [0.5; 3],
        },
        gates: vec![gate.clone(), gate],
        energy_j: 0.5,
    };
    /// The setters of every float of gate `$i`.
    macro_rules! gate_slots {
        ($i:literal) => {
            [
                (concat!("gates[", $i, "].center_ned_m[0]"), |m, v| m.gates[$i].center_ned_m[0] = v),
                (concat!("gates[", $i, "].center_ned_m[1]"), |m, v| m.gates[$i].center_ned_m[1] = v),
                (concat!("gates[", $i, "].center_ned_m[2]"), |m, v| m.gates[$i].center_ned_m[2] = v),
                (concat!("gates[", $i, "].vel_ned_m_s[0]"), |m, v| m.gates[$i].vel_ned_m_s[0] = v),
                (concat!("gates[", $i, "].vel_ned_m_s[1]"), |m, v| m.gates[$i].vel_ned_m_s[1] = v),
                (concat!("gates[", $i, "].vel_ned_m_s[2]"), |m, v| m.gates[$i].vel_ned_m_s[2] = v),
                (concat!("gates[", $i, "].axis_ned[0]"), |m, v| m.gates[$i].axis_ned[0] = v),
                (concat!("gates[", $i, "].axis_ned[1]"), |m, v| m.gates[$i].axis_ned[1] = v),
                (concat!("gates[", $i, "].axis_ned[2]"), |m, v| m.gates[$i].axis_ned[2] = v),
                (concat!("gates[", $i, "].major_radius_m"), |m, v| m.gates[$i].major_radius_m = v),
                (concat!("gates[", $i, "].minor_radius_m"), |m, v| m.gates[$i].minor_radius_m = v),
                (concat!("gates[", $i, "].bbox_px.x_min"), |m, v| {
                    m.gates[$i].bbox_px.as_mut().unwrap().x_min = v
                }),
                (concat!("gates[", $i, "].bbox_px.y_min"), |m, v| {
                    m.gates[$i].bbox_px.as_mut().unwrap().y_min = v
                }),
                (concat!("gates[", $i, "].bbox_px.x_max"), |m, v| {
                    m.gates[$i].bbox_px.as_mut().unwrap().x_max = v
                }),
                (concat!("gates[", $i, "].bbox_px.y_max"), |m, v| {
                    m.gates[$i].bbox_px.as_mut().unwrap().y_max = v
                }),
            ]
        };
    }
    let mut slots: Vec<Slot<Truth>> = vec![
        ("vehicle.pos_ned_m[0]", |m, v| m.vehicle.pos_ned_m[0] = v),
        ("vehicle.pos_ned_m[1]", |m, v| m.vehicle.pos_ned_m[1] = v),
        ("vehicle.pos_ned_m[2]", |m, v| m.vehicle.pos_ned_m[2] = v),
        ("vehicle.vel_ned_m_s[0]", |m, v| m.vehicle.vel_ned_m_s[0] = v),
        ("vehicle.vel_ned_m_s[1]", |m, v| m.vehicle.vel_ned_m_s[1] = v),
        ("vehicle.vel_ned_m_s[2]", |m, v| m.vehicle.vel_ned_m_s[2] = v),
        ("vehicle.q_frd_to_ned_wxyz[0]", |m, v| m.vehicle.q_frd_to_ned_wxyz[0] = v),
        ("vehicle.q_frd_to_ned_wxyz[1]", |m, v| m.vehicle.q_frd_to_ned_wxyz[1] = v),
        ("vehicle.q_frd_to_ned_wxyz[2]", |m, v| m.vehicle.q_frd_to_ned_wxyz[2] = v),
        ("vehicle.q_frd_to_ned_wxyz[3]", |m, v| m.vehicle.q_frd_to_ned_wxyz[3] = v),
        ("vehicle.omega_frd_rad_s[0]", |m, v| m.vehicle.omega_frd_rad_s[0] = v),
        ("vehicle.omega_frd_rad_s[1]", |m, v| m.vehicle.omega_frd_rad_s[1] = v),
        ("vehicle.omega_frd_rad_s[2]", |m, v| m.vehicle.omega_frd_rad_s[2] = v),
        ("energy_j", |m, v| m.energy_j = v),
    ];
    slots.extend::<[Slot<Truth>; 15]>(gate_slots!(0));
    slots.extend::<[Slot<Truth>; 15]>(gate_slots!(1));
    every_non_finite_float_is_rejected("Truth", &truth, &slots);

    let estimate = GateEstimate {
        t_us: 1,
        bbox_px: bbox,
        center_px: Some([0.5; 2]),
        confidence: 0.5,
        spike_count: 7,
        gate_pos_ned_m: Some([0.5; 3]),
        gate_vel_ned_m_s: Some([0.5; 3]),
    };
    every_non_finite_float_is_rejected(
        "GateEstimate",
        &estimate,
        &[
            ("bbox_px.x_min", |m, v| m.bbox_px.as_mut().unwrap().x_min = v),
            ("bbox_px.y_min", |m, v| m.bbox_px.as_mut().unwrap().y_min = v),
            ("bbox_px.x_max", |m, v| m.bbox_px.as_mut().unwrap().x_max = v),
            ("bbox_px.y_max", |m, v| m.bbox_px.as_mut().unwrap().y_max = v),
            ("center_px[0]", |m, v| m.center_px.as_mut().unwrap()[0] = v),
            ("center_px[1]", |m, v| m.center_px.as_mut().unwrap()[1] = v),
            ("confidence", |m, v| m.confidence = v),
            ("gate_pos_ned_m[0]", |m, v| m.gate_pos_ned_m.as_mut().unwrap()[0] = v),
            ("gate_pos_ned_m[1]", |m, v| m.gate_pos_ned_m.as_mut().unwrap()[1] = v),
            ("gate_pos_ned_m[2]", |m, v| m.gate_pos_ned_m.as_mut().unwrap()[2] = v),
            ("gate_vel_ned_m_s[0]", |m, v| m.gate_vel_ned_m_s.as_mut().unwrap()[0] = v),
            ("gate_vel_ned_m_s[1]", |m, v| m.gate_vel_ned_m_s.as_mut().unwrap()[1] = v),
            ("gate_vel_ned_m_s[2]", |m, v| m.gate_vel_ned_m_s.as_mut().unwrap()[2] = v),
        ],
    );

    let plan = Plan {
        t_us: 1,
        t_traj_s: 0.5,
        v_opt_m_s: 0.5,
        gate_y_star_m: 0.5,
        target_ned_m: [0.5; 3],
        bounce: true,
    };
    every_non_finite_float_is_rejected(
        "Plan",
        &plan,
        &[
            ("t_traj_s", |m, v| m.t_traj_s = v),
            ("v_opt_m_s", |m, v| m.v_opt_m_s = v),
            ("gate_y_star_m", |m, v| m.gate_y_star_m = v),
            ("target_ned_m[0]", |m, v| m.target_ned_m[0] = v),
            ("target_ned_m[1]", |m, v| m.target_ned_m[1] = v),
            ("target_ned_m[2]", |m, v| m.target_ned_m[2] = v),
        ],
    );

    let counters = BTreeMap::from([("rx".to_owned(), 1u64)]);
    let health = Health { t_us: 1, node: "n".into(), uptime_s: 0.5, counters, status: "ok".into() };
    every_non_finite_float_is_rejected("Health", &health, &[("uptime_s", |m, v| m.uptime_s = v)]);

    let status = Status {
        node: "n".into(),
        version: "0".into(),
        vehicle: VehicleId::new("d1").unwrap(),
        mode: "idle".into(),
        t_us: 1,
        uptime_s: 0.5,
        info: BTreeMap::from([("k".to_owned(), "v".to_owned())]),
    };
    every_non_finite_float_is_rejected("Status", &status, &[("uptime_s", |m, v| m.uptime_s = v)]);
}

#[test]
fn non_finite_floats_do_not_decode() {
    // `null` is `None` for an optional float and an error for any other; a number beyond
    // f64 is an error, not infinity; JSON has no NaN or Infinity literals.
    let sp = |vel: &str, yaw: &str| format!(r#"{{"t_us":0,"vel_ned_m_s":[{vel},0,0],"yaw_rad":{yaw}}}"#);
    let yaw = |json: String| from_json::<Setpoint>(json.as_bytes()).map(|s| s.yaw_rad);
    assert_eq!(yaw(sp("0", "null")), Ok(None));
    assert_eq!(yaw(sp("0", "1e308")), Ok(Some(1e308)));
    for bad in ["1e400", "-1e400", "NaN", "Infinity", "-Infinity", "\"NaN\""] {
        assert!(yaw(sp("0", bad)).is_err(), "yaw_rad {bad}");
        assert!(yaw(sp(bad, "null")).is_err(), "vel {bad}");
    }
    assert!(yaw(sp("null", "null")).is_err());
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
