//! The event pass: the crossings of eq. (1) of one pixel in one sample interval, at times
//! interpolated within the part of the interval its input changed in, with the refractory
//! period applied.

use super::RawEvent;
use super::kernel::crosses;

/// What the event pass of one sample needs.
#[derive(Debug, Clone, Copy)]
pub(super) struct Interval {
    pub(super) t0_us: u64,
    pub(super) dt_us: u64,
    pub(super) refractory_us: i64,
    pub(super) width: u32,
    /// 1 / width, for the pixel's row without an integer division.
    pub(super) inv_width: f64,
    /// `dt_us` as f64 (for the interpolation).
    pub(super) dt_f64: f64,
    /// No low-pass: a pixel's input and state reach their new value at its ramp's end (with
    /// a low-pass, the state does so at the interval's end).
    pub(super) lp_off: bool,
}

/// Counters of one event pass (kept in registers, added to [`super::DvsStats`] at its end).
#[derive(Debug, Default)]
pub(super) struct EventCounts {
    pub(super) signal: u64,
    pub(super) suppressed: u64,
}

/// The state of one pixel that the event pass reads and moves.
pub(super) struct Pixel<'a> {
    /// The new (low-passed) log intensity.
    pub(super) l_mem: f32,
    pub(super) l_ref: &'a mut f32,
    pub(super) c_on: f32,
    pub(super) c_off: f32,
    pub(super) last_ev_us: &'a mut i64,
}

/// Most events one pixel gives in one sample interval.
const MAX_CROSSINGS: u32 = 10_000;

/// The event pass of pixel `g` (row-major; `x0` = its previous `l_mem`): emits the crossings
/// of eq. (1) at times interpolated between fractions `ramp = (start, end)` of the interval,
/// where its state moved from `x0` to its new value.
#[inline(always)]
pub(super) fn events(
    px: Pixel<'_>,
    g: u32,
    x0: f32,
    ramp: (f32, f32),
    iv: &Interval,
    counts: &mut EventCounts,
    out: &mut Vec<RawEvent>,
) {
    let x1 = px.l_mem;
    let diff = x1 - *px.l_ref;
    if !crosses(diff, px.c_on, px.c_off) {
        return;
    }
    // A pixel in its dead time until the interval's end was held back by [`chunk`] (every
    // crossing of the interval would be refused).
    debug_assert!((iv.t0_us + iv.dt_us) as i64 - *px.last_ev_us >= iv.refractory_us);
    // Selects rather than branches: ON and OFF pixels alternate unpredictably.
    let on = diff > 0.0;
    let c = if on { px.c_on } else { px.c_off };
    let step = if on { c } else { -c };
    let span = x1 - x0;
    // (g + ½)/w is at least ½/w away from an integer: the f64 product floors exactly.
    let y = ((g as f64 + 0.5) * iv.inv_width) as u32;
    let x = (g - y * iv.width) as u16;
    let mut l_ref = *px.l_ref;
    let mut last_us = *px.last_ev_us;
    let moved = span.abs() > 1e-12;
    let (ramp_start, ramp_len) = (ramp.0, ramp.1 - ramp.0);
    // Crossings while the input is still at or past the next level: the kernel's predicate,
    // so no crossing is left for the next sample and none is emitted past the input
    // (`⌊|ΔL|/C⌋` in f32, which this replaced, is one off for about one jump in 10⁶). At most
    // [`MAX_CROSSINGS`]: an infinite input would never stop.
    for _ in 0..MAX_CROSSINGS {
        let left = x1 - l_ref;
        let crossing = if on { left >= c } else { -left >= c };
        if !crossing {
            break;
        }
        let level = l_ref + step;
        let frac = if moved { ((level - x0) / span).clamp(0.0, 1.0) } else { 1.0 };
        // The whole interval (0, 1) leaves `frac` exactly as it is.
        let frac = ramp_start + frac * ramp_len;
        // frac·dt ≥ 0, so adding ½ and truncating rounds to the nearest µs (through i64,
        // the same value for these non-negative times and a single instruction on x86-64).
        let mut t = iv.t0_us + (frac as f64 * iv.dt_f64 + 0.5) as i64 as u64;
        if (t as i64) - last_us < iv.refractory_us {
            // In the dead time: the crossing is reported when it ends, if that is within
            // the interval (the state moves one way in an interval, so it is still past the
            // level then); otherwise it waits for the next sample.
            let ready_us = last_us + iv.refractory_us;
            if ready_us > (iv.t0_us + iv.dt_us) as i64 {
                counts.suppressed += 1;
                break;
            }
            t = ready_us as u64;
        }
        last_us = t as i64;
        l_ref = level;
        counts.signal += 1;
        out.push(RawEvent { t_us: t, x, y: y as u16, on });
    }
    *px.l_ref = l_ref;
    *px.last_ev_us = last_us;
}
