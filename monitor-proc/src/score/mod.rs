//! Scoring against the truth (docs/ARCHITECTURE.md §6), as the run goes and in bounded memory:
//! a 24-hour run is scored as a 1-minute one is.
//!
//! - detection time: first tick whose fault mask names the faulty motor − onset tick (for ramp
//!   and staged faults the onset is the first tick the injected W is below 1); in a
//!   multi-process run also on the wall clock, from the onset sample's publication to the
//!   declaring health sample's, and to the first command that used it;
//! - isolation: the motor of the FDI's first declaration at or after the onset;
//! - a false alarm is a flag episode (rising edge of a mask bit) on a motor that is healthy at
//!   that tick;
//! - magnitude error, in percentage points of γ: |γ̂ − γ| averaged over the last 2 s before the
//!   next change of the fault (or the end); for a ramp, the maximum after detection + 1 s; for a
//!   staged fault, the worst of its stages;
//! - tracking: RMS and maximum of |position − reference| from take-off to the end; mission
//!   completed = back within 0.5 m of the start point by the end (and the vehicle never crashed);
//!   landed = took off and on the ground at the end, never crashed (what a total rotor loss
//!   should end in: the relaxed-hover law lands).
//!
//! Each tick becomes one compact record (f32, ~230 bytes): scored at once ([`fault`]), written to
//! `timeseries.csv` when asked, and kept — decimated once the run is long — for the plots of
//! `report.html` ([`store`]).

pub mod fault;
pub mod store;

use crate::report::{DeclarationReport, Report, RunFacts, Tracking};
use fault::FaultScore;
use shared_types::{
    CommandSample, FaultKinds, FlightMode, HealthSample, MotorSet, Scenario, TICK_S, TruthSample,
};
use store::{PLOT_RECORDS, PlotStore, Timeseries};

/// Declarations kept for report.json at most (a run that makes more is broken anyway; the count
/// goes on).
pub const MAX_DECLARATIONS: usize = 10_000;

pub use shared_types::bits::{DeclarationEvent, verdict_changes};

/// One declaration or classification of the FDI.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Declaration {
    /// Tick.
    pub tick: u64,
    /// Motor, 0-based.
    pub motor: usize,
    /// Declared or classified.
    pub event: DeclarationEvent,
    /// The kind the FDI gave it then.
    pub kind: shared_types::FaultKind,
    /// The motor was faulty at that tick (truth).
    pub faulty: bool,
}

/// `TickRecord::phase` of a tick without a health sample (FDI not running).
pub const NO_HEALTH: u8 = 255;

/// One tick as the scorer keeps it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickRecord {
    /// Tick.
    pub tick: u64,
    /// Flight mode.
    pub mode: u8,
    /// True position, m.
    pub pos: [f32; 3],
    /// Reference, m.
    pub pos_ref: [f32; 3],
    /// True attitude roll, pitch, yaw, rad.
    pub att: [f32; 3],
    /// Inner-loop attitude reference, rad.
    pub att_ref: [f32; 3],
    /// Motors declared faulty.
    pub mask: MotorSet,
    /// FDI phase (HealthSample.phase; 255 without a health sample).
    pub phase: u8,
    /// Fault kinds of the health sample.
    pub kinds: FaultKinds,
    /// Motor of the FDI's most recent declaration (HealthSample.isolated_motor, 1–4; 0 none).
    pub isolated: u8,
    /// Thau attitude residuals, rad.
    pub residual: [f32; 3],
    /// Their adaptive thresholds, rad.
    pub threshold: [f32; 3],
    /// Thau rate residuals, rad/s.
    pub residual_rate: [f32; 3],
    /// Their adaptive thresholds, rad/s.
    pub threshold_rate: [f32; 3],
    /// Estimated W per motor.
    pub w_est: [f32; 4],
    /// γ̂ per motor.
    pub gamma_est: [f32; 4],
    /// True W per motor.
    pub w_true: [f32; 4],
    /// Actual motor speeds, RPM.
    pub rpm: [f32; 4],
    /// Throttle commands, 0–100.
    pub throttle: [u8; 4],
    /// Crash flag.
    pub crashed: bool,
    /// When the samples of this tick were published (0 in-process).
    pub stamps: Stamps,
    /// Tick of the health sample the command used (`CommandSample::health_tick`).
    pub cmd_health_tick: u64,
}

/// Publication stamps of one tick's samples, CLOCK_MONOTONIC ns (0 in-process).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stamps {
    /// Sensor sample.
    pub sensor: u64,
    /// Health sample.
    pub health: u64,
    /// Command.
    pub command: u64,
}

/// Running sums of the tracking block.
#[derive(Debug, Clone, Copy, Default)]
struct TrackingSums {
    n: u64,
    sum_sq: f64,
    max: f64,
    crashed: bool,
    start_point: Option<[f64; 3]>,
    last_pos: Option<[f32; 3]>,
    liftoff_tick: Option<u64>,
}

impl TrackingSums {
    fn record(&mut self, r: &TickRecord) {
        self.crashed |= r.crashed;
        self.last_pos = Some(r.pos);
        if self.liftoff_tick.is_none() && -f64::from(r.pos[2]) > fault::AIRBORNE_ALTITUDE_M {
            self.liftoff_tick = Some(r.tick);
        }
        if r.mode == FlightMode::Disarmed as u8 {
            return;
        }
        let d: f64 = (0..3)
            .map(|i| (f64::from(r.pos[i]) - f64::from(r.pos_ref[i])).powi(2))
            .sum();
        let err = d.sqrt();
        self.n += 1;
        self.sum_sq += err.powi(2);
        self.max = self.max.max(err);
    }

    fn block(&self) -> Tracking {
        let return_error = match (self.start_point, self.last_pos) {
            (Some(sp), Some(last)) => (0..3)
                .map(|i| (f64::from(last[i]) - sp[i]).powi(2))
                .sum::<f64>()
                .sqrt(),
            _ => f64::INFINITY,
        };
        Tracking {
            pos_rms_m: (self.sum_sq / self.n.max(1) as f64).sqrt(),
            pos_max_err_m: self.max,
            mission_completed: !self.crashed && return_error <= 0.5,
            return_error_m: if return_error.is_finite() {
                return_error
            } else {
                -1.0
            },
            crashed: self.crashed,
            liftoff_s: self.liftoff_tick.map(|t| t as f64 * TICK_S),
            landed: !self.crashed
                && self.start_point.is_some()
                && self.last_pos.is_some_and(|p| p[2] > -0.1),
        }
    }
}

/// Scores a run tick by tick.
pub struct Scorer {
    altitude_m: f64,
    /// Tick from which each motor is stuck (a stuck motor keeps W = 1 but is faulty).
    stuck_from: [u64; 4],
    tracking: TrackingSums,
    false_alarms: u32,
    prev: Option<TickRecord>,
    declarations: Vec<Declaration>,
    declarations_seen: u64,
    faults: Vec<FaultScore>,
    plot: PlotStore,
    timeseries: Option<Timeseries>,
    records_seen: u64,
}

impl std::fmt::Debug for Scorer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Scorer")
            .field("records_seen", &self.records_seen)
            .field("false_alarms", &self.false_alarms)
            .finish_non_exhaustive()
    }
}

impl Scorer {
    /// A scorer for `scenario` (everything it keeps is allocated here).
    pub fn new(scenario: &Scenario) -> Self {
        let mut stuck_from = [u64::MAX; 4];
        for f in scenario.faults.iter().filter(|f| f.is_stuck()) {
            let m = f.motor_index();
            stuck_from[m] = stuck_from[m].min((f.start_s / TICK_S).round() as u64);
        }
        Self {
            altitude_m: scenario.mission.altitude_m,
            stuck_from,
            tracking: TrackingSums::default(),
            false_alarms: 0,
            prev: None,
            declarations: Vec::with_capacity(64),
            declarations_seen: 0,
            faults: scenario
                .faults
                .iter()
                .map(|f| FaultScore::new(f, scenario.duration_s))
                .collect(),
            plot: PlotStore::new(PLOT_RECORDS.min(scenario.ticks() as usize + 1)),
            timeseries: None,
            records_seen: 0,
        }
    }

    /// Also write every record to `path` as `timeseries.csv`.
    pub fn with_timeseries(mut self, path: &std::path::Path) -> std::io::Result<Self> {
        self.timeseries = Some(Timeseries::create(path)?);
        Ok(self)
    }

    /// Record tick k: the truth at t_k, the command answering Sensor_k and the health answering
    /// it (and when the samples were published, in a multi-process run).
    pub fn record(
        &mut self,
        truth: &TruthSample,
        cmd: &CommandSample,
        health: Option<&HealthSample>,
    ) {
        self.record_stamped(truth, cmd, health, Stamps::default());
    }

    /// [`Scorer::record`] with the publication stamps.
    pub fn record_stamped(
        &mut self,
        truth: &TruthSample,
        cmd: &CommandSample,
        health: Option<&HealthSample>,
        stamps: Stamps,
    ) {
        let r = Self::to_record(truth, cmd, health, stamps);
        if self.tracking.start_point.is_none() && r.mode == FlightMode::Takeoff as u8 {
            let p = truth.pos_ned_m;
            self.tracking.start_point = Some([p[0], p[1], -self.altitude_m]);
        }
        self.tracking.record(&r);
        let (events, n) = self.events_at(&r);
        self.false_alarms += events[..n]
            .iter()
            .filter(|d| d.event == DeclarationEvent::Declared && !d.faulty)
            .count() as u32;
        for d in &events[..n] {
            self.declarations_seen += 1;
            if self.declarations.len() < MAX_DECLARATIONS {
                self.declarations.push(*d);
            }
        }
        for f in &mut self.faults {
            f.record(&r, &events[..n]);
        }
        if let Some(t) = self.timeseries.as_mut() {
            t.push(&r);
        }
        self.plot.push(r);
        self.prev = Some(r);
        self.records_seen += 1;
    }

    /// The declarations the FDI made at `r` ([`verdict_changes`] since the previous record), at
    /// most one per motor.
    fn events_at(&self, r: &TickRecord) -> ([Declaration; 4], usize) {
        let before = self
            .prev
            .map_or((MotorSet::EMPTY, FaultKinds::default()), |p| {
                (p.mask, p.kinds)
            });
        let mut out = [Declaration {
            tick: r.tick,
            motor: 0,
            event: DeclarationEvent::Declared,
            kind: shared_types::FaultKind::Loss,
            faulty: false,
        }; 4];
        let mut n = 0;
        for (m, event, kind) in verdict_changes(before, (r.mask, r.kinds)) {
            out[n] = Declaration {
                tick: r.tick,
                motor: m,
                event,
                kind,
                faulty: self.faulty(r, m),
            };
            n += 1;
        }
        (out, n)
    }

    /// True when motor `m` is faulty at record `r` (injected W below 1, or stuck).
    fn faulty(&self, r: &TickRecord, m: usize) -> bool {
        r.w_true[m] < 1.0 || r.tick >= self.stuck_from[m]
    }

    fn to_record(
        truth: &TruthSample,
        cmd: &CommandSample,
        health: Option<&HealthSample>,
        stamps: Stamps,
    ) -> TickRecord {
        let f = |v: [f64; 3]| v.map(|x| x as f32);
        let f4 = |v: [f64; 4]| v.map(|x| x as f32);
        let h = health.copied().unwrap_or(HealthSample {
            phase: NO_HEALTH,
            ..HealthSample::zeroed()
        });
        TickRecord {
            tick: truth.tick,
            mode: cmd.mode,
            pos: f(truth.pos_ned_m),
            pos_ref: f(cmd.pos_ref_ned_m),
            att: f(shared_types::euler_from_quat(truth.quat)),
            att_ref: f(cmd.att_ref_rad),
            mask: h.declared(),
            phase: h.phase,
            kinds: h.kinds(),
            isolated: h.isolated_motor,
            residual: f(h.residual_rad),
            threshold: f(h.threshold_rad),
            residual_rate: f(h.residual_radps),
            threshold_rate: f(h.threshold_radps),
            w_est: f4(h.health_w),
            gamma_est: f4(h.gamma),
            w_true: f4(truth.health_w),
            rpm: f4(truth.rpm),
            throttle: cmd.throttle,
            crashed: truth.crashed != 0,
            stamps,
            cmd_health_tick: cmd.health_tick,
        }
    }

    /// The records kept for plots (every tick of a short run, evenly decimated for a long one).
    pub fn records(&self) -> &[TickRecord] {
        self.plot.records()
    }

    /// The newest record.
    pub fn last(&self) -> Option<&TickRecord> {
        self.prev.as_ref()
    }

    /// Records scored.
    pub fn records_seen(&self) -> u64 {
        self.records_seen
    }

    /// Tracking block.
    pub fn tracking(&self) -> Tracking {
        self.tracking.block()
    }

    /// Number of false-alarm episodes.
    pub fn false_alarms(&self) -> u32 {
        self.false_alarms
    }

    /// The declarations and classifications kept (at most [`MAX_DECLARATIONS`]).
    pub fn declarations(&self) -> &[Declaration] {
        &self.declarations
    }

    /// Per-fault scores, one per `[[fault]]` of the scenario (in file order).
    pub fn faults(&self) -> Vec<crate::report::FaultReport> {
        let end = self.prev.map_or(0, |r| r.tick);
        self.faults
            .iter()
            .map(|f| f.report(end, self.tracking.liftoff_tick))
            .collect()
    }

    /// Flush timeseries.csv; the write error met, if any.
    pub fn finish(&mut self) -> Option<String> {
        self.timeseries.as_mut().and_then(Timeseries::finish)
    }

    /// report.json for `scenario`: the scores of the flight and how it ran.
    pub fn report(&mut self, scenario: &Scenario, mut facts: RunFacts) -> Report {
        if let Some(e) = self.finish() {
            facts.notes.push(e);
        }
        if self.declarations_seen > self.declarations.len() as u64 {
            facts.notes.push(format!(
                "{} declarations; report.json lists the first {}",
                self.declarations_seen,
                self.declarations.len()
            ));
        }
        Report {
            scenario: scenario.name.clone(),
            mode: facts.mode,
            seed: scenario.seed,
            duration_s: scenario.duration_s,
            faults: self.faults(),
            declarations: self
                .declarations
                .iter()
                .map(|d| DeclarationReport {
                    t_s: d.tick as f64 * TICK_S,
                    motor: d.motor as u8 + 1,
                    event: d.event.name().into(),
                    kind: d.kind.name().into(),
                    faulty: d.faulty,
                })
                .collect(),
            false_alarms: self.false_alarms,
            tracking: self.tracking(),
            latency_ns: facts.latency,
            deadline_misses: facts.deadline_misses,
            samples: facts.samples,
            memory: facts.memory,
            complete: facts.complete,
            notes: facts.notes,
            processes: facts.processes,
        }
    }
}
