//! The command line of `monitor-proc` (docs/ARCHITECTURE.md §5).

use clap::{Args, Parser, Subcommand};
use monitor_proc::bench::pipeline::RtChoice;
use monitor_proc::bench::transport::{BenchWake, Kind};
use monitor_proc::montecarlo::Shard;
use monitor_proc::pipeline::LaunchOptions;
use monitor_proc::run::RunMode;
use shared_types::cli::PipelineMode;
use shared_types::transport::{Wake, Wakes};
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "monitor-proc",
    version,
    about = "quadfdi monitor: fly scenarios, score them, write reports"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

/// How the flight processes of a multi-process run are started.
#[derive(Args, Debug, Clone)]
pub struct ProcessFlags {
    /// Wake-up of the detection loop (fdi-proc): hybrid (polls around the sensor sample's
    /// predicted arrival; measured best, docs/TUNING.md "Transport"), event, spin, or
    /// hybrid:LEAD_US:WINDOW_US.
    #[arg(long, default_value = "hybrid", value_parser = Wake::parse)]
    pub wake: Wake,
    /// Wake-up of the control loop (controller-proc): event (default), spin, hybrid[:LEAD:WINDOW].
    #[arg(long, default_value = "event", value_parser = Wake::parse)]
    pub controller_wake: Wake,
    /// Real-time scheduling for every process (SCHED_FIFO, mlockall, CPU affinity).
    #[arg(long)]
    pub rt: bool,
}

impl ProcessFlags {
    /// The answering processes' wake-ups.
    pub fn wakes(&self) -> Wakes {
        Wakes {
            fdi: self.wake,
            controller: self.controller_wake,
        }
    }

    /// Launch options for `domain` and `out` with these flags (quiet; the caller sets the rest).
    pub fn launch(&self, mode: PipelineMode, domain: String, out: PathBuf) -> LaunchOptions {
        LaunchOptions {
            wake: self.wakes(),
            rt: self.rt,
            ..LaunchOptions::new(mode, domain, out)
        }
    }
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Fly one scenario and write DIR/report.json.
    Run(RunArgs),
    /// Latency bench: the default disturbed scenario through all four processes in realtime, once
    /// per wake-up strategy, with and without --rt; then once in lockstep for its speed. Prints a
    /// table; each run's report and histograms go to DIR/<config>/.
    Bench {
        /// Realtime duration of each run, s.
        #[arg(long, default_value_t = 60.0)]
        duration_s: f64,
        /// Wake-ups of the detection loop (fdi-proc) to compare.
        #[arg(long, value_delimiter = ',', default_value = "event,hybrid,spin", value_parser = Wake::parse)]
        wake: Vec<Wake>,
        /// Wake-up of the control loop (controller-proc) in every configuration.
        #[arg(long, default_value = "event", value_parser = Wake::parse)]
        controller_wake: Wake,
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
    /// Campaign speed: the thesis campaign per mode, one and several scenarios at a time, in
    /// one run; prints wall time, × real time and the speed-up against one at a time.
    BenchCampaign {
        /// Modes to fly the campaign in.
        #[arg(
            long,
            value_enum,
            value_delimiter = ',',
            default_value = "inprocess,lockstep"
        )]
        mode: Vec<RunMode>,
        /// Scenarios flown at once, compared against the first (1 is the reference).
        #[arg(long, value_delimiter = ',', default_value = "1,2")]
        jobs: Vec<usize>,
        /// Output folder (one campaign folder per mode and jobs).
        #[arg(long, default_value = "runs/bench-campaign")]
        out: PathBuf,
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
    /// (internal) One of the answering processes of bench's lockstep floor.
    #[command(hide = true)]
    HandoffPeer {
        #[arg(long, value_enum)]
        peer: monitor_proc::bench::handoff::Peer,
        #[arg(long)]
        domain: String,
        #[arg(long)]
        ticks: u64,
        #[arg(long)]
        placed: bool,
    },
    /// (internal) The echoing side of bench-transport.
    #[command(hide = true)]
    TransportEcho {
        #[arg(long, value_enum)]
        kind: Kind,
        #[arg(long, default_value = "")]
        domain: String,
        #[arg(long, value_enum)]
        wake: BenchWake,
        #[arg(long)]
        dir: PathBuf,
        #[arg(long)]
        n: u64,
    },
    /// Random flights in-process on every core: each drawn across every scenario key's range
    /// (missions, wind, gust, noise, model errors) with one fault of a random kind, size, motor
    /// and onset (or none, with --nominal); prints the outcome table and writes DIR/summary.txt,
    /// DIR/flights.json and a reproducing scenario file for every failing flight.
    Montecarlo {
        /// Number of flights.
        #[arg(long, default_value_t = 2000)]
        flights: u64,
        /// Fly as many flights as add up to this many flight hours instead of --flights.
        #[arg(long, conflicts_with = "flights")]
        hours: Option<f64>,
        /// Master seed: flight i of a study is drawn from (seed, i) alone.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Nominal flights only (no fault).
        #[arg(long)]
        nominal: bool,
        /// Every plant effect of `[effects]` drawn within its realistic range too (battery sag,
        /// payload and centre of mass, IMU bias and vibration, ground effect, actuator model
        /// errors, rotor drag and blade flapping, Dryden turbulence).
        #[arg(long)]
        effects: bool,
        /// Threads (default: every core).
        #[arg(long)]
        threads: Option<usize>,
        /// Fly only shard INDEX of OF (0-based): the flights whose index is INDEX modulo OF.
        /// `merge` puts the shards' folders back together (e.g. one per Slurm array task:
        /// `--shard $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT`).
        #[arg(long, value_parser = Shard::parse)]
        shard: Option<Shard>,
        /// Output folder.
        #[arg(long, default_value = "runs/montecarlo")]
        out: PathBuf,
    },
    /// Merge the folders of a Monte-Carlo study's shards (`montecarlo --shard I/N`, same seed and
    /// draw) into the summary one machine would have written; refuses shards of other studies,
    /// missing, doubled or unfinished shards.
    Merge {
        /// The shards' output folders.
        #[arg(required = true)]
        shards: Vec<PathBuf>,
        /// Output folder.
        #[arg(long, default_value = "runs/montecarlo")]
        out: PathBuf,
    },
    /// Run the FDI over recorded flight logs (docs/LOG.md): one log, or every *.csv under a
    /// folder. Writes DIR/report.json, report.html, replay.csv and health.bin per log, and
    /// DIR/summary.txt / summary.json for a folder.
    Replay(ReplayArgs),
    /// Fit a vehicle file on healthy flights of one airframe (docs/VEHICLE.md): per-motor thrust
    /// trim from steady hover, motor lag and inertia scale from the roll and pitch dynamics.
    /// Never give it a faulty flight.
    Identify {
        /// The vehicle file to start from (literature values, the logs' rate and command map).
        #[arg(long)]
        vehicle: PathBuf,
        /// A healthy flight log (repeat for each).
        #[arg(long, required = true)]
        log: Vec<PathBuf>,
        /// Name of the identified vehicle.
        #[arg(long)]
        name: String,
        /// The vehicle file to write.
        #[arg(long)]
        out: PathBuf,
    },
    /// Convert CrazyPAD controller logs (Crazyflie 2.1: the dataset's CSV or CSV.gz, or its raw
    /// uSD-card logs as published; one file or a folder) to flight logs `replay` takes
    /// (docs/LOG.md): the firmware's mixer per motor, renumbered to the project's order, FRD/NED
    /// frames, attitude integrated from the gyro. A folder also gets truth.csv, each log labelled
    /// from its class folder's name.
    ConvertCrazypad {
        /// A log or a folder of them.
        #[arg(long)]
        input: PathBuf,
        /// Vehicle file whose rate and command map the logs are written for.
        #[arg(long, default_value = "vehicles/crazyflie21.toml")]
        vehicle: PathBuf,
        /// Output file (.csv) or folder (the input's structure below it).
        #[arg(long, default_value = "runs/crazypad")]
        out: PathBuf,
    },
    /// Fly many scenarios; write DIR/summary.json, DIR/summary.txt and DIR/<scenario>/report.json.
    Campaign(CampaignArgs),
}

/// `monitor-proc run`.
#[derive(Args, Debug)]
pub struct RunArgs {
    /// Scenario file (default: the built-in 60 s square, 20 % loss on motor 1 at 20 s, disturbed).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    #[arg(long, value_enum, default_value_t = RunMode::Realtime)]
    pub mode: RunMode,
    /// Output folder.
    #[arg(long, default_value = "runs/latest")]
    pub out: PathBuf,
    /// iceoryx2 domain of the run (default: unique to this monitor process).
    #[arg(long)]
    pub domain: Option<String>,
    #[command(flatten)]
    pub process: ProcessFlags,
    /// Also write every command and health sample to commands.bin / health.bin.
    #[arg(long)]
    pub record_streams: bool,
    /// Also write flight.csv, the flight log `replay` takes (docs/LOG.md; ~0.3 MB per
    /// simulated second).
    #[arg(long)]
    pub flight_log: bool,
    /// Also write run.mcap: every stream, the pose, declarations and mode changes for Foxglove
    /// or PlotJuggler (docs/MCAP.md; ~0.1 MB per simulated second).
    #[arg(long)]
    pub mcap: bool,
    /// Send the FDI's verdicts to a ground station over MAVLink 2 on UDP as the vehicle flies
    /// (HEARTBEAT, STATUSTEXT on a declaration, W and γ̂ per motor, SYS_STATUS; README "Ground
    /// station"); realtime and lockstep runs. Without a value: 127.0.0.1:14550.
    #[arg(long, value_name = "HOST:PORT", num_args = 0..=1,
          default_missing_value = monitor_proc::ground::DEFAULT_ADDR)]
    pub mavlink: Option<String>,
    /// Serve the run live on Foxglove's WebSocket protocol (run.mcap's channels; in Foxglove:
    /// Open connection → Foxglove WebSocket → ws://HOST:PORT; README "Live in Foxglove");
    /// realtime and lockstep runs. Without a value: 127.0.0.1:8765.
    #[arg(long, value_name = "HOST:PORT", num_args = 0..=1,
          default_missing_value = monitor_proc::foxglove::server::DEFAULT_ADDR)]
    pub foxglove: Option<String>,
    /// No status line while running.
    #[arg(long)]
    pub quiet: bool,
    /// Extra argument passed to plant-proc (repeatable), e.g. `--plant-arg=--glitch-ticks=5000`.
    #[arg(long, allow_hyphen_values = true)]
    pub plant_arg: Vec<String>,
    /// Do not write timeseries.csv (one row per tick, ~0.4 MB per simulated second).
    #[arg(long)]
    pub no_timeseries: bool,
}

/// `monitor-proc replay`.
#[derive(Args, Debug)]
pub struct ReplayArgs {
    /// A flight log, or a folder of them.
    #[arg(long)]
    pub log: PathBuf,
    /// Of a folder, only the logs whose path contains this (e.g. `E8`, one airframe's).
    #[arg(long)]
    pub only: Option<String>,
    /// Vehicle file (docs/VEHICLE.md): what the FDI believes and the log's rate (default:
    /// the thesis vehicle at 1 kHz).
    #[arg(long)]
    pub vehicle: Option<PathBuf>,
    /// Instead of a vehicle file, a scenario file whose [vehicle] and model errors give what
    /// the FDI believes (a simulated run's own scenario.toml).
    #[arg(long, conflicts_with = "vehicle")]
    pub scenario: Option<PathBuf>,
    /// Of a folder, the logs whose path contains PATTERN replay with vehicle file FILE
    /// (`PATTERN=FILE`, repeatable, the first that matches wins; the others take --vehicle):
    /// one summary and one confusion matrix over airframes of their own, e.g.
    /// `--vehicle-for E8=vehicles/crazyflie21-e8.toml --vehicle-for E9=vehicles/crazyflie21-e9.toml`.
    #[arg(long, value_name = "PATTERN=FILE")]
    pub vehicle_for: Vec<String>,
    /// Output folder.
    #[arg(long, default_value = "runs/replay")]
    pub out: PathBuf,
    /// Also write run.mcap per log (docs/MCAP.md), for Foxglove or PlotJuggler.
    #[arg(long)]
    pub mcap: bool,
}

/// `monitor-proc campaign`.
#[derive(Args, Debug)]
pub struct CampaignArgs {
    /// Folder of scenario files (*.toml).
    #[arg(long, conflicts_with = "thesis", required_unless_present = "thesis")]
    pub scenarios: Option<PathBuf>,
    /// The thesis matrix: nominal + sudden LoE ×4 + gradual LoE (ramp, staged) ×4, normal and disturbed.
    #[arg(long)]
    pub thesis: bool,
    /// inprocess (fast, the default), lockstep (four processes as fast as they go) or
    /// realtime (four processes at 1 kHz wall clock).
    #[arg(long, value_enum, default_value_t = RunMode::Inprocess)]
    pub mode: RunMode,
    /// Output folder.
    #[arg(long, default_value = "runs/campaign")]
    pub out: PathBuf,
    /// Also write each run's timeseries.csv (~0.4 MB per simulated second).
    #[arg(long)]
    pub timeseries: bool,
    /// Scenarios flown at once (default: one per core in-process and in lockstep, one in
    /// realtime); each multi-process run gets its own domain.
    #[arg(long, value_parser = clap::value_parser!(usize))]
    pub jobs: Option<usize>,
    /// Wake-up of fdi-proc in realtime campaigns (controller-proc: event).
    #[arg(long, default_value = "hybrid", value_parser = Wake::parse)]
    pub wake: Wake,
}
