//! `monitor-proc bench-scaling`: N vehicles at once (N monitors, each with its own plant,
//! controller and FDI under its own domain) in realtime, for N = 1..=MAX_N; the detection-loop
//! percentiles (median of the vehicles' p50, worst p99.9 and max), deadline misses and lost
//! samples per N, and the largest N that stays within budget.

use super::{bench_scenario, machine, us};
use crate::report::Report;
use anyhow::{Context, Result};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};

/// What the vehicles of one N gave.
#[derive(Debug, Default)]
struct Row {
    p50s: Vec<u64>,
    p999: u64,
    max: u64,
    misses: u64,
    lost: u64,
    failed: usize,
}

impl Row {
    fn add(&mut self, r: &Report, success: bool) {
        let d = &r.latency_ns.detection_loop;
        self.p50s.push(d.p50);
        self.p999 = self.p999.max(d.p999);
        self.max = self.max.max(d.max);
        self.misses += r.deadline_misses;
        self.lost += r.samples.lost;
        if !success {
            self.failed += 1;
        }
    }

    fn median_p50(&mut self) -> u64 {
        self.p50s.sort_unstable();
        self.p50s.get(self.p50s.len() / 2).copied().unwrap_or(0)
    }

    fn in_budget(&self) -> bool {
        self.failed == 0 && self.p999 < 1_000_000 && self.misses == 0
    }
}

/// Run the bench; prints one row per N.
pub fn run(
    max_n: usize,
    duration_s: f64,
    rt: bool,
    scenario: Option<&Path>,
    out: &Path,
    stop: &AtomicBool,
) -> Result<()> {
    let s = bench_scenario(scenario, duration_s)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let file = out.join("scenario.toml");
    std::fs::write(&file, s.to_toml()).with_context(|| format!("writing {}", file.display()))?;
    let exe = std::env::current_exe()?;
    println!("machine: {}", machine());
    println!(
        "{} for {duration_s} s realtime per vehicle, 4 processes per vehicle{}",
        s.name,
        if rt { ", --rt" } else { "" }
    );
    println!(
        "{:>2} {:>9} | {:>10} {:>12} {:>11} | {:>7} {:>5} {:>8}",
        "N", "processes", "p50 µs", "p99.9 µs", "max µs", "misses", "lost", "in budget"
    );
    let mut best = 0;
    for n in 1..=max_n {
        let mut children = Vec::new();
        for v in 0..n {
            let dir = out.join(format!("n{n}")).join(format!("v{v}"));
            std::fs::create_dir_all(&dir)?;
            let mut c = std::process::Command::new(&exe);
            c.args(["run", "--quiet", "--no-timeseries", "--domain"])
                .arg(format!("sc{}n{n}v{v}", std::process::id()))
                .arg("--scenario")
                .arg(&file)
                .arg("--out")
                .arg(&dir)
                .stdout(std::process::Stdio::null());
            if rt {
                c.arg("--rt");
            }
            children.push((dir, c.spawn().context("starting a vehicle")?));
        }
        let mut row = Row::default();
        for (dir, mut child) in children {
            let st = child.wait()?;
            let path = dir.join("report.json");
            match std::fs::read_to_string(&path)
                .ok()
                .and_then(|t| serde_json::from_str::<Report>(&t).ok())
            {
                Some(r) => row.add(&r, st.success()),
                None => row.failed += 1,
            }
        }
        let ok = row.in_budget();
        if ok && best == n - 1 {
            best = n;
        }
        println!(
            "{n:>2} {:>9} | {:>10.1} {:>12.1} {:>11.1} | {:>7} {:>5} {:>8}{}",
            4 * n,
            us(row.median_p50()),
            us(row.p999),
            us(row.max),
            row.misses,
            row.lost,
            if ok { "yes" } else { "no" },
            if row.failed > 0 {
                format!("  ({} vehicle(s) failed)", row.failed)
            } else {
                String::new()
            }
        );
        if stop.load(Relaxed) {
            break;
        }
    }
    println!(
        "largest N with detection-loop p99.9 < 1 ms and no deadline miss: {best}{}",
        if best == 0 { " (none)" } else { "" }
    );
    println!("p50 is the median of the vehicles' medians; p99.9 and max are the worst vehicle's");
    Ok(())
}
