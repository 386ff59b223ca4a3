//! What a run and a campaign leave behind — report.html, timeseries.csv, summary.html —
//! checked as a reader would: every link opens a file that exists, every figure has data, and
//! the time series says the same as report.json.

use quadfdi_tests::procs::{bin, domain, out_dir, report, run_monitor, run_with_timeout};
use std::path::Path;
use std::process::Command;
use std::time::Duration;

/// Every `href="…"` / `src="…"` of the page that is not an in-page anchor.
fn links(html: &str) -> Vec<String> {
    let mut v = Vec::new();
    for key in ["href=\"", "src=\""] {
        let mut rest = html;
        while let Some(i) = rest.find(key) {
            rest = &rest[i + key.len()..];
            let end = rest.find('"').expect("closed attribute");
            let target = &rest[..end];
            if !target.starts_with('#') {
                v.push(target.to_string());
            }
        }
    }
    v
}

/// Check a page: links resolve to files beside it, no network, every `<figure>` holds an SVG
/// with at least one line of `min_points` points. Returns the number of figures.
fn check_page(path: &Path, min_points: usize) -> usize {
    let html = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let dir = path.parent().unwrap();
    for l in links(&html) {
        assert!(
            !l.contains("://"),
            "{}: links outside the folder: {l}",
            path.display()
        );
        assert!(
            dir.join(&l).is_file(),
            "{}: links to {l}, which does not exist",
            path.display()
        );
    }
    let figures: Vec<&str> = html.split("<figure").skip(1).collect();
    for (i, f) in figures.iter().enumerate() {
        let f = &f[..f.find("</figure>").expect("closed figure")];
        assert!(f.contains("<svg"), "figure {} has no SVG", i + 1);
        let most = f
            .split("<polyline")
            .skip(1)
            .map(|p| {
                let p = &p[p.find("points=\"").expect("points") + 8..];
                p[..p.find('"').unwrap()].split_whitespace().count()
            })
            .max()
            .unwrap_or(0);
        assert!(
            most >= min_points,
            "{}: figure {} has no line of {min_points} points (longest {most})",
            path.display(),
            i + 1
        );
    }
    figures.len()
}

fn scenario(dir: &Path, name: &str, motor: u8) -> std::path::PathBuf {
    let text = format!(
        "name = \"{name}\"\nduration_s = 14.0\nseed = 5\n\n[mission]\nkind = \"hover\"\ntakeoff_at_s = 1.0\n\n[[fault]]\nmotor = {motor}\nkind = \"step\"\nstart_s = 9.0\neffectiveness = 0.75\n"
    );
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn a_run_report_links_only_existing_files_and_its_figures_and_timeseries_agree_with_report_json() {
    let dir = out_dir("report-html");
    let file = scenario(&dir, "html-m2", 2);
    run_monitor("lockstep", &domain("html"), &file, &dir, &[]);
    let r = report(&dir);
    let n = check_page(&dir.join("report.html"), 20);
    // position, attitude, attitude residuals, rate residuals, health, magnitude, motor speeds,
    // latency percentiles.
    assert_eq!(n, 8, "every figure of a multi-process run is there");
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    for f in ["report.json", "timeseries.csv", "detection_loop.hgrm"] {
        assert!(html.contains(&format!("href=\"{f}\"")), "links {f}");
    }
    assert!(html.contains("Latency by percentile"));

    // The time series: one row per tick, and the first flagged tick on motor 2 is the
    // detection that report.json gives.
    let csv = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (t_col, mask_col, w2_col) = (col("t_s"), col("fault_mask"), col("w_true2"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 14_000, "one row per tick");
    assert!(rows.iter().all(|r| r.len() == header.len()));
    let first_flag = rows
        .iter()
        .find(|r| r[mask_col].parse::<u8>().unwrap() & 0b10 != 0)
        .expect("motor 2 flagged in the time series");
    let onset = rows
        .iter()
        .find(|r| r[w2_col].parse::<f64>().unwrap() < 1.0)
        .unwrap();
    let t = |r: &Vec<&str>| r[t_col].parse::<f64>().unwrap();
    let det = r["faults"][0]["detection_time_s"].as_f64().unwrap();
    assert!(
        (t(first_flag) - t(onset) - det).abs() < 1e-6,
        "csv says {} s after onset, report.json {det} s",
        t(first_flag) - t(onset)
    );
    assert!((t(onset) - 9.0).abs() < 1e-9);
}

#[test]
fn a_campaign_summary_links_every_run_report() {
    let dir = out_dir("summary-html");
    let scen = dir.join("scenarios");
    std::fs::create_dir_all(&scen).unwrap();
    scenario(&scen, "camp-m1", 1);
    scenario(&scen, "camp-m4", 4);
    let out_folder = dir.join("out");
    let mut cmd = Command::new(bin("monitor-proc"));
    cmd.args(["campaign", "--scenarios"])
        .arg(&scen)
        .arg("--out")
        .arg(&out_folder);
    let out = run_with_timeout(cmd, Duration::from_secs(120));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary = out_folder.join("summary.html");
    check_page(&summary, 0);
    let html = std::fs::read_to_string(&summary).unwrap();
    for name in ["camp-m1", "camp-m4"] {
        assert!(
            html.contains(&format!("href=\"{name}/report.html\"")),
            "summary links {name}"
        );
        // In-process: no latency figure, the seven flight figures.
        assert_eq!(
            check_page(&out_folder.join(name).join("report.html"), 100),
            7
        );
    }
}
