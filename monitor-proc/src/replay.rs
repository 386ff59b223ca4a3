//! Replay: the FDI library (`fdi_proc::Fdi`, the code fdi-proc runs) over a recorded flight log
//! (docs/LOG.md), with the report a run writes: `report.json` (declarations with time, motor,
//! kind and size; the final W and γ̂ per motor; a summary line), `report.html` (W and γ̂ per
//! motor, residuals against thresholds), `replay.csv` (the same per sample) and `health.bin`
//! (every HealthSample in docs/LAYOUT.md's bytes, as `run --record-streams` writes it).
//!
//! A folder of logs gives one `summary.txt` / `summary.json` with a line per log, like
//! `campaign`.

use crate::artifacts::{STYLE, esc, write_json};
use crate::confusion::{Confusion, Label, read_truth};
use crate::flightlog::{self, LogVehicle, Row};
use crate::plots::{ALARM, DETECTION, MOTOR, Marker, Panel, Series, stacked};
use anyhow::{Context, Result};
use fdi_proc::rate::Rate;
use fdi_proc::{Fdi, FdiConfig};
use serde::Serialize;
use shared_types::encode::encode_all;
use shared_types::num::median;
use shared_types::vehicle::VehicleFile;
use shared_types::{FaultKind, HealthSample, MOTORS, MotorSet, VehicleParams};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The vehicle a log is replayed with and where it came from.
#[derive(Debug, Clone)]
pub struct ReplayVehicle {
    /// What the FDI believes.
    pub model: VehicleParams,
    /// Sample rate of the FDI and of the log, Hz.
    pub rate_hz: f64,
    /// Where the parameters came from (a vehicle or scenario file, or the built-in vehicle).
    pub source: String,
    /// The FDI's tuning (the vehicle file's `[fdi]` over the built-in one).
    pub cfg: FdiConfig,
}

impl ReplayVehicle {
    /// The vehicle of a vehicle file.
    /// The vehicle of the vehicle file at `path`, loaded and validated.
    pub fn load(path: &Path) -> Result<Self> {
        Ok(Self::from_file(&VehicleFile::load(path)?, path))
    }

    pub fn from_file(v: &VehicleFile, path: &Path) -> Self {
        Self {
            model: v.params(),
            rate_hz: v.rate_hz,
            source: format!("{} ({})", v.name, path.display()),
            cfg: FdiConfig::default().tuned(&v.fdi),
        }
    }

    fn log_vehicle(&self) -> LogVehicle {
        LogVehicle {
            model: self.model,
            rate_hz: self.rate_hz,
        }
    }

    fn rate(&self) -> Result<Rate> {
        Rate::checked(self.rate_hz).map_err(|e| anyhow::anyhow!("{}: {e}", self.source))
    }
}

/// One declaration found in the health stream: a motor's `fault_mask` bit rising, or its kind
/// changing while declared.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Declaration {
    /// Time of the sample, s.
    pub t_s: f64,
    /// Motor 1–4.
    pub motor: u8,
    /// Kind the FDI gives it.
    pub kind: String,
    /// γ̂ of that motor at that sample (thrust fraction lost, 0–1).
    pub gamma: f64,
}

/// The per-motor state at the log's end.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct FinalState {
    /// Declared motors (1–4).
    pub declared: Vec<u8>,
    /// γ̂ per motor.
    pub gamma: [f64; 4],
    /// Health W per motor (delivered over modelled thrust).
    pub health_w: [f64; 4],
    /// FDI phase name.
    pub phase: String,
    /// Median γ̂ of each declared motor over the samples it was declared with the vehicle armed
    /// (0 for the others): the size of the loss in flight, whatever the FDI makes of the
    /// landing at the log's end.
    pub gamma_flying: [f64; 4],
}

/// A centre-of-mass offset of at least this fraction of the arm, learned while no motor is
/// declared, says the vehicle carries a load off its centre (1.5 %: 0.5 mm on a Crazyflie, where
/// its healthy flights stay within 0.3 mm).
pub const LOAD_ARM_FRACTION: f64 = 0.015;

/// What a flight shows, in one word and the motors it concerns.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Verdict {
    /// `healthy`, `damage` (motors declared) or `load` (no motor declared, the centre of mass
    /// off towards `motors`).
    pub class: String,
    /// The declared motors, or the motors the load sits towards (1–4).
    pub motors: Vec<u8>,
    /// The centre-of-mass offset the FDI learned in flight (x forward, y right; the median over
    /// the samples above 0.3 m), mm.
    pub com_offset_mm: [f64; 2],
}

impl Verdict {
    /// The verdict of declarations `decl` and the learned offset `com_m` on a vehicle of arm `arm_m`.
    pub fn of(decl: &[Declaration], com_m: [f64; 2], arm_m: f64) -> Self {
        let com_offset_mm = com_m.map(|v| v * 1000.0);
        let mut motors: Vec<u8> = decl.iter().map(|d| d.motor).collect();
        motors.sort_unstable();
        motors.dedup();
        if !motors.is_empty() {
            return Self {
                class: "damage".into(),
                motors,
                com_offset_mm,
            };
        }
        let r = com_m[0].hypot(com_m[1]);
        if r < LOAD_ARM_FRACTION * arm_m {
            return Self {
                class: "healthy".into(),
                motors,
                com_offset_mm,
            };
        }
        Self {
            class: "load".into(),
            motors: towards(com_m),
            com_offset_mm,
        }
    }
}

/// The motor an offset points at (within 22.5° of its arm), or the two either side of it.
fn towards(com_m: [f64; 2]) -> Vec<u8> {
    // Arm directions of motors 1–4 (front-left, front-right, rear-right, rear-left), deg.
    const ARMS: [f64; 4] = [-45.0, 45.0, 135.0, -135.0];
    let a = com_m[1].atan2(com_m[0]).to_degrees();
    let off = |m: usize| {
        let d = (a - ARMS[m]).rem_euclid(360.0);
        d.min(360.0 - d)
    };
    let mut by: Vec<usize> = (0..4).collect();
    by.sort_by(|&x, &y| off(x).total_cmp(&off(y)));
    let mut out: Vec<u8> = if off(by[0]) <= 22.5 {
        vec![by[0] as u8 + 1]
    } else {
        vec![by[0] as u8 + 1, by[1] as u8 + 1]
    };
    out.sort_unstable();
    out
}

/// report.json of a replay.
#[derive(Debug, Clone, Serialize)]
pub struct ReplayReport {
    /// The log replayed.
    pub log: String,
    /// Where the vehicle's parameters came from.
    pub vehicle: String,
    /// Rows read.
    pub samples: u64,
    /// Duration of the log, s.
    pub duration_s: f64,
    /// Samples the FDI rejected (failed validation: counted, never used).
    pub rejected: u32,
    /// Declarations in order.
    pub declarations: Vec<Declaration>,
    /// Healthy, damage or load.
    pub verdict: Verdict,
    /// The state at the end.
    #[serde(rename = "final")]
    pub end: FinalState,
    /// One line: what was found.
    pub summary: String,
}

/// What the FDI made of a log.
#[derive(Debug, Clone)]
pub struct Replayed {
    /// Every health sample, one per row.
    pub healths: Vec<HealthSample>,
    /// Rows the FDI rejected.
    pub rejected: u32,
    /// The centre-of-mass offset the FDI had learned at each row (x forward, y right), m.
    pub com_m: Vec<[f64; 2]>,
}

/// Run the FDI over `rows` as fdi-proc would: each row's sensor sample with the command applied
/// over the interval ending at it; after a gap in the ticks (samples the log lost) the observers
/// start over, as fdi-proc's do after a stall.
pub fn fdi_over(rows: &[Row], model: VehicleParams, rate: Rate, cfg: FdiConfig) -> Replayed {
    let mut fdi = Fdi::for_vehicle(model, rate, cfg);
    let mut prev: Option<u64> = None;
    let mut com_m = Vec::with_capacity(rows.len());
    let healths = rows
        .iter()
        .map(|r| {
            if prev.is_some_and(|p| r.sensor.tick > p + 1) {
                fdi.resync(&r.sensor);
            }
            prev = Some(r.sensor.tick);
            let h = fdi.step(&r.sensor, r.command.as_ref());
            com_m.push(fdi.com_offset_m());
            h
        })
        .collect();
    Replayed {
        healths,
        rejected: fdi.rejected(),
        com_m,
    }
}

/// The declarations a health stream makes.
pub fn declarations(healths: &[HealthSample], tick_s: f64) -> Vec<Declaration> {
    let mut out = Vec::new();
    let mut mask = MotorSet::EMPTY;
    let mut kinds: [Option<FaultKind>; MOTORS] = [None; MOTORS];
    for h in healths {
        let now = h.declared();
        for m in now.iter() {
            let kind = h.kinds().get(m);
            if !mask.contains(m) || kinds[m] != Some(kind) {
                out.push(Declaration {
                    t_s: h.tick as f64 * tick_s,
                    motor: m as u8 + 1,
                    kind: kind.name().into(),
                    gamma: h.gamma[m],
                });
                kinds[m] = Some(kind);
            }
        }
        for m in mask.minus(now).iter() {
            kinds[m] = None;
        }
        mask = now;
    }
    out
}

/// Files a replay writes beside report.json, report.html, replay.csv and health.bin.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Extras {
    /// run.mcap (docs/MCAP.md): the log's sensor and command samples, the FDI's health
    /// samples, the pose from the log's attitude and position, the declarations.
    pub mcap: bool,
}

/// Replay one log into `out`; returns its report.
pub fn replay_file(
    log: &Path,
    v: &ReplayVehicle,
    out: &Path,
    extras: Extras,
) -> Result<ReplayReport> {
    let rate = v.rate()?;
    let rows = flightlog::read(log, &v.log_vehicle())?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let replayed = fdi_over(&rows, v.model, rate, v.cfg);
    let tick_s = 1.0 / v.rate_hz;
    let report = report(log, v, &rows, &replayed, tick_s);
    let healths = replayed.healths;
    write_json(&out.join("report.json"), &report)?;
    write_health_bin(&out.join("health.bin"), &healths)?;
    write_csv(&out.join("replay.csv"), &healths, tick_s)?;
    write_html(&out.join("report.html"), &report, &healths, tick_s)?;
    if extras.mcap {
        write_mcap(
            &out.join(crate::foxglove::FILE),
            &rows,
            &healths,
            &report,
            tick_s,
        )?;
    }
    Ok(report)
}

/// run.mcap of a replayed log: each row's samples at its tick, then the declarations.
fn write_mcap(
    path: &Path,
    rows: &[Row],
    healths: &[HealthSample],
    r: &ReplayReport,
    tick_s: f64,
) -> Result<()> {
    let mut m = crate::foxglove::McapRecorder::create(path, tick_s)?;
    for (row, h) in rows.iter().zip(healths) {
        m.tick(&crate::foxglove::TickSamples {
            tick: row.sensor.tick,
            sensor: Some(&row.sensor),
            command: row.command.as_ref(),
            health: Some(h),
            truth: None,
        });
    }
    let mut seen = [false; MOTORS];
    let notes: Vec<_> = r
        .declarations
        .iter()
        .map(|d| crate::foxglove::DeclarationNote {
            tick: (d.t_s / tick_s).round() as u64,
            motor: d.motor,
            event: if std::mem::replace(&mut seen[usize::from(d.motor - 1)], true) {
                "classified"
            } else {
                "declared"
            },
            kind: &d.kind,
            gamma: Some(d.gamma),
        })
        .collect();
    m.declarations(&notes);
    m.finish().map_err(anyhow::Error::msg)?;
    Ok(())
}

/// The report of `rp`, what the FDI made of `rows` of `log` (sample period `tick_s`).
pub fn report(
    log: &Path,
    v: &ReplayVehicle,
    rows: &[Row],
    rp: &Replayed,
    tick_s: f64,
) -> ReplayReport {
    let healths = &rp.healths;
    let first = rows.first().map_or(0, |r| r.sensor.tick);
    let last = rows.last().map_or(0, |r| r.sensor.tick);
    let decl = declarations(healths, tick_s);
    let end = healths.last().copied().unwrap_or_else(HealthSample::zeroed);
    let declared: Vec<u8> = end.declared().iter().map(|m| m as u8 + 1).collect();
    let gamma_flying = gamma_flying(rows, healths);
    let summary = summary_line(&decl, &gamma_flying);
    ReplayReport {
        log: log.display().to_string(),
        vehicle: v.source.clone(),
        samples: rows.len() as u64,
        duration_s: (last - first) as f64 * tick_s,
        rejected: rp.rejected,
        verdict: Verdict::of(&decl, flying_com(rows, &rp.com_m), v.model.arm_m),
        declarations: decl,
        end: FinalState {
            declared,
            gamma: end.gamma,
            health_w: end.health_w,
            phase: end.fdi_phase().map_or("?", |p| p.name()).into(),
            gamma_flying,
        },
        summary,
    }
}

/// One line: each declaration with its time and kind, and each declared motor's loss in flight.
fn summary_line(decl: &[Declaration], gamma_flying: &[f64; 4]) -> String {
    if decl.is_empty() {
        return "no motor declared".to_string();
    }
    let mut parts: Vec<String> = decl
        .iter()
        .map(|d| format!("motor {} {} at {:.3} s", d.motor, d.kind, d.t_s))
        .collect();
    let mut motors: Vec<u8> = decl.iter().map(|d| d.motor).collect();
    motors.sort_unstable();
    motors.dedup();
    for m in motors {
        parts.push(format!(
            "motor {m} γ̂ {:.0} % in flight",
            100.0 * gamma_flying[usize::from(m) - 1]
        ));
    }
    parts.join("; ")
}

/// The median learned centre-of-mass offset over the samples above 0.3 m.
fn flying_com(rows: &[Row], com_m: &[[f64; 2]]) -> [f64; 2] {
    core::array::from_fn(|k| {
        let mut v: Vec<f64> = rows
            .iter()
            .zip(com_m)
            .filter(|(r, _)| -r.sensor.pos_ned_m[2] > 0.3)
            .map(|(_, c)| c[k])
            .collect();
        median(&mut v).unwrap_or(0.0)
    })
}

/// Median γ̂ per motor over the armed samples it was declared in.
fn gamma_flying(rows: &[Row], healths: &[HealthSample]) -> [f64; 4] {
    core::array::from_fn(|m| {
        let mut g: Vec<f64> = rows
            .iter()
            .zip(healths)
            .filter(|(r, h)| {
                h.declared().contains(m)
                    && r.command
                        .is_some_and(|c| c.flight_mode().is_some_and(|f| f.is_armed()))
            })
            .map(|(_, h)| h.gamma[m])
            .collect();
        median(&mut g).unwrap_or(0.0)
    })
}

fn write_health_bin(path: &Path, healths: &[HealthSample]) -> Result<()> {
    std::fs::write(path, encode_all(healths)).with_context(|| format!("writing {}", path.display()))
}

fn write_csv(path: &Path, healths: &[HealthSample], tick_s: f64) -> Result<()> {
    let f = std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut w = std::io::BufWriter::new(f);
    writeln!(
        w,
        "t_s,phase,fault_mask,w1,w2,w3,w4,gamma1,gamma2,gamma3,gamma4,res_p_radps,res_q_radps,res_r_radps,thr_p_radps,thr_q_radps,thr_r_radps"
    )?;
    for h in healths {
        write!(w, "{},{},{}", h.tick as f64 * tick_s, h.phase, h.fault_mask)?;
        for v in h
            .health_w
            .iter()
            .chain(&h.gamma)
            .chain(&h.residual_radps)
            .chain(&h.threshold_radps)
        {
            write!(w, ",{v}")?;
        }
        writeln!(w)?;
    }
    w.flush()
        .with_context(|| format!("writing {}", path.display()))
}

fn write_html(path: &Path, r: &ReplayReport, healths: &[HealthSample], tick_s: f64) -> Result<()> {
    let t = |h: &HealthSample| h.tick as f64 * tick_s;
    let markers: Vec<Marker> = r
        .declarations
        .iter()
        .map(|d| Marker {
            x: d.t_s,
            color: DETECTION,
            label: format!("motor {} {}", d.motor, d.kind),
        })
        .collect();
    let x0 = healths.first().map_or(0.0, t);
    let x1 = healths.last().map_or(1.0, t).max(x0 + tick_s);
    let svg = stacked(&panels(healths, tick_s), &markers, x0, x1)?;
    let rows: String = r
        .declarations
        .iter()
        .map(|d| {
            format!(
                "<tr><td>{:.3}</td><td>{}</td><td class=l>{}</td><td>{:.1}</td></tr>",
                d.t_s,
                d.motor,
                esc(&d.kind),
                100.0 * d.gamma
            )
        })
        .collect();
    let html = format!(
        "<!doctype html><html><head><meta charset=utf-8><title>replay {log}</title><style>{STYLE}</style></head><body>\
<h1>Replay of {log}</h1><p>Vehicle: {veh}. {n} samples, {dur:.2} s, {rej} rejected. Verdict: <b>{verdict}</b>.</p>\
<p><b>{summary}</b></p><table><tr><th>t, s</th><th>motor</th><th class=l>kind</th><th>γ̂, %</th></tr>{rows}</table>\
<figure>{svg}<figcaption>W and γ̂ per motor; rate residuals against the adaptive thresholds; green lines: declarations.</figcaption></figure></body></html>\n",
        log = esc(&r.log),
        veh = esc(&r.vehicle),
        n = r.samples,
        dur = r.duration_s,
        rej = r.rejected,
        verdict = esc(&r.verdict.class),
        summary = esc(&r.summary),
    );
    std::fs::write(path, html).with_context(|| format!("writing {}", path.display()))
}

/// The figure's panels: W and γ̂ per motor, each rate residual against its threshold.
fn panels(healths: &[HealthSample], tick_s: f64) -> Vec<Panel> {
    let t = |h: &HealthSample| h.tick as f64 * tick_s;
    let per_motor = |title: &str, label: &str, f: fn(&HealthSample, usize) -> f64| Panel {
        title: title.into(),
        y_label: label.into(),
        series: (0..MOTORS)
            .map(|m| {
                Series::new(
                    format!("motor {}", m + 1),
                    MOTOR[m],
                    healths.iter().map(|h| (t(h), f(h, m))),
                )
            })
            .collect(),
        y_range: None,
    };
    let mut panels = vec![
        per_motor("Health W per motor", "W", |h, m| h.health_w[m]),
        per_motor("Estimated loss γ̂ per motor", "γ̂", |h, m| h.gamma[m]),
    ];
    for (axis, name) in ["p", "q", "r"].iter().enumerate() {
        panels.push(Panel {
            title: format!("Rate residual {name} against its threshold"),
            y_label: "rad/s".into(),
            series: vec![
                Series::new(
                    "|residual|",
                    MOTOR[0],
                    healths.iter().map(|h| (t(h), h.residual_radps[axis].abs())),
                ),
                Series::new(
                    "threshold",
                    ALARM,
                    healths.iter().map(|h| (t(h), h.threshold_radps[axis])),
                )
                .dashed(),
            ],
            y_range: None,
        });
    }
    panels
}

/// The logs to replay: `path` itself, or every `*.csv` under it (sorted, recursively).
pub fn logs_in(path: &Path) -> Result<Vec<PathBuf>> {
    if path.is_file() {
        return Ok(vec![path.to_path_buf()]);
    }
    let out = files_under(path, |p| {
        p.extension().is_some_and(|x| x == "csv")
            && p.file_name()
                .is_none_or(|n| n != crate::confusion::TRUTH_FILE)
    })?;
    anyhow::ensure!(
        !out.is_empty(),
        "{}: no .csv flight logs in it",
        path.display()
    );
    Ok(out)
}

/// Every file below `dir` (recursively) that `keep` accepts, sorted.
pub fn files_under(dir: &Path, keep: impl Fn(&Path) -> bool) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).with_context(|| format!("reading {}", d.display()))? {
            let p = e?.path();
            if p.is_dir() {
                stack.push(p);
            } else if keep(&p) {
                out.push(p);
            }
        }
    }
    out.sort();
    Ok(out)
}

/// What a folder's replay gave.
#[derive(Debug, Clone)]
pub struct Replays {
    /// One report per log.
    pub reports: Vec<ReplayReport>,
    /// The verdicts against the folder's `truth.csv`, when it has one.
    pub confusion: Option<Confusion>,
}

/// The vehicle each log of a folder replays with: the first whose pattern its path contains,
/// else the default.
#[derive(Debug, Clone)]
pub struct Vehicles {
    /// For the logs no pattern matches.
    pub default: ReplayVehicle,
    /// (pattern, vehicle), in the order they are tried.
    pub by_pattern: Vec<(String, ReplayVehicle)>,
}

impl Vehicles {
    /// One vehicle for every log.
    pub fn one(v: &ReplayVehicle) -> Self {
        Self {
            default: v.clone(),
            by_pattern: Vec::new(),
        }
    }

    /// The vehicle of `log`.
    pub fn of(&self, log: &Path) -> &ReplayVehicle {
        let path = log.to_string_lossy();
        self.by_pattern
            .iter()
            .find(|(p, _)| path.contains(p.as_str()))
            .map_or(&self.default, |(_, v)| v)
    }
}

/// Replay every log under `input` (whose path contains `only`, if given) with one vehicle;
/// see [`replay_all_with`].
pub fn replay_all(
    input: &Path,
    only: Option<&str>,
    v: &ReplayVehicle,
    out: &Path,
    extras: Extras,
) -> Result<Replays> {
    replay_all_with(input, only, &Vehicles::one(v), out, extras)
}

/// Replay every log under `input` (whose path contains `only`, if given), each with its
/// vehicle of `vehicles`, into `out` (one folder per log when there are several) and write the
/// summary table, and the confusion matrix when the folder is labelled (`truth.csv`,
/// [`crate::confusion`]).
pub fn replay_all_with(
    input: &Path,
    only: Option<&str>,
    vehicles: &Vehicles,
    out: &Path,
    extras: Extras,
) -> Result<Replays> {
    let mut logs = logs_in(input)?;
    if let Some(pat) = only {
        logs.retain(|p| p.to_string_lossy().contains(pat));
        anyhow::ensure!(
            !logs.is_empty(),
            "{}: no log's path contains '{pat}'",
            input.display()
        );
    }
    if logs.len() == 1 {
        return Ok(Replays {
            reports: vec![replay_file(&logs[0], vehicles.of(&logs[0]), out, extras)?],
            confusion: None,
        });
    }
    let mut reports = Vec::with_capacity(logs.len());
    for log in &logs {
        let rel = log.strip_prefix(input).unwrap_or(log).with_extension("");
        let name = rel.to_string_lossy().replace(['/', '\\'], "__");
        reports.push(replay_file(log, vehicles.of(log), &out.join(name), extras)?);
    }
    write_summary(out, &reports)?;
    let confusion = match read_truth(input)? {
        Some(truth) => {
            let c = confusion(input, &logs, &reports, &truth);
            write_confusion(out, &c)?;
            Some(c)
        }
        None => None,
    };
    Ok(Replays { reports, confusion })
}

/// Each labelled log's verdict against its truth (`logs[i]` gave `reports[i]`).
fn confusion(
    input: &Path,
    logs: &[PathBuf],
    reports: &[ReplayReport],
    truth: &std::collections::BTreeMap<PathBuf, Label>,
) -> Confusion {
    let mut c = Confusion::default();
    for (log, r) in logs.iter().zip(reports) {
        match truth.get(log.strip_prefix(input).unwrap_or(log)) {
            Some(t) => c.add(t, &Label::of(&r.verdict)),
            None => c.unlabelled += 1,
        }
    }
    c
}

fn write_confusion(out: &Path, c: &Confusion) -> Result<()> {
    write_json(&out.join("confusion.json"), c)?;
    let path = out.join("confusion.txt");
    std::fs::write(&path, c.table()).with_context(|| format!("writing {}", path.display()))
}

fn write_summary(out: &Path, reports: &[ReplayReport]) -> Result<()> {
    write_json(&out.join("summary.json"), &reports)?;
    let mut text = format!(
        "{:<60} {:>8} {:>9}  {:<16} result\n",
        "log", "samples", "rejected", "verdict"
    );
    for r in reports {
        let motors: Vec<String> = r.verdict.motors.iter().map(u8::to_string).collect();
        let verdict = format!("{} {}", r.verdict.class, motors.join("+"));
        text += &format!(
            "{:<60} {:>8} {:>9}  {:<16} {}\n",
            r.log, r.samples, r.rejected, verdict, r.summary
        );
    }
    std::fs::write(out.join("summary.txt"), text)
        .with_context(|| format!("writing {}", out.join("summary.txt").display()))
}
