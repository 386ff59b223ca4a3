//! Detection-loop latency against payload size: does a bigger sample cost more?
//!
//! A miniature detection loop across two processes over iceoryx2, paced at 1 kHz, event
//! wake-up (the pipeline's default): the pinging side senses the real plant and publishes the
//! SensorSample inside a padded payload; the echoing side (`monitor-proc payload-echo`) takes
//! it, runs the real `Fdi::step` on it and publishes the HealthSample inside the same padded
//! payload; the pinging side records the round trip. Payloads of 384 B (no padding beyond the
//! two samples), 1 KiB and 64 KiB, each moved two ways in the same run:
//!
//! - **copy**: what the flight processes do with their small samples — the value is built on
//!   the stack, copied into the loaned shared-memory slot (`Outbox::send`) and copied out on
//!   receipt (`Inbox::recv_until`);
//! - **in place**: the slot is loaned and written where it lies (`Outbox::send_in_place`) and
//!   read by reference (`Inbox::try_recv_with`); every payload byte is still written once.
//!
//! Nothing goes through the kernel but the wake-up event.
//!
//! The plant is not flown (no commands): the FDI stays on its ground path, which costs the same
//! per step as in flight (`cargo bench --bench steps`); the point here is the transport.

use anyhow::{Result, bail};
use fdi_proc::Fdi;
use iceoryx2::prelude::ZeroCopySend;
use plant_proc::Plant;
use shared_types::latency::LatencyRecorder;
use shared_types::rt::{now_ns, sleep_until_ns};
use shared_types::services::Stream;
use shared_types::transport::{Delivery, FLIGHT_BUFFER, Transport, Wake};
use shared_types::{HealthSample, Scenario, SensorSample};
use std::process::Command;
use std::sync::atomic::AtomicBool;

/// A sensor and a health sample padded to `size_of::<Padded<N>>()` bytes.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
pub struct Padded<const N: usize> {
    /// The sensor sample (ping).
    pub sensor: SensorSample,
    /// The health sample (pong).
    pub health: HealthSample,
    /// Padding, written on every send.
    pub pad: [u8; N],
}

impl<const N: usize> Default for Padded<N> {
    fn default() -> Self {
        Self {
            sensor: SensorSample::zeroed(),
            health: HealthSample::zeroed(),
            pad: [0; N],
        }
    }
}

/// Padding that makes 384 B, 1 KiB and 64 KiB payloads.
const SMALL: usize = 8;
const KIB: usize = 1024 - 376;
const KIB64: usize = 65536 - 376;

/// The echo side for padding `pad`.
pub fn echo(domain: &str, pad: usize, in_place: bool, n: u64) -> Result<()> {
    match pad {
        SMALL => echo_n::<SMALL>(domain, in_place, n),
        KIB => echo_n::<KIB>(domain, in_place, n),
        KIB64 => echo_n::<KIB64>(domain, in_place, n),
        _ => bail!("payload-echo: no payload with {pad} bytes of padding"),
    }
}

fn echo_n<const N: usize>(domain: &str, in_place: bool, n: u64) -> Result<()> {
    let never = AtomicBool::new(false);
    let t = Transport::new("payload-echo", domain)?;
    let ping = t.inbox::<Padded<N>>(Stream::Sensor, FLIGHT_BUFFER)?;
    let mut pong = t.outbox::<Padded<N>>(Stream::Health, Delivery::Drop)?;
    let mut fdi = Fdi::new(&Scenario::builtin_default());
    for _ in 0..n {
        if in_place {
            let (health, mark) = wait_with(&ping, |p| (fdi.step(&p.sensor, None), p.pad[0]))?;
            pong.send_in_place(|slot| {
                slot.health = health;
                slot.pad.fill(mark);
            })?;
        } else {
            let Some(mut p) = ping.recv_until(Wake::Event, 0, now_ns() + 10_000_000_000, &never)?
            else {
                bail!("payload-echo: no ping for 10 s");
            };
            p.health = fdi.step(&p.sensor, None);
            pong.send(p)?;
        }
    }
    Ok(())
}

/// Wait on the stream's event until a sample arrives, then read it in place.
fn wait_with<T, R>(
    inbox: &shared_types::transport::Inbox<T>,
    mut read: impl FnMut(&T) -> R,
) -> Result<R>
where
    T: std::fmt::Debug + Copy + ZeroCopySend + 'static,
{
    let until = now_ns() + 10_000_000_000;
    loop {
        if let Some(r) = inbox.try_recv_with(&mut read)? {
            return Ok(r);
        }
        if now_ns() > until {
            bail!("no sample for 10 s");
        }
        inbox.wait_event(std::time::Duration::from_millis(100));
    }
}

/// One payload size's round trips.
pub struct Row {
    /// Payload bytes.
    pub bytes: usize,
    /// Written and read in place (else copied).
    pub in_place: bool,
    /// Round trips, ns.
    pub rtt: LatencyRecorder,
}

/// Run every size for `n` round trips (after 100 warm-up ones).
pub fn run(n: u64) -> Result<Vec<Row>> {
    let mut rows = Vec::new();
    for in_place in [false, true] {
        rows.push(run_n::<SMALL>(n, SMALL, in_place)?);
        rows.push(run_n::<KIB>(n, KIB, in_place)?);
        rows.push(run_n::<KIB64>(n, KIB64, in_place)?);
    }
    Ok(rows)
}

fn run_n<const N: usize>(n: u64, pad: usize, in_place: bool) -> Result<Row> {
    let never = AtomicBool::new(false);
    let domain = format!("pb{}x{pad}{}", std::process::id(), u8::from(in_place));
    let t = Transport::new("payload-ping", &domain)?;
    let mut ping = t.outbox::<Padded<N>>(Stream::Sensor, Delivery::Drop)?;
    let pong = t.inbox::<Padded<N>>(Stream::Health, FLIGHT_BUFFER)?;
    let total = n + 100;
    let mut child = Command::new(std::env::current_exe()?)
        .args(["payload-echo", "--domain", &domain, "--pad"])
        .arg(pad.to_string())
        .arg("--n")
        .arg(total.to_string())
        .args(if in_place { &["--in-place"][..] } else { &[] })
        .spawn()?;
    while ping.subscribers() == 0 || pong.publishers() == 0 {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let mut plant = Plant::new(&Scenario::builtin_default());
    let mut rtt = LatencyRecorder::new();
    let mut out = Box::<Padded<N>>::default();
    let t0 = now_ns() + 10_000_000;
    for i in 0..total {
        sleep_until_ns(t0 + i * 1_000_000);
        let start = now_ns();
        let mut sensor = plant.sense();
        sensor.stamp_ns = start;
        let mark = (i & 0xff) as u8;
        let back_tick = if in_place {
            ping.send_in_place(|slot| {
                slot.sensor = sensor;
                slot.pad.fill(mark);
            })?;
            wait_with(&pong, |p| (p.health.tick, p.pad[N - 1]))?
        } else {
            out.sensor = sensor;
            out.pad.fill(mark);
            ping.send(*out)?;
            pong.recv_until(Wake::Event, 0, now_ns() + 2_000_000_000, &never)?
                .map_or((u64::MAX, 0), |p| (p.health.tick, p.pad[N - 1]))
        };
        if back_tick != (sensor.tick, mark) {
            bail!(
                "payload ping-pong lost round trip {i} ({} bytes)",
                size_of::<Padded<N>>()
            );
        }
        if i >= 100 {
            rtt.record(now_ns() - start);
        }
        plant.step();
    }
    child.wait()?;
    Ok(Row {
        bytes: size_of::<Padded<N>>(),
        in_place,
        rtt,
    })
}

/// Print the table, each size against the smallest.
pub fn print(rows: &[Row]) {
    println!(
        "{:>9} {:<9} {:>9} {:>9} {:>9} {:>9}   {:>11} {:>11}",
        "payload", "moved", "p50 µs", "p99 µs", "p99.9 µs", "max µs", "p50/384 B", "p99/384 B"
    );
    for r in rows {
        let base = rows
            .iter()
            .find(|b| b.in_place == r.in_place)
            .map(|b| b.rtt.summary());
        let (p50, p99, p999, max, _) = r.rtt.summary();
        let us = |v: u64| v as f64 / 1e3;
        let ratio = |v: u64, b: u64| if b > 0 { v as f64 / b as f64 } else { 0.0 };
        let (b50, b99) = base.map_or((0, 0), |b| (b.0, b.1));
        println!(
            "{:>7} B {:<9} {:>9.1} {:>9.1} {:>9.1} {:>9.1}   {:>11.2} {:>11.2}",
            r.bytes,
            if r.in_place { "in place" } else { "copy" },
            us(p50),
            us(p99),
            us(p999),
            us(max),
            ratio(p50, b50),
            ratio(p99, b99)
        );
    }
}
