//! The simulator's Zenoh shell: publishes the sensors (event batches, depth images), the
//! ground truth and the simulator's health on the keys of [`neuronav_protocol::keys`], and
//! answers the status queryable.
//!
//! - [`config`]: the `[zenoh]` section (peer on loopback, multicast off by default).
//! - [`session`]: opens the session, declares the publishers up front, one publishing
//!   thread per stream with its own congestion policy (documented there), the status
//!   queryable.
//! - [`observer`]: the stepping side: runs the sensors, encodes, queues without waiting.
//! - [`truth`]: the ground-truth message, gate bounding boxes in DVS pixels; `history`: the
//!   vehicle's recent states, for the truth at a batch's end.
//! - [`counters`]: drop and send counters, reported in health.
//!
//! It contains no sensor model and no physics: it only puts bytes that the pure cores and the
//! protocol crate produced on the wire, and never makes the stepping thread wait.

pub mod config;
pub mod counters;
mod history;
pub mod observer;
pub mod session;
pub mod truth;

pub use config::{ZenohConfig, ZenohConfigError, ZenohMode};
pub use counters::{Counters, Stream};
pub use observer::{SensorPublisher, sensors_config};
pub use session::{StatusBoard, StreamPolicy, StreamSender, ZenohPubError, ZenohPublisher};

/// Starts the Zenoh shell for `scenario`: opens the session and returns it with the step
/// observer that runs the scenario's sensors (`[sensors]`, seeded by the scenario's seed) and
/// feeds the publishers. Hand the observer to the runner; after the run, `close` the
/// publisher.
pub async fn start(
    scenario: &crate::scenario::Scenario,
    cfg: &ZenohConfig,
) -> Result<(ZenohPublisher, SensorPublisher), ZenohPubError> {
    let sensors = sensors_config(scenario)?;
    let suite = crate::camera::SensorSuite::new(&sensors, scenario.seed)?;
    let (publisher, tx) = ZenohPublisher::start(cfg).await?;
    let status = publisher.status_board();
    status.set_info("scenario", scenario.name.clone());
    status.set_info("seed", scenario.seed.to_string());
    Ok((publisher, SensorPublisher::new(suite, tx, status, cfg)))
}
