//! Per-stream counters shared by the stepping thread and the publishing threads, and their
//! rendering into the `counters` map of a [`Health`](neuronav_protocol::monitor::Health).
//!
//! Names in the health map are `<stream>_<counter>`, e.g. `dvs_queue_full`:
//!
//! | counter | incremented when |
//! |---|---|
//! | `sent` | a message was handed to Zenoh (`put` returned Ok) |
//! | `queue_full` | the stream's local queue was full: the new message was dropped |
//! | `thread_stopped` | the stream's publishing thread had ended (it panicked): the message was dropped |
//! | `encode_errors` | the protocol encoder rejected the data: nothing was sent |
//! | `put_errors` | Zenoh refused the `put` |
//! | `bytes` | payload bytes handed to Zenoh |
//!
//! plus `dvs_events` (events in the batches accepted by the dvs queue). Zenoh's own drops under
//! `CongestionControl::Drop` (depth and truth; see `session.rs`) happen inside Zenoh and
//! are not visible here; a subscriber sees them as gaps in the `seq` numbers of depth images.
//! The event batches are published with `Block`, so a gap in their `seq` numbers is a local
//! drop, counted above.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};

/// The streams the simulator publishes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stream {
    Dvs,
    Depth,
    Truth,
    Health,
}

impl Stream {
    /// Every stream, in index order.
    pub const ALL: [Stream; 4] = [Stream::Dvs, Stream::Depth, Stream::Truth, Stream::Health];

    /// Position in [`Stream::ALL`].
    pub const fn index(self) -> usize {
        match self {
            Stream::Dvs => 0,
            Stream::Depth => 1,
            Stream::Truth => 2,
            Stream::Health => 3,
        }
    }

    /// Short name used in counter names and logs.
    pub const fn name(self) -> &'static str {
        match self {
            Stream::Dvs => "dvs",
            Stream::Depth => "depth",
            Stream::Truth => "truth",
            Stream::Health => "health",
        }
    }
}

/// Counters of one stream.
#[derive(Debug, Default)]
pub struct StreamCounters {
    pub sent: AtomicU64,
    pub queue_full: AtomicU64,
    pub thread_stopped: AtomicU64,
    pub encode_errors: AtomicU64,
    pub put_errors: AtomicU64,
    pub bytes: AtomicU64,
}

/// Every counter of the Zenoh shell.
#[derive(Debug, Default)]
pub struct Counters {
    streams: [StreamCounters; 4],
    /// Events contained in the event batches accepted by the dvs queue.
    pub dvs_events: AtomicU64,
}

impl Counters {
    /// The counters of `s`.
    pub fn stream(&self, s: Stream) -> &StreamCounters {
        &self.streams[s.index()]
    }

    /// Adds one to a counter (relaxed: counters are statistics, not synchronisation).
    pub fn bump(c: &AtomicU64) {
        c.fetch_add(1, Ordering::Relaxed);
    }

    /// Total messages lost on the way out, all streams: dropped by the local queues or for a
    /// stopped publishing thread, refused by the encoders or by Zenoh's `put`.
    pub fn dropped_total(&self) -> u64 {
        self.streams
            .iter()
            .map(|c| {
                c.queue_full.load(Ordering::Relaxed)
                    + c.thread_stopped.load(Ordering::Relaxed)
                    + c.encode_errors.load(Ordering::Relaxed)
                    + c.put_errors.load(Ordering::Relaxed)
            })
            .sum()
    }

    /// A snapshot as the `counters` map of a health message.
    pub fn snapshot(&self) -> BTreeMap<String, u64> {
        let mut m = BTreeMap::new();
        for s in Stream::ALL {
            let c = self.stream(s);
            for (name, v) in [
                ("sent", &c.sent),
                ("queue_full", &c.queue_full),
                ("thread_stopped", &c.thread_stopped),
                ("encode_errors", &c.encode_errors),
                ("put_errors", &c.put_errors),
                ("bytes", &c.bytes),
            ] {
                m.insert(format!("{}_{name}", s.name()), v.load(Ordering::Relaxed));
            }
        }
        m.insert("dvs_events".to_owned(), self.dvs_events.load(Ordering::Relaxed));
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn snapshot_names_every_counter_of_every_stream() {
        let c = Counters::default();
        Counters::bump(&c.stream(Stream::Depth).queue_full);
        Counters::bump(&c.stream(Stream::Depth).queue_full);
        Counters::bump(&c.stream(Stream::Dvs).encode_errors);
        Counters::bump(&c.stream(Stream::Truth).put_errors);
        Counters::bump(&c.stream(Stream::Health).thread_stopped);
        let m = c.snapshot();
        assert_eq!(m.len(), 4 * 6 + 1);
        assert_eq!(m["health_thread_stopped"], 1);
        assert_eq!(m["depth_queue_full"], 2);
        assert_eq!(m["dvs_encode_errors"], 1);
        assert_eq!(m["truth_sent"], 0);
        assert_eq!(c.dropped_total(), 5, "queue drops, stopped threads, encode and put errors");
        for (i, s) in Stream::ALL.iter().enumerate() {
            assert_eq!(s.index(), i);
        }
    }
}
