//! `neuronav-sim dvs-stats`: the real DAVIS346 recording against the emulator, as a table
//! (and JSON on request).

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::PathBuf;

use anyhow::Context;
use serde::Serialize;

use super::aedat_file::{AedatEvents, AedatSummary, shipped_recording};
use super::emulated::{SceneSpec, emulate};
use super::stats::{EventStats, StatsBuilder};
use crate::camera::SensorsConfig;

/// Arguments of `dvs-stats`.
#[derive(Debug, Clone, clap::Args)]
pub struct DvsStatsArgs {
    /// AEDAT4 recording (default: `test_data.aedat4` shipped in the `aedat` crate, found
    /// with `cargo metadata`).
    #[arg(long)]
    pub aedat: Option<PathBuf>,
    /// Emulated duration, s (default: the recording's duration, at most 10 s).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Sensor preset of the emulator: davis346, vga640, hd1280, with _clean or _realistic.
    #[arg(long, default_value = "davis346_realistic")]
    pub sensor: String,
    /// Camera speed sideways, m/s.
    #[arg(long, default_value_t = 1.0)]
    pub camera_speed_m_s: f64,
    /// Seed of the emulated scene and pixel model.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Also write the comparison as JSON to this file.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// Everything the command measured.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    pub recording: EventStats,
    pub recording_packets: (u64, u64),
    /// One entry per emulated scene: the camera still (only the gate moves), then the camera
    /// moving sideways past the textured wall.
    pub emulator: Vec<(SceneSpec, EventStats)>,
}

/// Reads the recording's statistics.
pub fn recording_stats(path: &std::path::Path) -> anyhow::Result<(EventStats, AedatSummary)> {
    let file = AedatEvents::open(path)?;
    let (w, h) = file.resolution();
    let mut b = StatsBuilder::new(w, h);
    let summary = file.for_each_event(|t, x, y, on| b.push(t, i64::from(x), i64::from(y), on))?;
    Ok((b.finish(&path.display().to_string()), summary))
}

/// Runs the comparison.
pub fn compare(args: &DvsStatsArgs) -> anyhow::Result<Comparison> {
    let path = match &args.aedat {
        Some(p) => p.clone(),
        None => {
            let ws = std::env::current_dir()?;
            shipped_recording(&ws)
                .map_err(anyhow::Error::msg)
                .context("finding the aedat crate's test_data.aedat4 (or pass --aedat FILE)")?
        }
    };
    let (recording, summary) =
        recording_stats(&path).with_context(|| format!("reading {}", path.display()))?;
    let sensors = SensorsConfig::preset(&args.sensor).with_context(|| {
        format!("unknown --sensor {:?} (davis346, vga640, hd1280 [_clean|_realistic])", args.sensor)
    })?;
    let duration_s = args.duration_s.unwrap_or(recording.duration_s.clamp(0.1, 10.0));
    let moving = SceneSpec {
        duration_s,
        camera_speed_m_s: args.camera_speed_m_s,
        seed: args.seed,
        ..SceneSpec::default()
    };
    let still = SceneSpec { camera_speed_m_s: 0.0, ..moving };
    let emulator = [still, moving]
        .into_iter()
        .map(|s| Ok((s, emulate(&s, &sensors)?)))
        .collect::<anyhow::Result<Vec<_>>>()?;
    Ok(Comparison { recording, recording_packets: (summary.event_packets, summary.other_packets), emulator })
}

impl Comparison {
    /// The side-by-side table.
    pub fn table(&self) -> String {
        let r = &self.recording;
        let all: Vec<&EventStats> = std::iter::once(r).chain(self.emulator.iter().map(|(_, e)| e)).collect();
        let mut t = String::new();
        let _ = writeln!(
            t,
            "A: {}\n   ({} event packets, {} other packets)",
            r.source, self.recording_packets.0, self.recording_packets.1
        );
        for (i, (_, e)) in self.emulator.iter().enumerate() {
            let _ = writeln!(t, "B{}: {}", i + 1, e.source);
        }
        let _ = write!(t, "\n{:<34} {:>14}", "statistic", "A (recording)");
        for i in 0..self.emulator.len() {
            let _ = write!(t, " {:>14}", format!("B{} (emulator)", i + 1));
        }
        t.push('\n');
        let _ = write!(t, "{:<34}", "sensor (px)");
        for s in &all {
            let _ = write!(t, " {:>14}", format!("{}x{}", s.width, s.height));
        }
        t.push('\n');
        let mut row = |name: &str, f: &dyn Fn(&EventStats) -> f64, prec: usize| {
            let _ = write!(t, "{name:<34}");
            for s in &all {
                let _ = write!(t, " {:>14.prec$}", f(s));
            }
            t.push('\n');
        };
        row("events", &|s| s.events as f64, 0);
        row("duration (s)", &|s| s.duration_s, 3);
        row("event rate (ev/s)", &|s| s.rate_ev_s, 0);
        row("ON fraction", &|s| s.on_fraction, 3);
        row("stream inter-event mean (us)", &|s| s.stream_iei.mean_us, 2);
        row("stream inter-event p10 (us)", &|s| s.stream_iei.p10_us, 0);
        row("stream inter-event p50 (us)", &|s| s.stream_iei.p50_us, 0);
        row("stream inter-event p90 (us)", &|s| s.stream_iei.p90_us, 0);
        row("stream inter-event p99 (us)", &|s| s.stream_iei.p99_us, 0);
        row("per-pixel inter-event mean (us)", &|s| s.pixel_iei.mean_us, 0);
        row("per-pixel inter-event p10 (us)", &|s| s.pixel_iei.p10_us, 0);
        row("per-pixel inter-event p50 (us)", &|s| s.pixel_iei.p50_us, 0);
        row("per-pixel inter-event p90 (us)", &|s| s.pixel_iei.p90_us, 0);
        row("per-pixel inter-event p99 (us)", &|s| s.pixel_iei.p99_us, 0);
        row("active pixels", &|s| s.active_pixels as f64, 0);
        row("active-pixel fraction", &|s| s.active_fraction, 3);
        row("events per active pixel", &|s| s.events_per_active_pixel, 1);
        row("rejected events", &|s| s.rejected as f64, 0);
        t
    }
}

/// The command: prints the table, writes JSON when asked.
pub fn run(args: &DvsStatsArgs) -> anyhow::Result<()> {
    let c = compare(args)?;
    let mut out = std::io::stdout().lock();
    out.write_all(c.table().as_bytes())?;
    if let Some(p) = &args.json {
        let text = serde_json::to_string_pretty(&c)?;
        std::fs::write(p, text + "\n").with_context(|| format!("writing {}", p.display()))?;
        writeln!(out, "\nwrote {}", p.display())?;
    }
    Ok(())
}
