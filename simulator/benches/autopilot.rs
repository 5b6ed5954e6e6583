//! Autopilot throughput: one `Autopilot::update` (navigator, land detector, failsafe checks
//! and the full control cascade down to the mixer) per 1 ms step, on one core.
//!
//! Run: `cargo bench -p neuronav-sim --bench autopilot`. Criterion reports "elem/s" (one
//! element = one control step). The state is a real in-flight state from a closed-loop
//! flight (offboard velocity 2 m/s), replayed so that only the autopilot is timed.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::Vector3;
use neuronav_protocol::px4::Px4Mode;
use neuronav_sim::airframe::Airframe;
use neuronav_sim::autopilot::{Autopilot, AutopilotCommand, OffboardSetpoint, ParamTable};
use neuronav_sim::vehicle::{Vehicle, VehicleState};

const STEPS: u64 = 1000;
const DT_S: f64 = 1e-3;

/// Fly: arm, take off, offboard at 2 m/s; returns the autopilot, recent states and the time.
fn flying() -> (Autopilot, Vec<VehicleState>, f64) {
    let af = Airframe::bebop2();
    let mut ap = Autopilot::new(&af, ParamTable::px4_defaults());
    let mut v = Vehicle::new(af, VehicleState::at_rest(Vector3::zeros()));
    let sp = OffboardSetpoint { vel_ned: Some(Vector3::new(2.0, 0.0, 0.0)), ..Default::default() };
    let mut t = 0.0;
    let mut states = Vec::new();
    let _ = ap.handle_command(t, v.state(), AutopilotCommand::Arm { force: false });
    let _ = ap.handle_command(t, v.state(), AutopilotCommand::Takeoff { altitude_m: None });
    for k in 0..20_000u32 {
        if k >= 10_000 && k % 50 == 0 {
            ap.set_offboard_setpoint(t, sp);
        }
        if k == 11_500 {
            let _ = ap.handle_command(t, v.state(), AutopilotCommand::SetMode(Px4Mode::Offboard));
        }
        let cmd = ap.update(t, v.state(), DT_S);
        v.step(&cmd, DT_S);
        t += DT_S;
        if k >= 20_000 - STEPS as u32 {
            states.push(*v.state());
        }
    }
    assert_eq!(ap.status().mode, Px4Mode::Offboard);
    (ap, states, t)
}

fn bench_autopilot(c: &mut Criterion) {
    let (mut ap, states, mut t) = flying();
    let sp = OffboardSetpoint { vel_ned: Some(Vector3::new(2.0, 0.0, 0.0)), ..Default::default() };
    let mut group = c.benchmark_group("autopilot");
    group.throughput(Throughput::Elements(STEPS));
    group.bench_function("update_offboard_velocity", |b| {
        b.iter(|| {
            for (k, s) in states.iter().enumerate() {
                if k % 50 == 0 {
                    ap.set_offboard_setpoint(t, sp);
                }
                black_box(ap.update(t, black_box(s), DT_S));
                t += DT_S;
            }
        })
    });
    group.finish();
}

criterion_group!(benches, bench_autopilot);
criterion_main!(benches);
