//! `monitor-proc run`: one scenario in one of the three modes, its folder written, its summary
//! printed.

use crate::artifacts;
use crate::inprocess::{self, RunOptions};
use crate::pipeline::{self, LaunchOptions};
use crate::report::Report;
use anyhow::{Context, Result, bail};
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

/// How a run ended, as the exit status of `monitor-proc run` says it (docs/ARCHITECTURE.md §5).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// 0: complete, every process ended cleanly, every fault detected on its motor, no false
    /// alarm, no crash.
    Clean,
    /// 1: stopped by the user (Ctrl-C, SIGTERM) before the end.
    Interrupted,
    /// 3: the flight went wrong: it crashed, a fault was missed or declared on another motor
    /// first, or a false alarm was raised.
    FlightWrong,
    /// 4: a process failed (died, was killed, exited non-zero or did not stop).
    ProcessFailed,
}

impl Verdict {
    /// Judge a run from its report and how its processes ended.
    pub fn of(r: &Report, processes_ok: bool, interrupted: bool) -> Self {
        let flight_ok = !r.tracking.crashed
            && r.false_alarms == 0
            && r.faults.iter().all(|f| f.detected && f.isolation_correct);
        if !processes_ok {
            Self::ProcessFailed
        } else if interrupted || !r.complete {
            Self::Interrupted
        } else if !flight_ok {
            Self::FlightWrong
        } else {
            Self::Clean
        }
    }

    /// The exit status (2 is left to errors before the run: bad input, a refused domain).
    pub fn code(self) -> u8 {
        match self {
            Self::Clean => 0,
            Self::Interrupted => 1,
            Self::FlightWrong => 3,
            Self::ProcessFailed => 4,
        }
    }

    /// The worse of two (for a campaign).
    pub fn worst(self, o: Self) -> Self {
        let rank = |v: Self| match v {
            Self::Clean => 0,
            Self::FlightWrong => 1,
            Self::Interrupted => 2,
            Self::ProcessFailed => 3,
        };
        if rank(o) > rank(self) { o } else { self }
    }
}

/// Fly the request, write the run folder; returns the report and the run's verdict.
pub fn run(req: &RunRequest, stop: &AtomicBool) -> Result<(Report, Verdict)> {
    let (s, text) = load(req.scenario.as_deref())?;
    let out = &req.launch.out;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    // The scenario as flown, for the record and for the child processes.
    let scenario_file = out.join("scenario.toml");
    std::fs::write(&scenario_file, text)
        .with_context(|| format!("writing {}", scenario_file.display()))?;
    match req.mode.pipeline() {
        None => {
            if req.launch.mavlink.is_some() {
                bail!(
                    "--mavlink needs the four processes (--mode realtime or lockstep): a ground station follows a flight as it flies"
                );
            }
            if req.launch.foxglove.is_some() {
                bail!(
                    "--foxglove needs the four processes (--mode realtime or lockstep): it serves a flight as it flies (use --mcap for a file to open afterwards)"
                );
            }
            let opts = RunOptions {
                timeseries: req.timeseries.then(|| out.join("timeseries.csv")),
                flight_log: req.launch.flight_log.then(|| out.join("flight.csv")),
                mcap: req.launch.mcap.then(|| out.join(crate::foxglove::FILE)),
                ..RunOptions::default()
            };
            let o = inprocess::run(&s, opts);
            artifacts::write_run(out, &o.report, o.scorer.records(), &[])?;
            let v = Verdict::of(&o.report, true, false);
            Ok((o.report, v))
        }
        Some(mode) => {
            let opts = LaunchOptions {
                mode,
                timeseries: req.timeseries,
                ..req.launch.clone()
            };
            let o = pipeline::run(&s, &scenario_file, &opts, stop)?;
            artifacts::write_run(out, &o.report, o.scorer.records(), &o.curves())?;
            let v = Verdict::of(&o.report, o.processes_ok, o.interrupted);
            Ok((o.report, v))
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
            "  {:<16} pid {:>7}  {:<20} resident {} kB -> {} kB{}",
            p.name,
            p.pid,
            p.exit,
            p.rss_start_kb,
            p.rss_end_kb,
            p.stats.as_ref().map_or(String::new(), |s| format!(
                "  CPU {:.1} % of a core, polling {:.1} %",
                s.cpu_pct(),
                s.polling_pct()
            ))
        );
    }
    println!(
        "  report: {} (and report.html beside it)",
        out.join("report.json").display()
    );
}
