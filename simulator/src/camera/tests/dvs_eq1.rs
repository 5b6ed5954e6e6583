//! The DVS emulator against eq. (1): polarity, pixels, interpolated times, counts ∝ ΔL/C.

use crate::camera::dvs::{DvsConfig, DvsEmulator, RawEvent};
use crate::camera::render::{Changed, Frame};
use crate::camera::span::{self, Span};

const W: u32 = 64;
const H: u32 = 4;

/// A vertical edge at `e` px (bright on the left) with exact pixel-area coverage.
fn edge_frame(e: f64, log_dark: f64, log_bright: f64) -> Frame {
    let (d, b) = (log_dark.exp(), log_bright.exp());
    let mut log_i = Vec::with_capacity((W * H) as usize);
    for _ in 0..H {
        for x in 0..W {
            let cov = (e - x as f64).clamp(0.0, 1.0);
            log_i.push((d + (b - d) * cov).ln() as f32);
        }
    }
    Frame::from_log(W, H, log_i)
}

/// Sweeps the edge from x = 8 at `v_px_s`, rendering every `step_us`, for `dur_us`.
fn sweep(cfg: DvsConfig, contrast: f64, v_px_s: f64, step_us: u64, dur_us: u64) -> Vec<RawEvent> {
    let mut dvs = DvsEmulator::new(cfg, W, H, 5);
    let mut out = Vec::new();
    let mut t = 0;
    while t <= dur_us {
        let e = 8.0 + v_px_s * t as f64 * 1e-6;
        dvs.process(t, &edge_frame(e, -2.0, -2.0 + contrast), Changed::All, &mut out);
        t += step_us;
    }
    out
}

#[test]
fn moving_edge_gives_on_events_at_the_crossed_pixels_at_interpolated_times() {
    let c = 0.2;
    let contrast = 1.1; // floor(1.1 / 0.2) = 5 crossings per pixel
    let v = 500.0; // px/s: half a pixel per 1 ms render step
    let events = sweep(DvsConfig::clean(), contrast, v, 1000, 40_000);
    assert!(events.iter().all(|e| e.on), "dark → bright is ON only");
    let (d, b) = ((-2.0f64).exp(), (-2.0 + contrast).exp());
    for x in 8..28u16 {
        let mut ts: Vec<u64> = events.iter().filter(|e| e.x == x && e.y == 1).map(|e| e.t_us).collect();
        ts.sort();
        assert_eq!(ts.len(), 5, "pixel {x}: {ts:?}");
        for (k, t) in ts.iter().enumerate() {
            // Exact crossing of L_dark + (k+1)·C under the true (sub-pixel) edge motion.
            let level = (-2.0 + (k as f64 + 1.0) * c).exp();
            let cov = (level - d) / (b - d);
            let t_true = ((x as f64 - 8.0 + cov) / v * 1e6) as i64;
            assert!((*t as i64 - t_true).abs() <= 150, "pixel {x} event {k}: {t} vs {t_true} µs");
        }
    }
    // Pixels the edge never reached stay silent.
    assert!(events.iter().all(|e| (8..29).contains(&e.x)));
}

#[test]
fn bright_to_dark_gives_off_events() {
    let events = sweep(DvsConfig::clean(), -1.1, 500.0, 1000, 20_000);
    assert!(!events.is_empty());
    assert!(events.iter().all(|e| !e.on));
}

#[test]
fn several_crossings_in_one_interval_are_spread_in_time() {
    // A 2 ms render step with a big jump: all 5 events of a pixel in one interval, at
    // distinct, increasing times.
    let mut dvs = DvsEmulator::new(DvsConfig::clean(), W, H, 1);
    let mut out = Vec::new();
    dvs.process(0, &Frame::from_log(W, H, vec![-2.0; (W * H) as usize]), Changed::All, &mut out);
    dvs.process(2000, &Frame::from_log(W, H, vec![-0.9; (W * H) as usize]), Changed::All, &mut out);
    let px: Vec<u64> = out.iter().filter(|e| e.x == 3 && e.y == 2).map(|e| e.t_us).collect();
    assert_eq!(px.len(), 5);
    let want: Vec<u64> = (1..=5).map(|k| (k as f64 * 0.2 / 1.1 * 2000.0).round() as u64).collect();
    for (g, w) in px.iter().zip(&want) {
        assert!(g.abs_diff(*w) <= 1, "{px:?} vs {want:?}");
    }
}

/// Jumps where `⌊|ΔL|/C⌋` in f32 is one more or one less than the number of steps of `C` the
/// reference can take with the input still at or past the next level (found by a search over
/// 2·10⁷ random jumps; about 1 in 10⁶ is such a case): `(L_ref, L, C)` as f32 bits.
const ROUNDING_JUMPS: [(u32, u32, u32); 8] = [
    (0xbffd50c9, 0xc07c0544, 0x3e489498),
    (0xbeffb95d, 0x3f42f319, 0x3e0f78cb),
    (0xbfd26bd3, 0xc04130c7, 0x3dd890ea),
    (0xc02b0546, 0xc085097b, 0x3e9815e6),
    (0xc0135b54, 0xc078a509, 0x3de783ea),
    (0xbf5826c9, 0xc0261d7a, 0x3e3352da),
    (0xc037a1e5, 0xc087c64c, 0x3e6a71de),
    (0xc014bf1e, 0xc08349a9, 0x3dd64428),
];

/// The steps of eq. (1) as a pixel takes them for a jump from `l_ref` to `l`: the reference
/// moves by ±`c` while the input is still at or past the next level.
fn steps_of_a_jump(l_ref: f32, l: f32, c: f32) -> usize {
    let on = l > l_ref;
    let (mut r, mut n) = (l_ref, 0);
    while if on { l - r >= c } else { r - l >= c } {
        r += if on { c } else { -c };
        n += 1;
    }
    n
}

/// Asserts that a clean pixel with thresholds `c` jumping from `l_ref` to `l` in one 2 ms
/// interval gives [`steps_of_a_jump`] events, in that interval, of the jump's polarity, at
/// increasing times, and none left over for the next interval at the same input.
fn assert_a_jump_gives_its_steps(l_ref: f32, l: f32, c: f32) {
    let want = steps_of_a_jump(l_ref, l, c);
    let cfg = DvsConfig { threshold_on: c as f64, threshold_off: c as f64, ..DvsConfig::clean() };
    let mut dvs = DvsEmulator::new(cfg, 1, 1, 1);
    let mut out = Vec::new();
    dvs.process(0, &Frame::from_log(1, 1, vec![l_ref]), Changed::All, &mut out);
    dvs.process(2000, &Frame::from_log(1, 1, vec![l]), Changed::All, &mut out);
    assert_eq!(out.len(), want, "L_ref {l_ref}, L {l}, C {c}: events in the jump's interval");
    assert!(out.iter().all(|e| e.on == (l > l_ref) && e.t_us <= 2000), "L_ref {l_ref}, L {l}, C {c}");
    assert!(out.windows(2).all(|w| w[0].t_us <= w[1].t_us), "L_ref {l_ref}, L {l}, C {c}: in time order");
    dvs.process(4000, &Frame::from_log(1, 1, vec![l]), Changed::All, &mut out);
    assert_eq!(out.len(), want, "L_ref {l_ref}, L {l}, C {c}: late events");
}

#[test]
fn a_jump_gives_every_crossing_in_its_interval_and_none_past_the_input() {
    for (l_ref, l, c) in
        ROUNDING_JUMPS.map(|(a, b, c)| (f32::from_bits(a), f32::from_bits(b), f32::from_bits(c)))
    {
        assert_ne!(steps_of_a_jump(l_ref, l, c), ((l - l_ref).abs() / c) as usize, "a rounding case");
        assert_a_jump_gives_its_steps(l_ref, l, c);
    }
}

proptest::proptest! {
    /// Any jump (log intensities −6 … 2, thresholds 0.01 … 0.5): the same.
    #[test]
    fn any_jump_gives_its_steps_in_its_interval(l_ref in -6.0f32..2.0, l in -6.0f32..2.0, c in 0.01f32..0.5) {
        assert_a_jump_gives_its_steps(l_ref, l, c);
    }
}

#[test]
fn counts_scale_with_contrast_and_speed_as_eq1_predicts() {
    let swept = |contrast: f64, v: f64, dur_us: u64| {
        let ev = sweep(DvsConfig::clean(), contrast, v, 500, dur_us);
        let crossed = (v * dur_us as f64 * 1e-6).floor() * H as f64;
        (ev.len() as f64, crossed)
    };
    for contrast in [0.5, 1.1, 2.1] {
        let (n, px) = swept(contrast, 500.0, 40_000);
        let per_px = n / px;
        let want = (contrast / 0.2f64).floor();
        assert!((per_px - want).abs() / want < 0.05, "ΔL {contrast}: {per_px} events/px vs {want}");
    }
    // Twice the speed → twice the pixels per second → twice the event rate.
    let (n1, _) = swept(1.1, 250.0, 80_000);
    let (n2, _) = swept(1.1, 500.0, 80_000);
    assert!((n2 / n1 - 2.0).abs() < 0.1, "{n1} → {n2}");
    // Threshold mismatch: the mean stays ≈ ΔL / C.
    let cfg = DvsConfig { threshold_sigma: 0.03, ..DvsConfig::clean() };
    let ev = sweep(cfg, 2.0, 500.0, 500, 40_000);
    let per_px = ev.len() as f64 / (20.0 * H as f64);
    assert!((per_px / 10.0 - 1.0).abs() < 0.12, "with mismatch: {per_px} events/px, ΔL/C = 10");
}

/// Threshold mismatch: `C_on` and `C_off` are drawn per pixel, independently, from
/// N(C, σ_C) clipped at [`THRESHOLD_MIN`], reproducibly from the seed; and every pixel fires
/// by its own thresholds.
#[test]
fn thresholds_are_drawn_per_pixel_and_each_pixel_fires_by_its_own() {
    use crate::camera::dvs::THRESHOLD_MIN;
    let (w, h) = (128u32, 128u32);
    let n = (w * h) as f64;
    let cfg = DvsConfig { threshold_sigma: 0.03, ..DvsConfig::clean() };
    let dvs = DvsEmulator::new(cfg, w, h, 21);
    let all = |d: &DvsEmulator| -> Vec<(f64, f64)> {
        (0..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .map(|(x, y)| d.thresholds(x, y))
            .map(|(a, b)| (a as f64, b as f64))
            .collect()
    };
    let c = all(&dvs);
    let mean = |f: &dyn Fn(&(f64, f64)) -> f64| c.iter().map(f).sum::<f64>() / n;
    let (m_on, m_off) = (mean(&|p| p.0), mean(&|p| p.1));
    let sd_on = mean(&|p| (p.0 - m_on).powi(2)).sqrt();
    let sd_off = mean(&|p| (p.1 - m_off).powi(2)).sqrt();
    let r = mean(&|p| (p.0 - m_on) * (p.1 - m_off)) / (sd_on * sd_off);
    // σ/√n = 2.3e-4 for the means; the sd's relative error is ~1/√(2n) = 0.6 %.
    assert!((m_on - 0.2).abs() < 1e-3 && (m_off - 0.2).abs() < 1e-3, "means {m_on}, {m_off}");
    assert!((sd_on / 0.03 - 1.0).abs() < 0.03 && (sd_off / 0.03 - 1.0).abs() < 0.03, "sd {sd_on}, {sd_off}");
    assert!(r.abs() < 0.03, "C_on and C_off drawn independently: r = {r}");
    assert_eq!(all(&DvsEmulator::new(cfg, w, h, 21)), c, "same seed, same thresholds");
    assert_ne!(all(&DvsEmulator::new(cfg, w, h, 22)), c, "another seed, other thresholds");
    // A wide spread is clipped, not reflected: P(N(0.2, 0.1) < 0.01) = 2.9 %.
    let wide = all(&DvsEmulator::new(DvsConfig { threshold_sigma: 0.1, ..cfg }, w, h, 3));
    let clipped = wide.iter().filter(|p| p.0 == THRESHOLD_MIN as f32 as f64).count() as f64 / n;
    assert!(wide.iter().all(|p| p.0 >= THRESHOLD_MIN as f32 as f64 && p.1 >= THRESHOLD_MIN as f32 as f64));
    assert!((clipped - 0.029).abs() < 0.006, "clipped fraction {clipped}");

    // One jump of ΔL = 1.3 everywhere (up on even columns, down on odd ones): each pixel
    // gives as many events as its own threshold fits, stepping its reference as eq. (1) does.
    let mut dvs = DvsEmulator::new(
        DvsConfig { threshold_sigma: 0.03, refractory_us: 0, ..DvsConfig::clean() },
        w,
        h,
        21,
    );
    let base = Frame::from_log(w, h, vec![-1.0; (w * h) as usize]);
    let jump = Frame::from_log(w, h, (0..w * h).map(|i| if i % 2 == 0 { 0.3 } else { -2.3 }).collect());
    let mut out = Vec::new();
    dvs.process(0, &base, Changed::All, &mut out);
    dvs.process(1000, &jump, Changed::All, &mut out);
    let mut got = vec![0u32; (w * h) as usize];
    for e in &out {
        assert_eq!(e.on, e.x % 2 == 0, "{e:?}");
        got[(e.y as u32 * w + e.x as u32) as usize] += 1;
    }
    for (i, &g) in got.iter().enumerate() {
        let (x, y) = (i as u32 % w, i as u32 / w);
        let (c_on, c_off) = dvs.thresholds(x, y);
        let (on, target) = (x % 2 == 0, jump.log_i[i]);
        let (step, c) = if on { (c_on, c_on) } else { (-c_off, c_off) };
        let (mut l_ref, mut want) = (-1.0f32, 0);
        while (if on { target - l_ref } else { l_ref - target }) >= c {
            l_ref += step;
            want += 1;
        }
        assert_eq!(g, want, "pixel ({x}, {y}), C = ({c_on}, {c_off})");
    }
}

#[test]
fn static_input_clean_is_silent_realistic_is_noise_at_the_configured_rate() {
    let frame = Frame::from_log(W, H, (0..W * H).map(|i| -2.0 + (i % 7) as f32 * 0.1).collect());
    let mut clean = DvsEmulator::new(DvsConfig::clean(), W, H, 1);
    let mut out = Vec::new();
    for k in 0..=2000 {
        clean.process(k * 500, &frame, Changed::All, &mut out);
    }
    assert!(out.is_empty(), "clean sensor, still scene: no events");
    // Realistic, with rates high enough to count: leak 1 Hz, shot 4 Hz (dark) per pixel.
    let cfg = DvsConfig { leak_rate_hz: 1.0, shot_noise_rate_hz: 4.0, ..DvsConfig::realistic() };
    let mut dvs = DvsEmulator::new(cfg, W, H, 9);
    out.clear();
    let dur_s = 20.0;
    for k in 0..=(dur_s as u64 * 1000) {
        dvs.process(k * 1000, &frame, Changed::Spans(&[]), &mut out);
    }
    let mean_bright: f64 = frame.log_i.iter().map(|l| (*l as f64).exp()).sum::<f64>() / (W * H) as f64;
    let want = (W * H) as f64 * dur_s * (1.0 + 4.0 * (1.0 - 0.25 * mean_bright));
    let got = out.len() as f64;
    assert!((got / want - 1.0).abs() < 0.05, "noise events {got} vs {want}");
    let on = out.iter().filter(|e| e.on).count() as f64;
    let want_on = (W * H) as f64 * dur_s * (1.0 + 2.0 * (1.0 - 0.25 * mean_bright));
    assert!((on / want_on - 1.0).abs() < 0.06, "leak is ON, shot is balanced: {on} vs {want_on}");
    let mut per_px = std::collections::HashMap::new();
    for w in out.windows(1) {
        *per_px.entry((w[0].x, w[0].y)).or_insert(0) += 1;
    }
    assert!(per_px.len() as u32 > W * H * 9 / 10, "noise spread over the array");
}

/// Shot noise is a quarter rarer in bright pixels than in dark ones (v2e's intensity
/// factor `1 − 0.25·I`), and balanced between ON and OFF.
#[test]
fn shot_noise_is_rarer_in_bright_pixels() {
    // Left half dark (I = e⁻⁴: factor 0.995), right half bright (I = 1: factor 0.75).
    let frame = Frame::from_log(W, H, (0..W * H).map(|i| if i % W < W / 2 { -4.0 } else { 0.0 }).collect());
    let cfg = DvsConfig { shot_noise_rate_hz: 40.0, refractory_us: 0, ..DvsConfig::clean() };
    let mut dvs = DvsEmulator::new(cfg, W, H, 17);
    let mut out = Vec::new();
    let dur_s = 20u64;
    for k in 0..=dur_s * 1000 {
        dvs.process(k * 1000, &frame, Changed::Spans(&[]), &mut out);
    }
    let half_px = (W * H / 2) as f64;
    let per_px_hz = |bright: bool| {
        out.iter().filter(|e| (e.x as u32 >= W / 2) == bright).count() as f64 / half_px / dur_s as f64
    };
    let (dark, bright) = (per_px_hz(false), per_px_hz(true));
    // 100 k and 77 k events: the ratio's relative sd is 0.5 %.
    let want_dark = 40.0 * (1.0 - 0.25 * (-4.0f64).exp());
    assert!((dark / want_dark - 1.0).abs() < 0.02, "dark pixels: {dark} Hz vs {want_dark}");
    assert!((bright / 30.0 - 1.0).abs() < 0.02, "bright pixels: {bright} Hz vs 30");
    let on = out.iter().filter(|e| e.on).count() as f64 / out.len() as f64;
    assert!((on - 0.5).abs() < 0.01, "ON fraction {on}");
}

/// Noise respects the refractory period around a pixel's signal events, before them as well
/// as after: no two events of a pixel closer than the dead time.
#[test]
fn noise_never_comes_within_the_dead_time_of_a_signal_event() {
    let cfg = DvsConfig { shot_noise_rate_hz: 200.0, refractory_us: 500, ..DvsConfig::clean() };
    let mut dvs = DvsEmulator::new(cfg, W, H, 4);
    // Every pixel swings between −0.7 and −1.1 (from −1.0; C = 0.2), changing every other
    // 1 ms interval: one crossing, at 3/4 of it, every 2 ms; the pixel is free for 1 ms of
    // every 2 between the signal events' dead times.
    let frame = |l: f32| Frame::from_log(W, H, vec![l; (W * H) as usize]);
    let (start, high, low) = (frame(-1.0), frame(-0.7), frame(-1.1));
    let mut out = Vec::new();
    for k in 0..=2000u64 {
        let f = match k {
            0 => &start,
            _ if matches!(k % 4, 1 | 2) => &high,
            _ => &low,
        };
        dvs.process(k * 1000, f, Changed::All, &mut out);
    }
    let s = dvs.stats();
    let noise_free = (W * H) as f64 * 2.0 * 200.0 * 0.5;
    assert_eq!(s.signal_events, 1000 * (W * H) as u64, "{s:?}");
    // Fewer than that: a noise event's own dead time takes some of the free time too.
    let fit = s.noise_events as f64 / noise_free;
    assert!((0.6..1.0).contains(&fit), "{s:?}: {fit} of the {noise_free} noise events in the free time");
    let mut per_px: std::collections::HashMap<(u16, u16), Vec<u64>> = Default::default();
    for e in &out {
        per_px.entry((e.x, e.y)).or_default().push(e.t_us);
    }
    for (px, mut t) in per_px {
        t.sort_unstable();
        let gap = t.windows(2).map(|w| w[1] - w[0]).min().unwrap();
        assert!(gap >= 500, "pixel {px:?}: two events {gap} µs apart");
    }
}

#[test]
fn refractory_period_limits_the_rate_of_a_pixel() {
    let cfg = DvsConfig { refractory_us: 500, ..DvsConfig::clean() };
    let mut dvs = DvsEmulator::new(cfg, W, H, 1);
    let mut out = Vec::new();
    // A ramp of 0.2 per 100 µs: 10 crossings per ms, at most 2 per ms get out.
    for k in 0..=100u64 {
        let l = -2.0 + 0.2 * k as f32 + 0.01;
        dvs.process(k * 100, &Frame::from_log(W, H, vec![l; (W * H) as usize]), Changed::All, &mut out);
    }
    let px: Vec<u64> = out.iter().filter(|e| e.x == 0 && e.y == 0).map(|e| e.t_us).collect();
    assert!(px.windows(2).all(|w| w[1] - w[0] >= 500), "{px:?}");
    assert!((18..=21).contains(&px.len()), "{} events in 10 ms", px.len());
    assert!(dvs.stats().refractory_suppressed > 0);
}

#[test]
fn lowpass_delays_and_smooths_a_step() {
    let cfg = DvsConfig { lowpass_cutoff_hz: 300.0, ..DvsConfig::clean() };
    let mut lp = DvsEmulator::new(cfg, W, H, 1);
    let mut out = Vec::new();
    lp.process(0, &Frame::from_log(W, H, vec![-2.0; (W * H) as usize]), Changed::All, &mut out);
    let bright = Frame::from_log(W, H, vec![-0.9; (W * H) as usize]);
    // Only the first sample after the step marks pixels changed; the filter keeps them active.
    lp.process(100, &bright, Changed::All, &mut out);
    for k in 2..=100u64 {
        lp.process(k * 100, &bright, Changed::Spans(&[]), &mut out);
    }
    let px: Vec<u64> = out.iter().filter(|e| e.x == 5 && e.y == 1).map(|e| e.t_us).collect();
    assert_eq!(px.len(), 5, "the whole step is reported eventually: {px:?}");
    // τ = 1/(2π·300) = 0.53 ms: the first crossing (20 % of the step) at ≈ τ·ln(1/0.8) ≈ 0.12 ms,
    // the last (100 %·(1 - 1/11)) at ≈ τ·ln(11) ≈ 1.3 ms.
    assert!(px[0] <= 200 && (1000..=1700).contains(&px[4]), "{px:?}");
}

/// A bright disc of radius 5 px at `(cx, cy)` on a textured dark background, `w`×`h`.
fn disc_frame(w: u32, h: u32, cx: f64, cy: f64) -> Frame {
    let log_i = (0..w * h)
        .map(|i| {
            let (x, y) = ((i % w) as f64 + 0.5, (i / w) as f64 + 0.5);
            let bg = -2.5 + 0.3 * ((i * 7 % 13) as f64 / 13.0);
            let r = ((x - cx).powi(2) + (y - cy).powi(2)).sqrt();
            // Soft edge over one pixel: partial coverage, so intensities cross thresholds at
            // all sorts of times.
            let cov = (5.5 - r).clamp(0.0, 1.0);
            (bg.exp() * (1.0 - cov) + 0.8 * cov).ln() as f32
        })
        .collect();
    Frame::from_log(w, h, log_i)
}

/// The row runs of pixels that differ between `a` and `b`, widened by `pad` px (clipped to
/// the row), as the renderer would report them.
fn changed_spans(a: &Frame, b: &Frame, pad: u32) -> Vec<Span> {
    let mut spans: Vec<Span> = Vec::new();
    for y in 0..a.height {
        for x in 0..a.width {
            let i = (y * a.width + x) as usize;
            if a.log_i[i] != b.log_i[i] {
                let row = y * a.width;
                let s = Span::new(row + x.saturating_sub(pad), row + (x + pad + 1).min(a.width));
                span::push_merged(&mut spans, s);
            }
        }
    }
    spans
}

#[test]
fn span_processing_gives_exactly_the_events_of_whole_array_processing() {
    let (w, h) = (80u32, 24u32);
    let presets = [
        ("realistic", DvsConfig { leak_rate_hz: 5.0, shot_noise_rate_hz: 5.0, ..DvsConfig::realistic() }),
        ("clean + refractory", DvsConfig { refractory_us: 700, ..DvsConfig::clean() }),
        ("constant low-pass", DvsConfig { lowpass_intensity_dependent: false, ..DvsConfig::realistic() }),
    ];
    for (name, cfg) in presets {
        for pad in [0, 3] {
            let mut all = DvsEmulator::new(cfg, w, h, 21);
            let mut spans = DvsEmulator::new(cfg, w, h, 21);
            let (mut ev_all, mut ev_spans) = (Vec::new(), Vec::new());
            let mut prev = disc_frame(w, h, 10.0, 12.0);
            all.process(0, &prev, Changed::All, &mut ev_all);
            spans.process(0, &prev, Changed::All, &mut ev_spans);
            let mut t = 0;
            for k in 1..=150u64 {
                // Irregular steps; the disc moves, pauses (frames equal: no spans at all)
                // and comes back, so low-passed and refractory pixels outlive their spans.
                t += 300 + (k * 37 % 500);
                let cx =
                    if (60..90).contains(&k) { 40.0 } else { 10.0 + 60.0 * ((k as f64 * 0.02).sin()).abs() };
                let frame = disc_frame(w, h, cx, 12.0 + 4.0 * (k as f64 * 0.05).cos());
                let changed = changed_spans(&prev, &frame, pad);
                all.process(t, &frame, Changed::All, &mut ev_all);
                spans.process(t, &frame, Changed::Spans(&changed), &mut ev_spans);
                prev = frame;
            }
            assert!(ev_all.len() > 1000, "{name}: {} events", ev_all.len());
            assert_eq!(ev_all, ev_spans, "{name}, pad {pad}: same events in the same order");
            let (sa, ss) = (all.stats(), spans.stats());
            assert_eq!(
                (sa.signal_events, sa.noise_events, sa.refractory_suppressed),
                (ss.signal_events, ss.noise_events, ss.refractory_suppressed),
                "{name}"
            );
            let ratio = ss.pixels_processed as f64 / sa.pixels_processed as f64;
            assert!(ratio < 0.5, "{name}: spans visit fewer pixels ({ratio:.2} of all)");
            for y in 0..h {
                for x in 0..w {
                    assert_eq!(all.low_passed(x, y), spans.low_passed(x, y), "{name}: pixel ({x}, {y})");
                }
            }
        }
    }
}

#[test]
fn active_spans_keep_a_low_passed_pixel_updated_until_it_settles() {
    let cfg = DvsConfig { lowpass_cutoff_hz: 300.0, lowpass_intensity_dependent: true, ..DvsConfig::clean() };
    let mut dvs = DvsEmulator::new(cfg, W, H, 1);
    let mut reference = DvsEmulator::new(cfg, W, H, 1);
    let mut out = Vec::new();
    let mut out_ref = Vec::new();
    let mut log_i = vec![-2.0f32; (W * H) as usize];
    let dark = Frame::from_log(W, H, log_i.clone());
    dvs.process(0, &dark, Changed::All, &mut out);
    reference.process(0, &dark, Changed::All, &mut out_ref);
    // One pixel, (37, 2), steps up; only the first sample after the step reports it.
    let px = (2 * W + 37) as usize;
    log_i[px] = -0.5;
    let step = Frame::from_log(W, H, log_i);
    dvs.process(500, &step, Changed::Spans(&[Span::new(px as u32, px as u32 + 1)]), &mut out);
    reference.process(500, &step, Changed::All, &mut out_ref);
    let mut settled_at = None;
    for k in 2..=400u64 {
        let active = dvs.active_spans().to_vec();
        assert!(span::is_normalized(&active));
        if settled_at.is_none() {
            assert!(active.iter().any(|s| s.range().contains(&px)), "sample {k}: pixel dropped: {active:?}");
            assert!(span::pixel_count(&active) <= 1, "only the pixel that changed is active: {active:?}");
        }
        dvs.process(k * 500, &step, Changed::Spans(&[]), &mut out);
        reference.process(k * 500, &step, Changed::All, &mut out_ref);
        assert_eq!(dvs.low_passed(37, 2), reference.low_passed(37, 2), "sample {k}");
        if settled_at.is_none() && dvs.low_passed(37, 2) == -0.5 {
            settled_at = Some(k);
        }
    }
    // At full intensity τ = 0.53 ms; e^-0.5 ≈ 0.61, so τ_eff ≈ 0.87 ms: 1.5 ln-units settle to
    // 2e-3 in ≈ 0.87·ln(750) ≈ 5.8 ms, about 12 samples.
    let k = settled_at.expect("the pixel settles");
    assert!((8..=30).contains(&k), "settled at sample {k}");
    assert!(dvs.active_spans().is_empty(), "nothing left to update: {:?}", dvs.active_spans());
    assert_eq!(out.len(), 7, "floor(1.5 / 0.2) crossings: {out:?}");
    assert_eq!(out, out_ref);
}

/// Eq. (1) with refractory period, pixel by pixel, written plainly (no low-pass, no noise):
/// the reference for [`refractory_pixels_match_a_plain_per_pixel_model_exactly`]. Returns
/// the events and the number of suppressed crossings.
fn plain_model(dvs: &DvsEmulator, frames: &[(u64, Frame)]) -> (Vec<RawEvent>, u64) {
    let refr = dvs.config().refractory_us as i64;
    let n = (W * H) as usize;
    let mut l_ref = frames[0].1.log_i.clone();
    let mut last = vec![i64::MIN / 2; n];
    let (mut out, mut suppressed) = (Vec::new(), 0);
    for w in frames.windows(2) {
        let ((t0, f0), (t1, f1)) = (&w[0], &w[1]);
        let dt = t1 - t0;
        for i in 0..n {
            let (x0, x1) = (f0.log_i[i], f1.log_i[i]);
            let (c_on, c_off) = dvs.thresholds(i as u32 % W, i as u32 / W);
            let diff = x1 - l_ref[i];
            if !(diff >= c_on || -diff >= c_off) {
                continue;
            }
            let (c, on) = if diff > 0.0 { (c_on, true) } else { (c_off, false) };
            let span = x1 - x0;
            // While the input is still at or past the next level.
            while if on { x1 - l_ref[i] >= c } else { l_ref[i] - x1 >= c } {
                let level = l_ref[i] + if on { c } else { -c };
                let frac = if span.abs() > 1e-12 { ((level - x0) / span).clamp(0.0, 1.0) } else { 1.0 };
                let mut t = t0 + (frac as f64 * dt as f64 + 0.5) as i64 as u64;
                if t as i64 - last[i] < refr {
                    // Reported when the dead time ends, if within the interval.
                    if last[i] + refr > *t1 as i64 {
                        suppressed += 1;
                        break;
                    }
                    t = (last[i] + refr) as u64;
                }
                last[i] = t as i64;
                l_ref[i] = level;
                out.push(RawEvent { t_us: t, x: (i as u32 % W) as u16, y: (i as u32 / W) as u16, on });
            }
        }
    }
    (out, suppressed)
}

#[test]
fn refractory_pixels_match_a_plain_per_pixel_model_exactly() {
    // Mismatched thresholds and a dead time of about one to three sample intervals, with
    // pixels moving at different rates in both directions: some crossings fall in the dead
    // time with the whole interval (held back before the event pass), some only partly.
    let cfg = DvsConfig { threshold_sigma: 0.03, refractory_us: 700, ..DvsConfig::clean() };
    let mut dvs = DvsEmulator::new(cfg, W, H, 9);
    let mut frames = Vec::new();
    let mut t = 0;
    for k in 0..120u64 {
        let log_i = (0..W * H)
            .map(|i| {
                let rate = 0.02 + 0.01 * (i % 29) as f32;
                let phase = (i % 7) as f32;
                -2.0 + (rate * k as f32 + phase).sin() * (0.3 + 0.05 * (i % 11) as f32)
            })
            .collect();
        frames.push((t, Frame::from_log(W, H, log_i)));
        t += 250 + 97 * (k % 5);
    }
    let mut out = Vec::new();
    for (t, f) in &frames {
        dvs.process(*t, f, Changed::All, &mut out);
    }
    let (want, suppressed) = plain_model(&dvs, &frames);
    assert!(want.len() > 2000 && suppressed > 1000, "{} events, {suppressed} suppressed", want.len());
    assert_eq!(out, want, "same events in the same order");
    assert_eq!(dvs.stats().refractory_suppressed, suppressed);
    assert_eq!(dvs.stats().signal_events, want.len() as u64);
}

/// A 300 ms run of the whole sensor suite at 346×260 with the realistic preset (room, gate
/// sliding at 4 m/s; hovering, then drifting forward): the hash of every event batch,
/// header and events, and the DVS counters. Pins the exact output of the optimised code. The
/// constants were recorded when noise events began to respect the dead time before a
/// pixel's signal events too (one noise event fewer), which changed the stream on purpose;
/// before, they had pinned it since the background cache's default tolerance went from 0.02
/// to 0.05 px (`bg_staleness`; 38 fewer events, the far rows of the forward drift
/// re-rendered less often), and since a
/// swept pixel's ramp began to be centred on its silhouette crossing
/// (`render::edge_timing`), since the silhouettes began to be timed within a sample and
/// refractory-held crossings to be reported when the dead time ends, and earlier through
/// the round-3 rewrite of the span and event passes.
#[test]
fn suite_event_stream_is_bit_identical_to_the_recorded_one() {
    let cfg = crate::camera::config::SensorsConfig::default();
    let mut hash = Fnv1a::default();
    let mut events = 0usize;
    let stats = super::room_flight(&cfg, 3, 300, 250, |out| {
        for (h, ev) in out.event_batches.iter() {
            hash.add(&h.seq.to_le_bytes());
            hash.add(&h.t_start_us.to_le_bytes());
            hash.add(&h.span_us.to_le_bytes());
            for e in ev {
                hash.add(&e.t_offset_us.to_le_bytes());
                hash.add(&e.x.to_le_bytes());
                hash.add(&e.y.to_le_bytes());
                hash.add(&[(e.polarity == neuronav_protocol::events::Polarity::On) as u8]);
            }
            events += ev.len();
        }
    });
    let s = stats.dvs;
    // Not the pixels visited: they depend on the renderer's changed spans and the work-list
    // padding, not only on what the DVS computes.
    let got = (hash.0, events, s.signal_events, s.noise_events, s.refractory_suppressed);
    assert_eq!(got, (17_070_961_694_715_110_266, 589_707, 590_722, 312, 12_829));
}

/// 64-bit FNV-1a: a hash fixed by its definition (std's `DefaultHasher` may change between
/// Rust releases, which would break a pinned value with no change to the code).
struct Fnv1a(u64);

impl Default for Fnv1a {
    fn default() -> Self {
        Fnv1a(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv1a {
    fn add(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
}

#[test]
fn fnv1a_gives_its_published_test_vectors() {
    let of = |s: &str| {
        let mut h = Fnv1a::default();
        h.add(s.as_bytes());
        h.0
    };
    assert_eq!(
        (of(""), of("a"), of("foobar")),
        (0xcbf2_9ce4_8422_2325, 0xaf63_dc4c_8601_ec8c, 0x8594_4171_f739_67e8)
    );
}

/// A frame of constant log intensity `l` whose pixels all change over fractions
/// `start..end` of the interval (as a swept silhouette's do).
fn ramped(l: f32, start: f32, end: f32) -> Frame {
    let mut f = Frame::from_log(W, H, vec![l; (W * H) as usize]);
    f.ramp_start.fill(start);
    f.ramp_end.fill(end);
    f
}

#[test]
fn a_pixel_changes_within_its_ramp_only() {
    // 1.1 ln up over 0.25..0.5 of a 4 ms interval: five ON events per pixel.
    let mut clean = DvsEmulator::new(DvsConfig::clean(), W, H, 1);
    let mut out = Vec::new();
    clean.process(0, &ramped(-2.0, 0.0, 1.0), Changed::All, &mut out);
    clean.process(4000, &ramped(-0.9, 0.25, 0.5), Changed::All, &mut out);
    assert_eq!(out.len(), 5 * (W * H) as usize);
    for e in &out {
        assert!(e.on && (1000..=2000).contains(&e.t_us), "{e:?}");
    }
    // Equally spaced levels, linear in the ramp: 1000 + 1000·(0.2·k/1.1), k = 1..5.
    let mut t: Vec<u64> = out.iter().filter(|e| (e.x, e.y) == (3, 1)).map(|e| e.t_us).collect();
    t.sort_unstable();
    assert_eq!(t, [1182, 1364, 1545, 1727, 1909]);

    // With a low-pass the state follows the new input from the ramp's start to the
    // interval's end: as if the interval had begun there.
    let lowpass = DvsConfig { lowpass_cutoff_hz: 300.0, ..DvsConfig::clean() };
    for (name, cfg) in [
        ("constant", lowpass),
        ("intensity-dependent", DvsConfig { lowpass_intensity_dependent: true, ..lowpass }),
    ] {
        let (mut ramp, mut late) = (DvsEmulator::new(cfg, W, H, 1), DvsEmulator::new(cfg, W, H, 1));
        let mut out = Vec::new();
        ramp.process(0, &ramped(-2.0, 0.0, 1.0), Changed::All, &mut out);
        ramp.process(4000, &ramped(-0.9, 0.75, 1.0), Changed::All, &mut out);
        assert!(out.iter().all(|e| e.t_us >= 3000), "{name}: events from the ramp's start on");
        late.process(3000, &ramped(-2.0, 0.0, 1.0), Changed::All, &mut Vec::new());
        late.process(4000, &ramped(-0.9, 0.0, 1.0), Changed::All, &mut Vec::new());
        let (a, b) = (ramp.low_passed(3, 1), late.low_passed(3, 1));
        assert!((a - b).abs() < 1e-6, "{name}: {a} vs {b}");
        assert!(a > -1.9 && a < -0.95, "{name}: still settling ({a})");
    }
}
