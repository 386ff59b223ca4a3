//! Exploration: print health samples where the fault mask changes, and a window around it.
//! `cargo run --release -p monitor-proc --example trace -- SCENARIO_NAME [seed]`
use monitor_proc::campaign::thesis_scenarios;
use monitor_proc::inprocess::{RunOptions, run};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).cloned().unwrap_or("sudden-m1-normal".into());
    let mut s = thesis_scenarios()
        .into_iter()
        .find(|s| s.name == name)
        .expect("scenario");
    if let Some(seed) = args.get(2).and_then(|x| x.parse().ok()) {
        s.seed = seed;
    }
    let out = run(
        &s,
        RunOptions {
            keep_streams: true,
            ..RunOptions::default()
        },
    );
    let mut prev = 0u8;
    for (i, h) in out.healths.iter().enumerate() {
        if h.fault_mask != prev {
            for j in i.saturating_sub(6)..(i + 4).min(out.healths.len()) {
                let h = &out.healths[j];
                let c = &out.commands[j];
                println!(
                    "t {:.3} mask {:04b} ph {} r [{:+.3} {:+.3} {:+.3}] d [{:.3} {:.3} {:.3}] W [{:.3} {:.3} {:.3} {:.3}] dw {:.3} g [{:.3} {:.3} {:.3} {:.3}] thr {:?} sat {}",
                    h.tick as f64 * 1e-3,
                    h.fault_mask,
                    h.phase,
                    h.residual_radps[0],
                    h.residual_radps[1],
                    h.residual_radps[2],
                    h.threshold_radps[0],
                    h.threshold_radps[1],
                    h.threshold_radps[2],
                    h.health_w[0],
                    h.health_w[1],
                    h.health_w[2],
                    h.health_w[3],
                    h.health_delta,
                    h.gamma[0],
                    h.gamma[1],
                    h.gamma[2],
                    h.gamma[3],
                    c.throttle,
                    c.saturated
                );
            }
            println!("--");
            prev = h.fault_mask;
        }
    }
    println!("{}", serde_json::to_string(&out.report.faults).unwrap());
}
