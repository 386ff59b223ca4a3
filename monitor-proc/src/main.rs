//! `monitor-proc`: runs, campaigns and reports. `run` launches plant, controller and FDI as
//! processes (realtime or lockstep) or flies the libraries in one thread (inprocess).

mod launch;
mod live;
mod payload_bench;
mod transport_bench;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand, ValueEnum};
use monitor_proc::artifacts;
use monitor_proc::campaign::{self, SummaryRow};
use monitor_proc::inprocess::{self, RunOptions};
use shared_types::Scenario;
use shared_types::cli::PipelineMode;
use std::path::{Path, PathBuf};

#[derive(Parser, Debug)]
#[command(
    name = "monitor-proc",
    version,
    about = "quadfdi monitor: fly scenarios, score them, write reports"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Mode {
    /// Four processes paced by the wall clock.
    Realtime,
    /// Four processes, the plant waits for the pipeline (as fast as possible).
    Lockstep,
    /// One thread, no processes (fast, deterministic).
    Inprocess,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum RtChoice {
    /// Ordinary scheduling only.
    Off,
    /// --rt only.
    On,
    /// Both, side by side.
    Both,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Fly one scenario and write DIR/report.json.
    Run {
        /// Scenario file (default: the built-in 60 s square, 20 % loss on motor 1 at 20 s, disturbed).
        #[arg(long)]
        scenario: Option<PathBuf>,
        #[arg(long, value_enum, default_value_t = Mode::Realtime)]
        mode: Mode,
        /// Output folder.
        #[arg(long, default_value = "runs/latest")]
        out: PathBuf,
        /// iceoryx2 domain of the run (default: unique to this monitor process).
        #[arg(long)]
        domain: Option<String>,
        /// Wake-up strategy of every process: event (measured best, see README), spin, hybrid
        /// or hybrid:LEAD_US:WINDOW_US.
        #[arg(long, default_value = "event", value_parser = check_wake)]
        wake: String,
        /// Real-time scheduling for every process (SCHED_FIFO, mlockall, CPU affinity).
        #[arg(long)]
        rt: bool,
        /// Also write every command and health sample to commands.bin / health.bin.
        #[arg(long)]
        record_streams: bool,
        /// No status line while running.
        #[arg(long)]
        quiet: bool,
        /// Extra argument passed to plant-proc (repeatable), e.g. `--plant-arg=--glitch-ticks=5000`.
        #[arg(long, allow_hyphen_values = true)]
        plant_arg: Vec<String>,
        /// Do not write timeseries.csv (one row per tick, ~0.4 MB per simulated second).
        #[arg(long)]
        no_timeseries: bool,
    },
    /// Latency bench: the default disturbed scenario through all four processes in realtime, once
    /// per wake-up strategy, with and without --rt; then once in lockstep for its speed. Prints a
    /// table; each run's report and histograms go to DIR/<config>/.
    Bench {
        /// Realtime duration of each run, s.
        #[arg(long, default_value_t = 60.0)]
        duration_s: f64,
        /// Wake-up strategies to compare.
        #[arg(long, value_delimiter = ',', default_value = "event,hybrid,spin", value_parser = check_wake)]
        wake: Vec<String>,
        /// Run without --rt, with --rt, or both.
        #[arg(long, value_enum, default_value_t = RtChoice::Both)]
        rt: RtChoice,
        /// Scenario (default: the built-in default).
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Output folder.
        #[arg(long, default_value = "runs/bench")]
        out: PathBuf,
    },
    /// Transport comparison: 1 kHz ping-pong of the real SensorSample over iceoryx2, a Unix
    /// datagram socket and an in-process channel, blocking and spinning; percentiles and ratios.
    BenchTransport {
        /// Round trips per configuration.
        #[arg(long, default_value_t = 5000)]
        round_trips: u64,
        /// Working folder (socket files).
        #[arg(long, default_value = "runs/bench-transport")]
        out: PathBuf,
    },
    /// Detection-loop latency against payload size: sensor sample out, real FDI step, health
    /// sample back, over iceoryx2 between two processes at 1 kHz, payloads of 384 B, 1 KiB, 64 KiB.
    BenchPayload {
        /// Round trips per size.
        #[arg(long, default_value_t = 5000)]
        round_trips: u64,
    },
    /// (internal) The echoing side of bench-payload.
    #[command(hide = true)]
    PayloadEcho {
        #[arg(long)]
        domain: String,
        #[arg(long)]
        pad: usize,
        #[arg(long)]
        in_place: bool,
        #[arg(long)]
        n: u64,
    },
    /// Scaling on this machine: N vehicles at once (N monitors, each with its own plant,
    /// controller and FDI under its own domain) in realtime, for N = 1..=MAX_N; prints the
    /// detection-loop percentiles (median of the vehicles' p50, worst p99.9 and max), deadline
    /// misses and lost samples per N, and the largest N that stays within budget.
    BenchScaling {
        /// Largest number of vehicles.
        #[arg(long, default_value_t = 4)]
        max_n: usize,
        /// Realtime duration of each run, s.
        #[arg(long, default_value_t = 20.0)]
        duration_s: f64,
        /// Real-time scheduling for every process.
        #[arg(long)]
        rt: bool,
        /// Scenario (default: the built-in default, shortened to the duration).
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Output folder.
        #[arg(long, default_value = "runs/bench-scaling")]
        out: PathBuf,
    },
    /// (internal) The echoing side of bench-transport.
    #[command(hide = true)]
    TransportEcho {
        #[arg(long, value_enum)]
        kind: transport_bench::Kind,
        #[arg(long, default_value = "")]
        domain: String,
        #[arg(long)]
        spin: bool,
        #[arg(long)]
        dir: PathBuf,
        #[arg(long)]
        n: u64,
    },
    /// Fly many scenarios; write DIR/summary.json, DIR/summary.txt and DIR/<scenario>/report.json.
    Campaign {
        /// Folder of scenario files (*.toml).
        #[arg(long, conflicts_with = "thesis", required_unless_present = "thesis")]
        scenarios: Option<PathBuf>,
        /// The thesis matrix: nominal + sudden LoE ×4 + gradual LoE (ramp, staged) ×4, normal and disturbed.
        #[arg(long)]
        thesis: bool,
        /// inprocess (fast, the default), lockstep (four processes as fast as they go) or
        /// realtime (four processes at 1 kHz wall clock).
        #[arg(long, value_enum, default_value_t = Mode::Inprocess)]
        mode: Mode,
        /// Output folder.
        #[arg(long, default_value = "runs/campaign")]
        out: PathBuf,
        /// Also write each run's timeseries.csv (~0.4 MB per simulated second).
        #[arg(long)]
        timeseries: bool,
        /// Wake-up strategy of the processes (lockstep and realtime).
        #[arg(long, default_value = "event", value_parser = check_wake)]
        wake: String,
    },
}

fn load_dir(dir: &Path) -> Result<Vec<Scenario>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    if files.is_empty() {
        bail!("{}: no *.toml scenario files", dir.display());
    }
    // Validate every file before flying any.
    let scenarios = files
        .iter()
        .map(|f| Scenario::from_file(f))
        .collect::<Result<Vec<_>, _>>()?;
    let mut names: Vec<&str> = scenarios.iter().map(|s| s.name.as_str()).collect();
    names.sort_unstable();
    if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
        bail!(
            "{}: two scenario files share the name '{}'; report folders would collide",
            dir.display(),
            w[0]
        );
    }
    Ok(scenarios)
}

fn main() -> std::process::ExitCode {
    match run(Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("monitor-proc: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}

fn load(path: Option<&Path>) -> Result<Scenario> {
    Ok(match path {
        Some(p) => Scenario::from_file(p)?,
        None => Scenario::builtin_default(),
    })
}

fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<()> {
    let text = serde_json::to_string_pretty(value)?;
    std::fs::write(path, text + "\n").with_context(|| format!("writing {}", path.display()))
}

fn check_wake(s: &str) -> Result<String, String> {
    shared_types::transport::Wake::parse(s).map(|_| s.to_string())
}

fn machine() -> String {
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease").unwrap_or_default();
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .unwrap_or_default()
        .lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split(':').nth(1))
        .unwrap_or("")
        .trim()
        .to_string();
    format!("{cores} cores, {cpu}, Linux {}", kernel.trim())
}

fn bench(
    duration_s: f64,
    wakes: &[String],
    rt: RtChoice,
    scenario: Option<&Path>,
    out: &Path,
) -> Result<std::process::ExitCode> {
    let s = bench_scenario(scenario, duration_s)?;
    let rts: &[bool] = match rt {
        RtChoice::Off => &[false],
        RtChoice::On => &[true],
        RtChoice::Both => &[false, true],
    };
    let stop = shared_types::cli::stop_flag();
    println!("machine: {}", machine());
    println!(
        "scenario: {} for {duration_s} s realtime, four processes on this machine",
        s.name
    );
    println!(
        "{:<22} | {:>34} | {:>34} | {:>34} | {:>6} {:>5}",
        "configuration",
        "detection loop p50/p99/p99.9/max µs",
        "control loop p50/p99/p99.9/max µs",
        "end to end p50/p99/p99.9/max µs",
        "misses",
        "lost"
    );
    let us = |l: &monitor_proc::report::LatencySummary| {
        format!(
            "{:>7.1} {:>7.1} {:>8.1} {:>8.1}",
            l.p50 as f64 / 1e3,
            l.p99 as f64 / 1e3,
            l.p999 as f64 / 1e3,
            l.max as f64 / 1e3
        )
    };
    let mut rows = Vec::new();
    for &rt in rts {
        for wake in wakes {
            let name = format!("{}{}", wake.replace(':', "-"), if rt { "-rt" } else { "" });
            let dir = out.join(&name);
            std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
            let file = dir.join("scenario.toml");
            std::fs::write(&file, s.to_toml())?;
            let opts = launch::LaunchOptions {
                mode: PipelineMode::Realtime,
                domain: format!("bench{}{}", std::process::id(), rows.len()),
                wake: wake.clone(),
                rt,
                out: dir.clone(),
                record_streams: false,
                status: false,
                plant_args: Vec::new(),
            };
            let outcome = launch::run(&s, &file, &opts, &stop)?;
            artifacts::write_run(
                &dir,
                &outcome.report,
                outcome.scorer.records(),
                &outcome.curves(),
                false,
            )?;
            let r = outcome.report;
            if !outcome.ok {
                // A configuration that cannot run here (pure spinning at real-time priority
                // starves the monitor on two cores) is a result, not a reason to stop.
                println!("{name:<22} | FAILED: {}", r.notes.join("; "));
                continue;
            }
            let l = &r.latency_ns;
            println!(
                "{:<22} | {} | {} | {} | {:>6} {:>5}",
                name,
                us(&l.detection_loop),
                us(&l.control_loop),
                us(&l.end_to_end),
                r.deadline_misses,
                r.samples.lost
            );
            rows.push(r);
            if stop.load(std::sync::atomic::Ordering::Relaxed) {
                return Ok(std::process::ExitCode::FAILURE);
            }
        }
    }
    // Lockstep speed.
    let dir = out.join("lockstep");
    std::fs::create_dir_all(&dir)?;
    let file = dir.join("scenario.toml");
    let mut ls = load(scenario)?;
    ls.duration_s = 60.0;
    std::fs::write(&file, ls.to_toml())?;
    let opts = launch::LaunchOptions {
        mode: PipelineMode::Lockstep,
        domain: format!("bench{}ls", std::process::id()),
        wake: "event".into(),
        rt: false,
        out: dir.clone(),
        record_streams: false,
        status: false,
        plant_args: Vec::new(),
    };
    let t0 = std::time::Instant::now();
    let outcome = launch::run(&ls, &file, &opts, &stop)?;
    let wall = t0.elapsed().as_secs_f64();
    write_json(&dir.join("report.json"), &outcome.report)?;
    let t1 = std::time::Instant::now();
    let _ = inprocess::run(&ls, RunOptions::default());
    let wall_in = t1.elapsed().as_secs_f64();
    println!(
        "lockstep, four processes: 60 s simulated in {wall:.2} s = {:.1}× real time ({:.0} ticks/s); in-process: {wall_in:.3} s = {:.0}× real time",
        60.0 / wall,
        60_000.0 / wall,
        60.0 / wall_in
    );
    Ok(std::process::ExitCode::SUCCESS)
}

/// The bench scenario: `scenario` (or the default) cut to `duration_s`, keeping the faults within.
fn bench_scenario(scenario: Option<&Path>, duration_s: f64) -> Result<Scenario> {
    let mut s = load(scenario)?;
    s.duration_s = duration_s;
    s.faults.retain(|f| f.start_s < duration_s);
    s.mission.takeoff_at_s = s.mission.takeoff_at_s.min(duration_s / 2.0);
    s.validate("bench scenario")?;
    Ok(s)
}

fn bench_scaling(
    max_n: usize,
    duration_s: f64,
    rt: bool,
    scenario: Option<&Path>,
    out: &Path,
) -> Result<std::process::ExitCode> {
    let s = bench_scenario(scenario, duration_s)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let file = out.join("scenario.toml");
    std::fs::write(&file, s.to_toml()).with_context(|| format!("writing {}", file.display()))?;
    let exe = std::env::current_exe()?;
    println!("machine: {}", machine());
    println!(
        "{} for {duration_s} s realtime per vehicle, {} processes per vehicle{}",
        s.name,
        4,
        if rt { ", --rt" } else { "" }
    );
    println!(
        "{:>2} {:>9} | {:>10} {:>12} {:>11} | {:>7} {:>5} {:>8}",
        "N", "processes", "p50 µs", "p99.9 µs", "max µs", "misses", "lost", "in budget"
    );
    let stop = shared_types::cli::stop_flag();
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
        let (mut p50s, mut p999, mut max, mut misses, mut lost, mut failed) =
            (Vec::new(), 0u64, 0u64, 0u64, 0u64, 0);
        for (dir, mut child) in children {
            let st = child.wait()?;
            let text = std::fs::read_to_string(dir.join("report.json")).unwrap_or_default();
            let Ok(r) = serde_json::from_str::<serde_json::Value>(&text) else {
                failed += 1;
                continue;
            };
            if !st.success() {
                failed += 1;
            }
            let d = &r["latency_ns"]["detection_loop"];
            p50s.push(d["p50"].as_u64().unwrap_or(0));
            p999 = p999.max(d["p999"].as_u64().unwrap_or(0));
            max = max.max(d["max"].as_u64().unwrap_or(0));
            misses += r["deadline_misses"].as_u64().unwrap_or(0);
            lost += r["samples"]["lost"].as_u64().unwrap_or(0);
        }
        p50s.sort_unstable();
        let median = p50s.get(p50s.len() / 2).copied().unwrap_or(0);
        let ok = failed == 0 && p999 < 1_000_000 && misses == 0;
        if ok && best == n - 1 {
            best = n;
        }
        println!(
            "{n:>2} {:>9} | {:>10.1} {:>12.1} {:>11.1} | {misses:>7} {lost:>5} {:>8}{}",
            4 * n,
            median as f64 / 1e3,
            p999 as f64 / 1e3,
            max as f64 / 1e3,
            if ok { "yes" } else { "no" },
            if failed > 0 {
                format!("  ({failed} vehicle(s) failed)")
            } else {
                String::new()
            }
        );
        if stop.load(std::sync::atomic::Ordering::Relaxed) {
            break;
        }
    }
    println!(
        "largest N with detection-loop p99.9 < 1 ms and no deadline miss: {best}{}",
        if best == 0 { " (none)" } else { "" }
    );
    let p99_tail =
        "p50 is the median of the vehicles' medians; p99.9 and max are the worst vehicle's";
    println!("{p99_tail}");
    Ok(std::process::ExitCode::SUCCESS)
}

fn print_summary(r: &monitor_proc::report::Report, out: &Path) {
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

fn run(cli: Cli) -> Result<std::process::ExitCode> {
    match cli.command {
        Command::Run {
            scenario,
            mode,
            out,
            domain,
            wake,
            rt,
            record_streams,
            quiet,
            plant_arg,
            no_timeseries,
        } => {
            let s = load(scenario.as_deref())?;
            std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
            // The scenario as flown, for the record and for the child processes.
            let scenario_file = out.join("scenario.toml");
            let text = match &scenario {
                Some(p) => std::fs::read_to_string(p)
                    .with_context(|| format!("reading {}", p.display()))?,
                None => shared_types::scenario::BUILTIN_DEFAULT.to_string(),
            };
            std::fs::write(&scenario_file, text)
                .with_context(|| format!("writing {}", scenario_file.display()))?;
            let written =
                |report: &monitor_proc::report::Report, recs, curves: &artifacts::Curves| {
                    artifacts::write_run(&out, report, recs, curves, !no_timeseries)
                };
            let (report, ok) = match mode {
                Mode::Inprocess => {
                    let o = inprocess::run(&s, RunOptions::default());
                    written(&o.report, o.scorer.records(), &[])?;
                    (o.report, true)
                }
                Mode::Realtime | Mode::Lockstep => {
                    let domain = domain.unwrap_or_else(|| format!("run{}", std::process::id()));
                    shared_types::services::validate_domain(&domain).map_err(anyhow::Error::msg)?;
                    let opts = launch::LaunchOptions {
                        mode: if mode == Mode::Lockstep {
                            PipelineMode::Lockstep
                        } else {
                            PipelineMode::Realtime
                        },
                        domain,
                        wake,
                        rt,
                        out: out.clone(),
                        record_streams,
                        status: !quiet,
                        plant_args: plant_arg,
                    };
                    let stop = shared_types::cli::stop_flag();
                    let o = launch::run(&s, &scenario_file, &opts, &stop)?;
                    written(&o.report, o.scorer.records(), &o.curves())?;
                    (o.report, o.ok)
                }
            };
            print_summary(&report, &out);
            Ok(if ok && report.complete {
                std::process::ExitCode::SUCCESS
            } else {
                std::process::ExitCode::FAILURE
            })
        }
        Command::Bench {
            duration_s,
            wake,
            rt,
            scenario,
            out,
        } => bench(duration_s, &wake, rt, scenario.as_deref(), &out),
        Command::BenchTransport { round_trips, out } => {
            println!("machine: {}", machine());
            println!(
                "1 kHz ping-pong, {round_trips} round trips per configuration, {}-byte SensorSample",
                std::mem::size_of::<shared_types::SensorSample>()
            );
            let rows = transport_bench::run(round_trips, &out)?;
            transport_bench::print(&rows);
            Ok(std::process::ExitCode::SUCCESS)
        }
        Command::BenchPayload { round_trips } => {
            println!("machine: {}", machine());
            println!(
                "detection loop in miniature over iceoryx2 (event wake-up, 1 kHz): sensor out, FDI step, health back; {round_trips} round trips per size"
            );
            let rows = payload_bench::run(round_trips)?;
            payload_bench::print(&rows);
            Ok(std::process::ExitCode::SUCCESS)
        }
        Command::PayloadEcho {
            domain,
            pad,
            in_place,
            n,
        } => {
            payload_bench::echo(&domain, pad, in_place, n)?;
            Ok(std::process::ExitCode::SUCCESS)
        }
        Command::BenchScaling {
            max_n,
            duration_s,
            rt,
            scenario,
            out,
        } => bench_scaling(max_n, duration_s, rt, scenario.as_deref(), &out),
        Command::TransportEcho {
            kind,
            domain,
            spin,
            dir,
            n,
        } => {
            transport_bench::echo(kind, &domain, spin, &dir, n)?;
            Ok(std::process::ExitCode::SUCCESS)
        }
        Command::Campaign {
            scenarios,
            thesis,
            mode,
            out,
            timeseries,
            wake,
        } => {
            let list = if thesis {
                campaign::thesis_scenarios()
            } else {
                load_dir(scenarios.as_deref().unwrap_or(Path::new("scenarios")))?
            };
            run_campaign(&list, mode, &out, timeseries, &wake)
        }
    }
}

/// Fly every scenario in `mode`; one folder per scenario (report.json, report.html, and
/// timeseries.csv when asked), then summary.json, summary.txt and summary.html.
fn run_campaign(
    list: &[Scenario],
    mode: Mode,
    out: &Path,
    timeseries: bool,
    wake: &str,
) -> Result<std::process::ExitCode> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let n = list.len();
    let started = std::time::Instant::now();
    let stop = shared_types::cli::stop_flag();
    let bar = indicatif::ProgressBar::new(n as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} {msg} (eta {eta})",
        )
        .map_err(|e| anyhow::anyhow!("progress bar template: {e}"))?,
    );
    let mut reports = Vec::with_capacity(n);
    for (i, s) in list.iter().enumerate() {
        bar.set_message(s.name.clone());
        let dir = out.join(&s.name);
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        // The scenario as flown, for the record (and the child processes' --scenario).
        let file = dir.join("scenario.toml");
        std::fs::write(&file, s.to_toml())
            .with_context(|| format!("writing {}", file.display()))?;
        let report = match mode {
            Mode::Inprocess => {
                let o = inprocess::run(s, RunOptions::default());
                artifacts::write_run(&dir, &o.report, o.scorer.records(), &[], timeseries)?;
                o.report
            }
            Mode::Realtime | Mode::Lockstep => {
                let opts = launch::LaunchOptions {
                    mode: if mode == Mode::Lockstep {
                        PipelineMode::Lockstep
                    } else {
                        PipelineMode::Realtime
                    },
                    domain: format!("camp{}n{i}", std::process::id()),
                    wake: wake.to_string(),
                    rt: false,
                    out: dir.clone(),
                    record_streams: false,
                    status: false,
                    plant_args: Vec::new(),
                };
                let o = launch::run(s, &file, &opts, &stop)?;
                artifacts::write_run(&dir, &o.report, o.scorer.records(), &o.curves(), timeseries)?;
                o.report
            }
        };
        let row = SummaryRow::from_report(&report);
        bar.suspend(|| {
            eprintln!(
                "[{:>3}/{n}] {:<28} detected {:<5} worst detection {:>7} false alarms {} flight {}{}",
                i + 1,
                report.scenario,
                row.all_detected,
                row.detection_time_s
                    .map_or("-".into(), |t| format!("{t:.3} s")),
                row.false_alarms,
                row.outcome,
                if row.flight_ok { "" } else { " (NOT as it should)" }
            )
        });
        bar.inc(1);
        reports.push(report);
        if stop.load(std::sync::atomic::Ordering::Relaxed) {
            bar.abandon_with_message("interrupted");
            eprintln!(
                "campaign interrupted after {} of {n} scenarios; the summary covers those",
                i + 1
            );
            break;
        }
    }
    bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();
    let rows: Vec<SummaryRow> = reports.iter().map(SummaryRow::from_report).collect();
    write_json(&out.join("summary.json"), &rows)?;
    let table = campaign::thesis_table(&reports);
    std::fs::write(out.join("summary.txt"), &table)
        .with_context(|| format!("writing {}", out.display()))?;
    artifacts::write_summary_html(out, &reports, wall, mode_name(mode))?;
    println!("{table}");
    let bad = rows
        .iter()
        .filter(|r| !r.all_detected || r.false_alarms > 0 || !r.flight_ok)
        .count();
    println!(
        "{} scenarios in {wall:.1} s wall time ({} mode); {bad} with a missed fault, a false alarm or a flight that did not end as it should (mission completed; landed after a rotor loss)",
        reports.len(),
        mode_name(mode)
    );
    println!("summary: {}", out.join("summary.html").display());
    Ok(if bad == 0 && reports.len() == n {
        std::process::ExitCode::SUCCESS
    } else {
        std::process::ExitCode::FAILURE
    })
}

fn mode_name(m: Mode) -> &'static str {
    match m {
        Mode::Realtime => "realtime",
        Mode::Lockstep => "lockstep",
        Mode::Inprocess => "inprocess",
    }
}
