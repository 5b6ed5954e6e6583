//! Vehicle tests that fly: a small geometric velocity controller (test-only; the real one is
//! the autopilot's) drives the vehicle through manoeuvres and steady flight.

use nalgebra::{Matrix3, Matrix4, Vector4};

use super::*;

const DT: f64 = 1e-3;

/// Velocity → thrust vector → attitude → torque → per-rotor thrust → motor command.
struct VelocityController {
    af: Airframe,
    mix_inv: Matrix4<f64>,
    vel_int: Vector3<f64>,
}

impl VelocityController {
    fn new(af: &Airframe) -> Self {
        let pos = af.rotor_positions_frd();
        let c = af.rotor.moment_constant_m;
        // [T, τx, τy, τz] = M · [T1..T4]
        let mix = Matrix4::from_fn(|row, j| match row {
            0 => 1.0,
            1 => -pos[j].y,
            2 => pos[j].x,
            _ => ROTOR_YAW_SIGN[j] * c,
        });
        Self { af: af.clone(), mix_inv: mix.try_inverse().expect("mixer"), vel_int: Vector3::zeros() }
    }

    fn command(&mut self, s: &VehicleState, vel_sp_ned: Vector3<f64>) -> MotorCommand {
        let m = self.af.mass_kg();
        let err = vel_sp_ned - s.vel_ned;
        self.vel_int += err * DT;
        let accel_sp = err * 3.0 + self.vel_int * 1.5;
        // Thrust force wanted, NED (points up when hovering).
        let f_ned = (accel_sp - Vector3::new(0.0, 0.0, GRAVITY_M_S2)) * m;
        let z_b = -f_ned.normalize();
        let y_b = z_b.cross(&Vector3::x()).normalize();
        let x_b = y_b.cross(&z_b);
        let r_sp = Matrix3::from_columns(&[x_b, y_b, z_b]);
        let r = s.att_frd_to_ned.to_rotation_matrix().into_inner();
        let e_m = (r_sp.transpose() * r - r.transpose() * r_sp) * 0.5;
        let e_r = Vector3::new(e_m[(2, 1)], e_m[(0, 2)], e_m[(1, 0)]);
        let inertia = Vector3::from(self.af.body.inertia_kg_m2);
        let (wn, zeta) = (25.0, 0.9);
        let torque = (-e_r * wn * wn - s.omega_frd * 2.0 * zeta * wn).component_mul(&inertia);
        let collective = f_ned.dot(&-(r * Vector3::z())).max(0.0);
        let t = self.mix_inv * Vector4::new(collective, torque.x, torque.y, torque.z);
        MotorCommand(std::array::from_fn(|j| {
            self.af.command_for_rotor_speed(self.af.rotor_speed_for_thrust(t[j]))
        }))
    }
}

fn hovering(af: &Airframe, down_m: f64) -> Vehicle {
    let mut s = VehicleState::at_rest(Vector3::new(0.0, 0.0, down_m));
    s.rotor_speed_rad_s = [af.hover_rotor_speed_rad_s(); 4];
    s.on_ground = false;
    Vehicle::new(af.clone(), s)
}

/// Mean electrical power over the last 2 s of 8 s of steady flight north at `speed`.
fn cruise_power_w(af: &Airframe, speed: f64) -> f64 {
    let mut v = hovering(af, -20.0);
    let mut ctl = VelocityController::new(af);
    let sp = Vector3::new(speed, 0.0, 0.0);
    let mut e_start = 0.0;
    for k in 0..8000 {
        if k == 6000 {
            e_start = v.energy_j();
        }
        // Hold the height with a position loop on down.
        let sp_hold = sp + Vector3::new(0.0, 0.0, 1.0 * (-20.0 - v.state().pos_ned.z));
        let cmd = ctl.command(v.state(), sp_hold);
        v.step(&cmd, DT);
    }
    let s = v.state();
    assert!((s.vel_ned - sp).norm() < 0.05, "not steady at {speed} m/s: {:?}", s.vel_ned);
    assert!((s.pos_ned.z + 20.0).abs() < 0.05, "lost height: {}", s.pos_ned.z);
    let p = (v.energy_j() - e_start) / 2.0;
    eprintln!("cruise {speed} m/s: {p:.2} W electrical, tilt {:.1} deg", tilt_deg(s));
    p
}

fn tilt_deg(s: &VehicleState) -> f64 {
    s.att_frd_to_ned.transform_vector(&Vector3::z()).z.clamp(-1.0, 1.0).acos().to_degrees()
}

#[test]
fn faster_steady_flight_costs_more_power_because_of_drag() {
    let af = Airframe::bebop2();
    let speeds = [0.0, 3.0, 6.0, 9.0, 12.0];
    let p: Vec<f64> = speeds.iter().map(|&u| cruise_power_w(&af, u)).collect();
    // Translational lift makes moderate speed cheaper than hover; beyond the bucket the
    // drag work dominates and power rises with speed.
    assert!(p[1] < p[0], "no translational lift: {p:?}");
    assert!(p[2] < p[3] && p[3] < p[4], "power not rising at speed: {p:?}");
    assert!(p[4] > p[0], "12 m/s cheaper than hover: {p:?}");
    // Body drag at 12 m/s is 3.4 N, 41 W of drag work that the rotors must supply.
    assert!(p[4] > p[2] + 20.0, "12 m/s costs only {} W more than 6 m/s", p[4] - p[2]);
    // Without body drag, steady flight needs no tilt and only gains from translational lift.
    let mut no_drag = af.clone();
    no_drag.aero.linear_drag_n_s_m = [0.0; 3];
    no_drag.aero.quadratic_drag_n_s2_m2 = [0.0; 3];
    let q: Vec<f64> = [0.0, 6.0, 12.0].iter().map(|&u| cruise_power_w(&no_drag, u)).collect();
    assert!(q[2] < q[1] && q[1] < q[0], "drag-free power should fall with speed: {q:?}");
}

#[test]
fn energy_ledger_balances_over_a_manoeuvre() {
    let af = Airframe::bebop2();
    let mut v = hovering(&af, -5.0);
    let mut ctl = VelocityController::new(&af);
    let e_mech0 = v.mechanical_energy_j();
    let e_rot0 = v.rotor_kinetic_energy_j();
    // Climb at 1.5 m/s, dash north at 6 m/s, brake, descend at 1 m/s, hold.
    let legs = [
        (1000, Vector3::new(0.0, 0.0, -1.5)),
        (2500, Vector3::new(6.0, 0.0, 0.0)),
        (1500, Vector3::new(0.0, 0.0, 0.0)),
        (1500, Vector3::new(0.0, 0.0, 1.0)),
        (1000, Vector3::new(0.0, 0.0, 0.0)),
    ];
    for (steps, sp) in legs {
        for _ in 0..steps {
            let cmd = ctl.command(v.state(), sp);
            v.step(&cmd, DT);
        }
    }
    let l = *v.ledger();
    eprintln!("manoeuvre ledger: {l:#?}");
    let d_rot = v.rotor_kinetic_energy_j() - e_rot0;
    let d_mech = v.mechanical_energy_j() - e_mech0;
    assert!(v.state().pos_ned.x > 10.0, "did not fly the dash");
    // Electrical side, exact by construction of the discretisation.
    let motor_side = l.copper_loss_j + l.friction_loss_j + l.rotor_aero_j + l.numerical_j + d_rot;
    assert!(
        (l.electrical_j - motor_side).abs() < 1e-9 * l.electrical_j,
        "electrical {} J vs motor-side {motor_side} J",
        l.electrical_j
    );
    assert!(l.copper_loss_j > 0.0 && l.friction_loss_j > 0.0 && l.body_drag_j > 0.0);
    assert!(l.numerical_j < 1e-3 * l.electrical_j, "numerical loss {} J", l.numerical_j);
    let per_rotor: f64 = l.electrical_per_rotor_j.iter().sum();
    assert!((per_rotor - l.electrical_j).abs() < 1e-9 * l.electrical_j);
    // The air must receive at least the useful work: mechanical energy gained plus drag work.
    assert!(
        l.rotor_aero_j > d_mech + l.body_drag_j,
        "aero {} J < {d_mech} + {} J",
        l.rotor_aero_j,
        l.body_drag_j
    );
    // And the battery paid for all of it plus the losses.
    let useful_and_losses = d_mech + l.body_drag_j + l.copper_loss_j + l.friction_loss_j + d_rot;
    assert!(l.electrical_j > useful_and_losses);
    assert!((v.battery().delivered_j - l.electrical_j).abs() < 1e-9 * l.electrical_j);
}
