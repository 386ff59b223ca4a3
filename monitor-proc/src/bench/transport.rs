//! Transport comparison: one ping-pong harness, the real SensorSample payload, paced
//! at 1 kHz like the pipeline, the same wake-up strategy on both sides:
//!
//! - **iceoryx2** publish-subscribe (zero-copy shared memory), woken by its event (`block`) or
//!   busy-polling the queue (`spin`), across a process boundary;
//! - **Unix datagram socket** (what most people would reach for): blocking `recv` (`block`) or
//!   non-blocking `recv` in a loop (`spin`), across a process boundary, the sample encoded to its
//!   160 wire bytes;
//! - **in-process channel** (`std::sync::mpsc`, two threads): the floor without a process boundary.
//!
//! The round trip is measured on CLOCK_MONOTONIC by the pinging side.

use anyhow::{Context, Result, bail};
use shared_types::SensorSample;
use shared_types::encode::Le;
use shared_types::latency::LatencyRecorder;
use shared_types::rt::{now_ns, sleep_until_ns};
use shared_types::services::Stream;
use shared_types::transport::{Delivery, FLIGHT_BUFFER, Transport, Wake};
use std::os::unix::net::UnixDatagram;
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::sync::atomic::AtomicBool;

/// Which transport.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Kind {
    /// iceoryx2 publish-subscribe.
    Iceoryx2,
    /// Unix datagram socket.
    Uds,
}

fn sample(i: u64) -> SensorSample {
    SensorSample {
        tick: i,
        gyro_radps: [0.01 * i as f64, 0.0, 0.0],
        ..SensorSample::zeroed()
    }
}

fn encode(s: &SensorSample, buf: &mut Vec<u8>) {
    buf.clear();
    s.put(buf);
}

fn tick_of(buf: &[u8]) -> u64 {
    u64::from_le_bytes(buf[0..8].try_into().unwrap_or([0; 8]))
}

/// The echoing side, run as a child process (`monitor-proc transport-echo`).
pub fn echo(kind: Kind, domain: &str, spin: bool, sock_dir: &Path, n: u64) -> Result<()> {
    let never = AtomicBool::new(false);
    match kind {
        Kind::Iceoryx2 => {
            let t = Transport::new("echo", domain)?;
            let ping = t.inbox::<SensorSample>(Stream::Sensor, FLIGHT_BUFFER)?;
            let mut pong = t.outbox::<SensorSample>(Stream::Command, Delivery::Drop)?;
            let wake = if spin { Wake::Spin } else { Wake::Event };
            let mut got = 0;
            while got < n {
                if let Some(s) = ping.recv_until(wake, 0, now_ns() + 10_000_000_000, &never)? {
                    pong.send(s)?;
                    got += 1;
                } else {
                    bail!("echo: no ping for 10 s");
                }
            }
        }
        Kind::Uds => {
            let me = sock_dir.join("echo.sock");
            let peer = sock_dir.join("ping.sock");
            let _ = std::fs::remove_file(&me);
            let sock =
                UnixDatagram::bind(&me).with_context(|| format!("binding {}", me.display()))?;
            sock.set_nonblocking(spin)?;
            let mut buf = [0u8; 512];
            let mut got = 0;
            while got < n {
                match sock.recv(&mut buf) {
                    Ok(len) => {
                        sock.send_to(&buf[..len], &peer)?;
                        got += 1;
                    }
                    Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => core::hint::spin_loop(),
                    Err(e) => return Err(e.into()),
                }
            }
        }
    }
    Ok(())
}

/// One configuration's round-trip histogram.
pub struct Row {
    /// Transport name.
    pub transport: &'static str,
    /// block or spin.
    pub wake: &'static str,
    /// Round trips.
    pub rtt: LatencyRecorder,
}

fn spawn_echo(kind: Kind, domain: &str, spin: bool, dir: &Path, n: u64) -> Result<Child> {
    let exe = std::env::current_exe()?;
    let mut c = Command::new(exe);
    c.args([
        "transport-echo",
        "--kind",
        if kind == Kind::Iceoryx2 {
            "iceoryx2"
        } else {
            "uds"
        },
        "--domain",
        domain,
        "--n",
    ])
    .arg(n.to_string())
    .arg("--dir")
    .arg(dir);
    if spin {
        c.arg("--spin");
    }
    Ok(c.spawn()?)
}

fn pace(t0: u64, i: u64) {
    sleep_until_ns(t0 + i * 1_000_000);
}

/// Run every configuration for `n` round trips each.
pub fn run(n: u64, dir: &Path) -> Result<Vec<Row>> {
    std::fs::create_dir_all(dir)?;
    let never = AtomicBool::new(false);
    let mut rows = Vec::new();
    for spin in [false, true] {
        let wake_name = if spin { "spin" } else { "block" };
        // iceoryx2 across processes.
        {
            let domain = format!("tp{}{}", std::process::id(), u8::from(spin));
            let t = Transport::new("ping", &domain)?;
            let mut ping = t.outbox::<SensorSample>(Stream::Sensor, Delivery::Drop)?;
            let pong = t.inbox::<SensorSample>(Stream::Command, FLIGHT_BUFFER)?;
            let mut child = spawn_echo(Kind::Iceoryx2, &domain, spin, dir, n + 100)?;
            while ping.subscribers() == 0 || pong.publishers() == 0 {
                std::thread::sleep(std::time::Duration::from_millis(5));
            }
            let wake = if spin { Wake::Spin } else { Wake::Event };
            let mut rtt = LatencyRecorder::new();
            let t0 = now_ns() + 10_000_000;
            for i in 0..n + 100 {
                pace(t0, i);
                let start = now_ns();
                ping.send(sample(i))?;
                let back = pong.recv_until(wake, 0, now_ns() + 2_000_000_000, &never)?;
                if back.map(|s| s.tick) != Some(i) {
                    bail!("iceoryx2 ping-pong lost round trip {i}");
                }
                if i >= 100 {
                    rtt.record(now_ns() - start); // the first 100 warm up
                }
            }
            child.wait()?;
            rows.push(Row {
                transport: "iceoryx2 pub/sub",
                wake: wake_name,
                rtt,
            });
        }
        // Unix datagram socket across processes.
        {
            let sdir: PathBuf = dir.join(format!("uds{}", u8::from(spin)));
            std::fs::create_dir_all(&sdir)?;
            let me = sdir.join("ping.sock");
            let _ = std::fs::remove_file(&me);
            let sock = UnixDatagram::bind(&me)?;
            let mut child = spawn_echo(Kind::Uds, "", spin, &sdir, n + 100)?;
            let peer = sdir.join("echo.sock");
            while !peer.exists() {
                std::thread::sleep(std::time::Duration::from_millis(5));
            }
            sock.set_nonblocking(spin)?;
            let mut out = Vec::with_capacity(256);
            let mut buf = [0u8; 512];
            let mut rtt = LatencyRecorder::new();
            let t0 = now_ns() + 10_000_000;
            for i in 0..n + 100 {
                pace(t0, i);
                let start = now_ns();
                encode(&sample(i), &mut out);
                sock.send_to(&out, &peer)?;
                let len = loop {
                    match sock.recv(&mut buf) {
                        Ok(len) => break len,
                        Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                            core::hint::spin_loop()
                        }
                        Err(e) => return Err(e.into()),
                    }
                };
                if len != out.len() || tick_of(&buf) != i {
                    bail!("socket ping-pong lost round trip {i}");
                }
                if i >= 100 {
                    rtt.record(now_ns() - start);
                }
            }
            child.wait()?;
            rows.push(Row {
                transport: "Unix datagram socket",
                wake: wake_name,
                rtt,
            });
        }
        // In-process channel between two threads.
        {
            let (to_echo, echo_rx) = std::sync::mpsc::sync_channel::<SensorSample>(16);
            let (to_ping, ping_rx) = std::sync::mpsc::sync_channel::<SensorSample>(16);
            let total = n + 100;
            let echo_thread = std::thread::spawn(move || {
                for _ in 0..total {
                    let s = if spin {
                        loop {
                            match echo_rx.try_recv() {
                                Ok(s) => break s,
                                Err(std::sync::mpsc::TryRecvError::Empty) => {
                                    core::hint::spin_loop()
                                }
                                Err(_) => return,
                            }
                        }
                    } else {
                        match echo_rx.recv() {
                            Ok(s) => s,
                            Err(_) => return,
                        }
                    };
                    if to_ping.send(s).is_err() {
                        return;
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
                let s = if spin {
                    loop {
                        match ping_rx.try_recv() {
                            Ok(s) => break s,
                            Err(std::sync::mpsc::TryRecvError::Empty) => core::hint::spin_loop(),
                            Err(_) => bail!("channel closed"),
                        }
                    }
                } else {
                    ping_rx.recv()?
                };
                if s.tick != i {
                    bail!("channel lost round trip {i}");
                }
                if i >= 100 {
                    rtt.record(now_ns() - start);
                }
            }
            echo_thread
                .join()
                .map_err(|_| anyhow::anyhow!("echo thread panicked"))?;
            rows.push(Row {
                transport: "in-process channel",
                wake: wake_name,
                rtt,
            });
        }
    }
    Ok(rows)
}

/// Print the table with ratios against iceoryx2 for the same wake-up strategy.
pub fn print(rows: &[Row]) {
    println!(
        "{:<22} {:<6} {:>9} {:>9} {:>9} {:>9}   {:>12} {:>12}",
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
            .find(|b| b.wake == r.wake && b.transport.starts_with("iceoryx2"))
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
            "{:<22} {:<6} {:>9.1} {:>9.1} {:>9.1} {:>9.1}   {:>12} {:>12}",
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
