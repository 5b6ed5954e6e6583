//! Cutting the event stream into time-ordered batches of fixed simulated span.
//!
//! Batches tile time: batch `k` covers `[k·span, (k+1)·span)` µs of simulated time and is
//! released once the emulator has been sampled up to its end, so every event it can ever
//! hold is in it. Inside a batch events are ordered by a stable counting sort on the µs
//! offset (ties keep the order the emulator produced them in, so the output is deterministic),
//! which the protocol requires (non-decreasing offsets). Batches are emitted even when empty,
//! so that subscribers see time advance. The event vectors are recycled: once warmed up the
//! batcher does not allocate.
//!
//! Cost: two passes over the pending events (count per µs, then scatter straight into the
//! protocol [`Event`]s: conversion and sort in one), plus one over the `span_us` counters;
//! the later events are kept only when there are any (with `sample_at_batch_end` there are
//! none). About 2–4 ns per event at 1280×720 (`cargo bench -p neuronav-sim --bench dvs_core`).

use neuronav_protocol::events::{Event, EventBatchHeader, Polarity};

use super::dvs::RawEvent;

/// Batches of `(header, events)` as handed to the publishers.
pub type EventBatches = Vec<(EventBatchHeader, Vec<Event>)>;

/// The batcher's state.
#[derive(Debug, Clone)]
pub struct EventBatcher {
    width: u16,
    height: u16,
    span_us: u32,
    next_start_us: u64,
    seq: u32,
    pending: Vec<RawEvent>,
    counts: Vec<u32>,
    pool: Vec<Vec<Event>>,
}

impl EventBatcher {
    /// Batches of `span_us` for a `width`×`height` sensor, the first one containing `t0_us`.
    pub fn new(width: u16, height: u16, span_us: u32, t0_us: u64) -> Self {
        let span_us = span_us.max(1);
        EventBatcher {
            width,
            height,
            span_us,
            next_start_us: t0_us / span_us as u64 * span_us as u64,
            seq: 0,
            pending: Vec::new(),
            counts: vec![0; span_us as usize],
            pool: Vec::new(),
        }
    }

    /// Where the emulator appends its events (any order, times ≥ the next batch's start).
    pub fn pending_mut(&mut self) -> &mut Vec<RawEvent> {
        &mut self.pending
    }

    /// Start of the next batch to be released, µs.
    pub fn next_start_us(&self) -> u64 {
        self.next_start_us
    }

    /// Gives the event vectors of `out` back to the pool and clears it.
    pub fn recycle(&mut self, out: &mut EventBatches) {
        for (_, mut v) in out.drain(..) {
            v.clear();
            self.pool.push(v);
        }
    }

    /// Appends to `out` every batch that ends at or before `t_now_us`.
    pub fn drain_complete(&mut self, t_now_us: u64, out: &mut EventBatches) {
        let span = self.span_us as u64;
        while self.next_start_us + span <= t_now_us {
            let start = self.next_start_us;
            let end = start + span;
            let mut events = self.pool.pop().unwrap_or_default();
            events.clear();
            if !self.pending.is_empty() {
                self.sort_into(start, end, &mut events);
            }
            let header = EventBatchHeader {
                width: self.width,
                height: self.height,
                seq: self.seq,
                t_start_us: start,
                span_us: self.span_us,
            };
            self.seq = self.seq.wrapping_add(1);
            self.next_start_us = end;
            out.push((header, events));
        }
    }

    /// Moves the pending events before `end` into `events` (empty), converted and sorted by
    /// time (stable counting sort on the µs offset from `start`); the later ones stay pending.
    fn sort_into(&mut self, start: u64, end: u64, events: &mut Vec<Event>) {
        self.counts.fill(0);
        let last = self.counts.len() - 1;
        // Offset of an event in this batch (events before `start` cannot occur; they would
        // go first).
        let slot = |t_us: u64| (t_us.saturating_sub(start) as usize).min(last);
        let mut n = 0usize;
        for e in &self.pending {
            if e.t_us < end {
                self.counts[slot(e.t_us)] += 1;
                n += 1;
            }
        }
        // Exclusive prefix sums: first slot of each µs.
        let mut acc = 0u32;
        for c in self.counts.iter_mut() {
            let here = *c;
            *c = acc;
            acc += here;
        }
        let filler = Event { x: 0, y: 0, t_offset_us: 0, polarity: Polarity::Off };
        events.resize(n, filler);
        for e in &self.pending {
            if e.t_us < end {
                let off = slot(e.t_us);
                let k = &mut self.counts[off];
                events[*k as usize] = Event {
                    x: e.x,
                    y: e.y,
                    t_offset_us: off as u32,
                    polarity: if e.on { Polarity::On } else { Polarity::Off },
                };
                *k += 1;
            }
        }
        if n == self.pending.len() {
            self.pending.clear();
        } else {
            self.pending.retain(|e| e.t_us >= end);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn batches_tile_time_and_sort_events() {
        let mut b = EventBatcher::new(10, 10, 1000, 2500);
        assert_eq!(b.next_start_us(), 2000);
        let ev = |t_us, x| RawEvent { t_us, x, y: 1, on: x % 2 == 0 };
        b.pending_mut().extend([ev(2900, 1), ev(2100, 2), ev(3100, 3), ev(2100, 4), ev(4999, 5)]);
        let mut out = Vec::new();
        b.drain_complete(4500, &mut out);
        assert_eq!(out.len(), 2);
        let (h0, e0) = &out[0];
        assert_eq!((h0.seq, h0.t_start_us, h0.span_us), (0, 2000, 1000));
        let xs: Vec<u16> = e0.iter().map(|e| e.x).collect();
        assert_eq!(xs, vec![2, 4, 1], "sorted by time, ties in arrival order");
        assert_eq!(e0[2].t_offset_us, 900);
        assert_eq!(e0[0].polarity, Polarity::On);
        assert_eq!(out[1].1.len(), 1);
        assert_eq!(out[1].0.seq, 1);
        b.recycle(&mut out);
        b.drain_complete(5000, &mut out);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].1[0].t_offset_us, 999);
    }

    #[test]
    fn batches_equal_a_stable_sort_of_the_stream() {
        // Events in arbitrary order over 3.5 batches, some landing on the same µs.
        let mut b = EventBatcher::new(64, 64, 1000, 0);
        let raw: Vec<RawEvent> = (0..5000u64)
            .map(|k| RawEvent {
                t_us: k * 7919 % 3500,
                x: (k % 64) as u16,
                y: (k / 64 % 64) as u16,
                on: k % 3 == 0,
            })
            .collect();
        b.pending_mut().extend(&raw);
        let mut out = Vec::new();
        b.drain_complete(3200, &mut out);
        assert_eq!(out.len(), 3);
        let mut want = raw.clone();
        want.sort_by_key(|e| e.t_us); // stable: ties in arrival order
        let got: Vec<RawEvent> = out
            .iter()
            .flat_map(|(h, ev)| {
                ev.iter().map(|e| RawEvent {
                    t_us: h.t_start_us + e.t_offset_us as u64,
                    x: e.x,
                    y: e.y,
                    on: e.polarity == Polarity::On,
                })
            })
            .collect();
        assert_eq!(got, want[..got.len()], "first three batches");
        assert!(got.iter().all(|e| e.t_us < 3000) && want[got.len()].t_us >= 3000);
        assert_eq!(b.pending_mut().len(), raw.len() - got.len(), "the rest stays pending");
    }
}
