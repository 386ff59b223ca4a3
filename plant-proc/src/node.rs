//! The plant as a process: the clock of the pipeline (DESIGN.md §3).
//!
//! Realtime: Sensor_k is published at t_0 + k·1 ms (absolute-deadline sleeps, no drift). Between
//! ticks the plant waits — until the next deadline, never longer — for Command_k, notes when it
//! arrived (carried in Sensor_{k+1}.cmd_received_ns, from which the monitor builds the
//! control-loop histogram), then at t_{k+1} integrates [t_k, t_{k+1}] with the newest command it
//! holds (zero-order hold). A tick without a fresh command is a deadline miss, counted.
//!
//! Lockstep: after Sensor_k the plant waits for Command_k and Health_k, then steps at once.

use anyhow::{Context, Result, bail};
use plant_proc::Plant;
use shared_types::cli::{PipelineMode, ProcessArgs};
use shared_types::latency::LatencyRecorder;
use shared_types::rt::{now_ns, sleep_until_ns};
use shared_types::samples::{NO_TICK, SENSOR_FLAG_END};
use shared_types::services::Stream;
use shared_types::transport::{FLIGHT_BUFFER, Inbox, Outbox, Transport, Wake};
use shared_types::{CommandSample, HealthSample, SensorSample, TICK_NS, TruthSample};
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};

/// Peers the plant waits for before starting the clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Peer {
    /// controller-proc (publishes commands).
    Controller,
    /// fdi-proc (publishes health).
    Fdi,
    /// monitor-proc (reads truth).
    Monitor,
}

/// What the run did.
#[derive(Debug, Default)]
pub struct Summary {
    /// Sensor samples published.
    pub ticks: u64,
    /// Ticks stepped without a fresh command.
    pub deadline_misses: u32,
    /// Commands refused by validation.
    pub rejected: u32,
    /// Ended by Ctrl-C / SIGTERM.
    pub interrupted: bool,
}

struct Ports {
    sensor: Outbox<SensorSample>,
    truth: Outbox<TruthSample>,
    command: Inbox<CommandSample>,
    health: Inbox<HealthSample>,
}

fn wait_for_peers(
    t: &Transport,
    p: &Ports,
    peers: &[Peer],
    timeout_s: f64,
    stop: &AtomicBool,
) -> Result<()> {
    let deadline = now_ns() + (timeout_s * 1e9) as u64;
    let want_sensor_subs = peers.len();
    loop {
        let ready = peers.iter().all(|peer| match peer {
            Peer::Controller => p.command.publishers() >= 1,
            Peer::Fdi => p.health.publishers() >= 1,
            Peer::Monitor => p.truth.subscribers() >= 1,
        }) && p.sensor.subscribers() >= want_sensor_subs;
        if ready {
            return Ok(());
        }
        if stop.load(Relaxed) {
            bail!("stopped while waiting for {peers:?}");
        }
        if now_ns() > deadline {
            bail!(
                "peers {peers:?} not connected after {timeout_s} s (sensor subscribers {}, command publishers {}, health publishers {})",
                p.sensor.subscribers(),
                p.command.publishers(),
                p.health.publishers()
            );
        }
        t.cleanup_dead_nodes();
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
}

/// Run the plant until the scenario ends or `stop` is set.
pub fn run(
    args: &ProcessArgs,
    peers: &[Peer],
    glitch_ticks: &[u64],
    stop: &AtomicBool,
) -> Result<Summary> {
    let scenario = args.load_scenario()?;
    // Real-time set-up first: a peer that sees our ports must find us ready (mlockall faults in
    // every mapping, including the shared memory the ports create).
    args.apply_rt("plant-proc", shared_types::rt::priority::PLANT, Some(0));
    let t = Transport::new("plant", &args.domain)?;
    let delivery = args.mode.delivery();
    let mut p = Ports {
        sensor: t.outbox(Stream::Sensor, delivery)?,
        truth: t.outbox(Stream::Truth, delivery)?,
        command: t.inbox(Stream::Command, FLIGHT_BUFFER)?,
        health: t.inbox(Stream::Health, FLIGHT_BUFFER)?,
    };
    wait_for_peers(&t, &p, peers, args.startup_timeout_s, stop).context("starting the pipeline")?;

    let mut plant = Plant::new(&scenario);
    let ticks = scenario.ticks();
    let mut step_hist = LatencyRecorder::new(1, u64::MAX);
    let mut sum = Summary::default();
    let mut newest: Option<CommandSample> = None;
    let mut received_ns = 0u64;
    let mut last_health = NO_TICK;
    let mut wait_fdi = peers.contains(&Peer::Fdi);
    let lockstep = args.mode == PipelineMode::Lockstep;
    let t0 = now_ns() + 100 * TICK_NS;

    for k in 0..=ticks {
        if stop.load(Relaxed) {
            sum.interrupted = true;
            break;
        }
        if k > 0 {
            if !lockstep {
                sleep_until_ns(t0 + k * TICK_NS);
            }
            // Take whatever else arrived (late answers), newest wins.
            drain_commands(&p.command, &mut newest, &mut received_ns, &mut sum)?;
            let on_time = newest.is_some_and(|c| c.tick == k - 1);
            if !on_time {
                sum.deadline_misses += 1;
            }
            if let Some(c) = newest {
                plant.apply(&c);
            }
            let t_step = now_ns();
            plant.step();
            step_hist.record(now_ns() - t_step);
        }
        let mut s = plant.sense();
        if glitch_ticks.contains(&k) {
            // Test aid: a sensor glitch (NaN gyro, impossible acceleration) that every receiver
            // must reject and count.
            s.gyro_radps[0] = f64::NAN;
            s.accel_mps2[2] = 1e6;
            s.flags |= shared_types::samples::SENSOR_FLAG_GLITCH;
        }
        s.cmd_received_ns = if newest.is_some_and(|c| c.tick == s.cmd_tick) {
            received_ns
        } else {
            0
        };
        let end = k == ticks;
        if end {
            s.flags |= SENSOR_FLAG_END;
        }
        s.stamp_ns = now_ns();
        p.sensor.send(s)?;
        let mut truth = plant.truth();
        truth.stamp_ns = s.stamp_ns;
        truth.cmd_deadline_misses = sum.deadline_misses;
        truth.cmd_rejected = sum.rejected;
        p.truth.send(truth)?;
        sum.ticks += 1;
        if end {
            break;
        }
        // Wait for Command_k: until the next tick's deadline (realtime) or for as long as the
        // controller lives (lockstep).
        let deadline = if lockstep {
            now_ns() + 2_000_000_000
        } else {
            t0 + (k + 1) * TICK_NS
        };
        // Always block on the event here: the plant only needs the command before the next tick,
        // and spinning at the plant's priority would starve the controller sharing its core.
        let wake = Wake::Event;
        while newest.is_none_or(|c| c.tick < k) {
            match p
                .command
                .recv_until(wake, s.stamp_ns + 30_000, deadline, stop)?
            {
                Some(c) => accept_command(c, &mut newest, &mut received_ns, &mut sum),
                None => break,
            }
        }
        if lockstep {
            if newest.is_none_or(|c| c.tick < k) && !stop.load(Relaxed) {
                check_alive(&t, &p.command, "controller-proc")?;
                bail!("controller-proc did not answer tick {k} within 2 s");
            }
            if wait_fdi {
                let give_up = now_ns() + 2_000_000_000;
                while last_health < k || last_health == NO_TICK {
                    match p
                        .health
                        .recv_until(Wake::Event, 0, now_ns() + 100_000_000, stop)?
                    {
                        Some(h) => last_health = h.tick,
                        None if stop.load(Relaxed) => break,
                        None => {
                            // The flight never depends on the FDI: if it is gone, go on without it.
                            if check_alive(&t, &p.health, "fdi-proc").is_err() {
                                eprintln!(
                                    "plant-proc: fdi-proc is gone at tick {k}; lockstep goes on without it"
                                );
                                wait_fdi = false;
                                break;
                            }
                            if now_ns() < give_up {
                                continue;
                            }
                            bail!("fdi-proc did not answer tick {k} within 2 s");
                        }
                    }
                }
            }
        }
    }
    if sum.interrupted {
        // Tell the others the run is over.
        let mut s = plant.sense();
        s.flags |= SENSOR_FLAG_END;
        s.stamp_ns = now_ns();
        p.sensor.send(s).ok();
    }
    if let Some(dir) = &args.out {
        write_hist(dir, "plant_step", &step_hist)?;
    }
    Ok(sum)
}

fn accept_command(
    c: CommandSample,
    newest: &mut Option<CommandSample>,
    received_ns: &mut u64,
    sum: &mut Summary,
) {
    if c.validate().is_err() {
        sum.rejected += 1;
        return;
    }
    if newest.is_none_or(|n| c.tick > n.tick) {
        *newest = Some(c);
        *received_ns = now_ns();
    }
}

fn drain_commands(
    inbox: &Inbox<CommandSample>,
    newest: &mut Option<CommandSample>,
    received_ns: &mut u64,
    sum: &mut Summary,
) -> Result<()> {
    while let Some(c) = inbox.try_recv()? {
        accept_command(c, newest, received_ns, sum);
    }
    Ok(())
}

fn check_alive<T: core::fmt::Debug + Copy + iceoryx2::prelude::ZeroCopySend + 'static>(
    t: &Transport,
    inbox: &Inbox<T>,
    who: &str,
) -> Result<()> {
    t.cleanup_dead_nodes();
    if inbox.publishers() == 0 {
        bail!("{who} is gone (its node died or left)");
    }
    Ok(())
}

/// Write `<dir>/<name>.hgrm` (the monitor writes the interval logs of the pipeline histograms).
pub fn write_hist(dir: &std::path::Path, name: &str, h: &LatencyRecorder) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let path = dir.join(format!("{name}.hgrm"));
    h.write_hgrm(
        std::fs::File::create(&path).with_context(|| format!("creating {}", path.display()))?,
    )?;
    Ok(())
}
