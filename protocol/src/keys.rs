//! Zenoh key expressions of every neuronav topic.
//!
//! Every key is `neuronav/<vehicle>/<topic>`. Build keys with these functions, never with
//! `format!` at call sites, so that a topic is renamed in one place only. The vehicle id is
//! validated once, by [`VehicleId::new`], so every key built from it is a valid Zenoh key
//! expression with exactly one plain chunk for the vehicle, one that the wildcards of
//! `neuronav/*/status` or `neuronav/**` match.
//!
//! | function | key | payload |
//! |---|---|---|
//! | [`dvs`] | `neuronav/<id>/sensors/dvs` | event batch v1, [`crate::events`] |
//! | [`depth`] | `neuronav/<id>/sensors/depth` | depth image v1, [`crate::depth`] |
//! | [`truth`] | `neuronav/<id>/sim/truth` | JSON [`crate::monitor::Truth`] (simulator only, for evaluation) |
//! | [`perception_gate`] | `neuronav/<id>/perception/gate` | JSON [`crate::monitor::GateEstimate`] |
//! | [`planner_plan`] | `neuronav/<id>/planner/plan` | JSON [`crate::monitor::Plan`] |
//! | [`control_setpoint`] | `neuronav/<id>/control/setpoint` | JSON [`crate::monitor::Setpoint`] |
//! | [`health`] | `neuronav/<id>/health` | JSON [`crate::monitor::Health`] |
//! | [`status`] | `neuronav/<id>/status` | queryable, replies JSON [`crate::monitor::Status`] |
//! | [`all`] | `neuronav/<id>/**` | everything of one vehicle (for a tap or recorder) |
//!
//! This module only names things; it does not open sessions or publish.

use std::fmt;
use std::str::FromStr;

use crate::ProtocolError;

/// First chunk of every neuronav key.
pub const PREFIX: &str = "neuronav";

/// Longest vehicle id accepted, in bytes.
pub const VEHICLE_ID_MAX_LEN: usize = 64;

/// A vehicle's name: one chunk of a Zenoh key expression.
///
/// Non-empty, at most [`VEHICLE_ID_MAX_LEN`] bytes, free of the characters that have a
/// meaning in Zenoh key expressions (`/`, `*`, `$`, `?`, `#`), of whitespace and of control
/// characters, and not starting with `@`. Anything else (letters, digits, `-`, `_`, `.`,
/// non-ASCII letters, an `@` after the first character) is allowed.
///
/// So the id is always one plain chunk: not empty, not a wildcard (`*`, `**`, `$*`), and not
/// a verbatim chunk. Zenoh matches a chunk that starts with `@` only by the very same chunk,
/// never by `*` or `**`, so a subscriber to `neuronav/*/status` or `neuronav/**` would
/// silently miss a vehicle named `@sim`.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct VehicleId(String);

impl VehicleId {
    /// Validates `id` and makes it a vehicle id.
    pub fn new(id: &str) -> Result<VehicleId, ProtocolError> {
        let reject = |reason: String| ProtocolError::InvalidVehicleId { id: id.to_owned(), reason };
        if id.is_empty() {
            return Err(reject("must not be empty".to_owned()));
        }
        if id.len() > VEHICLE_ID_MAX_LEN {
            return Err(reject(format!("is {} bytes long, limit {VEHICLE_ID_MAX_LEN}", id.len())));
        }
        if let Some((at, c)) = id
            .char_indices()
            .find(|&(_, c)| matches!(c, '/' | '*' | '$' | '?' | '#') || c.is_whitespace() || c.is_control())
        {
            return Err(reject(format!(
                "character {c:?} at byte {at} is not allowed (no '/', '*', '$', '?', '#', \
                 whitespace or control characters)"
            )));
        }
        if id.starts_with('@') {
            return Err(reject(
                "must not start with '@' (Zenoh wildcards never match such a chunk, so \
                 subscribers to neuronav/*/... would miss this vehicle)"
                    .to_owned(),
            ));
        }
        Ok(VehicleId(id.to_owned()))
    }

    /// The id as text.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl fmt::Display for VehicleId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl FromStr for VehicleId {
    type Err = ProtocolError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        VehicleId::new(s)
    }
}

impl TryFrom<String> for VehicleId {
    type Error = ProtocolError;
    fn try_from(s: String) -> Result<Self, Self::Error> {
        VehicleId::new(&s)
    }
}

impl From<VehicleId> for String {
    fn from(id: VehicleId) -> String {
        id.0
    }
}

impl AsRef<str> for VehicleId {
    fn as_ref(&self) -> &str {
        &self.0
    }
}

/// Every topic of a vehicle, for code that handles them generically (recorders, taps).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Topic {
    Dvs,
    Depth,
    Truth,
    PerceptionGate,
    PlannerPlan,
    ControlSetpoint,
    Health,
    Status,
}

impl Topic {
    /// Every topic, in a fixed order.
    pub const ALL: [Topic; 8] = [
        Topic::Dvs,
        Topic::Depth,
        Topic::Truth,
        Topic::PerceptionGate,
        Topic::PlannerPlan,
        Topic::ControlSetpoint,
        Topic::Health,
        Topic::Status,
    ];

    /// The part of the key after `neuronav/<id>/`.
    pub const fn suffix(self) -> &'static str {
        match self {
            Topic::Dvs => "sensors/dvs",
            Topic::Depth => "sensors/depth",
            Topic::Truth => "sim/truth",
            Topic::PerceptionGate => "perception/gate",
            Topic::PlannerPlan => "planner/plan",
            Topic::ControlSetpoint => "control/setpoint",
            Topic::Health => "health",
            Topic::Status => "status",
        }
    }

    /// The full key of this topic for `vehicle`.
    pub fn key(self, vehicle: &VehicleId) -> String {
        let suffix = self.suffix();
        let mut key = String::with_capacity(PREFIX.len() + vehicle.0.len() + suffix.len() + 2);
        key.push_str(PREFIX);
        key.push('/');
        key.push_str(&vehicle.0);
        key.push('/');
        key.push_str(suffix);
        key
    }
}

/// Splits a concrete key (as seen on a received sample) into vehicle and topic.
pub fn parse_key(key: &str) -> Result<(VehicleId, Topic), ProtocolError> {
    let reject = |reason: &str| ProtocolError::UnknownKey { key: key.to_owned(), reason: reason.to_owned() };
    let rest = key
        .strip_prefix(PREFIX)
        .and_then(|r| r.strip_prefix('/'))
        .ok_or_else(|| reject("does not start with \"neuronav/\""))?;
    let (id, suffix) = rest.split_once('/').ok_or_else(|| reject("has no topic after the vehicle id"))?;
    let vehicle = VehicleId::new(id).map_err(|e| reject(&e.to_string()))?;
    let topic =
        Topic::ALL.into_iter().find(|t| t.suffix() == suffix).ok_or_else(|| reject("unknown topic"))?;
    Ok((vehicle, topic))
}

/// `neuronav/<id>/sensors/dvs`: event batches.
pub fn dvs(vehicle: &VehicleId) -> String {
    Topic::Dvs.key(vehicle)
}

/// `neuronav/<id>/sensors/depth`: depth images.
pub fn depth(vehicle: &VehicleId) -> String {
    Topic::Depth.key(vehicle)
}

/// `neuronav/<id>/sim/truth`: simulator ground truth (evaluation only, never for control).
pub fn truth(vehicle: &VehicleId) -> String {
    Topic::Truth.key(vehicle)
}

/// `neuronav/<id>/perception/gate`: the detector's and tracker's gate estimate.
pub fn perception_gate(vehicle: &VehicleId) -> String {
    Topic::PerceptionGate.key(vehicle)
}

/// `neuronav/<id>/planner/plan`: the planner's current plan.
pub fn planner_plan(vehicle: &VehicleId) -> String {
    Topic::PlannerPlan.key(vehicle)
}

/// `neuronav/<id>/control/setpoint`: the velocity setpoint sent to the autopilot.
pub fn control_setpoint(vehicle: &VehicleId) -> String {
    Topic::ControlSetpoint.key(vehicle)
}

/// `neuronav/<id>/health`: periodic health and counters of a node.
pub fn health(vehicle: &VehicleId) -> String {
    Topic::Health.key(vehicle)
}

/// `neuronav/<id>/status`: the status queryable (replies with a JSON status).
pub fn status(vehicle: &VehicleId) -> String {
    Topic::Status.key(vehicle)
}

/// `neuronav/<id>/**`: every topic of one vehicle.
pub fn all(vehicle: &VehicleId) -> String {
    let mut key = String::with_capacity(PREFIX.len() + vehicle.0.len() + 4);
    key.push_str(PREFIX);
    key.push('/');
    key.push_str(&vehicle.0);
    key.push_str("/**");
    key
}

#[cfg(test)]
mod tests {
    use super::*;

    fn id(s: &str) -> VehicleId {
        VehicleId::new(s).unwrap()
    }

    #[test]
    fn keys_are_the_documented_strings() {
        let v = id("drone-1");
        assert_eq!(dvs(&v), "neuronav/drone-1/sensors/dvs");
        assert_eq!(depth(&v), "neuronav/drone-1/sensors/depth");
        assert_eq!(truth(&v), "neuronav/drone-1/sim/truth");
        assert_eq!(perception_gate(&v), "neuronav/drone-1/perception/gate");
        assert_eq!(planner_plan(&v), "neuronav/drone-1/planner/plan");
        assert_eq!(control_setpoint(&v), "neuronav/drone-1/control/setpoint");
        assert_eq!(health(&v), "neuronav/drone-1/health");
        assert_eq!(status(&v), "neuronav/drone-1/status");
        assert_eq!(all(&v), "neuronav/drone-1/**");
    }

    #[test]
    fn every_key_parses_back() {
        let v = id("bebop_2.a");
        for t in Topic::ALL {
            assert_eq!(parse_key(&t.key(&v)).unwrap(), (v.clone(), t));
        }
        assert!(matches!(parse_key("other/x/health"), Err(ProtocolError::UnknownKey { .. })));
        assert!(matches!(parse_key("neuronav/x/nope"), Err(ProtocolError::UnknownKey { .. })));
        assert!(matches!(parse_key("neuronav/x"), Err(ProtocolError::UnknownKey { .. })));
        // A bad id names the key it came from and why.
        let err = parse_key("neuronav/*/health").unwrap_err();
        assert!(matches!(&err, ProtocolError::UnknownKey { key, .. } if key == "neuronav/*/health"), "{err}");
        assert!(err.to_string().contains('*'), "{err}");
    }

    #[test]
    fn bad_vehicle_ids_are_rejected_with_the_reason() {
        for bad in
            ["", "a/b", "a*", "*", "**", "$*", "$x", "q?", "#1", "a b", "tab\t", "nl\n", "\u{7}", "@", "@sim"]
        {
            match VehicleId::new(bad) {
                Err(ProtocolError::InvalidVehicleId { id, reason }) => {
                    assert_eq!(id, bad);
                    assert!(!reason.is_empty());
                }
                other => panic!("{bad:?} accepted: {other:?}"),
            }
        }
        let long = "x".repeat(VEHICLE_ID_MAX_LEN + 1);
        let err = VehicleId::new(&long).unwrap_err().to_string();
        assert!(err.contains("65 bytes long, limit 64"), "{err}");
        assert!(VehicleId::new(&"x".repeat(VEHICLE_ID_MAX_LEN)).is_ok());
        assert!(VehicleId::new("drone_1.sim-Ä").is_ok());
    }

    #[test]
    fn a_leading_at_sign_is_rejected_and_says_why() {
        let reason = |id: &str| match VehicleId::new(id) {
            Err(ProtocolError::InvalidVehicleId { reason, .. }) => reason,
            other => panic!("{id:?} accepted: {other:?}"),
        };
        for bad in ["@", "@sim", "@drone-1"] {
            assert!(reason(bad).contains("must not start with '@'"), "{bad:?}: {}", reason(bad));
        }
        // Only the first character makes a chunk verbatim.
        assert_eq!(id("drone@lab").as_str(), "drone@lab");
        assert_eq!(id("a@").as_str(), "a@");
        // Every way of getting an id goes through the same check.
        assert!("@sim".parse::<VehicleId>().is_err());
        assert!(serde_json::from_str::<VehicleId>("\"@sim\"").is_err());
        assert!(matches!(
            parse_key("neuronav/@sim/status"),
            Err(ProtocolError::UnknownKey { key, reason }) if key == "neuronav/@sim/status" && reason.contains("@sim")
        ));
    }

    #[test]
    fn vehicle_id_serde_validates() {
        let v: VehicleId = serde_json::from_str("\"d1\"").unwrap();
        assert_eq!(v.as_str(), "d1");
        assert_eq!(serde_json::to_string(&v).unwrap(), "\"d1\"");
        assert!(serde_json::from_str::<VehicleId>("\"a/b\"").is_err());
        assert_eq!("d2".parse::<VehicleId>().unwrap().to_string(), "d2");
    }
}
