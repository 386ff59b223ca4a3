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

/// Where each flight process runs: its SCHED_FIFO priority and CPU under `--rt` in realtime,
/// and its slot in lockstep's placement ([`lockstep_cpu`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Placement {
    /// SCHED_FIFO priority under `--rt` in realtime.
    pub priority: i32,
    /// CPU under `--rt` in realtime (`None`: wherever the scheduler puts it).
    pub rt_cpu: Option<usize>,
    /// Position in lockstep's round of the allowed CPUs.
    pub lockstep_slot: usize,
}

/// Each process's [`Placement`]. Realtime `--rt`: the plant is the clock and must wake first,
/// the FDI and the controller answer it, the monitor only watches; the FDI has a CPU of its
/// own. Lockstep: the slots follow a tick's hand-offs (plant → controller and FDI → plant), so
/// that on two CPUs the plant shares its CPU with the FDI and the controller with the monitor,
/// and with four or more every process has a CPU to itself.
pub mod placement {
    use super::Placement;
    /// plant-proc.
    pub const PLANT: Placement = Placement {
        priority: 80,
        rt_cpu: Some(0),
        lockstep_slot: 0,
    };
    /// controller-proc.
    pub const CONTROLLER: Placement = Placement {
        priority: 70,
        rt_cpu: Some(0),
        lockstep_slot: 1,
    };
    /// fdi-proc.
    pub const FDI: Placement = Placement {
        priority: 70,
        rt_cpu: Some(1),
        lockstep_slot: 2,
    };
    /// monitor-proc.
    pub const MONITOR: Placement = Placement {
        priority: 40,
        rt_cpu: None,
        lockstep_slot: 3,
    };
}

/// Lockstep's CPU for `slot`: the allowed CPUs (this process's affinity mask, so a `taskset`
/// around the run is kept) taken round robin; `None` with a single CPU, where there is nothing
/// to place. Unpinned, the four polling processes of a lockstep run migrate and a tick's
/// hand-offs land on a busy CPU in some runs and not in others (docs/TUNING.md, "Transport").
pub fn lockstep_cpu(slot: usize) -> Option<usize> {
    let cpus = allowed_cpus();
    (cpus.len() > 1).then(|| cpus[slot % cpus.len()])
}

/// The CPUs the calling thread may run on, in order (empty if the mask cannot be read).
pub fn allowed_cpus() -> Vec<usize> {
    nix::sched::sched_getaffinity(nix::unistd::Pid::from_raw(0)).map_or(Vec::new(), |allowed| {
        (0..nix::sched::CpuSet::count())
            .filter(|&c| allowed.is_set(c).unwrap_or(false))
            .collect()
    })
}

/// Hold the calling thread to `cpus`; why not, if refused.
fn hold_to(cpus: &[usize]) -> Result<(), String> {
    let mut set = nix::sched::CpuSet::new();
    for &c in cpus {
        set.set(c)
            .map_err(|e| format!("CPU {c} cannot be used ({e})"))?;
    }
    nix::sched::sched_setaffinity(nix::unistd::Pid::from_raw(0), &set)
        .map_err(|e| format!("pinning to CPUs {cpus:?} refused ({e})"))
}

/// Pin the calling thread to `cpu`; a warning if refused.
pub fn pin(cpu: usize) -> Option<String> {
    hold_to(&[cpu]).err()
}

/// The calling thread held to some CPUs until this is dropped; then its previous mask is back
/// (a thread that starts one pipeline after another must not hand its pin to the next one's
/// processes: a child inherits the mask of the thread that starts it).
pub struct PinnedThread {
    previous: nix::sched::CpuSet,
}

impl PinnedThread {
    /// Hold the calling thread to `cpus`; a warning if refused.
    pub fn new(cpus: &[usize]) -> Result<Self, String> {
        let previous = nix::sched::sched_getaffinity(nix::unistd::Pid::from_raw(0))
            .map_err(|e| format!("reading the CPU mask refused ({e})"))?;
        hold_to(cpus)?;
        Ok(Self { previous })
    }
}

impl Drop for PinnedThread {
    fn drop(&mut self) {
        // Widening a mask back to what it was cannot be refused by a kernel that narrowed it.
        let _ = nix::sched::sched_setaffinity(nix::unistd::Pid::from_raw(0), &self.previous);
    }
}

/// Worker `w`'s share of the allowed CPUs when `of` workers each start lockstep pipelines:
/// consecutive CPUs, as many as divide evenly (at least one; workers wrap round when there are
/// more of them than CPUs). Every pipeline then places itself within its own share instead of
/// all of them over the same first CPUs.
pub fn cpu_share(w: usize, of: usize) -> Vec<usize> {
    let cpus = allowed_cpus();
    if cpus.is_empty() || of <= 1 {
        return cpus;
    }
    let per = (cpus.len() / of).max(1);
    let start = (w * per) % cpus.len();
    cpus[start..(start + per).min(cpus.len())].to_vec()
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
    if let Some(w) = req.cpu.and_then(pin) {
        warnings.push(format!("--rt: {w}"));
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
    fn lockstep_spreads_a_tick_over_the_allowed_cpus_and_a_pinned_thread_gets_its_mask_back() {
        // A thread of its own: the pin must not leak into the other tests.
        std::thread::spawn(|| {
            let cpus = allowed_cpus();
            let slot = |p: Placement| lockstep_cpu(p.lockstep_slot);
            let every = [
                placement::PLANT,
                placement::CONTROLLER,
                placement::FDI,
                placement::MONITOR,
            ];
            if cpus.len() < 2 {
                assert_eq!(slot(placement::PLANT), None, "one CPU: nothing to place");
                return;
            }
            // The plant's answerers never share its CPU when there is another.
            assert_ne!(slot(placement::PLANT), slot(placement::CONTROLLER));
            assert_ne!(slot(placement::CONTROLLER), slot(placement::FDI));
            for p in every {
                assert!(cpus.contains(&slot(p).unwrap()), "{p:?} outside {cpus:?}");
            }
            if cpus.len() == 2 {
                assert_eq!(slot(placement::PLANT), slot(placement::FDI));
                assert_eq!(slot(placement::CONTROLLER), slot(placement::MONITOR));
            } else if cpus.len() >= 4 {
                let mut all = every.map(|p| slot(p).unwrap());
                all.sort_unstable();
                assert!(
                    all.windows(2).all(|w| w[0] != w[1]),
                    "each its own CPU: {all:?}"
                );
            }
            {
                let _pinned = PinnedThread::new(&[cpus[1]]).expect("pinning to an allowed CPU");
                assert_eq!(allowed_cpus(), vec![cpus[1]]);
                assert_eq!(slot(placement::FDI), None, "pinned: nothing left to place");
            }
            assert_eq!(
                allowed_cpus(),
                cpus,
                "the mask comes back when the pin is dropped"
            );
            // Two campaign workers take disjoint shares; one takes everything.
            let (a, b) = (cpu_share(0, 2), cpu_share(1, 2));
            assert!(!a.is_empty() && !b.is_empty() && a.iter().all(|c| !b.contains(c)));
            assert_eq!(a.len() + b.len(), cpus.len() - cpus.len() % 2);
            assert_eq!(cpu_share(0, 1), cpus);
            assert_eq!(
                cpu_share(cpus.len(), cpus.len()),
                vec![cpus[0]],
                "workers wrap"
            );
        })
        .join()
        .unwrap();
    }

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
