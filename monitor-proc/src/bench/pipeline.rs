//! `monitor-proc bench`: the default disturbed scenario through all four processes in realtime,
//! once per wake-up strategy, with and without `--rt`; then once in lockstep for its speed.
//! Each run's report and histograms go to `DIR/<config>/`.

use super::handoff::{self, Spread};
use super::{bench_scenario, load, machine, us};
use crate::artifacts;
use crate::inprocess::{self, RunOptions};
use crate::pipeline::{self, LaunchOptions};
use crate::report::LatencySummary;
use anyhow::{Context, Result};
use shared_types::cli::PipelineMode;
use shared_types::transport::{Wake, Wakes};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};

/// Whether to run with `--rt`, without, or both.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum RtChoice {
    /// Ordinary scheduling only.
    Off,
    /// --rt only.
    On,
    /// Both, side by side.
    Both,
}

impl RtChoice {
    fn settings(self) -> &'static [bool] {
        match self {
            Self::Off => &[false],
            Self::On => &[true],
            Self::Both => &[false, true],
        }
    }
}

/// `FDI[+controller CONTROLLER][-rt]`, the controller named only when not `event`.
fn config_name(w: &Wakes, rt: bool) -> String {
    let controller = if w.controller == Wake::Event {
        String::new()
    } else {
        format!("+controller-{}", w.controller.to_arg())
    };
    format!(
        "{}{controller}{}",
        w.fdi.to_arg(),
        if rt { "-rt" } else { "" }
    )
    .replace(':', "-")
}

/// The FDI's CPU and polling share of a core, `CPU / polling`.
fn fdi_cpu(r: &crate::report::Report) -> String {
    r.processes
        .iter()
        .find(|p| p.name == "fdi-proc")
        .and_then(|p| p.stats.as_ref())
        .map_or("-".into(), |s| {
            format!("{:.1} / {:.1}", s.cpu_pct(), s.polling_pct())
        })
}

fn cells(l: &LatencySummary) -> String {
    format!(
        "{:>7.1} {:>7.1} {:>8.1} {:>8.1}",
        us(l.p50),
        us(l.p99),
        us(l.p999),
        us(l.max)
    )
}

/// Run the bench; prints one row per configuration.
pub fn run(
    duration_s: f64,
    wakes: &[Wakes],
    rt: RtChoice,
    scenario: Option<&Path>,
    out: &Path,
    stop: &AtomicBool,
) -> Result<bool> {
    let s = bench_scenario(scenario, duration_s)?;
    println!("machine: {}", machine());
    println!(
        "scenario: {} for {duration_s} s realtime, four processes on this machine",
        s.name
    );
    println!(
        "{:<22} | {:>34} | {:>34} | {:>34} | {:>6} {:>5} | {:>19}",
        "configuration",
        "detection loop p50/p99/p99.9/max µs",
        "control loop p50/p99/p99.9/max µs",
        "end to end p50/p99/p99.9/max µs",
        "misses",
        "lost",
        "FDI CPU / polling %"
    );
    let before = super::probe::run(duration_s, stop);
    let mut misses_per_min = Vec::new();
    let configs = rt
        .settings()
        .iter()
        .flat_map(|&rt| wakes.iter().map(move |&w| (w, rt)));
    for (n, (wake, rt)) in configs.enumerate() {
        let name = config_name(&wake, rt);
        let opts = LaunchOptions {
            wake,
            rt,
            ..LaunchOptions::new(
                PipelineMode::Realtime,
                format!("bench{}{n}", std::process::id()),
                out.join(&name),
            )
        };
        if let Some(r) = run_config(&s, &name, &opts, stop)? {
            misses_per_min.push((name, super::probe::per_min(r.deadline_misses, duration_s)));
        }
        if stop.load(Relaxed) {
            return Ok(false);
        }
    }
    let after = super::probe::run(duration_s, stop);
    print_floor(&before, &after, &misses_per_min);
    lockstep_speed(scenario, out, stop)?;
    Ok(true)
}

/// Fly one configuration into `opts.out` and print its row; its report, or `None` when it could
/// not run here (pure spinning at real-time priority starves the monitor on two cores): a
/// result, not a reason to stop.
fn run_config(
    s: &shared_types::Scenario,
    name: &str,
    opts: &LaunchOptions,
    stop: &AtomicBool,
) -> Result<Option<crate::report::Report>> {
    let dir = &opts.out;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let file = dir.join("scenario.toml");
    std::fs::write(&file, s.to_toml())?;
    let outcome = pipeline::run(s, &file, opts, stop)?;
    artifacts::write_run(
        dir,
        &outcome.report,
        outcome.scorer.records(),
        &outcome.curves(),
    )?;
    let r = outcome.report;
    if !outcome.ok {
        println!("{name:<22} | FAILED: {}", r.notes.join("; "));
        return Ok(None);
    }
    let l = &r.latency_ns;
    println!(
        "{:<22} | {} | {} | {} | {:>6} {:>5} | {:>19}",
        name,
        cells(&l.detection_loop),
        cells(&l.control_loop),
        cells(&l.end_to_end),
        r.deadline_misses,
        r.samples.lost,
        fdi_cpu(&r)
    );
    Ok(Some(r))
}

/// The platform's timer before and after, and each configuration's misses against it.
fn print_floor(
    before: &super::probe::Probe,
    after: &super::probe::Probe,
    misses: &[(String, f64)],
) {
    use super::probe::row;
    println!(
        "platform floor: one SCHED_FIFO thread, memory locked, waking every 1 ms, {:.0} s before and after",
        before.duration_s
    );
    println!("{}", row("timer before", before));
    println!("{}", row("timer after", after));
    let floor = before.late_1ms_per_min().max(after.late_1ms_per_min());
    for (name, m) in misses {
        println!(
            "{name:<22} | deadline misses {m:.1}/min against the timer's {floor:.1}/min late by ≥ 1 ms{}",
            if *m <= floor {
                ""
            } else {
                "  (more than the platform)"
            }
        );
    }
}

/// 60 s of the scenario through the four processes in lockstep, and in one thread.
fn lockstep_speed(scenario: Option<&Path>, out: &Path, stop: &AtomicBool) -> Result<()> {
    let dir = out.join("lockstep");
    std::fs::create_dir_all(&dir)?;
    let file = dir.join("scenario.toml");
    let mut ls = load(scenario)?;
    ls.duration_s = 60.0;
    std::fs::write(&file, ls.to_toml())?;
    let opts = LaunchOptions::new(
        PipelineMode::Lockstep,
        format!("bench{}ls", std::process::id()),
        &dir,
    );
    let t0 = std::time::Instant::now();
    let outcome = pipeline::run(&ls, &file, &opts, stop)?;
    let wall = t0.elapsed().as_secs_f64();
    artifacts::write_json(&dir.join("report.json"), &outcome.report)?;
    let t1 = std::time::Instant::now();
    let _ = inprocess::run(&ls, RunOptions::default());
    let wall_in = t1.elapsed().as_secs_f64();
    println!(
        "lockstep, four processes: 60 s simulated in {wall:.2} s = {:.1}× real time ({:.0} ticks/s, start-up and report included); in-process: {wall_in:.3} s = {:.0}× real time",
        60.0 / wall,
        60_000.0 / wall,
        60.0 / wall_in
    );
    lockstep_floor(stop)
}

/// The hand-offs of 60 s of lockstep with no flight code ([`handoff`]), placed and unplaced.
fn lockstep_floor(stop: &AtomicBool) -> Result<()> {
    const TICKS: u64 = 60_000;
    for spread in [Spread::Placed, Spread::Unplaced] {
        let wall = handoff::measure(TICKS, spread, stop)?;
        println!(
            "lockstep floor, {:<8}: the same hand-offs with no flight code, 60,000 ticks in {wall:.2} s = {:.1} µs a tick = {:.0}× real time",
            spread.name(),
            wall * 1e6 / TICKS as f64,
            60.0 / wall
        );
    }
    Ok(())
}
