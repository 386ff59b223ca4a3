//! run.mcap (docs/MCAP.md) read by a client nobody here wrote: the MCAP project's own Python
//! reader (PyPI `mcap`, through `examples/python/read_mcap.py`). For each kind of run —
//! in-process, four-process lockstep and realtime, and a replayed flight log — every channel
//! holds as many messages as report.json counts samples, every message carries only its
//! schema's keys, and the declaration messages carry the motor and time report.json gives.
//! The Foxglove layout in the repository names only topics and fields the file has.

use quadfdi_tests::procs::{bin, domain, out_dir, report, run_monitor};
use quadfdi_tests::runs;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// What read_mcap.py printed about `file`.
fn read(file: &Path) -> Value {
    let py = quadfdi_tests::python::with(&[("mcap", "mcap==1.6.0")]);
    let out = Command::new(py)
        .arg(root().join("examples/python/read_mcap.py"))
        .arg(file)
        .output()
        .expect("running read_mcap.py");
    assert!(
        out.status.success(),
        "read_mcap.py failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("read_mcap.py prints JSON")
}

fn count(m: &Value, topic: &str) -> u64 {
    m["counts"][topic].as_u64().unwrap_or(0)
}

/// A 10 s hover with 25 % lost on motor 3 at 6 s.
fn scenario(dir: &Path) -> PathBuf {
    runs::write(
        dir,
        &runs::hover(
            10.0,
            "[[fault]]\nmotor = 3\nkind = \"step\"\nstart_s = 6.0\neffectiveness = 0.75\n",
        ),
    )
}

/// The checks every simulated run's file passes, against its report.json.
fn check_run(dir: &Path) -> Value {
    let r = report(dir);
    let m = read(&dir.join("run.mcap"));
    let ticks = (r["duration_s"].as_f64().unwrap() * 1000.0).round() as u64;
    let samples = &r["samples"];
    assert_eq!(
        count(&m, "/sensor"),
        samples["sensor_sent"].as_u64().unwrap(),
        "{m}"
    );
    assert_eq!(
        count(&m, "/health"),
        samples["health_received"].as_u64().unwrap(),
        "{m}"
    );
    // Every command and truth sample the monitor received: one per tick, but for those a
    // loaded machine made a realtime run lose (report.json `samples.lost`, 0 in-process and in
    // lockstep). A multi-process plant also publishes the truth at t = duration with its
    // closing sample.
    let lost = samples["lost"].as_u64().unwrap();
    let closing = u64::from(r["mode"] != "inprocess");
    let (commands, truth) = (count(&m, "/command"), count(&m, "/truth"));
    assert!(
        commands <= ticks && ticks - commands <= lost,
        "commands {commands}, lost {lost}: {m}"
    );
    assert!(
        truth <= ticks + closing && ticks + closing - truth <= lost,
        "truth {truth}, lost {lost}: {m}"
    );
    assert_eq!(
        count(&m, "/tf"),
        truth + 1,
        "every pose and the static world frame: {m}"
    );
    assert_eq!(
        m["counts"], m["statistics"],
        "the file's statistics agree with what was read"
    );
    assert_eq!(m["unknown_keys"], 0, "{m}");
    assert_eq!(m["out_of_order"], 0, "{m}");
    for (topic, schema, enc) in [
        ("/sensor", "quadfdi.SensorSample", "jsonschema"),
        ("/health", "quadfdi.HealthSample", "jsonschema"),
        ("/tf", "foxglove.FrameTransform", "jsonschema"),
        ("/fdi/declarations", "foxglove.Log", "jsonschema"),
        ("/flight/mode", "foxglove.Log", "jsonschema"),
    ] {
        let s = &m["schemas"][topic];
        assert_eq!(s["schema"], schema, "{topic}: {s}");
        assert_eq!(s["schema_encoding"], enc, "{topic}: {s}");
        assert_eq!(s["message_encoding"], "json", "{topic}: {s}");
    }
    // Declarations: the same motor, time, event and kind as report.json, in order.
    let want = r["declarations"].as_array().unwrap();
    let got = m["declarations"].as_array().unwrap();
    assert!(!want.is_empty(), "the fault was declared: {r}");
    assert_eq!(got.len(), want.len(), "{m}");
    for (g, w) in got.iter().zip(want) {
        assert_eq!(g["motor"], w["motor"]);
        assert_eq!(g["event"], w["event"]);
        assert_eq!(g["kind"], w["kind"]);
        let (gt, wt) = (g["t_s"].as_f64().unwrap(), w["t_s"].as_f64().unwrap());
        assert!(
            (gt - wt).abs() < 1e-9,
            "declaration at {gt} s, report.json {wt} s"
        );
        assert_eq!(
            g["log_time_ns"].as_u64().unwrap(),
            (wt * 1e9).round() as u64
        );
        assert_eq!(
            g["level"], 4,
            "declarations are errors in Foxglove's Log panel"
        );
    }
    let first = &got[0];
    assert_eq!(first["motor"], 3);
    let text = first["message"].as_str().unwrap();
    assert!(text.starts_with("Motor 3 declared: loss"), "{text}");
    let gamma = first["gamma"].as_f64().unwrap();
    assert!((0.05..0.6).contains(&gamma), "γ̂ at the declaration {gamma}");
    let modes: Vec<&str> = m["modes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x["mode"].as_str().unwrap())
        .collect();
    assert_eq!(modes.first(), Some(&"disarmed"), "{modes:?}");
    assert!(modes.contains(&"takeoff") && modes.len() >= 3, "{modes:?}");
    m
}

#[test]
fn an_in_process_run_records_every_stream_and_its_declarations() {
    let dir = out_dir("mcap-inprocess");
    let file = scenario(&dir);
    run_monitor("inprocess", &domain("mci"), &file, &dir, &["--mcap"]);
    let m = check_run(&dir);
    check_layout(&m);
}

#[test]
fn four_process_runs_record_the_same_channels() {
    let _turn = quadfdi_tests::machine::turn();
    for mode in ["lockstep", "realtime"] {
        let dir = out_dir(&format!("mcap-{mode}"));
        let file = scenario(&dir);
        run_monitor(
            mode,
            &domain(&format!("mc{}", &mode[..1])),
            &file,
            &dir,
            &["--mcap"],
        );
        let m = check_run(&dir);
        if mode == "lockstep" {
            assert_eq!(report(&dir)["samples"]["lost"], 0, "lockstep loses nothing");
        }
        assert!(count(&m, "/health") > 9_000, "{mode}: {m}");
    }
}

#[test]
fn a_replayed_log_records_its_samples_health_and_declarations() {
    let dir = out_dir("mcap-replay");
    let file = scenario(&dir);
    run_monitor("inprocess", &domain("mcr"), &file, &dir, &["--flight-log"]);
    let out = dir.join("replay");
    let st = Command::new(bin("monitor-proc"))
        .args(["replay", "--mcap", "--log"])
        .arg(dir.join("flight.csv"))
        .arg("--scenario")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success());
    let r = report(&out);
    let m = read(&out.join("run.mcap"));
    let rows = r["samples"].as_u64().unwrap();
    assert_eq!(count(&m, "/sensor"), rows, "{m}");
    assert_eq!(count(&m, "/health"), rows, "{m}");
    assert_eq!(count(&m, "/truth"), 0, "a log has no truth: {m}");
    assert_eq!(
        count(&m, "/tf"),
        rows + 1,
        "the pose from the log's attitude: {m}"
    );
    assert_eq!(m["unknown_keys"], 0, "{m}");
    let want = r["declarations"].as_array().unwrap();
    let got = m["declarations"].as_array().unwrap();
    assert!(!want.is_empty(), "{r}");
    assert_eq!(got.len(), want.len(), "{m}");
    for (g, w) in got.iter().zip(want) {
        assert_eq!(g["motor"], w["motor"]);
        assert_eq!(g["kind"], w["kind"]);
        assert!((g["t_s"].as_f64().unwrap() - w["t_s"].as_f64().unwrap()).abs() < 1e-9);
        assert!((g["gamma"].as_f64().unwrap() - w["gamma"].as_f64().unwrap()).abs() < 1e-12);
    }
}

/// Every plot path and topic of the Foxglove layout is a topic of the file with that field in
/// its schema.
fn check_layout(m: &Value) {
    let path = root().join("examples/foxglove/quadfdi.json");
    let text = std::fs::read_to_string(&path).expect("the layout file");
    let layout: Value = serde_json::from_str(&text).expect("the layout is JSON");
    let panels = layout["configById"].as_object().expect("configById");
    let mut plots = 0;
    for (id, cfg) in panels {
        for p in cfg["paths"].as_array().into_iter().flatten() {
            let value = p["value"].as_str().unwrap();
            let (topic, rest) = value.split_once('.').expect("topic.field");
            let field = rest.split(['[', '.']).next().unwrap();
            let props = m["schemas"][topic]["properties"]
                .as_array()
                .unwrap_or_else(|| panic!("{id}: no topic {topic} in run.mcap"));
            assert!(
                props.iter().any(|x| x == field),
                "{id}: {topic} has no field {field}"
            );
            plots += 1;
        }
        if let Some(t) = cfg["topicToRender"].as_str() {
            assert!(m["schemas"][t].is_object(), "{id}: no topic {t}");
        }
    }
    assert!(
        plots >= 12,
        "position, residuals and W plotted ({plots} paths)"
    );
}
