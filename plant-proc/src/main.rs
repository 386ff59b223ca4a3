//! `plant-proc`: the simulated vehicle as a process (the pipeline's clock), or, with
//! `open-loop`, the plant alone from a CSV of motor speeds (docs/ARCHITECTURE.md §5).

mod node;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use plant_proc::open_loop;
use shared_types::Scenario;
use shared_types::cli::ProcessArgs;
use std::io::Write;
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "plant-proc",
    version,
    about = "quadfdi plant: the simulated quadrotor and its sensors, the pipeline's clock"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    args: ProcessArgs,
    /// Peers to wait for before starting the clock.
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [node::Peer::Controller, node::Peer::Fdi])]
    wait_for: Vec<node::Peer>,
    /// Test aid: corrupt the sensor samples of these ticks (NaN gyro, impossible acceleration).
    #[arg(long, value_delimiter = ',')]
    glitch_ticks: Vec<u64>,
    /// Test aid: after the regular sample of a tick, also publish a hostile one that every
    /// receiver must refuse: KIND@TICK, KIND one of nan, inf, future, past, duplicate, layout.
    #[arg(long, value_delimiter = ',')]
    inject: Vec<node::Injection>,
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
        /// Scenario for vehicle parameters and wind (default: the parameters of docs/ARCHITECTURE.md §2, no wind).
        #[arg(long)]
        scenario: Option<PathBuf>,
    },
}

fn main() -> std::process::ExitCode {
    shared_types::cli::abort_on_panic();
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::OpenLoop { rpm, out, scenario }) => open_loop_cmd(rpm, out, scenario),
        None => {
            let stop = shared_types::cli::stop_flag();
            let aids = node::TestAids {
                glitch_ticks: cli.glitch_ticks.clone(),
                inject: cli.inject.clone(),
            };
            node::run(&cli.args, &cli.wait_for, &aids, &stop).map(|s| {
                eprintln!(
                    "plant-proc: {} ticks, {} deadline misses, {} commands rejected{}",
                    s.ticks,
                    s.deadline_misses,
                    s.rejected,
                    if s.interrupted { " (interrupted)" } else { "" }
                );
            })
        }
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("plant-proc: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn open_loop_cmd(rpm: PathBuf, out: PathBuf, scenario: Option<PathBuf>) -> Result<()> {
    let text =
        std::fs::read_to_string(&rpm).with_context(|| format!("reading {}", rpm.display()))?;
    let rows =
        open_loop::parse_rpm_csv(&text, &rpm.display().to_string()).map_err(anyhow::Error::msg)?;
    let scenario = match scenario {
        Some(p) => Scenario::from_file(&p)?,
        None => open_loop::default_scenario(),
    };
    let states = open_loop::run(&scenario, &rows);
    let mut w = std::io::BufWriter::new(
        std::fs::File::create(&out).with_context(|| format!("creating {}", out.display()))?,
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
