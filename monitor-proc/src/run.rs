//! `monitor-proc run`: one scenario in one of the three modes, its folder written, its summary
//! printed.

use crate::artifacts;
use crate::inprocess::{self, RunOptions};
use crate::pipeline::{self, LaunchOptions};
use crate::report::Report;
use anyhow::{Context, Result};
use shared_types::Scenario;
use shared_types::cli::PipelineMode;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

/// How a scenario is flown.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum RunMode {
    /// Four processes paced by the wall clock.
    Realtime,
    /// Four processes, the plant waits for the pipeline (as fast as possible).
    Lockstep,
    /// One thread, no processes (fast, deterministic).
    Inprocess,
}

impl RunMode {
    /// The pipeline mode of a multi-process run; `None` in-process.
    pub fn pipeline(self) -> Option<PipelineMode> {
        match self {
            Self::Realtime => Some(PipelineMode::Realtime),
            Self::Lockstep => Some(PipelineMode::Lockstep),
            Self::Inprocess => None,
        }
    }

    /// Lower-case name, as in report.json.
    pub fn name(self) -> &'static str {
        match self {
            Self::Realtime => "realtime",
            Self::Lockstep => "lockstep",
            Self::Inprocess => "inprocess",
        }
    }
}

/// A scenario file's contents, or the built-in default.
pub fn load(path: Option<&Path>) -> Result<(Scenario, String)> {
    Ok(match path {
        Some(p) => {
            let s = Scenario::from_file(p)?;
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            (s, text)
        }
        None => (
            Scenario::builtin_default(),
            shared_types::scenario::BUILTIN_DEFAULT.to_string(),
        ),
    })
}

/// One run as the command line asks for it.
#[derive(Debug, Clone)]
pub struct RunRequest {
    /// Scenario file (the built-in default without).
    pub scenario: Option<PathBuf>,
    /// Mode.
    pub mode: RunMode,
    /// Launch options of a multi-process run (their `mode` is set from `mode`).
    pub launch: LaunchOptions,
    /// Write timeseries.csv.
    pub timeseries: bool,
}

/// Fly the request, write the run folder; returns the report and whether every process ended
/// well.
pub fn run(req: &RunRequest, stop: &AtomicBool) -> Result<(Report, bool)> {
    let (s, text) = load(req.scenario.as_deref())?;
    let out = &req.launch.out;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    // The scenario as flown, for the record and for the child processes.
    let scenario_file = out.join("scenario.toml");
    std::fs::write(&scenario_file, text)
        .with_context(|| format!("writing {}", scenario_file.display()))?;
    match req.mode.pipeline() {
        None => {
            let o = inprocess::run(&s, RunOptions::default());
            artifacts::write_run(out, &o.report, o.scorer.records(), &[], req.timeseries)?;
            Ok((o.report, true))
        }
        Some(mode) => {
            let opts = LaunchOptions {
                mode,
                ..req.launch.clone()
            };
            let o = pipeline::run(&s, &scenario_file, &opts, stop)?;
            artifacts::write_run(
                out,
                &o.report,
                o.scorer.records(),
                &o.curves(),
                req.timeseries,
            )?;
            Ok((o.report, o.ok))
        }
    }
}

/// Print a run's summary: faults, false alarms, tracking, latency, processes.
pub fn print_summary(r: &Report, out: &Path) {
    println!(
        "{} ({}, seed {}): {}",
        r.scenario,
        r.mode,
        r.seed,
        if r.complete { "complete" } else { "INCOMPLETE" }
    );
    for f in &r.faults {
        match f.detection_time_s {
            Some(t) => println!(
                "  motor {} {}: detected after {:.3} s, isolated to motor {}, magnitude {:.3} (true {:.3}, error {:.2} pp)",
                f.motor,
                f.kind,
                t,
                f.isolated_motor,
                f.magnitude_est.unwrap_or(0.0),
                f.magnitude_true,
                f.magnitude_error_pp.unwrap_or(0.0)
            ),
            None => println!("  motor {} {}: NOT detected", f.motor, f.kind),
        }
    }
    let t = &r.tracking;
    println!(
        "  false alarms {}; tracking RMS {:.3} m, max {:.3} m, back at start {} ({:.3} m); flight {}",
        r.false_alarms,
        t.pos_rms_m,
        t.pos_max_err_m,
        t.mission_completed,
        t.return_error_m,
        t.outcome()
    );
    if r.mode != "inprocess" {
        let l = &r.latency_ns;
        let us = |v: u64| v as f64 / 1e3;
        for (name, s) in [
            ("detection loop", &l.detection_loop),
            ("control loop", &l.control_loop),
            ("end to end", &l.end_to_end),
        ] {
            println!(
                "  {name:<15} p50 {:>7.1} µs  p99 {:>7.1} µs  p99.9 {:>7.1} µs  max {:>8.1} µs  ({} samples)",
                us(s.p50),
                us(s.p99),
                us(s.p999),
                us(s.max),
                s.count
            );
        }
        println!(
            "  deadline misses {}; samples sent {}, lost {}, rejected {}",
            r.deadline_misses, r.samples.sensor_sent, r.samples.lost, r.samples.rejected
        );
    }
    for n in &r.notes {
        println!("  note: {n}");
    }
    for p in &r.processes {
        println!(
            "  {:<16} pid {:>7}  {:<20} resident {} kB -> {} kB",
            p.name, p.pid, p.exit, p.rss_start_kb, p.rss_end_kb
        );
    }
    println!(
        "  report: {} (and report.html beside it)",
        out.join("report.json").display()
    );
}
