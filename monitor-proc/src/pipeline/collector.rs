//! The monitor's side of the four streams: receive every sample, account for each stream's
//! sequence, join the samples of one tick in a preallocated ring, hand complete ticks to the
//! [`Scorer`] in order, and record the pipeline's latencies from the stamps the samples carry
//! (docs/ARCHITECTURE.md §3):
//! detection loop = Health_k.stamp − Health_k.sensor_stamp; control loop =
//! Sensor_{k+1}.cmd_received − Sensor_k.stamp; end to end = Health_k received here − Sensor_k.stamp.

use crate::report::{Latency, LatencySummary, Samples};
use crate::score::Scorer;
use shared_types::latency::LatencyRecorder;
use shared_types::rt::now_ns;
use shared_types::samples::{NO_TICK, SENSOR_FLAG_END};
use shared_types::services::{PerStream, Stream};
use shared_types::transport::{Inbox, MONITOR_BUFFER, Transport, TransportError, Wake};
use shared_types::{CommandSample, HealthSample, Scenario, SensorSample, TICK_NS, TruthSample};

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
    truth: Option<TruthSample>,
    cmd: Option<CommandSample>,
    health: Option<HealthSample>,
}

const EMPTY: Slot = Slot {
    tick: NO_TICK,
    sensor_stamp: 0,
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
    last: PerStream<u64>,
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
    commands: Vec<CommandSample>,
    healths: Vec<HealthSample>,
    record_streams: bool,
    realtime: bool,
}

impl Collector {
    /// For `scenario`; `record` keeps every command and health sample, `realtime` counts late
    /// health samples as deadline misses.
    pub fn new(s: &Scenario, record: bool, realtime: bool) -> Self {
        let secs = (s.duration_s.ceil() as usize) + 2;
        let cap = if record { s.ticks() as usize + 1 } else { 0 };
        Self {
            ring: vec![EMPTY; RING],
            next: 0,
            newest_sensor: 0,
            last: PerStream([NO_TICK; 4]),
            received: PerStream::default(),
            lost: 0,
            late_health: 0,
            detection: LatencyRecorder::new(secs, 1000),
            control: LatencyRecorder::new(secs, 1000),
            end_to_end: LatencyRecorder::new(secs, 1000),
            plant_misses: 0,
            rejected_by: [0; 3],
            end_seen: false,
            commands: Vec::with_capacity(cap),
            healths: Vec::with_capacity(cap),
            record_streams: record,
            realtime,
        }
    }

    /// Wait up to 2 ms for the health stream (the last of a tick), then drain every stream.
    pub fn receive(&mut self, i: &Inboxes) -> Result<(), TransportError> {
        let never = core::sync::atomic::AtomicBool::new(false);
        if let Some(h) = i
            .health
            .recv_until(Wake::Event, 0, now_ns() + WAKE_NS, &never)?
        {
            self.on_health(&h, now_ns());
        }
        self.drain(i, true)
    }

    /// Take everything queued (the sensor stream too when `sensor`).
    pub fn drain(&mut self, i: &Inboxes, sensor: bool) -> Result<(), TransportError> {
        while sensor && let Some(s) = i.sensor.try_recv()? {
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

    fn seq(&mut self, stream: Stream, tick: u64) {
        let last = self.last[stream];
        if last != NO_TICK && tick > last + 1 {
            self.lost += tick - last - 1;
        }
        if last == NO_TICK && tick > 0 {
            self.lost += tick;
        }
        self.last[stream] = tick;
        self.received[stream] += 1;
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
            self.end_seen = true;
            return;
        }
        self.seq(Stream::Sensor, s.tick);
        self.newest_sensor = self.newest_sensor.max(s.tick);
        self.slot(s.tick).sensor_stamp = s.stamp_ns;
        if s.cmd_tick != NO_TICK && s.cmd_received_ns != 0 {
            let prev = self.ring[(s.cmd_tick % RING as u64) as usize];
            if prev.tick == s.cmd_tick && prev.sensor_stamp != 0 {
                self.control
                    .record(s.cmd_received_ns.saturating_sub(prev.sensor_stamp));
            }
        }
    }

    fn on_truth(&mut self, t: &TruthSample) {
        self.seq(Stream::Truth, t.tick);
        self.plant_misses = t.cmd_deadline_misses;
        self.rejected_by[0] = u64::from(t.cmd_rejected);
        self.slot(t.tick).truth = Some(*t);
    }

    fn on_command(&mut self, c: &CommandSample) {
        self.seq(Stream::Command, c.tick);
        self.rejected_by[1] = u64::from(c.rejected);
        if self.record_streams && self.commands.len() < self.commands.capacity() {
            self.commands.push(*c);
        }
        self.slot(c.tick).cmd = Some(*c);
    }

    fn on_health(&mut self, h: &HealthSample, rx_ns: u64) {
        self.seq(Stream::Health, h.tick);
        self.rejected_by[2] = u64::from(h.rejected);
        let det = h.stamp_ns.saturating_sub(h.sensor_stamp_ns);
        self.detection.record(det);
        self.end_to_end
            .record(rx_ns.saturating_sub(h.sensor_stamp_ns));
        if self.realtime && det > TICK_NS {
            self.late_health += 1;
        }
        if self.record_streams && self.healths.len() < self.healths.capacity() {
            self.healths.push(*h);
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
            let complete =
                s.truth.is_some() && s.cmd.is_some() && (s.health.is_some() || !fdi_alive);
            if !(complete || all || behind) {
                return;
            }
            if let (Some(t), Some(c)) = (s.truth, s.cmd) {
                scorer.record(&t, &c, s.health.as_ref());
            }
            self.next += 1;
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
        self.rejected_by.iter().sum()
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
                let n = self.received[s];
                if complete && n < ticks { ticks - n } else { 0 }
            })
            .sum();
        Samples {
            sensor_sent: self.received[Stream::Sensor],
            health_received: self.received[Stream::Health],
            lost: self.lost.max(missing_at_end),
            rejected: self.rejected(),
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

    /// Every command and health sample kept (with `record`).
    pub fn recorded(&self) -> (&[CommandSample], &[HealthSample]) {
        (&self.commands, &self.healths)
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
