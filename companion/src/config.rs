//! The companion's TOML configuration: typed, unknown keys rejected, every default
//! documented here and in `deploy/neuronav-companion.toml`.

use std::net::SocketAddr;
use std::path::Path;

use neuronav_protocol::keys::VehicleId;
use serde::Deserialize;

/// Why a configuration was rejected.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read config file {path}: {source}")]
    Read { path: String, source: std::io::Error },
    #[error("invalid config: {0}")]
    Parse(#[from] toml::de::Error),
    #[error("invalid config value `{field}` = {value}: {reason}")]
    Invalid { field: &'static str, value: String, reason: String },
}

/// The whole configuration file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CompanionConfig {
    /// Vehicle id used in every Zenoh key (`neuronav/<vehicle_id>/...`). Default `"drone1"`.
    pub vehicle_id: String,
    /// The MAVLink link to the autopilot.
    pub mavlink: MavlinkConfig,
}

impl Default for CompanionConfig {
    fn default() -> Self {
        Self { vehicle_id: "drone1".to_owned(), mavlink: MavlinkConfig::default() }
    }
}

/// The MAVLink link to the autopilot (PX4's offboard/API link).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MavlinkConfig {
    /// Local UDP address to listen on. PX4 sends its API link from port 14580 to 14540, so
    /// the default is `0.0.0.0:14540` (what MAVSDK calls `udpin://0.0.0.0:14540`).
    pub listen: SocketAddr,
    /// Our MAVLink system id. Default 1 (same system as the autopilot, as PX4 expects of an
    /// onboard computer).
    pub system_id: u8,
    /// Our MAVLink component id. Default 191 (`MAV_COMP_ID_ONBOARD_COMPUTER`).
    pub component_id: u8,
    /// Autopilot system id to follow. Default 1.
    pub autopilot_system_id: u8,
    /// The link counts as lost after this long without an autopilot HEARTBEAT (checked every
    /// quarter of it, whatever `heartbeat_period_ms` is). Default 3000 ms (MAVSDK's value).
    pub heartbeat_timeout_ms: u64,
    /// Period of our own HEARTBEAT. Default 1000 ms.
    pub heartbeat_period_ms: u64,
}

impl Default for MavlinkConfig {
    fn default() -> Self {
        Self {
            listen: SocketAddr::from(([0, 0, 0, 0], neuronav_protocol::px4::PX4_API_REMOTE_PORT)),
            system_id: neuronav_protocol::px4::AUTOPILOT_SYSTEM_ID,
            component_id: neuronav_protocol::px4::COMPANION_COMPONENT_ID,
            autopilot_system_id: neuronav_protocol::px4::AUTOPILOT_SYSTEM_ID,
            heartbeat_timeout_ms: 3000,
            heartbeat_period_ms: 1000,
        }
    }
}

impl CompanionConfig {
    /// Parse and validate a TOML document.
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let cfg: CompanionConfig = toml::from_str(text)?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Read, parse and validate a TOML file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| ConfigError::Read { path: path.display().to_string(), source })?;
        Self::from_toml_str(&text)
    }

    /// Check every value against its allowed range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        VehicleId::new(&self.vehicle_id).map_err(|e| ConfigError::Invalid {
            field: "vehicle_id",
            value: format!("{:?}", self.vehicle_id),
            reason: e.to_string(),
        })?;
        let m = &self.mavlink;
        if m.system_id == 0 {
            return Err(invalid("mavlink.system_id", 0, "must be 1..=255"));
        }
        if m.component_id == 0 {
            return Err(invalid("mavlink.component_id", 0, "must be 1..=255"));
        }
        if m.autopilot_system_id == 0 {
            return Err(invalid("mavlink.autopilot_system_id", 0, "must be 1..=255"));
        }
        if !(100..=60_000).contains(&m.heartbeat_timeout_ms) {
            return Err(invalid(
                "mavlink.heartbeat_timeout_ms",
                m.heartbeat_timeout_ms,
                "must be 100..=60000",
            ));
        }
        if !(100..=10_000).contains(&m.heartbeat_period_ms) {
            return Err(invalid("mavlink.heartbeat_period_ms", m.heartbeat_period_ms, "must be 100..=10000"));
        }
        Ok(())
    }
}

fn invalid(field: &'static str, value: impl ToString, reason: &str) -> ConfigError {
    ConfigError::Invalid { field, value: value.to_string(), reason: reason.to_owned() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_file_gives_documented_defaults() {
        let cfg = CompanionConfig::from_toml_str("").unwrap();
        assert_eq!(cfg, CompanionConfig::default());
        assert_eq!(cfg.mavlink.listen.port(), 14540);
        assert_eq!(cfg.mavlink.component_id, 191);
    }

    #[test]
    fn unknown_keys_are_rejected() {
        let err = CompanionConfig::from_toml_str("[mavlink]\nlisten_port = 3\n").unwrap_err();
        assert!(err.to_string().contains("listen_port"), "{err}");
    }

    #[test]
    fn bad_values_name_the_field() {
        let err = CompanionConfig::from_toml_str("vehicle_id = \"a/b\"\n").unwrap_err();
        assert!(err.to_string().contains("vehicle_id"), "{err}");
        let err = CompanionConfig::from_toml_str("[mavlink]\nheartbeat_timeout_ms = 5\n").unwrap_err();
        assert!(err.to_string().contains("mavlink.heartbeat_timeout_ms"), "{err}");
    }

    #[test]
    fn shipped_config_parses() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/neuronav-companion.toml");
        let cfg = CompanionConfig::load(&path).unwrap();
        assert_eq!(cfg, CompanionConfig::default(), "the annotated file documents the defaults");
    }

    #[test]
    fn missing_file_is_a_clear_error() {
        let err = CompanionConfig::load(Path::new("/nonexistent/neuronav.toml")).unwrap_err();
        assert!(err.to_string().contains("/nonexistent/neuronav.toml"), "{err}");
    }
}
