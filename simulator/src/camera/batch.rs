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
//! Cost: one pass over the pending events per drain, however many batches it completes
//! (each counted in its µs slot of the completed range and either converted into a scratch
//! buffer or moved down the pending list, branch-free), one over the due events alone (the
//! scatter of the stable counting sort, straight into the first batch's vector), one over the
//! counters; later batches of the same drain (after a gap in the samples) are copied out of
//! the first one's tail. An event that stays pending is looked at once per drain it survives
//! (with the default sampling, once). Figures: `cargo bench -p neuronav-sim --bench
//! dvs_core` ("batch" row, 2 ms samples of ~2900 events, 1 ms batches: ~8 ns per event
//! including the pushes, from ~19 ns per event for the previous batch-by-batch drain in the
//! `cameras` bench, now ~7 ns there).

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
    /// The due events of a drain, converted, in pending order (scratch).
    due: Vec<Event>,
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
            counts: Vec::new(),
            pool: Vec::new(),
            due: Vec::new(),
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
        if self.next_start_us + span > t_now_us {
            return;
        }
        let n_batches = ((t_now_us - self.next_start_us) / span) as usize;
        let start = self.next_start_us;
        let slots = n_batches * self.span_us as usize;
        let mut all = self.pool.pop().unwrap_or_default();
        all.clear();
        let sorted = !self.pending.is_empty();
        if sorted {
            self.sort_into(start, slots, &mut all);
        }
        // Index in `all` of batch `b`'s first event: after the scatter `counts[s]` is the end
        // of slot `s`'s events.
        let counts = &self.counts;
        let first_of = |b: usize| {
            if !sorted || b == 0 {
                0
            } else if b == n_batches {
                all.len()
            } else {
                counts[b * span as usize - 1] as usize
            }
        };
        let first_out = out.len();
        for b in 0..n_batches {
            let header = EventBatchHeader {
                width: self.width,
                height: self.height,
                seq: self.seq.wrapping_add(b as u32),
                t_start_us: start + b as u64 * span,
                span_us: self.span_us,
            };
            let mut events = Vec::new();
            if b > 0 {
                // Later batches (several complete only after a gap in the samples): copied
                // out of `all`'s tail with their offsets made batch-relative.
                events = self.pool.pop().unwrap_or_default();
                events.clear();
                let base = b as u32 * self.span_us;
                let shifted = all[first_of(b)..first_of(b + 1)]
                    .iter()
                    .map(|e| Event { t_offset_us: e.t_offset_us - base, ..*e });
                events.extend(shifted);
            }
            out.push((header, events));
        }
        let first_len = first_of(1);
        all.truncate(first_len);
        out[first_out].1 = all;
        self.seq = self.seq.wrapping_add(n_batches as u32);
        self.next_start_us = start + slots as u64;
    }

    /// Moves the pending events before `start + slots` µs into `events` (empty), converted
    /// and sorted by time (stable counting sort on the µs offset from `start`, which is
    /// what their `t_offset_us` holds); the later ones stay pending, in their order.
    ///
    /// One pass over the pending events counts each in its slot (slot `slots` = not due)
    /// and writes it both to the `due` buffer (converted) and back down the pending list,
    /// advancing only the one it belongs to: branch-free, since the pending events come in
    /// pixel order and "due or not" is a coin flip a branch would mispredict. A second pass
    /// over the due events alone scatters them.
    fn sort_into(&mut self, start: u64, slots: usize, events: &mut Vec<Event>) {
        let filler = Event { x: 0, y: 0, t_offset_us: 0, polarity: Polarity::Off };
        self.counts.clear();
        self.counts.resize(slots + 1, 0);
        let len = self.pending.len();
        self.due.clear();
        self.due.resize(len, filler);
        let (mut n_due, mut n_keep) = (0usize, 0usize);
        // Local slices: the loop then keeps their bases and lengths in registers.
        let (counts, due, pending) = (&mut self.counts[..], &mut self.due[..], &mut self.pending[..]);
        for i in 0..len {
            let e = pending[i];
            // Events before `start` cannot occur; they would go first.
            let off = (e.t_us.saturating_sub(start)).min(slots as u64) as usize;
            counts[off] += 1;
            due[n_due] = Event {
                x: e.x,
                y: e.y,
                t_offset_us: off as u32,
                polarity: if e.on { Polarity::On } else { Polarity::Off },
            };
            n_due += (off < slots) as usize;
            pending[n_keep] = e;
            n_keep += (off == slots) as usize;
        }
        self.pending.truncate(n_keep);
        // Exclusive prefix sums: first index of each µs.
        let mut acc = 0u32;
        for c in &mut self.counts[..slots] {
            let here = *c;
            *c = acc;
            acc += here;
        }
        events.resize(n_due, filler);
        for e in &self.due[..n_due] {
            let k = &mut self.counts[e.t_offset_us as usize];
            events[*k as usize] = *e;
            *k += 1;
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

    #[test]
    fn incremental_drains_equal_a_stable_sort_of_the_stream() {
        // Events arrive sample by sample (times within the sample's interval, in a scrambled
        // order); drains come at every sample, some completing none, one or several batches.
        let mut b = EventBatcher::new(32, 32, 700, 1234);
        let mut out = Vec::new();
        let (mut got, mut all) = (Vec::new(), Vec::new());
        let mut t0 = 1234u64;
        let mut seq = 0;
        for k in 0..400u64 {
            let dt = 1 + (k * 2654435761 % 997) + if k % 37 == 0 { 2500 } else { 0 };
            for j in 0..(k * 7 % 23) {
                let e = RawEvent {
                    t_us: t0 + 1 + (j * 40503 + k) % dt,
                    x: (j % 32) as u16,
                    y: (k % 32) as u16,
                    on: (j + k) % 2 == 0,
                };
                all.push(e);
                b.pending_mut().push(e);
            }
            t0 += dt;
            b.drain_complete(t0 + 1, &mut out);
            for (h, ev) in &out {
                assert_eq!(h.seq, seq, "consecutive batches");
                seq += 1;
                assert!(ev.windows(2).all(|w| w[0].t_offset_us <= w[1].t_offset_us));
                got.extend(ev.iter().map(|e| RawEvent {
                    t_us: h.t_start_us + e.t_offset_us as u64,
                    x: e.x,
                    y: e.y,
                    on: e.polarity == Polarity::On,
                }));
            }
            b.recycle(&mut out);
        }
        all.sort_by_key(|e| e.t_us); // stable: ties in arrival order
        assert!(got.len() > 1000);
        assert_eq!(got, all[..got.len()]);
        assert!(all[got.len()..].iter().all(|e| e.t_us >= b.next_start_us()));
    }
}
