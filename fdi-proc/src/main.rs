//! `fdi-proc`: fault detection and isolation as a process. Answers every sensor sample that
//! belongs to the stream with a HealthSample, driving the observers with the command the plant
//! applied over the last tick (the one whose tick the sensor sample names), never with the
//! truth. A sample refused by its checks is not answered.
//!
//! With `--mavlink ADDRESS` it takes those samples from an autopilot's MAVLink stream instead
//! ([`fdi_proc::companion`], docs/COMPANION.md) and still publishes its health samples on the
//! iceoryx2 domain, for the controller, the monitor or any other reader.

use anyhow::Result;
use clap::Parser;
use fdi_proc::Fdi;
use shared_types::cli::{PipelineMode, ProcessArgs};
use shared_types::feed::{Feed, Intake, ProcessStats, SensorFeed};
use shared_types::latency::LatencyRecorder;
use shared_types::rt::now_ns;
use shared_types::samples::NO_TICK;
use shared_types::services::Stream;
use shared_types::transport::{Transport, Wakes};
use shared_types::{CommandSample, HealthSample};
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

mod mavlink_feed;

#[derive(Parser, Debug)]
#[command(
    name = "fdi-proc",
    version,
    about = "quadfdi FDI: Thau observer, health observer, adaptive thresholds, isolation, magnitude"
)]
struct Cli {
    #[command(flatten)]
    args: ProcessArgs,
    /// Take the sensor and command samples from an autopilot's MAVLink stream instead of the
    /// plant and the controller (docs/COMPANION.md): a UDP address in rust-mavlink's form,
    /// e.g. `udpin:0.0.0.0:14540` to listen where the autopilot sends.
    #[arg(long, value_name = "ADDRESS")]
    mavlink: Option<String>,
    /// The vehicle file of a MAVLink-fed FDI: its model, rate, `[fdi]` tuning and `[mavlink]`
    /// outputs (default: the thesis vehicle; docs/VEHICLE.md).
    #[arg(long, value_name = "FILE", requires = "mavlink")]
    vehicle: Option<PathBuf>,
    /// With --mavlink: stop once no sample came for this long after the first, s.
    #[arg(long, value_name = "S", default_value_t = 2.0, requires = "mavlink")]
    idle_s: f64,
}

fn main() -> std::process::ExitCode {
    shared_types::cli::abort_on_panic();
    let cli = Cli::parse();
    let stop = shared_types::cli::stop_flag();
    let ran = match &cli.mavlink {
        Some(addr) => mavlink_feed::run(addr, &cli, &stop),
        None => run(&cli.args, &stop),
    };
    match ran {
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
    args.apply_rt("fdi-proc", shared_types::rt::placement::FDI);
    let t = Transport::new("fdi", &args.domain)?;
    let realtime = args.mode == PipelineMode::Realtime;
    let mut sensor = SensorFeed::new(
        &t,
        args.wake_or(Wakes::DEFAULT.fdi),
        args.startup_timeout_s,
        realtime,
    )?;
    let mut commands = Intake::<CommandSample>::new(&t, Stream::Command)?;
    let mut health = t.outbox::<HealthSample>(Stream::Health, args.mode.delivery())?;

    let mut fdi = Fdi::new(&scenario);
    let mut stats = ProcessStats::new("fdi");
    let mut compute = LatencyRecorder::new();
    while let Some(feed) = sensor.next(&t, stop)? {
        let s = *feed.sample();
        if let Feed::Resumed {
            dropped,
            stalled_ms,
            ..
        } = feed
        {
            // Stale samples are not decided on: drop them and start the observers over here.
            eprintln!(
                "fdi-proc: stalled {stalled_ms:.0} ms: {dropped} stale sensor samples dropped, observers started over at tick {}",
                s.tick
            );
            stats.stalls += 1;
            fdi.resync(&s);
        }
        // A command can only answer a sensor sample already published: this one, or one of the
        // newer ones still in our queue (realtime, when we fall behind).
        let bound = Some(s.tick + shared_types::sequence::WINDOW);
        commands.drain(bound)?;
        // Lockstep promises the in-process result bit for bit, so wait for the very command the
        // plant applied: the controller's send reaches the plant's queue before ours, and the
        // plant can publish the next sensor sample in between. Realtime never waits: a late
        // command is the held one, as on board. (A peer gone or silent is the plant's to report.)
        if args.mode == PipelineMode::Lockstep && s.cmd_tick != NO_TICK {
            commands.await_tick(&t, stop, s.cmd_tick, bound)?;
        }
        let ring = commands.ring();
        let applied = ring.at(s.cmd_tick).or_else(|| ring.newest_before(s.tick));
        let mut h = fdi.step(&s, applied);
        let refused = sensor.rejected().total() + commands.rejected().total();
        h.rejected = h
            .rejected
            .saturating_add(u32::try_from(refused).unwrap_or(u32::MAX));
        h.stamp_ns = now_ns();
        if sensor.is_stale_at(&s, h.stamp_ns) {
            // Stopped between taking the sample and answering it (SIGSTOP, a long preemption):
            // the answer is about the past. The queued backlog is dropped on the next take.
            stats.withheld += 1;
            continue;
        }
        health.send(h)?;
        compute.record(h.stamp_ns.saturating_sub(s.stamp_ns));
    }
    stats.timing(sensor.first_sample_ns(), sensor.polled_ns());
    stats.stream(Stream::Sensor, sensor.rejected(), sensor.lost());
    stats.stream(Stream::Command, commands.rejected(), commands.lost());
    stats.guarded = u64::from(fdi.guarded());
    stats.resyncs = u64::from(fdi.resyncs());
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir)?;
        compute.write_hgrm(std::fs::File::create(dir.join("fdi_publish.hgrm"))?)?;
        stats.write(dir)?;
    }
    Ok(health.sent())
}
