//! Event-batch encode and decode throughput, events/s, for batches of 1k, 10k and 100k.
//!
//! Run: `cargo bench -p neuronav-protocol --bench events`. "decode" is
//! `EventBatchView::parse` (full validation) plus one pass over every event that sums its
//! fields, so that nothing is optimised away.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use neuronav_protocol::events::{Event, EventBatchHeader, EventBatchView, Polarity, encode_event_batch};
use std::hint::black_box;

const WIDTH: u16 = 346;
const HEIGHT: u16 = 260;

/// A deterministic batch of a DAVIS346-sized sensor: pseudo-random pixels and polarities,
/// evenly spread non-decreasing times over a 10 ms span.
fn batch(n: usize) -> (EventBatchHeader, Vec<Event>) {
    let span_us = 10_000u32;
    let header = EventBatchHeader { width: WIDTH, height: HEIGHT, seq: 7, t_start_us: 1_000_000, span_us };
    let mut s = 0x9E37_79B9_7F4A_7C15u64;
    let events = (0..n)
        .map(|i| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            Event {
                x: (s % u64::from(WIDTH)) as u16,
                y: ((s >> 20) % u64::from(HEIGHT)) as u16,
                t_offset_us: (i as u64 * u64::from(span_us) / n as u64) as u32,
                polarity: if s >> 63 == 1 { Polarity::On } else { Polarity::Off },
            }
        })
        .collect();
    (header, events)
}

fn bench_events(c: &mut Criterion) {
    let mut group = c.benchmark_group("event_batch");
    for n in [1_000usize, 10_000, 100_000] {
        let (header, events) = batch(n);
        let mut buf = Vec::new();
        encode_event_batch(&header, &events, &mut buf).expect("valid batch");
        group.throughput(Throughput::Elements(n as u64));

        group.bench_with_input(BenchmarkId::new("encode", n), &n, |b, _| {
            let mut out = Vec::with_capacity(buf.len());
            b.iter(|| {
                encode_event_batch(black_box(&header), black_box(&events), &mut out).expect("valid batch");
                black_box(out.len())
            })
        });

        group.bench_with_input(BenchmarkId::new("decode", n), &n, |b, _| {
            b.iter(|| {
                let view = EventBatchView::parse(black_box(&buf)).expect("valid batch");
                let sum = view.iter().fold(0u64, |acc, e| {
                    acc + u64::from(e.x) + u64::from(e.y) + u64::from(e.t_offset_us) + e.polarity as u64
                });
                black_box(sum)
            })
        });

        group.bench_with_input(BenchmarkId::new("parse_only", n), &n, |b, _| {
            b.iter(|| {
                let view = EventBatchView::parse(black_box(&buf)).expect("valid batch");
                black_box(view.len())
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_events);
criterion_main!(benches);
