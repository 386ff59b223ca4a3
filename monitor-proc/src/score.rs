//! Scoring against the truth (docs/ARCHITECTURE.md §6).
//!
//! - detection time: first tick whose fault mask names the faulty motor − onset tick (for ramp
//!   and staged faults the onset is the first tick the injected W is below 1);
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
//! The scorer keeps one compact record per tick (f32, ~200 bytes), preallocated for the whole
//! run; the same records are the run's `timeseries.csv` and the plots of `report.html`.

use crate::report::{FaultReport, Report, RunFacts, Tracking};
use shared_types::{
    CommandSample, FaultKinds, FaultProfile, FlightMode, HealthSample, MotorSet, Scenario, TICK_S,
    TruthSample,
};

/// What an entry of [`Scorer::declarations`] records.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DeclarationEvent {
    /// The motor was declared faulty.
    Declared,
    /// A declared motor's kind changed.
    Classified,
}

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
}

/// Collects the run and computes the scores at the end.
#[derive(Debug, Clone)]
pub struct Scorer {
    records: Vec<TickRecord>,
    start_point: Option<[f64; 3]>,
    altitude_m: f64,
    /// Tick from which each motor is stuck (a stuck motor keeps W = 1 but is faulty).
    stuck_from: [u64; 4],
}

impl Scorer {
    /// Preallocate for `scenario`'s duration.
    pub fn new(scenario: &Scenario) -> Self {
        let mut stuck_from = [u64::MAX; 4];
        for f in scenario.faults.iter().filter(|f| f.is_stuck()) {
            let m = f.motor_index();
            stuck_from[m] = stuck_from[m].min((f.start_s / TICK_S).round() as u64);
        }
        Self {
            records: Vec::with_capacity(scenario.ticks() as usize + 1),
            start_point: None,
            altitude_m: scenario.mission.altitude_m,
            stuck_from,
        }
    }

    /// Record tick k: the truth at t_k, the command answering Sensor_k and the health answering it.
    pub fn record(
        &mut self,
        truth: &TruthSample,
        cmd: &CommandSample,
        health: Option<&HealthSample>,
    ) {
        let mode = cmd.mode;
        if self.start_point.is_none() && mode == FlightMode::Takeoff as u8 {
            let p = truth.pos_ned_m;
            self.start_point = Some([p[0], p[1], -self.altitude_m]);
        }
        let f = |v: [f64; 3]| v.map(|x| x as f32);
        let f4 = |v: [f64; 4]| v.map(|x| x as f32);
        if self.records.len() == self.records.capacity() {
            return; // never grow on the per-tick path
        }
        let h = health.copied().unwrap_or(HealthSample {
            phase: NO_HEALTH,
            ..HealthSample::zeroed()
        });
        self.records.push(TickRecord {
            tick: truth.tick,
            mode,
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
        });
    }

    /// All records.
    pub fn records(&self) -> &[TickRecord] {
        &self.records
    }

    /// report.json for `scenario`: the scores of the flight and how it ran.
    pub fn report(&self, scenario: &Scenario, facts: RunFacts) -> Report {
        Report {
            scenario: scenario.name.clone(),
            mode: facts.mode,
            seed: scenario.seed,
            duration_s: scenario.duration_s,
            faults: self.faults(scenario),
            declarations: self
                .declarations()
                .iter()
                .map(|d| crate::report::DeclarationReport {
                    t_s: d.tick as f64 * TICK_S,
                    motor: d.motor as u8 + 1,
                    event: match d.event {
                        DeclarationEvent::Declared => "declared",
                        DeclarationEvent::Classified => "classified",
                    }
                    .into(),
                    kind: d.kind.name().into(),
                    faulty: d.faulty,
                })
                .collect(),
            false_alarms: self.false_alarms(),
            tracking: self.tracking(),
            latency_ns: facts.latency,
            deadline_misses: facts.deadline_misses,
            samples: facts.samples,
            complete: facts.complete,
            notes: facts.notes,
            processes: facts.processes,
        }
    }

    /// Tracking block.
    pub fn tracking(&self) -> Tracking {
        let flying: Vec<&TickRecord> = self
            .records
            .iter()
            .filter(|r| r.mode != FlightMode::Disarmed as u8)
            .collect();
        let err = |r: &TickRecord| {
            let d: f64 = (0..3)
                .map(|i| (f64::from(r.pos[i]) - f64::from(r.pos_ref[i])).powi(2))
                .sum();
            d.sqrt()
        };
        let n = flying.len().max(1) as f64;
        let rms = (flying.iter().map(|r| err(r).powi(2)).sum::<f64>() / n).sqrt();
        let max = flying.iter().map(|r| err(r)).fold(0.0, f64::max);
        let crashed = self.records.iter().any(|r| r.crashed);
        let return_error = match (self.start_point, self.records.last()) {
            (Some(sp), Some(last)) => (0..3)
                .map(|i| (f64::from(last.pos[i]) - sp[i]).powi(2))
                .sum::<f64>()
                .sqrt(),
            _ => f64::INFINITY,
        };
        Tracking {
            pos_rms_m: rms,
            pos_max_err_m: max,
            mission_completed: !crashed && return_error <= 0.5,
            return_error_m: if return_error.is_finite() {
                return_error
            } else {
                -1.0
            },
            crashed,
            landed: !crashed
                && self.start_point.is_some()
                && self.records.last().is_some_and(|r| r.pos[2] > -0.1),
        }
    }

    /// True when motor `m` is faulty at record `r` (injected W below 1, or stuck).
    fn faulty(&self, r: &TickRecord, m: usize) -> bool {
        r.w_true[m] < 1.0 || r.tick >= self.stuck_from[m]
    }

    /// Every declaration the FDI made (the rising edge of a mask bit, naming the motor its
    /// `isolated_motor` says) and every change of a declared motor's kind, in order.
    pub fn declarations(&self) -> Vec<Declaration> {
        let mut out = Vec::new();
        let (mut mask, mut kinds) = (MotorSet::EMPTY, FaultKinds::default());
        for r in &self.records {
            for m in r.mask.iter() {
                let event = if !mask.contains(m) {
                    Some(DeclarationEvent::Declared)
                } else if r.kinds.get(m) != kinds.get(m) {
                    Some(DeclarationEvent::Classified)
                } else {
                    None
                };
                if let Some(event) = event {
                    out.push(Declaration {
                        tick: r.tick,
                        motor: m,
                        event,
                        kind: r.kinds.get(m),
                        faulty: self.faulty(r, m),
                    });
                }
            }
            (mask, kinds) = (r.mask, r.kinds);
        }
        out
    }

    /// Number of false-alarm episodes.
    pub fn false_alarms(&self) -> u32 {
        let mut n = 0;
        let mut prev = MotorSet::EMPTY;
        for r in &self.records {
            n += r
                .mask
                .minus(prev)
                .iter()
                .filter(|&m| !self.faulty(r, m))
                .count() as u32;
            prev = r.mask;
        }
        n
    }

    /// Per-fault scores, one per `[[fault]]` of the scenario (in file order).
    pub fn faults(&self, scenario: &Scenario) -> Vec<FaultReport> {
        let mut out = Vec::with_capacity(scenario.faults.len());
        let tick_of = |t: f64| (t / TICK_S).round() as u64;
        let declarations = self.declarations();
        for f in &scenario.faults {
            let m = f.motor_index();
            let onset_tick = tick_of(f.start_s);
            let onset = self
                .records
                .iter()
                .find(|r| r.tick >= onset_tick && (r.w_true[m] < 1.0 || f.is_stuck()));
            let onset_tick = onset.map_or(onset_tick, |r| r.tick);
            let det = self
                .records
                .iter()
                .find(|r| r.tick >= onset_tick && r.mask.contains(m));
            // Flag raised before the onset and never lowered also "names the motor" from the onset.
            let detection_time_s = det.map(|r| (r.tick - onset_tick) as f64 * TICK_S);
            // Isolation, from what the FDI said: the motor of the first declaration at or after
            // the onset that is not another faulty motor's (those belong to their own faults). A
            // first declaration of a healthy motor is a misisolation even if this one follows.
            let first = declarations.iter().find(|d| {
                d.event == DeclarationEvent::Declared
                    && d.tick >= onset_tick
                    && (d.motor == m || !d.faulty)
            });
            let isolated_motor = match (first, det) {
                (Some(d), _) => d.motor as u8 + 1,
                // Declared before the onset and still declared: named from the onset.
                (None, Some(_)) => f.motor,
                (None, None) => 0,
            };
            let gamma_true_end = 1.0 - f.effectiveness_at(scenario.duration_s);
            let (err_pp, gamma_est_end) = self.magnitude_error(scenario, f, m, det.map(|r| r.tick));
            let err_pp = err_pp.filter(|_| !f.is_stuck());
            let expected = f.profile.expected_kind();
            let classified = det.and_then(|_| {
                self.records
                    .iter()
                    .rev()
                    .find(|r| r.mask.contains(m))
                    .map(|r| r.kinds.get(m))
            });
            let classification_time_s = self
                .records
                .iter()
                .find(|r| r.tick >= onset_tick && r.mask.contains(m) && r.kinds.get(m) == expected)
                .map(|r| (r.tick - onset_tick) as f64 * TICK_S);
            out.push(FaultReport {
                motor: f.motor,
                kind: f.kind_name().to_string(),
                onset_s: onset_tick as f64 * TICK_S,
                detected: det.is_some(),
                detection_time_s,
                isolated_motor,
                isolation_correct: det.is_some() && isolated_motor == f.motor,
                magnitude_true: gamma_true_end,
                magnitude_est: gamma_est_end,
                magnitude_error_pp: err_pp,
                kind_expected: expected.name().to_string(),
                kind_classified: classified.map(|k| k.name().to_string()),
                classification_time_s,
            });
        }
        out
    }

    fn magnitude_error(
        &self,
        scenario: &Scenario,
        f: &shared_types::FaultSpec,
        m: usize,
        det: Option<u64>,
    ) -> (Option<f64>, Option<f64>) {
        let Some(det) = det else { return (None, None) };
        let tick_of = |t: f64| (t / TICK_S).round() as u64;
        let end_tick = self.records.last().map_or(0, |r| r.tick);
        let err = |r: &TickRecord| {
            (f64::from(r.gamma_est[m]) - (1.0 - f64::from(r.w_true[m]))).abs() * 100.0
        };
        let est_end = self
            .records
            .iter()
            .rev()
            .take(2000)
            .map(|r| f64::from(r.gamma_est[m]))
            .sum::<f64>()
            / self.records.len().clamp(1, 2000) as f64;
        let pp = match f.profile {
            FaultProfile::Ramp { .. } => {
                let from = det + tick_of(1.0);
                self.records
                    .iter()
                    .filter(|r| r.tick >= from)
                    .map(err)
                    .fold(None, |a: Option<f64>, e| Some(a.map_or(e, |a| a.max(e))))
            }
            _ => {
                // Segments end at each later change of the fault, and at the end of the run.
                let mut ends: Vec<u64> = f
                    .change_times(scenario.duration_s)
                    .into_iter()
                    .skip(1)
                    .map(tick_of)
                    .collect();
                ends.push(end_tick + 1);
                let mut worst: Option<f64> = None;
                for e in ends {
                    let from = e.saturating_sub(tick_of(2.0)).max(det);
                    let seg: Vec<f64> = self
                        .records
                        .iter()
                        .filter(|r| r.tick >= from && r.tick < e)
                        .map(err)
                        .collect();
                    if !seg.is_empty() {
                        let mean = seg.iter().sum::<f64>() / seg.len() as f64;
                        worst = Some(worst.map_or(mean, |w| w.max(mean)));
                    }
                }
                worst
            }
        };
        (pp, Some(est_end))
    }
}
