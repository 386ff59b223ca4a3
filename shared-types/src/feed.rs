//! The consuming side of a stream as the flight processes use it: every sample received is
//! checked — its own content, then its place in the stream ([`crate::sequence`]) — before it may
//! touch anything, and what is refused is counted by reason (docs/ARCHITECTURE.md §10).
//!
//! - [`SensorFeed`]: the plant's sensor stream, woken around the expected arrival, the plant's
//!   liveness watched while it is quiet, and a stall (the consumer descheduled for longer than
//!   the FDI's persistence window) answered by dropping the backlog instead of replaying it;
//! - [`Intake`]: a stream answered per tick (commands, health), kept in a [`TickRing`] so that a
//!   consumer can pick the sample of a given tick.

use crate::TICK_NS;
use crate::rt::now_ns;
use crate::samples::{SENSOR_FLAG_END, SampleRejection};
use crate::sequence::{Accept, Rejections, Sequence};
use crate::services::Stream;
use crate::transport::{FLIGHT_BUFFER, Inbox, PeerWait, Transport, TransportError, Wake, timing};
use core::sync::atomic::{AtomicBool, Ordering::Relaxed};

/// A sample that carries its tick and stamp and can check its own content.
pub trait Ticked: Copy + core::fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static {
    /// The tick.
    fn tick(&self) -> u64;
    /// CLOCK_MONOTONIC when published, ns.
    fn stamp(&self) -> u64;
    /// The clock of the tick: the stamp of the sensor sample of that tick (which answers carry).
    fn tick_stamp(&self) -> u64;
    /// The sample's own validation.
    fn check(&self) -> Result<(), SampleRejection>;
}

macro_rules! ticked {
    ($t:ty, $tick_stamp:ident) => {
        impl Ticked for $t {
            fn tick(&self) -> u64 {
                self.tick
            }
            fn stamp(&self) -> u64 {
                self.stamp_ns
            }
            fn tick_stamp(&self) -> u64 {
                self.$tick_stamp
            }
            fn check(&self) -> Result<(), SampleRejection> {
                self.validate()
            }
        }
    };
}
ticked!(crate::SensorSample, stamp_ns);
ticked!(crate::CommandSample, sensor_stamp_ns);
ticked!(crate::HealthSample, sensor_stamp_ns);
ticked!(crate::TruthSample, stamp_ns);

/// The newest samples of a stream, as many as a flight queue holds, so that a process that lags
/// behind can still pick the one of a given tick. Fixed size: nothing allocates.
#[derive(Debug, Clone)]
pub struct TickRing<T: Ticked> {
    ring: [Option<T>; FLIGHT_BUFFER],
}

impl<T: Ticked> Default for TickRing<T> {
    fn default() -> Self {
        Self {
            ring: [None; FLIGHT_BUFFER],
        }
    }
}

impl<T: Ticked> TickRing<T> {
    /// Keep `v`, dropping the oldest.
    pub fn push(&mut self, v: T) {
        if let Some(slot) = self
            .ring
            .iter_mut()
            .min_by_key(|s| s.map_or(0, |x| x.tick().saturating_add(1)))
        {
            *slot = Some(v);
        }
    }

    /// The sample of `tick`, if held.
    pub fn at(&self, tick: u64) -> Option<&T> {
        self.ring.iter().flatten().find(|x| x.tick() == tick)
    }

    /// The newest sample of a tick before `tick`.
    pub fn newest_before(&self, tick: u64) -> Option<&T> {
        self.ring
            .iter()
            .flatten()
            .filter(|x| x.tick() < tick)
            .max_by_key(|x| x.tick())
    }

    /// The newest sample held.
    pub fn newest(&self) -> Option<&T> {
        self.ring.iter().flatten().max_by_key(|x| x.tick())
    }
}

/// A stream answered per tick (commands at the FDI and the plant, health at the controller):
/// checked, counted, kept by tick.
pub struct Intake<T: Ticked> {
    inbox: Inbox<T>,
    seq: Sequence,
    ring: TickRing<T>,
    rejected: Rejections,
    lost: u64,
    heard: bool,
}

impl<T: Ticked> Intake<T> {
    /// Subscribe to `stream` of `t`'s domain.
    pub fn new(t: &Transport, stream: Stream) -> Result<Self, TransportError> {
        Ok(Self {
            inbox: t.inbox(stream, FLIGHT_BUFFER)?,
            seq: Sequence::default(),
            ring: TickRing::default(),
            rejected: Rejections::default(),
            lost: 0,
            heard: false,
        })
    }

    /// Check one received sample; keep it if it passes. `newest` bounds its tick (the newest
    /// tick the producer can be answering).
    fn take(&mut self, v: T, newest: Option<u64>) -> bool {
        let checked = v.check().map_err(Into::into).and_then(|()| {
            self.seq
                .check_answer(v.tick(), v.tick_stamp(), v.stamp(), newest)
        });
        match checked {
            Ok(a) => {
                if let Accept::AfterGap { lost } = a {
                    self.lost = self.lost.saturating_add(lost);
                }
                self.ring.push(v);
                self.heard = true;
                true
            }
            Err(r) => {
                self.rejected.count(r);
                false
            }
        }
    }

    /// Receive until a sample is kept (returned) or `deadline_ns` passes (`None`); every sample
    /// received is checked.
    pub fn receive_until(
        &mut self,
        wake: Wake,
        deadline_ns: u64,
        stop: &AtomicBool,
        newest: Option<u64>,
    ) -> Result<Option<T>, TransportError> {
        while let Some(v) = self.inbox.recv_until(wake, 0, deadline_ns, stop)? {
            if self.take(v, newest) {
                return Ok(Some(v));
            }
        }
        Ok(None)
    }

    /// Take everything queued; returns how many were kept.
    pub fn drain(&mut self, newest: Option<u64>) -> Result<usize, TransportError> {
        let mut n = 0;
        while let Some(v) = self.inbox.try_recv()? {
            n += usize::from(self.take(v, newest));
        }
        Ok(n)
    }

    /// Lockstep: wait until the sample of `tick` is held (every sample received meanwhile is
    /// checked and kept as usual), the producer is gone, or it stayed silent too long.
    pub fn await_tick(
        &mut self,
        t: &Transport,
        stop: &AtomicBool,
        tick: u64,
        newest: Option<u64>,
    ) -> Result<PeerWait, TransportError> {
        let give_up = now_ns() + timing::ns(timing::LOCKSTEP_GIVE_UP);
        loop {
            if self.ring.at(tick).is_some() {
                return Ok(PeerWait::Arrived);
            }
            if now_ns() >= give_up {
                return Ok(PeerWait::Silent);
            }
            // One sample at a time: whatever comes is checked like any other.
            let mut got = None;
            match self.inbox.await_peer(t, stop, |v: T| {
                got = Some(v);
                true
            })? {
                PeerWait::Arrived => {
                    if let Some(v) = got {
                        self.take(v, newest);
                    }
                }
                w => return Ok(w),
            }
        }
    }

    /// The samples held by tick.
    pub fn ring(&self) -> &TickRing<T> {
        &self.ring
    }

    /// Refused samples by reason.
    pub fn rejected(&self) -> &Rejections {
        &self.rejected
    }

    /// Ticks skipped in the stream (a gap the sequence allowed).
    pub fn lost(&self) -> u64 {
        self.lost
    }

    /// True once a sample was kept.
    pub fn heard(&self) -> bool {
        self.heard
    }

    /// Publishers of the stream.
    pub fn publishers(&self) -> usize {
        self.inbox.publishers()
    }
}

/// What the sensor feed delivers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Feed {
    /// The next sample.
    Sample(crate::SensorSample),
    /// The newest sample after a stall: the samples queued meanwhile were stale and dropped.
    Resumed {
        /// The newest sample.
        sample: crate::SensorSample,
        /// How many stale samples were dropped.
        dropped: u64,
        /// How old the first stale one was, ms.
        stalled_ms: f64,
    },
}

impl Feed {
    /// The sample delivered.
    pub fn sample(&self) -> &crate::SensorSample {
        match self {
            Self::Sample(s) | Self::Resumed { sample: s, .. } => s,
        }
    }
}

/// How late a realtime sensor sample may be when received before it counts as a stall, ticks:
/// the FDI's persistence window (a backlog replayed faster than real time would be decided on
/// as if current).
pub const STALL_TICKS: u64 = 8;

/// Whether a stamped sample is more than [`STALL_TICKS`] old at `now_ns` (an unstamped one,
/// in-process, never is).
pub fn stale_at(s: &crate::SensorSample, now_ns: u64) -> bool {
    s.stamp_ns != 0 && now_ns.saturating_sub(s.stamp_ns) > STALL_TICKS * TICK_NS
}

/// Ticks in each of the two blocks over which [`Arrival`] takes its minimum (0.5 s at 1 kHz).
pub const ARRIVAL_BLOCK_TICKS: u64 = 512;

/// When the plant's next sensor sample is due, from the plant's own schedule.
///
/// The plant publishes Sensor_k at t₀ + k·1 ms plus its own wake-up lateness (docs/ARCHITECTURE.md
/// §3). The lateness varies from tick to tick, so the previous sample's stamp + 1 ms is a poor
/// guess (it carries the previous lateness); the schedule itself is steady. `Arrival` keeps the
/// plant's phase — the smallest `stamp − tick·1 ms` seen, i.e. t₀ plus the plant's best-case
/// lateness — and predicts Sensor_k at phase + k·1 ms, the earliest instant it can come. The
/// minimum is taken over the current and the previous block of [`ARRIVAL_BLOCK_TICKS`] ticks, so
/// a plant that restarts on a later schedule is followed within a second; an earlier one at once.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Arrival {
    /// Minimum of `stamp − tick·TICK_NS` over the current block, and over the previous one.
    current: Option<u64>,
    previous: Option<u64>,
    block: u64,
}

impl Arrival {
    /// Note a sample of the stream (realtime stamps only: 0 is never a stamp).
    pub fn note(&mut self, tick: u64, stamp_ns: u64) {
        let Some(phase) = stamp_ns.checked_sub(tick.saturating_mul(TICK_NS)) else {
            return;
        };
        let block = tick / ARRIVAL_BLOCK_TICKS;
        if block != self.block {
            self.previous = if block == self.block + 1 {
                self.current
            } else {
                None
            };
            self.current = None;
            self.block = block;
        }
        self.current = Some(self.current.map_or(phase, |c| c.min(phase)));
    }

    /// The earliest CLOCK_MONOTONIC instant Sensor_`tick` can arrive, ns; `None` before any sample.
    pub fn due(&self, tick: u64) -> Option<u64> {
        let phase = match (self.current, self.previous) {
            (Some(a), Some(b)) => a.min(b),
            (a, b) => a.or(b)?,
        };
        Some(phase + tick.saturating_mul(TICK_NS))
    }
}

#[cfg(test)]
mod arrival_tests {
    use super::*;

    #[test]
    fn a_sample_is_stale_past_the_stall_bound_and_an_unstamped_one_never() {
        let s = crate::SensorSample {
            stamp_ns: 1_000_000_000,
            ..crate::SensorSample::zeroed()
        };
        let bound = STALL_TICKS * TICK_NS;
        assert!(!stale_at(&s, s.stamp_ns + bound));
        assert!(stale_at(&s, s.stamp_ns + bound + 1));
        // A clock read before the stamp (another core's) is not "stale".
        assert!(!stale_at(&s, s.stamp_ns - 5));
        let unstamped = crate::SensorSample::zeroed();
        assert!(!stale_at(&unstamped, u64::MAX));
    }

    #[test]
    fn the_plant_schedule_is_its_earliest_phase_and_follows_a_later_one_within_two_blocks() {
        let mut a = Arrival::default();
        assert_eq!(a.due(5), None);
        let t0 = 7_000_000_000u64;
        // Lateness 20–60 µs, the smallest 20 µs: Sensor_k is due no earlier than t0 + k ms + 20 µs.
        for k in 0..100u64 {
            a.note(k, t0 + k * TICK_NS + 20_000 + (k * 7919 % 41) * 1_000);
        }
        assert_eq!(a.due(100), Some(t0 + 100 * TICK_NS + 20_000));
        // The plant restarts on a schedule 3 ms later: followed once the old phase ages out.
        let t1 = t0 + 3_000_000;
        let mut k = 100;
        while k < 100 + 2 * ARRIVAL_BLOCK_TICKS {
            a.note(k, t1 + k * TICK_NS + 25_000);
            k += 1;
        }
        assert_eq!(a.due(k), Some(t1 + k * TICK_NS + 25_000));
        // An earlier schedule is taken at once.
        a.note(k, t0 + k * TICK_NS);
        assert_eq!(a.due(k + 1), Some(t0 + (k + 1) * TICK_NS));
        // A gap of more than a block forgets the old minimum too.
        let far = k + 5 * ARRIVAL_BLOCK_TICKS;
        a.note(far, t1 + far * TICK_NS + 30_000);
        assert_eq!(a.due(far + 1), Some(t1 + (far + 1) * TICK_NS + 30_000));
    }

    #[test]
    fn polling_and_cpu_shares_are_of_the_wall_time() {
        let mut s = ProcessStats::new("fdi");
        assert_eq!(s.polling_pct(), 0.0);
        s.wall_s = 10.0;
        s.polling_s = 0.3;
        s.cpu_s = 0.8;
        assert!((s.polling_pct() - 3.0).abs() < 1e-9);
        assert!((s.cpu_pct() - 8.0).abs() < 1e-9);
    }
}

/// The plant's sensor stream as the controller and the FDI consume it.
pub struct SensorFeed {
    inbox: Inbox<crate::SensorSample>,
    wake: Wake,
    arrival: Arrival,
    /// When the first sample of the stream was taken.
    first_ns: Option<u64>,
    startup_timeout_s: f64,
    realtime: bool,
    seq: Sequence,
    rejected: Rejections,
    lost: u64,
    last_stamp: u64,
    last_seen: u64,
    /// The end marker came while a backlog was dropped.
    ended: bool,
}

impl SensorFeed {
    /// Subscribe to the sensor stream of `t`'s domain; `realtime` enables stall handling.
    pub fn new(
        t: &Transport,
        wake: Wake,
        startup_timeout_s: f64,
        realtime: bool,
    ) -> Result<Self, TransportError> {
        Ok(Self {
            inbox: t.inbox(Stream::Sensor, FLIGHT_BUFFER)?,
            wake: if realtime {
                wake
            } else {
                timing::LOCKSTEP_WAKE
            },
            startup_timeout_s,
            realtime,
            seq: Sequence::default(),
            rejected: Rejections::default(),
            lost: 0,
            last_stamp: 0,
            last_seen: now_ns(),
            ended: false,
            arrival: Arrival::default(),
            first_ns: None,
        })
    }

    /// When the first sample of the stream was taken (now, if none was).
    pub fn first_sample_ns(&self) -> u64 {
        self.first_ns.unwrap_or_else(now_ns)
    }

    /// Time spent polling for samples so far, ns (the CPU a polling wake-up burns; 0 for `event`).
    pub fn polled_ns(&self) -> u64 {
        self.inbox.polled_ns()
    }

    /// Refused samples by reason.
    pub fn rejected(&self) -> &Rejections {
        &self.rejected
    }

    /// Ticks skipped in the stream (gaps and dropped backlogs).
    pub fn lost(&self) -> u64 {
        self.lost
    }

    /// The newest tick taken.
    pub fn last_tick(&self) -> Option<u64> {
        self.seq.last_tick()
    }

    /// Check a received sample; `Some` if it belongs to the stream.
    fn take(&mut self, s: crate::SensorSample) -> Option<crate::SensorSample> {
        let checked = s
            .validate()
            .map_err(Into::into)
            .and_then(|()| self.seq.check(s.tick, s.stamp_ns, None));
        match checked {
            Ok(a) => {
                if let Accept::AfterGap { lost } = a {
                    self.lost = self.lost.saturating_add(lost);
                }
                self.first_ns.get_or_insert_with(now_ns);
                Some(s)
            }
            Err(r) => {
                self.rejected.count(r);
                None
            }
        }
    }

    /// A sample of the stream that arrived later than [`STALL_TICKS`] after it was published:
    /// drop it and every stale sample queued behind it (a stalled consumer's queue holds the
    /// oldest samples of the stall, not the newest), and deliver the first fresh one.
    fn drop_backlog(
        &mut self,
        first: crate::SensorSample,
        t: &Transport,
        stop: &AtomicBool,
    ) -> Result<Option<Feed>, TransportError> {
        let stalled_ms = now_ns().saturating_sub(first.stamp_ns) as f64 * 1e-6;
        let mut dropped = 1u64;
        loop {
            let deadline = now_ns() + timing::ns(timing::SENSOR_QUIET);
            let Some(s) = self.inbox.recv_until(self.wake, 0, deadline, stop)? else {
                if stop.load(Relaxed) {
                    return Ok(None);
                }
                self.check_plant(t)?;
                continue;
            };
            self.last_seen = now_ns();
            if s.flags & SENSOR_FLAG_END != 0 {
                if self.seq.check(s.tick, s.stamp_ns, None).is_ok() {
                    self.ended = true;
                    return Ok(None);
                }
                continue;
            }
            let Some(s) = self.take(s) else {
                continue;
            };
            if self.is_late(&s) {
                dropped += 1;
                continue;
            }
            self.lost = self.lost.saturating_add(dropped);
            self.last_stamp = s.stamp_ns;
            self.arrival.note(s.tick, s.stamp_ns);
            return Ok(Some(Feed::Resumed {
                sample: s,
                dropped,
                stalled_ms,
            }));
        }
    }

    fn is_late(&self, s: &crate::SensorSample) -> bool {
        self.is_stale_at(s, now_ns())
    }

    /// Whether sample `s` is stale at `now_ns` in a realtime run: more than [`STALL_TICKS`]
    /// after its publication. An answer to it must not be published as if current.
    pub fn is_stale_at(&self, s: &crate::SensorSample, now_ns: u64) -> bool {
        self.realtime && stale_at(s, now_ns)
    }

    /// The next sample of the stream; `Ok(None)` at the end of the run (the plant's end marker,
    /// if it belongs to the stream) or when `stop` is set; an error when the plant is gone (no
    /// sample for [`timing::SENSOR_QUIET`] and no publisher) or silent for
    /// [`timing::SENSOR_SILENT_LIMIT`].
    pub fn next(
        &mut self,
        t: &Transport,
        stop: &AtomicBool,
    ) -> Result<Option<Feed>, TransportError> {
        loop {
            if stop.load(Relaxed) || self.ended {
                return Ok(None);
            }
            let expected = match self.seq.last_tick() {
                Some(k) if self.realtime => self.arrival.due(k + 1).unwrap_or(0),
                _ => 0,
            };
            let deadline = now_ns() + timing::ns(timing::SENSOR_QUIET);
            match self.inbox.recv_until(self.wake, expected, deadline, stop)? {
                Some(s) => {
                    self.last_seen = now_ns();
                    let end = s.flags & SENSOR_FLAG_END != 0;
                    if end && self.seq.check(s.tick, s.stamp_ns, None).is_ok() {
                        return Ok(None);
                    }
                    let Some(s) = (!end).then(|| self.take(s)).flatten() else {
                        continue;
                    };
                    if self.is_late(&s) {
                        return self.drop_backlog(s, t, stop);
                    }
                    self.last_stamp = s.stamp_ns;
                    self.arrival.note(s.tick, s.stamp_ns);
                    return Ok(Some(Feed::Sample(s)));
                }
                None if stop.load(Relaxed) => return Ok(None),
                None => self.check_plant(t)?,
            }
        }
    }

    /// Nothing for a while: is the plant still there?
    fn check_plant(&mut self, t: &Transport) -> Result<(), TransportError> {
        t.cleanup_dead_nodes();
        let quiet_s = now_ns().saturating_sub(self.last_seen) as f64 * 1e-9;
        if self.last_stamp == 0 && quiet_s < self.startup_timeout_s {
            return Ok(()); // the plant waits for every peer before its first tick
        }
        if self.inbox.publishers() == 0 {
            return Err(TransportError(format!(
                "plant-proc is gone: no sensor sample for {quiet_s:.1} s and no publisher"
            )));
        }
        if quiet_s > timing::SENSOR_SILENT_LIMIT.as_secs_f64() {
            return Err(TransportError(format!(
                "no sensor sample for {quiet_s:.1} s"
            )));
        }
        Ok(())
    }
}

/// What a flight process counted about its inputs, written at exit to `<out>/<role>.stats.json`
/// (the monitor puts it in report.json).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ProcessStats {
    /// The process (`plant`, `controller`, `fdi`).
    pub role: String,
    /// Refused samples of each stream it reads, by reason.
    pub rejected: std::collections::BTreeMap<String, Rejections>,
    /// Ticks missing from each stream it reads (gaps the sequence allowed, dropped backlogs).
    pub lost: std::collections::BTreeMap<String, u64>,
    /// Stalls: times a backlog of stale sensor samples was dropped.
    pub stalls: u64,
    /// Non-finite results held back (controller, FDI).
    pub guarded: u64,
    /// Times the FDI started its observers over in flight.
    pub resyncs: u64,
    /// Answers not published (realtime): the process was stopped between taking a fresh sample
    /// and answering it, so the sample was stale — more than [`STALL_TICKS`] old — by then.
    #[serde(default)]
    pub withheld: u64,
    /// Wall time from the process's first sample to its exit, s.
    #[serde(default)]
    pub wall_s: f64,
    /// CPU time the process used (user + system), s.
    #[serde(default)]
    pub cpu_s: f64,
    /// Of that, time spent polling for samples (`spin`, `hybrid` inside its window), s: the CPU
    /// a polling wake-up costs over blocking on the event.
    #[serde(default)]
    pub polling_s: f64,
}

impl ProcessStats {
    /// Stats of `role`.
    pub fn new(role: &str) -> Self {
        Self {
            role: role.into(),
            ..Self::default()
        }
    }

    /// Note what a stream's consumer counted.
    pub fn stream(&mut self, s: Stream, rejected: &Rejections, lost: u64) {
        self.rejected.insert(s.leaf().into(), *rejected);
        self.lost.insert(s.leaf().into(), lost);
    }

    /// Note the process's timing at exit: it took its first sample at `first_sample_ns` and
    /// polled for `polled_ns`.
    pub fn timing(&mut self, first_sample_ns: u64, polled_ns: u64) {
        self.wall_s = now_ns().saturating_sub(first_sample_ns) as f64 * 1e-9;
        self.cpu_s = crate::rt::cpu_time_s();
        self.polling_s = polled_ns as f64 * 1e-9;
    }

    /// Polling time as a share of one core over the run, per cent (0 before [`Self::timing`]).
    pub fn polling_pct(&self) -> f64 {
        self.share_pct(self.polling_s)
    }

    /// CPU time as a share of one core over the run, per cent (0 before [`Self::timing`]).
    pub fn cpu_pct(&self) -> f64 {
        self.share_pct(self.cpu_s)
    }

    fn share_pct(&self, s: f64) -> f64 {
        if self.wall_s > 0.0 {
            100.0 * s / self.wall_s
        } else {
            0.0
        }
    }

    /// Every rejection together.
    pub fn rejected_total(&self) -> u64 {
        self.rejected
            .values()
            .map(Rejections::total)
            .fold(0, u64::saturating_add)
    }

    /// Write `dir/<role>.stats.json`.
    pub fn write(&self, dir: &std::path::Path) -> std::io::Result<()> {
        std::fs::create_dir_all(dir)?;
        let text = serde_json::to_string_pretty(self).map_err(std::io::Error::other)?;
        std::fs::write(dir.join(format!("{}.stats.json", self.role)), text + "\n")
    }

    /// Read `dir/<role>.stats.json`, if written.
    pub fn read(dir: &std::path::Path, role: &str) -> Option<Self> {
        let text = std::fs::read_to_string(dir.join(format!("{role}.stats.json"))).ok()?;
        serde_json::from_str(&text).ok()
    }
}
