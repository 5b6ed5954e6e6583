//! A whole-simulator step (autopilot, physics, world, scoring) allocates nothing: counted
//! with a wrapping global allocator over thousands of steps of a real offboard flight.
#![allow(unsafe_code)] // a counting GlobalAlloc needs `unsafe impl`; it only forwards to System.

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

use nalgebra::Vector3;
use neuronav_protocol::px4::Px4Mode;
use neuronav_sim::autopilot::{AutopilotCommand, CommandOutcome, OffboardSetpoint};
use neuronav_sim::scenario::Scenario;
use neuronav_sim::sim::Sim;

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: forwards the caller's layout unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System.alloc` with this layout (see `alloc`).
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn stepping_a_flying_sim_does_not_allocate() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/default.toml");
    let mut sim = Sim::new(&Scenario::load(path).unwrap()).unwrap();
    assert_eq!(sim.command(AutopilotCommand::Arm { force: false }), CommandOutcome::Accepted);
    sim.command(AutopilotCommand::Takeoff { altitude_m: None });
    sim.run_for(6.0);
    let sp = |v: Vector3<f64>| OffboardSetpoint { vel_ned: Some(v), ..OffboardSetpoint::default() };
    for _ in 0..60 {
        sim.set_offboard_setpoint(sp(Vector3::zeros()));
        sim.run_for(0.02);
    }
    assert_eq!(sim.command(AutopilotCommand::SetMode(Px4Mode::Offboard)), CommandOutcome::Accepted);
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    // 4 s of flight North through the gate's plane at 50 Hz setpoints: 4000 steps.
    for _ in 0..200 {
        sim.set_offboard_setpoint(sp(Vector3::new(1.5, 0.0, 0.0)));
        for _ in 0..20 {
            sim.step();
        }
    }
    let allocations = ALLOCATIONS.load(Ordering::Relaxed) - before;
    assert!(sim.state().pos_ned.x > 4.0, "flew through the gate plane: {:?}", sim.state().pos_ned);
    assert_eq!(allocations, 0, "allocations during 4000 steps");
    // The counter does count: building a score allocates its name and gate list.
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    assert_eq!(sim.score().gates.len(), 1);
    assert!(ALLOCATIONS.load(Ordering::Relaxed) > before);
}
