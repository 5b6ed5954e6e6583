//! In-process test of the whole shell: the runner with both links on port 0, a client
//! socket using rust-mavlink's own reader, real UDP on loopback.

use std::net::SocketAddr;
use std::time::Duration;

use mavlink::dialects::common::*;
use mavlink::{MavHeader, MavlinkReader};
use tokio::net::UdpSocket;
use tokio::time::timeout;

use super::*;
use crate::mavlink::codec::encode_v2;
use crate::scenario::Scenario;

const WAIT: Duration = Duration::from_secs(5);

fn sim() -> Sim {
    let scenario = Scenario::from_toml_str(include_str!("../scenarios/default.toml")).unwrap();
    Sim::new(&scenario).unwrap()
}

/// Receives until a message matching `want` arrives (each datagram parsed by rust-mavlink).
async fn recv_until(
    sock: &UdpSocket,
    want: impl Fn(&MavHeader, &MavMessage) -> bool,
) -> (MavHeader, MavMessage, SocketAddr) {
    let mut buf = vec![0u8; 2048];
    timeout(WAIT, async {
        loop {
            let (n, from) = sock.recv_from(&mut buf).await.expect("recv");
            let mut reader = MavlinkReader::new(&buf[..n]);
            while let Ok((h, m)) = reader.read_any_message::<MavMessage>() {
                if want(&h, &m) {
                    return (h, m, from);
                }
            }
        }
    })
    .await
    .expect("expected message within the timeout")
}

fn gcs_header() -> MavHeader {
    MavHeader { system_id: 255, component_id: 190, sequence: 0 }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn autopilot_sends_first_answers_the_sender_and_survives_garbage() {
    let client = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let mut cfg = RunConfig::default();
    cfg.mavlink.gcs.bind = "127.0.0.1:0".parse().unwrap();
    cfg.mavlink.gcs.remote = client.local_addr().unwrap();
    cfg.mavlink.api.bind = "127.0.0.1:0".parse().unwrap();
    cfg.mavlink.api.remote = "127.0.0.1:9".parse().unwrap();
    cfg.log.counters_interval_s = 0.0;
    let runner = Runner::bind(sim(), &cfg, Vec::new()).await.unwrap();
    let gcs_addr = runner.gcs_addr();
    assert_ne!(gcs_addr.port(), 0);
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let task = tokio::spawn(runner.run(stop_rx));

    // The autopilot talks first: a PX4 heartbeat from 1/1, from the bound port.
    let (h, m, from) = recv_until(&client, |_, m| matches!(m, MavMessage::HEARTBEAT(_))).await;
    assert_eq!((h.system_id, h.component_id), (1, 1));
    assert_eq!(from.port(), gcs_addr.port());
    let MavMessage::HEARTBEAT(hb) = m else { unreachable!() };
    assert_eq!(hb.autopilot, MavAutopilot::MAV_AUTOPILOT_PX4);

    // Garbage first (also from a stranger, who must not become the peer), then a real
    // command in the same datagram after more noise.
    let stranger = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    stranger.send_to(&[0xFE, 0x09, 0x00, 0x01, 0x02], from).await.unwrap();
    client.send_to(&[0xFD, 0x00, 0xAA, 0x55, 0x01, 0x02], from).await.unwrap();
    let arm = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: 1.0,
        command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        target_system: 1,
        target_component: 1,
        ..COMMAND_LONG_DATA::DEFAULT
    });
    let mut dgram = vec![0x13, 0x37, 0x00];
    dgram.extend(encode_v2(gcs_header(), &arm));
    client.send_to(&dgram, from).await.unwrap();
    let (h, m, _) = recv_until(&client, |_, m| matches!(m, MavMessage::COMMAND_ACK(_))).await;
    let MavMessage::COMMAND_ACK(ack) = m else { unreachable!() };
    assert_eq!(h.component_id, 1);
    assert_eq!(ack.command, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM);
    assert_eq!(ack.result, MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!((ack.target_system, ack.target_component), (255, 190));

    // Streams keep coming, now with the armed flag, stamped with simulated time.
    let (_, m, _) =
        recv_until(&client, |_, m| matches!(m, MavMessage::HEARTBEAT(hb) if hb.base_mode.bits() & 128 != 0))
            .await;
    assert!(matches!(m, MavMessage::HEARTBEAT(_)));
    let (_, m, _) = recv_until(&client, |_, m| matches!(m, MavMessage::ATTITUDE(_))).await;
    let MavMessage::ATTITUDE(att) = m else { unreachable!() };
    assert!(att.time_boot_ms > 0);

    stop_tx.send(()).unwrap();
    let summary = timeout(WAIT, task).await.expect("runner stops").unwrap().unwrap();
    assert!(summary.gcs.decode.garbage_bytes >= 3);
    assert!(summary.gcs.decode.truncated >= 2);
    assert_eq!(summary.gcs.peer_changes, 0, "the configured remote stayed the peer");
    assert_eq!(summary.handler.commands_accepted, 1);
    assert!(summary.gcs.messages_sent > 10);
    assert!(summary.steps > 0);
    assert!(summary.sim_time_s > 0.0);
}

/// Costs 1 ms of wall time per physics step: the machine can do 1× real time at most. Counts
/// the steps taken once `stop_asked` is set.
struct Slow {
    stop_asked: std::sync::Arc<std::sync::atomic::AtomicBool>,
    steps_after: std::sync::Arc<std::sync::atomic::AtomicU64>,
}

impl StepObserver for Slow {
    fn on_step(&mut self, _sim: &Sim) {
        std::thread::sleep(Duration::from_millis(1));
        if self.stop_asked.load(std::sync::atomic::Ordering::SeqCst) {
            self.steps_after.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        }
    }
}

/// Asked for 1000× on a machine that manages 1×, the loop still serves the shutdown signal
/// within a turn (the pacer would allow 250 s of catching up, 250 000 steps, in one turn).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_pace_the_machine_cannot_keep_still_stops_promptly() {
    let mut cfg = RunConfig::default();
    cfg.mavlink.gcs.bind = "127.0.0.1:0".parse().unwrap();
    cfg.mavlink.gcs.remote = "127.0.0.1:9".parse().unwrap();
    cfg.mavlink.api.bind = "127.0.0.1:0".parse().unwrap();
    cfg.mavlink.api.remote = "127.0.0.1:9".parse().unwrap();
    cfg.log.counters_interval_s = 0.0;
    cfg.clock.mode = ClockMode::Accelerated(1000.0);
    let stop_asked = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let steps_after = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let slow = Slow { stop_asked: stop_asked.clone(), steps_after: steps_after.clone() };
    let runner = Runner::bind(sim(), &cfg, vec![Box::new(slow)]).await.unwrap();
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let task = tokio::spawn(runner.run(stop_rx));
    tokio::time::sleep(Duration::from_millis(300)).await;
    stop_asked.store(true, std::sync::atomic::Ordering::SeqCst);
    stop_tx.send(()).unwrap();
    let summary = timeout(WAIT, task).await.expect("runner stops").unwrap().unwrap();
    // A turn stops stepping after MAX_TURN (20 ms: at most 21 steps of 1 ms here) and then
    // serves the signal: the rest of the turn it came in, and one more turn if it came just
    // as a turn ended. Without the limit the first turn alone would take 250 000 steps, and
    // the stop come thousands of steps late.
    let after = steps_after.load(std::sync::atomic::Ordering::SeqCst);
    let per_turn = MAX_TURN.as_millis() as u64 + 1;
    assert!(after <= 2 * per_turn, "{after} steps after the stop signal (a turn: {per_turn})");
    assert!(summary.steps > 10, "{summary:?}");
}

#[test]
fn a_turn_with_steps_left_yields_and_a_caught_up_one_sleeps_to_the_tick() {
    let tick = Duration::from_millis(2);
    let now = Instant::now();
    // Behind: no sleep, however far the tick is.
    let mut next = now + Duration::from_secs(1);
    assert_eq!(after_turn(true, &mut next, now, tick), AfterTurn::Yield);
    assert_eq!(next, now + tick, "the tick after catching up is a tick from now");
    // Caught up, tick ahead: sleep to it, then one tick later.
    let mut next = now + Duration::from_millis(1);
    assert_eq!(
        after_turn(false, &mut next, now, tick),
        AfterTurn::SleepUntil(now + Duration::from_millis(1))
    );
    assert_eq!(next, now + Duration::from_millis(3));
    // Caught up, tick passed (a long turn): re-anchored, no burst of missed ticks.
    let mut next = now - Duration::from_millis(7);
    assert_eq!(after_turn(false, &mut next, now, tick), AfterTurn::SleepUntil(now + tick));
    assert_eq!(next, now + 2 * tick);
}

#[tokio::test]
async fn mav_sys_id_reports_the_configured_system_id() {
    let mut cfg = RunConfig::default();
    cfg.mavlink.system_id = 7;
    cfg.mavlink.gcs.bind = "127.0.0.1:0".parse().unwrap();
    cfg.mavlink.api.bind = "127.0.0.1:0".parse().unwrap();
    let runner = Runner::bind(sim(), &cfg, Vec::new()).await.unwrap();
    assert_eq!(runner.sim.autopilot().params().i(crate::autopilot::params::Param::MAV_SYS_ID), 7);
}
