//! A Foxglove viewer nobody here wrote the protocol side of — PyPI `websockets` through
//! `examples/python/foxglove_viewer.py`, speaking `foxglove.websocket.v1` — follows a realtime
//! run flown with `run --foxglove`: it is told every channel, subscribes to the health and
//! declaration channels, and receives the FDI's declaration as report.json gives it, with the
//! health sample that made it, within 50 ms of the FDI publishing it (both sides on this
//! host's CLOCK_MONOTONIC).

use quadfdi_tests::machine;
use quadfdi_tests::procs::{domain, free_tcp_port, out_dir, report};
use quadfdi_tests::runs::{hover, start, wait, write};
use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::Duration;

/// Every topic of run.mcap (docs/MCAP.md), served live.
const TOPICS: [&str; 7] = [
    "/command",
    "/fdi/declarations",
    "/flight/mode",
    "/health",
    "/sensor",
    "/tf",
    "/truth",
];

#[test]
fn a_websocket_viewer_receives_the_declaration_live() {
    let _turn = machine::turn();
    let py = quadfdi_tests::python::with(&[("websockets", "websockets==15.0.1")]);
    let dir = out_dir("foxglove-live");
    let fault = "[[fault]]\nmotor = 2\nkind = \"step\"\nstart_s = 3.0\neffectiveness = 0.8\n";
    let file = write(&dir, &hover(6.0, fault));
    let addr = format!("127.0.0.1:{}", free_tcp_port());

    // The viewer first: it keeps trying until the run serves.
    let script =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/python/foxglove_viewer.py");
    let mut viewer = Command::new(&py)
        .arg(&script)
        .args(["--url", &format!("ws://{addr}"), "--json", "--wait", "30"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starting the viewer");
    let dom = domain("foxglove");
    let mut run = start("realtime", &file, &dir, &dom, &["--foxglove", &addr]);
    let mut said = String::new();
    BufReader::new(viewer.stderr.take().unwrap())
        .read_line(&mut said)
        .unwrap();
    assert!(said.starts_with("connected"), "the viewer said: {said}");
    let status = wait(&mut run, Duration::from_secs(60));
    let out = viewer.wait_with_output().unwrap();
    let r = report(&dir);
    assert!(status.success(), "the run: {status:?}\n{r}");
    assert!(out.status.success(), "the viewer received nothing");
    let lines: Vec<Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();

    // What the server said about itself and its channels.
    let summary = &lines.last().unwrap()["summary"];
    assert_eq!(summary["channels"], serde_json::json!(TOPICS));
    assert_eq!(summary["metadata"]["scenario"], r["scenario"]);
    assert_eq!(summary["metadata"]["mode"], "realtime");
    assert!(
        summary["time_messages"].as_u64().unwrap() > 100,
        "{summary}"
    );

    // The health stream, live and whole from the moment the viewer joined.
    let first = summary["first_health_tick"].as_u64().unwrap();
    let last = summary["last_health_tick"].as_u64().unwrap();
    let got = summary["messages"]["/health"].as_u64().unwrap();
    assert!(first < 3000, "joined at tick {first}, after the fault");
    assert!(last >= 5990, "the last health sample heard was tick {last}");
    let lost = r["samples"]["lost"].as_u64().unwrap();
    let span = last - first + 1;
    assert!(
        got + lost >= span,
        "{got} health samples of ticks {first}..={last} ({lost} lost in the run)"
    );

    // The declaration: report.json's, the health sample that made it, on time.
    let d = &r["declarations"][0];
    assert_eq!(d["motor"], 2, "{r}");
    let decls: Vec<&Value> = lines.iter().filter_map(|l| l.get("declaration")).collect();
    assert_eq!(
        decls.len(),
        r["declarations"].as_array().unwrap().len(),
        "{decls:?}"
    );
    let heard = decls[0];
    assert_eq!(heard["motor"], 2);
    assert_eq!(heard["event"], d["event"]);
    assert_eq!(heard["kind"], d["kind"]);
    assert!((heard["t_s"].as_f64().unwrap() - d["t_s"].as_f64().unwrap()).abs() < 1e-9);
    let health = lines
        .iter()
        .find_map(|l| l.get("first_declared_health"))
        .expect("a health sample with the fault mask set");
    assert_eq!(health["fault_mask"], 0b10, "motor 2's bit");
    let t_s = health["tick"].as_f64().unwrap() * 1e-3;
    assert!((t_s - d["t_s"].as_f64().unwrap()).abs() < 1e-9, "{health}");
    // The health JSON carries 7 significant digits, the log the whole f64.
    let gamma = health["gamma"][1].as_f64().unwrap();
    assert!((heard["gamma"].as_f64().unwrap() - gamma).abs() < 1e-6);
    let expected = format!(
        "Motor 2 declared: {}, {:.0} % thrust lost",
        d["kind"].as_str().unwrap(),
        100.0 * gamma
    );
    assert_eq!(heard["message"], expected.as_str());
    let rx = lines
        .iter()
        .find(|l| l.get("declaration").is_some())
        .unwrap()["rx_mono_ns"]
        .as_u64()
        .unwrap();
    let after_ms = (rx as f64 - health["stamp_ns"].as_f64().unwrap()) / 1e6;
    eprintln!("\"{expected}\" reached the viewer {after_ms:.2} ms after the FDI published it");
    assert!(
        (0.0..=50.0).contains(&after_ms),
        "the declaration reached the viewer {after_ms:.1} ms after the FDI published it"
    );

    let notes = r["notes"].to_string();
    assert!(
        notes.contains(&format!("Foxglove on ws://{addr}: 1 viewers (0 refused)"))
            && notes.contains("0 dropped for slow viewers, 0 dropped at the monitor"),
        "{notes}"
    );
}
