//! One MAVLink link over UDP: a socket bound to a fixed local port, PX4 SITL style.
//!
//! The autopilot *sends first*, to the configured remote address, and from then on answers
//! whoever last sent it valid MAVLink. (PX4's UDP links lock onto their first sender
//! instead. Here a client restarted on another port takes the link over at once; two clients
//! sending on one link make its streams alternate between them, so give each its own link.)
//! Reading is non-blocking and drains
//! the socket's queue (the kernel buffer is the bound); every datagram is decoded by
//! [`codec::decode_datagram`] and handed to the [`Handler`]. Outgoing messages are encoded
//! as MAVLink 2 from the autopilot's system/component, with this link's sequence numbers.

use std::io;
use std::net::SocketAddr;

use mavlink::dialects::common::MavMessage;
use tokio::net::UdpSocket;
use tracing::{debug, info, warn};

use super::codec::{self, DecodeCounters, Decoded, FrameEncoder};
use super::geo::Geodetic;
use super::handler::{AutopilotPort, Handler, Reply};
use super::streams::{Stream, StreamRates, StreamSchedule};
use super::telemetry::{self, Snapshot};

/// Largest UDP payload read at once.
const MAX_DATAGRAM: usize = 65_536;
/// Most datagrams read in one turn of the loop.
const MAX_DATAGRAMS_PER_POLL: usize = 512;

/// Port-0 binds tried before giving up on one that no link sends to.
const MAX_REBINDS: usize = 16;

/// Whether a UDP socket bound to `local` receives what is sent to `to` on this host.
fn receives(local: SocketAddr, to: SocketAddr) -> bool {
    local.port() == to.port()
        && (local.ip() == to.ip() || local.ip().is_unspecified() || to.ip().is_unspecified())
}

/// Binds `bind` to a socket whose address does not `clash` (see [`Link::bind`]); returns it
/// and its address.
async fn bind_apart(
    name: &str,
    bind: SocketAddr,
    mut clashes: impl FnMut(SocketAddr) -> bool,
) -> io::Result<(UdpSocket, SocketAddr)> {
    let mut socket = UdpSocket::bind(bind).await?;
    let mut local = socket.local_addr()?;
    // Held while binding again, so that every try gets another port.
    let mut held = Vec::new();
    while clashes(local) {
        let why = match (bind.port(), held.len()) {
            (0, n) if n < MAX_REBINDS => None,
            (0, _) => Some(format!("{MAX_REBINDS} binds of {bind} gave only ports a link sends to")),
            _ => Some(format!("{local} is where a link sends")),
        };
        if let Some(why) = why {
            return Err(io::Error::new(io::ErrorKind::InvalidInput, format!("MAVLink link {name}: {why}")));
        }
        warn!(link = name, %local, "the system picked a port a link sends to; binding again");
        held.push(socket);
        socket = UdpSocket::bind(bind).await?;
        local = socket.local_addr()?;
    }
    Ok((socket, local))
}

/// Traffic figures of one link.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkCounters {
    pub decode: DecodeCounters,
    pub messages_sent: u64,
    /// Sends that failed (no route, buffer full); the message is dropped.
    pub send_errors: u64,
    /// Receive errors (e.g. ICMP port unreachable reported for an earlier send).
    pub recv_errors: u64,
    /// Times the peer address changed.
    pub peer_changes: u64,
}

/// One UDP MAVLink link.
#[derive(Debug)]
pub struct Link {
    name: &'static str,
    socket: UdpSocket,
    local: SocketAddr,
    remote: SocketAddr,
    peer_heard: bool,
    encoder: FrameEncoder,
    schedule: StreamSchedule,
    rx_buf: Vec<u8>,
    items: Vec<Decoded>,
    replies: Vec<Reply>,
    counters: LinkCounters,
    uid: u64,
}

impl Link {
    /// Binds `bind` (port 0 picks a free port) and starts sending to `remote`. The socket is
    /// never one that receives what is sent to `remote` or to any of `avoid` (the other
    /// links' remotes): a link bound there would hear itself, and the client meant to
    /// listen there could not bind. An explicit such `bind` is an error
    /// ([`io::ErrorKind::InvalidInput`]); a port-0 bind the system gave such a port (one a
    /// test harness had just freed, say) is bound again.
    pub async fn bind(
        name: &'static str,
        bind: SocketAddr,
        remote: SocketAddr,
        avoid: &[SocketAddr],
        rates: &StreamRates,
        ids: (u8, u8),
        uid: u64,
    ) -> io::Result<Link> {
        let clashes =
            |local: SocketAddr| std::iter::once(&remote).chain(avoid).any(|&to| receives(local, to));
        let (socket, local) = bind_apart(name, bind, clashes).await.map_err(|e| match e.kind() {
            io::ErrorKind::InvalidInput => io::Error::new(
                e.kind(),
                format!("{e}: the links send to {remote} and {avoid:?}, so it would hear itself"),
            ),
            _ => e,
        })?;
        info!(link = name, %local, %remote, "MAVLink link listening");
        Ok(Link {
            name,
            socket,
            local,
            remote,
            peer_heard: false,
            encoder: FrameEncoder::new(ids.0, ids.1),
            schedule: StreamSchedule::new(rates, 0),
            rx_buf: vec![0; MAX_DATAGRAM],
            items: Vec::with_capacity(16),
            replies: Vec::with_capacity(64),
            counters: LinkCounters::default(),
            uid,
        })
    }

    pub fn name(&self) -> &'static str {
        self.name
    }

    /// The address the socket is bound to.
    pub fn local_addr(&self) -> SocketAddr {
        self.local
    }

    /// Where messages currently go.
    pub fn remote_addr(&self) -> SocketAddr {
        self.remote
    }

    pub fn counters(&self) -> LinkCounters {
        self.counters
    }

    /// Reads every datagram waiting on the socket, applies it and sends the replies.
    /// Returns the number of datagrams read.
    pub fn poll_input(
        &mut self,
        handler: &mut Handler,
        port: &mut impl AutopilotPort,
        snapshot: &Snapshot,
        origin: &Geodetic,
    ) -> usize {
        let mut n = 0;
        // Bounded so a flood cannot starve the physics; the rest waits for the next turn.
        for _ in 0..MAX_DATAGRAMS_PER_POLL {
            let (len, from) = match self.socket.try_recv_from(&mut self.rx_buf) {
                Ok(x) => x,
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => break,
                Err(e) => {
                    // ICMP port unreachable from a peer that went away shows up here on Linux.
                    self.counters.recv_errors += 1;
                    debug!(link = self.name, error = %e, "recv error");
                    continue;
                }
            };
            n += 1;
            let items = &mut self.items;
            codec::decode_datagram(&self.rx_buf[..len], &mut self.counters.decode, |d| items.push(d));
            // Only a sender of valid MAVLink becomes the peer: noise must not hijack the link.
            if !self.items.is_empty() {
                self.adopt_peer(from);
            }
            let mut items = std::mem::take(&mut self.items);
            for item in items.drain(..) {
                handler.handle(item, port, &mut self.schedule, snapshot.time_us, &mut self.replies);
            }
            self.items = items;
            self.flush_replies(snapshot, origin);
        }
        n
    }

    fn adopt_peer(&mut self, from: SocketAddr) {
        if !self.peer_heard {
            info!(link = self.name, peer = %from, "MAVLink peer connected");
        } else if from != self.remote {
            info!(link = self.name, old = %self.remote, new = %from, "MAVLink peer changed");
        }
        if from != self.remote {
            self.counters.peer_changes += 1;
            self.remote = from;
        }
        self.peer_heard = true;
    }

    fn flush_replies(&mut self, snapshot: &Snapshot, origin: &Geodetic) {
        let mut replies = std::mem::take(&mut self.replies);
        for r in replies.drain(..) {
            match r {
                Reply::Message(m) => self.send(&m),
                Reply::Stream(s) => self.send(&build_stream(s, snapshot, origin)),
                Reply::AutopilotVersion => self.send(&telemetry::autopilot_version(self.uid)),
                Reply::RawAck { command, result, target_system, target_component } => {
                    let bytes = self.encoder.encode_ack_for_raw_command(
                        command,
                        result,
                        target_system,
                        target_component,
                    );
                    send_bytes(&self.socket, self.remote, bytes, self.name, &mut self.counters);
                }
            }
        }
        self.replies = replies;
    }

    /// Whether any stream is due at `now_us` (cheap; checked after every step).
    pub fn streams_due(&self, now_us: u64) -> bool {
        self.schedule.next_due_us().is_some_and(|t| now_us >= t)
    }

    /// Sends every stream due at the snapshot's time.
    pub fn emit_streams(&mut self, snapshot: &Snapshot, origin: &Geodetic) {
        let mut due = [None; Stream::ALL.len()];
        let mut k = 0;
        self.schedule.poll(snapshot.time_us, |s| {
            due[k] = Some(s);
            k += 1;
        });
        for s in due.into_iter().flatten() {
            self.send(&build_stream(s, snapshot, origin));
        }
    }

    /// Encodes and sends one message to the current remote.
    pub fn send(&mut self, msg: &MavMessage) {
        let bytes = self.encoder.encode(msg);
        send_bytes(&self.socket, self.remote, bytes, self.name, &mut self.counters);
    }
}

fn send_bytes(
    socket: &UdpSocket,
    to: SocketAddr,
    bytes: &[u8],
    name: &'static str,
    counters: &mut LinkCounters,
) {
    match socket.try_send_to(bytes, to) {
        Ok(_) => counters.messages_sent += 1,
        Err(e) => {
            counters.send_errors += 1;
            // Port unreachable (nobody listening yet) is normal before a client starts.
            if counters.send_errors.is_power_of_two() {
                warn!(link = name, %to, error = %e, errors = counters.send_errors, "MAVLink send failed");
            }
        }
    }
}

/// Builds the message of stream `s` from a snapshot.
pub fn build_stream(s: Stream, snap: &Snapshot, origin: &Geodetic) -> MavMessage {
    match s {
        Stream::Heartbeat => telemetry::heartbeat(snap),
        Stream::SysStatus => telemetry::sys_status(snap),
        Stream::ExtendedSysState => telemetry::extended_sys_state(snap),
        Stream::LocalPositionNed => telemetry::local_position_ned(snap),
        Stream::GlobalPositionInt => telemetry::global_position_int(snap, origin),
        Stream::Attitude => telemetry::attitude(snap),
        Stream::AttitudeQuaternion => telemetry::attitude_quaternion(snap),
        Stream::GpsRawInt => telemetry::gps_raw_int(snap, origin),
        Stream::HomePosition => telemetry::home_position(snap, origin),
        Stream::BatteryStatus => telemetry::battery_status(snap),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn addr(s: &str) -> SocketAddr {
        s.parse().unwrap()
    }

    #[test]
    fn a_socket_receives_what_is_sent_to_its_port_on_its_address_or_any() {
        assert!(receives(addr("127.0.0.1:5000"), addr("127.0.0.1:5000")));
        assert!(receives(addr("0.0.0.0:5000"), addr("127.0.0.1:5000")));
        assert!(receives(addr("127.0.0.1:5000"), addr("0.0.0.0:5000")));
        assert!(!receives(addr("127.0.0.1:5000"), addr("127.0.0.1:5001")));
        assert!(!receives(addr("127.0.0.1:5000"), addr("10.0.0.1:5000")));
    }

    #[tokio::test(flavor = "current_thread")]
    async fn a_port_zero_bind_the_system_gave_a_clashing_port_is_bound_again() {
        // Refuse the first three ports the system picks, as if a link sent to each.
        let mut refused = Vec::new();
        let (socket, local) = bind_apart("test", addr("127.0.0.1:0"), |a| {
            if refused.len() < 3 && !refused.contains(&a) {
                refused.push(a);
                true
            } else {
                refused.contains(&a)
            }
        })
        .await
        .unwrap();
        assert_eq!(refused.len(), 3);
        assert!(!refused.contains(&local), "{local} was refused");
        assert_eq!(socket.local_addr().unwrap(), local);
        // The refused sockets were let go: their ports can be bound again.
        for a in refused {
            std::net::UdpSocket::bind(a).unwrap_or_else(|e| panic!("{a} still held: {e}"));
        }
        // A system that only ever gives clashing ports: a clear error, not a loop.
        let e = bind_apart("test", addr("127.0.0.1:0"), |_| true).await.unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::InvalidInput);
        assert!(e.to_string().contains("16 binds"), "{e}");
    }

    /// The checks of [`an_explicit_bind_where_a_link_sends_is_refused`] with the links bound at
    /// `at`; `Err` only if `at` was taken meanwhile.
    async fn explicit_binds(at: SocketAddr) -> io::Result<()> {
        let rates = StreamRates::default();
        let refused = |r: io::Result<Link>| match r {
            Err(e) if e.kind() == io::ErrorKind::AddrInUse => Err(e),
            Err(e) => Ok(e),
            Ok(l) => panic!("bound at {}", l.local_addr()),
        };
        let e = refused(Link::bind("gcs", at, at, &[], &rates, (1, 1), 7).await)?;
        assert_eq!(e.kind(), io::ErrorKind::InvalidInput);
        assert!(e.to_string().contains("would hear itself"), "{e}");
        // Where the other link sends, likewise; anywhere else is fine.
        let elsewhere = addr("127.0.0.1:9");
        let e = refused(Link::bind("api", at, elsewhere, &[at], &rates, (1, 1), 7).await)?;
        assert!(e.to_string().contains(&at.to_string()), "{e}");
        let link = Link::bind("api", at, elsewhere, &[], &rates, (1, 1), 7).await?;
        assert_eq!(link.local_addr(), at);
        Ok(())
    }

    #[tokio::test(flavor = "current_thread")]
    async fn an_explicit_bind_where_a_link_sends_is_refused() {
        // A free port, freed again for the links; another test may take it meanwhile: retry.
        for attempt in 0.. {
            let port = std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
            match explicit_binds(SocketAddr::from(([127, 0, 0, 1], port))).await {
                Ok(()) => break,
                Err(e) if attempt < 5 => eprintln!("port {port} taken meanwhile ({e}), again"),
                Err(e) => panic!("{e}"),
            }
        }
    }
}
