//! Transport comparison: one ping-pong harness, the real SensorSample payload, paced
//! at 1 kHz like the pipeline, the same wake-up strategy on both sides ([`BenchWake`]: `block`
//! in the kernel, `hybrid` — sleep on the clock until shortly before the sample is due, poll a
//! short window, then block, as the pipeline's FDI does —, or `spin`; and `futex`, the echo
//! asleep in `sem_wait` with no timeout while the pinger polls, for the semaphore event only):
//!
//! - **iceoryx2** publish-subscribe (zero-copy shared memory) across a process boundary, woken by
//!   its default event (a Unix datagram socket) or by a semaphore in shared memory (a futex,
//!   [`shared_types::semaphore`]);
//! - **Unix datagram socket** (what most people would reach for): blocking `recv`, non-blocking
//!   `recv` in a loop, or both timed like `hybrid`, across a process boundary, the sample encoded
//!   to its 160 wire bytes;
//! - **in-process channel** (`std::sync::mpsc`, two threads, `block` and `spin`): the floor
//!   without a process boundary.
//!
//! The round trip is measured on CLOCK_MONOTONIC by the pinging side; the echoing side predicts
//! each ping from the pinger's schedule ([`Arrival`]), as the FDI predicts the plant's.

use anyhow::{Context, Result, bail};
use iceoryx2::service::Service;
use shared_types::SensorSample;
use shared_types::encode::Le;
use shared_types::feed::Arrival;
use shared_types::latency::LatencyRecorder;
use shared_types::rt::{now_ns, sleep_until_ns};
use shared_types::semaphore;
use shared_types::services::Stream;
use shared_types::transport::{Delivery, FLIGHT_BUFFER, Svc, TransportOf, Wake};
use std::os::unix::net::UnixDatagram;
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::sync::Arc;
use std::sync::atomic::Ordering::Relaxed;
use std::sync::atomic::{AtomicBool, AtomicU64};

/// Which transport.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Kind {
    /// iceoryx2 publish-subscribe, woken by its default event (a Unix datagram socket).
    Iceoryx2,
    /// iceoryx2 publish-subscribe, woken by a semaphore in shared memory (a futex).
    Iceoryx2Semaphore,
    /// Unix datagram socket.
    Uds,
}

impl Kind {
    /// The `--kind` value.
    fn arg(self) -> &'static str {
        match self {
            Self::Iceoryx2 => "iceoryx2",
            Self::Iceoryx2Semaphore => "iceoryx2-semaphore",
            Self::Uds => "uds",
        }
    }
}

/// How both sides of the ping-pong wait.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BenchWake {
    /// Block in the kernel until woken.
    Block,
    /// Sleep on the clock until shortly before the sample is due, poll a short window, then
    /// block (the pipeline's default for the FDI, [`Wake::HYBRID`]).
    Hybrid,
    /// Poll all the time.
    Spin,
    /// The echoing side sleeps in the kernel with no timeout until the ping's event wakes it
    /// (for the semaphore event: `sem_wait` on a futex, the wait a futex-based FDI would use);
    /// the pinging side polls for the answer, so a round trip pays one kernel wake-up, as
    /// `hybrid`'s pays one timer wake-up. Run for the semaphore event only.
    Futex,
}

impl BenchWake {
    fn name(self) -> &'static str {
        match self {
            Self::Block => "block",
            Self::Hybrid => "hybrid",
            Self::Spin => "spin",
            Self::Futex => "futex",
        }
    }

    /// The pipeline's wake-up for the same role (`futex`: the pinger's poll; its echo waits
    /// with [`shared_types::transport::Inbox::recv_untimed`]).
    fn iceoryx2(self) -> Wake {
        match self {
            Self::Block => Wake::Event,
            Self::Hybrid => Wake::HYBRID,
            Self::Spin | Self::Futex => Wake::Spin,
        }
    }
}

/// The pinger's pace, ns.
const PERIOD_NS: u64 = 1_000_000;
/// Round trips before the measured ones.
const WARM_UP: u64 = 100;

fn sample(i: u64) -> SensorSample {
    SensorSample {
        tick: i,
        stamp_ns: now_ns(),
        gyro_radps: [0.01 * i as f64, 0.0, 0.0],
        ..SensorSample::zeroed()
    }
}

fn encode(s: &SensorSample, buf: &mut Vec<u8>) {
    buf.clear();
    s.put(buf);
}

fn u64_at(buf: &[u8], at: usize) -> u64 {
    buf.get(at..at + 8)
        .and_then(|b| b.try_into().ok())
        .map_or(0, u64::from_le_bytes)
}

/// The tick and stamp of an encoded sample (docs/LAYOUT.md: both lead the sample).
fn tick_and_stamp(buf: &[u8]) -> (u64, u64) {
    (u64_at(buf, 0), u64_at(buf, 8))
}

/// The echoing side, run as a child process (`monitor-proc transport-echo`).
pub fn echo(kind: Kind, domain: &str, wake: BenchWake, sock_dir: &Path, n: u64) -> Result<()> {
    // Both sides time their sleeps as the flight processes do (the iceoryx2 ones again in
    // Transport::new): without it Linux may fire a sleeper's timer tens of µs late.
    shared_types::rt::precise_timers();
    match kind {
        Kind::Iceoryx2 => echo_iceoryx2::<Svc>(domain, wake, n),
        Kind::Iceoryx2Semaphore => echo_iceoryx2::<semaphore::Service>(domain, wake, n),
        Kind::Uds => echo_uds(wake, sock_dir, n),
    }
}

fn echo_iceoryx2<S: Service>(domain: &str, wake: BenchWake, n: u64) -> Result<()> {
    let never = AtomicBool::new(false);
    let t = TransportOf::<S>::new("echo", domain)?;
    let ping = t.inbox::<SensorSample>(Stream::Sensor, FLIGHT_BUFFER)?;
    let mut pong = t.outbox::<SensorSample>(Stream::Command, Delivery::Drop)?;
    let mut arrival = Arrival::default();
    let progress = give_up_when_silent(wake);
    for i in 0..n {
        let s = if wake == BenchWake::Futex {
            ping.recv_untimed()?
        } else {
            let due = arrival.due(i).unwrap_or(0);
            let deadline = now_ns() + ECHO_GIVE_UP_NS;
            let Some(s) = ping.recv_until(wake.iceoryx2(), due, deadline, &never)? else {
                bail!("echo: no ping for 10 s");
            };
            s
        };
        pong.send(s)?;
        progress.store(i + 1, Relaxed);
        arrival.note(s.tick, s.stamp_ns);
    }
    Ok(())
}

/// The echo gives up after this long without a ping, ns.
const ECHO_GIVE_UP_NS: u64 = 10_000_000_000;

/// For the `futex` echo, whose wait has no timeout: a watchdog thread that ends the process if
/// the returned count of pings answered stops moving for [`ECHO_GIVE_UP_NS`] (the pinger gone).
fn give_up_when_silent(wake: BenchWake) -> Arc<AtomicU64> {
    let progress = Arc::new(AtomicU64::new(0));
    if wake == BenchWake::Futex {
        let seen = Arc::clone(&progress);
        std::thread::spawn(move || {
            let mut last = u64::MAX;
            loop {
                std::thread::sleep(std::time::Duration::from_nanos(ECHO_GIVE_UP_NS));
                let now = seen.load(Relaxed);
                if now == last {
                    eprintln!("transport-echo: no ping for 10 s, giving up");
                    std::process::exit(1);
                }
                last = now;
            }
        });
    }
    progress
}

/// A socket receive with `wake`: `due_ns` is when the datagram is due (0: unknown).
fn recv_uds(sock: &UnixDatagram, wake: BenchWake, due_ns: u64, buf: &mut [u8]) -> Result<usize> {
    let (lead, window) = match Wake::HYBRID {
        Wake::Hybrid {
            spin_lead_us,
            spin_window_us,
        } => (
            u64::from(spin_lead_us) * 1000,
            u64::from(spin_window_us) * 1000,
        ),
        _ => (0, 0),
    };
    let poll_until = match wake {
        BenchWake::Spin | BenchWake::Futex => u64::MAX,
        BenchWake::Block => 0,
        BenchWake::Hybrid => {
            if due_ns > lead && now_ns() < due_ns - lead {
                sleep_until_ns(due_ns - lead);
            }
            due_ns.max(now_ns()) + window
        }
    };
    if poll_until > 0 {
        sock.set_nonblocking(true)?;
        while now_ns() < poll_until {
            match sock.recv(buf) {
                Ok(len) => return Ok(len),
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => core::hint::spin_loop(),
                Err(e) => return Err(e.into()),
            }
        }
    }
    sock.set_nonblocking(false)?;
    Ok(sock.recv(buf)?)
}

fn echo_uds(wake: BenchWake, sock_dir: &Path, n: u64) -> Result<()> {
    let me = sock_dir.join("echo.sock");
    let peer = sock_dir.join("ping.sock");
    let _ = std::fs::remove_file(&me);
    let sock = UnixDatagram::bind(&me).with_context(|| format!("binding {}", me.display()))?;
    let mut buf = [0u8; 512];
    let mut arrival = Arrival::default();
    for i in 0..n {
        let due = arrival.due(i).unwrap_or(0);
        let len = recv_uds(&sock, wake, due, &mut buf)?;
        sock.send_to(&buf[..len], &peer)?;
        let (tick, stamp) = tick_and_stamp(&buf[..len]);
        arrival.note(tick, stamp);
    }
    Ok(())
}

/// One configuration's round-trip histogram.
pub struct Row {
    /// Transport name.
    pub transport: &'static str,
    /// block, hybrid or spin.
    pub wake: &'static str,
    /// Round trips.
    pub rtt: LatencyRecorder,
}

fn spawn_echo(kind: Kind, domain: &str, wake: BenchWake, dir: &Path, n: u64) -> Result<Child> {
    let mut c = Command::new(std::env::current_exe()?);
    c.args(["transport-echo", "--kind", kind.arg(), "--domain", domain])
        .args(["--wake", wake.name(), "--n"])
        .arg(n.to_string())
        .arg("--dir")
        .arg(dir);
    Ok(c.spawn()?)
}

fn pace(t0: u64, i: u64) {
    sleep_until_ns(t0 + i * PERIOD_NS);
}

/// iceoryx2 across processes, of service variant `S`.
fn ping_iceoryx2<S: Service>(
    kind: Kind,
    wake: BenchWake,
    n: u64,
    dir: &Path,
    tag: &str,
) -> Result<LatencyRecorder> {
    let never = AtomicBool::new(false);
    let domain = format!("tp{}{tag}", std::process::id());
    let t = TransportOf::<S>::new("ping", &domain)?;
    let mut ping = t.outbox::<SensorSample>(Stream::Sensor, Delivery::Drop)?;
    let pong = t.inbox::<SensorSample>(Stream::Command, FLIGHT_BUFFER)?;
    let mut child = spawn_echo(kind, &domain, wake, dir, n + WARM_UP)?;
    while ping.subscribers() == 0 || pong.publishers() == 0 {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let mut rtt = LatencyRecorder::new();
    let t0 = now_ns() + 10_000_000;
    for i in 0..n + WARM_UP {
        pace(t0, i);
        let start = now_ns();
        ping.send(sample(i))?;
        // The answer is due at once.
        let back = pong.recv_until(wake.iceoryx2(), start, now_ns() + 2_000_000_000, &never)?;
        if back.map(|s| s.tick) != Some(i) {
            bail!("iceoryx2 ping-pong lost round trip {i}");
        }
        if i >= WARM_UP {
            rtt.record(now_ns() - start);
        }
    }
    child.wait()?;
    Ok(rtt)
}

/// A Unix datagram socket across processes.
fn ping_uds(wake: BenchWake, n: u64, dir: &Path) -> Result<LatencyRecorder> {
    let sdir: PathBuf = dir.join(format!("uds-{}", wake.name()));
    std::fs::create_dir_all(&sdir)?;
    let me = sdir.join("ping.sock");
    let _ = std::fs::remove_file(&me);
    let sock = UnixDatagram::bind(&me)?;
    let mut child = spawn_echo(Kind::Uds, "", wake, &sdir, n + WARM_UP)?;
    let peer = sdir.join("echo.sock");
    while !peer.exists() {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let mut out = Vec::with_capacity(256);
    let mut buf = [0u8; 512];
    let mut rtt = LatencyRecorder::new();
    let t0 = now_ns() + 10_000_000;
    for i in 0..n + WARM_UP {
        pace(t0, i);
        let start = now_ns();
        encode(&sample(i), &mut out);
        sock.send_to(&out, &peer)?;
        let len = recv_uds(&sock, wake, start, &mut buf)?;
        if len != out.len() || tick_and_stamp(&buf).0 != i {
            bail!("socket ping-pong lost round trip {i}");
        }
        if i >= WARM_UP {
            rtt.record(now_ns() - start);
        }
    }
    child.wait()?;
    Ok(rtt)
}

/// `std::sync::mpsc` between two threads: the floor without a process boundary.
fn ping_channel(spin: bool, n: u64) -> Result<LatencyRecorder> {
    let (to_echo, echo_rx) = std::sync::mpsc::sync_channel::<SensorSample>(16);
    let (to_ping, ping_rx) = std::sync::mpsc::sync_channel::<SensorSample>(16);
    let total = n + WARM_UP;
    let take = move |rx: &std::sync::mpsc::Receiver<SensorSample>| -> Option<SensorSample> {
        if !spin {
            return rx.recv().ok();
        }
        loop {
            match rx.try_recv() {
                Ok(s) => return Some(s),
                Err(std::sync::mpsc::TryRecvError::Empty) => core::hint::spin_loop(),
                Err(_) => return None,
            }
        }
    };
    let echo_thread = std::thread::spawn(move || {
        for _ in 0..total {
            match take(&echo_rx) {
                Some(s) if to_ping.send(s).is_ok() => {}
                _ => return,
            }
        }
    });
    let mut rtt = LatencyRecorder::new();
    let t0 = now_ns() + 10_000_000;
    for i in 0..total {
        pace(t0, i);
        let start = now_ns();
        to_echo
            .send(sample(i))
            .map_err(|_| anyhow::anyhow!("channel closed"))?;
        if take(&ping_rx).map(|s| s.tick) != Some(i) {
            bail!("channel lost round trip {i}");
        }
        if i >= WARM_UP {
            rtt.record(now_ns() - start);
        }
    }
    echo_thread
        .join()
        .map_err(|_| anyhow::anyhow!("echo thread panicked"))?;
    Ok(rtt)
}

/// Run every configuration for `n` round trips each.
pub fn run(n: u64, dir: &Path) -> Result<Vec<Row>> {
    std::fs::create_dir_all(dir)?;
    shared_types::rt::precise_timers();
    let mut rows = Vec::new();
    for wake in [BenchWake::Block, BenchWake::Hybrid, BenchWake::Spin] {
        let row = |transport, rtt| Row {
            transport,
            wake: wake.name(),
            rtt,
        };
        let tag = wake.name();
        rows.push(row(
            "iceoryx2 pub/sub",
            ping_iceoryx2::<Svc>(Kind::Iceoryx2, wake, n, dir, tag)?,
        ));
        rows.push(row(
            "iceoryx2, semaphore ev.",
            ping_iceoryx2::<semaphore::Service>(
                Kind::Iceoryx2Semaphore,
                wake,
                n,
                dir,
                &format!("{tag}s"),
            )?,
        ));
        rows.push(row("Unix datagram socket", ping_uds(wake, n, dir)?));
        if wake == BenchWake::Spin {
            // The futex wait, against the hybrid row's timer wake-up (module doc).
            rows.push(Row {
                transport: "iceoryx2, semaphore ev.",
                wake: BenchWake::Futex.name(),
                rtt: ping_iceoryx2::<semaphore::Service>(
                    Kind::Iceoryx2Semaphore,
                    BenchWake::Futex,
                    n,
                    dir,
                    "futex",
                )?,
            });
        }
        if wake != BenchWake::Hybrid {
            rows.push(row(
                "in-process channel",
                ping_channel(wake == BenchWake::Spin, n)?,
            ));
        }
    }
    Ok(rows)
}

/// Print the table with ratios against iceoryx2 for the same wake-up strategy.
pub fn print(rows: &[Row]) {
    println!(
        "{:<24} {:<6} {:>9} {:>9} {:>9} {:>9}   {:>12} {:>12}",
        "transport",
        "wake",
        "p50 µs",
        "p99 µs",
        "p99.9 µs",
        "max µs",
        "p50/iceoryx2",
        "p99/iceoryx2"
    );
    for r in rows {
        let (p50, p99, p999, max, _) = r.rtt.summary();
        let base = rows
            .iter()
            .find(|b| b.wake == r.wake && b.transport == "iceoryx2 pub/sub")
            .map(|b| b.rtt.summary());
        let ratio = |v: u64, b: u64| {
            if b > 0 {
                format!("{:.2}", v as f64 / b as f64)
            } else {
                "-".into()
            }
        };
        let (r50, r99) = base.map_or(("-".into(), "-".into()), |b| {
            (ratio(p50, b.0), ratio(p99, b.1))
        });
        let us = |v: u64| v as f64 / 1e3;
        println!(
            "{:<24} {:<6} {:>9.1} {:>9.1} {:>9.1} {:>9.1}   {:>12} {:>12}",
            r.transport,
            r.wake,
            us(p50),
            us(p99),
            us(p999),
            us(max),
            r50,
            r99
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::ValueEnum;

    #[test]
    fn the_echo_is_launched_with_the_names_its_command_line_parses() {
        for k in Kind::value_variants() {
            assert_eq!(k.to_possible_value().unwrap().get_name(), k.arg());
        }
        for w in BenchWake::value_variants() {
            assert_eq!(w.to_possible_value().unwrap().get_name(), w.name());
        }
    }

    #[test]
    fn an_encoded_sample_gives_back_its_tick_and_stamp() {
        let s = sample(42);
        let mut buf = Vec::new();
        encode(&s, &mut buf);
        assert_eq!(tick_and_stamp(&buf), (42, s.stamp_ns));
        assert_eq!(tick_and_stamp(&buf[..4]), (0, 0));
    }
}
