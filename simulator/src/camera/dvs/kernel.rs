//! The DVS's per-chunk pixel update: the vectorisable first pass over a span.
//!
//! A chunk is [`LANES`] consecutive pixels. For each, the (optionally low-passed) new log
//! intensity is computed and stored, and two flags are reduced over the chunk: does any pixel
//! cross one of its thresholds (a lane mask: [`super`] runs its scalar event pass on those) and
//! is any pixel still settling (then it stays on the active list). The loop is straight-line
//! f32 arithmetic over fixed-size arrays with masks instead of branches, so LLVM turns it
//! into AVX2 code (the build's target level; SSE2 also works); the low-pass variant is a const parameter, so each is its own loop.

use super::gain::lowpass_gain;

/// Pixels per chunk: two AVX2 vectors, short enough that a firing chunk's scalar pass stays
/// cheap, long enough that the per-chunk branch is amortised. A span's last `len % 16`
/// pixels go through the same kernel in chunks of [`TAIL_LANES`] and then of one.
pub(super) const LANES: usize = 16;
/// Pixels per chunk of a span's tail: one AVX2 vector (the unit spans are padded to).
pub(super) const TAIL_LANES: usize = 8;

/// Low-passed pixels closer than this to their input are settled and snap to it (ln units;
/// 1 % of the default threshold).
pub(super) const SETTLED: f32 = 2e-3;

/// No photoreceptor low-pass: the pixel follows its input.
pub(super) const LP_OFF: u8 = 0;
/// Low-pass with one gain for all pixels.
pub(super) const LP_CONST: u8 = 1;
/// Low-pass whose cutoff scales with the pixel's intensity.
pub(super) const LP_INTENSITY: u8 = 2;

/// The low-pass of one sample interval.
#[derive(Debug, Clone, Copy)]
pub(super) struct Lowpass {
    /// `dt/τ` at full intensity.
    pub k: f32,
    /// `1 − e^(−k)`: the gain of [`LP_CONST`].
    pub alpha: f32,
}

/// True if the move `diff = L − L_ref` reaches the pixel's ON or OFF threshold. The same
/// predicate as the event pass's (`|diff| ≥ C` with `C` chosen by the sign of `diff`,
/// thresholds > 0), so the two passes agree on every pixel, NaN included (never fires).
#[inline(always)]
pub(super) fn crosses(diff: f32, c_on: f32, c_off: f32) -> bool {
    (diff >= c_on) | (-diff >= c_off)
}

/// One chunk's view of the pixel arrays.
#[derive(Debug)]
pub(super) struct Chunk<'a, const N: usize> {
    pub input: &'a [f32; N],
    pub l_mem: &'a mut [f32; N],
    pub l_ref: &'a [f32; N],
    pub c_on: &'a [f32; N],
    pub c_off: &'a [f32; N],
}

/// Updates `l_mem` from `input`, saves the previous values in `old`; returns
/// `(bit j set if pixel j crosses a threshold, any pixel is still settling)`.
#[inline(always)]
pub(super) fn update<const MODE: u8, const N: usize>(
    lp: Lowpass,
    ch: Chunk<'_, N>,
    old: &mut [f32; N],
) -> (u32, bool) {
    const { assert!(N <= 32, "one bit per lane") };
    let mut fire = 0u32;
    let mut unsettled = 0u32;
    // The gains first, in a loop of their own: a long dependency chain per pixel, with
    // nothing else in the loop the lanes of several vectors overlap.
    let mut alpha = [lp.alpha; N];
    if MODE == LP_INTENSITY {
        for (a, &input) in alpha.iter_mut().zip(ch.input) {
            *a = lowpass_gain(input, lp.k);
        }
    }
    for j in 0..N {
        let input = ch.input[j];
        let x0 = ch.l_mem[j];
        old[j] = x0;
        let x = if MODE == LP_OFF {
            input
        } else {
            let alpha = alpha[j];
            let x = x0 + alpha * (input - x0);
            // NaN is never settled (as before: `near` is false).
            let near = (input - x).abs() < SETTLED;
            unsettled |= !near as u32;
            if near { input } else { x }
        };
        ch.l_mem[j] = x;
        fire |= (crosses(x - ch.l_ref[j], ch.c_on[j], ch.c_off[j]) as u32) << j;
    }
    (fire, unsettled != 0)
}
