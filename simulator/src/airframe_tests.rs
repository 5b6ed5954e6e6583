use super::*;

#[test]
fn shipped_bebop2_parses_and_validates() {
    let af = Airframe::bebop2();
    assert_eq!(af.name, "bebop2");
    assert_eq!(af.body.mass_kg, 0.503);
    assert_eq!(af.rotor.max_speed_rad_s, 838.0);
    assert_eq!(af.body.inertia_kg_m2, [1.805e-3, 1.764e-3, 3.328e-3]);
    af.validate().unwrap();
    // K_E from 7994 rpm at 15 V.
    let k_e = af.back_emf_constant_v_s_rad();
    assert!((k_e - 15.0 / (7994.0 * 2.0 * std::f64::consts::PI / 60.0)).abs() < 1e-6);
}

#[test]
fn load_reads_the_shipped_file_and_reports_missing_files() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/airframes/bebop2.toml");
    assert_eq!(Airframe::load(path).unwrap(), Airframe::bebop2());
    let err = Airframe::load("/nonexistent/airframe.toml").unwrap_err();
    assert!(matches!(err, AirframeError::Io { .. }), "{err}");
    assert!(err.to_string().contains("/nonexistent/airframe.toml"));
}

#[test]
fn unknown_and_missing_fields_are_rejected() {
    let extra = BEBOP2_TOML.replace("mass_kg = 0.503", "mass_kg = 0.503\nmass_lb = 1.1");
    let err = Airframe::from_toml_str(&extra).unwrap_err();
    assert!(matches!(err, AirframeError::Parse(_)) && err.to_string().contains("mass_lb"), "{err}");
    let missing = BEBOP2_TOML.replace("mass_kg = 0.503", "");
    let err = Airframe::from_toml_str(&missing).unwrap_err();
    assert!(err.to_string().contains("mass_kg"), "{err}");
}

fn edited(from: &str, to: &str) -> Result<Airframe, AirframeError> {
    assert!(BEBOP2_TOML.contains(from), "test edits a line that is not there: {from}");
    Airframe::from_toml_str(&BEBOP2_TOML.replace(from, to))
}

#[test]
fn out_of_range_values_name_their_field() {
    let cases = [
        ("mass_kg = 0.503", "mass_kg = -0.5", "body.mass_kg"),
        ("resistance_ohm = 0.3", "resistance_ohm = nan", "motor.resistance_ohm"),
        ("initial_soc = 1.0", "initial_soc = 1.5", "battery.initial_soc"),
        ("cells_series = 5", "cells_series = 0", "battery.cells_series"),
        ("ocv_soc = [0.0, 0.05,", "ocv_soc = [0.0, 0.0,", "battery.ocv_soc"),
        ("3.95, 4.02", "3.95, 3.90", "battery.ocv_cell_v"),
        // NaN compares false with everything: it must fail the checks, not slip past them.
        ("ocv_soc = [0.0, 0.05,", "ocv_soc = [0.0, nan,", "battery.ocv_soc"),
        ("0.8, 0.9, 1.0]", "0.8, nan, 1.0]", "battery.ocv_soc"),
        ("3.95, 4.02", "3.95, nan", "battery.ocv_cell_v"),
        ("friction_coefficient = 0.5", "friction_coefficient = -1.0", "ground.friction_coefficient"),
        ("linear_drag_n_s_m = [0.10,", "linear_drag_n_s_m = [-0.10,", "aero.linear_drag_n_s_m"),
    ];
    for (from, to, field) in cases {
        match edited(from, to) {
            Err(AirframeError::Invalid { field: f, .. }) => assert_eq!(f, field),
            other => panic!("{to}: expected Invalid({field}), got {other:?}"),
        }
    }
}

#[test]
fn a_3s_pack_cannot_reach_max_speed_and_a_heavy_frame_cannot_hover() {
    // Bebop 2's own 3S pack with these motor constants: ~11.5 V for the 16.7 V needed.
    match edited("cells_series = 5", "cells_series = 3") {
        Err(AirframeError::MaxSpeedUnreachable { required_v, available_v }) => {
            assert!(required_v > 16.0 && required_v < 17.5, "{required_v}");
            assert!(available_v < 12.0, "{available_v}");
        }
        other => panic!("expected MaxSpeedUnreachable, got {other:?}"),
    }
    assert!(matches!(edited("mass_kg = 0.503", "mass_kg = 3.0"), Err(AirframeError::CannotHover { .. })));
}

#[test]
fn overlapping_rotor_discs_are_rejected() {
    let af = Airframe::bebop2();
    // Quad-X: neighbouring hubs are arm·√2 apart, so a disc may reach arm·sin 45°.
    let r_max = af.body.arm_length_m * std::f64::consts::FRAC_1_SQRT_2;
    assert!(af.rotor.radius_m <= r_max, "shipped discs overlap: r {} m > {r_max} m", af.rotor.radius_m);
    let mut touching = af.clone();
    touching.rotor.radius_m = r_max * (1.0 - 1e-12);
    touching.validate().unwrap();
    for radius_m in [r_max * 1.001, af.body.arm_length_m, f64::NAN] {
        let mut big = af.clone();
        big.rotor.radius_m = radius_m;
        match big.validate() {
            Err(AirframeError::Invalid { field: "rotor.radius_m", .. }) => {}
            other => panic!("radius {radius_m} m: expected Invalid(rotor.radius_m), got {other:?}"),
        }
    }
    // The arm that goes with the discs is checked the same way.
    let mut short = af.clone();
    short.body.arm_length_m = 0.09;
    match short.validate() {
        Err(AirframeError::Invalid { field: "rotor.radius_m", reason }) => {
            assert!(reason.contains("0.1273 m between hubs"), "{reason}");
        }
        other => panic!("arm 0.09 m: expected Invalid(rotor.radius_m), got {other:?}"),
    }
}

#[test]
fn mass_and_inertia_must_be_physical_and_plausible() {
    let inertia = "inertia_kg_m2 = [1.805e-3, 1.764e-3, 3.328e-3]";
    let cases = [
        ("mass_kg = 0.503", "mass_kg = 0.005", "body.mass_kg", "within"),
        ("mass_kg = 0.503", "mass_kg = 150.0", "body.mass_kg", "within"),
        // I_zz above I_xx + I_yy: no mass distribution has these principal moments.
        (
            inertia,
            "inertia_kg_m2 = [1.805e-3, 1.764e-3, 3.6e-3]",
            "body.inertia_kg_m2",
            "sum of the other two",
        ),
        (
            inertia,
            "inertia_kg_m2 = [3.6e-3, 1.764e-3, 1.805e-3]",
            "body.inertia_kg_m2",
            "sum of the other two",
        ),
        // The moments in g·m² (a thousand times too large) and a hundred times too small.
        (inertia, "inertia_kg_m2 = [1.805, 1.764, 3.328]", "body.inertia_kg_m2", "outside"),
        (inertia, "inertia_kg_m2 = [18.05e-6, 17.64e-6, 33.28e-6]", "body.inertia_kg_m2", "outside"),
    ];
    for (from, to, field, why) in cases {
        match edited(from, to) {
            Err(AirframeError::Invalid { field: f, reason }) => {
                assert_eq!(f, field, "{to}");
                assert!(reason.contains(why), "{to}: {reason}");
            }
            other => panic!("{to}: expected Invalid({field}), got {other:?}"),
        }
    }
    // A flat body (I_zz = I_xx + I_yy, up to rounding) is a rigid body.
    edited(inertia, "inertia_kg_m2 = [1.1e-3, 2.2e-3, 3.3e-3]").unwrap();
}

#[test]
fn a_current_limit_that_cannot_hold_max_speed_is_rejected() {
    // 5.59 A at 838 rad/s; the limit must be at least 1.5 times that.
    let i_max = Airframe::bebop2().steady_motor_current_a(838.0);
    assert!((i_max - 5.594).abs() < 0.01, "{i_max}");
    for limit in ["1.0", "5.0", "8.3"] {
        match edited("current_limit_a = 12.0", &format!("current_limit_a = {limit}")) {
            Err(AirframeError::Invalid { field, reason }) => {
                assert_eq!(field, "esc.current_limit_a");
                assert!(reason.contains("5.59 A"), "{reason}");
            }
            other => panic!("limit {limit} A: expected Invalid, got {other:?}"),
        }
    }
    edited("current_limit_a = 12.0", "current_limit_a = 8.4").unwrap();
}

#[test]
fn mixer_helpers_are_consistent() {
    let af = Airframe::bebop2();
    let w_hover = af.hover_rotor_speed_rad_s();
    // sqrt(0.503·9.80665 / 4 / 8.54858e-6) = 379.8 rad/s
    assert!((w_hover - 379.8).abs() < 0.1, "{w_hover}");
    assert!((4.0 * af.thrust_for_rotor_speed(w_hover) - af.weight_n()).abs() < 1e-12);
    assert!((af.hover_command() - w_hover / 838.0).abs() < 1e-15);
    for w in [0.0, 100.0, 379.8, 600.0, 838.0] {
        let back = af.rotor_speed_for_thrust(af.thrust_for_rotor_speed(w));
        assert!((back - w).abs() < 1e-9, "{w} -> {back}");
    }
    assert!((af.max_thrust_per_rotor_n() - 8.54858e-6 * 838.0 * 838.0).abs() < 1e-12);
    assert_eq!(af.rotor_speed_for_thrust(1e3), 838.0);
    assert_eq!(af.rotor_speed_for_thrust(-1.0), 0.0);
    assert_eq!(af.rotor_speed_for_thrust(f64::NAN), 0.0);
    assert_eq!(af.command_for_rotor_speed(f64::NAN), 0.0);
    assert_eq!(af.command_for_rotor_speed(2000.0), 1.0);
    // Quad-X geometry: rotor 1 front right, 2 rear left, 3 front left, 4 rear right.
    let p = af.rotor_positions_frd();
    assert!(p[0].x > 0.0 && p[0].y > 0.0 && p[1].x < 0.0 && p[1].y < 0.0);
    assert!(p[2].x > 0.0 && p[2].y < 0.0 && p[3].x < 0.0 && p[3].y > 0.0);
    assert!(p.iter().all(|r| (r.norm() - 0.124).abs() < 1e-12));
    // Motor steady state: e = R·i + K_E·ω.
    let (e, i) = (af.steady_motor_voltage_v(w_hover), af.steady_motor_current_a(w_hover));
    assert!((e - (0.3 * i + af.back_emf_constant_v_s_rad() * w_hover)).abs() < 1e-12);
    // OCV curve ends and interpolation.
    assert!((af.battery_ocv_v(1.0) - 21.0).abs() < 1e-12);
    assert!((af.battery_ocv_v(0.0) - 16.35).abs() < 1e-12);
    assert!((af.battery_ocv_v(0.55) - 5.0 * 3.855).abs() < 1e-9);
    assert_eq!(af.battery_ocv_v(f64::NAN), af.battery_ocv_v(0.0));
}

#[test]
fn every_shipped_parameter_has_a_documented_unit_and_source() {
    let sources = ["[RotorS]", "[BebopS]", "[EV]", "[LiPo]", "[ISA]", "[assumed"];
    let lines: Vec<&str> = BEBOP2_TOML.lines().map(str::trim).collect();
    for (k, line) in lines.iter().enumerate() {
        let is_key = line.contains(" = ") && !line.starts_with('#');
        if !is_key || line.starts_with("name = ") {
            continue;
        }
        // The comment block directly above this key (or above its run of keys).
        let mut j = k;
        while j > 0 && lines[j - 1].contains(" = ") && !lines[j - 1].starts_with('#') {
            j -= 1;
        }
        let mut comment = String::new();
        while j > 0 && lines[j - 1].starts_with('#') {
            comment.insert_str(0, lines[j - 1]);
            j -= 1;
        }
        assert!(sources.iter().any(|s| comment.contains(s)), "no source for `{line}`: {comment:?}");
        let key = line.split(" = ").next().unwrap_or_default();
        let unitless = ["cells_series", "initial_soc", "ocv_soc", "friction_coefficient"];
        let has_unit = key.ends_with("_kg")
            || ["_m", "_s", "_v", "_a", "_ohm", "_mah", "_kg_m2", "_kg_m3", "_rad", "_rad_s"]
                .iter()
                .any(|u| key.ends_with(u))
            || key.contains("_n_")
            || key.contains("_per_")
            || unitless.contains(&key);
        assert!(has_unit, "`{key}` carries no unit in its name");
    }
}
