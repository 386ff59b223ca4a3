//! Physics tests: each would fail if an equation of thesis ch. 2 were wrong.

use super::*;
use crate::dynamics::BodyState;
use shared_types::samples::LAYOUT_VERSION;
use shared_types::{GRAVITY_MPS2, Scenario};

fn scenario(extra: &str) -> Scenario {
    Scenario::from_toml_str(
        &format!("name = \"t\"\nduration_s = 200.0\nseed = 3\n{extra}"),
        "test",
    )
    .unwrap()
}

fn free_plant(extra: &str, state: BodyState, rpm: [f64; 4]) -> Plant {
    let mut p = Plant::new(&scenario(extra));
    p.disable_ground();
    p.set_state(state, rpm);
    p
}

fn command(throttle: [u8; 4], mode: FlightMode) -> CommandSample {
    CommandSample {
        throttle,
        mode: mode as u8,
        layout_version: LAYOUT_VERSION,
        ..CommandSample::zeroed()
    }
}

#[test]
fn hover_rpm_holds_altitude_within_a_millimetre_for_ten_seconds() {
    let p0 = VehicleParams::default();
    let h = p0.hover_rpm();
    assert!((h - 10_330.0).abs() < 10.0, "hover rpm {h}");
    let mut p = free_plant("", BodyState::at_rest(), [h; 4]);
    for _ in 0..10_000 {
        p.step_with_rpm([h; 4]);
        assert!(
            p.state().pos.z.abs() < 1e-3,
            "z drifted to {}",
            p.state().pos.z
        );
    }
}

#[test]
fn with_motors_off_the_vehicle_falls_as_half_g_t_squared_until_the_ground() {
    let start = BodyState {
        pos: nalgebra::Vector3::new(0.0, 0.0, -20.0),
        ..BodyState::at_rest()
    };
    // In vacuum (no drag area): drag would slow the fall, which another test covers.
    let mut p = Plant::new(&scenario("[vehicle]\ndrag_area_m2 = 0.0\n"));
    p.set_state(start, [0.0; 4]);
    for k in 1..=1000 {
        p.step_with_rpm([0.0; 4]);
        let t = k as f64 * 1e-3;
        let want = -20.0 + 0.5 * GRAVITY_MPS2 * t * t;
        assert!(
            (p.state().pos.z - want).abs() < 1e-9,
            "t={t} z={} want {want}",
            p.state().pos.z
        );
    }
    for _ in 0..2000 {
        p.step_with_rpm([0.0; 4]);
    }
    assert_eq!(
        p.state().pos.z,
        0.0,
        "must rest on the ground, not sink through it"
    );
    assert!(p.on_ground());
    assert_eq!(p.truth().crashed, 1, "a 20 m drop is a crash");
}

#[test]
fn the_vehicle_rests_on_the_ground_before_take_off_and_reads_minus_g() {
    let mut p = Plant::new(&scenario(""));
    p.apply(&command([0; 4], FlightMode::Disarmed));
    for _ in 0..1000 {
        p.step();
    }
    assert_eq!(p.state().pos, nalgebra::Vector3::zeros());
    let f = p.specific_force();
    assert!(
        (f.z + GRAVITY_MPS2).abs() < 1e-12 && f.x.abs() < 1e-12,
        "at rest the IMU reads -g, got {f:?}"
    );
    // Idle throttle armed is far below the weight: still on the ground.
    p.apply(&command([5; 4], FlightMode::Takeoff));
    for _ in 0..500 {
        p.step();
    }
    assert!(p.on_ground() && p.state().pos.z == 0.0);
    // Full throttle lifts off.
    p.apply(&command([80; 4], FlightMode::Takeoff));
    for _ in 0..500 {
        p.step();
    }
    assert!(
        !p.on_ground() && p.state().pos.z < -0.1,
        "z = {}",
        p.state().pos.z
    );
}

#[test]
fn quaternion_norm_stays_one_over_a_two_minute_tumble() {
    let s = BodyState {
        omega: nalgebra::Vector3::new(3.0, -2.0, 1.5),
        ..BodyState::at_rest()
    };
    let rpm = [11_000.0, 9_000.0, 10_500.0, 9_800.0];
    let mut p = free_plant("", s, rpm);
    let mut worst: f64 = 0.0;
    for _ in 0..120_000 {
        p.step_with_rpm(rpm);
        worst = worst.max((p.state().quat_norm() - 1.0).abs());
    }
    assert!(worst < 1e-9, "quaternion norm error {worst}");
}

#[test]
fn a_torque_about_one_axis_gives_tau_over_i() {
    let par = VehicleParams::default();
    let h = par.hover_rpm();
    // Speed up the left motors (1, 4) and slow the right ones (2, 3) equally: pure roll torque
    // (yaw cancels because 1/4 and 2/3 have opposite spin).
    let d = 300.0;
    let rpm = [h + d, h - d, h - d, h + d];
    let tau = Motors::wrench(&par, &rpm, &[1.0; 4]);
    assert!(tau[2].abs() < 1e-12 && tau[3].abs() < 1e-12);
    let mut p = free_plant("", BodyState::at_rest(), rpm);
    p.step_with_rpm(rpm);
    let pdot = p.state().omega.x / 1e-3;
    let want = tau[1] / par.inertia_kgm2[0];
    assert!(
        (pdot - want).abs() / want < 1e-4,
        "p_dot {pdot} want {want}"
    );
    assert!(p.state().omega.y.abs() < 1e-12 && p.state().omega.z.abs() < 1e-12);
}

#[test]
fn rates_about_two_axes_give_the_gyroscopic_coupling_of_eq_2_12_to_2_14() {
    let par = VehicleParams::default();
    let h = par.hover_rpm();
    let [ix, iy, iz] = par.inertia_kgm2;
    let w = nalgebra::Vector3::new(0.0, 2.0, 3.0);
    let mut p = free_plant(
        "",
        BodyState {
            omega: w,
            ..BodyState::at_rest()
        },
        [h; 4],
    );
    p.step_with_rpm([h; 4]);
    let pdot = p.state().omega.x / 1e-3;
    let want = -(iz - iy) * w.y * w.z / ix;
    assert!(
        (pdot - want).abs() < 1e-3 * want.abs(),
        "p_dot {pdot} want {want}"
    );
    let w = nalgebra::Vector3::new(2.0, 3.0, 0.0);
    let mut p = free_plant(
        "",
        BodyState {
            omega: w,
            ..BodyState::at_rest()
        },
        [h; 4],
    );
    p.step_with_rpm([h; 4]);
    let rdot = (p.state().omega.z) / 1e-3;
    let want = -(iy - ix) * w.x * w.y / iz;
    assert!(
        (rdot - want).abs() < 1e-3 * want.abs(),
        "r_dot {rdot} want {want}"
    );
}

/// Thesis Table 4.1: signs of the roll, pitch and yaw residuals (measured − expected) for a
/// thrust loss on each motor.
const TABLE_4_1: [[f64; 3]; 4] = [
    [-1.0, -1.0, 1.0],
    [1.0, -1.0, -1.0],
    [1.0, 1.0, 1.0],
    [-1.0, 1.0, -1.0],
];

#[test]
fn a_thrust_loss_on_each_motor_gives_the_signs_of_table_4_1() {
    let h = VehicleParams::default().hover_rpm();
    for motor in 1..=4u8 {
        let s = scenario(&format!(
            "[[fault]]\nmotor = {motor}\nkind = \"step\"\nstart_s = 0.0\neffectiveness = 0.8\n"
        ));
        let mut p = Plant::new(&s);
        p.disable_ground();
        p.set_state(BodyState::at_rest(), [h; 4]);
        for _ in 0..50 {
            p.step_with_rpm([h; 4]);
        }
        let e = p.state().euler();
        let w = p.state().omega;
        let row = TABLE_4_1[usize::from(motor - 1)];
        assert_eq!(e[0].signum(), row[0], "motor {motor} roll {}", e[0]);
        assert_eq!(e[1].signum(), row[1], "motor {motor} pitch {}", e[1]);
        assert_eq!(w.z.signum(), row[2], "motor {motor} yaw rate {}", w.z);
        assert!(
            e[0].abs() > 0.01 && e[1].abs() > 0.005,
            "motor {motor}: response too small {e:?}"
        );
    }
}

#[test]
fn a_motor_command_step_reaches_63_percent_after_one_time_constant() {
    let mut p = Plant::new(&scenario(""));
    p.apply(&command([20; 4], FlightMode::Takeoff));
    for _ in 0..500 {
        p.step();
    }
    let par = *p.params();
    let (r0, r1) = (par.rpm_from_throttle(20), par.rpm_from_throttle(40));
    assert!((p.motor_rpm()[0] - r0).abs() < 1.0);
    p.apply(&command([40; 4], FlightMode::Takeoff));
    let ticks = (par.motor_tau_s / 1e-3).round() as usize;
    for _ in 0..ticks {
        p.step();
    }
    let frac = (p.motor_rpm()[2] - r0) / (r1 - r0);
    assert!(
        (frac - (1.0 - (-1.0f64).exp())).abs() < 1e-3,
        "fraction after tau: {frac}"
    );
}

#[test]
fn throttle_saturates_at_100_and_disarm_stops_the_motors() {
    let mut p = Plant::new(&scenario(""));
    let mut c = command([100; 4], FlightMode::Takeoff);
    c.throttle = [255; 4]; // an out-of-range byte is clamped, never extrapolated
    p.apply(&c);
    for _ in 0..300 {
        p.step();
    }
    let max = p.params().rpm_from_throttle(100);
    assert!(
        p.motor_rpm().iter().all(|r| (*r - max).abs() < 1.0),
        "{:?}",
        p.motor_rpm()
    );
    p.apply(&command([100; 4], FlightMode::Disarmed));
    for _ in 0..300 {
        p.step();
    }
    assert!(p.motor_rpm().iter().all(|r| *r < 0.01 * max));
}

fn health_and_rpm(fault: &str, throttle: u8, times: &[f64]) -> Vec<([f64; 4], [f64; 4])> {
    let mut p = Plant::new(&scenario(&format!(
        "[[fault]]\nmotor = 3\nstart_s = 1.0\n{fault}"
    )));
    p.apply(&command([throttle; 4], FlightMode::Takeoff));
    let mut out = Vec::new();
    for &t in times {
        while p.time_s() + 1e-9 < t {
            p.step();
        }
        out.push((p.truth().health_w, p.truth().rpm));
    }
    out
}

#[test]
fn each_fault_kind_produces_its_health_and_speed_profile() {
    let w3 = |v: &Vec<([f64; 4], [f64; 4])>| v.iter().map(|x| x.0[2]).collect::<Vec<_>>();
    let step = health_and_rpm(
        "kind = \"step\"\neffectiveness = 0.8\n",
        30,
        &[0.999, 1.0, 3.0],
    );
    assert_eq!(w3(&step), vec![1.0, 0.8, 0.8]);
    assert!(
        step.iter()
            .all(|x| x.0[0] == 1.0 && x.0[1] == 1.0 && x.0[3] == 1.0),
        "other motors stay healthy"
    );
    let ramp = health_and_rpm(
        "kind = \"ramp\"\neffectiveness = 0.8\nend_effectiveness = 0.6\nduration_s = 2.0\n",
        30,
        &[0.5, 1.0, 2.0, 3.5],
    );
    let r = w3(&ramp);
    assert_eq!(r[0], 1.0);
    assert!(
        (r[1] - 0.8).abs() < 1e-9 && (r[2] - 0.7).abs() < 1e-9 && (r[3] - 0.6).abs() < 1e-9,
        "{r:?}"
    );
    let staged = health_and_rpm(
        "kind = \"staged\"\nlevels = [0.9, 0.75, 0.6]\nstage_s = 1.0\n",
        30,
        &[1.5, 2.5, 3.5, 9.0],
    );
    assert_eq!(w3(&staged), vec![0.9, 0.75, 0.6, 0.6]);
    let total = health_and_rpm("kind = \"total\"\n", 30, &[0.5, 1.2]);
    assert_eq!(w3(&total), vec![1.0, 0.0]);
    let inter = health_and_rpm(
        "kind = \"intermittent\"\neffectiveness = 0.5\nperiod_s = 0.4\nduty = 0.25\n",
        30,
        &[1.05, 1.2, 1.45, 1.65],
    );
    assert_eq!(w3(&inter), vec![0.5, 1.0, 0.5, 1.0]);
    // Stuck: the motor holds 9000 RPM while the command goes to throttle 60 (≈ 14,300 RPM).
    let stuck = health_and_rpm("kind = \"stuck\"\nrpm = 9000.0\n", 60, &[0.9, 1.5, 3.0]);
    assert!(
        stuck[0].1[2] > 13_000.0,
        "before onset motor 3 follows the command"
    );
    assert!((stuck[1].1[2] - 9000.0).abs() < 1e-9 && (stuck[2].1[2] - 9000.0).abs() < 1e-9);
    assert!(stuck[2].1[0] > 13_000.0, "other motors follow the command");
    assert_eq!(w3(&stuck), vec![1.0, 1.0, 1.0]);
}

#[test]
fn two_faults_on_different_motors_both_apply() {
    let s = scenario(
        "[[fault]]\nmotor = 1\nkind = \"step\"\nstart_s = 1.0\neffectiveness = 0.7\n[[fault]]\nmotor = 4\nkind = \"total\"\nstart_s = 2.0\n",
    );
    let p = Plant::new(&s);
    assert_eq!(p.health_at(2.5), [0.7, 1.0, 1.0, 0.0]);
}

#[test]
fn a_steady_wind_gives_the_drag_force_of_eq_2_32_and_the_gust_decays_with_tau_g() {
    let extra = "[disturbance]\nwind_ned_mps = [3.0, 0.0, 0.0]\ngust_ned_mps = [2.0, 1.0]\ngust_at_s = 5.0\ngust_tau_s = 1.5\n";
    let s = scenario(extra);
    let par = s.vehicle_params();
    let wind = wind::Wind::from_scenario(&s.disturbance);
    let f = wind.drag_force_ned(&par, &nalgebra::Vector3::zeros(), 1.0);
    let want = 0.5 * par.air_density_kgpm3 * 9.0 * par.drag_area_m2;
    assert!(
        (f.x - want).abs() < 1e-12 && f.y == 0.0,
        "{f:?} want {want}"
    );
    // Moving with the air: no drag.
    assert!(
        wind.drag_force_ned(&par, &nalgebra::Vector3::new(3.0, 0.0, 0.0), 1.0)
            .norm()
            < 1e-12
    );
    let g = wind.velocity_ned(5.0 + 1.5);
    assert!(
        (g.x - (3.0 + 2.0 / core::f64::consts::E)).abs() < 1e-12
            && (g.y - 1.0 / core::f64::consts::E).abs() < 1e-12
    );
    assert_eq!(wind.velocity_ned(4.99).y, 0.0);
    // In hover the drag accelerates the vehicle downwind at F/m.
    let h = par.hover_rpm();
    let mut p = free_plant(extra, BodyState::at_rest(), [h; 4]);
    p.step_with_rpm([h; 4]);
    let ax = p.state().vel.x / 1e-3;
    assert!((ax - want / par.mass_kg).abs() < 1e-4, "ax {ax}");
    assert!(
        (p.specific_force().x - want / par.mass_kg).abs() < 1e-3,
        "the accelerometer feels the drag"
    );
}

#[test]
fn sensor_noise_is_seeded_and_has_the_configured_level() {
    let extra = "[disturbance]\nattitude_noise_deg = 2.0\ngyro_noise_dps = 2.0\naccel_noise_mps2 = 0.05\nposition_noise_m = 0.02\n";
    let mut a = Plant::new(&scenario(extra));
    let mut b = Plant::new(&scenario(extra));
    let n = 20_000;
    let mut sum2 = [0.0; 4];
    for _ in 0..n {
        let (sa, sb) = (a.sense(), b.sense());
        assert_eq!(sa, sb, "same seed, same samples");
        sum2[0] += sa.gyro_radps[0].powi(2);
        sum2[1] += (sa.accel_mps2[2] + GRAVITY_MPS2).powi(2);
        sum2[2] += sa.euler_rad[1].powi(2);
        sum2[3] += sa.pos_ned_m[0].powi(2);
    }
    let sd = sum2.map(|s| (s / n as f64).sqrt());
    let want = [2f64.to_radians(), 0.05, 2f64.to_radians(), 0.02];
    for i in 0..4 {
        assert!(
            (sd[i] / want[i] - 1.0).abs() < 0.03,
            "channel {i}: sd {} want {}",
            sd[i],
            want[i]
        );
    }
    let mut c = Plant::new(&Scenario {
        seed: 4,
        ..scenario(extra)
    });
    assert_ne!(
        c.sense(),
        Plant::new(&scenario(extra)).sense(),
        "another seed, other noise"
    );
}

#[test]
fn open_loop_csv_is_parsed_with_line_numbers_and_run() {
    let h = VehicleParams::default().hover_rpm();
    let text = format!(
        "t_s,rpm1,rpm2,rpm3,rpm4\n0.0,{h},{h},{h},{h}\n0.5,{h},{h},{h},{h}\n1.0,0,0,0,0\n1.5,0,0,0,0\n"
    );
    let rows = open_loop::parse_rpm_csv(&text, "in.csv").unwrap();
    let out = open_loop::run(&scenario("[vehicle]\ndrag_area_m2 = 0.0\n"), &rows);
    assert_eq!(out.len(), 4);
    assert!(out[2].1.pos.z.abs() < 1e-6, "hover holds altitude");
    let fall = 0.5 * GRAVITY_MPS2 * 0.5 * 0.5;
    assert!(
        (out[3].1.pos.z - fall).abs() < 1e-6,
        "free fall after the motors stop: {}",
        out[3].1.pos.z
    );
    let e =
        open_loop::parse_rpm_csv("t_s,rpm1,rpm2,rpm3,rpm4\n0.0,1,2,x,4\n", "in.csv").unwrap_err();
    assert!(e.contains("in.csv:2") && e.contains("'x'"), "{e}");
    let e = open_loop::parse_rpm_csv("0.0,1,2,3\n", "in.csv").unwrap_err();
    assert!(e.contains("5 columns"), "{e}");
    let e = open_loop::parse_rpm_csv("1.0,1,2,3,4\n0.5,1,2,3,4\n", "in.csv").unwrap_err();
    assert!(e.contains("increasing"), "{e}");
}

// --- [effects]: each effect's physics -------------------------------------------------------

/// Armed at a steady throttle for `ticks` (on the ground is fine: the motors evolve).
fn spin(p: &mut Plant, throttle: u8, ticks: u64) {
    p.apply(&command([throttle; 4], FlightMode::Hold));
    for _ in 0..ticks {
        p.step();
    }
}

#[test]
fn battery_sag_lowers_the_speed_per_throttle_by_the_voltage_ratio() {
    // 16.8 V → 14.0 V over the 200 s run, no internal resistance: at 100 s the pack gives
    // 15.4 V, so every motor turns 15.4/16.8 of what the same throttle gave at take-off.
    let fresh = {
        let mut p = Plant::new(&scenario(""));
        spin(&mut p, 50, 500);
        p.motor_rpm()[0]
    };
    let mut p = Plant::new(&scenario(
        "[effects]\nbattery_start_v = 16.8\nbattery_end_v = 14.0\n",
    ));
    p.apply(&command([50; 4], FlightMode::Hold));
    for _ in 0..100_000 {
        p.step();
    }
    let want = fresh * 15.4 / 16.8;
    let got = p.motor_rpm()[0];
    assert!((got / want - 1.0).abs() < 1e-3, "{got} RPM, want {want}");
    // Under load: 30 mΩ × 20 A at hover thrust takes 0.6 V more.
    let e = shared_types::effects::Effects {
        battery_start_v: 16.8,
        battery_end_v: 16.8,
        battery_internal_ohm: 0.03,
        battery_hover_a: 20.0,
        ..Default::default()
    };
    let params = VehicleParams::default();
    let mut fx = effects::PlantEffects::new(&e, 100.0, &params, 1);
    fx.record_thrust(params.mass_kg * GRAVITY_MPS2);
    assert!((fx.speed_scale(10.0) - 16.2 / 16.8).abs() < 1e-12);
    fx.record_thrust(0.0);
    assert_eq!(fx.speed_scale(10.0), 1.0, "no load, no drop");
}

#[test]
fn ground_effect_gain_at_half_and_two_rotor_diameters() {
    let e = shared_types::effects::Effects {
        ground_effect: true,
        rotor_radius_m: 0.127,
        ..Default::default()
    };
    let fx = effects::PlantEffects::new(&e, 100.0, &VehicleParams::default(), 1);
    // z = D/2 = R: 1/(1 − 1/16); z = 2D = 4R: 1/(1 − 1/256); far away: 1.
    assert!((fx.ground_gain(0.127) - 16.0 / 15.0).abs() < 1e-12);
    assert!((fx.ground_gain(0.508) - 256.0 / 255.0).abs() < 1e-12);
    assert!((fx.ground_gain(50.0) - 1.0).abs() < 1e-5);
    assert!(
        (fx.ground_gain(0.0) - 4.0 / 3.0).abs() < 1e-12,
        "bounded on the ground"
    );
    // In the plant: hover speeds at 0.2 m lift the vehicle, at 5 m they hold it.
    let h = VehicleParams::default().hover_rpm();
    let at = |z: f64| BodyState {
        pos: Vector3::new(0.0, 0.0, -z),
        ..BodyState::at_rest()
    };
    let mut low = free_plant(
        "[effects]\nground_effect = true\n[vehicle]\ndrag_area_m2 = 0.0\n",
        at(0.2),
        [h; 4],
    );
    let mut high = free_plant(
        "[effects]\nground_effect = true\n[vehicle]\ndrag_area_m2 = 0.0\n",
        at(5.0),
        [h; 4],
    );
    for _ in 0..100 {
        low.step_with_rpm([h; 4]);
        high.step_with_rpm([h; 4]);
    }
    assert!(
        low.state().vel.z < -0.01,
        "lifted near the ground: {}",
        low.state().vel.z
    );
    assert!(
        high.state().vel.z.abs() < 1e-3,
        "held far from it: {}",
        high.state().vel.z
    );
}

#[test]
fn imu_bias_and_vibration_appear_in_the_sensor_and_nowhere_else() {
    let clean = Plant::new(&scenario("")).sense();
    let mut p = Plant::new(&scenario(
        "[effects]\ngyro_bias_dps = [0.5, -1.0, 0.25]\naccel_bias_mps2 = [0.1, 0.0, -0.2]\n",
    ));
    let s = p.sense();
    for i in 0..3 {
        let g = [0.5f64, -1.0, 0.25][i].to_radians();
        assert!((s.gyro_radps[i] - clean.gyro_radps[i] - g).abs() < 1e-12);
        let a = [0.1, 0.0, -0.2][i];
        assert!((s.accel_mps2[i] - clean.accel_mps2[i] - a).abs() < 1e-12);
    }
    assert_eq!(s.euler_rad, clean.euler_rad, "attitude is not touched");
    assert_eq!(p.truth().omega_radps, [0.0; 3], "the truth is not biased");
    // A random walk grows as √t: after 100 s at 0.01 °/s/√s, about 0.1 °/s on each axis.
    let mut w = Plant::new(&scenario(
        "[effects]\ngyro_bias_walk_dps_per_sqrt_s = 0.01\n",
    ));
    let mut sum2 = 0.0;
    for _ in 0..100_000 {
        let s = w.sense();
        w.step();
        sum2 = s.gyro_radps.iter().map(|x| x * x).sum::<f64>();
    }
    let rms_dps = (sum2 / 3.0).sqrt().to_degrees();
    assert!(
        (0.01..0.4).contains(&rms_dps),
        "walk after 100 s: {rms_dps} °/s"
    );
}

#[test]
fn a_payload_step_and_an_offset_centre_of_mass_act_as_physics_says() {
    let mut p = Plant::new(&scenario(
        "[effects]\npayload_step_at_s = 1.0\npayload_step_fraction = 0.2\n",
    ));
    let m0 = p.params().mass_kg;
    spin(&mut p, 0, 999);
    assert_eq!(p.params().mass_kg, m0);
    spin(&mut p, 0, 2);
    assert!((p.params().mass_kg - 1.2 * m0).abs() < 1e-12);
    // Centre of mass 5 mm forward: level hover speeds pitch the nose down at c·T/I_y.
    let h = VehicleParams::default().hover_rpm();
    let mut c = free_plant(
        "[effects]\ncom_offset_m = [0.005, 0.0, 0.0]\n[vehicle]\ndrag_area_m2 = 0.0\n",
        BodyState::at_rest(),
        [h; 4],
    );
    c.step_with_rpm([h; 4]);
    let p0 = VehicleParams::default();
    let want = -0.005 * p0.mass_kg * GRAVITY_MPS2 / p0.inertia_kgm2[1] * TICK_S;
    let q = c.state().omega.y;
    assert!((q / want - 1.0).abs() < 1e-3, "pitch rate {q}, want {want}");
    assert!(c.state().omega.x.abs() < 1e-12);
}

#[test]
fn actuator_model_errors_change_the_plant_and_not_the_vehicle_file() {
    let base = Plant::new(&scenario(""));
    let p = Plant::new(&scenario("[effects]\nmotor_tau_scale = 1.5\n"));
    assert!((p.params().motor_tau_s / base.params().motor_tau_s - 1.5).abs() < 1e-12);
    let s = scenario("[effects]\nmotor_tau_scale = 1.5\n");
    assert_eq!(
        s.vehicle_params().motor_tau_s,
        base.params().motor_tau_s,
        "what the autopilot assumes"
    );
    let fresh = {
        let mut p = Plant::new(&scenario(""));
        spin(&mut p, 50, 500);
        p.motor_rpm()[0]
    };
    let mut m = Plant::new(&scenario("[effects]\nthrottle_map_error = 0.04\n"));
    spin(&mut m, 50, 500);
    assert!(
        (m.motor_rpm()[0] / fresh - 1.04).abs() < 1e-6,
        "mid-range: the whole error"
    );
}

#[test]
fn effects_are_range_checked_with_their_key() {
    let e = Scenario::from_toml_str(
        "name = \"t\"\nduration_s = 10.0\n[effects]\ncom_offset_m = [0.2, 0.0, 0.0]\n",
        "f.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("f.toml") && e.contains("effects.com_offset_m[0]"),
        "{e}"
    );
    let e = Scenario::from_toml_str(
        "name = \"t\"\nduration_s = 10.0\n[effects]\nbattery_start_v = 14.0\nbattery_end_v = 16.8\n",
        "f.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("effects.battery_end_v"), "{e}");
    let e = Scenario::from_toml_str(
        "name = \"t\"\nduration_s = 10.0\n[effects]\nsag = 1.0\n",
        "f.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("sag"), "unknown keys are refused: {e}");
}
