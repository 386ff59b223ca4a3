//! `fdi-proc`: fault detection and isolation as a process. Answers every SensorSample with a
//! HealthSample, driving the observers with the command the plant applied over the last tick
//! (the one whose tick the sensor sample names), never with the truth.

use anyhow::{Result, bail};
use clap::Parser;
use fdi_proc::Fdi;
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

/// The last commands (as many as the subscriber can queue), so the one the plant applied can
/// be picked by tick even when this process lags behind.
struct CommandRing {
    ring: [Option<CommandSample>; FLIGHT_BUFFER],
}

impl CommandRing {
    fn push(&mut self, c: CommandSample) {
        if let Some(slot) = self
            .ring
            .iter_mut()
            .min_by_key(|s| s.map_or(0, |c| c.tick + 1))
        {
            *slot = Some(c);
        }
    }
    /// The command of `tick`, else the newest before `before`.
    fn applied(&self, tick: u64, before: u64) -> Option<&CommandSample> {
        self.ring
            .iter()
            .flatten()
            .find(|c| c.tick == tick)
            .or_else(|| {
                self.ring
                    .iter()
                    .flatten()
                    .filter(|c| c.tick < before)
                    .max_by_key(|c| c.tick)
            })
    }
}

fn run(args: &ProcessArgs, stop: &AtomicBool) -> Result<u64> {
    let scenario = args.load_scenario()?;
    // Real-time set-up before the ports exist, so peers never see us half-ready.
    args.apply_rt("fdi-proc", shared_types::rt::priority::FDI, Some(1));
    let wake = args.wake();
    let t = Transport::new("fdi", &args.domain)?;
    let sensor = t.inbox::<SensorSample>(Stream::Sensor, FLIGHT_BUFFER)?;
    let command = t.inbox::<CommandSample>(Stream::Command, FLIGHT_BUFFER)?;
    let mut health = t.outbox::<HealthSample>(Stream::Health, args.mode.delivery())?;

    let mut fdi = Fdi::new(&scenario);
    let mut ring = CommandRing {
        ring: [None; FLIGHT_BUFFER],
    };
    let mut compute = LatencyRecorder::new(1, u64::MAX);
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
                continue;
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
        last_stamp = s.stamp_ns;
        while let Some(c) = command.try_recv()? {
            ring.push(c);
        }
        // The library validates both samples, counts rejections and holds its state on a bad one.
        let mut h = fdi.step(&s, ring.applied(s.cmd_tick, s.tick));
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
