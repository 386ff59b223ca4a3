//! The monitor's side of the four streams: receive every sample, account for each stream's
//! sequence, join the samples of one tick in a preallocated ring, hand complete ticks to the
//! [`Scorer`] in order, and record the pipeline's latencies from the stamps the samples carry
//! (docs/ARCHITECTURE.md §3):
//! detection loop = Health_k.stamp − Health_k.sensor_stamp; control loop =
//! Sensor_{k+1}.cmd_received − Sensor_k.stamp; end to end = Health_k received here − Sensor_k.stamp.

use crate::flightlog::{LogWriter, Row};
use crate::foxglove::server::{LiveFeed, ServerCounts};
use crate::foxglove::{self, Encoder, McapRecorder, TickSamples};
use crate::ground::GroundLink;
use crate::report::{Latency, LatencySummary, Samples};
use crate::score::{Scorer, Stamps};
use shared_types::encode::Le;
use shared_types::feed::Ticked;
use shared_types::latency::LatencyRecorder;
use shared_types::rt::now_ns;
use shared_types::samples::{NO_TICK, SENSOR_FLAG_END};
use shared_types::sequence::{Accept, Reject, Rejections, Sequence};
use shared_types::services::{PerStream, Stream};
use shared_types::transport::{Inbox, MONITOR_BUFFER, Transport, TransportError, Wake};
use shared_types::{
    CommandSample, HealthSample, Scenario, SensorSample, TICK_NS, TICK_S, TruthSample,
};
use std::io::Write;
use std::path::Path;

/// Ticks the join ring holds.
const RING: usize = 1024;
/// A tick this far behind the newest sensor sample is handed on incomplete.
const GIVE_UP_TICKS: u64 = 512;
/// How long the monitor sleeps on the health stream's event before it looks at the others, ns.
const WAKE_NS: u64 = 2_000_000;

#[derive(Clone, Copy)]
struct Slot {
    tick: u64,
    sensor_stamp: u64,
    sensor: Option<SensorSample>,
    truth: Option<TruthSample>,
    cmd: Option<CommandSample>,
    health: Option<HealthSample>,
}

const EMPTY: Slot = Slot {
    tick: NO_TICK,
    sensor_stamp: 0,
    sensor: None,
    truth: None,
    cmd: None,
    health: None,
};

/// The monitor's subscribers.
pub struct Inboxes {
    sensor: Inbox<SensorSample>,
    truth: Inbox<TruthSample>,
    command: Inbox<CommandSample>,
    health: Inbox<HealthSample>,
}

impl Inboxes {
    /// Subscribe to every stream of `t`'s domain.
    pub fn open(t: &Transport) -> Result<Self, TransportError> {
        Ok(Self {
            sensor: t.inbox(Stream::Sensor, MONITOR_BUFFER)?,
            truth: t.inbox(Stream::Truth, MONITOR_BUFFER)?,
            command: t.inbox(Stream::Command, MONITOR_BUFFER)?,
            health: t.inbox(Stream::Health, MONITOR_BUFFER)?,
        })
    }
}

/// Stream accounting, the join ring and the latency histograms.
pub struct Collector {
    ring: Vec<Slot>,
    next: u64,
    newest_sensor: u64,
    seq: PerStream<Sequence>,
    refused: PerStream<Rejections>,
    /// Ticks of regular sensor samples refused for their content (no answer to them is lost).
    refused_ticks: [u64; 64],
    /// How many regular sensor ticks were refused for their content (never answered).
    refused_regular: u64,
    received: PerStream<u64>,
    lost: u64,
    late_health: u64,
    detection: LatencyRecorder,
    control: LatencyRecorder,
    end_to_end: LatencyRecorder,
    plant_misses: u32,
    /// Samples rejected by plant, controller and FDI (their running counts).
    rejected_by: [u64; 3],
    end_seen: bool,
    streams: Option<Recording>,
    flight_log: Option<FlightLog>,
    mcap: Option<McapRecorder>,
    ground: Option<GroundLink>,
    foxglove: Option<Encoder<LiveFeed>>,
    realtime: bool,
}

/// What the collector writes into the run folder beside the latency logs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Keep {
    /// Every command and health sample: `commands.bin`, `health.bin`.
    pub streams: bool,
    /// `flight.csv` (docs/LOG.md).
    pub flight_log: bool,
    /// `run.mcap` (docs/MCAP.md).
    pub mcap: bool,
}

/// `flight.csv` (docs/LOG.md), a row per tick as ticks are handed on: the sensor sample and the
/// command the plant applied over the interval ending at it.
struct FlightLog {
    writer: LogWriter<std::io::BufWriter<std::fs::File>>,
    error: Option<std::io::Error>,
}

/// `commands.bin` and `health.bin`, written as the samples come (docs/LAYOUT.md's bytes).
struct Recording {
    commands: std::io::BufWriter<std::fs::File>,
    health: std::io::BufWriter<std::fs::File>,
    buf: Vec<u8>,
    error: Option<std::io::Error>,
}

impl Recording {
    fn create(dir: &Path) -> std::io::Result<Self> {
        let open = |n: &str| std::fs::File::create(dir.join(n)).map(std::io::BufWriter::new);
        Ok(Self {
            commands: open("commands.bin")?,
            health: open("health.bin")?,
            buf: Vec::with_capacity(256),
            error: None,
        })
    }

    fn put<T: Le>(
        buf: &mut Vec<u8>,
        out: &mut impl Write,
        v: &T,
        error: &mut Option<std::io::Error>,
    ) {
        if error.is_some() {
            return;
        }
        buf.clear();
        v.put(buf);
        if let Err(e) = out.write_all(buf) {
            *error = Some(e);
        }
    }

    fn command(&mut self, c: &CommandSample) {
        Self::put(&mut self.buf, &mut self.commands, c, &mut self.error);
    }

    fn health(&mut self, h: &HealthSample) {
        Self::put(&mut self.buf, &mut self.health, h, &mut self.error);
    }

    fn finish(&mut self) -> std::io::Result<()> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        self.commands.flush()?;
        self.health.flush()
    }
}

impl Collector {
    /// For `scenario`, writing its interval logs and what `keep` asks for into `dir` as it
    /// goes; `realtime` counts late health samples as deadline misses.
    pub fn new(s: &Scenario, dir: &Path, keep: Keep, realtime: bool) -> anyhow::Result<Self> {
        let _ = s;
        let log = |name: &str| {
            LatencyRecorder::with_interval_log(&dir.join(format!("{name}.hlog")), name, 1000, 1.0)
        };
        Ok(Self {
            ring: vec![EMPTY; RING],
            next: 0,
            newest_sensor: 0,
            seq: PerStream::default(),
            refused: PerStream::default(),
            refused_ticks: [NO_TICK; 64],
            refused_regular: 0,
            received: PerStream::default(),
            lost: 0,
            late_health: 0,
            detection: log("detection_loop")?,
            control: log("control_loop")?,
            end_to_end: log("end_to_end")?,
            plant_misses: 0,
            rejected_by: [0; 3],
            end_seen: false,
            streams: if keep.streams {
                Some(Recording::create(dir)?)
            } else {
                None
            },
            mcap: if keep.mcap {
                Some(McapRecorder::create(&dir.join(foxglove::FILE), TICK_S)?)
            } else {
                None
            },
            flight_log: if keep.flight_log {
                Some(FlightLog {
                    writer: LogWriter::create(&dir.join("flight.csv"))?,
                    error: None,
                })
            } else {
                None
            },
            ground: None,
            foxglove: None,
            realtime,
        })
    }

    /// Also send every health sample's verdict to a ground station, as it arrives.
    pub fn with_ground(mut self, link: GroundLink) -> Self {
        self.ground = Some(link);
        self
    }

    /// Also serve every scored tick to Foxglove viewers, as it is scored.
    pub fn with_foxglove(mut self, feed: LiveFeed) -> Self {
        self.foxglove = Some(Encoder::new(feed, TICK_S));
        self
    }

    /// Stop the Foxglove server, if any: its address and what it did.
    pub fn finish_foxglove(&mut self) -> Option<(std::net::SocketAddr, ServerCounts)> {
        let f = self.foxglove.as_mut()?;
        let addr = f.sink().address();
        Some((addr, f.sink_mut().finish()))
    }

    /// The ground-station link, if any.
    pub fn ground(&self) -> Option<&GroundLink> {
        self.ground.as_ref()
    }

    /// Close run.mcap: messages per topic, or the error that stopped it (None without).
    pub fn finish_mcap(&mut self) -> Option<Result<foxglove::Counts, String>> {
        self.mcap.as_mut().map(McapRecorder::finish)
    }

    /// Flush the interval logs and recordings; the first error met.
    pub fn finish(&mut self) -> std::io::Result<()> {
        for h in [&mut self.detection, &mut self.control, &mut self.end_to_end] {
            h.finish_log()?;
        }
        if let Some(f) = self.flight_log.as_mut() {
            if let Some(e) = f.error.take() {
                return Err(e);
            }
            f.writer.finish()?;
        }
        match self.streams.as_mut() {
            Some(r) => r.finish(),
            None => Ok(()),
        }
    }

    /// Wait up to 2 ms for the health stream (the last of a tick), on its event in realtime,
    /// polling in lockstep ([`shared_types::transport::timing::LOCKSTEP_WAKE`]: lockstep sends
    /// no events); then drain every stream.
    pub fn receive(&mut self, i: &Inboxes) -> Result<(), TransportError> {
        let never = core::sync::atomic::AtomicBool::new(false);
        let wake = if self.realtime {
            Wake::Event
        } else {
            shared_types::transport::timing::LOCKSTEP_WAKE
        };
        if let Some(h) = i.health.recv_until(wake, 0, now_ns() + WAKE_NS, &never)? {
            self.on_health(&h, now_ns());
        }
        self.drain(i)
    }

    /// Take everything queued.
    pub fn drain(&mut self, i: &Inboxes) -> Result<(), TransportError> {
        while let Some(s) = i.sensor.try_recv()? {
            self.on_sensor(&s);
        }
        while let Some(x) = i.truth.try_recv()? {
            self.on_truth(&x);
        }
        while let Some(c) = i.command.try_recv()? {
            self.on_command(&c);
        }
        while let Some(h) = i.health.try_recv()? {
            self.on_health(&h, now_ns());
        }
        Ok(())
    }

    /// Simulated time of the newest sensor sample, s.
    pub fn t_s(&self) -> f64 {
        self.newest_sensor as f64 * shared_types::TICK_S
    }

    /// True once the plant's first sample arrived.
    pub fn flying(&self) -> bool {
        self.newest_sensor > 0
    }

    /// True once the plant's end marker arrived.
    pub fn end_seen(&self) -> bool {
        self.end_seen
    }

    /// Check a sample of `stream` (content, then place in the stream); count it, and its gap,
    /// if it belongs. A gap over ticks whose sensor sample was refused for its content is not a
    /// loss: nobody answers such a sample.
    fn belongs<T: Ticked>(&mut self, stream: Stream, v: &T) -> bool {
        let tick = v.tick();
        let first = self.seq[stream].last_tick().is_none();
        let before = self.seq[stream].last_tick().unwrap_or(0);
        let checked = v
            .check()
            .map_err(Into::into)
            .and_then(|()| self.seq[stream].check_answer(tick, v.tick_stamp(), v.stamp(), None));
        match checked {
            Ok(a) => {
                let gap = match a {
                    Accept::Next if first => tick,
                    Accept::Next => 0,
                    Accept::AfterGap { lost } => lost,
                };
                let refused = self
                    .refused_ticks
                    .iter()
                    .filter(|&&t| t != NO_TICK && t < tick && (first || t > before))
                    .count() as u64;
                self.lost = self.lost.saturating_add(gap.saturating_sub(refused));
                self.received[stream] += 1;
                if stream == Stream::Sensor {
                    // The regular sample of a tick refused before (the refused one was forged).
                    let slot = &mut self.refused_ticks[(tick % 64) as usize];
                    if *slot == tick {
                        *slot = NO_TICK;
                        self.refused_regular = self.refused_regular.saturating_sub(1);
                    }
                }
                true
            }
            Err(r) => {
                self.refused[stream].count(r);
                if stream == Stream::Sensor
                    && matches!(r, Reject::NonFinite | Reject::Impossible(_))
                    && self.seq[stream].last_tick().is_none_or(|l| tick == l + 1)
                {
                    self.refused_ticks[(tick % 64) as usize] = tick;
                    self.refused_regular += 1;
                }
                false
            }
        }
    }

    fn slot(&mut self, tick: u64) -> &mut Slot {
        let s = &mut self.ring[(tick % RING as u64) as usize];
        if s.tick != tick {
            *s = Slot { tick, ..EMPTY };
        }
        s
    }

    fn on_sensor(&mut self, s: &SensorSample) {
        if s.flags & SENSOR_FLAG_END != 0 {
            if self.seq[Stream::Sensor]
                .check(s.tick, s.stamp_ns, None)
                .is_ok()
            {
                self.end_seen = true;
            }
            return;
        }
        if !self.belongs(Stream::Sensor, s) {
            return;
        }
        self.newest_sensor = self.newest_sensor.max(s.tick);
        let slot = self.slot(s.tick);
        slot.sensor_stamp = s.stamp_ns;
        slot.sensor = Some(*s);
        if s.cmd_tick != NO_TICK && s.cmd_received_ns != 0 {
            let prev = self.ring[(s.cmd_tick % RING as u64) as usize];
            if prev.tick == s.cmd_tick && prev.sensor_stamp != 0 {
                self.control
                    .record(s.cmd_received_ns.saturating_sub(prev.sensor_stamp));
            }
        }
    }

    fn on_truth(&mut self, t: &TruthSample) {
        if !self.belongs(Stream::Truth, t) {
            return;
        }
        self.plant_misses = t.cmd_deadline_misses;
        self.rejected_by[0] = u64::from(t.cmd_rejected);
        self.slot(t.tick).truth = Some(*t);
    }

    fn on_command(&mut self, c: &CommandSample) {
        if !self.belongs(Stream::Command, c) {
            return;
        }
        self.rejected_by[1] = u64::from(c.rejected);
        if let Some(r) = self.streams.as_mut() {
            r.command(c);
        }
        self.slot(c.tick).cmd = Some(*c);
    }

    fn on_health(&mut self, h: &HealthSample, rx_ns: u64) {
        if !self.belongs(Stream::Health, h) {
            return;
        }
        self.rejected_by[2] = u64::from(h.rejected);
        let det = h.stamp_ns.saturating_sub(h.sensor_stamp_ns);
        self.detection.record(det);
        self.end_to_end
            .record(rx_ns.saturating_sub(h.sensor_stamp_ns));
        if self.realtime && det > TICK_NS {
            self.late_health += 1;
        }
        if let Some(r) = self.streams.as_mut() {
            r.health(h);
        }
        if let Some(g) = self.ground.as_mut() {
            g.on_health(h);
        }
        self.slot(h.tick).health = Some(*h);
    }

    /// Hand complete ticks to the scorer, in order (a tick waits for its health sample only
    /// while the FDI lives); give up on a tick [`GIVE_UP_TICKS`] behind; `all` hands on
    /// everything left.
    pub fn flush(&mut self, scorer: &mut Scorer, all: bool, fdi_alive: bool) {
        loop {
            let s = self.ring[(self.next % RING as u64) as usize];
            let behind = self.newest_sensor > self.next + GIVE_UP_TICKS;
            if s.tick != self.next {
                if all || behind {
                    if self.next > self.newest_sensor {
                        return;
                    }
                    self.next += 1;
                    continue;
                }
                return;
            }
            // The flight log and run.mcap need the tick's sensor sample too (it may come after
            // the answers).
            let logged = s.sensor.is_some()
                || (self.flight_log.is_none() && self.mcap.is_none() && self.foxglove.is_none());
            let complete = s.truth.is_some()
                && s.cmd.is_some()
                && (s.health.is_some() || !fdi_alive)
                && logged;
            if !(complete || all || behind) {
                return;
            }
            if let (Some(t), Some(c)) = (s.truth, s.cmd) {
                let stamps = Stamps {
                    sensor: s.sensor_stamp,
                    health: s.health.map_or(0, |h| h.stamp_ns),
                    command: c.stamp_ns,
                };
                scorer.record_stamped(&t, &c, s.health.as_ref(), stamps);
            }
            self.log_flight(&s);
            let samples = TickSamples {
                tick: self.next,
                sensor: s.sensor.as_ref(),
                command: s.cmd.as_ref(),
                health: s.health.as_ref(),
                truth: s.truth.as_ref(),
            };
            if let Some(m) = self.mcap.as_mut() {
                m.scored_tick(&samples, scorer.declarations());
            }
            if let Some(f) = self.foxglove.as_mut() {
                f.scored_tick(&samples, scorer.declarations());
            }
            self.next += 1;
        }
    }

    /// The flight-log row of a tick handed on: its sensor sample and the command the plant
    /// applied (the one the sample names, still in the ring).
    fn log_flight(&mut self, s: &Slot) {
        let (Some(f), Some(sensor)) = (self.flight_log.as_mut(), s.sensor) else {
            return;
        };
        let held = self.ring[(sensor.cmd_tick % RING as u64) as usize];
        let command = held.cmd.filter(|c| c.tick == sensor.cmd_tick);
        if f.error.is_none()
            && let Err(e) = f.writer.row(&Row { sensor, command }, shared_types::TICK_S)
        {
            f.error = Some(e);
        }
    }

    /// Deadline misses so far: ticks the plant stepped without a fresh command, and (realtime)
    /// health samples published more than a tick after their sensor sample.
    pub fn deadline_misses(&self) -> u64 {
        u64::from(self.plant_misses) + self.late_health
    }

    /// Samples lost so far (sequence gaps).
    pub fn lost(&self) -> u64 {
        self.lost
    }

    /// Samples the flight processes rejected so far.
    pub fn rejected(&self) -> u64 {
        self.rejected_by.iter().fold(0, |a, b| a.saturating_add(*b))
    }

    /// What the monitor itself refused, by stream and reason.
    pub fn refused(&self) -> std::collections::BTreeMap<String, Rejections> {
        Stream::ALL
            .iter()
            .map(|&s| (s.leaf().to_string(), self.refused[s]))
            .collect()
    }

    /// Detection-loop p50, p99 and max so far, ns.
    pub fn detection_so_far(&self) -> [u64; 3] {
        three(&self.detection)
    }

    /// Control-loop p50, p99 and max so far, ns.
    pub fn control_so_far(&self) -> [u64; 3] {
        three(&self.control)
    }

    /// Sample accounting at the end: a complete run must have every tick of every stream (the
    /// health stream only if the FDI ran to the end).
    pub fn samples(&self, ticks: u64, complete: bool, fdi_ran: bool) -> Samples {
        let missing_at_end: u64 = Stream::ALL
            .iter()
            .filter(|&&s| s != Stream::Health || fdi_ran)
            .map(|&s| {
                let n = self.received[s].saturating_add(self.refused_regular);
                if complete { ticks.saturating_sub(n) } else { 0 }
            })
            .sum();
        Samples {
            sensor_sent: self.received[Stream::Sensor],
            health_received: self.received[Stream::Health],
            lost: self.lost.max(missing_at_end),
            rejected: self.rejected(),
            refused_by_monitor: self.refused(),
        }
    }

    /// The latency block of report.json.
    pub fn latency(&self) -> Latency {
        Latency {
            detection_loop: summarise(&self.detection),
            control_loop: summarise(&self.control),
            end_to_end: summarise(&self.end_to_end),
        }
    }

    /// The three histograms by file stem.
    pub fn histograms(&self) -> [(&'static str, &LatencyRecorder); 3] {
        [
            ("detection_loop", &self.detection),
            ("control_loop", &self.control),
            ("end_to_end", &self.end_to_end),
        ]
    }

    /// The histograms, given up for the run's outcome.
    pub fn into_histograms(self) -> [(&'static str, LatencyRecorder); 3] {
        [
            ("detection loop", self.detection),
            ("control loop", self.control),
            ("end to end", self.end_to_end),
        ]
    }
}

fn three(r: &LatencyRecorder) -> [u64; 3] {
    let (p50, p99, _, max, _) = r.summary();
    [p50, p99, max]
}

fn summarise(r: &LatencyRecorder) -> LatencySummary {
    let (p50, p99, p999, max, count) = r.summary();
    LatencySummary {
        count,
        p50,
        p99,
        p999,
        max,
    }
}
