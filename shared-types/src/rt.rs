//! Real-time runtime helpers for the four binaries: the shared CLOCK_MONOTONIC, absolute-deadline
//! sleeps, and `--rt` (SCHED_FIFO, mlockall, CPU affinity) with a one-line warning and no failure
//! where the system refuses.

use nix::sys::mman::{MlockAllFlags, mlockall};
use nix::sys::time::TimeSpec;
use nix::time::{ClockId, ClockNanosleepFlags, clock_gettime, clock_nanosleep};

/// CLOCK_MONOTONIC now, ns. Every process on a host shares this clock (docs/ARCHITECTURE.md §3).
pub fn now_ns() -> u64 {
    match clock_gettime(ClockId::CLOCK_MONOTONIC) {
        Ok(ts) => ts.tv_sec() as u64 * 1_000_000_000 + ts.tv_nsec() as u64,
        // CLOCK_MONOTONIC cannot fail on Linux; fall back to a clock that also never goes back.
        Err(_) => std::time::Instant::now().elapsed().as_nanos() as u64,
    }
}

/// CPU time this process has used (user + system, every thread), s.
pub fn cpu_time_s() -> f64 {
    clock_gettime(ClockId::CLOCK_PROCESS_CPUTIME_ID)
        .map_or(0.0, |ts| ts.tv_sec() as f64 + ts.tv_nsec() as f64 * 1e-9)
}

/// Sleep until CLOCK_MONOTONIC reaches `deadline_ns` (absolute: no drift accumulates, an
/// interrupted sleep resumes to the same deadline).
pub fn sleep_until_ns(deadline_ns: u64) {
    let ts = TimeSpec::new(
        (deadline_ns / 1_000_000_000) as i64,
        (deadline_ns % 1_000_000_000) as i64,
    );
    loop {
        match clock_nanosleep(
            ClockId::CLOCK_MONOTONIC,
            ClockNanosleepFlags::TIMER_ABSTIME,
            &ts,
        ) {
            Err(nix::errno::Errno::EINTR) => continue,
            _ => return,
        }
    }
}

/// Timer slack this process asks for, ns. Linux lets an ordinary thread's timers fire up to
/// 50 µs late to batch wake-ups; on a 1 ms loop that is the whole latency budget of a hybrid
/// wake-up, so every quadfdi process asks for 1 ns (SCHED_FIFO threads get none anyway).
pub const TIMER_SLACK_NS: u64 = 1;

/// Ask for precise timers (see [`TIMER_SLACK_NS`]); returns a warning if refused.
pub fn precise_timers() -> Option<String> {
    nix::sys::prctl::set_timerslack(TIMER_SLACK_NS as _)
        .err()
        .map(|e| format!("timer slack refused ({e})"))
}

/// What `--rt` asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RtRequest {
    /// SCHED_FIFO priority 1–99; `None`: stay SCHED_OTHER (lockstep, whose waits poll and
    /// yield: under SCHED_FIFO a higher-priority poller never lets a lower one on its core run).
    pub priority: Option<i32>,
    /// CPU to pin to, if any.
    pub cpu: Option<usize>,
}

/// Default SCHED_FIFO priorities: the plant is the clock and must wake first; the FDI and the
/// controller answer it; the monitor only watches.
pub mod priority {
    /// plant-proc.
    pub const PLANT: i32 = 80;
    /// controller-proc.
    pub const CONTROLLER: i32 = 70;
    /// fdi-proc.
    pub const FDI: i32 = 70;
    /// monitor-proc.
    pub const MONITOR: i32 = 40;
}

/// Apply `--rt`: lock memory, pin the CPU, switch to SCHED_FIFO. Each refusal becomes one line of
/// the returned warnings; the caller prints them and carries on.
pub fn apply_rt(req: RtRequest) -> Vec<String> {
    let mut warnings = Vec::new();
    if let Err(e) = mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE) {
        warnings.push(format!(
            "--rt: mlockall refused ({e}); pages may fault on the hot path"
        ));
    }
    if let Some(cpu) = req.cpu {
        let mut set = nix::sched::CpuSet::new();
        match set.set(cpu) {
            Ok(()) => {
                if let Err(e) = nix::sched::sched_setaffinity(nix::unistd::Pid::from_raw(0), &set) {
                    warnings.push(format!("--rt: pinning to CPU {cpu} refused ({e})"));
                }
            }
            Err(e) => warnings.push(format!("--rt: CPU {cpu} cannot be used ({e})")),
        }
    }
    if let Some(priority) = req.priority
        && let Err(e) = set_fifo(priority)
    {
        warnings.push(format!(
            "--rt: SCHED_FIFO priority {priority} refused ({e}); running SCHED_OTHER"
        ));
    }
    warnings
}

/// Switch the calling thread to SCHED_FIFO at `priority` (clamped to 1–99).
#[allow(unsafe_code)]
pub fn set_fifo(priority: i32) -> Result<(), std::io::Error> {
    let param = libc::sched_param {
        sched_priority: priority.clamp(1, 99),
    };
    // SAFETY: `param` is a valid, initialised sched_param that outlives the call; pid 0 means the
    // calling thread; sched_setscheduler reads the struct and does not retain the pointer.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn absolute_sleep_reaches_its_deadline_and_the_clock_is_monotonic() {
        let t0 = now_ns();
        sleep_until_ns(t0 + 2_000_000);
        let t1 = now_ns();
        assert!(t1 >= t0 + 2_000_000, "woke before the deadline");
        sleep_until_ns(t0); // a deadline in the past returns at once
        assert!(now_ns() >= t1);
    }
}
