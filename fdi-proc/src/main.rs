//! `fdi-proc`: fault detection and isolation as a process. Answers every SensorSample with a
//! HealthSample, driving the observers with the command the plant applied over the last tick
//! (the one whose tick the sensor sample names), never with the truth.

use anyhow::Result;
use clap::Parser;
use fdi_proc::Fdi;
use shared_types::cli::{PipelineMode, ProcessArgs};
use shared_types::latency::LatencyRecorder;
use shared_types::rt::now_ns;
use shared_types::samples::NO_TICK;
use shared_types::services::Stream;
use shared_types::transport::{FLIGHT_BUFFER, SensorFeed, TickRing, Transport};
use shared_types::{CommandSample, HealthSample};
use std::sync::atomic::AtomicBool;

#[derive(Parser, Debug)]
#[command(
    name = "fdi-proc",
    version,
    about = "quadfdi FDI: Thau observer, health observer, adaptive thresholds, isolation, magnitude"
)]
struct Cli {
    #[command(flatten)]
    args: ProcessArgs,
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let stop = shared_types::cli::stop_flag();
    match run(&cli.args, &stop) {
        Ok(n) => {
            eprintln!("fdi-proc: {n} health samples sent");
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("fdi-proc: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run(args: &ProcessArgs, stop: &AtomicBool) -> Result<u64> {
    let scenario = args.load_scenario()?;
    // Real-time set-up before the ports exist, so peers never see us half-ready.
    args.apply_rt("fdi-proc", shared_types::rt::priority::FDI, Some(1));
    let wake = args.wake;
    let t = Transport::new("fdi", &args.domain)?;
    let mut sensor = SensorFeed::new(&t, wake, args.startup_timeout_s)?;
    let command = t.inbox::<CommandSample>(Stream::Command, FLIGHT_BUFFER)?;
    let mut health = t.outbox::<HealthSample>(Stream::Health, args.mode.delivery())?;

    let mut fdi = Fdi::new(&scenario);
    let lockstep = args.mode == PipelineMode::Lockstep;
    let mut ring = TickRing::<CommandSample>::default();
    let mut compute = LatencyRecorder::new(1, u64::MAX);
    while let Some(s) = sensor.next(&t, stop)? {
        while let Some(c) = command.try_recv()? {
            ring.push(c);
        }
        // Lockstep promises the in-process result bit for bit, so wait for the very command the
        // plant applied: the controller's send reaches the plant's queue before ours, and the
        // plant can publish the next sensor sample in between (seen once under load).
        // Realtime never waits: a late command is the held one, as on board.
        if lockstep && s.cmd_tick != NO_TICK && ring.at(s.cmd_tick).is_none() {
            // A peer gone or silent is the plant's to report; the held command is used.
            command.await_peer(&t, stop, |c| {
                ring.push(c);
                c.tick == s.cmd_tick
            })?;
        }
        // The library validates both samples, counts rejections and holds its state on a bad one.
        let applied = ring.at(s.cmd_tick).or_else(|| ring.newest_before(s.tick));
        let mut h = fdi.step(&s, applied);
        h.stamp_ns = now_ns();
        health.send(h)?;
        compute.record(h.stamp_ns - s.stamp_ns);
    }
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir)?;
        compute.write_hgrm(std::fs::File::create(dir.join("fdi_publish.hgrm"))?)?;
    }
    Ok(health.sent())
}
