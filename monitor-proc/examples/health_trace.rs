//! Exploration: fly a scenario in-process and print every `STEP`-th tick of a time window: true
//! W, the FDI's W, γ̂, rate residuals against thresholds, mask, and the throttles.
//! `cargo run --release -p monitor-proc --example health_trace -- SCENARIO.toml FROM_S TO_S [STEP]`
use monitor_proc::inprocess::{RunOptions, run};
use shared_types::Scenario;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let s = Scenario::from_file(std::path::Path::new(&a[1])).unwrap_or_else(|e| panic!("{e}"));
    let from: f64 = a.get(2).and_then(|x| x.parse().ok()).unwrap_or(0.0);
    let to: f64 = a.get(3).and_then(|x| x.parse().ok()).unwrap_or(f64::MAX);
    let step: u64 = a.get(4).and_then(|x| x.parse().ok()).unwrap_or(1);
    let out = run(
        &s,
        RunOptions {
            keep_streams: true,
            ..RunOptions::default()
        },
    );
    let f3 = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:+.3}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    for (r, (h, c)) in out
        .scorer
        .records()
        .iter()
        .zip(out.healths.iter().zip(&out.commands))
    {
        let t = r.tick as f64 * 1e-3;
        if t < from || t > to || r.tick % step != 0 {
            continue;
        }
        println!(
            "t {t:7.3} z {:+.3} Wt [{}] W [{}] g [{}] r [{}] d [{}] dw {:.3} mask {} k {:08b} thr {:?} ph {} srpm {:.0} yaw {:+.3}",
            -r.pos[2],
            f3(&r.w_true.map(f64::from)),
            f3(&h.health_w),
            f3(&h.gamma),
            f3(&h.residual_radps),
            f3(&h.threshold_radps),
            h.health_delta,
            h.declared(),
            h.kind,
            c.throttle,
            h.phase,
            h.stuck_rpm,
            r.att[2]
        );
    }
}
