//! The DVS's per-chunk pixel update: the vectorisable first pass over a span.
//!
//! A chunk is up to [`LANES`] consecutive pixels. For each, the (optionally low-passed) new
//! log intensity is computed and stored, and the chunk's [`Flags`] are reduced: which pixels
//! cross one of their thresholds (a lane mask: [`super`] runs its scalar event pass on those),
//! which must be visited at the next sample (a lane mask: the active list is trimmed with it)
//! and whether any pixel is still settling (then the chunk stays on the active list). The loop
//! is straight-line f32 arithmetic over fixed-size arrays with masks instead of branches, so
//! LLVM vectorises it for each instruction set it is compiled for ([`super::super::simd`]);
//! the low-pass variant is a const parameter, so each is its own loop.

use super::gain::{constant_gain, lowpass_gain};

/// Pixels per chunk: two AVX-512 vectors, four AVX2 ones. A call of the kernel is bound by
/// the latency of the low-pass gain's chain and by its fixed cost (constants, mask
/// reductions, the firing branch), so wider calls are cheaper per pixel: 32 lanes gave
/// +5–10 % real time in the `cameras` bench over 16 (8 was 20 % slower, 64 no better). A
/// span's last `len % 32` pixels go through the same kernel in one chunk of 16, then chunks
/// of [`TAIL_LANES`] and of one.
pub(super) const LANES: usize = 32;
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
    /// Where in the interval each pixel's change starts (fraction): the low-pass sees the new
    /// input for the rest of it ([`super::super::render::Frame::ramp_start`]).
    pub ramp_start: &'a [f32; N],
    pub l_mem: &'a mut [f32; N],
    pub l_ref: &'a [f32; N],
    pub c_on: &'a [f32; N],
    pub c_off: &'a [f32; N],
}

/// What [`update`] found in a chunk (bit `j` of a mask is pixel `j`).
#[derive(Debug, Clone, Copy)]
pub(super) struct Flags {
    /// Pixels that cross a threshold.
    pub fire: u32,
    /// Pixels that must be visited at the next sample even if their input stays: not equal
    /// to their input (not settled) or crossing.
    pub needs_visit: u32,
    /// Some pixel's low-pass has not settled.
    pub unsettled: bool,
}

/// Updates `l_mem` from `input`, saves the previous values in `old`; returns the chunk's
/// [`Flags`].
#[inline(always)]
pub(super) fn update<const MODE: u8, const N: usize>(
    lp: Lowpass,
    ch: Chunk<'_, N>,
    old: &mut [f32; N],
) -> Flags {
    const { assert!(N <= 32, "one bit per lane") };
    let mut fire = 0u32;
    let mut needs_visit = 0u32;
    let mut unsettled = 0u32;
    // The gains first, in a loop of their own: a long dependency chain per pixel, with
    // nothing else in the loop the lanes of several vectors overlap.
    // A pixel whose change starts at fraction `s` of the interval holds its state until
    // then (an approximation for one still settling) and follows the new input for the rest,
    // `(1 − s)·k`; `s` is 0 except where a silhouette swept the pixel, and then `k·1` is `k`.
    let mut alpha = [lp.alpha; N];
    if MODE == LP_INTENSITY {
        for (a, (&input, &s)) in alpha.iter_mut().zip(ch.input.iter().zip(ch.ramp_start)) {
            *a = lowpass_gain(input, lp.k * (1.0 - s));
        }
    } else if MODE == LP_CONST && ch.ramp_start.iter().any(|&s| s != 0.0) {
        for (a, &s) in alpha.iter_mut().zip(ch.ramp_start) {
            *a = if s == 0.0 { lp.alpha } else { constant_gain(lp.k * (1.0 - s)) };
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
        let cross = crosses(x - ch.l_ref[j], ch.c_on[j], ch.c_off[j]);
        fire |= (cross as u32) << j;
        needs_visit |= ((cross | (x != input)) as u32) << j;
    }
    Flags { fire, needs_visit, unsettled: unsettled != 0 }
}
