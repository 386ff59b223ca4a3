//! One injected fault's score, kept as the run goes (docs/ARCHITECTURE.md §6): its onset, its
//! detection, the FDI's first declaration after it, its kind, its magnitude error and — in a
//! multi-process run — how long the detection took on the wall clock. Nothing grows with the
//! length of the run.

use super::{Declaration, DeclarationEvent, TickRecord};
use crate::report::FaultReport;
use shared_types::{FaultKind, FaultProfile, FaultSpec, TICK_S};

/// The magnitude is judged over this many ticks before each change of the fault (2 s).
pub const JUDGED_TICKS: u64 = 2000;
/// The vehicle is airborne from the first tick its true altitude exceeds this, m: a fault that
/// begins on the ground is timed from there too ([`FaultReport::detection_airborne_s`]).
pub const AIRBORNE_ALTITUDE_M: f64 = 0.05;
/// A ramp is judged from this many ticks after its detection (1 s).
pub const RAMP_GRACE_TICKS: u64 = 1000;

fn tick_of(t: f64) -> u64 {
    (t / TICK_S).round() as u64
}

/// A fixed ring of the last [`JUDGED_TICKS`] values with their ticks.
#[derive(Debug, Clone)]
struct Tail {
    v: Box<[(u64, f64)]>,
    head: usize,
    len: usize,
}

impl Tail {
    fn new() -> Self {
        Self {
            v: vec![(0, 0.0); JUDGED_TICKS as usize].into_boxed_slice(),
            head: 0,
            len: 0,
        }
    }
    fn push(&mut self, tick: u64, x: f64) {
        self.v[self.head] = (tick, x);
        self.head = (self.head + 1) % self.v.len();
        self.len = (self.len + 1).min(self.v.len());
    }
    /// Newest first.
    fn iter(&self) -> impl Iterator<Item = &(u64, f64)> {
        let n = self.v.len();
        (0..self.len).map(move |i| &self.v[(self.head + n - 1 - i) % n])
    }
    /// Oldest first.
    fn iter_oldest(&self) -> impl Iterator<Item = &(u64, f64)> {
        let n = self.v.len();
        (0..self.len).map(move |i| &self.v[(self.head + n - self.len + i) % n])
    }
}

/// Mean of |γ̂ − γ| over the judged window before a known change of the fault.
#[derive(Debug, Clone, Copy)]
struct Segment {
    end: u64,
    sum: f64,
    n: u64,
}

/// The running score of one `[[fault]]`.
#[derive(Debug, Clone)]
pub struct FaultScore {
    spec: FaultSpec,
    m: usize,
    start_tick: u64,
    onset: Option<(u64, u64)>,
    det: Option<(u64, u64)>,
    first_declaration: Option<usize>,
    reacted_stamp: Option<u64>,
    last_kind: Option<FaultKind>,
    classified_at: Option<u64>,
    segments: Vec<Segment>,
    errors: Tail,
    estimates: Tail,
    ramp_max: Option<f64>,
    magnitude_true: f64,
}

impl FaultScore {
    /// The score of `spec` in a run of `duration_s`.
    pub fn new(spec: &FaultSpec, duration_s: f64) -> Self {
        let segments = spec
            .change_times(duration_s)
            .into_iter()
            .skip(1)
            .map(|t| Segment {
                end: tick_of(t),
                sum: 0.0,
                n: 0,
            })
            .collect();
        Self {
            spec: spec.clone(),
            m: spec.motor_index(),
            start_tick: tick_of(spec.start_s),
            onset: None,
            det: None,
            first_declaration: None,
            reacted_stamp: None,
            last_kind: None,
            classified_at: None,
            segments,
            errors: Tail::new(),
            estimates: Tail::new(),
            ramp_max: None,
            magnitude_true: 1.0 - spec.effectiveness_at(duration_s),
        }
    }

    /// Follow one record, with the declarations the FDI made at it.
    pub fn record(&mut self, r: &TickRecord, declared: &[Declaration]) {
        let m = self.m;
        self.estimates.push(r.tick, f64::from(r.gamma_est[m]));
        if r.mask.contains(m) {
            self.last_kind = Some(r.kinds.get(m));
        }
        if self.onset.is_none()
            && r.tick >= self.start_tick
            && (r.w_true[m] < 1.0 || self.spec.is_stuck())
        {
            self.onset = Some((r.tick, r.stamps.sensor));
        }
        let Some((onset, _)) = self.onset else {
            return;
        };
        if self.det.is_none() && r.mask.contains(m) {
            self.det = Some((r.tick, r.stamps.health));
        }
        if self.first_declaration.is_none()
            && let Some(d) = declared
                .iter()
                .find(|d| d.event == DeclarationEvent::Declared && (d.motor == m || !d.faulty))
        {
            self.first_declaration = Some(d.motor);
        }
        if self.classified_at.is_none()
            && r.mask.contains(m)
            && r.kinds.get(m) == self.spec.profile.expected_kind()
        {
            self.classified_at = Some(r.tick - onset);
        }
        if let Some((det, _)) = self.det {
            if self.reacted_stamp.is_none()
                && r.cmd_health_tick != u64::MAX
                && r.cmd_health_tick >= det
            {
                self.reacted_stamp = Some(r.stamps.command);
            }
            self.judge_magnitude(r, det);
        }
    }

    fn judge_magnitude(&mut self, r: &TickRecord, det: u64) {
        let m = self.m;
        let err = (f64::from(r.gamma_est[m]) - (1.0 - f64::from(r.w_true[m]))).abs() * 100.0;
        if matches!(self.spec.profile, FaultProfile::Ramp { .. }) {
            if r.tick >= det + RAMP_GRACE_TICKS {
                self.ramp_max = Some(self.ramp_max.map_or(err, |a| a.max(err)));
            }
            return;
        }
        for s in &mut self.segments {
            if r.tick < s.end && r.tick + JUDGED_TICKS >= s.end {
                s.sum += err;
                s.n += 1;
            }
        }
        self.errors.push(r.tick, err);
    }

    /// The report at the end of a run whose last record was `end_tick`, the vehicle airborne
    /// from `liftoff_tick` ([`AIRBORNE_ALTITUDE_M`]).
    pub fn report(&self, end_tick: u64, liftoff_tick: Option<u64>) -> FaultReport {
        let onset = self.onset.map_or(self.start_tick, |o| o.0);
        let det = self.det.map(|d| d.0);
        let f = &self.spec;
        let isolated_motor = match (self.first_declaration, det) {
            (Some(d), _) => d as u8 + 1,
            // Declared before the onset and still declared: named from the onset.
            (None, Some(_)) => f.motor,
            (None, None) => 0,
        };
        let n = self.estimates.len.max(1) as f64;
        let est_end = det.map(|_| self.estimates.iter().map(|x| x.1).sum::<f64>() / n);
        let wall = |stamp: Option<u64>| match (self.onset, stamp) {
            (Some((_, s0)), Some(s1)) if s0 != 0 && s1 != 0 => {
                Some(s1.saturating_sub(s0) as f64 * 1e-9)
            }
            _ => None,
        };
        FaultReport {
            motor: f.motor,
            kind: f.kind_name().to_string(),
            onset_s: onset as f64 * TICK_S,
            detected: det.is_some(),
            detection_time_s: det.map(|d| (d - onset) as f64 * TICK_S),
            detection_airborne_s: det.map(|d| {
                let from = onset.max(liftoff_tick.unwrap_or(onset));
                (d as f64 - from as f64) * TICK_S
            }),
            detection_wall_s: wall(self.det.map(|d| d.1)),
            reaction_wall_s: wall(self.reacted_stamp),
            isolated_motor,
            isolation_correct: det.is_some() && isolated_motor == f.motor,
            magnitude_true: self.magnitude_true,
            magnitude_est: est_end,
            magnitude_error_pp: det
                .and(self.magnitude_error(end_tick))
                .filter(|_| !f.is_stuck()),
            kind_expected: f.profile.expected_kind().name().to_string(),
            kind_classified: det.and(self.last_kind).map(|k| k.name().to_string()),
            classification_time_s: self.classified_at.map(|t| t as f64 * TICK_S),
        }
    }

    /// |γ̂ − γ| in pp: the worst mean over the judged windows before each change and the end;
    /// for a ramp, the largest after its grace.
    fn magnitude_error(&self, end_tick: u64) -> Option<f64> {
        if matches!(self.spec.profile, FaultProfile::Ramp { .. }) {
            return self.ramp_max;
        }
        let end = end_tick + 1;
        let mut worst: Option<f64> = None;
        let mut take = |mean: f64| worst = Some(worst.map_or(mean, |w: f64| w.max(mean)));
        for s in self.segments.iter().filter(|s| s.n > 0) {
            take(s.sum / s.n as f64);
        }
        let (sum, n) = self
            .errors
            .iter_oldest()
            .filter(|(t, _)| *t + JUDGED_TICKS >= end)
            .fold((0.0, 0u64), |(s, n), (_, e)| (s + e, n + 1));
        if n > 0 {
            take(sum / n as f64);
        }
        worst
    }
}
