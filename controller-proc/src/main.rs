//! `controller-proc`: the flight controller as a process. Answers every SensorSample with a
//! CommandSample, using the newest HealthSample of an earlier tick (docs/ARCHITECTURE.md §3).
//!
//! Health handling: the allocation uses γ̂ from the newest valid HealthSample whose tick is
//! before the sensor tick; when health samples stop (the FDI died) they go stale after
//! `HEALTH_STALE_TICKS` and the allocation returns to nominal (identity, eq. 4.26 with γ = 0),
//! which the controller's integrators then fly on. A missing plant (no sensor sample for 1 s and
//! the plant's node gone) ends the process with an error.

use anyhow::Result;
use clap::Parser;
use controller_proc::Controller;
use shared_types::cli::{PipelineMode, ProcessArgs};
use shared_types::latency::LatencyRecorder;
use shared_types::rt::now_ns;
use shared_types::services::Stream;
use shared_types::transport::{FLIGHT_BUFFER, PeerWait, SensorFeed, TickRing, Transport};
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
    args.apply_rt(
        "controller-proc",
        shared_types::rt::priority::CONTROLLER,
        Some(0),
    );
    let wake = args.wake;
    let t = Transport::new("controller", &args.domain)?;
    let mut sensor = SensorFeed::new(&t, wake, args.startup_timeout_s)?;
    let health = t.inbox::<HealthSample>(Stream::Health, FLIGHT_BUFFER)?;
    let mut command = t.outbox::<CommandSample>(Stream::Command, args.mode.delivery())?;

    let mut ctrl = Controller::new(&scenario).with_fault_tolerance(!cli.no_fault_tolerance);
    let mut ring = TickRing::<HealthSample>::default();
    let lockstep = args.mode == PipelineMode::Lockstep;
    let mut seen_health = false;
    let mut compute = LatencyRecorder::new(1, u64::MAX);
    let mut rejected: u32 = 0;
    let mut last_cmd = CommandSample::zeroed();
    let mut health_fresh = false;
    let mut announced_stale = false;
    while let Some(s) = sensor.next(&t, stop)? {
        if s.validate().is_err() {
            // Rejected, never propagated: the tick is still answered, holding the last command
            // (or motors off before the first), so the plant and the FDI see no gap.
            rejected = rejected.saturating_add(1);
            let mut held = last_cmd;
            held.tick = s.tick;
            held.sensor_stamp_ns = s.stamp_ns;
            held.rejected = rejected;
            held.stamp_ns = now_ns();
            command.send(held)?;
            continue;
        }
        let mut take = |h: HealthSample, ring: &mut TickRing<HealthSample>| {
            if h.validate().is_ok() {
                ring.push(h);
            } else {
                rejected = rejected.saturating_add(1);
            }
        };
        while let Some(h) = health.try_recv()? {
            take(h, &mut ring);
            seen_health = true;
        }
        // Lockstep: the plant had Health_{k−1} before it published Sensor_k, but the FDI's send
        // may not have reached our queue yet; wait for it (briefly: if the FDI died the plant
        // says so), so the run stays bit-identical to in-process. Realtime never waits.
        if lockstep && seen_health && s.tick > 0 && ring.at(s.tick - 1).is_none() {
            let wait = health.await_peer(&t, stop, |h| {
                take(h, &mut ring);
                ring.at(s.tick - 1).is_some()
            })?;
            // The FDI gone or hung: stop waiting for it (the flight never depends on it).
            seen_health = wait == PeerWait::Arrived;
        }
        let mut cmd = ctrl.step(&s, ring.newest_before(s.tick));
        cmd.rejected = rejected;
        cmd.stamp_ns = now_ns();
        command.send(cmd)?;
        // Say once when the FDI falls silent (or comes back): the allocation is then nominal.
        // (Disarmed, no allocation uses health: nothing to say.)
        let armed = cmd
            .flight_mode()
            .is_some_and(shared_types::FlightMode::is_armed);
        let fresh = cmd.health_tick != shared_types::samples::NO_TICK || !armed;
        if fresh != health_fresh && s.tick > 0 {
            if fresh {
                if announced_stale {
                    eprintln!("controller-proc: health samples resumed at tick {}", s.tick);
                }
            } else {
                announced_stale = true;
                eprintln!(
                    "controller-proc: no health sample for {} ticks at tick {}: nominal allocation",
                    controller_proc::HEALTH_STALE_TICKS,
                    s.tick
                );
            }
            health_fresh = fresh;
        }
        last_cmd = cmd;
        compute.record(cmd.stamp_ns - s.stamp_ns);
    }
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir)?;
        compute.write_hgrm(std::fs::File::create(dir.join("controller_publish.hgrm"))?)?;
    }
    Ok(command.sent())
}
