//! Unit tests of the vehicle physics that need no controller.

use super::*;
use proptest::prelude::*;

const DT: f64 = 1e-3;

fn bebop() -> Airframe {
    Airframe::bebop2()
}

/// Level, still, at `down_m`, rotors at hover speed (ESCs holding it).
fn hovering(af: &Airframe, down_m: f64) -> VehicleState {
    let mut s = VehicleState::at_rest(Vector3::new(0.0, 0.0, down_m));
    s.rotor_speed_rad_s = [af.hover_rotor_speed_rad_s(); 4];
    s.on_ground = false;
    s
}

fn run(v: &mut Vehicle, cmd: [f64; 4], steps: usize) {
    for _ in 0..steps {
        v.step(&MotorCommand(cmd), DT);
    }
}

#[test]
fn rests_on_the_floor_with_rotors_off() {
    let mut v = Vehicle::new(bebop(), VehicleState::at_rest(Vector3::zeros()));
    run(&mut v, [0.0; 4], 5000);
    let s = v.state();
    assert!(s.on_ground);
    assert_eq!(s.pos_ned, Vector3::zeros());
    assert_eq!(s.vel_ned, Vector3::zeros());
    assert_eq!(s.omega_frd, Vector3::zeros());
    // The accelerometer reads −g along body z, as at rest.
    assert!((s.specific_force_frd - Vector3::new(0.0, 0.0, -GRAVITY_M_S2)).norm() < 1e-9);
    assert_eq!(v.energy_j(), 0.0);
}

#[test]
fn idle_rotors_below_weight_keep_it_on_the_floor() {
    let af = bebop();
    let idle = 0.8 * af.hover_command();
    let mut v = Vehicle::new(af, VehicleState::at_rest(Vector3::zeros()));
    run(&mut v, [idle; 4], 2000);
    assert!(v.state().on_ground);
    assert_eq!(v.state().pos_ned.z, 0.0);
    assert!(v.energy_j() > 0.0);
}

#[test]
fn a_drop_lands_without_tunnelling_or_bouncing_and_friction_stops_it() {
    let mut s = VehicleState::at_rest(Vector3::new(0.0, 0.0, -1.0));
    s.vel_ned = Vector3::new(3.0, 0.0, 0.0);
    s.on_ground = false;
    let mut v = Vehicle::new(bebop(), s);
    let mut touched = false;
    for _ in 0..3000 {
        v.step(&MotorCommand::default(), DT);
        assert!(v.state().pos_ned.z <= 0.0, "below the floor: {}", v.state().pos_ned.z);
        touched |= v.state().on_ground;
        if touched {
            assert!(v.state().on_ground, "bounced off the floor");
        }
    }
    let s = v.state();
    assert!(s.on_ground);
    assert_eq!(s.vel_ned, Vector3::zeros());
    // Fell ~0.45 s and slid to a stop: it moved north but not without bound.
    assert!(s.pos_ned.x > 1.0 && s.pos_ned.x < 3.0, "slid to {}", s.pos_ned.x);
    // The floor removed the fall's energy (m·g·h) and the horizontal kinetic energy.
    let expected = 0.503 * GRAVITY_M_S2 * 1.0 + 0.5 * 0.503 * 9.0;
    let lost = v.ledger().contact_loss_j + v.ledger().body_drag_j;
    assert!((lost - expected).abs() < 0.01 * expected, "lost {lost} J, expected {expected} J");
}

#[test]
fn hover_command_holds_altitude_at_plausible_power() {
    let af = bebop();
    let hover = af.hover_command();
    let weight = af.weight_n();
    let mut v = Vehicle::new(af.clone(), hovering(&af, -2.0));
    run(&mut v, [hover; 4], 3000);
    let thrust: f64 = v.rotors().iter().map(|r| r.thrust_n).sum();
    assert!((thrust - weight).abs() < 1e-6 * weight, "thrust {thrust} N vs weight {weight} N");
    let s = v.state();
    assert!((s.pos_ned.z + 2.0).abs() < 1e-3, "drifted to {}", s.pos_ned.z);
    assert!(s.vel_ned.norm() < 1e-3 && s.omega_frd.norm() < 1e-6);
    assert!(!s.on_ground);
    // Band: ideal momentum theory for 4.93 N on four 0.075 m rotors needs 26.3 W, so no
    // motor can hover it for less; Bebop 2 flies ~25 min on a 30 Wh pack, so it averages
    // under 72 W for everything. Hover motor power must lie between.
    let area_m2 = std::f64::consts::PI * af.rotor.radius_m.powi(2);
    let ideal_w = weight.powf(1.5) / (2.0 * af.aero.air_density_kg_m3 * 4.0 * area_m2).sqrt();
    assert!((ideal_w - 26.3).abs() < 0.1, "ideal {ideal_w} W");
    let power_w: f64 = v.rotors().iter().map(|r| r.power_w).sum();
    eprintln!("hover: {power_w:.2} W, rotors {:?}", v.rotors()[0]);
    assert!((ideal_w..72.0).contains(&power_w), "hover power {power_w} W");
    assert!((power_w - 4.0 * af.steady_motor_power_w(af.hover_rotor_speed_rad_s())).abs() < 1e-6);
    let e = v.energy_j();
    assert!((e - 3.0 * power_w).abs() < 1e-3 * e, "E {e} J over 3 s at {power_w} W");
}

#[test]
fn full_command_reaches_max_rotor_speed() {
    let af = bebop();
    let mut v = Vehicle::new(af.clone(), hovering(&af, -50.0));
    run(&mut v, [1.0; 4], 300);
    // Full thrust climbs at ~10 m/s by now, which takes more torque than hover-like loading;
    // the ESC's integrator still holds max speed within 1 %.
    assert!(v.state().vel_ned.z < -8.0, "climb {}", v.state().vel_ned.z);
    for w in v.state().rotor_speed_rad_s {
        assert!(w > 0.99 * 838.0 && w < 838.5, "rotor at {w} rad/s");
    }
    let bat = v.battery();
    assert!(bat.voltage_v < bat.ocv_v - 1.0, "no sag: {} V vs OCV {} V", bat.voltage_v, bat.ocv_v);
    assert!(bat.current_a > 15.0);
}

#[test]
fn an_empty_battery_sags_and_limits_the_top_rotor_speed() {
    let mut af = bebop();
    af.battery.initial_soc = 0.0; // OCV 16.35 V, below the 16.7 V that 838 rad/s needs
    let mut v = Vehicle::new(af.clone(), hovering(&af, -50.0));
    run(&mut v, [1.0; 4], 200);
    // The load/sag loop settles instead of chattering between drive and coast (the current
    // still drifts up as the climb speeds up).
    let mut prev = v.battery().current_a;
    for _ in 0..100 {
        v.step(&MotorCommand([1.0; 4]), DT);
        let i = v.battery().current_a;
        assert!(i > 10.0 && (i - prev).abs() < 0.005 * i, "pack current {prev} -> {i} A");
        prev = i;
    }
    let bat = *v.battery();
    assert!(bat.internal_loss_j < 0.15 * bat.delivered_j, "{bat:?}");
    assert!((bat.ocv_v - 16.35).abs() < 1e-9 && bat.voltage_v < bat.ocv_v - 1.0, "{bat:?}");
    for (w, r) in v.state().rotor_speed_rad_s.iter().zip(v.rotors()) {
        assert!(*w < 0.95 * 838.0 && *w > 0.8 * 838.0, "rotor at {w} rad/s");
        // Voltage-limited: the ESC applies the whole bus voltage.
        assert!((r.voltage_v - bat.voltage_v).abs() < 0.05, "{} V of {} V", r.voltage_v, bat.voltage_v);
    }
    assert_eq!(bat.remaining, 0.0);
}

/// Time for rotor 1 to cover 63.2 % of a step from `from` to `to` (commands), and the
/// normalised response at 2τ and 3τ and its maximum.
fn step_response(from: f64, to: f64) -> (f64, f64, f64, f64) {
    let af = bebop();
    let mut s = hovering(&af, -50.0);
    s.rotor_speed_rad_s = [from * 838.0; 4];
    let mut v = Vehicle::new(af, s);
    let (w0, w1) = (from * 838.0, to * 838.0);
    let trace: Vec<f64> = (0..200)
        .map(|_| {
            v.step(&MotorCommand([to, from, from, from]), DT);
            (v.state().rotor_speed_rad_s[0] - w0) / (w1 - w0)
        })
        .collect();
    let k = trace.iter().position(|&x| x >= 0.632).expect("reaches 63 %");
    let prev = if k == 0 { 0.0 } else { trace[k - 1] };
    let tau = DT * (k as f64 + (0.632 - prev) / (trace[k] - prev));
    let at = |t: f64| trace[((t / DT).round() as usize - 1).min(trace.len() - 1)];
    let max = trace.iter().cloned().fold(f64::MIN, f64::max);
    (tau, at(2.0 * tau), at(3.0 * tau), max)
}

#[test]
fn rotor_step_response_is_first_order_like_near_rotors_time_constants() {
    let up = step_response(0.45, 0.6);
    let down = step_response(0.6, 0.45);
    // An ideal first-order lag is at 0.865 after 2τ and 0.950 after 3τ.
    for (name, (tau, x2, x3, max), band) in [("up", up, (0.011, 0.018)), ("down", down, (0.022, 0.032))] {
        eprintln!(
            "rotor step {name}: tau {:.2} ms, {x2:.3} at 2tau, {x3:.3} at 3tau, max {max:.4}",
            tau * 1e3
        );
        assert!(tau > band.0 && tau < band.1, "{name}: τ = {tau} s");
        assert!((0.78..0.92).contains(&x2), "{name}: {x2} at 2τ");
        assert!((0.90..0.985).contains(&x3), "{name}: {x3} at 3τ");
        assert!(max < 1.02, "{name}: overshoot to {max}");
    }
}

#[test]
fn large_rotor_steps_are_current_limited_but_monotone_and_settle() {
    let af = bebop();
    for (from, to) in [(0.2, 1.0), (1.0, 0.2), (0.0, 0.6)] {
        let mut s = hovering(&af, -100.0);
        s.rotor_speed_rad_s = [from * 838.0; 4];
        let mut v = Vehicle::new(af.clone(), s);
        let (w0, w1) = (from * 838.0, to * 838.0);
        let mut prev = 0.0;
        let mut t63 = None;
        for k in 0..300 {
            v.step(&MotorCommand([to, from, from, from]), DT);
            let x = (v.state().rotor_speed_rad_s[0] - w0) / (w1 - w0);
            assert!(x >= prev - 1e-3 && x < 1.01, "{from}->{to}: not monotone at {k} ms: {x}");
            assert!(v.rotors()[0].current_a.abs() <= af.esc.current_limit_a + 1e-9);
            if t63.is_none() && x >= 0.632 {
                t63 = Some(k + 1);
            }
            prev = x;
        }
        assert!(prev > 0.99, "{from}->{to}: settled at {prev}");
        let t63 = t63.expect("reached 63 %");
        eprintln!("rotor step {from}->{to}: 63 % after {t63} ms");
        assert!((10..=45).contains(&t63), "{from}->{to}: 63 % after {t63} ms");
    }
}

#[test]
fn a_pure_torque_spins_the_right_axis_the_right_way() {
    let af = bebop();
    let c = body::BodyConstants::new(&af);
    for axis in 0..3 {
        let mut torque = Vector3::zeros();
        torque[axis] = 1e-3; // N·m
        let wrench = body::RotorWrench {
            force_frd: Vector3::new(0.0, 0.0, -af.weight_n()),
            torque_frd: torque,
            h_rotors_frd: Vector3::zeros(),
        };
        let mut s = VehicleState::at_rest(Vector3::new(0.0, 0.0, -10.0));
        for _ in 0..100 {
            body::rk4_step(&c, &wrench, &mut s, DT);
        }
        // ω = τ·t/I (rotational drag takes < 1 %), angle = ½·τ·t²/I.
        let inertia = af.body.inertia_kg_m2[axis];
        let w_expected = 1e-3 * 0.1 / inertia;
        assert!((s.omega_frd[axis] - w_expected).abs() < 0.01 * w_expected, "{:?}", s.omega_frd);
        let angle = s.att_frd_to_ned.scaled_axis();
        assert!((angle[axis] - 0.5 * w_expected * 0.1).abs() < 0.01 * angle[axis], "{angle:?}");
        for other in (0..3).filter(|&a| a != axis) {
            assert!(s.omega_frd[other].abs() < 1e-9 && angle[other].abs() < 1e-9);
        }
    }
    // Positive roll puts the right side down: body +y gains a NED down component.
    let mut s = VehicleState::at_rest(Vector3::zeros());
    s.omega_frd = Vector3::new(1.0, 0.0, 0.0);
    let free = body::RotorWrench {
        force_frd: Vector3::zeros(),
        torque_frd: Vector3::zeros(),
        h_rotors_frd: Vector3::zeros(),
    };
    body::rk4_step(&c, &free, &mut s, 0.1);
    assert!(s.att_frd_to_ned.transform_vector(&Vector3::y()).z > 0.09);
}

#[test]
fn differential_thrust_turns_the_right_axis_the_right_way() {
    let af = bebop();
    let h = af.hover_command();
    let (hi, lo) = (h * 1.05, h * 0.95);
    // [1 FR CCW, 2 RL CCW, 3 FL CW, 4 RR CW]
    let cases = [
        ([lo, hi, hi, lo], 0, 1.0),  // left rotors up: roll right (+x)
        ([lo, hi, lo, hi], 1, -1.0), // rear rotors up: pitch down (−y)
        ([hi, lo, hi, lo], 1, 1.0),  // front rotors up: pitch up (+y)
        ([hi, hi, lo, lo], 2, 1.0),  // CCW rotors faster: yaw right (+z)
        ([lo, lo, hi, hi], 2, -1.0), // CW rotors faster: yaw left (−z)
    ];
    for (k, (cmd, axis, sign)) in cases.into_iter().enumerate() {
        let mut v = Vehicle::new(af.clone(), hovering(&af, -20.0));
        run(&mut v, cmd, 100);
        let w = v.state().omega_frd;
        assert!(w[axis] * sign > 0.05, "case {k}: omega {w:?}");
        for other in (0..3).filter(|&a| a != axis) {
            assert!(w[other].abs() < 0.02 * w[axis].abs(), "case {k}: cross-coupling {w:?}");
        }
    }
}

#[test]
fn same_commands_give_bit_identical_states() {
    let af = bebop();
    let mut a = Vehicle::new(af.clone(), VehicleState::at_rest(Vector3::zeros()));
    let mut b = Vehicle::new(af, VehicleState::at_rest(Vector3::zeros()));
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    for _ in 0..5000 {
        let mut cmd = [0.0; 4];
        for c in &mut cmd {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            *c = 0.3 + 0.5 * (x >> 11) as f64 / (1u64 << 53) as f64;
        }
        a.step(&MotorCommand(cmd), DT);
        b.step(&MotorCommand(cmd), DT);
    }
    assert_eq!(a.state(), b.state());
    assert_eq!(a.energy_j().to_bits(), b.energy_j().to_bits());
    assert_eq!(a.battery(), b.battery());
    assert!(a.state().pos_ned.norm() > 0.1, "did not fly");
}

#[test]
fn bad_steps_are_rejected_and_counted() {
    let mut v = Vehicle::new(bebop(), VehicleState::at_rest(Vector3::zeros()));
    for dt in [0.0, -1e-3, f64::NAN, f64::INFINITY, 2.0] {
        v.step(&MotorCommand([1.0; 4]), dt);
    }
    assert_eq!(v.rejected_steps(), 5);
    assert_eq!(v.state(), &VehicleState::at_rest(Vector3::zeros()));
    // A long step is split internally and stays consistent with 1 ms steps.
    let mut a = Vehicle::new(bebop(), VehicleState::at_rest(Vector3::zeros()));
    let mut b = a.clone();
    a.step(&MotorCommand([0.6; 4]), 0.01);
    run(&mut b, [0.6; 4], 10);
    assert!((a.state().pos_ned - b.state().pos_ned).norm() < 1e-4);
    assert!((a.energy_j() - b.energy_j()).abs() < 0.02 * b.energy_j());
}

#[test]
fn a_vanishing_step_is_rejected_and_leaves_the_books_finite() {
    let af = bebop();
    let hover = MotorCommand([af.hover_command(); 4]);
    let mut v = Vehicle::new(af.clone(), hovering(&af, -5.0));
    v.step(&hover, 1e-320);
    assert_eq!((v.rejected_steps(), v.numerical_faults()), (1, 0));
    assert_eq!(v.state(), &hovering(&af, -5.0));
    assert_eq!(v.energy_j(), 0.0);
    // The shortest step accepted is an ordinary one.
    v.step(&hover, MIN_STEP_S);
    run(&mut v, hover.0, 100);
    assert_eq!((v.rejected_steps(), v.numerical_faults()), (1, 0));
    assert!(v.energy_j().is_finite() && v.energy_j() > 0.0, "{}", v.energy_j());
    assert!(v.battery().voltage_v.is_finite() && v.battery().delivered_j > 0.0, "{:?}", v.battery());
}

#[test]
fn a_step_that_goes_non_finite_is_undone_entirely() {
    // Drag at 1e200 m/s overflows: the step produces infinities in the state and the ledger.
    let af = bebop();
    let mut s = hovering(&af, -5.0);
    s.vel_ned = Vector3::new(1e200, 0.0, 0.0);
    let mut v = Vehicle::new(af.clone(), s);
    let (esc, battery) = (v.esc, v.battery);
    for _ in 0..3 {
        v.step(&MotorCommand([af.hover_command(); 4]), DT);
    }
    assert_eq!((v.numerical_faults(), v.rejected_steps()), (3, 0));
    assert_eq!(v.state(), &s);
    assert_eq!(v.ledger(), &EnergyLedger::default());
    assert_eq!((v.esc, v.battery, *v.rotors()), (esc, battery, [RotorReading::default(); 4]));
}

#[test]
fn battery_books_balance_and_reset_starts_a_new_flight() {
    let af = bebop();
    let mut v = Vehicle::new(af.clone(), VehicleState::at_rest(Vector3::zeros()));
    run(&mut v, [0.7; 4], 2000);
    let bat = *v.battery();
    // Lossless ESCs: the terminals deliver exactly what the motors draw.
    assert!((bat.delivered_j - v.energy_j()).abs() < 1e-9 * v.energy_j());
    assert!((bat.consumed_j - bat.delivered_j - bat.internal_loss_j).abs() < 1e-6);
    assert!(bat.internal_loss_j > 0.0);
    let used = bat.consumed_mah / af.battery.capacity_mah;
    assert!((1.0 - bat.remaining - used).abs() < 1e-12);
    v.reset_to(VehicleState::at_rest(Vector3::zeros()));
    assert_eq!(v.energy_j(), 0.0);
    assert_eq!(v.battery().consumed_mah, 0.0);
}

fn wild_command() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(0.0),
        Just(1.0),
        -1.0..2.0f64,
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    #[test]
    fn extreme_commands_never_fault_and_keep_the_books(
        cmds in prop::collection::vec((prop::array::uniform4(wild_command()), 1usize..400), 1..30)
    ) {
        let mut v = Vehicle::new(bebop(), VehicleState::at_rest(Vector3::zeros()));
        let mut last_energy = 0.0;
        for (cmd, hold) in cmds {
            for _ in 0..hold {
                v.step(&MotorCommand(cmd), DT);
                // A step that went non-finite would be undone and counted, not handed out:
                // the counters are what shows it.
                prop_assert_eq!((v.numerical_faults(), v.rejected_steps()), (0, 0));
                let s = v.state();
                prop_assert!(s.pos_ned.z <= 0.0);
                prop_assert!(s.rotor_speed_rad_s.iter().all(|&w| (0.0..1300.0).contains(&w)));
                let e = v.energy_j();
                prop_assert!(e.is_finite() && e >= last_energy, "energy {} J after {} J", e, last_energy);
                last_energy = e;
                let bat = v.battery();
                prop_assert!((0.0..=1.0).contains(&bat.remaining) && bat.current_a >= 0.0);
            }
        }
        // The motor side accounts for every joule drawn (the rotors started at rest).
        let l = v.ledger();
        let motor_side = l.copper_loss_j + l.friction_loss_j + l.rotor_aero_j + l.numerical_j
            + v.rotor_kinetic_energy_j();
        prop_assert!(
            (l.electrical_j - motor_side).abs() <= 1e-9 * l.electrical_j + 1e-12,
            "electrical {} J vs motor side {} J", l.electrical_j, motor_side
        );
    }
}
