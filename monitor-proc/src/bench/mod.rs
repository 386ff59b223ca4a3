//! Bench commands: each prints a table of figures measured in one run on this machine, with the
//! machine named above it (docs/ARCHITECTURE.md §7).
//!
//! - [`pipeline`]: the four processes in realtime, per wake-up strategy and with/without `--rt`,
//!   between two runs of the platform's own timer [`probe`], and lockstep's speed beside its
//!   floor on this machine ([`handoff`]);
//! - [`scaling`]: N vehicles at once;
//! - [`campaign`]: the thesis campaign flown one and several scenarios at a time;
//! - [`transport`]: 1 kHz ping-pong over iceoryx2, a Unix socket and an in-process channel;
//! - [`payload`]: the detection loop in miniature against payload size.

pub mod campaign;
pub mod handoff;
pub mod payload;
pub mod pipeline;
pub mod probe;
pub mod scaling;
pub mod transport;

use anyhow::Result;
use shared_types::Scenario;
use std::path::Path;

/// This machine in one line: cores, CPU model, kernel.
pub fn machine() -> String {
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease").unwrap_or_default();
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .unwrap_or_default()
        .lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split(':').nth(1))
        .unwrap_or("")
        .trim()
        .to_string();
    format!("{cores} cores, {cpu}, Linux {}", kernel.trim())
}

/// `path`'s scenario, or the built-in default.
pub fn load(path: Option<&Path>) -> Result<Scenario> {
    Ok(match path {
        Some(p) => Scenario::from_file(p)?,
        None => Scenario::builtin_default(),
    })
}

/// The bench scenario: `scenario` (or the default) cut to `duration_s`, keeping the faults within
/// and taking off by half-time.
pub fn bench_scenario(scenario: Option<&Path>, duration_s: f64) -> Result<Scenario> {
    let mut s = load(scenario)?;
    s.duration_s = duration_s;
    s.faults.retain(|f| f.start_s < duration_s);
    s.mission.takeoff_at_s = s.mission.takeoff_at_s.min(duration_s / 2.0);
    s.validate("bench scenario")?;
    Ok(s)
}

/// Microseconds with one decimal, right-aligned in `w` columns.
pub fn us(ns: u64) -> f64 {
    ns as f64 / 1e3
}
