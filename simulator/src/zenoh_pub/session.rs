//! The simulator's Zenoh session: publishers declared up front, one publishing thread per
//! stream, and the status queryable.
//!
//! # What happens when a subscriber is slow
//!
//! The stepping thread never waits for the network. It hands each encoded message to a
//! bounded local queue with `try_send`; when that queue is full the new message is dropped
//! and counted (`<stream>_queue_full`). Behind each queue a thread of its own `put`s into
//! Zenoh with the stream's congestion policy:
//!
//! | stream | Zenoh congestion | priority | express | local queue | a slow subscriber gets |
//! |---|---|---|---|---|---|
//! | dvs | `Block` | `DataHigh` | yes | 1024 batches | every batch, late, until the queue fills; then gaps in `seq`, counted |
//! | depth | `Drop` | `InteractiveLow` | yes | 2 images | the images Zenoh can send now; older than 2 frames never |
//! | truth | `Drop` | `Data` | no (batched) | 256 | what fits; truth is for evaluation, never blocks anything |
//! | health | `Block` | `DataLow` | no | 8 | every report (1 Hz) |
//!
//! Events block because a gap in the event stream corrupts a detector's state (a time
//! surface, a spiking neuron's membrane), while an event batch that is a few ms late is
//! harmless; the local queue bounds the lateness to about one second of simulated events.
//! Depth frames are superseded 30 times a second, so a stale one is worth less than none.
//! Each stream blocks only its own thread, and the streams use different priorities, which
//! Zenoh queues separately, so a blocked dvs stream does not hold back depth. A subscriber
//! that stalls completely holds a `Block` stream for at most Zenoh's
//! `transport/link/tx/queue/congestion_control/block/wait_before_close` (5 s by default);
//! then Zenoh closes the link to that subscriber and the others carry on. `Drop` streams wait
//! at most `.../drop/wait_before_drop` (1 ms) for room before Zenoh drops the message; those
//! drops happen inside Zenoh and show as gaps in `seq` (depth) or in `t_us` (truth).
//!
//! Buffers are recycled: a publishing thread returns every buffer it has sent to the
//! stepping side, so steady-state encoding allocates nothing.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, Sender, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use neuronav_protocol::keys::{self, VehicleId};
use neuronav_protocol::monitor::{self, Status};
use zenoh::Wait;
use zenoh::bytes::Encoding;
use zenoh::qos::{CongestionControl, Priority};

use super::config::{ZenohConfig, ZenohConfigError};
use super::counters::{Counters, Stream};

/// Why the Zenoh shell could not start.
#[derive(Debug, thiserror::Error)]
pub enum ZenohPubError {
    #[error(transparent)]
    Config(#[from] ZenohConfigError),
    #[error(transparent)]
    Sensors(#[from] crate::camera::SensorError),
    #[error("zenoh: {what}: {detail}")]
    Zenoh { what: &'static str, detail: String },
}

fn zerr(what: &'static str) -> impl FnOnce(zenoh::Error) -> ZenohPubError {
    move |e| ZenohPubError::Zenoh { what, detail: e.to_string() }
}

/// How one stream is put into Zenoh (see the module docs for the reasons).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StreamPolicy {
    pub congestion: CongestionControl,
    pub priority: Priority,
    pub express: bool,
}

impl StreamPolicy {
    /// The policy of `s`.
    pub fn of(s: Stream) -> StreamPolicy {
        let (congestion, priority, express) = match s {
            Stream::Dvs => (CongestionControl::Block, Priority::DataHigh, true),
            Stream::Depth => (CongestionControl::Drop, Priority::InteractiveLow, true),
            Stream::Truth => (CongestionControl::Drop, Priority::Data, false),
            Stream::Health => (CongestionControl::Block, Priority::DataLow, false),
        };
        StreamPolicy { congestion, priority, express }
    }
}

/// The key of `s` for `vehicle`.
pub fn stream_key(s: Stream, vehicle: &VehicleId) -> String {
    match s {
        Stream::Dvs => keys::dvs(vehicle),
        Stream::Depth => keys::depth(vehicle),
        Stream::Truth => keys::truth(vehicle),
        Stream::Health => keys::health(vehicle),
    }
}

/// What the status queryable answers; updated by the stepping side.
#[derive(Debug)]
pub struct StatusBoard {
    started: Instant,
    t_us: AtomicU64,
    mode: Mutex<String>,
    info: Mutex<BTreeMap<String, String>>,
}

impl StatusBoard {
    fn new(info: BTreeMap<String, String>) -> Self {
        Self {
            started: Instant::now(),
            t_us: AtomicU64::new(0),
            mode: Mutex::new("starting".to_owned()),
            info: Mutex::new(info),
        }
    }

    #[cfg(test)]
    pub(crate) fn new_for_tests() -> Self {
        Self::new(BTreeMap::new())
    }

    /// Records the current simulated time and what the simulator is doing.
    pub fn update(&self, t_us: u64, mode: &str) {
        self.t_us.store(t_us, Ordering::Relaxed);
        if let Ok(mut m) = self.mode.lock()
            && *m != mode
        {
            mode.clone_into(&mut m);
        }
    }

    /// Adds or replaces one fact in the status `info` map.
    pub fn set_info(&self, key: &str, value: String) {
        if let Ok(mut i) = self.info.lock() {
            i.insert(key.to_owned(), value);
        }
    }

    /// Wall-clock seconds since the shell started.
    pub fn uptime_s(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    /// The status message as of now.
    pub fn status(&self, vehicle: &VehicleId) -> Status {
        Status {
            node: "sim".to_owned(),
            version: env!("CARGO_PKG_VERSION").to_owned(),
            vehicle: vehicle.clone(),
            mode: self.mode.lock().map(|m| m.clone()).unwrap_or_default(),
            t_us: self.t_us.load(Ordering::Relaxed),
            uptime_s: self.uptime_s(),
            info: self.info.lock().map(|i| i.clone()).unwrap_or_default(),
        }
    }
}

/// The stepping side's end of the local queues: take a buffer, fill it, send it.
#[derive(Debug)]
pub struct StreamSender {
    tx: [SyncSender<Vec<u8>>; 4],
    recycled: [Receiver<Vec<u8>>; 4],
    spare: [Vec<Vec<u8>>; 4],
    counters: Arc<Counters>,
}

impl StreamSender {
    /// An empty buffer for `s`, recycled when possible.
    pub fn buffer(&mut self, s: Stream) -> Vec<u8> {
        let i = s.index();
        let mut b = self.spare[i].pop().or_else(|| self.recycled[i].try_recv().ok()).unwrap_or_default();
        b.clear();
        b
    }

    /// Gives back a buffer that will not be sent (e.g. after an encode error).
    pub fn recycle(&mut self, s: Stream, buf: Vec<u8>) {
        let spare = &mut self.spare[s.index()];
        if spare.len() < 4 {
            spare.push(buf);
        }
    }

    /// Queues `buf` on `s` without waiting. Returns false (and counts a drop) when the
    /// stream's queue is full or its publishing thread has stopped.
    pub fn send(&mut self, s: Stream, buf: Vec<u8>) -> bool {
        match self.tx[s.index()].try_send(buf) {
            Ok(()) => true,
            Err(TrySendError::Full(b)) => {
                Counters::bump(&self.counters.stream(s).queue_full);
                self.recycle(s, b);
                false
            }
            Err(TrySendError::Disconnected(b)) => {
                let n = self.counters.stream(s).thread_stopped.fetch_add(1, Ordering::Relaxed);
                if n == 0 {
                    tracing::error!(
                        stream = s.name(),
                        "zenoh publishing thread has stopped; dropping this stream"
                    );
                }
                self.recycle(s, b);
                false
            }
        }
    }

    /// The shared counters.
    pub fn counters(&self) -> &Arc<Counters> {
        &self.counters
    }
}

/// The receiving ends of the local queues, one per stream, and the recycling senders.
pub(crate) type QueueEnds = [(Receiver<Vec<u8>>, Sender<Vec<u8>>); 4];

pub(crate) fn queues(cfg: &ZenohConfig, counters: Arc<Counters>) -> (StreamSender, QueueEnds) {
    let cap = |s: Stream| match s {
        Stream::Dvs => cfg.dvs_queue,
        Stream::Depth => cfg.depth_queue,
        Stream::Truth => cfg.truth_queue,
        Stream::Health => cfg.health_queue,
    };
    let mk = |s: Stream| {
        let (tx, rx) = mpsc::sync_channel(cap(s));
        let (rtx, rrx) = mpsc::channel();
        ((tx, rrx), (rx, rtx))
    };
    let [a, b, c, d] = Stream::ALL.map(mk);
    let sender = StreamSender {
        tx: [a.0.0, b.0.0, c.0.0, d.0.0],
        recycled: [a.0.1, b.0.1, c.0.1, d.0.1],
        spare: Default::default(),
        counters,
    };
    (sender, [a.1, b.1, c.1, d.1])
}

/// The running Zenoh shell. Drop the [`StreamSender`] (the observer) first, then `close`.
#[derive(Debug)]
pub struct ZenohPublisher {
    session: zenoh::Session,
    vehicle: VehicleId,
    threads: Vec<JoinHandle<()>>,
    queryable: Option<zenoh::query::Queryable<()>>,
    counters: Arc<Counters>,
    status: Arc<StatusBoard>,
}

impl ZenohPublisher {
    /// Opens the session, declares every publisher and the status queryable, and starts the
    /// publishing threads. Call from within a tokio runtime.
    pub async fn start(cfg: &ZenohConfig) -> Result<(ZenohPublisher, StreamSender), ZenohPubError> {
        cfg.validate()?;
        let vehicle = cfg.vehicle()?;
        let zcfg = cfg.to_zenoh().map_err(zerr("building the session config"))?;
        let session = zenoh::open(zcfg).await.map_err(zerr("opening the session"))?;
        let counters = Arc::new(Counters::default());
        let (sender, ends) = queues(cfg, counters.clone());

        let mut threads = Vec::with_capacity(4);
        for (s, (rx, recycle)) in Stream::ALL.into_iter().zip(ends) {
            let p = StreamPolicy::of(s);
            let encoding = if matches!(s, Stream::Dvs | Stream::Depth) {
                Encoding::APPLICATION_OCTET_STREAM
            } else {
                Encoding::APPLICATION_JSON
            };
            let publisher = session
                .declare_publisher(stream_key(s, &vehicle))
                .congestion_control(p.congestion)
                .priority(p.priority)
                .express(p.express)
                .encoding(encoding)
                .await
                .map_err(zerr("declaring a publisher"))?;
            let counters = counters.clone();
            let t = std::thread::Builder::new()
                .name(format!("zenoh-{}", s.name()))
                .spawn(move || publish_loop(s, publisher, rx, recycle, counters))
                .map_err(|e| ZenohPubError::Zenoh {
                    what: "spawning a publishing thread",
                    detail: e.to_string(),
                })?;
            threads.push(t);
        }

        let mut info = BTreeMap::new();
        info.insert("zid".to_owned(), session.zid().to_string());
        info.insert("listen".to_owned(), cfg.listen_endpoints().join(","));
        info.insert("connect".to_owned(), cfg.connect.join(","));
        let status = Arc::new(StatusBoard::new(info));
        let (board, v) = (status.clone(), vehicle.clone());
        let key = keys::status(&vehicle);
        let queryable = session
            .declare_queryable(key.clone())
            .callback(move |q| {
                let body = match monitor::try_to_json(&board.status(&v)) {
                    Ok(body) => body,
                    Err(e) => {
                        tracing::warn!(error = %e, "status not encodable; query not answered");
                        return;
                    }
                };
                // On its own key, not the query's: a wildcard query (`neuronav/*/status`)
                // gets one reply per vehicle, each saying whose it is.
                if let Err(e) = q.reply(key.clone(), body).encoding(Encoding::APPLICATION_JSON).wait() {
                    tracing::warn!(error = %e, "status reply failed");
                }
            })
            .await
            .map_err(zerr("declaring the status queryable"))?;
        tracing::info!(vehicle = %vehicle, zid = %session.zid(), listen = ?cfg.listen_endpoints(), connect = ?cfg.connect, "zenoh session open");
        Ok((
            ZenohPublisher { session, vehicle, threads, queryable: Some(queryable), counters, status },
            sender,
        ))
    }

    /// The session (e.g. to declare more entities on it).
    pub fn session(&self) -> &zenoh::Session {
        &self.session
    }

    /// The vehicle id in every key.
    pub fn vehicle(&self) -> &VehicleId {
        &self.vehicle
    }

    /// The shared counters.
    pub fn counters(&self) -> Arc<Counters> {
        self.counters.clone()
    }

    /// What the status queryable answers.
    pub fn status_board(&self) -> Arc<StatusBoard> {
        self.status.clone()
    }

    /// Waits (at most `timeout`) for the publishing threads to send what is queued — they
    /// stop once the [`StreamSender`] is dropped — then closes the session and logs the final
    /// counts (after closing, so that the puts it cut short are counted too).
    pub async fn close(mut self, timeout: Duration) -> Result<(), ZenohPubError> {
        let threads = std::mem::take(&mut self.threads);
        let joined = tokio::task::spawn_blocking(move || {
            for t in threads {
                let name = t.thread().name().unwrap_or("zenoh publisher").to_owned();
                if let Err(panic) = t.join() {
                    let what = panic
                        .downcast_ref::<&str>()
                        .map(|s| (*s).to_owned())
                        .or_else(|| panic.downcast_ref::<String>().cloned())
                        .unwrap_or_default();
                    tracing::error!(thread = %name, panic = %what, "zenoh publishing thread panicked");
                }
            }
        });
        let mut joined = joined;
        let busy = tokio::time::timeout(timeout, &mut joined).await.is_err();
        if busy {
            tracing::warn!(
                timeout_s = timeout.as_secs_f64(),
                "zenoh publishing threads still busy; closing anyway"
            );
        }
        if let Some(q) = self.queryable.take() {
            let _ = q.undeclare().await;
        }
        let closed = self.session.close().await.map_err(zerr("closing the session"));
        if busy {
            // Closing releases a put blocked on a stalled subscriber (it fails and is counted):
            // give the threads a moment to finish before the count is taken.
            let _ = tokio::time::timeout(Duration::from_secs(1), joined).await;
        }
        // The last word on what went out and what was lost (a put refused while closing is
        // counted here and nowhere else).
        let c = self.counters.snapshot();
        let sum = |suffix: &str| c.iter().filter(|(k, _)| k.ends_with(suffix)).map(|(_, v)| v).sum::<u64>();
        tracing::info!(
            sent = sum("_sent"),
            queue_full = sum("_queue_full"),
            thread_stopped = sum("_thread_stopped"),
            encode_errors = sum("_encode_errors"),
            put_errors = sum("_put_errors"),
            dvs_events = c.get("dvs_events").copied().unwrap_or(0),
            "zenoh publishers stopped"
        );
        closed
    }
}

fn publish_loop(
    s: Stream,
    publisher: zenoh::pubsub::Publisher<'static>,
    rx: Receiver<Vec<u8>>,
    recycle: Sender<Vec<u8>>,
    counters: Arc<Counters>,
) {
    let c = counters.stream(s);
    for buf in rx {
        match publisher.put(buf.as_slice()).wait() {
            Ok(()) => {
                Counters::bump(&c.sent);
                c.bytes.fetch_add(buf.len() as u64, Ordering::Relaxed);
            }
            Err(e) => {
                let n = c.put_errors.fetch_add(1, Ordering::Relaxed);
                if n.is_power_of_two() || n == 0 {
                    tracing::warn!(stream = s.name(), error = %e, failures = n + 1, "zenoh put failed");
                }
            }
        }
        // The stepping side may be gone already; then the buffer is simply freed.
        let _ = recycle.send(buf);
    }
    let _ = publisher.undeclare().wait();
}

#[cfg(test)]
#[path = "session_tests.rs"]
mod tests;
