//! End to end: `neuronav-sim dvs-stats` reads the DAVIS346 recording shipped in the `aedat`
//! crate, runs the emulator, prints the comparison table and writes it as JSON.

use std::time::Duration;

use neuronav_tests::{command, run_with_timeout};

#[test]
fn dvs_stats_compares_the_recording_with_the_emulator() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("stats.json");
    let mut cmd = command("neuronav-sim");
    cmd.args(["dvs-stats", "--duration-s", "0.2", "--json"]).arg(&json);
    cmd.current_dir(env!("CARGO_MANIFEST_DIR"));
    let out = run_with_timeout(cmd, Duration::from_secs(120));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "dvs-stats failed:\n{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    for row in
        ["event rate (ev/s)", "ON fraction", "per-pixel inter-event p50 (us)", "events per active pixel"]
    {
        assert!(stdout.contains(row), "table lacks {row:?}:\n{stdout}");
    }
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let rec = &v["recording"];
    assert_eq!((rec["width"].as_u64(), rec["height"].as_u64()), (Some(346), Some(260)));
    assert!(rec["events"].as_u64().unwrap() > 50_000);
    assert!(rec["duration_s"].as_f64().unwrap() > 1.0);
    let emulated = v["emulator"].as_array().unwrap();
    assert_eq!(emulated.len(), 2);
    for e in emulated {
        let (scene, stats) = (&e[0], &e[1]);
        assert_eq!(scene["duration_s"].as_f64(), Some(0.2));
        assert!(stats["events"].as_u64().unwrap() > 0);
        let on = stats["on_fraction"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&on));
    }
}

#[test]
fn dvs_stats_reports_a_missing_file_clearly() {
    let mut cmd = command("neuronav-sim");
    cmd.args(["dvs-stats", "--aedat", "/nonexistent/rec.aedat4"]);
    let out = run_with_timeout(cmd, Duration::from_secs(30));
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("/nonexistent/rec.aedat4"), "{stderr}");
}
