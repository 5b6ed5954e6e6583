//! Event and depth camera speed: events per second generated and the real-time factor of
//! physics + autopilot + world + DVS + depth at the three DVS presets, with the gate 2 m
//! ahead sliding across at 4 m/s (bouncing between ±2 m) in the default room, the vehicle
//! hovering in offboard mode; then the same while flying forward at 1 m/s (the whole
//! background moves, so every DVS sample is a full render). "Hovering" is a velocity-hold
//! of zero that is still settling after the switch to offboard: the vehicle sinks by a few
//! mm/s (~3 mm/s during the default 1 s, 1.5 mm/s two seconds later), which is what
//! re-renders background rows (`background rows re-rendered` in the table): the floor below
//! the camera first, and every row whose nearest surface is the far wall 6 m ahead at once.
//!
//! Run: `cargo bench -p neuronav-sim --bench cameras` (one core; prints a table). Set
//! `CAMERAS_BENCH_SECONDS` to change the simulated duration of the hover rows (default 1;
//! the forward-flight rows run a fifth of it) and
//! `CAMERAS_BENCH_FILTER` (e.g. `davis346 hover`) to run only matching rows; set
//! `CAMERAS_BENCH_BATCH_END=1` to also render at every 1 ms batch end
//! (`render.sample_at_batch_end = true`) instead of only as often as the image motion needs,
//! `CAMERAS_BENCH_PX_STEP` to change `render.max_px_per_step` (default 1 px of background
//! motion per render sample; larger values render less often and blur the event timing), and
//! `CAMERAS_BENCH_GATE_PX_STEP` to change `render.max_gate_px_per_step` (default 4 px of gate
//! motion per sample, the silhouette timed within it; 1 renders as the previous version did)
//! and `CAMERAS_BENCH_TUBE_FRACTION` to change `render.max_tube_fraction_per_step` (default
//! 0.1 of the tube's apparent width per sample), `CAMERAS_BENCH_BG_TOL` to change
//! `render.bg_tolerance_px` (default 0.05 px of image motion before a cached background row
//! is re-rendered). `CAMERAS_BENCH_REPEAT=N` runs each row N times and prints the median run
//! with the range of RTF_cpu: on a shared machine one run can be 30 % off.

#![allow(clippy::print_stdout)]

use std::time::Instant;

use nalgebra::Vector3;
use neuronav_protocol::px4::Px4Mode;
use neuronav_sim::autopilot::{AutopilotCommand, OffboardSetpoint};
use neuronav_sim::camera::{SensorOutputs, SensorSuite, SensorsConfig};
use neuronav_sim::scenario::Scenario;
use neuronav_sim::sim::Sim;

const SCENARIO: &str = r#"
name = "cameras-bench"
seed = 1
[physics]
dt_s = 0.001
[vehicle]
airframe = "bebop2"
[[gates]]
depth_m = 2.0
speed_m_s = 4.0
half_range_m = 2.0
[room]
"#;

/// CPU time this thread has run, s (Linux scheduler statistics); `None` elsewhere. On a
/// loaded machine wall-clock time includes waiting for a core, CPU time does not.
fn thread_cpu_s() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    Some(text.split_whitespace().next()?.parse::<f64>().ok()? * 1e-9)
}

fn vel_sp(v: Vector3<f64>) -> OffboardSetpoint {
    OffboardSetpoint { vel_ned: Some(v), yaw_rad: Some(0.0), ..OffboardSetpoint::default() }
}

fn airborne(scenario: &Scenario) -> Sim {
    let mut sim = Sim::new(scenario).expect("sim");
    sim.command(AutopilotCommand::Arm { force: false });
    sim.command(AutopilotCommand::Takeoff { altitude_m: None });
    sim.run_until(20.0, |s| (s.state().pos_ned.z + 1.5).abs() < 0.05 && s.state().vel_ned.norm() < 0.05);
    for _ in 0..100 {
        sim.set_offboard_setpoint(vel_sp(Vector3::zeros()));
        sim.run_for(0.02);
    }
    sim.command(AutopilotCommand::SetMode(Px4Mode::Offboard));
    sim
}

struct Row {
    preset: &'static str,
    motion: &'static str,
    sim_s: f64,
    physics_s: f64,
    total_s: f64,
    cpu_s: Option<f64>,
    events: u64,
    full: u64,
    incremental: u64,
    renders: u64,
    ring_rays: u64,
    dvs_pixels: u64,
    bg_rows: u64,
    depth_frames: u64,
}

impl Row {
    /// Simulated seconds per second of CPU time (per wall-clock second where that is not known).
    fn rtf_cpu(&self) -> f64 {
        self.sim_s / self.cpu_s.unwrap_or(self.total_s)
    }
}

fn run(preset: &'static str, forward_m_s: f64, seconds: f64, scenario: &Scenario) -> Row {
    let mut cfg = SensorsConfig::preset(preset).expect("preset");
    cfg.dvs.render.sample_at_batch_end = std::env::var_os("CAMERAS_BENCH_BATCH_END").is_some();
    if let Some(px) = std::env::var("CAMERAS_BENCH_PX_STEP").ok().and_then(|v| v.parse().ok()) {
        cfg.dvs.render.max_px_per_step = px;
    }
    if let Some(px) = std::env::var("CAMERAS_BENCH_GATE_PX_STEP").ok().and_then(|v| v.parse().ok()) {
        cfg.dvs.render.max_gate_px_per_step = px;
    }
    if let Some(f) = std::env::var("CAMERAS_BENCH_TUBE_FRACTION").ok().and_then(|v| v.parse().ok()) {
        cfg.dvs.render.max_tube_fraction_per_step = f;
    }
    if let Some(px) = std::env::var("CAMERAS_BENCH_BG_TOL").ok().and_then(|v| v.parse().ok()) {
        cfg.dvs.render.bg_tolerance_px = px;
    }
    let mut sim = airborne(scenario);
    let mut suite = SensorSuite::new(&cfg, 1).expect("suite");
    let mut out = SensorOutputs::default();
    let sp = vel_sp(Vector3::new(forward_m_s, 0.0, 0.0));
    // Warm-up (buffers, first full render) outside the timing.
    for _ in 0..100 {
        sim.set_offboard_setpoint(sp);
        sim.step();
        suite.step(sim.time_s(), sim.state(), sim.world(), &mut out);
    }
    let before = suite.stats();
    let steps = (seconds / sim.dt_s()).round() as u64;
    let mut physics = std::time::Duration::ZERO;
    let mut events = 0u64;
    let cpu0 = thread_cpu_s();
    let t0 = Instant::now();
    for k in 0..steps {
        let p0 = Instant::now();
        if k % 20 == 0 {
            sim.set_offboard_setpoint(sp);
        }
        sim.step();
        physics += p0.elapsed();
        suite.step(sim.time_s(), sim.state(), sim.world(), &mut out);
        events += out.event_batches.iter().map(|b| b.1.len() as u64).sum::<u64>();
        std::hint::black_box(&out.depth);
    }
    let total = t0.elapsed().as_secs_f64();
    let cpu_s = thread_cpu_s().zip(cpu0).map(|(b, a)| b - a);
    let after = suite.stats();
    Row {
        preset,
        motion: if forward_m_s > 0.0 { "fwd 1 m/s" } else { "hover" },
        sim_s: steps as f64 * sim.dt_s(),
        physics_s: physics.as_secs_f64(),
        total_s: total,
        cpu_s,
        events,
        full: after.render.full_renders - before.render.full_renders,
        incremental: after.render.incremental_renders - before.render.incremental_renders,
        renders: after.dvs_renders - before.dvs_renders,
        ring_rays: after.render.ring_rays - before.render.ring_rays,
        dvs_pixels: after.dvs.pixels_processed - before.dvs.pixels_processed,
        bg_rows: after.render.bg_rows - before.render.bg_rows,
        depth_frames: after.depth_frames - before.depth_frames,
    }
}

fn main() {
    // `cargo bench` passes `--bench`; `cargo test --benches` runs it as a smoke test.
    let smoke = !std::env::args().any(|a| a == "--bench");
    let seconds: f64 = std::env::var("CAMERAS_BENCH_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(if smoke { 0.05 } else { 1.0 });
    let scenario = Scenario::from_toml_str(SCENARIO).expect("bench scenario");
    println!(
        "\n{:<9} {:<10} {:>6} {:>8} {:>8} {:>8} {:>7} {:>10} {:>9} {:>8} {:>11} {:>10} {:>6}",
        "preset",
        "motion",
        "sim_s",
        "wall_s",
        "RTF",
        "RTF_cpu",
        "phys_%",
        "events",
        "Mev/s_sim",
        "Mev/s",
        "renders/s",
        "full/inc",
        "depth"
    );
    let filter = std::env::var("CAMERAS_BENCH_FILTER").unwrap_or_default();
    let repeat: usize =
        std::env::var("CAMERAS_BENCH_REPEAT").ok().and_then(|s| s.parse().ok()).unwrap_or(1).max(1);
    for (forward, preset) in
        [0.0, 1.0].into_iter().flat_map(|f| ["davis346", "vga640", "hd1280"].map(|p| (f, p)))
    {
        let name = format!("{preset} {}", if forward > 0.0 { "fwd" } else { "hover" });
        if !name.contains(filter.as_str()) {
            continue;
        }
        // Forward flight re-renders every pixel at every sample: a fifth of the duration.
        let row_s = if forward > 0.0 { seconds / 5.0 } else { seconds };
        let mut runs: Vec<Row> = (0..repeat).map(|_| run(preset, forward, row_s, &scenario)).collect();
        runs.sort_by(|a, b| a.rtf_cpu().total_cmp(&b.rtf_cpu()));
        // The median run (the lower one of an even count).
        let r = &runs[(runs.len() - 1) / 2];
        println!(
            "{:<9} {:<10} {:>6.2} {:>8.3} {:>7.2}x {:>7.2}x {:>6.1}% {:>10} {:>9.3} {:>8.2} {:>11.0} {:>10} {:>6}",
            r.preset,
            r.motion,
            r.sim_s,
            r.total_s,
            r.sim_s / r.total_s,
            r.rtf_cpu(),
            100.0 * r.physics_s / r.total_s,
            r.events,
            r.events as f64 / r.sim_s / 1e6,
            r.events as f64 / r.total_s / 1e6,
            r.renders as f64 / r.sim_s,
            format!("{}/{}", r.full, r.incremental),
            r.depth_frames,
        );
        println!(
            "          per render: {:.0} ring rays, {:.0} DVS pixel updates; {:.0} background rows \
             re-rendered per simulated second besides the full renders",
            r.ring_rays as f64 / r.renders.max(1) as f64,
            r.dvs_pixels as f64 / r.renders.max(1) as f64,
            r.bg_rows as f64 / r.sim_s
        );
        if runs.len() > 1 {
            let (lo, hi) = (runs[0].rtf_cpu(), runs[runs.len() - 1].rtf_cpu());
            println!(
                "          RTF_cpu over {} runs: {lo:.2}–{hi:.2}x (the row above is the median run)",
                runs.len()
            );
        }
    }
    println!("\nRTF = simulated seconds per wall-clock second (one core), RTF_cpu = per second of this");
    println!("thread's CPU time (the same on an idle machine; lower wall RTF means it waited for a core);");
    println!(
        "Mev/s_sim = events per simulated second (sensor output rate), Mev/s = events generated per wall-clock second."
    );
}
