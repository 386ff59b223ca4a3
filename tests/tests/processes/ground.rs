//! A ground station nobody here wrote — pymavlink (PyPI), through
//! `examples/python/ground_station.py` — follows a realtime run flown with `run --mavlink`: it
//! hears the vehicle's HEARTBEAT turn critical, W per motor, SYS_STATUS's motor-outputs health
//! bit fall, and the declaration's STATUSTEXT within 50 ms of the health sample that made it
//! (both sides on this host's CLOCK_MONOTONIC).

use quadfdi_tests::machine;
use quadfdi_tests::procs::{domain, free_udp_port, out_dir, report};
use quadfdi_tests::runs::{hover, start, wait, write};
use quadfdi_tests::watch::Declarations;
use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::Duration;

/// MAV_TYPE_QUADROTOR, MAV_STATE_ACTIVE / _CRITICAL, MAV_SEVERITY_CRITICAL,
/// MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS (MAVLink common.xml).
const QUADROTOR: u64 = 2;
const ACTIVE: u64 = 4;
const CRITICAL_STATE: u64 = 5;
const CRITICAL_SEVERITY: u64 = 2;
const MOTOR_OUTPUTS: u64 = 0x8000;

#[test]
fn a_pymavlink_ground_station_hears_the_declaration_within_50_ms() {
    let _turn = machine::turn();
    let py = quadfdi_tests::python::with(&[("pymavlink", "pymavlink==2.4.50")]);
    let dir = out_dir("ground");
    let fault = "[[fault]]\nmotor = 2\nkind = \"step\"\nstart_s = 3.0\neffectiveness = 0.8\n";
    let file = write(&dir, &hover(6.0, fault));
    let addr = format!("127.0.0.1:{}", free_udp_port());

    let script =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/python/ground_station.py");
    let mut gcs = Command::new(&py)
        .arg(&script)
        .args([
            "--listen",
            &format!("udpin:{addr}"),
            "--json",
            "--seconds",
            "60",
            "--idle",
            "2",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starting the ground station");
    let mut said = String::new();
    BufReader::new(gcs.stderr.take().unwrap())
        .read_line(&mut said)
        .unwrap();
    assert!(
        said.starts_with("listening"),
        "the ground station said: {said}"
    );

    let dom = domain("ground");
    let mut health = Declarations::new(&dom);
    let mut run = start("realtime", &file, &dir, &dom, &["--mavlink", &addr]);
    while run.try_wait().unwrap().is_none() {
        health.drain();
        std::thread::sleep(Duration::from_micros(500));
    }
    let status = wait(&mut run, Duration::from_secs(1));
    let out = gcs.wait_with_output().unwrap();
    assert!(out.status.success(), "the ground station heard nothing");
    let r = report(&dir);
    assert!(status.success(), "the run: {status:?}\n{r}");
    let heard: Vec<Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let of = |kind: &str| -> Vec<&Value> {
        heard
            .iter()
            .filter(|m| m["mavpackettype"] == kind)
            .collect()
    };

    // The declaration: report.json's first, the FDI's health sample, the STATUSTEXT.
    let h = health.first.expect("the FDI declared a motor");
    let d = &r["declarations"][0];
    assert_eq!(d["motor"], 2, "{r}");
    let texts = of("STATUSTEXT");
    assert_eq!(texts.len(), 1, "one STATUSTEXT, the declaration: {texts:?}");
    let text = texts[0];
    assert_eq!(text["severity"], CRITICAL_SEVERITY);
    let expected = format!(
        "Motor 2 declared: {}, {:.0} % thrust lost",
        d["kind"].as_str().unwrap(),
        100.0 * h.gamma[1]
    );
    assert_eq!(text["text"], expected.as_str());
    let rx = text["rx_mono_ns"].as_u64().unwrap();
    let after_ms = (rx as f64 - h.stamp_ns as f64) / 1e6;
    eprintln!(
        "STATUSTEXT \"{expected}\" heard {after_ms:.2} ms after the FDI published tick {}",
        h.tick
    );
    assert!(
        (0.0..=50.0).contains(&after_ms),
        "STATUSTEXT heard {after_ms:.1} ms after the FDI published the declaration"
    );

    // The vehicle: heartbeats once a second, active and then critical.
    let beats = of("HEARTBEAT");
    assert!(
        beats.len() >= 5,
        "{} heartbeats in a 6 s flight",
        beats.len()
    );
    assert!(
        beats
            .iter()
            .all(|b| b["type"] == QUADROTOR && b["sysid"] == 1 && b["compid"] == 1)
    );
    assert_eq!(beats[0]["system_status"], ACTIVE);
    assert_eq!(beats.last().unwrap()["system_status"], CRITICAL_STATE);

    // W per motor: the weak one's last value near 0.8, the others near 1.
    let last_w = |m: usize| -> f64 {
        of("NAMED_VALUE_FLOAT")
            .iter()
            .rev()
            .find(|v| v["name"] == format!("W{m}").as_str())
            .unwrap_or_else(|| panic!("no W{m}"))["value"]
            .as_f64()
            .unwrap()
    };
    assert!((0.7..0.9).contains(&last_w(2)), "W2 {}", last_w(2));
    for m in [1, 3, 4] {
        assert!(last_w(m) > 0.95, "W{m} {}", last_w(m));
    }

    // SYS_STATUS: motor outputs present throughout, healthy until the declaration.
    let sys = of("SYS_STATUS");
    let healthy =
        |s: &Value| s["onboard_control_sensors_health"].as_u64().unwrap() & MOTOR_OUTPUTS != 0;
    assert!(
        sys.iter()
            .all(|s| s["onboard_control_sensors_present"].as_u64().unwrap() & MOTOR_OUTPUTS != 0)
    );
    assert!(healthy(sys[0]) && !healthy(sys.last().unwrap()));

    let notes = r["notes"].to_string();
    assert!(
        notes.contains(&format!("MAVLink to {addr}:"))
            && notes.contains("(1 STATUSTEXT), 0 sends failed"),
        "{notes}"
    );
}
