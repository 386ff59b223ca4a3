//! `plant-proc`: the simulated vehicle as a process. Subcommand `open-loop` runs the plant alone
//! from a CSV of motor speeds (DESIGN.md §5).

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use plant_proc::open_loop;
use shared_types::Scenario;
use std::io::Write;
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "plant-proc",
    version,
    about = "quadfdi plant: the simulated quadrotor and its sensors"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run the plant alone from a CSV of actual motor speeds (t_s,rpm1,rpm2,rpm3,rpm4) and write
    /// the true state (t_s,x_m,...,r_radps) for validation against logs or another simulator.
    OpenLoop {
        /// Input CSV of motor speeds.
        #[arg(long)]
        rpm: PathBuf,
        /// Output CSV of states.
        #[arg(long)]
        out: PathBuf,
        /// Scenario for vehicle parameters and wind (default: DESIGN.md §2 parameters, no wind).
        #[arg(long)]
        scenario: Option<PathBuf>,
    },
}

fn main() -> std::process::ExitCode {
    match run(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("plant-proc: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::OpenLoop { rpm, out, scenario } => {
            let scenario = match scenario {
                Some(p) => Scenario::from_file(&p)?,
                None => Scenario::from_toml_str(
                    "name = \"open-loop\"\nduration_s = 1.0\n",
                    "<open-loop>",
                )?,
            };
            let text = std::fs::read_to_string(&rpm)
                .with_context(|| format!("reading {}", rpm.display()))?;
            let rows = open_loop::parse_rpm_csv(&text, &rpm.display().to_string())
                .map_err(anyhow::Error::msg)?;
            let states = open_loop::run(&scenario, &rows);
            let mut w = std::io::BufWriter::new(
                std::fs::File::create(&out)
                    .with_context(|| format!("creating {}", out.display()))?,
            );
            writeln!(w, "{}", open_loop::STATE_HEADER)?;
            for (t, s) in &states {
                writeln!(w, "{}", open_loop::format_row(*t, s))?;
            }
            w.flush()
                .with_context(|| format!("writing {}", out.display()))?;
            eprintln!(
                "plant-proc: {} rows written to {}",
                states.len(),
                out.display()
            );
            Ok(())
        }
    }
}
