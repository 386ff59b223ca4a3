//! Another tool reads the live HealthSamples — `examples/python/health_monitor.py`,
//! through iceoryx2's own Python binding, against a real four-process realtime run.
//!
//! The interpreter comes from [`quadfdi_tests::python::with`]: it installs the binding on first
//! use, so the test always runs.

use quadfdi_tests::machine;
use quadfdi_tests::procs::{domain, out_dir, report};
use quadfdi_tests::runs;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::Duration;

#[test]
fn the_python_example_reads_the_same_detection_as_report_json() {
    let _turn = machine::turn();
    let py = quadfdi_tests::python::with(&[("iceoryx2", "iceoryx2==0.10.0")]);
    let script =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/python/health_monitor.py");
    let dir = out_dir("python");
    let dom = domain("py");
    let file = runs::write(
        &dir,
        &runs::hover(
            10.0,
            "[[fault]]\nmotor = 3\nkind = \"step\"\nstart_s = 6.0\neffectiveness = 0.75\n",
        ),
    );
    // The reader first (it waits for the service), then the run.
    let reader = Command::new(&py)
        .arg(&script)
        .args(["--domain", &dom, "--wait", "60"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starting the Python example");
    let mut run = runs::start("realtime", &file, &dir, &dom, &[]);
    let st = runs::wait(&mut run, Duration::from_secs(90));
    assert!(st.success(), "the run failed: {st}");
    let out = reader.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "the Python example failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r = report(&dir);
    let f = &r["faults"][0];
    let expected = f["onset_s"].as_f64().unwrap() + f["detection_time_s"].as_f64().unwrap();
    let detections: Vec<&str> = stdout
        .lines()
        .filter(|l| l.starts_with("detected"))
        .collect();
    assert_eq!(detections.len(), 1, "one declaration:\n{stdout}");
    let expected_line = format!("detected motor {} at t = {expected:.3} s", f["motor"]);
    assert!(
        detections[0].starts_with(&expected_line),
        "Python printed '{}', report.json says '{expected_line}'",
        detections[0]
    );
    // The reader subscribes when it finds the service, which the run creates as it starts: it
    // may join a few ticks into the flight (no history), never miss one after it joined.
    let summary = stdout
        .lines()
        .find_map(|l| l.strip_prefix("samples "))
        .unwrap_or_else(|| panic!("no summary line:\n{stdout}"));
    let (first, last) = ticks_read(summary);
    let onset_tick = (f["onset_s"].as_f64().unwrap() * 1000.0).round() as u64;
    assert_eq!(last, 9999, "the run's last health sample read:\n{stdout}");
    assert!(first < onset_tick, "joined before the fault:\n{stdout}");
    // Ticks the FDI itself never answered (a starved machine stalls it and it drops the stale
    // samples: the monitor misses them too) are the only gaps allowed.
    let unanswered = 10_000 - r["samples"]["health_received"].as_u64().unwrap();
    let read = number_before(summary, ",");
    let missing = number_before(summary.split("missing ticks ").nth(1).unwrap_or(""), ",");
    assert_eq!(read + missing, last - first + 1, "{summary}");
    assert!(
        missing <= unanswered && summary.contains("wrong layout 0,"),
        "every health sample the FDI published after joining read ({missing} missing, the FDI \
         left {unanswered} ticks unanswered):\n{stdout}"
    );
}

/// The number at the start of `text`, up to `end`.
fn number_before(text: &str, end: &str) -> u64 {
    let v = text.split(end).next().unwrap_or("").trim();
    v.parse()
        .unwrap_or_else(|e| panic!("'{v}' in '{text}': {e}"))
}

/// The reader's `ticks A..B` from its summary line.
fn ticks_read(summary: &str) -> (u64, u64) {
    let range = summary
        .split("ticks ")
        .last()
        .and_then(|r| r.split_once(".."))
        .unwrap_or_else(|| panic!("no tick range in '{summary}'"));
    let parse = |v: &str| {
        v.trim()
            .parse::<u64>()
            .unwrap_or_else(|e| panic!("'{v}': {e}"))
    };
    (parse(range.0), parse(range.1))
}
