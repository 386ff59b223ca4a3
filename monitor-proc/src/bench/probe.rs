//! The platform's own floor, cyclictest-style: one SCHED_FIFO thread (priority 80, the plant's)
//! with memory locked wakes every 1 ms on an absolute CLOCK_MONOTONIC deadline and records how
//! late each wake-up was. A pipeline cannot have fewer deadline misses than its timer has
//! late wake-ups: `bench` runs the probe right before and after the pipeline configurations, for
//! as long as each of them, and sets their misses against it (docs/ARCHITECTURE.md §7).

use shared_types::latency::LatencyRecorder;
use shared_types::rt::{now_ns, set_fifo, sleep_until_ns};
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};

/// The probe's period, ns (the pipeline's tick).
pub const PERIOD_NS: u64 = shared_types::TICK_NS;
/// The probe's SCHED_FIFO priority (cyclictest `-p 80`, the plant's).
pub const PRIORITY: i32 = shared_types::rt::placement::PLANT.priority;
/// A wake-up this late is "late" (a tenth of the tick).
pub const LATE_NS: u64 = 100_000;

/// What one probe run saw.
#[derive(Debug)]
pub struct Probe {
    /// Wake-ups.
    pub wakeups: u64,
    /// Wake-ups at least [`LATE_NS`] late.
    pub late_100us: u64,
    /// Wake-ups at least a whole period late: on its own, a deadline miss.
    pub late_1ms: u64,
    /// Lateness of every wake-up, ns.
    pub lateness: LatencyRecorder,
    /// Whether the thread ran SCHED_FIFO with memory locked (else it says why not).
    pub realtime: Result<(), String>,
    /// How long it ran, s.
    pub duration_s: f64,
}

impl Probe {
    /// Late wake-ups of a whole period per minute.
    pub fn late_1ms_per_min(&self) -> f64 {
        per_min(self.late_1ms, self.duration_s)
    }

    /// Late wake-ups of 100 µs or more per minute.
    pub fn late_100us_per_min(&self) -> f64 {
        per_min(self.late_100us, self.duration_s)
    }
}

/// `n` events over `duration_s` seconds, per minute.
pub fn per_min(n: u64, duration_s: f64) -> f64 {
    if duration_s > 0.0 {
        n as f64 * 60.0 / duration_s
    } else {
        0.0
    }
}

/// Run the probe for `duration_s` (or until `stop`) on its own thread.
pub fn run(duration_s: f64, stop: &AtomicBool) -> Probe {
    std::thread::scope(|s| {
        s.spawn(|| probe_thread(duration_s, stop))
            .join()
            .unwrap_or_else(|_| Probe {
                wakeups: 0,
                late_100us: 0,
                late_1ms: 0,
                lateness: LatencyRecorder::new(),
                realtime: Err("the probe thread panicked".into()),
                duration_s: 0.0,
            })
    })
}

fn probe_thread(duration_s: f64, stop: &AtomicBool) -> Probe {
    use nix::sys::mman::{MlockAllFlags, mlockall, munlockall};
    let locked = mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE);
    let realtime = match (&locked, set_fifo(PRIORITY)) {
        (Ok(()), Ok(())) => Ok(()),
        (Err(e), _) => Err(format!("mlockall refused ({e})")),
        (_, Err(e)) => Err(format!("SCHED_FIFO refused ({e})")),
    };
    let mut lateness = LatencyRecorder::new();
    let (mut late_100us, mut late_1ms) = (0, 0);
    let n = (duration_s * 1e9 / PERIOD_NS as f64) as u64;
    let t0 = now_ns() + PERIOD_NS;
    let mut wakeups = 0;
    for k in 0..n {
        if stop.load(Relaxed) {
            break;
        }
        let deadline = t0 + k * PERIOD_NS;
        sleep_until_ns(deadline);
        let late = now_ns().saturating_sub(deadline);
        lateness.record(late);
        late_100us += u64::from(late >= LATE_NS);
        late_1ms += u64::from(late >= PERIOD_NS);
        wakeups += 1;
    }
    if locked.is_ok() {
        let _ = munlockall();
    }
    Probe {
        wakeups,
        late_100us,
        late_1ms,
        lateness,
        realtime,
        duration_s: wakeups as f64 * PERIOD_NS as f64 * 1e-9,
    }
}

/// One table row: `label | wake-ups | p50/p99/p99.9/max µs | ≥100 µs | ≥1 ms (per minute)`.
pub fn row(label: &str, p: &Probe) -> String {
    let (p50, p99, p999, max, _) = p.lateness.summary();
    let us = super::us;
    format!(
        "{label:<22} | {:>7} wake-ups | lateness p50/p99/p99.9/max µs {:>6.1} {:>6.1} {:>7.1} {:>8.1} | ≥100 µs {:>5} ({:.1}/min) | ≥1 ms {:>4} ({:.1}/min){}",
        p.wakeups,
        us(p50),
        us(p99),
        us(p999),
        us(max),
        p.late_100us,
        p.late_100us_per_min(),
        p.late_1ms,
        p.late_1ms_per_min(),
        match &p.realtime {
            Ok(()) => String::new(),
            Err(e) => format!("  (not real-time: {e})"),
        }
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_probe_counts_every_wake_up_and_never_wakes_early() {
        let never = AtomicBool::new(false);
        let p = run(0.05, &never);
        assert_eq!(p.wakeups, 50);
        assert_eq!(p.lateness.summary().4, 50);
        assert!(p.late_1ms <= p.late_100us && p.late_100us <= p.wakeups);
        assert!((p.duration_s - 0.05).abs() < 1e-9);
        assert!((per_min(3, 30.0) - 6.0).abs() < 1e-12);
    }
}
