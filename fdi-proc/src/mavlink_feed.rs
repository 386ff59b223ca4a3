//! `fdi-proc --mavlink ADDRESS`: the FDI fed by an autopilot's MAVLink stream
//! ([`fdi_proc::companion`] assembles the samples; docs/COMPANION.md). Health samples go out on
//! the iceoryx2 domain as in the pipeline (never waiting for a reader), each declaration is
//! also said on stderr, and the run ends on Ctrl-C or once the stream has been silent for
//! `--idle-s` after its first sample.

use crate::Cli;
use anyhow::{Context, Result, bail};
use fdi_proc::companion::{Assembled, Assembler, Refusals};
use fdi_proc::rate::Rate;
use fdi_proc::{Fdi, FdiConfig};
use mavlink::dialects::common::MavMessage;
use mavlink::{Connectable, ConnectionAddress, MavConnection};
use shared_types::bits::{DeclarationEvent, verdict_changes};
use shared_types::feed::ProcessStats;
use shared_types::latency::LatencyRecorder;
use shared_types::rt::now_ns;
use shared_types::transport::{Delivery, Transport};
use shared_types::vehicle::VehicleFile;
use shared_types::{FaultKinds, HealthSample, MotorSet};
use std::io::ErrorKind;
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
use std::time::Duration;

/// How long one wait for a datagram lasts before the stop flag and the idle time are looked at.
const POLL: Duration = Duration::from_millis(20);

/// What the stream brought.
#[derive(Debug, Default)]
struct Tally {
    messages: u64,
    garbled: u64,
    samples: u64,
    resyncs: u64,
}

/// Listen on `addr`, run the FDI on every sample, publish its health; health samples sent.
pub fn run(addr: &str, cli: &Cli, stop: &AtomicBool) -> Result<u64> {
    let vehicle = match &cli.vehicle {
        Some(p) => VehicleFile::load(p)?,
        None => VehicleFile::thesis(),
    };
    let rate = Rate::checked(vehicle.rate_hz)
        .map_err(|e| anyhow::anyhow!("vehicle {}: {e}", vehicle.name))?;
    let cfg = FdiConfig::default().tuned(&vehicle.fdi);
    let mut fdi = Fdi::for_vehicle(vehicle.params(), rate, cfg);
    let mut asm = Assembler::new(vehicle.params(), vehicle.mavlink, vehicle.rate_hz);
    let link = open(addr)?;
    let t = Transport::new("fdi", &cli.args.domain)?;
    let mut health =
        t.outbox::<HealthSample>(shared_types::services::Stream::Health, Delivery::Drop)?;
    eprintln!(
        "fdi-proc: listening for MAVLink on {addr} (vehicle {} at {} Hz; health on domain {})",
        vehicle.name, vehicle.rate_hz, cli.args.domain
    );
    let mut tally = Tally::default();
    let mut verdict = (MotorSet::EMPTY, FaultKinds::default());
    let mut compute = LatencyRecorder::new();
    let mut last_rx: Option<u64> = None;
    let idle_ns = (cli.idle_s.max(0.0) * 1e9) as u64;
    while !stop.load(Relaxed) {
        let msg = match link.recv() {
            Ok((_, m)) => m,
            Err(mavlink::error::MessageReadError::Io(e)) if waited(&e) => {
                if last_rx.is_some_and(|t| now_ns().saturating_sub(t) > idle_ns) {
                    break;
                }
                continue;
            }
            Err(mavlink::error::MessageReadError::Io(e)) => {
                bail!("--mavlink {addr}: reading: {e}")
            }
            Err(_) => {
                tally.garbled += 1;
                continue;
            }
        };
        let rx = now_ns();
        tally.messages += 1;
        let Some(Ok(a)) = asm.on_message(&msg) else {
            continue;
        };
        last_rx = Some(rx);
        let mut h = step(&mut fdi, &a, &mut tally);
        h.sensor_stamp_ns = rx;
        h.rejected = h
            .rejected
            .saturating_add(u32::try_from(asm.refused().total()).unwrap_or(u32::MAX));
        h.stamp_ns = now_ns();
        compute.record(h.stamp_ns - rx);
        say_declarations(&h, &mut verdict, vehicle.rate_hz);
        health.send(h)?;
    }
    finish(cli, &tally, asm.refused(), &compute, fdi.guarded())?;
    Ok(health.sent())
}

/// The link, waiting at most [`POLL`] per read.
fn open(addr: &str) -> Result<mavlink::Connection<MavMessage>> {
    let parsed = ConnectionAddress::parse_address(addr)
        .with_context(|| format!("--mavlink {addr}: not a MAVLink address"))?;
    let ConnectionAddress::Udp(udp) = parsed else {
        bail!("--mavlink {addr}: only UDP addresses (udpin:HOST:PORT, udpout:HOST:PORT) are taken")
    };
    udp.read_timeout(POLL)
        .connect::<MavMessage>()
        .with_context(|| format!("--mavlink {addr}: opening the UDP socket"))
}

/// A read that ended because nothing came within [`POLL`].
fn waited(e: &std::io::Error) -> bool {
    matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut)
}

/// One sample through the FDI; after a gap in the ticks the observers start over.
fn step(fdi: &mut Fdi, a: &Assembled, tally: &mut Tally) -> HealthSample {
    if a.gap > 0 && tally.samples > 0 {
        fdi.resync(&a.sensor);
        tally.resyncs += 1;
    }
    tally.samples += 1;
    fdi.step(&a.sensor, a.command.as_ref())
}

/// Say each new declaration and change of kind on stderr.
fn say_declarations(h: &HealthSample, verdict: &mut (MotorSet, FaultKinds), rate_hz: f64) {
    let now = (h.declared(), h.kinds());
    let t = h.tick as f64 / rate_hz;
    for (m, event, kind) in verdict_changes(*verdict, now) {
        match event {
            DeclarationEvent::Declared => eprintln!(
                "fdi-proc: motor {} declared at t = {t:.3} s (tick {}): {kind}, {:.0} % thrust lost",
                m + 1,
                h.tick,
                100.0 * h.gamma[m].clamp(0.0, 1.0)
            ),
            DeclarationEvent::Classified => {
                eprintln!(
                    "fdi-proc: motor {} classified {kind} at t = {t:.3} s",
                    m + 1
                );
            }
        }
    }
    *verdict = now;
}

/// The end: one summary line, and the stats and latency files with `--out`.
fn finish(
    cli: &Cli,
    tally: &Tally,
    refused: Refusals,
    compute: &LatencyRecorder,
    guarded: u32,
) -> Result<()> {
    eprintln!(
        "fdi-proc: MAVLink: {} messages, {} garbled, {} samples, {} refused ({} not after the previous, {} outputs out of range, {} non-finite), {} restarts after gaps",
        tally.messages,
        tally.garbled,
        tally.samples,
        refused.total(),
        refused.not_after,
        refused.output,
        refused.non_finite,
        tally.resyncs
    );
    if let Some(dir) = &cli.args.out {
        std::fs::create_dir_all(dir)?;
        compute.write_hgrm(std::fs::File::create(dir.join("fdi_publish.hgrm"))?)?;
        let mut stats = ProcessStats::new("fdi");
        stats.guarded = u64::from(guarded);
        stats.resyncs = tally.resyncs;
        stats.write(dir)?;
    }
    Ok(())
}
