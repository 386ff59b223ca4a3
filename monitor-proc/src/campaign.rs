//! Campaigns: many scenarios, one summary (docs/ARCHITECTURE.md §5), and the thesis matrix.
//!
//! The thesis matrix (§5.2–5.3, Table 5.1): nominal; sudden LoE (W → 0.8 at 20 s, 60 s runs);
//! gradual LoE (120 s runs) as the ramp 0.8 → 0.6 over 25 s from 20 s (§5.2) and as three stages
//! 10 → 25 → 40 % over 25 s (§5.3.4); each on motors 1–4, each in the normal condition (docs/ARCHITECTURE.md
//! §4: no wind, no noise, no model error) and the disturbed one (3 m/s wind, 2 m/s gust at 10 s,
//! 2° / 2 °/s noise, 15 % inertia error, 5 % rotor-model error). The same text is shipped as
//! `scenarios/thesis/*.toml` (a test keeps the files equal to [`thesis_matrix`]).

use crate::artifacts;
use crate::inprocess::{self, RunOptions};
use crate::pipeline::{self, LaunchOptions};
use crate::report::Report;
use crate::run::{RunMode, Verdict};
use anyhow::{Context, Result, bail};
use serde::Serialize;
use shared_types::Scenario;
use shared_types::cli::PipelineMode;
use shared_types::transport::Wakes;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

/// `[disturbance]` of the disturbed condition.
pub const DISTURBED: &str = "[disturbance]
wind_ned_mps = [3.0, 0.0, 0.0]
gust_ned_mps = [2.0, 0.0]
gust_at_s = 10.0
gust_tau_s = 1.0
attitude_noise_deg = 2.0
gyro_noise_dps = 2.0
accel_noise_mps2 = 0.05
position_noise_m = 0.02
velocity_noise_mps = 0.02
inertia_error = 0.15
motor_model_error = 0.05
";

/// One scenario of the matrix: file name and TOML text.
#[derive(Debug, Clone, PartialEq)]
pub struct MatrixEntry {
    /// File name under `scenarios/thesis/`.
    pub file: String,
    /// TOML text.
    pub toml: String,
}

/// The 26 scenarios of the thesis matrix.
pub fn thesis_matrix() -> Vec<MatrixEntry> {
    let mut v = Vec::new();
    let head = |name: &str, dur: f64| {
        format!(
            "name = \"{name}\"\nduration_s = {dur:.1}\nseed = 7\n\n[mission]\nkind = \"square\"\n\n"
        )
    };
    for (cond, dist) in [("normal", ""), ("disturbed", DISTURBED)] {
        let name = format!("nominal-{cond}");
        v.push(MatrixEntry {
            file: format!("{name}.toml"),
            toml: format!("{}{dist}", head(&name, 60.0)),
        });
        for m in 1..=4 {
            let name = format!("sudden-m{m}-{cond}");
            let fault = format!(
                "\n[[fault]]\nmotor = {m}\nkind = \"step\"\nstart_s = 20.0\neffectiveness = 0.8\n"
            );
            v.push(MatrixEntry {
                file: format!("{name}.toml"),
                toml: format!("{}{dist}{fault}", head(&name, 60.0)),
            });
            let name = format!("ramp-m{m}-{cond}");
            let fault = format!(
                "\n[[fault]]\nmotor = {m}\nkind = \"ramp\"\nstart_s = 20.0\neffectiveness = 0.8\nend_effectiveness = 0.6\nduration_s = 25.0\n"
            );
            v.push(MatrixEntry {
                file: format!("{name}.toml"),
                toml: format!("{}{dist}{fault}", head(&name, 120.0)),
            });
            let name = format!("staged-m{m}-{cond}");
            let fault = format!(
                "\n[[fault]]\nmotor = {m}\nkind = \"staged\"\nstart_s = 20.0\nlevels = [0.9, 0.75, 0.6]\nstage_s = 8.333\n"
            );
            v.push(MatrixEntry {
                file: format!("{name}.toml"),
                toml: format!("{}{dist}{fault}", head(&name, 120.0)),
            });
        }
    }
    v
}

/// The matrix parsed.
pub fn thesis_scenarios() -> Vec<Scenario> {
    thesis_matrix()
        .iter()
        .map(|e| Scenario::from_toml_str(&e.toml, &e.file).expect("thesis matrix is valid"))
        .collect()
}

/// One row of summary.json.
#[derive(Debug, Clone, Serialize)]
pub struct SummaryRow {
    /// Scenario name.
    pub scenario: String,
    /// Folder of its report, relative to the summary.
    pub report: String,
    /// Every fault detected and isolated to the right motor.
    pub all_detected: bool,
    /// Worst detection time, s.
    pub detection_time_s: Option<f64>,
    /// False alarms.
    pub false_alarms: u32,
    /// Worst magnitude error, pp.
    pub magnitude_error_pp: Option<f64>,
    /// Mission completed.
    pub mission_completed: bool,
    /// How the flight ended ([`crate::report::Tracking::outcome`]).
    pub outcome: String,
    /// The flight ended as it should: mission completed, or — when a rotor was lost for good —
    /// landed in one piece.
    pub flight_ok: bool,
    /// Position RMS error, m.
    pub pos_rms_m: f64,
}

impl SummaryRow {
    /// Row for one report.
    pub fn from_report(r: &Report) -> Self {
        let max = |it: &mut dyn Iterator<Item = Option<f64>>| {
            it.fold(None, |a: Option<f64>, x| match (a, x) {
                (Some(a), Some(x)) => Some(a.max(x)),
                (a, None) => a,
                (None, x) => x,
            })
        };
        Self {
            scenario: r.scenario.clone(),
            report: format!("{}/report.json", r.scenario),
            all_detected: r.faults.iter().all(|f| f.detected && f.isolation_correct),
            detection_time_s: max(&mut r.faults.iter().map(|f| f.detection_time_s)),
            false_alarms: r.false_alarms,
            magnitude_error_pp: max(&mut r.faults.iter().map(|f| f.magnitude_error_pp)),
            mission_completed: r.tracking.mission_completed,
            outcome: r.tracking.outcome().to_string(),
            flight_ok: r.tracking.mission_completed
                || (r.tracking.landed && r.faults.iter().any(|f| f.kind == "total")),
            pos_rms_m: r.tracking.pos_rms_m,
        }
    }
}

/// The Table 5.3 / 5.4 blocks present in `reports`: fault type, condition and the report of
/// each motor's scenario (`{type}-m{motor}-{condition}`), for blocks with at least one.
pub fn thesis_blocks(
    reports: &[Report],
) -> Vec<(&'static str, &'static str, [Option<&Report>; 4])> {
    let mut out = Vec::new();
    for kind in ["sudden", "ramp", "staged"] {
        for cond in ["normal", "disturbed"] {
            let row: [Option<&Report>; 4] = core::array::from_fn(|i| {
                reports
                    .iter()
                    .find(|r| r.scenario == format!("{kind}-m{}-{cond}", i + 1))
            });
            if row.iter().any(Option::is_some) {
                out.push((kind, cond, row));
            }
        }
    }
    out
}

/// Table in the layout of thesis Tables 5.3 / 5.4: rows are metrics, columns motors 1–4, one
/// block per fault type and condition.
pub fn thesis_table(reports: &[Report]) -> String {
    let mut s = String::new();
    for (kind, cond, row) in thesis_blocks(reports) {
        s.push_str(&format!("\n{kind} LoE, {cond}\n"));
        s.push_str(&format!(
            "{:<32}{:>10}{:>10}{:>10}{:>10}\n",
            "Performance", "Motor 1", "Motor 2", "Motor 3", "Motor 4"
        ));
        let cell = |f: &dyn Fn(&Report) -> String| -> String {
            row.iter()
                .map(|r| format!("{:>10}", r.map_or("-".into(), f)))
                .collect()
        };
        let det = |r: &Report| {
            r.faults
                .first()
                .and_then(|f| f.detection_time_s)
                .map_or("missed".into(), |t| format!("{t:.3}"))
        };
        let fa = |r: &Report| r.false_alarms.to_string();
        let mag = |r: &Report| {
            r.faults
                .first()
                .and_then(|f| f.magnitude_error_pp)
                .map_or("-".into(), |e| format!("{e:.2}"))
        };
        let iso = |r: &Report| {
            r.faults
                .first()
                .map_or("-".into(), |f| f.isolated_motor.to_string())
        };
        s.push_str(&format!("{:<32}{}\n", "Detection Time [s]", cell(&det)));
        s.push_str(&format!("{:<32}{}\n", "Isolated motor", cell(&iso)));
        s.push_str(&format!("{:<32}{}\n", "False Alarm", cell(&fa)));
        s.push_str(&format!(
            "{:<32}{}\n",
            "Fault Magnitude Error [pp]",
            cell(&mag)
        ));
    }
    for r in reports.iter().filter(|r| r.scenario.starts_with("nominal")) {
        s.push_str(&format!(
            "\n{}: false alarms {}, position RMS {:.3} m, mission completed {}\n",
            r.scenario, r.false_alarms, r.tracking.pos_rms_m, r.tracking.mission_completed
        ));
    }
    s
}

/// One line per run, whatever its scenarios (the thesis blocks above only cover the matrix).
pub fn run_table(rows: &[SummaryRow]) -> String {
    let mut s = format!(
        "\n{:<36} {:>8} {:>14} {:>6} {:>10} {:>10}  {}\n",
        "scenario", "detected", "worst det [s]", "FA", "mag [pp]", "RMS [m]", "flight"
    );
    for r in rows {
        let opt = |x: Option<f64>, p: usize| x.map_or("-".into(), |v| format!("{v:.p$}"));
        s.push_str(&format!(
            "{:<36} {:>8} {:>14} {:>6} {:>10} {:>10.3}  {}{}\n",
            r.scenario,
            r.all_detected,
            opt(r.detection_time_s, 3),
            r.false_alarms,
            opt(r.magnitude_error_pp, 2),
            r.pos_rms_m,
            r.outcome,
            if r.flight_ok {
                ""
            } else {
                " (NOT as it should)"
            }
        ));
    }
    s
}

/// Every `*.toml` of `dir`, validated before any is flown, names unique.
pub fn load_dir(dir: &Path) -> Result<Vec<Scenario>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    if files.is_empty() {
        bail!("{}: no *.toml scenario files", dir.display());
    }
    // Validate every file before flying any.
    let scenarios = files
        .iter()
        .map(|f| Scenario::from_file(f))
        .collect::<Result<Vec<_>, _>>()?;
    let mut names: Vec<&str> = scenarios.iter().map(|s| s.name.as_str()).collect();
    names.sort_unstable();
    if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
        bail!(
            "{}: two scenario files share the name '{}'; report folders would collide",
            dir.display(),
            w[0]
        );
    }
    Ok(scenarios)
}

/// Fly scenario `s` (number `i` of the campaign) in `mode` into `dir`, whose scenario.toml
/// holds it; its report, and for a multi-process run the verdict on how it went.
fn fly_one(
    s: &Scenario,
    i: usize,
    mode: RunMode,
    dir: &Path,
    timeseries: bool,
    wake: Wakes,
    stop: &AtomicBool,
) -> Result<(Report, Verdict)> {
    match mode.pipeline() {
        None => {
            let opts = RunOptions {
                timeseries: timeseries.then(|| dir.join("timeseries.csv")),
                ..RunOptions::default()
            };
            let o = inprocess::run(s, opts);
            artifacts::write_run(dir, &o.report, o.scorer.records(), &[])?;
            Ok((o.report, Verdict::Clean))
        }
        Some(pm) => {
            let opts = LaunchOptions {
                wake,
                timeseries,
                ..LaunchOptions::new(pm, format!("camp{}n{i}", std::process::id()), dir)
            };
            let o = pipeline::run(s, &dir.join("scenario.toml"), &opts, stop)?;
            artifacts::write_run(dir, &o.report, o.scorer.records(), &o.curves())?;
            let v = Verdict::of(&o.report, o.processes_ok, o.interrupted);
            Ok((o.report, v))
        }
    }
}

/// Write summary.json, summary.txt and summary.html of `reports` and print the table; the
/// number of runs not as they should be.
fn write_summary(out: &Path, reports: &[Report], wall: f64, mode: RunMode) -> Result<usize> {
    let rows: Vec<SummaryRow> = reports.iter().map(SummaryRow::from_report).collect();
    artifacts::write_json(&out.join("summary.json"), &rows)?;
    let table = format!("{}{}", thesis_table(reports), run_table(&rows));
    std::fs::write(out.join("summary.txt"), &table)
        .with_context(|| format!("writing {}", out.display()))?;
    artifacts::write_summary_html(out, reports, wall, mode.name())?;
    println!("{table}");
    let bad = rows
        .iter()
        .filter(|r| !r.all_detected || r.false_alarms > 0 || !r.flight_ok)
        .count();
    println!(
        "{} scenarios in {wall:.1} s wall time ({} mode); {bad} with a missed fault, a false alarm or a flight that did not end as it should (mission completed; landed after a rotor loss)",
        reports.len(),
        mode.name()
    );
    println!("summary: {}", out.join("summary.html").display());
    Ok(bad)
}

/// How many scenarios a campaign flies at once when not told: one per core in-process and in
/// lockstep (two lockstep pipelines on two cores, each within its own CPU, flew the thesis
/// campaign in 29.7–33.1 s against 34.3–44.0 s for one at a time: README, "Performance"); one
/// realtime pipeline at a time, which wants the machine to itself.
pub fn default_jobs(mode: RunMode) -> usize {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    match mode.pipeline() {
        Some(PipelineMode::Realtime) => 1,
        _ => cores,
    }
}

/// Lockstep with several workers: worker `w` holds its thread to its share of the CPUs
/// ([`shared_types::rt::cpu_share`]) while it flies, so that each pipeline places itself
/// within its own share (its processes inherit the worker's mask).
fn share_cpus(mode: RunMode, w: usize, workers: usize) -> Option<shared_types::rt::PinnedThread> {
    if mode.pipeline() != Some(PipelineMode::Lockstep) || workers < 2 {
        return None;
    }
    shared_types::rt::PinnedThread::new(&shared_types::rt::cpu_share(w, workers))
        .map_err(|e| eprintln!("campaign: warning: {e}"))
        .ok()
}

/// Fly scenario `i` of a campaign into its own folder of `out` (writing the scenario as flown
/// first: the record, and the child processes' `--scenario`).
fn fly_entry(
    s: &Scenario,
    i: usize,
    mode: RunMode,
    out: &Path,
    timeseries: bool,
    wake: Wakes,
    stop: &AtomicBool,
) -> Result<(Report, Verdict)> {
    let dir = out.join(&s.name);
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let file = dir.join("scenario.toml");
    std::fs::write(&file, s.to_toml()).with_context(|| format!("writing {}", file.display()))?;
    fly_one(s, i, mode, &dir, timeseries, wake, stop)
}

/// The progress line of one finished scenario.
fn progress_line(done: usize, n: usize, report: &Report) -> String {
    let row = SummaryRow::from_report(report);
    format!(
        "[{done:>3}/{n}] {:<28} detected {:<5} worst detection {:>7} false alarms {} flight {}{}",
        report.scenario,
        row.all_detected,
        row.detection_time_s
            .map_or("-".into(), |t| format!("{t:.3} s")),
        row.false_alarms,
        row.outcome,
        if row.flight_ok {
            ""
        } else {
            " (NOT as it should)"
        }
    )
}

/// What a campaign run asks for besides its scenarios.
#[derive(Debug, Clone, Copy)]
pub struct CampaignOptions {
    /// inprocess, lockstep or realtime.
    pub mode: RunMode,
    /// Also write each run's timeseries.csv.
    pub timeseries: bool,
    /// Wake-ups of the answering processes (multi-process modes).
    pub wake: Wakes,
    /// Scenarios flown at once (each pipeline under its own domain).
    pub jobs: usize,
}

/// Fly every scenario, `o.jobs` at a time; one folder per scenario (report.json, report.html,
/// and timeseries.csv when asked), then summary.json, summary.txt and summary.html, in the
/// scenarios' order whatever order they finished in.
pub fn run_campaign(
    list: &[Scenario],
    out: &Path,
    o: CampaignOptions,
    stop: &AtomicBool,
) -> Result<Verdict> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let n = list.len();
    let started = std::time::Instant::now();
    let bar = progress_bar(n)?;
    let mut verdict = Verdict::Clean;
    let mut done = 0;
    let flown = fly_all(list, out, o, stop, |report, v| {
        done += 1;
        verdict = verdict.worst(v);
        bar.suspend(|| eprintln!("{}", progress_line(done, n, report)));
        bar.set_message(report.scenario.clone());
        bar.inc(1);
    });
    let reports = match flown {
        Ok(r) => r,
        Err(e) => {
            bar.abandon();
            return Err(e);
        }
    };
    if reports.len() < n {
        bar.abandon_with_message("interrupted");
        eprintln!(
            "campaign interrupted after {} of {n} scenarios; the summary covers those",
            reports.len()
        );
        verdict = verdict.worst(Verdict::Interrupted);
    } else {
        bar.finish_and_clear();
    }
    let bad = write_summary(out, &reports, started.elapsed().as_secs_f64(), o.mode)?;
    if bad > 0 {
        verdict = verdict.worst(Verdict::FlightWrong);
    }
    Ok(verdict)
}

fn progress_bar(n: usize) -> Result<indicatif::ProgressBar> {
    let bar = indicatif::ProgressBar::new(n as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} {msg} (eta {eta})",
        )
        .map_err(|e| anyhow::anyhow!("progress bar template: {e}"))?,
    );
    Ok(bar)
}

/// Fly `list` on `o.jobs` workers, each taking the next scenario not yet taken; `on_done` sees
/// each report as it finishes (on this thread). Returns the reports in the list's order (fewer
/// when `stop` was set), or the first error — after which no worker starts another scenario.
fn fly_all(
    list: &[Scenario],
    out: &Path,
    o: CampaignOptions,
    stop: &AtomicBool,
    mut on_done: impl FnMut(&Report, Verdict),
) -> Result<Vec<Report>> {
    use std::sync::atomic::Ordering::Relaxed;
    let n = list.len();
    let mut slots: Vec<Option<Report>> = vec![None; n];
    let mut first_error = None;
    let next = std::sync::atomic::AtomicUsize::new(0);
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::scope(|scope| {
        let workers = o.jobs.clamp(1, n.max(1));
        for w in 0..workers {
            let (tx, next) = (tx.clone(), &next);
            scope.spawn(move || {
                let _share = share_cpus(o.mode, w, workers);
                while !stop.load(Relaxed) {
                    let i = next.fetch_add(1, Relaxed);
                    let Some(s) = list.get(i) else { break };
                    let flown = fly_entry(s, i, o.mode, out, o.timeseries, o.wake, stop);
                    if tx.send((i, flown)).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        for (i, flown) in rx {
            match flown {
                Ok((report, v)) => {
                    on_done(&report, v);
                    slots[i] = Some(report);
                }
                Err(e) => {
                    next.store(n, Relaxed);
                    first_error.get_or_insert(e);
                }
            }
        }
    });
    match first_error {
        Some(e) => Err(e),
        None => Ok(slots.into_iter().flatten().collect()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_thesis_scenario_files_are_the_matrix() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/thesis");
        let write = std::env::var_os("QUADFDI_WRITE_SCENARIOS").is_some();
        for e in thesis_matrix() {
            let path = format!("{dir}/{}", e.file);
            if write {
                std::fs::create_dir_all(dir).unwrap();
                std::fs::write(&path, &e.toml).unwrap();
            }
            let on_disk = std::fs::read_to_string(&path).unwrap_or_default();
            assert_eq!(
                on_disk, e.toml,
                "{path} differs from thesis_matrix(): run QUADFDI_WRITE_SCENARIOS=1 cargo test -p monitor-proc"
            );
        }
        let n = std::fs::read_dir(dir).unwrap().count();
        assert_eq!(n, 26, "scenarios/thesis holds exactly the 26 matrix files");
    }
}
