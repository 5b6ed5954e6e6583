//! `neuronav-sim dvs-stats`: the real DAVIS346 recording against the emulator, as a table
//! (and JSON on request).

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::PathBuf;

use anyhow::Context;
use serde::Serialize;

use super::aedat_file::{AedatEvents, AedatSummary};
use super::emulated::{Layout, SceneSpec, emulate};
use super::shipped_recording::shipped_recording;
use super::stats::{EventStats, StatsBuilder};
use crate::camera::SensorsConfig;

/// Arguments of `dvs-stats`.
#[derive(Debug, Clone, clap::Args)]
pub struct DvsStatsArgs {
    /// AEDAT4 recording (default: `test_data.aedat4` shipped in the `aedat` crate, found in
    /// Cargo's registry sources or with `cargo metadata`).
    #[arg(long, visible_alias = "recording", value_name = "PATH")]
    pub aedat: Option<PathBuf>,
    /// Emulated duration, s (default: the recording's duration, at most 10 s).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Sensor preset of the emulator: davis346, vga640, hd1280, with _clean or _realistic.
    #[arg(long, default_value = "davis346_realistic")]
    pub sensor: String,
    /// Camera speed sideways in the moving-camera scene (B2), m/s.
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
    /// The recording's packets, bad packets and truncation.
    pub recording_file: AedatSummary,
    /// One entry per emulated scene: B1 the near gate with the camera still, B2 the same with
    /// the camera moving sideways, B3 the distant gates with the camera still.
    pub emulator: Vec<(SceneSpec, EventStats)>,
}

/// Reads the recording's statistics.
pub fn recording_stats(path: &std::path::Path) -> anyhow::Result<(EventStats, AedatSummary)> {
    let file = AedatEvents::open(path)?;
    let (w, h) = file.resolution();
    let mut b = StatsBuilder::new(w, h);
    let summary = file.for_each_event(|t, x, y, on| b.push(t, i64::from(x), i64::from(y), on));
    Ok((b.finish(&path.display().to_string()), summary))
}

/// Runs the comparison.
pub fn compare(args: &DvsStatsArgs) -> anyhow::Result<Comparison> {
    let path = match &args.aedat {
        Some(p) => p.clone(),
        None => {
            let ws = std::env::current_dir()?;
            shipped_recording(&ws).map_err(anyhow::Error::msg).context("finding the default recording")?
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
    let distant = SceneSpec { layout: Layout::DISTANT_GATES, ..still };
    let emulator = [still, moving, distant]
        .into_iter()
        .map(|s| Ok((s, emulate(&s, &sensors).with_context(|| format!("emulating: {}", s.describe()))?)))
        .collect::<anyhow::Result<Vec<_>>>()?;
    Ok(Comparison { recording, recording_file: summary, emulator })
}

impl Comparison {
    /// The side-by-side table.
    pub fn table(&self) -> String {
        let r = &self.recording;
        let all: Vec<&EventStats> = std::iter::once(r).chain(self.emulator.iter().map(|(_, e)| e)).collect();
        let mut t = String::new();
        let f = &self.recording_file;
        let _ = writeln!(t, "A: {}", r.source);
        let _ = writeln!(
            t,
            "   packets: {} event, {} frame, {} IMU, {} trigger, {} of other event streams \
             ({}, {} bytes)",
            f.event_packets,
            f.frame_packets,
            f.imu_packets,
            f.trigger_packets,
            f.other_event_packets,
            f.compression,
            f.file_bytes
        );
        let _ = match &f.first_bad_packet {
            Some(why) => writeln!(t, "   WARNING: {} bad packets skipped; the first: {why}", f.bad_packets),
            None => writeln!(t, "   bad packets: 0"),
        };
        let _ = match &f.truncation {
            Some(tr) => writeln!(
                t,
                "   WARNING: truncated: the file ends at byte {} but its packets run to byte {}; \
                 events read up to byte {}",
                tr.file_bytes, tr.expected_end_byte, tr.complete_end_byte
            ),
            None => writeln!(t, "   truncated: no"),
        };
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
        row("stream zero-interval fraction", &|s| s.stream_zero_fraction, 3);
        row("  Poisson at the same rate", &|s| s.stream_iei_poisson.zero_fraction, 3);
        row("stream inter-event p10 (us)", &|s| s.stream_iei.p10_us, 0);
        row("  Poisson at the same rate", &|s| s.stream_iei_poisson.p10_us, 0);
        row("stream inter-event p50 (us)", &|s| s.stream_iei.p50_us, 0);
        row("  Poisson at the same rate", &|s| s.stream_iei_poisson.p50_us, 0);
        row("stream inter-event p90 (us)", &|s| s.stream_iei.p90_us, 0);
        row("  Poisson at the same rate", &|s| s.stream_iei_poisson.p90_us, 0);
        row("stream inter-event p99 (us)", &|s| s.stream_iei.p99_us, 0);
        row("  Poisson at the same rate", &|s| s.stream_iei_poisson.p99_us, 0);
        row("per-pixel inter-event min (us)", &|s| s.pixel_iei.min_us, 0);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dvs_stats::aedat_layout::Truncation;

    #[test]
    fn the_table_and_the_json_report_bad_packets_and_truncation() {
        let recording_file = AedatSummary {
            bad_packets: 2,
            first_bad_packet: Some("packet 7 at byte 900: I/O error".into()),
            truncation: Some(Truncation {
                file_bytes: 1000,
                expected_end_byte: 2000,
                complete_end_byte: 990,
            }),
            ..AedatSummary::default()
        };
        let c =
            Comparison { recording: StatsBuilder::new(4, 4).finish("rec"), recording_file, emulator: vec![] };
        let t = c.table();
        assert!(t.contains("WARNING: 2 bad packets skipped; the first: packet 7 at byte 900"), "{t}");
        assert!(
            t.contains("WARNING: truncated: the file ends at byte 1000 but its packets run to byte 2000")
        );
        let v = serde_json::to_value(&c).unwrap();
        assert_eq!(v["recording_file"]["bad_packets"], 2);
        assert_eq!(v["recording_file"]["truncation"]["complete_end_byte"], 990);
        let clean = Comparison { recording_file: AedatSummary::default(), ..c };
        assert!(clean.table().contains("   bad packets: 0\n   truncated: no\n"));
    }
}
