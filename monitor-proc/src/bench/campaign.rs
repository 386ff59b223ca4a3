//! `monitor-proc bench-campaign`: the thesis campaign in-process and in lockstep, once per
//! number of scenarios flown at once, in one run; prints wall time and speed-up against one at
//! a time (docs/ARCHITECTURE.md §7).

use crate::campaign::{self, CampaignOptions};
use crate::run::RunMode;
use anyhow::Result;
use shared_types::transport::Wakes;
use std::path::Path;
use std::sync::atomic::AtomicBool;

/// One campaign's wall time.
struct Timed {
    mode: RunMode,
    jobs: usize,
    wall_s: f64,
}

/// Fly the thesis matrix in each of `modes` with each of `jobs`; print the table.
pub fn run(modes: &[RunMode], jobs: &[usize], out: &Path, stop: &AtomicBool) -> Result<bool> {
    let list = campaign::thesis_scenarios();
    let simulated: f64 = list.iter().map(|s| s.duration_s).sum();
    let mut rows = Vec::new();
    for &mode in modes {
        for &j in jobs {
            let dir = out.join(format!("{}-jobs{j}", mode.name()));
            let o = CampaignOptions {
                mode,
                timeseries: false,
                wake: Wakes::DEFAULT,
                jobs: j,
            };
            let t0 = std::time::Instant::now();
            let verdict = campaign::run_campaign(&list, &dir, o, stop)?;
            let wall_s = t0.elapsed().as_secs_f64();
            if verdict.code() != 0 {
                println!(
                    "{} with {j} at once: not clean (exit {})",
                    mode.name(),
                    verdict.code()
                );
            }
            rows.push(Timed {
                mode,
                jobs: j,
                wall_s,
            });
        }
    }
    println!("machine: {}", super::machine());
    println!(
        "thesis campaign: {} scenarios, {simulated:.0} s simulated, each with its report.html",
        list.len()
    );
    println!(
        "{:<10} {:>8} {:>10} {:>14} {:>10}",
        "mode", "at once", "wall s", "× real time", "speed-up"
    );
    for r in &rows {
        let one = rows
            .iter()
            .find(|b| b.mode == r.mode && b.jobs == 1)
            .map_or(f64::NAN, |b| b.wall_s);
        println!(
            "{:<10} {:>8} {:>10.1} {:>14.0} {:>10.2}",
            r.mode.name(),
            r.jobs,
            r.wall_s,
            simulated / r.wall_s,
            one / r.wall_s
        );
    }
    Ok(true)
}
