//! The run configuration of the `neuronav-sim` binary (TOML): MAVLink links, streams, the
//! geodetic home, the clock and the Zenoh section.
//!
//! Every key is optional; unknown keys are rejected. Defaults (PX4 SITL conventions):
//!
//! | key | default | meaning |
//! |---|---|---|
//! | `mavlink.system_id` / `component_id` | `1` / `1` | the autopilot's MAVLink identity |
//! | `mavlink.gcs.bind` | `"0.0.0.0:18570"` | local address of the GCS link (port 0: any free port) |
//! | `mavlink.gcs.remote` | `"127.0.0.1:14550"` | where the GCS link sends before a client talks |
//! | `mavlink.api.bind` | `"0.0.0.0:14580"` | local address of the offboard/API link |
//! | `mavlink.api.remote` | `"127.0.0.1:14540"` | where the API link sends first (MAVSDK, companion) |
//! | `mavlink.streams.*_hz` | see [`StreamRates`] | stream rates in simulated time, 0 disables |
//! | `home.lat_deg` / `lon_deg` / `alt_amsl_m` | `47.397742` / `8.545594` / `488.0` | geodetic origin of local NED |
//! | `clock.mode` | `"realtime"` | `"realtime"`, `"accelerated:N"` or `"afap"` |
//! | `clock.tick_ms` | `2` | wall period of the paced loop, 0.1..=100 (tokio's timers count whole ms, so below 1 it acts as ~1 ms) |
//! | `clock.max_lag_s` | `0.25` | lag behind the pace, in wall seconds, after which the paced clock stops catching up |
//! | `clock.afap_batch_steps` | `100` | steps between I/O turns in as-fast-as-possible mode |
//! | `log.counters_interval_s` | `10.0` | wall period of the traffic/counter log line, 0 = never |
//! | `zenoh` | absent | sensor publishing over Zenoh; absent = off (see `zenoh_pub::config`) |

use std::net::SocketAddr;
use std::path::Path;

use neuronav_protocol::px4::{
    AUTOPILOT_COMPONENT_ID, AUTOPILOT_SYSTEM_ID, PX4_API_LOCAL_PORT, PX4_API_REMOTE_PORT, PX4_GCS_LOCAL_PORT,
    PX4_GCS_REMOTE_PORT,
};
use serde::{Deserialize, Serialize};

use crate::clock::ClockMode;
use crate::mavlink::geo::Geodetic;
use crate::mavlink::streams::StreamRates;
use crate::zenoh_pub::ZenohConfig;

/// Why a run config was rejected.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read run config {path}")]
    Read { path: String, source: std::io::Error },
    #[error("run config does not match the schema (see deploy/neuronav-sim.toml)")]
    Parse(#[from] toml::de::Error),
    #[error("run config: {0}")]
    Invalid(String),
}

/// One UDP link: where it binds and where it sends before anyone talks to it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LinkConfig {
    pub bind: SocketAddr,
    pub remote: SocketAddr,
}

impl LinkConfig {
    fn px4(local: u16, remote: u16) -> Self {
        Self {
            bind: SocketAddr::from(([0, 0, 0, 0], local)),
            remote: SocketAddr::from(([127, 0, 0, 1], remote)),
        }
    }
}

/// A `[mavlink.gcs]` / `[mavlink.api]` table as written: either key may be left out, and
/// then keeps that link's own default.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct LinkToml {
    bind: Option<SocketAddr>,
    remote: Option<SocketAddr>,
}

impl LinkToml {
    fn over(self, default: LinkConfig) -> LinkConfig {
        LinkConfig { bind: self.bind.unwrap_or(default.bind), remote: self.remote.unwrap_or(default.remote) }
    }
}

/// `[mavlink]` as written (the links' missing keys are filled in per link).
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct MavlinkToml {
    system_id: Option<u8>,
    component_id: Option<u8>,
    gcs: LinkToml,
    api: LinkToml,
    streams: Option<StreamRates>,
}

impl From<MavlinkToml> for MavlinkConfig {
    fn from(t: MavlinkToml) -> Self {
        let d = MavlinkConfig::default();
        MavlinkConfig {
            system_id: t.system_id.unwrap_or(d.system_id),
            component_id: t.component_id.unwrap_or(d.component_id),
            gcs: t.gcs.over(d.gcs),
            api: t.api.over(d.api),
            streams: t.streams.unwrap_or(d.streams),
        }
    }
}

/// `[mavlink]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "MavlinkToml")]
pub struct MavlinkConfig {
    pub system_id: u8,
    pub component_id: u8,
    pub gcs: LinkConfig,
    pub api: LinkConfig,
    pub streams: StreamRates,
}

impl Default for MavlinkConfig {
    fn default() -> Self {
        Self {
            system_id: AUTOPILOT_SYSTEM_ID,
            component_id: AUTOPILOT_COMPONENT_ID,
            gcs: LinkConfig::px4(PX4_GCS_LOCAL_PORT, PX4_GCS_REMOTE_PORT),
            api: LinkConfig::px4(PX4_API_LOCAL_PORT, PX4_API_REMOTE_PORT),
            streams: StreamRates::default(),
        }
    }
}

/// `[clock]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClockConfig {
    pub mode: ClockMode,
    pub tick_ms: f64,
    pub max_lag_s: f64,
    pub afap_batch_steps: u64,
}

impl Default for ClockConfig {
    fn default() -> Self {
        Self { mode: ClockMode::RealTime, tick_ms: 2.0, max_lag_s: 0.25, afap_batch_steps: 100 }
    }
}

/// `[log]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LogConfig {
    pub counters_interval_s: f64,
}

impl Default for LogConfig {
    fn default() -> Self {
        Self { counters_interval_s: 10.0 }
    }
}

/// The whole run config.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    pub mavlink: MavlinkConfig,
    pub home: Geodetic,
    pub clock: ClockConfig,
    pub log: LogConfig,
    /// Sensor publishing over Zenoh; `None` (no `[zenoh]` section) disables it.
    pub zenoh: Option<ZenohConfig>,
}

impl RunConfig {
    /// Parses and validates a TOML run config.
    pub fn from_toml_str(text: &str) -> Result<RunConfig, ConfigError> {
        let cfg: RunConfig = toml::from_str(text)?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Reads, parses and validates a TOML run config file.
    pub fn load(path: impl AsRef<Path>) -> Result<RunConfig, ConfigError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path)
            .map_err(|source| ConfigError::Read { path: path.display().to_string(), source })?;
        Self::from_toml_str(&text)
    }

    /// Checks ranges and consistency.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |m: String| Err(ConfigError::Invalid(m));
        let m = &self.mavlink;
        if m.system_id == 0 || m.component_id == 0 {
            return bad("mavlink.system_id and component_id must be 1..=255 (0 is broadcast)".into());
        }
        let (g, a) = (&m.gcs, &m.api);
        if g.bind.port() != 0 && g.bind == a.bind {
            return bad(format!("mavlink.gcs.bind and mavlink.api.bind are both {}", g.bind));
        }
        for (name, l) in [("gcs", g), ("api", a)] {
            if l.remote.port() == 0 || l.remote.ip().is_unspecified() {
                return bad(format!("mavlink.{name}.remote {} needs a host and a port", l.remote));
            }
        }
        m.streams.validate().map_err(|e| ConfigError::Invalid(format!("mavlink.streams: {e}")))?;
        if !self.home.is_valid() {
            return bad(format!("home {:?} must have |lat| <= 85, |lon| <= 180, finite altitude", self.home));
        }
        let c = &self.clock;
        c.mode.validate().map_err(|e| ConfigError::Invalid(e.to_string()))?;
        if !(c.tick_ms.is_finite() && (0.1..=100.0).contains(&c.tick_ms)) {
            return bad(format!("clock.tick_ms = {} must be in 0.1..=100", c.tick_ms));
        }
        if !(c.max_lag_s.is_finite() && c.max_lag_s > 0.0) {
            return bad(format!("clock.max_lag_s = {} must be > 0", c.max_lag_s));
        }
        if !(1..=1_000_000).contains(&c.afap_batch_steps) {
            return bad(format!("clock.afap_batch_steps = {} must be in 1..=1000000", c.afap_batch_steps));
        }
        let li = self.log.counters_interval_s;
        if !(li.is_finite() && li >= 0.0) {
            return bad(format!("log.counters_interval_s = {li} must be >= 0"));
        }
        if let Some(z) = &self.zenoh {
            z.validate().map_err(|e| ConfigError::Invalid(e.to_string()))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_config_is_px4_sitl() {
        let cfg = RunConfig::from_toml_str("").unwrap();
        assert_eq!(cfg.mavlink.gcs.bind.port(), 18570);
        assert_eq!(cfg.mavlink.gcs.remote.port(), 14550);
        assert_eq!(cfg.mavlink.api.bind.port(), 14580);
        assert_eq!(cfg.mavlink.api.remote.port(), 14540);
        assert_eq!(cfg.clock.mode, ClockMode::RealTime);
        assert!(cfg.zenoh.is_none());
    }

    #[test]
    fn shipped_default_config_parses_and_matches_the_defaults() {
        let text = include_str!("../../deploy/neuronav-sim.toml");
        let cfg = RunConfig::from_toml_str(text).unwrap();
        // The shipped file publishes the sensors with the default Zenoh settings, every key
        // written out.
        let expect =
            RunConfig { zenoh: Some(crate::zenoh_pub::ZenohConfig::default()), ..RunConfig::default() };
        assert_eq!(cfg, expect);
        for line in toml::to_string(&crate::zenoh_pub::ZenohConfig::default()).unwrap().lines() {
            let key = line.split(" = ").next().unwrap();
            assert!(
                text.lines().any(|l| l.starts_with(&format!("{key} = "))),
                "{key} not in the shipped file"
            );
        }
    }

    #[test]
    fn a_partial_table_keeps_the_defaults_of_the_keys_left_out() {
        let cfg = RunConfig::from_toml_str(
            "[mavlink.gcs]\nbind = \"0.0.0.0:5000\"\n[mavlink.api]\nremote = \"10.0.0.2:14541\"\n\
             [home]\nlat_deg = 10.0\n",
        )
        .unwrap();
        let d = RunConfig::default();
        assert_eq!(cfg.mavlink.gcs.bind, "0.0.0.0:5000".parse().unwrap());
        assert_eq!(cfg.mavlink.gcs.remote, d.mavlink.gcs.remote, "the GCS link's own default");
        assert_eq!(cfg.mavlink.api.bind, d.mavlink.api.bind, "the API link's own default");
        assert_eq!(cfg.mavlink.api.remote, "10.0.0.2:14541".parse().unwrap());
        assert_eq!((cfg.mavlink.system_id, cfg.mavlink.streams), (1, d.mavlink.streams));
        assert_eq!(cfg.home, crate::mavlink::geo::Geodetic { lat_deg: 10.0, ..d.home });
        // Unknown keys are still refused inside the links.
        let e = RunConfig::from_toml_str("[mavlink.api]\nbindd = \"0.0.0.0:1\"").unwrap_err();
        assert!(matches!(e, ConfigError::Parse(_)), "{e}");
    }

    #[test]
    fn bad_configs_are_rejected_with_a_reason() {
        for (text, needle) in [
            ("bogus = 1", "unknown field"),
            ("[mavlink]\nsystem_id = 0", "system_id"),
            ("[mavlink.gcs]\nbind = \"0.0.0.0:5000\"\nremote = \"0.0.0.0:14550\"", "remote"),
            ("[clock]\nmode = \"warp\"", "clock mode"),
            ("[clock]\nmode = \"accelerated:-2\"", "clock mode"),
            ("[home]\nlat_deg = 95.0\nlon_deg = 0.0\nalt_amsl_m = 0.0", "home"),
            ("[mavlink.streams]\nheartbeat_hz = 0.0", "heartbeat"),
            ("[clock]\ntick_ms = 0.0", "tick_ms"),
        ] {
            let e = RunConfig::from_toml_str(text).unwrap_err();
            // The reason may sit in the source (TOML errors) or in the message itself.
            let err = match &e {
                ConfigError::Parse(p) => format!("{e}: {p}"),
                other => other.to_string(),
            };
            assert!(err.contains(needle), "{text:?}: {err}");
        }
    }
}
