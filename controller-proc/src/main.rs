//! `controller-proc`: the flight controller as a process. Answers every SensorSample with a
//! CommandSample, using the newest HealthSample of an earlier tick (docs/ARCHITECTURE.md §3).
//!
//! A sensor sample refused by its checks (content or place in the stream) is not answered: a
//! command for it would be a command for a state nobody measured. Health handling: the
//! allocation uses γ̂ from the newest valid HealthSample whose tick is before the sensor tick; when health samples stop (the FDI died) they go stale after
//! `HEALTH_STALE_TICKS` and the allocation returns to nominal (identity, eq. 4.26 with γ = 0),
//! which the controller's integrators then fly on. A missing plant (no sensor sample for 1 s and
//! the plant's node gone) ends the process with an error.

use anyhow::Result;
use clap::Parser;
use controller_proc::Controller;
use shared_types::cli::{PipelineMode, ProcessArgs};
use shared_types::feed::{Feed, Intake, ProcessStats, SensorFeed};
use shared_types::latency::LatencyRecorder;
use shared_types::rt::now_ns;
use shared_types::services::Stream;
use shared_types::transport::{Transport, Wakes};
use shared_types::{CommandSample, HealthSample};
use std::sync::atomic::AtomicBool;

#[derive(Parser, Debug)]
#[command(
    name = "controller-proc",
    version,
    about = "quadfdi flight controller: cascaded dynamic inversion with fault-tolerant allocation"
)]
struct Cli {
    #[command(flatten)]
    args: ProcessArgs,
    /// Disable the fault-tolerant allocation of eq. 4.27 (nominal allocation whatever the FDI says).
    #[arg(long)]
    no_fault_tolerance: bool,
}

fn main() -> std::process::ExitCode {
    shared_types::cli::abort_on_panic();
    let cli = Cli::parse();
    let stop = shared_types::cli::stop_flag();
    match run(&cli, &stop) {
        Ok(n) => {
            eprintln!("controller-proc: {n} commands sent");
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("controller-proc: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run(cli: &Cli, stop: &AtomicBool) -> Result<u64> {
    let args = &cli.args;
    let scenario = args.load_scenario()?;
    // Real-time set-up before the ports exist, so peers never see us half-ready.
    args.apply_rt("controller-proc", shared_types::rt::placement::CONTROLLER);
    let t = Transport::new("controller", &args.domain)?;
    let realtime = args.mode == PipelineMode::Realtime;
    let mut sensor = SensorFeed::new(
        &t,
        args.wake_or(Wakes::DEFAULT.controller),
        args.startup_timeout_s,
        realtime,
    )?;
    let mut health = Intake::<HealthSample>::new(&t, Stream::Health)?;
    let mut command = t.outbox::<CommandSample>(Stream::Command, args.mode.delivery())?;

    let mut ctrl = Controller::new(&scenario).with_fault_tolerance(!cli.no_fault_tolerance);
    let mut stats = ProcessStats::new("controller");
    let mut compute = LatencyRecorder::new();
    let mut staleness = Staleness::default();
    let mut previous: Option<u64> = None;
    while let Some(feed) = sensor.next(&t, stop)? {
        let s = *feed.sample();
        if let Feed::Resumed {
            dropped,
            stalled_ms,
            ..
        } = feed
        {
            eprintln!(
                "controller-proc: stalled {stalled_ms:.0} ms: {dropped} stale sensor samples dropped, answering tick {}",
                s.tick
            );
            stats.stalls += 1;
        }
        // Health can only answer a sensor sample already published: this one, or one of the
        // newer ones still in our queue (realtime, when we fall behind). Kept by tick; only
        // those before this one are used for it.
        let bound = Some(s.tick + shared_types::sequence::WINDOW);
        health.drain(bound)?;
        // Lockstep: the plant had Health_{k−1} before it published Sensor_k, but the FDI's send
        // may not have reached our queue yet; wait for it (if the FDI answered Sensor_{k−1}: it
        // did when that sample was good, which it was if we took it), so the run stays
        // bit-identical to in-process. Realtime never waits.
        let answered_before = previous == Some(s.tick.wrapping_sub(1));
        if args.mode == PipelineMode::Lockstep && health.heard() && answered_before {
            // The FDI gone or hung: the flight goes on without it (nominal allocation).
            health.await_tick(&t, stop, s.tick - 1, bound)?;
        }
        let mut cmd = ctrl.step(&s, health.ring().newest_before(s.tick));
        let refused = sensor.rejected().total() + health.rejected().total();
        cmd.rejected = u32::try_from(refused).unwrap_or(u32::MAX);
        cmd.stamp_ns = now_ns();
        command.send(cmd)?;
        staleness.follow(&cmd);
        previous = Some(s.tick);
        compute.record(cmd.stamp_ns.saturating_sub(s.stamp_ns));
    }
    stats.timing(sensor.first_sample_ns(), sensor.polled_ns());
    stats.stream(Stream::Sensor, sensor.rejected(), sensor.lost());
    stats.stream(Stream::Health, health.rejected(), health.lost());
    stats.guarded = u64::from(ctrl.guarded());
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir)?;
        compute.write_hgrm(std::fs::File::create(dir.join("controller_publish.hgrm"))?)?;
        stats.write(dir)?;
    }
    Ok(command.sent())
}

/// Says once when the FDI falls silent (or comes back): the allocation is then nominal.
/// (Disarmed, no allocation uses health: nothing to say.)
#[derive(Default)]
struct Staleness {
    fresh: bool,
    announced: bool,
}

impl Staleness {
    fn follow(&mut self, cmd: &CommandSample) {
        let armed = cmd
            .flight_mode()
            .is_some_and(shared_types::FlightMode::is_armed);
        let fresh = cmd.health_tick != shared_types::samples::NO_TICK || !armed;
        if fresh == self.fresh || cmd.tick == 0 {
            return;
        }
        if fresh {
            if self.announced {
                eprintln!(
                    "controller-proc: health samples resumed at tick {}",
                    cmd.tick
                );
            }
        } else {
            self.announced = true;
            eprintln!(
                "controller-proc: no health sample for {} ticks at tick {}: nominal allocation",
                controller_proc::HEALTH_STALE_TICKS,
                cmd.tick
            );
        }
        self.fresh = fresh;
    }
}
