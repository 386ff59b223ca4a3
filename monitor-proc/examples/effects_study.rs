//! Which plant effect fools the FDI: the disturbed square (thesis Table 5.1) with one `[effects]`
//! entry at the top of its realistic range (shared_types::effects), over several seeds, nominal
//! and with a 20 % step loss on a rotating motor at 30 s, in-process. Prints one row per effect:
//! flights with a false alarm, false alarms per flight hour, missions completed, and the step's
//! detection (first declaration on the right motor) and magnitude error.
//! `cargo run --release -p monitor-proc --example effects_study -- [seeds]`
use monitor_proc::campaign::DISTURBED;
use monitor_proc::inprocess::{RunOptions, run};
use shared_types::Scenario;

/// (name, `[effects]` body).
const EFFECTS: &[(&str, &str)] = &[
    ("none", ""),
    (
        "battery sag 16.8 → 14.0 V, 40 mΩ, 30 A",
        "battery_start_v = 16.8\nbattery_end_v = 14.0\nbattery_internal_ohm = 0.04\nbattery_hover_a = 30.0",
    ),
    (
        "payload +20 % at 25 s",
        "payload_step_at_s = 25.0\npayload_step_fraction = 0.2",
    ),
    (
        "payload −20 % at 25 s",
        "payload_step_at_s = 25.0\npayload_step_fraction = -0.2",
    ),
    (
        "centre of mass 5 mm forward",
        "com_offset_m = [0.005, 0.0, 0.0]",
    ),
    (
        "centre of mass 5 mm right",
        "com_offset_m = [0.0, 0.005, 0.0]",
    ),
    ("gyro bias 1 °/s (roll)", "gyro_bias_dps = [1.0, 0.0, 0.0]"),
    (
        "gyro bias walk 0.01 °/s/√s",
        "gyro_bias_walk_dps_per_sqrt_s = 0.01",
    ),
    (
        "accel bias 0.2 m/s² (x, z)",
        "accel_bias_mps2 = [0.2, 0.0, 0.2]",
    ),
    ("accel vibration 1 m/s²", "accel_vibration_mps2 = 1.0"),
    ("ground effect", "ground_effect = true"),
    ("motor lag 0.6×", "motor_tau_scale = 0.6"),
    ("motor lag 1.5×", "motor_tau_scale = 1.5"),
    ("throttle map +5 %", "throttle_map_error = 0.05"),
    ("throttle map −5 %", "throttle_map_error = -0.05"),
    (
        "rotor drag 0.4 /s, hubs 5 cm up",
        "rotor_drag_per_s = 0.4\nrotor_hub_height_m = 0.05",
    ),
    (
        "Dryden turbulence, light (W20 7.7 m/s)",
        "turbulence_w20_mps = 7.7",
    ),
    (
        "all of them at once (top of range)",
        "battery_start_v = 16.8\nbattery_end_v = 14.0\nbattery_internal_ohm = 0.04\nbattery_hover_a = 30.0\npayload_step_at_s = 25.0\npayload_step_fraction = 0.2\ncom_offset_m = [0.005, 0.005, 0.005]\ngyro_bias_dps = [1.0, 1.0, 1.0]\ngyro_bias_walk_dps_per_sqrt_s = 0.01\naccel_bias_mps2 = [0.2, 0.2, 0.2]\naccel_vibration_mps2 = 1.0\nground_effect = true\nmotor_tau_scale = 1.5\nthrottle_map_error = 0.05\nrotor_drag_per_s = 0.4\nrotor_hub_height_m = 0.05\nturbulence_w20_mps = 7.7",
    ),
];

fn scenario(effects: &str, seed: u64, fault: Option<u8>) -> Scenario {
    let fault = fault.map_or(String::new(), |m| {
        format!("[[fault]]\nmotor = {m}\nkind = \"step\"\nstart_s = 30.0\neffectiveness = 0.8\n")
    });
    let text = format!(
        "name = \"effects\"\nduration_s = 75.0\nseed = {seed}\n[mission]\nkind = \"square\"\n{DISTURBED}\n[effects]\n{effects}\n{fault}"
    );
    Scenario::from_toml_str(&text, "effects_study").expect("valid scenario")
}

fn main() {
    let seeds: u64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(8);
    println!(
        "disturbed square, 75 s, {seeds} seeds per effect, nominal and with a 20 % step at 30 s\n"
    );
    println!(
        "| effect | nominal flights with a false alarm | false alarms per flight hour | completed | 20 % step: isolated (first declaration) | detection median / worst | magnitude error worst | faulty flights with a false alarm |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for (name, body) in EFFECTS {
        let (mut fa_flights, mut fa, mut done, mut hours) = (0, 0u32, 0, 0.0);
        let (mut iso, mut det, mut mag, mut fa_faulty) = (0, Vec::new(), 0.0f64, 0);
        let mut unsized_faults = 0;
        for i in 0..seeds {
            let s = scenario(body, 700 + i, None);
            let r = run(&s, RunOptions::default()).report;
            hours += s.duration_s / 3600.0;
            fa += r.false_alarms;
            fa_flights += u32::from(r.false_alarms > 0);
            done += u32::from(r.tracking.mission_completed);
            let m = (i % 4) as u8 + 1;
            let r = run(&scenario(body, 700 + i, Some(m)), RunOptions::default()).report;
            let f = &r.faults[0];
            iso += u32::from(f.isolation_correct);
            det.extend(f.detection_time_s.filter(|_| f.isolation_correct));
            match f.magnitude_error_pp {
                Some(e) => mag = mag.max(e),
                None => unsized_faults += 1,
            }
            fa_faulty += u32::from(r.false_alarms > 0);
        }
        det.sort_by(f64::total_cmp);
        let med = det
            .get(det.len() / 2)
            .map_or("-".into(), |t| format!("{:.0} ms", t * 1e3));
        let worst = det
            .last()
            .map_or("-".into(), |t| format!("{:.0} ms", t * 1e3));
        let mag = match unsized_faults {
            0 => format!("{mag:.2} pp"),
            n => format!("{mag:.2} pp, {n} not sized"),
        };
        println!(
            "| {name} | {fa_flights}/{seeds} | {:.1} | {done}/{seeds} | {iso}/{seeds} | {med} / {worst} | {mag} | {fa_faulty}/{seeds} |",
            f64::from(fa) / hours
        );
    }
}
