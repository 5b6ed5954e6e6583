//! Scenario parsing, validation and randomisation.

use super::*;
use crate::world::{Direction, World};

fn shipped_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios")
}

fn shipped() -> Vec<(PathBuf, Scenario)> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(shipped_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    files
        .into_iter()
        .map(|p| {
            let s = Scenario::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            (p, s)
        })
        .collect()
}

#[test]
fn every_shipped_scenario_parses_validates_and_builds_a_world() {
    let all = shipped();
    let names: Vec<&str> = all.iter().map(|(_, s)| s.name.as_str()).collect();
    for want in ["default", "paper", "far", "offset_start"] {
        assert!(names.contains(&want), "missing shipped scenario {want}: {names:?}");
    }
    for (path, s) in &all {
        assert_eq!(path.file_stem().unwrap().to_str().unwrap(), s.name, "file name matches scenario name");
        World::new(&s.world_config()).unwrap();
        s.airframe().unwrap();
    }
}

#[test]
fn shipped_scenarios_say_what_their_names_promise() {
    let get = |n: &str| Scenario::load(shipped_dir().join(format!("{n}.toml"))).unwrap();
    let d = get("default");
    assert_eq!((d.gates[0].depth_m, d.gates[0].speed_m_s, d.gates[0].half_range_m), (4.0, 0.8, 2.0));
    assert_eq!(d.physics.dt_us(), 1000);
    assert_eq!(get("paper").gates[0].speed_m_s, 4.0);
    assert_eq!(get("far").gates[0].depth_m, 9.0);
    let o = get("offset_start");
    assert_eq!(o.start_pos_ned(), Vector3::new(0.0, 1.5, 0.0));
    assert!((o.start_altitude_m() - 2.3).abs() < 1e-12);
}

#[test]
fn defaults_fill_a_minimal_file() {
    let s = Scenario::from_toml_str("name = \"m\"\nseed = 7\n[[gates]]\ndepth_m = 5.0\n").unwrap();
    assert_eq!(s.physics.dt_s, 0.001);
    assert_eq!(s.vehicle, VehicleConfig::default());
    assert_eq!(s.gates[0], GateConfig::at_depth(5.0));
    assert_eq!(s.gates[0].direction, Direction::East);
    assert!(s.room.is_none() && s.walls.is_empty() && s.autopilot.is_empty() && s.sensors.is_none());
    assert_eq!(s.start_altitude_m(), 1.5);
}

#[test]
fn errors_name_the_field() {
    let cases = [
        ("name = \"x\"\nseed = 1\nbogus = 3\n", "bogus"),
        ("name = \"x\"\nseed = 1\n[[gates]]\ndepth_m = 4.0\nspeeed_m_s = 1.0\n", "speeed_m_s"),
        ("name = \"x\"\n", "seed"),
        ("name = \"x\"\nseed = 1\n[physics]\ndt_s = 0.0000015\n", "physics.dt_s"),
        ("name = \"x\"\nseed = 1\n[physics]\ndt_s = 0.5\n", "physics.dt_s"),
        ("name = \"x\"\nseed = 1\n[vehicle]\nstart_east_m = 2.5\n", "vehicle.start_east_m"),
        (
            "name = \"x\"\nseed = 1\n[vehicle]\nstart_altitude_offset_m = -1.2\n",
            "vehicle.start_altitude_offset_m",
        ),
        ("name = \"x\"\nseed = 1\n[vehicle]\nbounding_radius_m = 0\n", "vehicle.bounding_radius_m"),
        ("name = \"x\"\nseed = 1\n[[gates]]\ndepth_m = 4.0\nphase_m = -2.5\n", "gates[0].phase_m"),
        ("name = \"x\"\nseed = 1\n[[gates]]\ndepth_m = 4.0\ndirection = \"up\"\n", "direction"),
        (
            "name = \"x\"\nseed = 1\n[[gates]]\ndepth_m = 4.0\n[room]\nhalf_width_m = 2.0\n",
            "room.half_width_m",
        ),
        ("name = \"x\"\nseed = 1\n[scoring]\nrest_speed_m_s = -1.0\n", "scoring.rest_speed_m_s"),
        ("name = \"x\"\nseed = 1\n[autopilot]\nmpc_xy = 1.0\n", "autopilot.mpc_xy"),
        ("name = \"\"\nseed = 1\n", "name"),
        // The start sphere (0.2 m) touching the south room wall, or inside a box.
        ("name = \"x\"\nseed = 1\n[room]\nbehind_start_m = 0.1\n", "room.behind_start_m"),
        (
            "name = \"x\"\nseed = 1\n[[walls]]\nmin_ned = [-1.0, -1.0, -3.0]\nmax_ned = [1.0, 1.0, 0.0]\n",
            "walls[0]",
        ),
        // The deepest ring's 0.05 m tube buried in the north wall.
        (
            "name = \"x\"\nseed = 1\n[[gates]]\ndepth_m = 4.0\n[room]\nbeyond_last_gate_m = 0.01\n",
            "room.beyond_last_gate_m",
        ),
        // The tube clear of the north wall, but the 0.2 m sphere cannot reach the plane.
        (
            "name = \"x\"\nseed = 1\n[[gates]]\ndepth_m = 4.0\n[room]\nbeyond_last_gate_m = 0.06\n",
            "room.beyond_last_gate_m",
        ),
        // A bounce of 0.1 µm: millions of turns per step.
        (
            "name = \"x\"\nseed = 1\n[[gates]]\ndepth_m = 4.0\nspeed_m_s = 30.0\nhalf_range_m = 1e-7\n",
            "gates[0].half_range_m",
        ),
        // Two rings 0.3 m apart sweeping the same space: no room for the 0.4 m vehicle between.
        ("name = \"x\"\nseed = 1\n[[gates]]\ndepth_m = 4.0\n[[gates]]\ndepth_m = 4.3\n", "gates[1].depth_m"),
    ];
    for (text, field) in cases {
        let err = Scenario::from_toml_str(text).expect_err(text).to_string();
        assert!(err.contains(field), "error for {text:?} should name {field}: {err}");
    }
}

#[test]
fn a_start_just_clear_of_the_walls_is_accepted() {
    let text = "name = \"x\"\nseed = 1\n[room]\nbehind_start_m = 0.21\nbeyond_last_gate_m = 0.21\n";
    Scenario::from_toml_str(text).unwrap();
}

#[test]
fn load_reports_missing_files_and_resolves_airframe_paths() {
    let err = Scenario::load("/nonexistent/nope.toml").unwrap_err();
    assert!(matches!(err, ScenarioError::Io { .. }), "{err}");
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("frame.toml"), crate::airframe::BEBOP2_TOML).unwrap();
    let file = dir.path().join("s.toml");
    std::fs::write(&file, "name = \"s\"\nseed = 1\n[vehicle]\nairframe = \"frame.toml\"\n").unwrap();
    let s = Scenario::load(&file).unwrap();
    assert_eq!(s.airframe().unwrap(), Airframe::bebop2());
    std::fs::write(&file, "name = \"s\"\nseed = 1\n[vehicle]\nairframe = \"missing.toml\"\n").unwrap();
    let err = Scenario::load(&file).unwrap().airframe().unwrap_err().to_string();
    assert!(err.contains("missing.toml"), "{err}");
}

#[test]
fn sensors_section_is_typed_and_checked_at_load() {
    let base = "name = \"x\"\nseed = 1\n";
    let s = Scenario::from_toml_str(&format!("{base}[sensors.depth]\nrate_hz = 15.0\n")).unwrap();
    assert_eq!(s.sensors.as_ref().unwrap().depth.rate_hz, 15.0);
    // A misspelt key is a parse error that names it...
    let err = Scenario::from_toml_str(&format!("{base}[sensors.dvs]\nwidth = 346\n")).unwrap_err();
    assert!(err.to_string().contains("width"), "{err}");
    // ... and an out-of-range value is a validation error that names the field.
    let err = Scenario::from_toml_str(&format!("{base}[sensors.dvs]\nbatch_span_us = 0\n")).unwrap_err();
    assert!(err.to_string().contains("batch_span_us"), "{err}");
}

#[test]
fn toml_round_trip() {
    for (_, s) in shipped() {
        let text = s.to_toml_string().unwrap();
        let mut back = Scenario::from_toml_str(&text).unwrap();
        back.base_dir = s.base_dir.clone();
        assert_eq!(back, s);
    }
}

#[test]
fn randomized_variants_are_deterministic_in_range_and_valid() {
    let base = Scenario::load(shipped_dir().join("two_gates.toml")).unwrap();
    let ranges = RandomRanges::default();
    let a = base.randomized(11, &ranges).unwrap();
    assert_eq!(a, base.randomized(11, &ranges).unwrap());
    assert_ne!(a, base.randomized(12, &ranges).unwrap());
    assert_eq!((a.name.as_str(), a.seed), ("two_gates-11", 11));
    for seed in 0..200 {
        let s = base.randomized(seed, &ranges).unwrap();
        assert!(s.gates.windows(2).all(|w| w[0].depth_m <= w[1].depth_m));
        // The two rings sweep the same space: room for the 0.4 m vehicle between the tubes.
        assert!(s.gates[1].depth_m - s.gates[0].depth_m >= 0.5, "seed {seed}: {:?}", s.gates);
        for g in &s.gates {
            assert!((2.0..=9.0).contains(&g.depth_m) && (0.8..=4.0).contains(&g.speed_m_s));
            assert!(g.phase_m.abs() <= g.half_range_m);
        }
        assert!(s.vehicle.start_east_m.abs() <= 2.0);
    }
    let bad = RandomRanges { depth_m: [5.0, 3.0], ..ranges };
    assert!(base.randomized(1, &bad).unwrap_err().to_string().contains("ranges.depth_m"));
    // A range of one value gives that value; phases and directions can be left alone.
    let one = Scenario::load(shipped_dir().join("far.toml")).unwrap();
    let fixed = RandomRanges { depth_m: [6.0, 6.0], phase: false, direction: false, ..ranges };
    let f = one.randomized(3, &fixed).unwrap();
    assert_eq!(f.gates[0].depth_m, 6.0);
    assert_eq!((f.gates[0].direction, f.gates[0].phase_m), (Direction::West, 1.0));
    // Two rings sweeping the same space cannot share one depth.
    let err = base.randomized(3, &fixed).unwrap_err().to_string();
    assert!(err.contains("ranges.depth_m"), "{err}");
}

#[test]
fn a_start_or_climb_into_a_ring_is_refused() {
    // A gate 0.5 m ahead whose ring reaches the floor (centre 0.9 m, outer radius 0.9 m):
    // its box starts 0.45 m North, inside the 0.5 m sphere standing at the start.
    let gate = "[[gates]]\ndepth_m = 0.5\ncenter_height_m = 0.9\nspeed_m_s = 0.0\nhalf_range_m = 0.0\n";
    let text = |r: f64| format!("name = \"x\"\nseed = 1\n[vehicle]\nbounding_radius_m = {r}\n{gate}");
    let err = Scenario::from_toml_str(&text(0.5)).unwrap_err().to_string();
    assert!(err.contains("gates[0].depth_m") && err.contains("climbing"), "{err}");
    Scenario::from_toml_str(&text(0.44)).unwrap();
    // The same ring lifted clear of the floor is still in the way of the climb to its centre
    // height, which the flight starts from.
    let high = "[[gates]]\ndepth_m = 0.5\ncenter_height_m = 3.0\nspeed_m_s = 0.0\nhalf_range_m = 0.0\n";
    let text = format!("name = \"x\"\nseed = 1\n[vehicle]\nbounding_radius_m = 0.5\n{high}");
    let err = Scenario::from_toml_str(&text).unwrap_err().to_string();
    assert!(err.contains("gates[0].depth_m"), "{err}");
}

#[test]
fn two_gates_side_by_side_at_one_depth_are_refused() {
    // 1.81 m apart across, so the rings never touch, but a flight through one crosses the
    // other's plane outside its opening: the course cannot be passed.
    let gate = |phase: f64| format!("[[gates]]\ndepth_m = 4.0\nspeed_m_s = 0.0\nphase_m = {phase}\n");
    let text = format!("name = \"x\"\nseed = 1\n{}{}", gate(-0.905), gate(0.905));
    let err = Scenario::from_toml_str(&text).unwrap_err().to_string();
    assert!(err.contains("gates[1].depth_m") && err.contains("course"), "{err}");
}
