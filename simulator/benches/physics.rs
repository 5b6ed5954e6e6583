//! Vehicle physics throughput: `Vehicle::step` at 1 kHz on one core, in steps per second.
//!
//! Run: `cargo bench -p neuronav-sim --bench physics`. Criterion reports the throughput as
//! "elem/s" (one element = one 1 ms physics step: ESC and motor sub-steps, battery, RK4
//! rigid body and floor contact).

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::Vector3;
use neuronav_sim::airframe::Airframe;
use neuronav_sim::vehicle::{MotorCommand, Vehicle, VehicleState};

const STEPS: u64 = 1000;
const DT_S: f64 = 1e-3;

fn hovering(af: &Airframe) -> VehicleState {
    let mut s = VehicleState::at_rest(Vector3::new(0.0, 0.0, -10.0));
    s.rotor_speed_rad_s = [af.hover_rotor_speed_rad_s(); 4];
    s.on_ground = false;
    s
}

fn bench_physics(c: &mut Criterion) {
    let af = Airframe::bebop2();
    let hover = af.hover_command();
    let mut group = c.benchmark_group("physics");
    group.throughput(Throughput::Elements(STEPS));

    // In flight, with commands that change every step (the ESCs and the rotors never settle).
    let mut v = Vehicle::new(af.clone(), hovering(&af));
    let mut k: u64 = 0;
    group.bench_function("vehicle_step_flying", |b| {
        b.iter(|| {
            for _ in 0..STEPS {
                k += 1;
                let wobble = 0.02 * ((k % 200) as f64 / 200.0 - 0.5);
                let cmd = MotorCommand([hover + wobble, hover + wobble, hover - wobble, hover - wobble]);
                v.step(black_box(&cmd), DT_S);
            }
            if v.state().pos_ned.z.abs() > 1.0e3 {
                v.reset_to(hovering(&af));
            }
            black_box(v.state());
        })
    });

    // Resting on the floor with the rotors idling (contact resolved every step).
    let mut g = Vehicle::new(af.clone(), VehicleState::at_rest(Vector3::zeros()));
    let idle = MotorCommand([0.5 * hover; 4]);
    group.bench_function("vehicle_step_on_ground", |b| {
        b.iter(|| {
            for _ in 0..STEPS {
                g.step(black_box(&idle), DT_S);
            }
            black_box(g.state());
        })
    });
    group.finish();
}

criterion_group!(benches, bench_physics);
criterion_main!(benches);
