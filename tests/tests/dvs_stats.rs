//! End to end: `neuronav-sim dvs-stats` reads the DAVIS346 recording shipped in the `aedat`
//! crate, runs the emulator, prints the comparison table and writes it as JSON; damaged
//! recordings give a clear error or a reported warning, never a panic.

use std::path::Path;
use std::process::Output;
use std::time::Duration;

use neuronav_tests::{command, run_with_timeout};

fn dvs_stats(args: &[&str], json: Option<&Path>) -> Output {
    let mut cmd = command("neuronav-sim");
    cmd.arg("dvs-stats").args(args);
    if let Some(j) = json {
        cmd.arg("--json").arg(j);
    }
    cmd.current_dir(env!("CARGO_MANIFEST_DIR"));
    run_with_timeout(cmd, Duration::from_secs(120))
}

fn text(out: &Output) -> (String, String) {
    (String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn dvs_stats_compares_the_recording_with_the_emulator() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("stats.json");
    let out = dvs_stats(&["--duration-s", "0.2"], Some(&json));
    let (stdout, stderr) = text(&out);
    assert!(out.status.success(), "dvs-stats failed:\n{stdout}\n{stderr}");
    for row in [
        "event rate (ev/s)",
        "ON fraction",
        "stream zero-interval fraction",
        "  Poisson at the same rate",
        "per-pixel inter-event min (us)",
        "events per active pixel",
        "packets: 236 event, 59 frame, 236 IMU, 177 trigger",
        "bad packets: 0",
        "truncated: no",
    ] {
        assert!(stdout.contains(row), "table lacks {row:?}:\n{stdout}");
    }
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    // The recording's figures, as decoded and measured.
    let rec = &v["recording"];
    assert_eq!((rec["width"].as_u64(), rec["height"].as_u64()), (Some(346), Some(260)));
    assert_eq!((rec["events"].as_u64(), rec["active_pixels"].as_u64()), (Some(78_830), Some(7_772)));
    assert!((rec["on_fraction"].as_f64().unwrap() - 41_257.0 / 78_830.0).abs() < 1e-12);
    assert_eq!(rec["pixel_iei"]["min_us"].as_f64(), Some(974.0));
    assert!((rec["stream_iei_poisson"]["p50_us"].as_f64().unwrap() - 21.0).abs() < 1e-9);
    let file = &v["recording_file"];
    assert_eq!((file["bad_packets"].as_u64(), file["truncation"].is_null()), (Some(0), true));
    // The three emulated scenes, the last the distant gates seen by a still camera.
    let emulated = v["emulator"].as_array().unwrap();
    assert_eq!(emulated.len(), 3);
    for e in emulated {
        let (scene, stats) = (&e[0], &e[1]);
        assert_eq!(scene["duration_s"].as_f64(), Some(0.2));
        assert!(stats["rate_ev_s"].as_f64().unwrap() > 1_000.0, "{stats}");
        let on = stats["on_fraction"].as_f64().unwrap();
        assert!((0.3..0.7).contains(&on), "{on}");
        assert!(stats["stream_zero_fraction"].as_f64().is_some());
        assert!(stats["stream_iei_poisson"]["p99_us"].as_f64().unwrap() > 0.0);
        assert!(stats["pixel_iei"]["min_us"].as_f64().is_some());
    }
    let distant = &emulated[2][0];
    assert_eq!(
        (distant["layout"]["kind"].as_str(), distant["camera_speed_m_s"].as_f64()),
        (Some("distant_gates"), Some(0.0))
    );
    assert!(
        emulated[2][1]["active_fraction"].as_f64() < emulated[0][1]["active_fraction"].as_f64(),
        "the distant gates fire fewer pixels than the near one"
    );
}

/// The figures in the docs are what the command prints, row for row (the command is
/// deterministic: seeded scenes, a fixed recording). After a change to the emulator, rerun
/// `neuronav-sim dvs-stats` and paste its table into the docs.
#[test]
fn the_documented_comparison_is_what_the_command_prints() {
    let out = dvs_stats(&[], None);
    let (stdout, stderr) = text(&out);
    assert!(out.status.success(), "dvs-stats failed:\n{stdout}\n{stderr}");
    let table = |s: &str| -> Vec<String> {
        let from = s.find("statistic ").expect("a table");
        s[from..]
            .lines()
            .take_while(|l| !l.trim().is_empty() && !l.starts_with("```"))
            .map(str::to_owned)
            .collect()
    };
    let doc =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../simulator/docs/dvs-vs-davis346.md"))
            .unwrap();
    let (printed, documented) = (table(&stdout), table(&doc));
    assert!(printed.len() > 20, "{printed:?}");
    assert_eq!(documented, printed, "simulator/docs/dvs-vs-davis346.md is out of date");
}

#[test]
fn dvs_stats_reports_a_missing_file_clearly() {
    let out = dvs_stats(&["--aedat", "/nonexistent/rec.aedat4"], None);
    assert!(!out.status.success());
    let (_, stderr) = text(&out);
    assert!(stderr.contains("/nonexistent/rec.aedat4: opening the file: NotFound"), "{stderr}");
}

#[test]
fn dvs_stats_refuses_a_garbage_header_without_panicking() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("garbage.aedat4");
    let mut bytes = b"#!AER-DAT4.0\r\n".to_vec();
    bytes.extend_from_slice(&64u32.to_le_bytes());
    bytes.extend_from_slice(&[0xff; 64]);
    std::fs::write(&path, bytes).unwrap();
    let out = dvs_stats(&["--recording", path.to_str().unwrap()], None);
    let (_, stderr) = text(&out);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("header: not a valid IOHeader flatbuffer"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn dvs_stats_reads_a_truncated_recording_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("stats.json");
    assert!(dvs_stats(&["--duration-s", "0.05"], Some(&full)).status.success());
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&full).unwrap()).unwrap();
    let source = v["recording"]["source"].as_str().unwrap();
    let cut = dir.path().join("cut.aedat4");
    std::fs::write(&cut, &std::fs::read(source).unwrap()[..3_000_000]).unwrap();
    let out = dvs_stats(&["--aedat", cut.to_str().unwrap(), "--duration-s", "0.05"], None);
    let (stdout, stderr) = text(&out);
    assert!(out.status.success(), "{stdout}\n{stderr}");
    assert!(stdout.contains("WARNING: truncated: the file ends at byte 3000000"), "{stdout}");
}
