//! `monitor-proc`: runs, campaigns and reports.

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand, ValueEnum};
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
    }
}
