//! End to end: the real `neuronav-sim run` binary publishes event batches, depth images,
//! ground truth and health over real Zenoh (TCP on loopback, multicast off), a Zenoh session
//! in this test subscribes to them, and every message decodes with the protocol crate.

use std::time::Duration;

use neuronav_protocol::depth::DepthImageView;
use neuronav_protocol::events::EventBatchView;
use neuronav_protocol::keys::{self, Topic, VehicleId};
use neuronav_protocol::monitor::{self, Health, Status, Truth};
use neuronav_tests::{ChildGuard, command, free_tcp_port, free_udp_port};
use tokio::time::{Instant, timeout};

const VEHICLE: &str = "e2e-zenoh";

/// A gate 4 m ahead, low enough to be in view of the vehicle standing on the floor, sliding across
/// at 2 m/s, so that the event camera sees it move from the first step on; a room around
/// it gives the depth camera walls to measure.
const SCENARIO: &str = r#"
name = "zenoh-sensors"
seed = 7
[physics]
dt_s = 0.001
[[gates]]
depth_m = 4.0
speed_m_s = 2.0
half_range_m = 1.0
center_height_m = 1.0
[room]
[sensors.depth]
rate_hz = 30.0
"#;

fn run_config(zenoh_port: u16) -> String {
    format!(
        r#"
[mavlink.gcs]
bind = "127.0.0.1:0"
remote = "127.0.0.1:{gcs}"
[mavlink.api]
bind = "127.0.0.1:0"
remote = "127.0.0.1:{api}"
[clock]
mode = "realtime"
[zenoh]
vehicle_id = "{VEHICLE}"
listen = ["tcp/127.0.0.1:{zenoh_port}"]
multicast_scouting = false
health_period_s = 0.5
"#,
        gcs = free_udp_port(),
        api = free_udp_port(),
    )
}

/// What the subscriber saw.
#[derive(Default)]
struct Seen {
    batches: u64,
    events: u64,
    nonempty_batches: u64,
    last_batch: Option<(u32, u64)>,
    depth: u64,
    last_depth: Option<(u32, u64)>,
    truths: u64,
    truths_with_bbox: u64,
    last_truth_us: Option<u64>,
    health: Vec<Health>,
}

impl Seen {
    fn enough(&self) -> bool {
        self.nonempty_batches >= 20
            && self.depth >= 3
            && self.truths_with_bbox >= 20
            && self.health.len() >= 2
    }

    /// Decodes and checks one sample; panics with the reason if anything is wrong.
    fn take(&mut self, key: &str, payload: &[u8]) {
        let (vehicle, topic) = keys::parse_key(key).unwrap_or_else(|e| panic!("unexpected key {key}: {e}"));
        assert_eq!(vehicle.as_str(), VEHICLE);
        match topic {
            Topic::Dvs => {
                let b = EventBatchView::parse(payload).unwrap_or_else(|e| panic!("event batch: {e}"));
                let h = *b.header();
                assert_eq!((h.width, h.height, h.span_us), (346, 260, 1000));
                if let Some((seq, t)) = self.last_batch {
                    assert!(
                        h.seq > seq && h.t_start_us > t,
                        "batches out of order: {seq}/{t} then {}/{}",
                        h.seq,
                        h.t_start_us
                    );
                }
                self.last_batch = Some((h.seq, h.t_start_us));
                let mut prev = 0;
                for e in b.iter() {
                    assert!(e.x < 346 && e.y < 260 && e.t_offset_us <= h.span_us && e.t_offset_us >= prev);
                    prev = e.t_offset_us;
                }
                self.batches += 1;
                self.events += b.len() as u64;
                self.nonempty_batches += u64::from(!b.is_empty());
            }
            Topic::Depth => {
                let d = DepthImageView::parse(payload).unwrap_or_else(|e| panic!("depth image: {e}"));
                let h = d.header();
                assert!(h.width >= 16 && h.height >= 16, "{}x{}", h.width, h.height);
                assert!(h.intrinsics.fx > 0.0 && h.intrinsics.fy > 0.0);
                if let Some((seq, t)) = self.last_depth {
                    assert!(h.seq > seq && h.t_us > t, "depth out of order");
                    // 30 Hz in simulated time: 33 or 34 ms apart unless frames were dropped.
                    assert!(h.t_us - t >= 33_000, "depth frames {} µs apart", h.t_us - t);
                }
                self.last_depth = Some((h.seq, h.t_us));
                let valid = d.iter().filter(|&mm| mm != 0).count();
                assert!(valid > d.iter().len() / 4, "only {valid} valid depth pixels");
                self.depth += 1;
            }
            Topic::Truth => {
                let t: Truth = monitor::from_json(payload).unwrap_or_else(|e| panic!("truth: {e}"));
                if let Some(prev) = self.last_truth_us {
                    assert!(t.t_us > prev, "truth time went from {prev} to {}", t.t_us);
                }
                self.last_truth_us = Some(t.t_us);
                assert_eq!(t.gates.len(), 1);
                let g = &t.gates[0];
                assert!((g.vel_ned_m_s[1].abs() - 2.0).abs() < 1e-9, "gate speed {:?}", g.vel_ned_m_s);
                if let Some(b) = g.bbox_px {
                    assert!(0.0 <= b.x_min && b.x_min < b.x_max && b.x_max <= 346.0, "{b:?}");
                    assert!(0.0 <= b.y_min && b.y_min < b.y_max && b.y_max <= 260.0, "{b:?}");
                    self.truths_with_bbox += 1;
                }
                self.truths += 1;
            }
            Topic::Health => {
                let h: Health = monitor::from_json(payload).unwrap_or_else(|e| panic!("health: {e}"));
                assert_eq!(h.node, "sim");
                self.health.push(h);
            }
            other => panic!("the simulator published on {other:?}"),
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sensors_truth_and_health_arrive_and_decode() {
    let dir = tempfile::tempdir().unwrap();
    let port = free_tcp_port();
    let (scenario, config) = (dir.path().join("scenario.toml"), dir.path().join("run.toml"));
    std::fs::write(&scenario, SCENARIO).unwrap();
    std::fs::write(&config, run_config(port)).unwrap();
    let log = std::fs::File::create(dir.path().join("sim.log")).unwrap();
    let mut cmd = command("neuronav-sim");
    cmd.arg("run").arg("--scenario").arg(&scenario).arg("--config").arg(&config);
    cmd.stdout(log.try_clone().unwrap()).stderr(log);
    let mut sim = ChildGuard::new(cmd.spawn().expect("spawn neuronav-sim"));
    let sim_log = || std::fs::read_to_string(dir.path().join("sim.log")).unwrap_or_default();

    let mut zc = zenoh::Config::default();
    zc.insert_json5("mode", r#""peer""#).unwrap();
    zc.insert_json5("scouting/multicast/enabled", "false").unwrap();
    zc.insert_json5("listen/endpoints", r#"["tcp/127.0.0.1:0"]"#).unwrap();
    zc.insert_json5("connect/endpoints", &format!(r#"["tcp/127.0.0.1:{port}"]"#)).unwrap();
    let session = zenoh::open(zc).await.unwrap();
    let vehicle = VehicleId::new(VEHICLE).unwrap();
    let sub = session.declare_subscriber(keys::all(&vehicle)).await.unwrap();

    let mut seen = Seen::default();
    let deadline = Instant::now() + Duration::from_secs(60);
    while !seen.enough() {
        let left = deadline.saturating_duration_since(Instant::now());
        assert!(sim.child_mut().try_wait().unwrap().is_none(), "neuronav-sim exited early:\n{}", sim_log());
        match timeout(left.min(Duration::from_secs(1)), sub.recv_async()).await {
            Ok(Ok(s)) => seen.take(s.key_expr().as_str(), &s.payload().to_bytes()),
            Ok(Err(e)) => panic!("subscriber closed: {e}"),
            Err(_) if left.is_zero() => panic!(
                "timed out: {} batches ({} non-empty), {} depth, {} truth ({} with bbox), {} health\n{}",
                seen.batches,
                seen.nonempty_batches,
                seen.depth,
                seen.truths,
                seen.truths_with_bbox,
                seen.health.len(),
                sim_log()
            ),
            Err(_) => {}
        }
    }
    assert!(seen.events > 0);

    // Health carries the drop counters; nothing was dropped on loopback at this rate... or
    // if it was, it was counted.
    let h = seen.health.last().unwrap();
    for name in ["dvs_sent", "dvs_queue_full", "depth_queue_full", "truth_queue_full", "dvs_encode_errors"] {
        assert!(h.counters.contains_key(name), "health lacks {name}: {:?}", h.counters);
    }
    assert!(h.counters["dvs_sent"] > 0 && h.counters["sensor_batches"] > 0);
    // Each released batch is sent, dropped and counted, or still queued (at most the
    // queue's 1024 plus the one being put).
    let (sent, dropped, released) =
        (h.counters["dvs_sent"], h.counters["dvs_queue_full"], h.counters["sensor_batches"]);
    assert!(sent + dropped <= released && released - (sent + dropped) <= 1025, "{:?}", h.counters);
    assert_eq!(h.counters["dvs_encode_errors"] + h.counters["depth_encode_errors"], 0);

    // The status queryable answers.
    let replies = session.get(keys::status(&vehicle)).timeout(Duration::from_secs(5)).await.unwrap();
    let reply =
        timeout(Duration::from_secs(6), replies.recv_async()).await.expect("no status reply").unwrap();
    let st: Status =
        monitor::from_json(&reply.result().expect("status error reply").payload().to_bytes()).unwrap();
    assert_eq!((st.node.as_str(), st.vehicle.as_str()), ("sim", VEHICLE));
    assert!(st.t_us > 0 && st.info["scenario"] == "zenoh-sensors", "{st:?}");

    drop(sub);
    session.close().await.unwrap();
    let status = sim.interrupt(Duration::from_secs(10)).expect("neuronav-sim did not stop on SIGINT");
    assert!(status.success(), "neuronav-sim exited with {status}:\n{}", sim_log());
}
