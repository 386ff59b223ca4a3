//! Exploration: the thesis matrix over several seeds, one line per run.
//! `cargo run --release -p monitor-proc --example sweep -- [seeds] [filter]`
use monitor_proc::campaign::thesis_scenarios;
use monitor_proc::inprocess::{RunOptions, run};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seeds: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(3);
    let filter = args.get(2).cloned().unwrap_or_default();
    let (mut worst_det, mut worst_mag, mut fa) = (0.0f64, 0.0f64, 0);
    let mut dets = Vec::new();
    for s in thesis_scenarios()
        .into_iter()
        .filter(|s| s.name.contains(&filter))
    {
        for seed in 0..seeds {
            let sc = shared_types::Scenario {
                seed: s.seed + seed,
                ..s.clone()
            };
            let r = run(&sc, RunOptions::default()).report;
            let f = r.faults.first();
            let det = f.and_then(|f| f.detection_time_s);
            let mag = f.and_then(|f| f.magnitude_error_pp);
            fa += r.false_alarms;
            if let Some(d) = det {
                worst_det = worst_det.max(d);
                dets.push(d);
            }
            if let Some(m) = mag {
                worst_mag = worst_mag.max(m);
            }
            println!(
                "{:<24} seed {:>3} det {:>8} iso {} mag {:>6} fa {} rms {:.3} max {:.3} ret {:.3} done {}",
                r.scenario,
                sc.seed,
                det.map_or("-".into(), |d| format!("{d:.3}")),
                f.map_or(0, |f| f.isolated_motor),
                mag.map_or("-".into(), |m| format!("{m:.2}")),
                r.false_alarms,
                r.tracking.pos_rms_m,
                r.tracking.pos_max_err_m,
                r.tracking.return_error_m,
                r.tracking.mission_completed
            );
        }
    }
    dets.sort_by(f64::total_cmp);
    println!(
        "worst detection {worst_det:.3} s, median {:.3} s, worst magnitude {worst_mag:.2} pp, false alarms {fa}",
        dets.get(dets.len() / 2).copied().unwrap_or(0.0)
    );
}
