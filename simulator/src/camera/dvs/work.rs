//! The work lists' shapes: spans padded to whole vector chunks, and the active runs a span
//! leaves for the next sample.

use super::kernel::{Flags, TAIL_LANES};
use crate::camera::span::{self, Span};

/// Copies the normalised `spans` to `out` with each span lengthened to a whole number of
/// [`PAD_LANES`]-pixel chunks (merging it with the next when they then touch; the array's
/// last span is clipped at `n`). The pixels added are quiescent, so visiting them changes
/// nothing, and 8 vectorised lanes cost less than the scalar tail they replace.
pub(super) fn whole_chunks(spans: &[Span], n: u32, out: &mut Vec<Span>) {
    let lanes = PAD_LANES as u32;
    let rounded = |s: Span| Span::new(s.start, (s.start + s.len().div_ceil(PAD_LANES) as u32 * lanes).min(n));
    out.clear();
    for &s in spans {
        match out.last_mut() {
            Some(last) if s.start <= last.end => *last = rounded(Span::new(last.start, last.end.max(s.end))),
            _ => out.push(rounded(s)),
        }
    }
}

/// Spans are padded to a multiple of this many pixels.
const PAD_LANES: usize = TAIL_LANES;

/// Quiescent pixels between two active runs of a span below which the runs are kept as one
/// span (visiting a few quiescent pixels is cheaper than another span).
const ACTIVE_GAP: usize = 32;

/// The run of active chunks of a span being collected (span-relative pixels), appended to
/// the active list when a gap of more than [`ACTIVE_GAP`] quiescent pixels follows it,
/// trimmed to its first and last pixel that needs a visit (from the chunks' lane masks).
#[derive(Debug, Default)]
pub(super) struct ActiveRun {
    /// End of the run's last active chunk; `None`: no run yet.
    hi: Option<usize>,
    /// First and last + 1 pixel of the run that needs a visit (`first == usize::MAX`: none).
    first: usize,
    last: usize,
}

impl ActiveRun {
    /// Adds the `n`-pixel chunk at `base` with flags `f` (chunks come in pixel order).
    #[inline(always)]
    pub(super) fn add(&mut self, base: usize, n: usize, f: Flags, start: u32, active: &mut Vec<Span>) {
        if !f.unsettled {
            return;
        }
        match self.hi {
            Some(hi) if base - hi <= ACTIVE_GAP => {}
            _ => {
                self.flush(start, active);
                self.first = usize::MAX;
            }
        }
        self.hi = Some(base + n);
        if f.needs_visit != 0 {
            if self.first == usize::MAX {
                self.first = base + f.needs_visit.trailing_zeros() as usize;
            }
            self.last = base + (u32::BITS - f.needs_visit.leading_zeros()) as usize;
        }
    }

    /// Appends the run (if any pixel of it needs a visit) to `active`.
    #[inline(always)]
    pub(super) fn flush(&self, start: u32, active: &mut Vec<Span>) {
        if self.hi.is_some() && self.first != usize::MAX {
            span::push_merged(active, Span::new(start + self.first as u32, start + self.last as u32));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn whole_chunks_cover_the_spans_with_whole_chunks_and_stay_normalised() {
        let n = 100;
        let spans =
            [Span::new(0, 3), Span::new(10, 20), Span::new(40, 41), Span::new(60, 61), Span::new(90, 99)];
        let mut out = Vec::new();
        whole_chunks(&spans, n, &mut out);
        assert_eq!(PAD_LANES, 8);
        // 0..3 → 0..8; 10..20 → 10..26; 40..48; 60..68; 90..99 → clipped 90..100.
        let want =
            [Span::new(0, 8), Span::new(10, 26), Span::new(40, 48), Span::new(60, 68), Span::new(90, 100)];
        assert_eq!(out, want);
        let mut out2 = Vec::new();
        whole_chunks(&[Span::new(0, 3), Span::new(5, 9), Span::new(17, 18)], n, &mut out2);
        // 0..3 → 0..8 meets 5..9 → 0..9 → 0..16; 17..18 → 17..25 (not adjacent: 16 < 17).
        assert_eq!(out2, [Span::new(0, 16), Span::new(17, 25)]);
        assert!(span::is_normalized(&out));
        for s in &spans {
            assert!(out.iter().any(|o| o.start <= s.start && s.end <= o.end), "{s:?} covered");
        }
    }
}
