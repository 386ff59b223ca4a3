//! The plant as a process: the clock of the pipeline (docs/ARCHITECTURE.md §3).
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
use shared_types::feed::{Intake, ProcessStats};
use shared_types::latency::LatencyRecorder;
use shared_types::rt::{now_ns, sleep_until_ns};
use shared_types::samples::{SENSOR_FLAG_END, SENSOR_FLAG_GLITCH};
use shared_types::services::Stream;
use shared_types::transport::{Outbox, PeerWait, Transport, Wake};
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

/// Lead of the first tick over the start of the clock, ticks (time for every peer to be waiting).
const START_LEAD_TICKS: u64 = 100;

struct Ports {
    sensor: Outbox<SensorSample>,
    truth: Outbox<TruthSample>,
    command: Intake<CommandSample>,
    health: Intake<HealthSample>,
}

/// A hostile sample the plant publishes after the regular one of a tick (test aid: every
/// receiver must refuse it, count it, and fly on as if it had never been sent).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Hostile {
    /// The next tick with a NaN gyro.
    Nan,
    /// The next tick with an infinite accelerometer.
    Inf,
    /// A tick 5,000 ahead, stamped now.
    Future,
    /// A tick 10 behind.
    Past,
    /// The same tick again.
    Duplicate,
    /// The next tick with another layout version.
    Layout,
}

impl Hostile {
    /// The hostile sample to send after `s`.
    pub fn forge(self, s: &SensorSample) -> SensorSample {
        let mut h = *s;
        h.flags |= SENSOR_FLAG_GLITCH;
        match self {
            Self::Nan => {
                h.tick += 1;
                h.gyro_radps[1] = f64::NAN;
            }
            Self::Inf => {
                h.tick += 1;
                h.accel_mps2[0] = f64::INFINITY;
            }
            Self::Future => h.tick += 5_000,
            Self::Past => h.tick = h.tick.saturating_sub(10),
            Self::Duplicate => {}
            Self::Layout => {
                h.tick += 1;
                h.layout_version = h.layout_version.wrapping_add(1);
            }
        }
        h.stamp_ns = now_ns();
        h
    }
}

/// Hostile samples to send: kind and tick (`KIND@TICK`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Injection {
    /// What to send.
    pub kind: Hostile,
    /// After the regular sample of this tick.
    pub tick: u64,
}

impl core::str::FromStr for Injection {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        use clap::ValueEnum;
        let (k, t) = s
            .split_once('@')
            .ok_or_else(|| format!("'{s}': expected KIND@TICK, e.g. future@5000"))?;
        Ok(Self {
            kind: Hostile::from_str(k, true).map_err(|e| format!("'{s}': {e}"))?,
            tick: t
                .parse()
                .map_err(|_| format!("'{s}': '{t}' is not a tick"))?,
        })
    }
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

/// The plant process's state between ticks.
struct Node<'a> {
    t: Transport,
    ports: Ports,
    plant: Plant,
    aids: &'a TestAids,
    sum: Summary,
    /// The newest valid command and when it arrived.
    newest: Option<CommandSample>,
    received_ns: u64,
    /// The last sensor sample published fails its own checks (a glitch injected as a test
    /// aid): nobody answers it, so nobody is waited for and no miss is counted.
    unanswerable: bool,
    /// Lockstep waits for the FDI's answer while it lives.
    wait_fdi: bool,
    step_hist: LatencyRecorder,
}

/// The plant's test aids: samples that every receiver must refuse.
#[derive(Debug, Clone, Default)]
pub struct TestAids {
    /// Ticks whose regular sample is corrupted (NaN gyro, impossible acceleration).
    pub glitch_ticks: Vec<u64>,
    /// Hostile samples sent after the regular ones.
    pub inject: Vec<Injection>,
}

impl Node<'_> {
    /// Latch the newest command held and integrate [t_{k−1}, t_k]; a tick without the command
    /// answering Sensor_{k−1} is a deadline miss.
    fn advance(&mut self, k: u64) -> Result<()> {
        // Take whatever else arrived (late answers), newest wins.
        self.ports.command.drain(Some(k - 1))?;
        self.note_newest();
        if self.newest.is_none_or(|c| c.tick != k - 1) && !self.unanswerable {
            self.sum.deadline_misses += 1;
        }
        if let Some(c) = self.newest {
            self.plant.apply(&c);
        }
        let t_step = now_ns();
        self.plant.step();
        self.step_hist.record(now_ns() - t_step);
        Ok(())
    }

    /// Publish Sensor_k (with the end marker on the last tick) and Truth_k.
    fn publish(&mut self, k: u64, end: bool) -> Result<SensorSample> {
        let mut s = self.plant.sense();
        if self.aids.glitch_ticks.contains(&k) {
            // Test aid: a sensor glitch (NaN gyro, impossible acceleration) that every receiver
            // must reject and count.
            s.gyro_radps[0] = f64::NAN;
            s.accel_mps2[2] = 1e6;
            s.flags |= SENSOR_FLAG_GLITCH;
        }
        s.cmd_received_ns = if self.newest.is_some_and(|c| c.tick == s.cmd_tick) {
            self.received_ns
        } else {
            0
        };
        if end {
            s.flags |= SENSOR_FLAG_END;
        }
        s.stamp_ns = now_ns();
        self.ports.sensor.send(s)?;
        self.unanswerable = s.validate().is_err();
        for i in self.aids.inject.iter().filter(|i| i.tick == k) {
            self.ports.sensor.send(i.kind.forge(&s))?;
        }
        let mut truth = self.plant.truth();
        truth.stamp_ns = s.stamp_ns;
        truth.cmd_deadline_misses = self.sum.deadline_misses;
        truth.cmd_rejected = self.sum.rejected;
        self.ports.truth.send(truth)?;
        self.sum.ticks += 1;
        Ok(s)
    }

    /// The newest command kept, noting when it arrived.
    fn note_newest(&mut self) {
        if let Some(c) = self.ports.command.ring().newest()
            && self.newest.is_none_or(|n| c.tick > n.tick)
        {
            self.newest = Some(*c);
            self.received_ns = now_ns();
        }
        self.sum.rejected =
            u32::try_from(self.ports.command.rejected().total()).unwrap_or(u32::MAX);
    }

    fn answered(&self, k: u64) -> bool {
        self.newest.is_some_and(|c| c.tick >= k)
    }

    /// Realtime: wait for Command_k until the next tick's deadline, never longer. Always blocked
    /// on the event: the plant only needs the command before the next tick, and spinning at the
    /// plant's priority would starve the controller sharing its core.
    fn await_command_by(&mut self, k: u64, deadline_ns: u64, stop: &AtomicBool) -> Result<()> {
        while !self.answered(k) {
            match self
                .ports
                .command
                .receive_until(Wake::Event, deadline_ns, stop, Some(k))?
            {
                Some(_) => self.note_newest(),
                None => break,
            }
        }
        self.note_newest();
        Ok(())
    }

    /// Lockstep: wait for Command_k (the flight cannot go on without it) and Health_k (while the
    /// FDI lives: the flight never depends on it).
    fn await_peers(&mut self, k: u64, stop: &AtomicBool) -> Result<()> {
        if self.unanswerable {
            return Ok(());
        }
        if !self.answered(k) {
            let wait = self.ports.command.await_tick(&self.t, stop, k, Some(k))?;
            self.note_newest();
            match wait {
                PeerWait::Arrived | PeerWait::Stopped => {}
                PeerWait::Gone => bail!("controller-proc is gone (its node died or left)"),
                PeerWait::Silent => bail!("controller-proc did not answer tick {k} in time"),
            }
        }
        if self.wait_fdi {
            match self.ports.health.await_tick(&self.t, stop, k, Some(k))? {
                PeerWait::Arrived | PeerWait::Stopped => {}
                PeerWait::Gone => {
                    eprintln!(
                        "plant-proc: fdi-proc is gone at tick {k}; lockstep goes on without it"
                    );
                    self.wait_fdi = false;
                }
                PeerWait::Silent => bail!("fdi-proc did not answer tick {k} in time"),
            }
        }
        Ok(())
    }
}

/// Run the plant until the scenario ends or `stop` is set.
pub fn run(
    args: &ProcessArgs,
    peers: &[Peer],
    aids: &TestAids,
    stop: &AtomicBool,
) -> Result<Summary> {
    let scenario = args.load_scenario()?;
    // Real-time set-up first: a peer that sees our ports must find us ready (mlockall faults in
    // every mapping, including the shared memory the ports create).
    args.apply_rt("plant-proc", shared_types::rt::placement::PLANT);
    let t = Transport::new("plant", &args.domain)?;
    let delivery = args.mode.delivery();
    let ports = Ports {
        sensor: t.outbox(Stream::Sensor, delivery)?,
        truth: t.outbox(Stream::Truth, delivery)?,
        command: Intake::new(&t, Stream::Command)?,
        health: Intake::new(&t, Stream::Health)?,
    };
    wait_for_peers(&t, &ports, peers, args.startup_timeout_s, stop)
        .context("starting the pipeline")?;
    let mut node = Node {
        t,
        ports,
        plant: plant_proc::Plant::new(&scenario),
        aids,
        sum: Summary::default(),
        newest: None,
        received_ns: 0,
        unanswerable: false,
        wait_fdi: peers.contains(&Peer::Fdi),
        step_hist: LatencyRecorder::new(),
    };
    let ticks = scenario.ticks();
    let lockstep = args.mode == PipelineMode::Lockstep;
    let t0 = now_ns() + START_LEAD_TICKS * TICK_NS;
    for k in 0..=ticks {
        if stop.load(Relaxed) {
            node.sum.interrupted = true;
            break;
        }
        if k > 0 {
            if !lockstep {
                sleep_until_ns(t0 + k * TICK_NS);
            }
            node.advance(k)?;
        }
        let end = k == ticks;
        node.publish(k, end)?;
        if end {
            break;
        }
        if lockstep {
            node.await_peers(k, stop)?;
        } else {
            node.await_command_by(k, t0 + (k + 1) * TICK_NS, stop)?;
        }
    }
    if node.sum.interrupted {
        // Tell the others the run is over (as the next tick of the stream, so that it belongs).
        let mut s = node.plant.sense();
        s.tick = node.plant.tick() + 1;
        s.flags |= SENSOR_FLAG_END;
        s.stamp_ns = now_ns();
        node.ports.sensor.send(s).ok();
    }
    if let Some(dir) = &args.out {
        write_hist(dir, "plant_step", &node.step_hist)?;
        let mut stats = ProcessStats::new("plant");
        let (c, h) = (&node.ports.command, &node.ports.health);
        stats.stream(Stream::Command, c.rejected(), c.lost());
        stats.stream(Stream::Health, h.rejected(), h.lost());
        stats.timing(t0, 0);
        stats.write(dir)?;
    }
    Ok(node.sum)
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
