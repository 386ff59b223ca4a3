//! Command-line flags every process shares (docs/ARCHITECTURE.md §5), and the stop flag that Ctrl-C and
//! SIGTERM set.

use crate::Scenario;
use crate::rt::{Placement, RtRequest};
use crate::transport::{Delivery, Wake};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// How the run is paced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PipelineMode {
    /// Paced by the wall clock: late samples are deadline misses, never waited for.
    Realtime,
    /// The plant waits for the controller and the FDI each tick: as fast as the pipeline allows,
    /// bit-identical to the in-process run.
    Lockstep,
}

impl PipelineMode {
    /// Publisher delivery policy for this mode.
    pub fn delivery(self) -> Delivery {
        match self {
            Self::Realtime => Delivery::Drop,
            Self::Lockstep => Delivery::Lossless,
        }
    }
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Realtime => "realtime",
            Self::Lockstep => "lockstep",
        }
    }
}

/// Flags of plant-proc, controller-proc and fdi-proc.
#[derive(Debug, Clone, clap::Args)]
pub struct ProcessArgs {
    /// Scenario file (default: the built-in default scenario).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// iceoryx2 domain: runs under different domains never see each other's samples.
    #[arg(long, default_value = crate::services::DEFAULT_DOMAIN)]
    pub domain: String,
    /// realtime or lockstep.
    #[arg(long, value_enum, default_value_t = PipelineMode::Realtime)]
    pub mode: PipelineMode,
    /// Wake-up strategy in realtime: event, spin, hybrid or hybrid:LEAD_US:WINDOW_US (default:
    /// fdi-proc hybrid, controller-proc event; docs/TUNING.md, "Transport"). Lockstep always
    /// polls, yielding the CPU.
    #[arg(long, value_parser = Wake::parse)]
    pub wake: Option<Wake>,
    /// Real-time scheduling: SCHED_FIFO, mlockall, CPU affinity (warns and goes on if refused;
    /// in lockstep memory locking and affinity only: its waits poll).
    #[arg(long)]
    pub rt: bool,
    /// CPU to pin to, with --rt or in lockstep (default: the process's own choice,
    /// `shared_types::rt::placement`).
    #[arg(long)]
    pub cpu: Option<usize>,
    /// SCHED_FIFO priority with --rt (default: the process's own choice).
    #[arg(long)]
    pub priority: Option<i32>,
    /// Folder for this process's stage histogram (.hgrm), written at exit.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Give up if the pipeline has not started within this many seconds.
    #[arg(long, default_value_t = 30.0)]
    pub startup_timeout_s: f64,
}

impl ProcessArgs {
    /// The wake-up asked for, or this process's default.
    pub fn wake_or(&self, default: Wake) -> Wake {
        self.wake.unwrap_or(default)
    }

    /// Load and validate the scenario (or the built-in default).
    pub fn load_scenario(&self) -> Result<Scenario, crate::ScenarioError> {
        match &self.scenario {
            Some(p) => Scenario::from_file(p),
            None => Ok(Scenario::builtin_default()),
        }
    }

    /// Place the process as its [`Placement`] says: with `--rt`, lock memory, pin and (in
    /// realtime) switch to SCHED_FIFO; in lockstep, pin to its slot's CPU even without `--rt`.
    /// `--cpu` and `--priority` override. Prints one warning line per refusal.
    pub fn apply_rt(&self, who: &str, place: Placement) {
        let lockstep = self.mode == PipelineMode::Lockstep;
        let cpu = self.cpu.or(if lockstep {
            crate::rt::lockstep_cpu(place.lockstep_slot)
        } else {
            place.rt_cpu
        });
        let warnings = if self.rt {
            crate::rt::apply_rt(RtRequest {
                priority: (!lockstep).then(|| self.priority.unwrap_or(place.priority)),
                cpu,
            })
        } else if lockstep {
            cpu.and_then(crate::rt::pin).into_iter().collect()
        } else {
            Vec::new()
        };
        for w in warnings {
            eprintln!("{who}: warning: {w}");
        }
    }
}

/// A flag that Ctrl-C (SIGINT) and SIGTERM set; loops poll it and end cleanly.
pub fn stop_flag() -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    // Only fails if a handler is already installed (then the existing one stays in charge).
    let _ = ctrlc::set_handler(move || f.store(true, core::sync::atomic::Ordering::SeqCst));
    flag
}

/// Make a panic on any thread end the whole process at once, after the usual message, as
/// `panic = "abort"` would: a flight process that has lost an invariant must stop, not limp on
/// with one thread gone. Every binary calls this first. The release profile itself unwinds so
/// that `cargo test --release` reuses the libraries `cargo build --release` compiled (libtest
/// needs unwinding; with `panic = "abort"` every crate was compiled twice).
pub fn abort_on_panic() {
    let report = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        report(info);
        std::process::abort();
    }));
}

#[cfg(test)]
mod tests {
    use super::abort_on_panic;
    use std::os::unix::process::ExitStatusExt;

    /// Set in the child this test starts of its own binary.
    const CHILD: &str = "QUADFDI_ABORT_ON_PANIC_CHILD";

    #[test]
    fn a_panic_on_any_thread_aborts_the_whole_process() {
        if std::env::var_os(CHILD).is_some() {
            abort_on_panic();
            let _ = std::thread::spawn(|| panic!("a worker thread panics on purpose")).join();
            // Reached only if the panic let the process go on.
            std::process::exit(0);
        }
        let out = std::process::Command::new(std::env::current_exe().expect("the test binary"))
            .args([
                "--exact",
                "cli::tests::a_panic_on_any_thread_aborts_the_whole_process",
            ])
            .args(["--nocapture", "--test-threads", "1"])
            .env(CHILD, "1")
            .output()
            .expect("the child runs");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(
            out.status.signal(),
            Some(libc::SIGABRT),
            "{:?}: {stderr}",
            out.status
        );
        assert!(
            stderr.contains("panics on purpose"),
            "the message first: {stderr}"
        );
    }
}
