//! Pixel spans: how the renderer tells the DVS which pixels a render may have changed.
//!
//! A [`Span`] is a half-open range `[start, end)` of row-major pixel indices. A row's run of
//! pixels is one span; so is the whole image (`0..width·height`), because rows are contiguous
//! in memory. Work lists are slices of spans sorted by `start`, non-overlapping and
//! non-adjacent (a span ends strictly before the next begins): [`union_into`] keeps that
//! form. Spans let the consumers walk memory in order and let their inner loops vectorise,
//! which a list of scattered pixel indices does not.

/// Pixels `start..end` (row-major indices).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Span {
    pub start: u32,
    pub end: u32,
}

impl Span {
    pub fn new(start: u32, end: u32) -> Self {
        debug_assert!(start <= end, "span {start}..{end}");
        Span { start, end }
    }

    pub fn len(&self) -> usize {
        (self.end - self.start) as usize
    }

    pub fn is_empty(&self) -> bool {
        self.end <= self.start
    }

    pub fn range(&self) -> std::ops::Range<usize> {
        self.start as usize..self.end as usize
    }
}

/// Total number of pixels in `spans`.
pub fn pixel_count(spans: &[Span]) -> usize {
    spans.iter().map(Span::len).sum()
}

/// True if `spans` is sorted, non-overlapping, non-adjacent and has no empty span.
pub fn is_normalized(spans: &[Span]) -> bool {
    spans.iter().all(|s| !s.is_empty()) && spans.windows(2).all(|w| w[0].end < w[1].start)
}

/// Appends `a ∪ b` to `out` (cleared first). Both inputs must be sorted by `start`; they may
/// overlap themselves. The output is normalised ([`is_normalized`]).
pub fn union_into(a: &[Span], b: &[Span], out: &mut Vec<Span>) {
    out.clear();
    let (mut i, mut j) = (0, 0);
    loop {
        let next = match (a.get(i), b.get(j)) {
            (Some(x), Some(y)) if x.start <= y.start => {
                i += 1;
                *x
            }
            (Some(_), Some(y)) | (None, Some(y)) => {
                j += 1;
                *y
            }
            (Some(x), None) => {
                i += 1;
                *x
            }
            (None, None) => break,
        };
        push_merged(out, next);
    }
}

/// Pushes `s` onto a normalised, sorted `out` whose last span starts at or before `s`,
/// merging it with that span when they touch or overlap.
#[inline]
pub fn push_merged(out: &mut Vec<Span>, s: Span) {
    if s.is_empty() {
        return;
    }
    match out.last_mut() {
        Some(last) if s.start <= last.end => last.end = last.end.max(s.end),
        _ => out.push(s),
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    fn sorted_spans() -> impl Strategy<Value = Vec<Span>> {
        proptest::collection::vec((0u32..200, 0u32..20), 0..20).prop_map(|mut v| {
            v.sort();
            v.into_iter().map(|(s, l)| Span::new(s, s + l)).collect()
        })
    }

    fn covered(spans: &[Span]) -> Vec<bool> {
        let mut c = vec![false; 256];
        for s in spans {
            for i in s.range() {
                c[i] = true;
            }
        }
        c
    }

    proptest! {
        #[test]
        fn union_covers_exactly_both_inputs(a in sorted_spans(), b in sorted_spans()) {
            let mut out = Vec::new();
            union_into(&a, &b, &mut out);
            prop_assert!(is_normalized(&out), "{out:?}");
            let (ca, cb, co) = (covered(&a), covered(&b), covered(&out));
            for i in 0..256 {
                prop_assert_eq!(co[i], ca[i] || cb[i], "pixel {}", i);
            }
        }
    }

    #[test]
    fn adjacent_spans_merge_and_empty_ones_vanish() {
        let mut out = Vec::new();
        union_into(&[Span::new(0, 3), Span::new(5, 5)], &[Span::new(3, 4), Span::new(9, 12)], &mut out);
        assert_eq!(out, vec![Span::new(0, 4), Span::new(9, 12)]);
        assert_eq!(pixel_count(&out), 7);
        assert!(!is_normalized(&[Span::new(0, 3), Span::new(3, 4)]));
    }
}
