//! Tests of the publishing shell over a real Zenoh session on loopback.

use std::sync::Mutex;
use std::sync::atomic::Ordering;
use std::time::Duration;

use neuronav_protocol::keys;
use neuronav_protocol::monitor::{self, Status};
use tokio::time::{Instant, timeout};

use super::*;

/// A TCP port that was free a moment ago.
pub(crate) fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn test_config(port: u16) -> ZenohConfig {
    ZenohConfig {
        vehicle_id: "t1".to_owned(),
        listen: vec![format!("tcp/127.0.0.1:{port}")],
        ..ZenohConfig::default()
    }
}

async fn client(port: u16) -> zenoh::Session {
    let c = ZenohConfig {
        listen: vec!["tcp/127.0.0.1:0".to_owned()],
        connect: vec![format!("tcp/127.0.0.1:{port}")],
        ..ZenohConfig::default()
    };
    zenoh::open(c.to_zenoh().unwrap()).await.unwrap()
}

#[test]
fn full_queue_drops_the_new_message_and_counts_it() {
    let cfg = ZenohConfig { depth_queue: 2, ..ZenohConfig::default() };
    let (mut tx, ends) = queues(&cfg, Arc::new(Counters::default()));
    let sent: Vec<bool> = (0..5u8)
        .map(|i| {
            let mut b = tx.buffer(Stream::Depth);
            b.push(i);
            tx.send(Stream::Depth, b)
        })
        .collect();
    assert_eq!(sent, [true, true, false, false, false]);
    assert_eq!(tx.counters().stream(Stream::Depth).queue_full.load(Ordering::Relaxed), 3);
    assert_eq!(tx.counters().stream(Stream::Dvs).queue_full.load(Ordering::Relaxed), 0);
    // The two queued messages are the first two, in order.
    let (rx, recycle) = &ends[Stream::Depth.index()];
    assert_eq!(rx.try_recv().unwrap(), [0]);
    let second = rx.try_recv().unwrap();
    assert_eq!(second, [1]);
    // A sent buffer comes back, emptied, with its capacity.
    let mut big = second;
    big.reserve(4096);
    let cap = big.capacity();
    recycle.send(big).unwrap();
    tx.spare[Stream::Depth.index()].clear();
    let again = tx.buffer(Stream::Depth);
    assert!(again.is_empty());
    assert_eq!(again.capacity(), cap);
}

#[test]
fn a_stopped_publishing_thread_is_counted_apart_from_a_full_queue() {
    let cfg = ZenohConfig::default();
    let (mut tx, ends) = queues(&cfg, Arc::new(Counters::default()));
    // The truth stream's thread is gone (as after a panic): its receiving end is dropped.
    let [_dvs, _depth, truth, _health] = ends;
    drop(truth);
    let b = tx.buffer(Stream::Truth);
    assert!(!tx.send(Stream::Truth, b));
    let c = tx.counters().stream(Stream::Truth);
    assert_eq!(c.thread_stopped.load(Ordering::Relaxed), 1);
    assert_eq!(c.queue_full.load(Ordering::Relaxed), 0, "not a slow subscriber");
    assert_eq!(tx.counters().dropped_total(), 1);
    // The other streams are untouched.
    let b = tx.buffer(Stream::Dvs);
    assert!(tx.send(Stream::Dvs, b));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_stream_reaches_a_subscriber_and_status_answers() {
    let port = free_port();
    let cfg = test_config(port);
    let (publisher, mut tx) = ZenohPublisher::start(&cfg).await.unwrap();
    let sub_session = client(port).await;
    let v = cfg.vehicle().unwrap();
    let sub = sub_session.declare_subscriber(keys::all(&v)).await.unwrap();

    // Routes take a moment to establish: repeat a health message until one arrives.
    let deadline = Instant::now() + Duration::from_secs(15);
    loop {
        let mut b = tx.buffer(Stream::Health);
        b.extend_from_slice(b"{\"warmup\":1}");
        tx.send(Stream::Health, b);
        if let Ok(Ok(s)) = timeout(Duration::from_millis(200), sub.recv_async()).await {
            assert_eq!(s.key_expr().as_str(), keys::health(&v));
            break;
        }
        assert!(Instant::now() < deadline, "no message reached the subscriber within 15 s");
    }
    while let Ok(Ok(_)) = timeout(Duration::from_millis(100), sub.recv_async()).await {}

    let payloads: Vec<(Stream, Vec<u8>)> =
        Stream::ALL.iter().map(|&s| (s, format!("payload of {}", s.name()).into_bytes())).collect();
    for (s, p) in &payloads {
        let mut b = tx.buffer(*s);
        b.extend_from_slice(p);
        assert!(tx.send(*s, b));
    }
    let mut got = Vec::new();
    while got.len() < payloads.len() {
        let s = timeout(Duration::from_secs(5), sub.recv_async()).await.expect("timed out").unwrap();
        got.push((s.key_expr().as_str().to_owned(), s.payload().to_bytes().into_owned()));
    }
    for (s, p) in &payloads {
        let key = stream_key(*s, &v);
        assert!(got.iter().any(|(k, b)| *k == key && b == p), "{key} missing from {got:?}");
    }

    publisher.status_board().update(1_234_000, "running");
    let replies = sub_session.get(keys::status(&v)).timeout(Duration::from_secs(5)).await.unwrap();
    let reply =
        timeout(Duration::from_secs(6), replies.recv_async()).await.expect("no status reply").unwrap();
    let st: Status = monitor::from_json(&reply.result().unwrap().payload().to_bytes()).unwrap();
    assert_eq!(st.vehicle, v);
    assert_eq!((st.node.as_str(), st.mode.as_str(), st.t_us), ("sim", "running", 1_234_000));
    assert_eq!(st.info["listen"], format!("tcp/127.0.0.1:{port}"));
    // A wildcard query gets the reply on the vehicle's own key.
    let replies = sub_session.get("neuronav/*/status").timeout(Duration::from_secs(5)).await.unwrap();
    let reply =
        timeout(Duration::from_secs(6), replies.recv_async()).await.expect("no status reply").unwrap();
    let sample = reply.result().unwrap();
    assert_eq!(sample.key_expr().as_str(), keys::status(&v));
    assert_eq!(keys::parse_key(sample.key_expr().as_str()).map(|(id, _)| id), Ok(v.clone()));

    let counters = publisher.counters();
    for s in Stream::ALL {
        assert!(counters.stream(s).sent.load(Ordering::Relaxed) >= 1, "{} not counted", s.name());
        assert_eq!(counters.stream(s).put_errors.load(Ordering::Relaxed), 0);
    }
    drop(tx);
    publisher.close(Duration::from_secs(5)).await.unwrap();
    sub_session.close().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_bad_config_is_rejected_before_opening() {
    let cfg = ZenohConfig { vehicle_id: "a/b".to_owned(), ..ZenohConfig::default() };
    let e = ZenohPublisher::start(&cfg).await.unwrap_err();
    assert!(e.to_string().contains("vehicle_id"), "{e}");
}

/// A subscriber that takes 2 ms per event batch, fed a burst far beyond what it can take: the
/// sender never waits, the overflow is dropped locally and counted, and — the dvs stream
/// blocks rather than drops inside Zenoh — every batch that was not counted as dropped
/// arrives, in order.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_slow_subscriber_costs_counted_local_drops_and_nothing_else() {
    const N: u64 = 1500;
    let port = free_port();
    let cfg = ZenohConfig { dvs_queue: 8, ..test_config(port) };
    let (publisher, mut tx) = ZenohPublisher::start(&cfg).await.unwrap();
    let v = cfg.vehicle().unwrap();
    let sub_session = client(port).await;
    let got = Arc::new(Mutex::new(Vec::<u64>::new()));
    let sink = got.clone();
    let _sub = sub_session
        .declare_subscriber(keys::dvs(&v))
        .callback(move |s| {
            let b = s.payload().to_bytes();
            sink.lock().unwrap().push(u64::from_le_bytes(b[..8].try_into().unwrap()));
            std::thread::sleep(Duration::from_millis(2));
        })
        .await
        .unwrap();
    // Warm up until routes exist (index u64::MAX marks warm-up messages).
    let deadline = Instant::now() + Duration::from_secs(15);
    while got.lock().unwrap().is_empty() {
        let mut b = tx.buffer(Stream::Dvs);
        b.extend_from_slice(&u64::MAX.to_le_bytes());
        tx.send(Stream::Dvs, b);
        tokio::time::sleep(Duration::from_millis(50)).await;
        assert!(Instant::now() < deadline, "no route within 15 s");
    }
    let counters = publisher.counters();
    let c = counters.stream(Stream::Dvs);
    let settle = |deadline: Instant| {
        let c = counters.clone();
        async move {
            let mut last = u64::MAX;
            loop {
                let now = c.stream(Stream::Dvs).sent.load(Ordering::Relaxed);
                if now == last {
                    return;
                }
                last = now;
                assert!(Instant::now() < deadline, "publishing did not settle");
                tokio::time::sleep(Duration::from_millis(300)).await;
            }
        }
    };
    settle(Instant::now() + Duration::from_secs(20)).await;
    let (sent0, full0) = (c.sent.load(Ordering::Relaxed), c.queue_full.load(Ordering::Relaxed));
    got.lock().unwrap().clear();

    // The burst, from a plain thread, joined with a timeout: it must not block.
    let burst = std::thread::spawn(move || {
        for i in 0..N {
            let mut b = tx.buffer(Stream::Dvs);
            b.extend_from_slice(&i.to_le_bytes());
            b.resize(32 * 1024, 0);
            tx.send(Stream::Dvs, b);
        }
        tx
    });
    let deadline = Instant::now() + Duration::from_secs(10);
    while !burst.is_finished() {
        assert!(Instant::now() < deadline, "the sender blocked");
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let tx = burst.join().unwrap();
    let dropped = c.queue_full.load(Ordering::Relaxed) - full0;
    assert!(dropped > 0, "a burst of {N} into a queue of 8 must overflow");

    // Everything not dropped locally is put, and arrives, in order.
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let sent = c.sent.load(Ordering::Relaxed) - sent0;
        let n = got.lock().unwrap().len() as u64;
        if sent + dropped == N && n == sent {
            break;
        }
        assert!(Instant::now() < deadline, "sent {sent} + dropped {dropped} != {N} or received {n} != sent");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let got = got.lock().unwrap().clone();
    assert!(got.windows(2).all(|w| w[0] < w[1]), "batches reordered");
    assert_eq!(c.put_errors.load(Ordering::Relaxed), 0);
    drop(tx);
    publisher.close(Duration::from_secs(5)).await.unwrap();
    sub_session.close().await.unwrap();
}
