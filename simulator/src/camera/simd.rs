//! Which vector instructions the cameras' hot loops run with.
//!
//! The ray caster's hit loop ([`super::render::ring_span`]), the background's row loop
//! ([`super::background`]), the DVS's span and event passes ([`super::dvs`]) and the depth
//! noise ([`super::depth`]) are plain Rust written so that LLVM vectorises them for whatever
//! instruction set it compiles them for. The portable build targets baseline x86-64 (SSE2);
//! these four loops are also
//! compiled for AVX2 and for AVX-512 (with the `multiversion` crate) and the best version the
//! CPU has is picked at run time, once. That gives a portable binary most of the speed of a
//! `-C target-cpu=native` build (`cargo bench -p neuronav-sim --bench cameras`, the dispatch
//! alone on an AVX-512 machine: about +20 % at 346×260 and 1.5× at 1280×720).
//!
//! The versions compute the same bits: Rust never contracts `a·b + c` into a fused
//! multiply-add unless asked to (nothing here asks) and never reassociates floating point,
//! so every version performs the same IEEE operations on each pixel, only more lanes at a
//! time. The output therefore does not depend on the machine; a test renders and emulates
//! the same scene with the dispatched and the baseline code and compares every bit.

#[cfg(test)]
thread_local! {
    static BASELINE: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// True if this thread must use the baseline (SSE2) versions: only ever in tests, to
/// compare them with the dispatched ones.
#[inline(always)]
pub(crate) fn baseline_only() -> bool {
    #[cfg(test)]
    {
        BASELINE.with(|b| b.get())
    }
    #[cfg(not(test))]
    {
        false
    }
}

/// Makes this thread use the baseline versions (`true`) or the dispatched ones.
#[cfg(test)]
pub(crate) fn set_baseline_only(on: bool) {
    BASELINE.with(|b| b.set(on));
}

/// Defines `fn $name(args) -> ret` that runs the `#[inline(always)]` function `$body` on the
/// same arguments, compiled for AVX-512, for AVX2 and for baseline x86-64, the best version
/// for this CPU chosen at run time (tests can force the baseline, see [`baseline_only`]).
/// Everything `$body` calls that should be vectorised must be `#[inline(always)]` too: a
/// function that is not inlined is compiled once, for the baseline.
macro_rules! dispatch {
    (
        $(#[$attr:meta])*
        $vis:vis fn $name:ident $(<$(const $g:ident: $gt:ty),+>)?
            ($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? => $body:ident
    ) => {
        $(#[$attr])*
        $vis fn $name $(<$(const $g: $gt),+>)? ($($arg: $ty),*) $(-> $ret)? {
            #[allow(clippy::too_many_arguments)]
            #[multiversion::multiversion(targets(
                "x86_64+avx512f+avx512bw+avx512dq+avx512vl",
                "x86_64+avx2"
            ))]
            fn vectorised $(<$(const $g: $gt),+>)? ($($arg: $ty),*) $(-> $ret)? {
                $body $(::<$($g),+>)? ($($arg),*)
            }
            if $crate::camera::simd::baseline_only() {
                $body $(::<$($g),+>)? ($($arg),*)
            } else {
                vectorised $(::<$($g),+>)? ($($arg),*)
            }
        }
    };
}
pub(crate) use dispatch;
