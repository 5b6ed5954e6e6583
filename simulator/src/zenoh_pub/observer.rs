//! The stepping side of the Zenoh shell: after every physics step it advances the sensor
//! suite, encodes what the sensors released with the protocol crate into recycled buffers,
//! builds the ground truth at the end of every event batch (every batch span when the event
//! camera is disabled), and queues it all for the
//! publishing threads without ever waiting (a full queue drops the new message and counts it).
//!
//! Health (the counters of [`super::counters`] plus the sensors' own) is published every
//! `health_period_s` of simulated time, and once more when the publisher is dropped at the
//! end of the run.

use std::sync::Arc;

use neuronav_protocol::depth::encode_depth_image;
use neuronav_protocol::events::encode_event_batch;
use neuronav_protocol::monitor::{self, Health, Truth};

use super::config::ZenohConfig;
use super::counters::{Counters, Stream};
use super::history::VehicleHistory;
use super::session::{StatusBoard, StreamSender};
use super::truth::{empty_truth, fill_truth};
use crate::camera::{SensorError, SensorOutputs, SensorSuite, SensorsConfig};
use crate::runner::StepObserver;
use crate::scenario::Scenario;
use crate::sim::Sim;
use crate::vehicle::VehicleState;
use crate::world::{Gate, World};

/// Simulated time between updates of the status board's mode, µs.
const STATUS_PERIOD_US: u64 = 50_000;

/// The `[sensors]` section of a scenario (defaults when absent), validated.
pub fn sensors_config(scenario: &Scenario) -> Result<SensorsConfig, SensorError> {
    let cfg = scenario.sensors.clone().unwrap_or_default();
    cfg.validate().map_err(SensorError::Config)?;
    Ok(cfg)
}

/// Runs the sensors along the simulation and queues their output for Zenoh.
#[derive(Debug)]
pub struct SensorPublisher {
    suite: SensorSuite,
    out: SensorOutputs,
    tx: StreamSender,
    status: Arc<StatusBoard>,
    truth: Truth,
    gates: Vec<Gate>,
    /// The steps since the last batch end, for the truth of the batches still to come.
    history: VehicleHistory,
    health_period_us: u64,
    next_health_us: u64,
    /// Without a DVS: the time of the next truth message, µs.
    next_truth_us: u64,
    /// The last step's time, µs.
    last_t_us: Option<u64>,
    next_status_us: u64,
}

impl SensorPublisher {
    /// `suite` is stepped by this publisher from now on; `tx` and `status` come from
    /// [`super::ZenohPublisher::start`].
    pub fn new(suite: SensorSuite, tx: StreamSender, status: Arc<StatusBoard>, cfg: &ZenohConfig) -> Self {
        Self {
            suite,
            out: SensorOutputs::default(),
            tx,
            status,
            truth: empty_truth(),
            gates: Vec::new(),
            history: VehicleHistory::default(),
            health_period_us: (cfg.health_period_s * 1e6).round().max(1.0) as u64,
            next_health_us: 0,
            next_truth_us: 0,
            last_t_us: None,
            next_status_us: 0,
        }
    }

    /// The sensors being stepped.
    pub fn suite(&self) -> &SensorSuite {
        &self.suite
    }

    /// The shared counters.
    pub fn counters(&self) -> &Arc<Counters> {
        self.tx.counters()
    }

    /// One step at simulated time `t_us`: the sensors, then the messages. `mode` is what the
    /// simulator is doing (for the status queryable); it is only read every 50 ms.
    pub fn publish_step(
        &mut self,
        t_us: u64,
        state: &VehicleState,
        world: &World,
        energy_j: f64,
        mode: impl FnOnce() -> String,
    ) {
        self.suite.step(t_us as f64 * 1e-6, state, world, &mut self.out);
        self.history.push(t_us, state);
        self.last_t_us = Some(t_us);
        let batches = std::mem::take(&mut self.out.event_batches);
        for (header, events) in &batches {
            let mut buf = self.tx.buffer(Stream::Dvs);
            match encode_event_batch(header, events, &mut buf) {
                Ok(()) => {
                    if self.tx.send(Stream::Dvs, buf) {
                        self.counters()
                            .dvs_events
                            .fetch_add(events.len() as u64, std::sync::atomic::Ordering::Relaxed);
                    }
                }
                Err(e) => self.encode_failed(Stream::Dvs, buf, &e),
            }
            self.send_truth(header.t_end_us(), t_us, world, energy_j);
        }
        if let Some((header, _)) = batches.last() {
            self.history.forget_before(header.t_end_us());
        }
        self.out.event_batches = batches;
        if !self.suite.config().dvs.enabled {
            // No event batches to follow: the truth comes every batch span all the same.
            let span_us = self.suite.config().dvs.batch_span_us.max(1) as u64;
            while self.next_truth_us <= t_us {
                self.send_truth(self.next_truth_us, t_us, world, energy_j);
                self.next_truth_us += span_us;
            }
            self.history.forget_before(t_us);
        }
        if let Some((header, depth_mm)) = &self.out.depth {
            let mut buf = self.tx.buffer(Stream::Depth);
            match encode_depth_image(header, depth_mm, &mut buf) {
                Ok(()) => {
                    self.tx.send(Stream::Depth, buf);
                }
                Err(e) => self.encode_failed(Stream::Depth, buf, &e),
            }
        }
        if t_us >= self.next_status_us {
            self.status.update(t_us, &mode());
            self.next_status_us = t_us + STATUS_PERIOD_US;
        }
        if t_us >= self.next_health_us {
            self.send_health(t_us);
            self.next_health_us = t_us + self.health_period_us;
        }
    }

    fn encode_failed(&mut self, s: Stream, buf: Vec<u8>, e: &neuronav_protocol::ProtocolError) {
        let n = self.tx.counters().stream(s).encode_errors.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        if n == 0 || n.is_power_of_two() {
            tracing::warn!(stream = s.name(), error = %e, failures = n + 1, "message not encodable; dropped");
        }
        self.tx.recycle(s, buf);
    }

    /// Truth at the end of an event batch, `t_batch_us` (≤ `t_us`, the step's time, and
    /// possibly several steps before it): the vehicle interpolated between the steps around
    /// it, the gates placed exactly.
    fn send_truth(&mut self, t_batch_us: u64, t_us: u64, world: &World, energy_j: f64) {
        let t = t_batch_us.min(t_us);
        let vehicle = self.history.at(t).expect("this step is recorded");
        self.gates.clear();
        let t_s = t as f64 * 1e-6;
        self.gates.extend((0..world.gates().len()).filter_map(|i| world.gate_at(i, t_s)));
        fill_truth(&mut self.truth, t, &vehicle, &self.gates, energy_j, self.suite.dvs_model());
        let mut buf = self.tx.buffer(Stream::Truth);
        match monitor::try_write_json(&self.truth, &mut buf) {
            Ok(()) => {
                self.tx.send(Stream::Truth, buf);
            }
            Err(e) => self.encode_failed(Stream::Truth, buf, &e),
        }
    }

    fn send_health(&mut self, t_us: u64) {
        let counters = self.tx.counters().clone();
        let mut map = counters.snapshot();
        let s = self.suite.stats();
        map.insert("sensor_dvs_renders".to_owned(), s.dvs_renders);
        map.insert("sensor_events".to_owned(), s.events);
        map.insert("sensor_batches".to_owned(), s.batches);
        map.insert("sensor_depth_frames".to_owned(), s.depth_frames);
        map.insert("sensor_skipped_steps".to_owned(), s.skipped_steps);
        map.insert("sensor_gaps".to_owned(), s.gaps);
        let dropped = counters.dropped_total();
        let health = Health {
            t_us,
            node: "sim".to_owned(),
            uptime_s: self.status.uptime_s(),
            counters: map,
            status: if dropped == 0 {
                "ok".to_owned()
            } else {
                format!("degraded: {dropped} messages dropped")
            },
        };
        let mut buf = self.tx.buffer(Stream::Health);
        match monitor::try_write_json(&health, &mut buf) {
            Ok(()) => {
                self.tx.send(Stream::Health, buf);
            }
            Err(e) => self.encode_failed(Stream::Health, buf, &e),
        }
    }
}

/// At the end of the run (the observer is dropped before the session closes), a last health
/// message with the final counters.
impl Drop for SensorPublisher {
    fn drop(&mut self) {
        if let Some(t_us) = self.last_t_us {
            self.send_health(t_us);
        }
    }
}

impl StepObserver for SensorPublisher {
    fn on_step(&mut self, sim: &Sim) {
        self.publish_step(sim.time_us(), sim.state(), sim.world(), sim.vehicle().energy_j(), || {
            let st = sim.autopilot().status();
            format!("{} {}", st.mode, if st.armed { "armed" } else { "disarmed" })
        });
    }
}

#[cfg(test)]
mod tests {
    use std::sync::mpsc::Receiver;

    use neuronav_protocol::depth::DepthImageView;
    use neuronav_protocol::events::EventBatchView;
    use neuronav_protocol::monitor::{self, Health, Truth};

    use super::*;
    use crate::world::{GateConfig, WorldConfig};

    #[test]
    fn the_sensors_section_is_typed_and_validated() {
        let base = "name = \"s\"\nseed = 1\n";
        let sc = |extra: &str| Scenario::from_toml_str(&format!("{base}{extra}")).unwrap();
        assert_eq!(sensors_config(&sc("")).unwrap(), SensorsConfig::default());
        let c = sensors_config(&sc("[sensors.depth]\nrate_hz = 15.0\n")).unwrap();
        assert_eq!(c.depth.rate_hz, 15.0);
        // Bad sections are rejected when the scenario loads (see `scenario_tests`).
        assert!(Scenario::from_toml_str(&format!("{base}[sensors.dvs]\nbatch_span_us = 0\n")).is_err());
    }

    fn drain(rx: &Receiver<Vec<u8>>) -> Vec<Vec<u8>> {
        rx.try_iter().collect()
    }

    /// A publisher of `sensors` (seed 3) on local queues only, with its queues' ends and
    /// counters.
    fn publisher(
        cfg: &ZenohConfig,
        sensors: &SensorsConfig,
    ) -> (SensorPublisher, super::super::session::QueueEnds, Arc<Counters>) {
        let counters = Arc::new(Counters::default());
        let (tx, ends) = super::super::session::queues(cfg, counters.clone());
        let suite = SensorSuite::new(sensors, 3).unwrap();
        (SensorPublisher::new(suite, tx, Arc::new(StatusBoard::new_for_tests()), cfg), ends, counters)
    }

    /// The default world with one still gate `depth_m` ahead.
    fn one_gate(depth_m: f64) -> World {
        World::new(&WorldConfig { gates: vec![GateConfig::at_depth(depth_m)], ..WorldConfig::default() })
            .unwrap()
    }

    /// 100 ms of a moving gate seen by a camera standing still: every queued message decodes
    /// with the protocol crate, batches tile time, truth follows every batch.
    #[test]
    fn every_queued_message_decodes_with_the_protocol_crate() {
        let cfg = ZenohConfig { health_period_s: 0.05, depth_queue: 8, ..ZenohConfig::default() };
        let counters = Arc::new(Counters::default());
        let (tx, ends) = super::super::session::queues(&cfg, counters.clone());
        let status = Arc::new(StatusBoard::new_for_tests());
        let suite = SensorSuite::new(&SensorsConfig::default(), 3).unwrap();
        let mut p = SensorPublisher::new(suite, tx, status.clone(), &cfg);
        let mut gate = GateConfig::at_depth(3.0);
        gate.speed_m_s = 4.0;
        gate.center_height_m = 1.5;
        let mut world = World::new(&WorldConfig { gates: vec![gate], ..WorldConfig::default() }).unwrap();
        let state = VehicleState::at_rest(nalgebra::Vector3::new(0.0, 0.0, -1.5));
        for k in 0..=100u64 {
            let t_us = k * 1000;
            world.advance_to(t_us as f64 * 1e-6);
            p.publish_step(t_us, &state, &world, 0.0, || "test".to_owned());
        }
        let get = |s: Stream| drain(&ends[s.index()].0);
        let (dvs, depth, truth, health) =
            (get(Stream::Dvs), get(Stream::Depth), get(Stream::Truth), get(Stream::Health));
        // One batch per ms, each released by the first render sample at or after its end (the
        // gate moves 324 px/s here: a sample every ~3 ms, so the last ≤ 3 batches may be due).
        assert!((97..=100).contains(&dvs.len()), "one batch per ms: {}", dvs.len());
        let mut events = 0;
        for (i, b) in dvs.iter().enumerate() {
            let v = EventBatchView::parse(b).unwrap();
            assert_eq!((v.header().seq, v.header().t_start_us), (i as u32, i as u64 * 1000));
            events += v.len();
        }
        assert!(events > 100, "the moving gate must produce events, got {events}");
        assert_eq!(depth.len(), 4, "30 Hz over 0..=100 ms: t = 0, 33, 67, 100 ms");
        for d in &depth {
            DepthImageView::parse(d).unwrap();
        }
        assert_eq!(truth.len(), dvs.len());
        for (i, t) in truth.iter().enumerate() {
            let t: Truth = monitor::from_json(t).unwrap();
            assert_eq!(t.t_us, (i as u64 + 1) * 1000, "truth at the end of each batch");
            let b = t.gates[0].bbox_px.expect("gate in view");
            assert!(b.x_min >= 0.0 && b.x_max <= 346.0 && b.y_min >= 0.0 && b.y_max <= 260.0);
        }
        let h: Vec<Health> = health.iter().map(|h| monitor::from_json(h).unwrap()).collect();
        assert_eq!(h.iter().map(|h| h.t_us).collect::<Vec<_>>(), [0, 50_000, 100_000]);
        // Dropped at the end of the run: one more, with the final counters.
        let before = p.counters().stream(Stream::Dvs).queue_full.load(std::sync::atomic::Ordering::Relaxed);
        drop(p);
        let last: Vec<Health> = get(Stream::Health).iter().map(|h| monitor::from_json(h).unwrap()).collect();
        assert_eq!(last.len(), 1);
        assert_eq!((last[0].t_us, last[0].counters["dvs_queue_full"]), (100_000, before));
        assert_eq!(h[2].counters["dvs_queue_full"], 0);
        assert!(h[2].counters["sensor_events"] > 0);
        assert_eq!(status.status(&cfg.vehicle().unwrap()).mode, "test");
    }

    /// With the event camera disabled the truth still comes, every batch span.
    #[test]
    fn truth_comes_without_the_event_camera() {
        let mut sensors = SensorsConfig::default();
        sensors.dvs.enabled = false;
        let (mut p, ends, _) = publisher(&ZenohConfig::default(), &sensors);
        let world = one_gate(3.0);
        let state = VehicleState::at_rest(nalgebra::Vector3::new(0.0, 0.0, -1.5));
        for k in 0..=50u64 {
            p.publish_step(k * 1000, &state, &world, 0.0, || "test".to_owned());
        }
        assert!(drain(&ends[Stream::Dvs.index()].0).is_empty());
        let truth: Vec<Truth> =
            drain(&ends[Stream::Truth.index()].0).iter().map(|t| monitor::from_json(t).unwrap()).collect();
        assert_eq!(
            truth.iter().map(|t| t.t_us).collect::<Vec<_>>(),
            (0..=50).map(|k| k * 1000).collect::<Vec<_>>()
        );
        assert!(truth[10].gates[0].bbox_px.is_some(), "boxes in the DVS camera's pixels all the same");
    }

    /// A vehicle state gone NaN (a diverged simulation) is not published as truth that no
    /// subscriber could decode: it is counted as an encode error; the rest carries on.
    #[test]
    fn non_finite_truth_is_counted_and_not_sent() {
        // The sensors skip a non-finite state (counted); without the event camera the truth
        // is still due every batch span, so it meets the NaN.
        let mut sensors = SensorsConfig::default();
        sensors.dvs.enabled = false;
        let (mut p, ends, counters) = publisher(&ZenohConfig::default(), &sensors);
        let world = one_gate(3.0);
        for k in 0..=40u64 {
            let mut state = VehicleState::at_rest(nalgebra::Vector3::new(0.0, 0.0, -1.5));
            if k > 20 {
                state.pos_ned.x = f64::NAN;
            }
            p.publish_step(k * 1000, &state, &world, 0.0, || "test".to_owned());
        }
        assert_eq!(p.suite().stats().skipped_steps, 20);
        let truth = drain(&ends[Stream::Truth.index()].0);
        assert!(!truth.is_empty());
        for t in &truth {
            let t: Truth = monitor::from_json(t).expect("every sent truth decodes");
            assert!(t.t_us <= 21_000, "truth after the state went NaN: {}", t.t_us);
        }
        assert!(counters.stream(Stream::Truth).encode_errors.load(std::sync::atomic::Ordering::Relaxed) > 0);
    }

    /// A render sample releases every batch that ended since the previous one, often several
    /// physics steps after a batch's end: the truth still gives the vehicle at that end.
    #[test]
    fn truth_gives_the_vehicle_at_its_batch_end_however_late_the_batch_is_released() {
        let cfg = ZenohConfig { truth_queue: 1024, ..ZenohConfig::default() };
        let (mut p, ends, _) = publisher(&cfg, &SensorsConfig::default());
        // A still gate far off: the render rate stays near its 200 Hz floor, samples ~5 ms
        // (five steps) apart, while the vehicle flies East at 5 m/s.
        let mut world = one_gate(6.0);
        let east_m_s = 5.0;
        for k in 0..=200u64 {
            let t_us = k * 1000;
            world.advance_to(t_us as f64 * 1e-6);
            let mut state =
                VehicleState::at_rest(nalgebra::Vector3::new(0.0, east_m_s * t_us as f64 * 1e-6, -1.5));
            state.vel_ned = nalgebra::Vector3::new(0.0, east_m_s, 0.0);
            p.publish_step(t_us, &state, &world, 0.0, || "test".to_owned());
        }
        let truth: Vec<Truth> =
            drain(&ends[Stream::Truth.index()].0).iter().map(|t| monitor::from_json(t).unwrap()).collect();
        assert!(truth.len() >= 190, "a truth per batch: {}", truth.len());
        for t in &truth {
            let want_m = east_m_s * t.t_us as f64 * 1e-6;
            let got_m = t.vehicle.pos_ned_m[1];
            assert!((got_m - want_m).abs() < 1e-9, "truth at {} µs: East {got_m} m, want {want_m} m", t.t_us);
        }
        assert!(p.history.len() <= 8, "steps kept: {}", p.history.len());
    }
}
