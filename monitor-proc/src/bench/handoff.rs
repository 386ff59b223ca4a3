//! Lockstep's floor on this machine: four processes handing each tick round as a lockstep run
//! does — the plant's sensor sample to the controller and the FDI, their command and health
//! samples back to the plant, the monitor reading all three — over the same transport and the
//! same waits (iceoryx2 publish-subscribe, lossless, polling and yielding the CPU,
//! [`timing::LOCKSTEP_WAKE`]), with no flight code in between. `bench` prints it beside the
//! pipeline's lockstep speed: what the pipeline could reach here if its flight code cost
//! nothing, placed over the CPUs as lockstep places itself ([`shared_types::rt::placement`])
//! and left to the scheduler.
//!
//! The dependencies are the pipeline's: Command_k needs Sensor_k and Health_{k−1}, Health_k
//! needs Sensor_k and Command_{k−1}, Sensor_{k+1} needs Command_k and Health_k.

use anyhow::{Context, Result, bail};
use shared_types::feed::Ticked;
use shared_types::rt::{Placement, lockstep_cpu, now_ns, pin, placement};
use shared_types::services::Stream;
use shared_types::transport::{
    Delivery, FLIGHT_BUFFER, Inbox, MONITOR_BUFFER, PeerWait, Transport, timing,
};
use shared_types::{CommandSample, HealthSample, SensorSample};
use std::process::{Child, Command};
use std::sync::atomic::AtomicBool;

/// The processes that answer the plant's probe, each run as `monitor-proc handoff-peer`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Peer {
    /// Answers Sensor_k with Command_k once it holds Health_{k−1}.
    Controller,
    /// Answers Sensor_k with Health_k once it holds Command_{k−1}.
    Fdi,
    /// Reads every stream to the last tick.
    Monitor,
}

impl Peer {
    const ALL: [Self; 3] = [Self::Controller, Self::Fdi, Self::Monitor];

    fn arg(self) -> &'static str {
        match self {
            Self::Controller => "controller",
            Self::Fdi => "fdi",
            Self::Monitor => "monitor",
        }
    }

    fn placement(self) -> Placement {
        match self {
            Self::Controller => placement::CONTROLLER,
            Self::Fdi => placement::FDI,
            Self::Monitor => placement::MONITOR,
        }
    }
}

/// Whether the probe's processes take lockstep's CPUs or are left to the scheduler.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Spread {
    /// Each on its [`lockstep_cpu`], as a lockstep run places itself.
    Placed,
    /// Wherever the scheduler puts them (lockstep before it placed itself).
    Unplaced,
}

impl Spread {
    /// Row label.
    pub fn name(self) -> &'static str {
        match self {
            Self::Placed => "placed",
            Self::Unplaced => "unplaced",
        }
    }

    /// Pin the calling thread to `place`'s lockstep CPU if placed.
    fn apply(self, place: Placement) {
        if self == Self::Placed
            && let Some(w) = lockstep_cpu(place.lockstep_slot).and_then(pin)
        {
            eprintln!("handoff probe: warning: {w}");
        }
    }
}

/// One stream's receiving side and the newest tick it has delivered.
struct Follow<T: Ticked> {
    inbox: Inbox<T>,
    newest: Option<u64>,
}

impl<T: Ticked> Follow<T> {
    fn open(t: &Transport, stream: Stream, buffer: usize) -> Result<Self> {
        Ok(Self {
            inbox: t.inbox(stream, buffer)?,
            newest: None,
        })
    }

    /// Wait, as lockstep waits, until tick `k` (or a later one) has come.
    fn reach(&mut self, t: &Transport, stop: &AtomicBool, k: u64) -> Result<()> {
        while self.newest.is_none_or(|n| n < k) {
            let mut got = None;
            match self.inbox.await_peer(t, stop, |v: T| {
                got = Some(v.tick());
                true
            })? {
                PeerWait::Arrived => self.newest = got.max(self.newest),
                w => bail!("waiting for tick {k}: {w:?}"),
            }
        }
        Ok(())
    }

    /// Take everything queued.
    fn drain(&mut self) -> Result<()> {
        while let Some(v) = self.inbox.try_recv()? {
            self.newest = Some(v.tick()).max(self.newest);
        }
        Ok(())
    }

    fn has(&self, k: u64) -> bool {
        self.newest.is_some_and(|n| n >= k)
    }
}

/// Hand `ticks` ticks round the four processes; the wall time of the hand-offs, s (start-up
/// not included). The plant's side runs on a thread of its own, so that placing it leaves the
/// caller's thread as it was.
pub fn measure(ticks: u64, spread: Spread, stop: &AtomicBool) -> Result<f64> {
    std::thread::scope(|s| {
        s.spawn(|| plant(ticks, spread, stop))
            .join()
            .map_err(|_| anyhow::anyhow!("handoff probe: the plant's thread panicked"))?
    })
}

/// The plant's side: starts the peers (before it places itself: a child inherits its mask).
fn plant(ticks: u64, spread: Spread, stop: &AtomicBool) -> Result<f64> {
    let domain = format!("hand{}{}", std::process::id(), spread.name());
    let t = Transport::new("plant", &domain)?;
    let mut command = Follow::<CommandSample>::open(&t, Stream::Command, FLIGHT_BUFFER)?;
    let mut health = Follow::<HealthSample>::open(&t, Stream::Health, FLIGHT_BUFFER)?;
    let mut sensor = t.outbox::<SensorSample>(Stream::Sensor, Delivery::Lossless)?;
    let mut peers = Peer::ALL
        .iter()
        .map(|&p| spawn(p, &domain, ticks, spread))
        .collect::<Result<Vec<_>>>()?;
    // Every peer subscribes to the sensor stream last: three subscribers mean all are ready.
    let ready_by = now_ns() + 10 * timing::ns(timing::LOCKSTEP_GIVE_UP);
    while sensor.subscribers() < Peer::ALL.len() {
        if now_ns() > ready_by {
            bail!("handoff probe: the peers did not start within 20 s");
        }
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    spread.apply(placement::PLANT);
    let t0 = now_ns();
    for k in 0..ticks {
        let mut s = SensorSample::zeroed();
        s.tick = k;
        s.stamp_ns = now_ns();
        sensor.send(s)?;
        command.reach(&t, stop, k)?;
        health.reach(&t, stop, k)?;
    }
    let wall = (now_ns() - t0) as f64 * 1e-9;
    for (p, c) in Peer::ALL.iter().zip(peers.iter_mut()) {
        let status = c.wait()?;
        if !status.success() {
            bail!("handoff probe: its {} ended with {status}", p.arg());
        }
    }
    Ok(wall)
}

fn spawn(peer: Peer, domain: &str, ticks: u64, spread: Spread) -> Result<Child> {
    let mut c = Command::new(std::env::current_exe()?);
    c.args(["handoff-peer", "--peer", peer.arg(), "--domain", domain])
        .arg("--ticks")
        .arg(ticks.to_string());
    if spread == Spread::Placed {
        c.arg("--placed");
    }
    c.spawn()
        .with_context(|| format!("starting the probe's {}", peer.arg()))
}

/// One of the probe's answering processes (`monitor-proc handoff-peer`).
pub fn peer(peer: Peer, domain: &str, ticks: u64, placed: bool) -> Result<()> {
    let spread = if placed {
        Spread::Placed
    } else {
        Spread::Unplaced
    };
    spread.apply(peer.placement());
    let never = AtomicBool::new(false);
    let t = Transport::new(peer.arg(), domain)?;
    match peer {
        Peer::Controller => {
            answer::<HealthSample, _>(&t, ticks, Stream::Health, Stream::Command, |k| {
                let mut c = CommandSample::zeroed();
                c.tick = k;
                c
            })?
        }
        Peer::Fdi => answer::<CommandSample, _>(&t, ticks, Stream::Command, Stream::Health, |k| {
            let mut h = HealthSample::zeroed();
            h.tick = k;
            h
        })?,
        Peer::Monitor => {
            let mut command = Follow::<CommandSample>::open(&t, Stream::Command, MONITOR_BUFFER)?;
            let mut health = Follow::<HealthSample>::open(&t, Stream::Health, MONITOR_BUFFER)?;
            let mut sensor = Follow::<SensorSample>::open(&t, Stream::Sensor, MONITOR_BUFFER)?;
            // As the pipeline's monitor: a wait for the health stream (the last of a tick) that
            // polls and yields, then every stream drained (a lossless publisher waits for
            // room, so no stream may be left behind).
            let last = ticks.saturating_sub(1);
            while !(sensor.has(last) && command.has(last) && health.has(last)) {
                if !health.has(last) {
                    health.reach(&t, &never, health.newest.map_or(0, |n| n + 1))?;
                }
                sensor.drain()?;
                command.drain()?;
                health.drain()?;
            }
        }
    }
    Ok(())
}

/// The controller's and the FDI's part: answer Sensor_k with `make(k)` on `out` once `other`
/// (the other answerer's stream) has delivered tick k−1. The sensor stream is subscribed last:
/// the plant takes three sensor subscribers as every peer ready.
fn answer<P: Ticked, O: Ticked>(
    t: &Transport,
    ticks: u64,
    other: Stream,
    out: Stream,
    make: impl Fn(u64) -> O,
) -> Result<()> {
    let never = AtomicBool::new(false);
    let mut other = Follow::<P>::open(t, other, FLIGHT_BUFFER)?;
    let mut out = t.outbox::<O>(out, Delivery::Lossless)?;
    let mut sensor = Follow::<SensorSample>::open(t, Stream::Sensor, FLIGHT_BUFFER)?;
    for k in 0..ticks {
        sensor.reach(t, &never, k)?;
        if k > 0 {
            other.reach(t, &never, k - 1)?;
        }
        out.send(make(k))?;
    }
    Ok(())
}
