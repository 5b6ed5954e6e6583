//! The companion daemon's shell: owns the MAVLink UDP socket and races every await against
//! the shutdown signal. Everything it decides is delegated to the pure cores.

use std::future::Future;
use std::net::SocketAddr;
use std::time::Duration;

use mavlink::MavHeader;
use mavlink::dialects::common::{HEARTBEAT_DATA, MavAutopilot, MavMessage, MavModeFlag, MavState, MavType};
use tokio::net::UdpSocket;
use tokio::time::{Instant, MissedTickBehavior};
use tracing::{info, warn};

use crate::config::CompanionConfig;
use crate::link::{AutopilotTracker, LinkCounters, LinkEvent, parse_datagram};

/// Why the daemon could not start or stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    #[error("cannot bind MAVLink socket {addr}: {source}")]
    Bind { addr: SocketAddr, source: std::io::Error },
    #[error("MAVLink socket error: {0}")]
    Socket(#[from] std::io::Error),
}

/// What a finished run saw.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DaemonSummary {
    pub link: LinkCounters,
    pub heartbeats_sent: u64,
}

/// A bound, not yet running companion.
#[derive(Debug)]
pub struct Daemon {
    cfg: CompanionConfig,
    socket: UdpSocket,
}

impl Daemon {
    /// Bind the MAVLink socket (so that callers can log the address or notify systemd).
    pub async fn bind(cfg: CompanionConfig) -> Result<Self, DaemonError> {
        let addr = cfg.mavlink.listen;
        let socket = UdpSocket::bind(addr).await.map_err(|source| DaemonError::Bind { addr, source })?;
        Ok(Self { cfg, socket })
    }

    /// The address actually bound (useful with port 0).
    pub fn local_addr(&self) -> Result<SocketAddr, DaemonError> {
        Ok(self.socket.local_addr()?)
    }

    /// Run until `shutdown` completes.
    pub async fn run(self, shutdown: impl Future<Output = ()>) -> Result<DaemonSummary, DaemonError> {
        let m = &self.cfg.mavlink;
        let start = Instant::now();
        let mut tracker =
            AutopilotTracker::new(m.autopilot_system_id, m.heartbeat_timeout_ms as f64 / 1000.0);
        let mut ticker = tokio::time::interval(Duration::from_millis(m.heartbeat_period_ms));
        ticker.set_missed_tick_behavior(MissedTickBehavior::Delay);
        // The loss is checked on its own clock: a quarter of the timeout, so a loss is seen
        // at most 25 % late whatever our own HEARTBEAT period is (it may be far longer).
        let mut loss_check = tokio::time::interval(loss_check_period(m.heartbeat_timeout_ms));
        loss_check.set_missed_tick_behavior(MissedTickBehavior::Delay);
        let mut buf = vec![0u8; 65_536];
        let mut frames = Vec::new();
        let mut events = Vec::new();
        let mut out = Vec::with_capacity(280);
        let mut peer: Option<SocketAddr> = None;
        let mut sequence: u8 = 0;
        let mut heartbeats_sent = 0;
        tokio::pin!(shutdown);
        loop {
            tokio::select! {
                () = &mut shutdown => break,
                received = self.socket.recv_from(&mut buf) => {
                    let (len, from) = match received {
                        Ok(r) => r,
                        // ICMP port-unreachable from an earlier send shows up here on Linux.
                        Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => continue,
                        Err(e) => return Err(e.into()),
                    };
                    let parsed = parse_datagram(&buf[..len], &mut frames);
                    tracker.count_datagram(parsed);
                    let t_s = start.elapsed().as_secs_f64();
                    for (header, msg) in &frames {
                        // The reply address is the autopilot's: a HEARTBEAT the tracker
                        // follows, not one from a camera or gimbal of the same system.
                        if tracker.on_message(t_s, header, msg, &mut events) {
                            peer = Some(from);
                        }
                    }
                    for ev in events.drain(..) {
                        log_event(ev);
                    }
                }
                _ = loss_check.tick() => {
                    if let Some(ev) = tracker.on_tick(start.elapsed().as_secs_f64()) {
                        log_event(ev);
                    }
                }
                _ = ticker.tick() => {
                    if let Some(to) = peer {
                        out.clear();
                        let header = MavHeader { system_id: u32::from(m.system_id), component_id: m.component_id, sequence };
                        sequence = sequence.wrapping_add(1);
                        if mavlink::write_v2_msg(&mut out, header, &own_heartbeat()).is_ok() {
                            match self.socket.send_to(&out, to).await {
                                Ok(_) => heartbeats_sent += 1,
                                Err(e) => warn!(error = %e, peer = %to, "cannot send HEARTBEAT"),
                            }
                        }
                    }
                }
            }
        }
        let link = tracker.counters();
        info!(
            datagrams = link.datagrams,
            messages = link.messages,
            garbage = link.garbage_datagrams,
            losses = link.losses,
            heartbeats_sent,
            "companion stopped"
        );
        Ok(DaemonSummary { link, heartbeats_sent })
    }
}

/// How often the autopilot's HEARTBEAT loss is checked: a quarter of the timeout, at least
/// 10 ms.
fn loss_check_period(heartbeat_timeout_ms: u64) -> Duration {
    Duration::from_millis((heartbeat_timeout_ms / 4).max(10))
}

fn own_heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

fn log_event(ev: LinkEvent) {
    match ev {
        LinkEvent::Connected(v) => info!(armed = v.armed, mode = ?v.mode, "autopilot connected"),
        LinkEvent::ModeChanged { from, to } => info!(from = ?from, to = ?to, "autopilot mode changed"),
        LinkEvent::ArmedChanged { armed } => info!(armed, "autopilot arming changed"),
        LinkEvent::Lost => warn!("autopilot link lost"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use neuronav_protocol::px4::Px4Mode;

    /// A HEARTBEAT from component `component_id` of system 1, encoded.
    fn heartbeat_from(component_id: u8, hb: HEARTBEAT_DATA) -> Vec<u8> {
        let mut buf = Vec::new();
        let header = MavHeader { system_id: 1, component_id, sequence: 0 };
        mavlink::write_v2_msg(&mut buf, header, &MavMessage::HEARTBEAT(hb)).unwrap();
        buf
    }

    fn autopilot_heartbeat() -> Vec<u8> {
        heartbeat_from(
            1,
            HEARTBEAT_DATA {
                custom_mode: Px4Mode::AutoLoiter.custom_mode(),
                mavtype: MavType::MAV_TYPE_QUADROTOR,
                autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
                base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                system_status: MavState::MAV_STATE_STANDBY,
                mavlink_version: 3,
            },
        )
    }

    /// A camera of the same system: not an autopilot.
    fn camera_heartbeat() -> Vec<u8> {
        heartbeat_from(
            100,
            HEARTBEAT_DATA {
                mavtype: MavType::MAV_TYPE_CAMERA,
                autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
                base_mode: MavModeFlag::empty(),
                system_status: MavState::MAV_STATE_ACTIVE,
                ..HEARTBEAT_DATA::DEFAULT
            },
        )
    }

    type Running = tokio::task::JoinHandle<Result<DaemonSummary, DaemonError>>;

    /// A daemon with `cfg` on a free loopback port: its address, its stop switch, its task.
    async fn start(mut cfg: CompanionConfig) -> (SocketAddr, tokio::sync::oneshot::Sender<()>, Running) {
        cfg.mavlink.listen = "127.0.0.1:0".parse().unwrap();
        let daemon = Daemon::bind(cfg).await.unwrap();
        let addr = daemon.local_addr().unwrap();
        let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
        let task = tokio::spawn(daemon.run(async {
            stop_rx.await.ok();
        }));
        (addr, stop_tx, task)
    }

    #[tokio::test]
    async fn answers_the_autopilot_with_its_own_heartbeat_and_survives_garbage() {
        let mut cfg = CompanionConfig::default();
        cfg.mavlink.heartbeat_period_ms = 100;
        let (addr, stop_tx, task) = start(cfg).await;

        let autopilot = UdpSocket::bind("127.0.0.1:0").await.unwrap();
        autopilot.send_to(&[0xFD, 0xFF, 0x00, 0x42], addr).await.unwrap();
        autopilot.send_to(&autopilot_heartbeat(), addr).await.unwrap();
        // A camera of the same system, from another port, after the autopilot: the companion
        // must keep answering the autopilot.
        let camera = UdpSocket::bind("127.0.0.1:0").await.unwrap();
        camera.send_to(&camera_heartbeat(), addr).await.unwrap();

        let mut buf = [0u8; 512];
        let (len, _) = tokio::time::timeout(Duration::from_secs(5), autopilot.recv_from(&mut buf))
            .await
            .expect("companion heartbeat within 5 s")
            .unwrap();
        let mut frames = Vec::new();
        parse_datagram(&buf[..len], &mut frames);
        let (header, msg) = frames.first().expect("a valid MAVLink frame");
        assert_eq!((header.system_id, header.component_id), (1, 191));
        assert!(
            matches!(msg, MavMessage::HEARTBEAT(hb) if hb.mavtype == MavType::MAV_TYPE_ONBOARD_CONTROLLER)
        );

        stop_tx.send(()).unwrap();
        let summary = tokio::time::timeout(Duration::from_secs(5), task).await.unwrap().unwrap().unwrap();
        assert_eq!(summary.link.datagrams, 3);
        assert_eq!(summary.link.garbage_datagrams, 1);
        assert_eq!(summary.link.heartbeats, 1);
        assert!(summary.heartbeats_sent >= 1);
    }

    #[tokio::test]
    async fn reports_a_lost_autopilot_within_the_timeout_whatever_its_own_heartbeat_period() {
        let mut cfg = CompanionConfig::default();
        // Our own HEARTBEAT only every 10 s; the autopilot's may stop for 200 ms at most.
        cfg.mavlink.heartbeat_period_ms = 10_000;
        cfg.mavlink.heartbeat_timeout_ms = 200;
        let (addr, stop_tx, task) = start(cfg).await;
        let autopilot = UdpSocket::bind("127.0.0.1:0").await.unwrap();
        autopilot.send_to(&autopilot_heartbeat(), addr).await.unwrap();
        // One HEARTBEAT, then silence for 5 timeouts: the loss is due after 200–250 ms.
        tokio::time::sleep(Duration::from_millis(1000)).await;
        stop_tx.send(()).unwrap();
        let summary = tokio::time::timeout(Duration::from_secs(5), task).await.unwrap().unwrap().unwrap();
        assert_eq!(summary.link.heartbeats, 1);
        assert_eq!(summary.link.losses, 1, "{summary:?}");
    }

    #[test]
    fn the_loss_is_checked_four_times_per_timeout() {
        assert_eq!(loss_check_period(1000), Duration::from_millis(250));
        assert_eq!(loss_check_period(100), Duration::from_millis(25));
        assert_eq!(loss_check_period(20), Duration::from_millis(10));
    }
}
