//! The `[zenoh]` section of the simulator's run config: how the simulator's Zenoh session
//! is opened and how deep each stream's local queue is.
//!
//! Defaults (every key optional, unknown keys rejected):
//!
//! | key | default | meaning |
//! |---|---|---|
//! | `vehicle_id` | `"drone1"` | the `<vehicle>` chunk of every key, `neuronav/<vehicle>/...`: up to 64 bytes, no `/`, `*`, `$`, `?`, `#`, whitespace or control characters, no leading `@` ([`VehicleId`]) |
//! | `mode` | `"peer"` | `"peer"` (talk directly to other peers) or `"client"` (through a router) |
//! | `listen` | `["tcp/127.0.0.1:7447"]` | endpoints this session listens on (loopback by default; any address may be given); a client does not listen |
//! | `connect` | `[]` | endpoints to connect to (peers retry forever); a client needs at least one (its router) |
//! | `multicast_scouting` | `false` | multicast discovery; off, so the session finds nobody by itself: it talks to the endpoints above and to what its peers tell it of (Zenoh's gossip, on as in Zenoh's defaults, so that peers connected to the simulator also reach each other) |
//! | `health_period_s` | `1.0` | period of the health message, simulated seconds |
//! | `dvs_queue` | `1024` | local queue of event batches (1.0 s of events at 1 ms batches) |
//! | `depth_queue` | `2` | local queue of depth images |
//! | `truth_queue` | `256` | local queue of ground-truth messages |
//! | `health_queue` | `8` | local queue of health messages |
//!
//! `listen` and `connect` are always given to Zenoh explicitly, so an empty `listen` means no
//! listener (not Zenoh's own default, a random port on every interface). A session with
//! neither could reach nobody, so `validate()` requires at least one endpoint in `listen` or
//! `connect`. This module only describes the session; `session.rs` opens it.

use serde::{Deserialize, Serialize};

use neuronav_protocol::keys::VehicleId;

/// Why a `[zenoh]` section was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ZenohConfigError {
    #[error("zenoh.vehicle_id {id:?}: {reason}")]
    VehicleId { id: String, reason: String },
    #[error("zenoh.{field}: endpoint {endpoint:?} must look like <proto>/<address>, e.g. tcp/127.0.0.1:7447")]
    Endpoint { field: &'static str, endpoint: String },
    #[error("zenoh: listen and connect are both empty; give at least one endpoint")]
    NoEndpoint,
    #[error("zenoh: mode = \"client\" talks only through a router: give its endpoint in connect")]
    ClientWithoutConnect,
    #[error("zenoh.{field} = {value}: must be in {min}..={max}")]
    OutOfRange { field: &'static str, value: f64, min: f64, max: f64 },
}

/// Zenoh session role.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ZenohMode {
    /// Talks directly to other peers (the default on one host).
    #[default]
    Peer,
    /// Talks only through a router (`zenohd`), e.g. from a shared test bench.
    Client,
}

impl ZenohMode {
    pub fn as_str(self) -> &'static str {
        match self {
            ZenohMode::Peer => "peer",
            ZenohMode::Client => "client",
        }
    }
}

/// The simulator's Zenoh settings. See the module docs for the defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ZenohConfig {
    pub vehicle_id: String,
    pub mode: ZenohMode,
    pub listen: Vec<String>,
    pub connect: Vec<String>,
    pub multicast_scouting: bool,
    pub health_period_s: f64,
    pub dvs_queue: usize,
    pub depth_queue: usize,
    pub truth_queue: usize,
    pub health_queue: usize,
}

/// Default listen endpoint: Zenoh's usual port, loopback only.
pub const DEFAULT_LISTEN: &str = "tcp/127.0.0.1:7447";

impl Default for ZenohConfig {
    fn default() -> Self {
        Self {
            vehicle_id: "drone1".to_owned(),
            mode: ZenohMode::Peer,
            listen: vec![DEFAULT_LISTEN.to_owned()],
            connect: Vec::new(),
            multicast_scouting: false,
            health_period_s: 1.0,
            dvs_queue: 1024,
            depth_queue: 2,
            truth_queue: 256,
            health_queue: 8,
        }
    }
}

const QUEUE_MAX: usize = 1 << 20;

impl ZenohConfig {
    /// Checks every field; the error names the field, the value and the limit.
    pub fn validate(&self) -> Result<(), ZenohConfigError> {
        self.vehicle()?;
        for (field, list) in [("listen", &self.listen), ("connect", &self.connect)] {
            for e in list {
                let ok = e.split_once('/').is_some_and(|(proto, addr)| {
                    !proto.is_empty() && proto.chars().all(|c| c.is_ascii_alphanumeric()) && !addr.is_empty()
                });
                if !ok {
                    return Err(ZenohConfigError::Endpoint { field, endpoint: e.clone() });
                }
            }
        }
        if self.listen.is_empty() && self.connect.is_empty() {
            return Err(ZenohConfigError::NoEndpoint);
        }
        if self.mode == ZenohMode::Client && self.connect.is_empty() {
            return Err(ZenohConfigError::ClientWithoutConnect);
        }
        if !(self.health_period_s.is_finite() && (0.01..=3600.0).contains(&self.health_period_s)) {
            return Err(ZenohConfigError::OutOfRange {
                field: "health_period_s",
                value: self.health_period_s,
                min: 0.01,
                max: 3600.0,
            });
        }
        for (field, q) in [
            ("dvs_queue", self.dvs_queue),
            ("depth_queue", self.depth_queue),
            ("truth_queue", self.truth_queue),
            ("health_queue", self.health_queue),
        ] {
            if !(1..=QUEUE_MAX).contains(&q) {
                return Err(ZenohConfigError::OutOfRange {
                    field,
                    value: q as f64,
                    min: 1.0,
                    max: QUEUE_MAX as f64,
                });
            }
        }
        Ok(())
    }

    /// The validated vehicle id.
    pub fn vehicle(&self) -> Result<VehicleId, ZenohConfigError> {
        VehicleId::new(&self.vehicle_id)
            .map_err(|e| ZenohConfigError::VehicleId { id: self.vehicle_id.clone(), reason: e.to_string() })
    }

    /// The endpoints the session listens on: `listen` for a peer, none for a client.
    pub fn listen_endpoints(&self) -> &[String] {
        match self.mode {
            ZenohMode::Peer => &self.listen,
            ZenohMode::Client => &[],
        }
    }

    /// The equivalent Zenoh session config: mode, multicast scouting and both endpoint lists
    /// as JSON5 fragments inserted into Zenoh's defaults.
    pub fn to_zenoh(&self) -> Result<zenoh::Config, zenoh::Error> {
        let mut c = zenoh::Config::default();
        c.insert_json5("mode", &serde_json::to_string(self.mode.as_str())?)?;
        c.insert_json5("scouting/multicast/enabled", if self.multicast_scouting { "true" } else { "false" })?;
        c.insert_json5("listen/endpoints", &serde_json::to_string(self.listen_endpoints())?)?;
        c.insert_json5("connect/endpoints", &serde_json::to_string(&self.connect)?)?;
        Ok(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_router_config_is_what_its_comments_say() {
        // deploy/zenoh-router.json5 is for zenohd; it is parsed here by the same Zenoh.
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/zenoh-router.json5");
        let z = zenoh::Config::from_file(path).unwrap();
        assert_eq!(z.get_json("mode").unwrap(), "\"router\"");
        assert_eq!(z.get_json("scouting/multicast/enabled").unwrap(), "false");
        assert_eq!(z.get_json("listen/endpoints").unwrap(), "[\"tcp/0.0.0.0:7447\"]");
    }

    #[test]
    fn defaults_are_loopback_peer_without_multicast() {
        let c: ZenohConfig = toml::from_str("").unwrap();
        assert_eq!(c, ZenohConfig::default());
        c.validate().unwrap();
        assert_eq!(c.listen, vec!["tcp/127.0.0.1:7447".to_owned()]);
        assert!(!c.multicast_scouting);
        let z = c.to_zenoh().unwrap();
        assert_eq!(z.get_json("mode").unwrap(), "\"peer\"");
        assert_eq!(z.get_json("scouting/multicast/enabled").unwrap(), "false");
        assert!(z.get_json("listen/endpoints").unwrap().contains("tcp/127.0.0.1:7447"));
    }

    #[test]
    fn unknown_keys_and_bad_values_are_rejected() {
        assert!(toml::from_str::<ZenohConfig>("listn = []").is_err());
        assert!(toml::from_str::<ZenohConfig>("mode = \"router\"").is_err());
        let bad = |t: &str| toml::from_str::<ZenohConfig>(t).unwrap().validate().unwrap_err();
        assert!(matches!(bad("vehicle_id = \"a/b\""), ZenohConfigError::VehicleId { .. }));
        assert!(matches!(bad("listen = [\"127.0.0.1:7447\"]"), ZenohConfigError::Endpoint { .. }));
        assert_eq!(bad("listen = []"), ZenohConfigError::NoEndpoint);
        assert!(bad("health_period_s = 0.0").to_string().contains("health_period_s = 0"));
        assert!(bad("dvs_queue = 0").to_string().contains("dvs_queue"));
        let ok: ZenohConfig =
            toml::from_str("listen = []\nconnect = [\"tcp/127.0.0.1:7000\"]\nmode = \"client\"").unwrap();
        ok.validate().unwrap();
        assert_eq!(ok.to_zenoh().unwrap().get_json("mode").unwrap(), "\"client\"");
        // A client without a router to connect to could never publish; its default `listen`
        // does not count (a client does not listen).
        assert_eq!(bad("mode = \"client\""), ZenohConfigError::ClientWithoutConnect);
        let client: ZenohConfig =
            toml::from_str("mode = \"client\"\nconnect = [\"tcp/10.0.0.2:7447\"]").unwrap();
        client.validate().unwrap();
        assert!(client.listen_endpoints().is_empty());
        assert_eq!(client.to_zenoh().unwrap().get_json("listen/endpoints").unwrap(), "[]");
    }
}
