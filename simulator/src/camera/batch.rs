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
//! Cost: a drain sorts all pending events at once, however many batches it completes: one
//! pass counts them per µs slot of the completed range (one more slot for the events not yet
//! due), one over the counters turns counts into first indices, one scatters every pending
//! event, converted, into a scratch buffer (the not-due ones land in its tail, in their
//! order); then the first batch is copied out of the scratch, later ones (several complete
//! at once when the samples are further apart than a batch) with their offsets made
//! batch-relative, and the tail goes back to the pending list. No pass writes more than once
//! per event and none branches on the data (the events come in pixel order, so "due or not"
//! is a coin flip a branch would mispredict). An event that stays pending is looked at once
//! per drain it survives (with the default sampling, once).
//!
//! Figures (`cargo bench -p neuronav-sim --bench dvs_core`, "batch" rows, the pushes included):
//! 4.1 ns per event at 346×260's load (2 ms samples of ~2900 events, 1 ms batches; 4.1–5.0 on
//! the shared 2-core VM), 4.3–4.9 ns at 1280×720's (2.2 ms samples of ~41 700 events), from
//! 7.3–7.6 ns for the previous drain (one pass that wrote every event twice, converted for a
//! due list and back down the pending list, then a scatter of the converted events and a
//! conversion of every batch after the first) and ~19 ns for the batch-by-batch drain before
//! that. In the `cameras` bench (davis346 hover, `perf`) the batcher is ~6 % of the profile,
//! from 7.7–10 %; RTF_cpu best of 3 went from 9.6× to 10.0×. What is left is the counting sort
//! itself: per event one counter increment in each of the counting and scatter passes, and the
//! copies. At 1280×720 hover the batcher is ~11 % of the profile, more than half of it the
//! scatter's stores into ~2200 slots. A two-digit radix sort (least significant digit first,
//! ~√2200 places per scatter, so that the stores stay in L1) was tried and dropped: the extra
//! pass cost more than the stores saved (7.0–10 ns per event at either load).

use neuronav_protocol::events::{Event, EventBatchHeader, Polarity};

use super::dvs::RawEvent;

/// Batches of `(header, events)` as handed to the publishers.
pub type EventBatches = Vec<(EventBatchHeader, Vec<Event>)>;

/// Most µs slots one sort covers; a longer drain (a long gap in the samples) is cut into
/// sorts of whole batches, which gives the same batches.
const MAX_SLOTS: u64 = 1 << 22;

/// Largest µs offset from a drain's start an event's `t_offset_us` holds exactly (larger ones
/// saturate).
const MAX_OFFSET_US: u64 = u32::MAX as u64;

/// The batcher's state.
#[derive(Debug, Clone)]
pub struct EventBatcher {
    width: u16,
    height: u16,
    span_us: u32,
    next_start_us: u64,
    seq: u32,
    pending: Vec<RawEvent>,
    /// Per µs slot of the drained range, plus one for the events not yet due: the count,
    /// then the first index in `sorted`, then (after the scatter) the end index.
    slot_ends: Vec<u32>,
    /// The pending events of a drain, converted (offsets from the drain's start) and sorted
    /// (scratch; only grows, so that the scatter needs no initialising pass).
    sorted: Vec<Event>,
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
            slot_ends: Vec::new(),
            sorted: Vec::new(),
            pool: Vec::new(),
        }
    }

    /// Starts the batches afresh at the one containing `t_us` (after a gap in the samples),
    /// dropping any pending event; `seq` goes on.
    pub fn restart_at(&mut self, t_us: u64) {
        let span_us = self.span_us as u64;
        self.next_start_us = t_us / span_us * span_us;
        self.pending.clear();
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
        let span_us = self.span_us as u64;
        let max_batches = (MAX_SLOTS / span_us).max(1);
        while self.next_start_us + span_us <= t_now_us {
            let n_batches = ((t_now_us - self.next_start_us) / span_us).min(max_batches);
            self.drain_batches(n_batches as usize, out);
        }
    }

    /// Appends the next `n_batches` batches to `out`.
    fn drain_batches(&mut self, n_batches: usize, out: &mut EventBatches) {
        let span_us = self.span_us as usize;
        let start_us = self.next_start_us;
        let n_slots = n_batches * span_us;
        let n_due = if self.pending.is_empty() { 0 } else { self.sort(start_us, n_slots) };
        // Batch `b`'s events are `sorted[first_of(b)..first_of(b + 1)]`.
        let slot_ends = &self.slot_ends;
        let first_of = |b: usize| match b {
            0 => 0,
            _ if b == n_batches || n_due == 0 => n_due,
            _ => slot_ends[b * span_us - 1] as usize,
        };
        for b in 0..n_batches {
            let base_us = (b * span_us) as u32;
            let mut events = self.pool.pop().unwrap_or_default();
            events.clear();
            let sorted = &self.sorted[first_of(b)..first_of(b + 1)];
            if b == 0 {
                events.extend_from_slice(sorted);
            } else {
                // Offsets made batch-relative.
                events.extend(sorted.iter().map(|e| Event { t_offset_us: e.t_offset_us - base_us, ..*e }));
            }
            let header = EventBatchHeader {
                width: self.width,
                height: self.height,
                seq: self.seq.wrapping_add(b as u32),
                t_start_us: start_us + base_us as u64,
                span_us: self.span_us,
            };
            out.push((header, events));
        }
        self.seq = self.seq.wrapping_add(n_batches as u32);
        self.next_start_us = start_us + n_slots as u64;
    }

    /// Sorts the pending events (stable counting sort on the µs offset from `start_us`) into
    /// `sorted`; returns how many are due (before `start_us + n_slots`), which come first.
    /// The others stay pending, in their order. Afterwards `slot_ends[s]` is the end in
    /// `sorted` of slot `s`'s events.
    fn sort(&mut self, start_us: u64, n_slots: usize) -> usize {
        self.slot_ends.clear();
        self.slot_ends.resize(n_slots + 1, 0);
        // Local slices: the loops then keep their bases and lengths in registers.
        let (slots, pending) = (&mut self.slot_ends[..=n_slots], &self.pending[..]);
        // Events before `start_us` cannot occur; they would go first. `slot` = not due.
        let slot = |off_us: u64| off_us.min(n_slots as u64) as usize;
        let mut max_off_us = 0u64;
        for e in pending {
            let off_us = e.t_us.saturating_sub(start_us);
            max_off_us |= off_us;
            slots[slot(off_us)] += 1;
        }
        let n_keep = slots[n_slots] as usize;
        // Exclusive prefix sums: first index of each slot.
        let mut acc = 0u32;
        for c in slots.iter_mut() {
            let here = *c;
            *c = acc;
            acc += here;
        }
        let len = pending.len();
        if self.sorted.len() < len {
            self.sorted.resize(len, Event { x: 0, y: 0, t_offset_us: 0, polarity: Polarity::Off });
        }
        let sorted = &mut self.sorted[..];
        for e in pending {
            let off_us = e.t_us.saturating_sub(start_us);
            let k = &mut slots[slot(off_us)];
            sorted[*k as usize] = Event {
                x: e.x,
                y: e.y,
                t_offset_us: off_us.min(MAX_OFFSET_US) as u32,
                polarity: if e.on { Polarity::On } else { Polarity::Off },
            };
            *k += 1;
        }
        let n_due = len - n_keep;
        if n_keep == 0 {
            self.pending.clear();
        } else if max_off_us <= MAX_OFFSET_US {
            // The tail's offsets are exact: convert it back.
            self.pending.clear();
            self.pending.extend(self.sorted[n_due..len].iter().map(|e| RawEvent {
                t_us: start_us + e.t_offset_us as u64,
                x: e.x,
                y: e.y,
                on: e.polarity == Polarity::On,
            }));
        } else {
            // Some event is 2^32 µs or more ahead (its offset saturated).
            let end_us = start_us + n_slots as u64;
            self.pending.retain(|e| e.t_us >= end_us);
        }
        n_due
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
        let got = absolute(&out);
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
    /// The events of `out`, in batch order, with absolute times.
    fn absolute(out: &EventBatches) -> Vec<RawEvent> {
        out.iter()
            .flat_map(|(h, ev)| {
                ev.iter().map(|e| RawEvent {
                    t_us: h.t_start_us + e.t_offset_us as u64,
                    x: e.x,
                    y: e.y,
                    on: e.polarity == Polarity::On,
                })
            })
            .collect()
    }

    #[test]
    fn events_far_ahead_stay_pending_exactly() {
        // 2^32 µs ahead does not fit an offset: the pending list is compacted instead.
        let mut b = EventBatcher::new(8, 8, 1000, 0);
        let far = RawEvent { t_us: (1 << 32) + 12_345, x: 7, y: 3, on: true };
        let near = |t_us, x| RawEvent { t_us, x, y: 0, on: false };
        b.pending_mut().extend([near(2500, 1), far, near(100, 2), near(3200, 3), near(2500, 4)]);
        let mut out = Vec::new();
        b.drain_complete(3000, &mut out);
        assert_eq!(out.len(), 3);
        let xs: Vec<u16> = absolute(&out).iter().map(|e| e.x).collect();
        assert_eq!(xs, vec![2, 1, 4]);
        assert_eq!(*b.pending_mut(), vec![far, near(3200, 3)], "in their order, times exact");
    }

    #[test]
    fn a_long_gap_is_drained_in_pieces_with_the_same_batches() {
        // 10 batches of 1 s in one drain: more slots than one sort covers.
        let span_us = 1_000_000u32;
        let mut b = EventBatcher::new(8, 8, span_us, 0);
        let raw: Vec<RawEvent> = (0..3000u64)
            .map(|k| RawEvent {
                t_us: k * 2_654_435_761 % 10_500_000,
                x: (k % 8) as u16,
                y: 0,
                on: k % 2 == 0,
            })
            .collect();
        b.pending_mut().extend(&raw);
        let mut out = Vec::new();
        b.drain_complete(10_000_000, &mut out);
        assert_eq!(out.len(), 10);
        for (k, (h, _)) in out.iter().enumerate() {
            assert_eq!((h.seq, h.t_start_us), (k as u32, k as u64 * span_us as u64));
        }
        let mut want = raw.clone();
        want.sort_by_key(|e| e.t_us);
        let got = absolute(&out);
        assert_eq!(got, want[..got.len()]);
        let rest: Vec<RawEvent> = raw.iter().copied().filter(|e| e.t_us >= 10_000_000).collect();
        assert_eq!(*b.pending_mut(), rest);
    }

    #[test]
    fn a_warmed_up_batcher_reuses_its_buffers() {
        // A steady stream (a sample of 2900 events every 2 ms, 1 ms batches): after a few
        // drains no buffer grows or moves, so the drains do not allocate.
        let mut b = EventBatcher::new(346, 260, 1000, 0);
        let mut out = Vec::new();
        let mut buffers = Vec::new();
        for k in 0..60u64 {
            let t0 = k * 2000 + 700;
            b.pending_mut().extend((0..2900u64).map(|j| RawEvent {
                t_us: t0 + 1 + j * 2_654_435_761 % 2000,
                x: (j % 346) as u16,
                y: (j / 346) as u16,
                on: j % 3 == 0,
            }));
            b.drain_complete(t0 + 2000, &mut out);
            let mut pool: Vec<_> = out.iter().map(|o| (o.1.as_ptr(), o.1.capacity())).collect();
            b.recycle(&mut out);
            pool.extend(b.pool.iter().map(|v| (v.as_ptr(), v.capacity())));
            pool.sort();
            let now = (b.pending.as_ptr(), b.slot_ends.as_ptr(), b.sorted.as_ptr(), out.as_ptr(), pool);
            if k == 10 {
                buffers.push(now);
            } else if k > 10 {
                assert!(buffers[0] == now, "drain {k} reallocated");
            }
        }
    }

    proptest::proptest! {
        /// Random spans, sample intervals (drains completing none, one or many batches) and
        /// event times (anywhere from the next batch's start to past the drain): the batches
        /// are the stable sort of the stream by time, cut at the batch ends; the events not
        /// yet due stay pending in their order.
        #[test]
        fn drains_equal_a_stable_sort_by_time(
            span_us in 1u32..3000,
            t0_us in 0u64..20_000,
            samples in proptest::collection::vec((1u64..6000, 0usize..80, proptest::prelude::any::<u64>()), 1..40),
        ) {
            let mut b = EventBatcher::new(64, 48, span_us, t0_us);
            let (mut out, mut got, mut all) = (Vec::new(), Vec::new(), Vec::new());
            let (mut t_now_us, mut seq) = (t0_us, 0u32);
            let mut t_start_us = b.next_start_us();
            for (dt_us, n, mut rng) in samples {
                t_now_us += dt_us;
                for _ in 0..n {
                    rng = rng.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
                    let r = rng >> 20;
                    let lo = b.next_start_us();
                    let e = RawEvent {
                        t_us: lo + r % (t_now_us + 2 * dt_us - lo),
                        x: (r % 64) as u16,
                        y: (r / 64 % 48) as u16,
                        on: r & 1 == 0,
                    };
                    all.push(e);
                    b.pending_mut().push(e);
                }
                b.drain_complete(t_now_us, &mut out);
                for (h, ev) in &out {
                    proptest::prop_assert_eq!((h.seq, h.t_start_us, h.span_us), (seq, t_start_us, span_us));
                    proptest::prop_assert_eq!((h.width, h.height), (64, 48));
                    proptest::prop_assert!(ev.iter().all(|e| e.t_offset_us < span_us));
                    seq += 1;
                    t_start_us += span_us as u64;
                }
                got.extend(absolute(&out));
                b.recycle(&mut out);
            }
            proptest::prop_assert!(b.next_start_us() + span_us as u64 > t_now_us);
            proptest::prop_assert_eq!(b.next_start_us(), t_start_us);
            let mut want = all.clone();
            want.sort_by_key(|e| e.t_us); // stable: ties in emission order
            proptest::prop_assert_eq!(&got[..], &want[..got.len()]);
            let rest: Vec<RawEvent> = all.iter().copied().filter(|e| e.t_us >= t_start_us).collect();
            proptest::prop_assert_eq!(&b.pending_mut()[..], &rest[..]);
        }
    }
}
