//! Which effect the false alarms of the random flights with every effect come from: the nominal
//! flights of `montecarlo --nominal --effects` (master seed, count), flown again with one effect
//! family switched off at a time. Prints flights with a false alarm per variant.
//! `cargo run --release -p monitor-proc --example effects_ablation -- [flights] [seed]`
use monitor_proc::inprocess::{RunOptions, run};
use monitor_proc::montecarlo::{DrawConfig, FaultClass, draw};
use shared_types::effects::Effects;

type Off = fn(&mut Effects);

const FAMILIES: &[(&str, Off)] = &[
    ("nothing", |_| {}),
    ("battery sag", |e| e.battery_start_v = 0.0),
    ("payload step", |e| e.payload_step_fraction = 0.0),
    ("centre of mass", |e| e.com_offset_m = [0.0; 3]),
    ("gyro bias and walk", |e| {
        e.gyro_bias_dps = [0.0; 3];
        e.gyro_bias_walk_dps_per_sqrt_s = 0.0;
    }),
    ("accel bias and vibration", |e| {
        e.accel_bias_mps2 = [0.0; 3];
        e.accel_vibration_mps2 = 0.0;
    }),
    ("ground effect", |e| e.ground_effect = false),
    ("motor lag", |e| e.motor_tau_scale = 1.0),
    ("throttle map", |e| e.throttle_map_error = 0.0),
    ("rotor drag and flapping", |e| e.rotor_drag_per_s = 0.0),
    ("turbulence", |e| e.turbulence_w20_mps = 0.0),
];

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let n: u64 = a.get(1).and_then(|x| x.parse().ok()).unwrap_or(100);
    let seed: u64 = a.get(2).and_then(|x| x.parse().ok()).unwrap_or(31);
    let cfg = DrawConfig {
        classes: vec![FaultClass::None],
        effects: true,
        ..Default::default()
    };
    println!("| switched off | nominal flights with a false alarm (of {n}) |\n|---|---|");
    for (name, off) in FAMILIES {
        let next = std::sync::atomic::AtomicU64::new(0);
        let bad = std::sync::atomic::AtomicU64::new(0);
        std::thread::scope(|s| {
            for _ in 0..2 {
                s.spawn(|| {
                    loop {
                        let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        if i >= n {
                            break;
                        }
                        let mut d = draw(seed, i, &cfg);
                        off(&mut d.scenario.effects);
                        let r = run(&d.scenario, RunOptions::default()).report;
                        if r.false_alarms > 0 {
                            bad.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        }
                    }
                });
            }
        });
        println!("| {name} | {} |", bad.into_inner());
    }
}
