//! report.json (docs/ARCHITECTURE.md §6): the keys scripts read.

use serde::{Deserialize, Serialize};

/// One injected fault's scores.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultReport {
    /// Motor 1–4.
    pub motor: u8,
    /// Fault kind as in the scenario.
    pub kind: String,
    /// Onset, s (first tick the injected W is below 1).
    pub onset_s: f64,
    /// Flagged on the right motor at or after onset.
    pub detected: bool,
    /// Detection time, s (in ticks of the simulated clock).
    pub detection_time_s: Option<f64>,
    /// Detection time from the later of the onset and the lift-off (true altitude above 5 cm),
    /// s: the same as `detection_time_s` for a fault in flight; for a motor already weak on the
    /// ground, how long after the vehicle left it (nothing of one motor shows while the ground
    /// carries the vehicle). Negative if declared before lift-off.
    #[serde(default)]
    pub detection_airborne_s: Option<f64>,
    /// Multi-process runs: from the publication of the onset's sensor sample to the publication
    /// of the health sample that declared the fault, s of wall clock (a stalled FDI shows here).
    #[serde(default)]
    pub detection_wall_s: Option<f64>,
    /// Multi-process runs: from the onset's sensor sample to the first command that used the
    /// declaration, s of wall clock.
    #[serde(default)]
    pub reaction_wall_s: Option<f64>,
    /// Motor the flag named (0 none).
    pub isolated_motor: u8,
    /// The flag named the faulty motor.
    pub isolation_correct: bool,
    /// True γ at the end of the run.
    pub magnitude_true: f64,
    /// Estimated γ̂, mean of the last 2 s.
    pub magnitude_est: Option<f64>,
    /// Magnitude error, percentage points (see `score`; none for a stuck motor, whose loss
    /// depends on the command).
    pub magnitude_error_pp: Option<f64>,
    /// Kind the scenario injected, as the FDI names kinds: loss | total | stuck | intermittent.
    pub kind_expected: String,
    /// Kind the FDI gave the motor at the end of the run (none if never declared).
    pub kind_classified: Option<String>,
    /// When the FDI first gave the expected kind, s after onset.
    pub classification_time_s: Option<f64>,
}

/// One declaration or change of kind by the FDI (report.json `declarations`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DeclarationReport {
    /// When, s.
    pub t_s: f64,
    /// Motor 1–4.
    pub motor: u8,
    /// `declared` (the motor was declared faulty) or `classified` (its kind changed).
    pub event: String,
    /// The kind the FDI gave it: loss | total | stuck | intermittent.
    pub kind: String,
    /// The motor was faulty at that moment (false: a false alarm, or a wrong kind on a
    /// healthy motor).
    pub faulty: bool,
}

/// Tracking block.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tracking {
    /// RMS of |position − reference| in flight, m.
    pub pos_rms_m: f64,
    /// Maximum of |position − reference| in flight, m.
    pub pos_max_err_m: f64,
    /// Back within 0.5 m of the start point by the end, no crash.
    pub mission_completed: bool,
    /// Distance to the start point at the end, m (−1 if never took off).
    pub return_error_m: f64,
    /// Hit the ground hard or turned over.
    pub crashed: bool,
    /// When the vehicle left the ground (first tick its true altitude exceeded 5 cm), s.
    #[serde(default)]
    pub liftoff_s: Option<f64>,
    /// Took off and ended on the ground in one piece (an emergency landing after a rotor was
    /// lost, or a mission flown to the ground).
    pub landed: bool,
}

impl Tracking {
    /// How the flight ended, in one word: `completed`, `landed`, `crashed` or `not completed`.
    pub fn outcome(&self) -> &'static str {
        if self.crashed {
            "crashed"
        } else if self.mission_completed {
            "completed"
        } else if self.landed {
            "landed"
        } else {
            "not completed"
        }
    }
}

/// Percentiles of one latency histogram, ns.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LatencySummary {
    /// Samples.
    pub count: u64,
    /// Median.
    pub p50: u64,
    /// 99th percentile.
    pub p99: u64,
    /// 99.9th percentile.
    pub p999: u64,
    /// Maximum.
    pub max: u64,
}

/// Latency block.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Latency {
    /// Health_k published − Sensor_k stamped.
    pub detection_loop: LatencySummary,
    /// Command_k received by the plant − Sensor_k stamped.
    pub control_loop: LatencySummary,
    /// Health_k received by the monitor − Sensor_k stamped.
    pub end_to_end: LatencySummary,
}

/// Sample accounting.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Samples {
    /// Sensor samples the plant published.
    pub sensor_sent: u64,
    /// Health samples the monitor received.
    pub health_received: u64,
    /// Samples missing from a stream (sequence gaps).
    pub lost: u64,
    /// Samples refused by a validator (the flight processes' running counts).
    pub rejected: u64,
    /// Samples the monitor itself refused, by stream and reason.
    #[serde(default)]
    pub refused_by_monitor: std::collections::BTreeMap<String, shared_types::sequence::Rejections>,
}

/// The monitor's memory.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Memory {
    /// Peak resident set of the monitor (VmHWM), kB.
    pub monitor_peak_rss_kb: u64,
    /// Resident set at the end, kB.
    pub monitor_rss_end_kb: u64,
}

impl Memory {
    /// This process's, now.
    pub fn now() -> Self {
        let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
        let field = |name: &str| {
            status
                .lines()
                .find(|l| l.starts_with(name))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|v| v.parse().ok())
                .unwrap_or(0)
        };
        Self {
            monitor_peak_rss_kb: field("VmHWM:"),
            monitor_rss_end_kb: field("VmRSS:"),
        }
    }
}

/// One launched process.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ProcessReport {
    /// Binary name.
    pub name: String,
    /// PID.
    pub pid: u32,
    /// How it ended ("exit code 0", "killed by signal 9", "running" if the monitor gave up).
    pub exit: String,
    /// When it ended, s of simulated time (as far as the monitor had seen).
    pub ended_at_s: Option<f64>,
    /// Resident memory soon after start, kB.
    pub rss_start_kb: u64,
    /// Resident memory just before the end, kB.
    pub rss_end_kb: u64,
    /// What the process counted about its inputs (refused samples by stream and reason, gaps,
    /// stalls), if it wrote it.
    #[serde(default)]
    pub stats: Option<shared_types::feed::ProcessStats>,
}

/// The whole report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// Scenario name.
    pub scenario: String,
    /// realtime | lockstep | inprocess.
    pub mode: String,
    /// Seed.
    pub seed: u64,
    /// Simulated duration, s.
    pub duration_s: f64,
    /// One entry per injected fault.
    pub faults: Vec<FaultReport>,
    /// Every declaration and change of kind, in order.
    #[serde(default)]
    pub declarations: Vec<DeclarationReport>,
    /// Flag episodes on healthy motors.
    pub false_alarms: u32,
    /// Tracking.
    pub tracking: Tracking,
    /// Latency (empty in-process).
    pub latency_ns: Latency,
    /// Commands or health samples late for their tick.
    pub deadline_misses: u64,
    /// Sample accounting.
    pub samples: Samples,
    /// The monitor's memory.
    #[serde(default)]
    pub memory: Memory,
    /// False when the run was stopped early (Ctrl-C, a process died).
    pub complete: bool,
    /// What went wrong, if anything.
    pub notes: Vec<String>,
    /// The processes of a multi-process run (empty in-process).
    pub processes: Vec<ProcessReport>,
}

/// How a run ran, beside what the scorer saw of the flight: the part of report.json that the
/// runner (in-process or the multi-process pipeline) knows.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunFacts {
    /// realtime | lockstep | inprocess.
    pub mode: String,
    /// Latency block (empty in-process).
    pub latency: Latency,
    /// Commands or health samples late for their tick.
    pub deadline_misses: u64,
    /// Sample accounting.
    pub samples: Samples,
    /// The monitor's memory.
    pub memory: Memory,
    /// The flight ran to its end.
    pub complete: bool,
    /// What went wrong, if anything.
    pub notes: Vec<String>,
    /// The processes (empty in-process).
    pub processes: Vec<ProcessReport>,
}
