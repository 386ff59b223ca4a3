//! In-process runs: the three flight libraries stepped in one thread, with exactly the tick
//! timing of docs/ARCHITECTURE.md §3 — fast and deterministic, the reference the multi-process lockstep run
//! must reproduce bit for bit.
//!
//! Per tick k: Sensor_k → Command_k (controller, with Health_{k−1}) and Health_k (FDI, with the
//! command applied over [t_{k−1}, t_k], i.e. Command_{k−1}) → the plant integrates [t_k, t_k+1]
//! with Command_k.

use crate::flightlog::{LogWriter, Row};
use crate::report::{Memory, Report, RunFacts, Samples};
use crate::score::Scorer;
use controller_proc::Controller;
use fdi_proc::Fdi;
use plant_proc::Plant;
use shared_types::samples::LAYOUT_VERSION;
use shared_types::{CommandSample, HealthSample, Scenario, TruthSample};

/// What stands in the FDI's place.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FdiMode {
    /// The real FDI library.
    Real,
    /// An ideal FDI that knows the truth at once (γ = 1 − W the moment a fault starts): for
    /// testing the controller's fault tolerance apart from detection.
    Ideal,
    /// No FDI: no health samples (nominal allocation).
    Off,
}

/// Options of one run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// FDI stand-in.
    pub fdi: FdiMode,
    /// Use eq. 4.27 in the allocation.
    pub fault_tolerant: bool,
    /// Keep every CommandSample and HealthSample (for stream comparisons).
    pub keep_streams: bool,
    /// FDI tuning other than the default (for tuning studies).
    pub fdi_config: Option<fdi_proc::FdiConfig>,
    /// Write timeseries.csv here as the run goes.
    pub timeseries: Option<std::path::PathBuf>,
    /// Write the flight log (docs/LOG.md) here as the run goes.
    pub flight_log: Option<std::path::PathBuf>,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            fdi: FdiMode::Real,
            fault_tolerant: true,
            keep_streams: false,
            fdi_config: None,
            timeseries: None,
            flight_log: None,
        }
    }
}

/// Everything a run produced.
#[derive(Debug)]
pub struct RunOutput {
    /// report.json content.
    pub report: Report,
    /// Per-tick records.
    pub scorer: Scorer,
    /// Every command (when kept).
    pub commands: Vec<CommandSample>,
    /// Every health sample (when kept).
    pub healths: Vec<HealthSample>,
}

/// Health sample of an ideal FDI that reads the truth.
pub fn ideal_health(truth: &TruthSample, scenario: &Scenario) -> HealthSample {
    let mut h = HealthSample {
        tick: truth.tick,
        layout_version: LAYOUT_VERSION,
        ..HealthSample::zeroed()
    };
    let t = truth.tick as f64 * shared_types::TICK_S;
    for m in 0..4 {
        let stuck = scenario
            .faults
            .iter()
            .any(|f| f.motor_index() == m && f.stuck_rpm_at(t).is_some());
        if truth.health_w[m] < 1.0 || stuck {
            h.fault_mask = h.declared().with(m).bits();
            h.isolated_motor = m as u8 + 1;
            h.gamma[m] = 1.0 - truth.health_w[m];
        }
        h.health_w[m] = truth.health_w[m];
    }
    h
}

/// Fly `scenario` in one thread.
pub fn run(scenario: &Scenario, opts: RunOptions) -> RunOutput {
    let mut plant = Plant::new(scenario);
    let mut ctrl = Controller::new(scenario).with_fault_tolerance(opts.fault_tolerant);
    let mut fdi = match opts.fdi_config {
        Some(c) => Fdi::with_config(scenario, c),
        None => Fdi::new(scenario),
    };
    let mut scorer = Scorer::new(scenario);
    let mut notes = Vec::new();
    if let Some(p) = &opts.timeseries {
        match Scorer::new(scenario).with_timeseries(p) {
            Ok(s) => scorer = s,
            Err(e) => notes.push(format!("creating {}: {e}", p.display())),
        }
    }
    let ticks = scenario.ticks();
    let cap = if opts.keep_streams { ticks as usize } else { 0 };
    let (mut commands, mut healths) = (Vec::with_capacity(cap), Vec::with_capacity(cap));
    let mut prev_cmd: Option<CommandSample> = None;
    let mut prev_health: Option<HealthSample> = None;
    let mut log = opts.flight_log.as_deref().and_then(|p| {
        LogWriter::create(p)
            .map_err(|e| notes.push(format!("creating {}: {e}", p.display())))
            .ok()
    });
    for _ in 0..ticks {
        let sensor = plant.sense();
        let truth = plant.truth();
        let cmd = ctrl.step(&sensor, prev_health.as_ref());
        let health = match opts.fdi {
            FdiMode::Real => Some(fdi.step(&sensor, prev_cmd.as_ref())),
            FdiMode::Ideal => Some(ideal_health(&truth, scenario)),
            FdiMode::Off => None,
        };
        if let Some(w) = log.as_mut() {
            let row = Row {
                sensor,
                command: prev_cmd,
            };
            if let Err(e) = w.row(&row, shared_types::TICK_S) {
                notes.push(format!("writing the flight log: {e}"));
                log = None;
            }
        }
        scorer.record(&truth, &cmd, health.as_ref());
        if opts.keep_streams {
            commands.push(cmd);
            if let Some(h) = health {
                healths.push(h);
            }
        }
        plant.apply(&cmd);
        plant.step();
        prev_cmd = Some(cmd);
        prev_health = health;
    }
    if let Some(Err(e)) = log.as_mut().map(LogWriter::finish) {
        notes.push(format!("writing the flight log: {e}"));
    }
    let facts = RunFacts {
        mode: "inprocess".into(),
        samples: Samples {
            sensor_sent: ticks,
            health_received: if opts.fdi == FdiMode::Off { 0 } else { ticks },
            lost: 0,
            rejected: u64::from(fdi.rejected()),
            ..Samples::default()
        },
        memory: Memory::now(),
        complete: true,
        notes,
        ..RunFacts::default()
    };
    let report = scorer.report(scenario, facts);
    RunOutput {
        report,
        scorer,
        commands,
        healths,
    }
}
