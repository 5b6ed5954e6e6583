//! # neuronav-sim
//!
//! The bundled stand-in for a drone and its world: a quadrotor with rigid-body, rotor and
//! motor-electric physics (ground-truth energy), a PX4-like autopilot, a world of moving ring
//! gates, an event camera and a depth camera. The pure cores (`vehicle`, `autopilot`,
//! `world`, `camera`, `sim`) take time as an argument and do no I/O; the shells
//! (`mavlink`, `zenoh_pub`, `clock`, the `neuronav-sim` binary) put them on the wire.
//!
//! # Using it headless
//!
//! ```no_run
//! use neuronav_sim::autopilot::{AutopilotCommand, OffboardSetpoint};
//! use neuronav_sim::scenario::Scenario;
//! use neuronav_sim::sim::Sim;
//!
//! let scenario = Scenario::load("simulator/scenarios/default.toml").unwrap();
//! let mut sim = Sim::new(&scenario).unwrap();
//! sim.command(AutopilotCommand::Arm { force: false });
//! sim.command(AutopilotCommand::Takeoff { altitude_m: None });
//! sim.run_for(8.0);
//! println!("{:?} after {} s, {:.1} J", sim.state().pos_ned, sim.time_s(), sim.vehicle().energy_j());
//! # let _ = OffboardSetpoint::default();
//! ```
//!
//! `Sim` is `Send` and allocation-free per step, so sweeps run one simulation per thread.
//!
//! # Performance
//!
//! Measured on the 2-core development VM (AMD EPYC, one core per benchmark, other builds
//! running, so read them as lower bounds); rerun with `cargo bench -p neuronav-sim --bench
//! <name>`:
//!
//! | bench | what | figure |
//! |---|---|---|
//! | `physics` | vehicle steps (rigid body, 4 rotors, motor electrics, battery) | 517 k steps/s |
//! | `autopilot` | one cascaded-control update | 1.65 M updates/s |
//! | `sim` | whole headless step (autopilot, physics, world, scoring), offboard flight | 435 k steps/s; a whole gate flight: real-time factor ≈ 466 at 1 kHz |
//! | `sim` `world_scoring` | world and scoring alone (contact and clearance swept over each step) | 1.98 M steps/s (5 M when only the step ends were checked) |
//! | `neuronav-sim run --clock afap` | the same with both MAVLink links streaming | real-time factor ≈ 168 |
//! | `cameras` | physics + DVS + depth, see [`camera`] | see [`camera`] |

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
