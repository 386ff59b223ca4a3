//! Tuning study for real flights: replay every converted CrazyPAD log of a folder through the
//! FDI with a vehicle file's tuning, plus overrides given as `key=value` (FdiConfig fields at
//! 1 kHz, e.g. `liftoff_settle_s=1.0 floor_w=0.1 persist_ticks=100`), and print each flight's
//! declared motors and learned centre-of-mass offset, then the verdicts per class (the class is
//! the log's folder, CrazyPAD's naming; its Crazyflie motors renumbered to the project's).
//!
//!     cargo run --release -p monitor-proc --example crazypad_tune -- VEHICLE.toml LOGDIR [key=value ...]

use fdi_proc::rate::Rate;
use monitor_proc::crazypad;
use monitor_proc::flightlog::{self, LogVehicle};
use monitor_proc::replay;
use std::collections::BTreeMap;
use std::path::Path;

fn apply(cfg: &mut fdi_proc::FdiConfig, kv: &str) {
    let (k, v) = kv.split_once('=').expect("key=value");
    let x: f64 = v.parse().expect("a number");
    match k {
        "liftoff_settle_s" => cfg.liftoff_settle_s = x,
        "floor_w" => cfg.floor_w = x,
        "k_sigma_w" => cfg.k_sigma_w = x,
        "floor_rate_radps" => cfg.floor_rate_radps = x,
        "k_sigma_rate" => cfg.k_sigma_rate = x,
        "persist_ticks" => cfg.persist_ticks = x as u32,
        "cusum_ref_w" => cfg.cusum_ref_w = x,
        "cusum_limit_w" => cfg.cusum_limit_w = x,
        "residual_tau_s" => cfg.residual_tau_s = x,
        "filter_settle_ticks" => cfg.filter_settle_ticks = x as u64,
        "trim_tau_s" => cfg.trim_tau_s = x,
        _ => panic!("unknown key {k}"),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = Path::new(&args[0]);
    let mut v = replay::ReplayVehicle::load(path).expect("vehicle");
    for kv in &args[2..] {
        apply(&mut v.cfg, kv);
    }
    let lv = LogVehicle {
        model: v.model,
        rate_hz: v.rate_hz,
    };
    let rate = Rate::new(v.rate_hz).expect("rate");
    let logs = replay::logs_in(Path::new(&args[1])).expect("logs");
    let mut per_class: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for log in &logs {
        let rows = flightlog::read(log, &lv).expect("log");
        let rp = replay::fdi_over(&rows, v.model, rate, v.cfg);
        let r = replay::report(log, &v, &rows, &rp, 1.0 / v.rate_hz);
        let mut first: Vec<(u8, f64)> = Vec::new();
        for d in &r.declarations {
            if !first.iter().any(|(m, _)| *m == d.motor) {
                first.push((d.motor, d.t_s));
            }
        }
        let found = if first.is_empty() {
            "-".to_string()
        } else {
            first
                .iter()
                .map(|(m, t)| format!("m{m}@{t:.2}"))
                .collect::<Vec<_>>()
                .join(",")
        };
        let [cx, cy] = r.verdict.com_offset_mm;
        let g = r.end.gamma_flying;
        println!(
            "{:<45} {:<30} com {cx:+5.1} {cy:+5.1} mm γ̂ in flight {:.2} {:.2} {:.2} {:.2}",
            log.file_name().unwrap().to_string_lossy(),
            found,
            g[0],
            g[1],
            g[2],
            g[3]
        );
        let motors: Vec<String> = r.verdict.motors.iter().map(u8::to_string).collect();
        let class = log
            .parent()
            .and_then(|p| p.file_name())
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_default();
        per_class.entry(class).or_default().push(format!(
            "{} {}",
            r.verdict.class,
            motors.join("+")
        ));
    }
    println!();
    println!("{:<50} {:<12} verdicts", "class", "truth");
    for (class, v) in &per_class {
        let truth = crazypad::truth_of_class(class).map_or("?".into(), |l| l.text());
        println!("{class:<50} {truth:<12} {}", v.join(" | "));
    }
}
