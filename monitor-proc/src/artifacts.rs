//! What a run leaves in its folder beside report.json and `timeseries.csv` (which the scorer
//! writes as it goes): a self-contained `report.html` (inline SVG, no scripts, no network) with the plots of thesis
//! Figures 5.2–5.18; and for a campaign, `summary.html` in the layout of Tables 5.3 / 5.4.
//!
//! Every link a page carries points at a file written before the page (the tests check it).

use crate::campaign::SummaryRow;
use crate::plots::{self, ALARM, DETECTION, FLAG, MOTOR, Marker, Panel, REFERENCE, Series};
use crate::report::{LatencySummary, Report};
use crate::score::{NO_HEALTH, TickRecord};
use anyhow::{Context, Result};
use shared_types::{FlightMode, TICK_S};
use std::fmt::Write as _;
use std::path::Path;

/// Latency histograms of a multi-process run, by name.
pub type Curves<'a> = [(&'a str, &'a hdrhistogram::Histogram<u64>)];

/// Escape text for HTML.
pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

pub const STYLE: &str = "body{font-family:sans-serif;max-width:1000px;margin:1em auto;color:#222}\
table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #ccc;padding:3px 8px;\
text-align:right}th{background:#f3f3f3}td.l,th.l{text-align:left}.bad{color:#b00;font-weight:bold}\
.ok{color:#070}figure{margin:1.2em 0}figcaption{font-size:90%;color:#555}svg{max-width:100%;height:auto}";

fn t_of(r: &TickRecord) -> f64 {
    r.tick as f64 * TICK_S
}

fn markers(report: &Report) -> Vec<Marker> {
    let mut v = Vec::new();
    for f in &report.faults {
        v.push(Marker {
            x: f.onset_s,
            color: ALARM,
            label: format!("onset, motor {}", f.motor),
        });
        if let Some(d) = f.detection_time_s {
            v.push(Marker {
                x: f.onset_s + d,
                color: DETECTION,
                label: format!("detected, motor {}", f.motor),
            });
        }
    }
    v
}

fn series(
    recs: &[TickRecord],
    name: &str,
    color: plotters::style::RGBColor,
    f: impl Fn(&TickRecord) -> f64,
) -> Series {
    Series::new(name, color, recs.iter().map(|r| (t_of(r), f(r))))
}

/// One panel per axis: the residual `pick(r, axis).0` between ± its threshold `.1` (rad or
/// rad/s, drawn in degrees).
fn residual_panels(
    recs: &[TickRecord],
    title: impl Fn(usize) -> String,
    unit: &str,
    pick: impl Fn(&TickRecord, usize) -> (f32, f32),
) -> Vec<Panel> {
    let deg = 180.0 / std::f64::consts::PI;
    (0..3)
        .map(|i| Panel {
            title: title(i),
            y_label: unit.into(),
            y_range: None,
            series: vec![
                series(recs, "residual", MOTOR[0], |r| {
                    f64::from(pick(r, i).0) * deg
                }),
                series(recs, "+threshold", ALARM, |r| f64::from(pick(r, i).1) * deg).dashed(),
                series(recs, "−threshold", ALARM, |r| {
                    -f64::from(pick(r, i).1) * deg
                })
                .dashed(),
            ],
        })
        .collect()
}

/// The figures of one run, each an inline SVG with its caption.
/// One figure of report.html: its SVG and its caption.
type Figure = (String, String);

const POSITION_CAPTION: &str = "Position against the reference (thesis Figs. 5.2, 5.6, 5.10): \
     NED, true position from the plant.";
const ATTITUDE_CAPTION: &str =
    "Attitude against the inner loop's reference (thesis Figs. 5.3, 5.7, 5.11).";
const RESIDUAL_CAPTION: &str = "The three attitude residuals with their adaptive thresholds \
     (thesis Figs. 5.4, 5.8, 5.12).";
const RATE_RESIDUAL_CAPTION: &str = "Filtered rate residuals and their adaptive thresholds: the \
     signals the decision votes on (Table 4.1).";
const HEALTH_CAPTION: &str = "Motor health from the dynamic-inversion observer against the \
     injected effectiveness, with the fault flag (1 = declared) (thesis Figs. 5.5, 5.9, \
     5.13–5.18).";
const MAGNITUDE_CAPTION: &str =
    "Estimated fault magnitude γ̂ (fraction of thrust lost) against the truth.";
const RPM_CAPTION: &str =
    "Actual motor speeds (the fault-tolerant allocation raises the weak motor's command).";
const LATENCY_CAPTION: &str = "Latency percentiles of the run (from the .hgrm histograms): \
     detection loop = health published − sensor stamped; control loop = command received by the \
     plant − sensor stamped; end to end = health received by the monitor − sensor stamped.";

const AXES: [&str; 3] = ["north x", "east y", "down z"];
const ANGLES: [&str; 3] = ["roll", "pitch", "yaw"];
const RATES: [&str; 3] = ["p", "q", "r"];
const DEG: f64 = 180.0 / std::f64::consts::PI;

/// The thesis's figures for one run, in report order: position, attitude, then — when the FDI
/// ran — residuals, rate residuals, health W and γ̂; motor speeds; latency when measured.
fn figures(report: &Report, recs: &[TickRecord], curves: &Curves) -> Result<Vec<Figure>> {
    let (Some(first), Some(last)) = (recs.first(), recs.last()) else {
        return Ok(Vec::new());
    };
    let mk = markers(report);
    let stacked = |panels: Vec<Panel>, caption: &str| -> Result<Figure> {
        Ok((
            plots::stacked(&panels, &mk, t_of(first), t_of(last))?,
            caption.into(),
        ))
    };
    let mut out = vec![
        stacked(position_panels(recs), POSITION_CAPTION)?,
        stacked(attitude_panels(recs), ATTITUDE_CAPTION)?,
    ];
    if recs.iter().any(|r| r.phase != NO_HEALTH) {
        out.push(stacked(attitude_residual_panels(recs), RESIDUAL_CAPTION)?);
        out.push(stacked(rate_residual_panels(recs), RATE_RESIDUAL_CAPTION)?);
        out.push(stacked(health_panels(recs), HEALTH_CAPTION)?);
        out.push(stacked(magnitude_panels(recs), MAGNITUDE_CAPTION)?);
    }
    out.push(stacked(vec![rpm_panel(recs)], RPM_CAPTION)?);
    if curves.iter().any(|(_, h)| !h.is_empty()) {
        out.push((plots::percentiles(curves)?, LATENCY_CAPTION.into()));
    }
    Ok(out)
}

fn position_panels(recs: &[TickRecord]) -> Vec<Panel> {
    (0..3)
        .map(|i| Panel {
            title: format!("Position {} against the reference", AXES[i]),
            y_label: "m".into(),
            y_range: None,
            series: vec![
                series(recs, AXES[i], MOTOR[0], |r| f64::from(r.pos[i])),
                series(recs, "reference", REFERENCE, |r| f64::from(r.pos_ref[i])).dashed(),
            ],
        })
        .collect()
}

fn attitude_panels(recs: &[TickRecord]) -> Vec<Panel> {
    (0..3)
        .map(|i| Panel {
            title: format!("Attitude: {}", ANGLES[i]),
            y_label: "deg".into(),
            y_range: None,
            series: vec![
                series(recs, ANGLES[i], MOTOR[0], |r| f64::from(r.att[i]) * DEG),
                series(recs, "reference", REFERENCE, |r| {
                    f64::from(r.att_ref[i]) * DEG
                })
                .dashed(),
            ],
        })
        .collect()
}

fn attitude_residual_panels(recs: &[TickRecord]) -> Vec<Panel> {
    residual_panels(
        recs,
        |i| format!("Thau attitude residual, {}", ANGLES[i]),
        "deg",
        |r, i| (r.residual[i], r.threshold[i]),
    )
}

fn rate_residual_panels(recs: &[TickRecord]) -> Vec<Panel> {
    residual_panels(
        recs,
        |i| format!("Thau rate residual, {} (the detection signal)", RATES[i]),
        "deg/s",
        |r, i| (r.residual_rate[i], r.threshold_rate[i]),
    )
}

fn health_panels(recs: &[TickRecord]) -> Vec<Panel> {
    (0..4)
        .map(|m| Panel {
            title: format!("Motor {} health W", m + 1),
            y_label: "W".into(),
            // The observer's W is meaningless on the ground; keep the axis on [0, 1].
            y_range: Some((-0.05, 1.3)),
            series: vec![
                series(recs, "estimated W", MOTOR[m], |r| f64::from(r.w_est[m])),
                series(recs, "true W", REFERENCE, |r| f64::from(r.w_true[m])).dashed(),
                series(recs, "fault flag", FLAG, |r| {
                    f64::from(u8::from(r.mask.contains(m)))
                }),
            ],
        })
        .collect()
}

fn magnitude_panels(recs: &[TickRecord]) -> Vec<Panel> {
    let gamma_max = recs
        .iter()
        .flat_map(|r| r.w_true.iter().map(|w| 1.0 - f64::from(*w)))
        .fold(0.2_f64, f64::max);
    let gamma_top = (gamma_max * 1.25).min(1.05);
    (0..4)
        .map(|m| Panel {
            title: format!("Motor {} estimated magnitude γ̂", m + 1),
            y_label: "γ".into(),
            y_range: Some((-0.02, gamma_top)),
            series: vec![
                series(recs, "γ̂", MOTOR[m], |r| f64::from(r.gamma_est[m])),
                series(recs, "true γ = 1 − W", REFERENCE, |r| {
                    1.0 - f64::from(r.w_true[m])
                })
                .dashed(),
            ],
        })
        .collect()
}

fn rpm_panel(recs: &[TickRecord]) -> Panel {
    Panel {
        title: "Motor speeds".into(),
        y_label: "RPM".into(),
        y_range: None,
        series: (0..4)
            .map(|m| {
                series(recs, &format!("motor {}", m + 1), MOTOR[m], |r| {
                    f64::from(r.rpm[m])
                })
            })
            .collect(),
    }
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("–".into(), |x| format!("{x:.digits$}"))
}

fn latency_row(name: &str, l: &LatencySummary) -> String {
    let us = |v: u64| format!("{:.1}", v as f64 / 1e3);
    format!(
        "<tr><td class=l>{name}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
        l.count,
        us(l.p50),
        us(l.p99),
        us(l.p999),
        us(l.max)
    )
}

/// The files report.html links to when they are in the run folder.
const RUN_FILES: [&str; 6] = [
    "report.json",
    "scenario.toml",
    "timeseries.csv",
    "detection_loop.hgrm",
    "control_loop.hgrm",
    "end_to_end.hgrm",
];

/// Write `report.html` into `dir` (report.json, scenario.toml, timeseries.csv and any .hgrm
/// files already there are linked).
pub fn write_report_html(
    dir: &Path,
    report: &Report,
    recs: &[TickRecord],
    curves: &Curves,
) -> Result<()> {
    let mut h = String::with_capacity(1 << 20);
    html_head(&mut h, dir, report);
    faults_table(&mut h, report);
    outcome_line(&mut h, report);
    if report.mode != "inprocess" {
        latency_table(&mut h, report);
    }
    processes_table(&mut h, report);
    notes_list(&mut h, report);
    figures_section(&mut h, report, recs, curves)?;
    h.push_str("</body></html>\n");
    let p = dir.join("report.html");
    std::fs::write(&p, h).with_context(|| format!("writing {}", p.display()))
}

/// Title, the run's mode and status, and links to the files beside it.
fn html_head(h: &mut String, dir: &Path, report: &Report) {
    let _ = write!(
        h,
        "<!DOCTYPE html><html lang=en><head><meta charset=utf-8><title>quadfdi: {0}</title>\
         <style>{STYLE}</style></head><body><h1>Run report: {0}</h1>",
        esc(&report.scenario)
    );
    let status = if report.complete {
        "<span class=ok>complete</span>"
    } else {
        "<span class=bad>INCOMPLETE</span>"
    };
    let _ = write!(
        h,
        "<p>mode <b>{}</b>, seed {}, {:.1} s simulated, {status}.</p>",
        esc(&report.mode),
        report.seed,
        report.duration_s
    );
    let links: Vec<String> = RUN_FILES
        .iter()
        .filter(|f| dir.join(f).exists())
        .map(|f| format!("<a href=\"{f}\">{f}</a>"))
        .collect();
    let _ = write!(h, "<p>Files: {}</p>", links.join(" · "));
}

/// One row per injected fault: detection, isolation, magnitude, kind.
fn faults_table(h: &mut String, report: &Report) {
    h.push_str(
        "<h2>Faults</h2><table><tr><th>motor</th><th class=l>kind</th><th>onset [s]</th>\
         <th>detection time [s]</th><th>isolated motor</th><th>γ true</th><th>γ̂</th>\
         <th>magnitude error [pp]</th><th class=l>kind (FDI)</th><th>classified after [s]</th></tr>",
    );
    for f in &report.faults {
        let det = match f.detection_time_s {
            Some(t) => format!("{t:.3}"),
            None => "<span class=bad>missed</span>".into(),
        };
        let _ = write!(
            h,
            "<tr><td>{}</td><td class=l>{}</td><td>{:.3}</td><td>{det}</td><td>{}</td><td>{:.3}</td>\
             <td>{}</td><td>{}</td><td class=l>{}</td><td>{}</td></tr>",
            f.motor,
            esc(&f.kind),
            f.onset_s,
            if f.isolation_correct {
                f.isolated_motor.to_string()
            } else {
                "<span class=bad>wrong</span>".into()
            },
            f.magnitude_true,
            opt(f.magnitude_est, 3),
            opt(f.magnitude_error_pp, 2),
            match &f.kind_classified {
                Some(k) if *k == f.kind_expected => esc(k),
                Some(k) => format!("<span class=bad>{}</span>", esc(k)),
                None => "–".into(),
            },
            opt(f.classification_time_s, 3)
        );
    }
    if report.faults.is_empty() {
        h.push_str("<tr><td colspan=10 class=l>no fault injected</td></tr>");
    }
    h.push_str("</table>");
}

/// False alarms and how the mission went.
fn outcome_line(h: &mut String, report: &Report) {
    let t = &report.tracking;
    let _ = write!(
        h,
        "<p>False alarms: <b>{}</b>. Tracking: RMS {:.3} m, max {:.3} m; back at the start within \
         {:.3} m: {}{}.</p>",
        report.false_alarms,
        t.pos_rms_m,
        t.pos_max_err_m,
        t.return_error_m,
        match t.outcome() {
            "completed" => "<span class=ok>mission completed</span>",
            "landed" => "<span class=ok>landed</span> (mission not completed)",
            _ => "<span class=bad>mission NOT completed</span>",
        },
        if t.crashed {
            ", <span class=bad>crashed</span>"
        } else {
            ""
        }
    );
}

/// The three loops' latency and the sample accounting (multi-process runs).
fn latency_table(h: &mut String, report: &Report) {
    let l = &report.latency_ns;
    let _ = write!(
        h,
        "<h2>Latency</h2><table><tr><th class=l>stage</th><th>samples</th><th>p50 [µs]</th>\
         <th>p99 [µs]</th><th>p99.9 [µs]</th><th>max [µs]</th></tr>{}{}{}</table>\
         <p>Deadline misses {}; samples sent {}, health received {}, lost {}, rejected {}.</p>",
        latency_row("detection loop", &l.detection_loop),
        latency_row("control loop", &l.control_loop),
        latency_row("end to end", &l.end_to_end),
        report.deadline_misses,
        report.samples.sensor_sent,
        report.samples.health_received,
        report.samples.lost,
        report.samples.rejected
    );
}

/// Each process of a multi-process run: exit, memory, CPU.
fn processes_table(h: &mut String, report: &Report) {
    if report.processes.is_empty() {
        return;
    }
    h.push_str(
        "<h2>Processes</h2><table><tr><th class=l>process</th><th>pid</th><th class=l>exit</th>\
         <th>resident at start [kB]</th><th>at end [kB]</th><th>CPU [% of a core]</th>\
         <th>of it polling [%]</th></tr>",
    );
    for p in &report.processes {
        let (cpu, polling) = p
            .stats
            .as_ref()
            .map_or((0.0, 0.0), |s| (s.cpu_pct(), s.polling_pct()));
        let _ = write!(
            h,
            "<tr><td class=l>{}</td><td>{}</td><td class=l>{}</td><td>{}</td><td>{}</td>\
             <td>{cpu:.1}</td><td>{polling:.1}</td></tr>",
            esc(&p.name),
            p.pid,
            esc(&p.exit),
            p.rss_start_kb,
            p.rss_end_kb
        );
    }
    h.push_str("</table>");
}

fn notes_list(h: &mut String, report: &Report) {
    if report.notes.is_empty() {
        return;
    }
    h.push_str("<h2>Notes</h2><ul>");
    for n in &report.notes {
        let _ = write!(h, "<li>{}</li>", esc(n));
    }
    h.push_str("</ul>");
}

/// The flight modes, then every figure with its number and caption.
fn figures_section(
    h: &mut String,
    report: &Report,
    recs: &[TickRecord],
    curves: &Curves,
) -> Result<()> {
    h.push_str("<h2>Figures</h2>");
    let mode_changes = mode_summary(recs);
    if !mode_changes.is_empty() {
        let _ = write!(h, "<p>Flight modes: {}.</p>", esc(&mode_changes));
    }
    for (i, (svg, caption)) in figures(report, recs, curves)?.iter().enumerate() {
        let _ = write!(
            h,
            "<figure id=fig{}>{svg}<figcaption>Figure {}. {}</figcaption></figure>",
            i + 1,
            i + 1,
            esc(caption)
        );
    }
    Ok(())
}

fn mode_summary(recs: &[TickRecord]) -> String {
    let mut v = Vec::new();
    let mut prev = u8::MAX;
    for r in recs {
        if r.mode != prev {
            prev = r.mode;
            let name = FlightMode::from_u8(r.mode).map_or("?", |m| m.name());
            v.push(format!("{name} from {:.2} s", t_of(r)));
        }
    }
    v.join(", ")
}

/// Write `value` as pretty JSON (with a final newline) to `path`.
pub fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<()> {
    let text = serde_json::to_string_pretty(value)? + "\n";
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

/// Everything of one run beside timeseries.csv (which the scorer writes as the run goes):
/// report.json and report.html.
pub fn write_run(dir: &Path, report: &Report, recs: &[TickRecord], curves: &Curves) -> Result<()> {
    write_json(&dir.join("report.json"), report)?;
    write_report_html(dir, report, recs, curves)
}

/// Write `summary.html`: the Table 5.3 / 5.4 blocks (detection time, isolated motor, false
/// alarms, magnitude error per motor, per condition) for the scenarios named like the thesis
/// matrix, then every run; each cell links to its run's report.html.
pub fn write_summary_html(dir: &Path, reports: &[Report], wall_s: f64, mode: &str) -> Result<()> {
    let mut h = String::with_capacity(1 << 16);
    let _ = write!(
        h,
        "<!DOCTYPE html><html lang=en><head><meta charset=utf-8><title>quadfdi campaign</title>\
         <style>{STYLE}</style></head><body><h1>Campaign summary</h1><p>{} runs, mode {}, \
         {wall_s:.1} s wall time. Files: <a href=\"summary.json\">summary.json</a> · \
         <a href=\"summary.txt\">summary.txt</a></p>",
        reports.len(),
        esc(mode)
    );
    let link =
        |r: &Report, text: &str| format!("<a href=\"{}/report.html\">{text}</a>", esc(&r.scenario));
    for (kind, cond, row) in crate::campaign::thesis_blocks(reports) {
        let _ = write!(
            h,
            "<h2>{kind} LoE, {cond}</h2><table><tr><th class=l>Performance</th><th>Motor 1</th>\
                 <th>Motor 2</th><th>Motor 3</th><th>Motor 4</th></tr>"
        );
        type Cell<'a> = &'a dyn Fn(&Report) -> String;
        let det: Cell = &|r| {
            r.faults
                .first()
                .and_then(|f| f.detection_time_s)
                .map_or("<span class=bad>missed</span>".into(), |t| {
                    format!("{t:.3}")
                })
        };
        let iso: Cell = &|r| {
            r.faults
                .first()
                .map_or("–".into(), |f| f.isolated_motor.to_string())
        };
        let fa: Cell = &|r| {
            if r.false_alarms == 0 {
                "0".into()
            } else {
                format!("<span class=bad>{}</span>", r.false_alarms)
            }
        };
        let mag: Cell = &|r| opt(r.faults.first().and_then(|f| f.magnitude_error_pp), 2);
        for (name, f) in [
            ("Detection Time [s]", det),
            ("Isolated motor", iso),
            ("False Alarm", fa),
            ("Fault Magnitude Error [pp]", mag),
        ] {
            let _ = write!(h, "<tr><td class=l>{name}</td>");
            for r in &row {
                let _ = write!(h, "<td>{}</td>", r.map_or("–".into(), |r| link(r, &f(r))));
            }
            h.push_str("</tr>");
        }
        h.push_str("</table>");
    }
    h.push_str(
        "<h2>Every run</h2><table><tr><th class=l>scenario</th><th>faults detected</th>\
         <th>worst detection [s]</th><th>false alarms</th><th>worst magnitude error [pp]</th>\
         <th>position RMS [m]</th><th>mission</th></tr>",
    );
    for r in reports {
        let row = SummaryRow::from_report(r);
        let _ = write!(
            h,
            "<tr><td class=l>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{:.3}</td><td>{}</td></tr>",
            link(r, &esc(&r.scenario)),
            if row.all_detected {
                format!("{}/{}", r.faults.len(), r.faults.len())
            } else {
                format!(
                    "<span class=bad>{}/{}</span>",
                    r.faults.iter().filter(|f| f.detected).count(),
                    r.faults.len()
                )
            },
            opt(row.detection_time_s, 3),
            row.false_alarms,
            opt(row.magnitude_error_pp, 2),
            row.pos_rms_m,
            if row.flight_ok {
                format!("<span class=ok>{}</span>", row.outcome)
            } else {
                format!("<span class=bad>{}</span>", row.outcome)
            }
        );
    }
    h.push_str("</table></body></html>\n");
    let p = dir.join("summary.html");
    std::fs::write(&p, h).with_context(|| format!("writing {}", p.display()))
}
