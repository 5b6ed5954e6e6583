//! Whole-simulator speed, headless and without cameras: physics + autopilot + world +
//! scoring per step, world + scoring alone, and the real-time factor of a complete gate
//! flight.
//!
//! Run: `cargo bench -p neuronav-sim --bench sim`. Throughput is reported in elements/s,
//! one element = one 1 ms step, so `Kelem/s` / 1000 is the real-time factor; a summary
//! table is printed at the end.

use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

use criterion::{Criterion, Throughput, criterion_group};
use nalgebra::Vector3;
use neuronav_protocol::px4::Px4Mode;
use neuronav_sim::autopilot::{AutopilotCommand, OffboardSetpoint};
use neuronav_sim::scenario::Scenario;
use neuronav_sim::sim::Sim;
use neuronav_sim::vehicle::VehicleState;
use neuronav_sim::world::World;
use neuronav_sim::world::scoring::Scorer;

const STEPS: u64 = 1000;

fn scenario() -> Scenario {
    Scenario::load(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/default.toml"))
        .expect("shipped scenario")
}

fn vel_sp(v: Vector3<f64>) -> OffboardSetpoint {
    OffboardSetpoint { vel_ned: Some(v), yaw_rad: Some(0.0), ..OffboardSetpoint::default() }
}

/// Arms, climbs to the start altitude and enters offboard (as the tests do).
fn airborne_offboard() -> Sim {
    let mut sim = Sim::new(&scenario()).expect("sim");
    sim.command(AutopilotCommand::Arm { force: false });
    sim.command(AutopilotCommand::Takeoff { altitude_m: None });
    sim.run_until(20.0, |s| (s.state().pos_ned.z + 1.5).abs() < 0.05 && s.state().vel_ned.norm() < 0.05);
    for _ in 0..60 {
        sim.set_offboard_setpoint(vel_sp(Vector3::zeros()));
        sim.run_for(0.02);
    }
    sim.command(AutopilotCommand::SetMode(Px4Mode::Offboard));
    sim
}

/// A whole flight: takeoff, offboard, through the gate steered on truth, 3 s hover.
fn full_flight() -> Sim {
    let mut sim = airborne_offboard();
    let depth = sim.world().gate_configs()[0].depth_m;
    while sim.state().pos_ned.x < depth + 1.0 && sim.time_s() < 60.0 {
        let s = *sim.state();
        let t_go = (depth - s.pos_ned.x).max(0.0) / s.vel_ned.x.max(1.0);
        let gate = sim.world().gate_at(0, sim.time_s() + t_go).expect("gate");
        let ve = (gate.center_ned.y - s.pos_ned.y) / t_go.max(0.3);
        sim.set_offboard_setpoint(vel_sp(Vector3::new(2.0, ve.clamp(-3.0, 3.0), 2.0 * (-1.5 - s.pos_ned.z))));
        sim.run_for(0.02);
    }
    for _ in 0..150 {
        sim.set_offboard_setpoint(vel_sp(Vector3::zeros()));
        sim.run_for(0.02);
    }
    sim
}

fn steps(c: &mut Criterion) {
    let mut g = c.benchmark_group("sim_step");
    g.throughput(Throughput::Elements(STEPS));
    let mut sim = Sim::new(&scenario()).expect("sim");
    g.bench_function("disarmed_on_ground", |b| {
        b.iter(|| {
            for _ in 0..STEPS {
                sim.step();
            }
            black_box(sim.state().pos_ned)
        })
    });
    let mut sim = airborne_offboard();
    g.bench_function("offboard_circle", |b| {
        b.iter(|| {
            // A 1 m/s circle at 50 Hz setpoints: full cascade, moving gate, live scoring.
            for k in 0..STEPS {
                if k % 20 == 0 {
                    let w = sim.time_s() * 0.5;
                    sim.set_offboard_setpoint(vel_sp(Vector3::new(w.cos(), w.sin(), 0.0)));
                }
                sim.step();
            }
            black_box(sim.state().pos_ned)
        })
    });
    g.finish();

    // World and scoring alone (the part of a step that is neither physics nor control),
    // on a two-gate course with a room and a pillar.
    let two = Scenario::load(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/two_gates.toml"))
        .expect("shipped");
    let mut world = World::new(&two.world_config()).expect("world");
    let start = VehicleState::at_rest(Vector3::zeros());
    let mut scorer = Scorer::new(&two.scoring, 0.2, &world, &start, 0.0, 0.0);
    let mut k: u64 = 0;
    let mut g = c.benchmark_group("world_scoring");
    g.throughput(Throughput::Elements(STEPS));
    g.bench_function("advance_and_score", |b| {
        b.iter(|| {
            for _ in 0..STEPS {
                k += 1;
                let t = k as f64 * 1e-3;
                let x = (t * 0.7).sin() * 8.0;
                let state = VehicleState {
                    pos_ned: Vector3::new(x, 0.3, -1.5),
                    vel_ned: Vector3::new(5.6 * (t * 0.7).cos(), 0.0, 0.0),
                    on_ground: false,
                    ..start
                };
                world.advance_to(t);
                scorer.update(t, &state, t * 30.0, &world);
            }
            black_box(scorer.passed())
        })
    });
    g.finish();

    let mut g = c.benchmark_group("flight");
    g.sample_size(10);
    let n = full_flight().steps();
    g.throughput(Throughput::Elements(n));
    g.bench_function("default_gate_flight", |b| b.iter(|| black_box(full_flight().score())));
    g.finish();
}

/// Real-time factor of whole flights, timed directly: simulated seconds per wall second.
fn summary() {
    let runs = 5;
    let start = Instant::now();
    let mut sim_s = 0.0;
    let mut steps = 0;
    for _ in 0..runs {
        let sim = full_flight();
        sim_s += sim.time_s();
        steps += sim.steps();
        black_box(sim.score());
    }
    let wall = start.elapsed().as_secs_f64();
    eprintln!(
        "\nwhole simulator, headless, no cameras, 1 thread, {runs} gate flights of {:.1} s:",
        sim_s / runs as f64
    );
    eprintln!("  steps/s          {:>12.0}", steps as f64 / wall);
    eprintln!("  real-time factor {:>12.0}", sim_s / wall);
}

criterion_group!(benches, steps);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    summary();
}
