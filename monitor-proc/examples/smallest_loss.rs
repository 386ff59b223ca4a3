//! Smallest detectable loss: step losses of decreasing size on each motor in the
//! disturbed condition (thesis Table 5.1) over ten seeds, in-process; the smallest loss that is
//! detected and isolated in every run with no false alarm.
//! `cargo run --release -p monitor-proc --example smallest_loss -- [seeds] [floor_w] [k_sigma_w]
//! [k_sigma_rate]` (the optional ones override the FDI's tuning, for studies).
use monitor_proc::campaign::DISTURBED;
use monitor_proc::inprocess::{RunOptions, run};
use shared_types::Scenario;

fn main() {
    let seeds: u64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(10);
    let arg = |i: usize| std::env::args().nth(i).and_then(|s| s.parse::<f64>().ok());
    let mut cfg = fdi_proc::FdiConfig::default();
    if let Some(f) = arg(2) {
        cfg.floor_w = f;
    }
    if let Some(k) = arg(3) {
        cfg.k_sigma_w = k;
    }
    if let Some(k) = arg(4) {
        cfg.k_sigma_rate = k;
    }
    let opts = RunOptions {
        fdi_config: Some(cfg),
        ..RunOptions::default()
    };
    println!(
        "health threshold floor {} k_sigma {}; rate floor {} rad/s k_sigma {}",
        cfg.floor_w, cfg.k_sigma_w, cfg.floor_rate_radps, cfg.k_sigma_rate
    );
    let losses = [0.10, 0.075, 0.05, 0.04, 0.03, 0.02];
    println!(
        "{:>6} | {:>9} {:>9} {:>12} {:>12} {:>9} {:>6}",
        "loss", "detected", "isolated", "median det s", "worst det s", "false al.", "runs"
    );
    let (mut smallest, mut broken) = (None, false);
    for loss in losses {
        let (mut det, mut iso, mut fa, mut times) = (0, 0, 0, Vec::new());
        let mut n = 0;
        for seed in 0..seeds {
            for motor in 1..=4 {
                let text = format!(
                    "name = \"loss\"\nduration_s = 40.0\nseed = {}\n\n[mission]\nkind = \"square\"\n\n{DISTURBED}\n[[fault]]\nmotor = {motor}\nkind = \"step\"\nstart_s = 20.0\neffectiveness = {}\n",
                    100 + seed,
                    1.0 - loss
                );
                let s = Scenario::from_toml_str(&text, "smallest_loss").expect("valid scenario");
                let r = run(&s, opts.clone()).report;
                n += 1;
                let f = &r.faults[0];
                if f.detected {
                    det += 1;
                    times.push(f.detection_time_s.unwrap_or(0.0));
                }
                if f.isolation_correct {
                    iso += 1;
                }
                fa += r.false_alarms;
            }
        }
        times.sort_by(f64::total_cmp);
        let median = times.get(times.len() / 2).copied();
        let worst = times.last().copied();
        println!(
            "{:>5.1}% | {det:>6}/{n} {iso:>6}/{n} {:>12} {:>12} {fa:>9} {n:>6}",
            loss * 100.0,
            median.map_or("-".into(), |t| format!("{t:.3}")),
            worst.map_or("-".into(), |t| format!("{t:.3}")),
        );
        // Every larger loss must pass too.
        if det == n && iso == n && fa == 0 && !broken {
            smallest = Some(loss);
        } else {
            broken = true;
        }
    }
    match smallest {
        Some(l) => println!(
            "smallest loss detected and isolated in every run with no false alarm: {:.1} % ({seeds} seeds × 4 motors, disturbed)",
            l * 100.0
        ),
        None => println!("no loss size was detected in every run without a false alarm"),
    }
}
