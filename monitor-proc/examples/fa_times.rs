//! Exploration: when and where the false alarms of the nominal random flights with every effect
//! fall. For each flight of `montecarlo --nominal --effects` (master seed, count): lift-off, the
//! first false declaration (time after lift-off, motor, kind) and how many. `ONLY=family` keeps
//! only that effect family on (`sag`, `payload`, `com`, `gyro`, `accel`, `ground`, `lag`, `map`,
//! `drag`, `turb`; comma-separated); `OFF=family` switches one off; `WRITE=dir` writes each
//! flight's scenario; `ALL=1` lists every declaration; `IDX=3,17` flies only those flights;
//! `FAULTS=1` draws the flights of `montecarlo --effects` (with their faults) instead;
//! `STEPS=1` only step losses (the draw of issue 18's short faulty Monte-Carlo test).
//! `cargo run --release -p monitor-proc --example fa_times -- [flights] [seed]`
use monitor_proc::inprocess::{RunOptions, run};
use monitor_proc::montecarlo::{DrawConfig, FaultClass, draw};
use shared_types::effects::Effects;

fn family_off(e: &mut Effects, f: &str) {
    match f {
        "sag" => e.battery_start_v = 0.0,
        "payload" => e.payload_step_fraction = 0.0,
        "com" => e.com_offset_m = [0.0; 3],
        "gyro" => {
            e.gyro_bias_dps = [0.0; 3];
            e.gyro_bias_walk_dps_per_sqrt_s = 0.0;
        }
        "accel" => {
            e.accel_bias_mps2 = [0.0; 3];
            e.accel_vibration_mps2 = 0.0;
        }
        "ground" => e.ground_effect = false,
        "lag" => e.motor_tau_scale = 1.0,
        "map" => e.throttle_map_error = 0.0,
        "drag" => e.rotor_drag_per_s = 0.0,
        "turb" => e.turbulence_w20_mps = 0.0,
        _ => panic!("unknown family {f}"),
    }
}

const FAMILIES: &[&str] = &[
    "sag", "payload", "com", "gyro", "accel", "ground", "lag", "map", "drag", "turb",
];

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let n: u64 = a.get(1).and_then(|x| x.parse().ok()).unwrap_or(40);
    let seed: u64 = a.get(2).and_then(|x| x.parse().ok()).unwrap_or(31);
    let only = std::env::var("ONLY").ok();
    let off: Vec<String> = std::env::var("OFF")
        .map(|s| s.split(',').map(str::to_owned).collect())
        .unwrap_or_default();
    let mut cfg = DrawConfig {
        effects: true,
        ..Default::default()
    };
    if std::env::var_os("FAULTS").is_none() {
        cfg.classes = vec![FaultClass::None];
    }
    if std::env::var_os("STEPS").is_some() {
        cfg.classes = vec![FaultClass::Step];
    }
    let picked: Option<Vec<u64>> = std::env::var("IDX")
        .ok()
        .map(|s| s.split(',').filter_map(|x| x.trim().parse().ok()).collect());
    let mut bad = 0;
    for i in 0..n {
        if picked.as_ref().is_some_and(|p| !p.contains(&i)) {
            continue;
        }
        let mut d = draw(seed, i, &cfg);
        let e = &mut d.scenario.effects;
        for f in FAMILIES {
            let keep = only
                .as_deref()
                .is_none_or(|o| o.split(',').any(|x| x == *f));
            if !keep || off.iter().any(|x| x == f) {
                family_off(e, f);
            }
        }
        if let Ok(dir) = std::env::var("WRITE") {
            let path = format!("{dir}/flight-{i:05}.toml");
            std::fs::write(&path, d.scenario.to_toml()).expect("write the scenario");
        }
        let out = run(
            &d.scenario,
            RunOptions {
                keep_streams: true,
                ..RunOptions::default()
            },
        );
        let r = &out.report;
        let lift = r.tracking.liftoff_s.unwrap_or(f64::NAN);
        let first = r.declarations.iter().find(|x| !x.faulty);
        // The declared motor's W one tick before the declaration and its γ̂ half a second on.
        let sizes = first.map_or(String::new(), |x| {
            let k = (x.t_s / shared_types::TICK_S).round() as usize;
            let half_s = (0.5 / shared_types::TICK_S).round() as usize;
            let m = usize::from(x.motor).saturating_sub(1);
            let w = out
                .healths
                .get(k.saturating_sub(1))
                .map_or(f64::NAN, |h| h.health_w[m]);
            let g = out
                .healths
                .get(k + half_s)
                .or(out.healths.last())
                .map_or(f64::NAN, |h| h.gamma[m]);
            format!(" W {w:.3} γ̂ {g:.3}")
        });
        if r.false_alarms > 0 {
            bad += 1;
        }
        println!(
            "{i:4} {:7} lift {lift:6.2} fa {} first {}{sizes} outcome {}",
            format!("{:?}", d.scenario.mission.kind),
            r.false_alarms,
            first.map_or("-".into(), |x| format!(
                "{:+7.3} s m{} {:?}",
                x.t_s - lift,
                x.motor,
                x.kind
            )),
            r.tracking.outcome()
        );
        if std::env::var_os("ALL").is_some() {
            for x in &r.declarations {
                println!("       {:8.3} m{} {} {:?}", x.t_s, x.motor, x.event, x.kind);
            }
        }
    }
    println!("{bad}/{n} flights with a false alarm");
}
