//! In-process runs: the three flight libraries stepped in one thread, with exactly the tick
//! timing of docs/ARCHITECTURE.md §3 — fast and deterministic, the reference the multi-process lockstep run
//! must reproduce bit for bit.
//!
//! Per tick k: Sensor_k → Command_k (controller, with Health_{k−1}) and Health_k (FDI, with the
//! command applied over [t_{k−1}, t_k], i.e. Command_{k−1}) → the plant integrates [t_k, t_k+1]
//! with Command_k.

use crate::flightlog::{LogWriter, Row};
use crate::foxglove::{McapRecorder, TickSamples};
use crate::report::{Memory, Report, RunFacts, Samples};
use crate::score::Scorer;
use controller_proc::Controller;
use fdi_proc::Fdi;
use plant_proc::Plant;
use shared_types::samples::LAYOUT_VERSION;
use shared_types::{CommandSample, HealthSample, Scenario, SensorSample, TruthSample};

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
    /// Write run.mcap (docs/MCAP.md) here as the run goes.
    pub mcap: Option<std::path::PathBuf>,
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
            mcap: None,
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

/// One tick of an in-process run, as the files get it.
struct Tick<'a> {
    sensor: &'a SensorSample,
    /// The command the plant applied over the interval ending at `sensor`.
    applied: Option<&'a CommandSample>,
    /// The command answering `sensor`.
    command: &'a CommandSample,
    health: Option<&'a HealthSample>,
    truth: &'a TruthSample,
}

/// The files an in-process run writes as it goes (beside timeseries.csv, which the scorer
/// writes): flight.csv and run.mcap when asked. A write error stops that file and becomes a
/// note of the report.
struct Files {
    log: Option<LogWriter<std::io::BufWriter<std::fs::File>>>,
    mcap: Option<McapRecorder>,
}

impl Files {
    fn open(opts: &RunOptions, notes: &mut Vec<String>) -> Self {
        let log = opts.flight_log.as_deref().and_then(|p| {
            LogWriter::create(p)
                .map_err(|e| notes.push(format!("creating {}: {e}", p.display())))
                .ok()
        });
        let mcap = opts.mcap.as_deref().and_then(|p| {
            McapRecorder::create(p, shared_types::TICK_S)
                .map_err(|e| notes.push(format!("{e:#}")))
                .ok()
        });
        Self { log, mcap }
    }

    fn tick(&mut self, t: &Tick, scorer: &Scorer, notes: &mut Vec<String>) {
        if let Some(w) = self.log.as_mut() {
            let row = Row {
                sensor: *t.sensor,
                command: t.applied.copied(),
            };
            if let Err(e) = w.row(&row, shared_types::TICK_S) {
                notes.push(format!("writing the flight log: {e}"));
                self.log = None;
            }
        }
        if let Some(m) = self.mcap.as_mut() {
            let samples = TickSamples {
                tick: t.sensor.tick,
                sensor: Some(t.sensor),
                command: Some(t.command),
                health: t.health,
                truth: Some(t.truth),
            };
            m.scored_tick(&samples, scorer.declarations());
        }
    }

    fn finish(&mut self, notes: &mut Vec<String>) {
        if let Some(Err(e)) = self.log.as_mut().map(LogWriter::finish) {
            notes.push(format!("writing the flight log: {e}"));
        }
        if let Some(Err(e)) = self.mcap.as_mut().map(McapRecorder::finish) {
            notes.push(e);
        }
    }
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
    let mut files = Files::open(&opts, &mut notes);
    for _ in 0..ticks {
        let sensor = plant.sense();
        let truth = plant.truth();
        let cmd = ctrl.step(&sensor, prev_health.as_ref());
        let health = match opts.fdi {
            FdiMode::Real => Some(fdi.step(&sensor, prev_cmd.as_ref())),
            FdiMode::Ideal => Some(ideal_health(&truth, scenario)),
            FdiMode::Off => None,
        };
        scorer.record(&truth, &cmd, health.as_ref());
        let tick = Tick {
            sensor: &sensor,
            applied: prev_cmd.as_ref(),
            command: &cmd,
            health: health.as_ref(),
            truth: &truth,
        };
        files.tick(&tick, &scorer, &mut notes);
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
    files.finish(&mut notes);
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
