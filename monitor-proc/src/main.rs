//! `monitor-proc`: runs, campaigns, benches and reports. Parse the command line, hand it to the
//! library, map the result to an exit code (docs/ARCHITECTURE.md §5).

mod cli;

use anyhow::Result;
use clap::Parser;
use cli::{CampaignArgs, Cli, Command, ReplayArgs, RunArgs};
use monitor_proc::bench::{self, machine};
use monitor_proc::campaign;
use monitor_proc::confusion;
use monitor_proc::montecarlo::Shard;
use monitor_proc::replay;
use monitor_proc::run::{self, RunRequest};
use shared_types::cli::PipelineMode;
use shared_types::transport::Wakes;
use std::path::Path;
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;

fn main() -> ExitCode {
    shared_types::cli::abort_on_panic();
    match dispatch(Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("monitor-proc: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn exit(ok: bool) -> ExitCode {
    if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

fn dispatch(cli: Cli) -> Result<ExitCode> {
    let stop = shared_types::cli::stop_flag();
    match cli.command {
        Command::Run(a) => run_one(a, &stop),
        Command::Bench {
            duration_s,
            wake,
            controller_wake,
            rt,
            scenario,
            out,
        } => {
            let wakes: Vec<Wakes> = wake
                .iter()
                .map(|&fdi| Wakes {
                    fdi,
                    controller: controller_wake,
                })
                .collect();
            bench::pipeline::run(duration_s, &wakes, rt, scenario.as_deref(), &out, &stop).map(exit)
        }
        Command::BenchTransport { round_trips, out } => bench_transport(round_trips, &out),
        Command::BenchPayload { round_trips } => bench_payload(round_trips),
        Command::PayloadEcho {
            domain,
            pad,
            in_place,
            n,
        } => bench::payload::echo(&domain, pad, in_place, n).map(|()| ExitCode::SUCCESS),
        Command::BenchCampaign { mode, jobs, out } => {
            bench::campaign::run(&mode, &jobs, &out, &stop).map(exit)
        }
        Command::BenchScaling {
            max_n,
            duration_s,
            rt,
            scenario,
            out,
        } => bench::scaling::run(max_n, duration_s, rt, scenario.as_deref(), &out, &stop)
            .map(|()| ExitCode::SUCCESS),
        Command::HandoffPeer {
            peer,
            domain,
            ticks,
            placed,
        } => bench::handoff::peer(peer, &domain, ticks, placed).map(|()| ExitCode::SUCCESS),
        Command::TransportEcho {
            kind,
            domain,
            wake,
            dir,
            n,
        } => bench::transport::echo(kind, &domain, wake, &dir, n).map(|()| ExitCode::SUCCESS),
        Command::Montecarlo {
            flights,
            hours,
            seed,
            nominal,
            effects,
            threads,
            shard,
            out,
        } => montecarlo(
            flights,
            hours,
            seed,
            nominal,
            effects,
            threads,
            shard.unwrap_or(Shard::WHOLE),
            &out,
        ),
        Command::Merge { shards, out } => monitor_proc::montecarlo::merge(&shards, &out).map(exit),
        Command::Replay(a) => replay(&a),
        Command::Identify {
            vehicle,
            log,
            name,
            out,
        } => identify(&vehicle, &log, &name, &out),
        Command::ConvertCrazypad {
            input,
            vehicle,
            out,
        } => convert_crazypad(&input, &vehicle, &out),
        Command::Campaign(a) => campaign(a, &stop),
    }
}

/// `run`: one flight, its summary printed, its verdict the exit code.
fn run_one(a: RunArgs, stop: &AtomicBool) -> Result<ExitCode> {
    let domain = a
        .domain
        .unwrap_or_else(|| format!("run{}", std::process::id()));
    shared_types::services::validate_domain(&domain).map_err(anyhow::Error::msg)?;
    let mut launch = a
        .process
        .launch(PipelineMode::Realtime, domain, a.out.clone());
    launch.record_streams = a.record_streams;
    launch.flight_log = a.flight_log;
    launch.mcap = a.mcap;
    launch.mavlink = a.mavlink;
    launch.foxglove = a.foxglove;
    launch.status = !a.quiet;
    launch.plant_args = a.plant_arg;
    let req = RunRequest {
        scenario: a.scenario,
        mode: a.mode,
        launch,
        timeseries: !a.no_timeseries,
    };
    let (report, verdict) = run::run(&req, stop)?;
    run::print_summary(&report, &a.out);
    Ok(ExitCode::from(verdict.code()))
}

/// `campaign`: the thesis matrix or a folder of scenarios.
fn campaign(a: CampaignArgs, stop: &AtomicBool) -> Result<ExitCode> {
    let list = if a.thesis {
        campaign::thesis_scenarios()
    } else {
        campaign::load_dir(a.scenarios.as_deref().unwrap_or(Path::new("scenarios")))?
    };
    let wakes = Wakes {
        fdi: a.wake,
        ..Wakes::DEFAULT
    };
    let o = campaign::CampaignOptions {
        mode: a.mode,
        timeseries: a.timeseries,
        wake: wakes,
        jobs: a.jobs.unwrap_or_else(|| campaign::default_jobs(a.mode)),
    };
    campaign::run_campaign(&list, &a.out, o, stop).map(|v| ExitCode::from(v.code()))
}

/// `replay`: the FDI over one log or a folder of them; prints one line per log.
fn replay(a: &ReplayArgs) -> Result<ExitCode> {
    let (log, only, out) = (a.log.as_path(), a.only.as_deref(), a.out.as_path());
    let vehicle = match (a.vehicle.as_deref(), a.scenario.as_deref()) {
        (Some(p), _) => replay::ReplayVehicle::load(p)?,
        (None, Some(p)) => {
            let s = run::load(Some(p))?.0;
            replay::ReplayVehicle {
                model: s.autopilot_params(),
                rate_hz: 1.0 / shared_types::TICK_S,
                source: format!("[vehicle] of {}", p.display()),
                cfg: fdi_proc::FdiConfig::default(),
            }
        }
        (None, None) => replay::ReplayVehicle {
            model: shared_types::VehicleParams::default(),
            rate_hz: 1.0 / shared_types::TICK_S,
            source: "the built-in thesis vehicle".into(),
            cfg: fdi_proc::FdiConfig::default(),
        },
    };
    let extras = replay::Extras { mcap: a.mcap };
    let vehicles = replay::Vehicles {
        default: vehicle,
        by_pattern: a
            .vehicle_for
            .iter()
            .map(|pv| vehicle_for(pv))
            .collect::<Result<_>>()?,
    };
    let replays = replay::replay_all_with(log, only, &vehicles, out, extras)?;
    for r in &replays.reports {
        let motors: Vec<String> = r.verdict.motors.iter().map(u8::to_string).collect();
        println!(
            "{}: {} samples, {} rejected: {} {} — {}",
            r.log,
            r.samples,
            r.rejected,
            r.verdict.class,
            motors.join("+"),
            r.summary
        );
    }
    if let Some(c) = &replays.confusion {
        print!(
            "\nverdicts against {}:\n{}",
            log.join(confusion::TRUTH_FILE).display(),
            c.table()
        );
    }
    println!("wrote {}", out.display());
    Ok(ExitCode::SUCCESS)
}

/// One `--vehicle-for PATTERN=FILE`: the pattern and the vehicle of its file.
fn vehicle_for(arg: &str) -> Result<(String, replay::ReplayVehicle)> {
    let Some((pattern, file)) = arg
        .split_once('=')
        .filter(|(p, f)| !p.is_empty() && !f.is_empty())
    else {
        anyhow::bail!(
            "--vehicle-for '{arg}': expected PATTERN=FILE (e.g. E8=vehicles/crazyflie21-e8.toml)"
        );
    };
    Ok((
        pattern.to_string(),
        replay::ReplayVehicle::load(Path::new(file))?,
    ))
}

/// `identify`: fit a vehicle file on healthy flights and write it.
fn identify(
    vehicle: &Path,
    logs: &[std::path::PathBuf],
    name: &str,
    out: &Path,
) -> Result<ExitCode> {
    let base = shared_types::vehicle::VehicleFile::load(vehicle)?;
    let logs: Vec<&Path> = logs.iter().map(|p| p.as_path()).collect();
    let (v, notes) = monitor_proc::identify::identify(&base, &logs, name)?;
    for n in &notes {
        println!("{n}");
    }
    let text = format!(
        "# Identified by `monitor-proc identify` from {} on the healthy flights listed under
# [identified]; docs/VEHICLE.md describes every key.
{}",
        vehicle.display(),
        v.to_toml()
    );
    std::fs::write(out, text).map_err(|e| anyhow::anyhow!("writing {}: {e}", out.display()))?;
    println!("wrote {}", out.display());
    Ok(ExitCode::SUCCESS)
}

/// `convert-crazypad`: every log of `input` into `out`, one line each.
fn convert_crazypad(input: &Path, vehicle: &Path, out: &Path) -> Result<ExitCode> {
    let v = shared_types::vehicle::VehicleFile::load(vehicle)?;
    let plan = monitor_proc::crazypad::plan(input, out)?;
    for (from, to) in &plan {
        let n = monitor_proc::crazypad::convert(from, to, v.rate_hz, &v.params())?;
        println!("{} -> {} ({n} rows)", from.display(), to.display());
    }
    if let Some((path, n)) = monitor_proc::crazypad::write_labels(&plan, input, out)? {
        println!(
            "wrote {} ({n} of {} logs labelled from their class folder)",
            path.display(),
            plan.len()
        );
    }
    println!("converted {} logs for {}", plan.len(), v.name);
    Ok(ExitCode::SUCCESS)
}

/// `bench-transport`: the table of the transport round trips.
fn bench_transport(round_trips: u64, out: &Path) -> Result<ExitCode> {
    println!("machine: {}", machine());
    println!(
        "1 kHz ping-pong, {round_trips} round trips per configuration, {}-byte SensorSample",
        std::mem::size_of::<shared_types::SensorSample>()
    );
    let rows = bench::transport::run(round_trips, out)?;
    bench::transport::print(&rows);
    Ok(ExitCode::SUCCESS)
}

/// `bench-payload`: the detection loop in miniature per payload size.
fn bench_payload(round_trips: u64) -> Result<ExitCode> {
    println!("machine: {}", machine());
    println!(
        "detection loop in miniature over iceoryx2 (event wake-up, 1 kHz): sensor out, FDI step, health back; {round_trips} round trips per size"
    );
    let rows = bench::payload::run(round_trips)?;
    bench::payload::print(&rows);
    Ok(ExitCode::SUCCESS)
}

/// `montecarlo`: random flights on every core (or `threads`).
fn montecarlo(
    flights: u64,
    hours: Option<f64>,
    seed: u64,
    nominal: bool,
    effects: bool,
    threads: Option<usize>,
    shard: Shard,
    out: &Path,
) -> Result<ExitCode> {
    use monitor_proc::montecarlo::{DrawConfig, FaultClass, flights_for_hours, run_study};
    let cfg = DrawConfig {
        classes: if nominal {
            vec![FaultClass::None]
        } else {
            FaultClass::FAULTY.to_vec()
        },
        effects,
        ..Default::default()
    };
    let threads = threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, std::num::NonZero::get));
    let flights = match hours {
        Some(h) if h.is_finite() && h > 0.0 => flights_for_hours(seed, h, &cfg),
        Some(h) => anyhow::bail!("--hours {h}: must be a positive number of flight hours"),
        None => flights,
    };
    run_study(seed, flights, shard, &cfg, out, threads).map(exit)
}
