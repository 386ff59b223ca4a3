//! `monitor-proc`: runs, campaigns and reports.

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand, ValueEnum};
use monitor_proc::campaign::{self, SummaryRow};
use monitor_proc::inprocess::{self, RunOptions};
use shared_types::Scenario;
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
    },
    /// Fly many scenarios; write DIR/summary.json, DIR/summary.txt and DIR/<scenario>/report.json.
    Campaign {
        /// Folder of scenario files (*.toml).
        #[arg(long, conflicts_with = "thesis", required_unless_present = "thesis")]
        scenarios: Option<PathBuf>,
        /// The thesis matrix: nominal + sudden LoE ×4 + gradual LoE (ramp, staged) ×4, normal and disturbed.
        #[arg(long)]
        thesis: bool,
        #[arg(long, value_enum, default_value_t = Mode::Inprocess)]
        mode: Mode,
        /// Output folder.
        #[arg(long, default_value = "runs/campaign")]
        out: PathBuf,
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

fn run(cli: Cli) -> Result<std::process::ExitCode> {
    match cli.command {
        Command::Run {
            scenario,
            mode,
            out,
        } => {
            let s = load(scenario.as_deref())?;
            std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
            let report = match mode {
                Mode::Inprocess => inprocess::run(&s, RunOptions::default()).report,
                Mode::Realtime | Mode::Lockstep => {
                    bail!("mode {mode:?} needs the multi-process pipeline, which is not built yet")
                }
            };
            write_json(&out.join("report.json"), &report)?;
            println!("{}", serde_json::to_string_pretty(&report)?);
            Ok(std::process::ExitCode::SUCCESS)
        }
        Command::Campaign {
            scenarios,
            thesis,
            mode,
            out,
        } => {
            let list = if thesis {
                campaign::thesis_scenarios()
            } else {
                load_dir(scenarios.as_deref().unwrap_or(Path::new("scenarios")))?
            };
            if mode != Mode::Inprocess {
                bail!(
                    "campaign mode {mode:?} needs the multi-process pipeline, which is not built yet"
                );
            }
            std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
            let n = list.len();
            let started = std::time::Instant::now();
            let mut failed = Ok(());
            let reports = campaign::run_inprocess(&list, RunOptions::default(), |i, r| {
                let dir = out.join(&r.scenario);
                let res = std::fs::create_dir_all(&dir)
                    .with_context(|| format!("creating {}", dir.display()))
                    .and_then(|()| write_json(&dir.join("report.json"), r));
                if let Err(e) = res {
                    failed = Err(e);
                }
                let row = SummaryRow::from_report(r);
                eprintln!(
                    "[{:>3}/{n}] {:<28} detected {:<5} worst detection {:>7} false alarms {} mission {}",
                    i + 1,
                    r.scenario,
                    row.all_detected,
                    row.detection_time_s
                        .map_or("-".into(), |t| format!("{t:.3} s")),
                    row.false_alarms,
                    if row.mission_completed {
                        "completed"
                    } else {
                        "NOT completed"
                    }
                );
            });
            failed?;
            let rows: Vec<SummaryRow> = reports.iter().map(SummaryRow::from_report).collect();
            write_json(&out.join("summary.json"), &rows)?;
            let table = campaign::thesis_table(&reports);
            std::fs::write(out.join("summary.txt"), &table)
                .with_context(|| format!("writing {}", out.display()))?;
            println!("{table}");
            let bad = rows
                .iter()
                .filter(|r| !r.all_detected || r.false_alarms > 0 || !r.mission_completed)
                .count();
            println!(
                "{n} scenarios in {:.1} s; {bad} with a missed fault, a false alarm or an incomplete mission",
                started.elapsed().as_secs_f64()
            );
            Ok(if bad == 0 {
                std::process::ExitCode::SUCCESS
            } else {
                std::process::ExitCode::FAILURE
            })
        }
    }
}
