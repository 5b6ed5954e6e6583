//! # neuronav-sim
//!
//! The bundled stand-in for a drone and its world: a quadrotor with rigid-body, rotor and
//! motor-electric physics (ground-truth energy), a PX4-like autopilot, a world of moving ring
//! gates, an event camera and a depth camera. The pure cores (`vehicle`, `autopilot`,
//! `world`, `camera`, `sim`) take time as an argument and do no I/O; the shells
//! (`mavlink`, `zenoh_pub`, `clock`, the `neuronav-sim` binary) put them on the wire.

pub mod airframe;
pub mod autopilot;
pub mod camera;
pub mod clock;
pub mod config;
pub mod dvs_stats;
pub mod mavlink;
pub mod runner;
pub mod scenario;
pub mod sim;
pub mod vehicle;
pub mod world;
pub mod zenoh_pub;
