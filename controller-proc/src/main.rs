//! `controller-proc`: the flight controller as a process. Answers every SensorSample with a
//! CommandSample, using the newest HealthSample of an earlier tick (DESIGN.md §3).
//!
//! Health handling: the allocation uses γ̂ from the newest valid HealthSample whose tick is
//! before the sensor tick; when health samples stop (the FDI died) they go stale after
//! `HEALTH_STALE_TICKS` and the allocation returns to nominal (identity, eq. 4.26 with γ = 0),
//! which the controller's integrators then fly on. A missing plant (no sensor sample for 1 s and
//! the plant's node gone) ends the process with an error.

use anyhow::{Result, bail};
use clap::Parser;
use controller_proc::Controller;
use shared_types::cli::ProcessArgs;
use shared_types::latency::LatencyRecorder;
use shared_types::rt::now_ns;
use shared_types::samples::SENSOR_FLAG_END;
use shared_types::services::Stream;
use shared_types::transport::{FLIGHT_BUFFER, Transport};
use shared_types::{CommandSample, HealthSample, SensorSample, TICK_NS};
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};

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

/// Newest valid health samples, kept so that the one of an *earlier* tick can be chosen.
struct HealthRing {
    ring: [Option<HealthSample>; FLIGHT_BUFFER],
}

impl HealthRing {
    fn push(&mut self, h: HealthSample) {
        if let Some(slot) = self
            .ring
            .iter_mut()
            .min_by_key(|s| s.map_or(0, |h| h.tick + 1))
        {
            *slot = Some(h);
        }
    }
    fn before(&self, tick: u64) -> Option<&HealthSample> {
        self.ring
            .iter()
            .flatten()
            .filter(|h| h.tick < tick)
            .max_by_key(|h| h.tick)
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
    let wake = args.wake();
    let t = Transport::new("controller", &args.domain)?;
    let sensor = t.inbox::<SensorSample>(Stream::Sensor, FLIGHT_BUFFER)?;
    let health = t.inbox::<HealthSample>(Stream::Health, FLIGHT_BUFFER)?;
    let mut command = t.outbox::<CommandSample>(Stream::Command, args.mode.delivery())?;

    let mut ctrl = Controller::new(&scenario).with_fault_tolerance(!cli.no_fault_tolerance);
    let mut ring = HealthRing {
        ring: [None; FLIGHT_BUFFER],
    };
    let mut compute = LatencyRecorder::new(1, u64::MAX);
    let mut rejected: u32 = 0;
    let mut last_cmd = CommandSample::zeroed();
    let mut health_fresh = false;
    let mut announced_stale = false;
    let mut last_stamp = 0u64;
    let mut last_seen = now_ns();
    while !stop.load(Relaxed) {
        let expected = if last_stamp == 0 {
            0
        } else {
            last_stamp + TICK_NS
        };
        let Some(s) = sensor.recv_until(wake, expected, now_ns() + 1_000_000_000, stop)? else {
            if stop.load(Relaxed) {
                break;
            }
            t.cleanup_dead_nodes();
            let quiet_s = (now_ns() - last_seen) as f64 * 1e-9;
            if last_stamp == 0 && quiet_s < args.startup_timeout_s {
                continue; // the plant waits for every peer before its first tick
            }
            if sensor.publishers() == 0 {
                bail!("plant-proc is gone: no sensor sample for {quiet_s:.1} s and no publisher");
            }
            if quiet_s > 5.0 {
                bail!("no sensor sample for {quiet_s:.1} s");
            }
            continue;
        };
        last_seen = now_ns();
        if s.flags & SENSOR_FLAG_END != 0 {
            break;
        }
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
        last_stamp = s.stamp_ns;
        while let Some(h) = health.try_recv()? {
            if h.validate().is_ok() {
                ring.push(h);
            } else {
                rejected = rejected.saturating_add(1);
            }
        }
        let mut cmd = ctrl.step(&s, ring.before(s.tick));
        cmd.rejected = rejected;
        cmd.stamp_ns = now_ns();
        command.send(cmd)?;
        // Say once when the FDI falls silent (or comes back): the allocation is then nominal.
        let fresh = cmd.health_tick != shared_types::samples::NO_TICK;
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
