//! The real binaries, over real iceoryx2 shared memory, each run under its own domain
//! with a hard timeout.

use monitor_proc::inprocess::{RunOptions, run};
use quadfdi_tests::procs::{bin, domain, out_dir, process, report, run_monitor, run_with_timeout};
use shared_types::Scenario;
use shared_types::encode::encode_all;
use std::process::Command;
use std::time::Duration;

fn scenario_file(dir: &std::path::Path, s: &Scenario) -> std::path::PathBuf {
    let p = dir.join("input.toml");
    std::fs::write(&p, s.to_toml()).unwrap();
    p
}

fn sudden_m3(duration_s: f64) -> Scenario {
    let text = format!(
        "name = \"sudden-m3-lockstep\"\nduration_s = {duration_s:.1}\nseed = 11\n{}\n[[fault]]\nmotor = 3\nkind = \"step\"\nstart_s = 12.0\neffectiveness = 0.8\n",
        monitor_proc::campaign::DISTURBED
    );
    Scenario::from_toml_str(&text, "test").unwrap()
}

/// Zero what legitimately differs between processes and one thread: the clock stamps
/// (`stamp_ns`, `sensor_stamp_ns`, bytes 8..24 of both CommandSample and HealthSample).
fn unstamped<T>(mut bytes: Vec<u8>) -> Vec<u8> {
    for chunk in bytes.chunks_mut(std::mem::size_of::<T>()) {
        chunk[8..24].fill(0);
    }
    bytes
}

fn decode_len<T>(bytes: &[u8]) -> usize {
    bytes.len() / std::mem::size_of::<T>()
}

#[test]
fn a_lockstep_run_detects_exactly_as_the_in_process_run_bit_for_bit() {
    let _turn = quadfdi_tests::machine::turn();
    let s = sudden_m3(16.0);
    let dir = out_dir("lockstep");
    let file = scenario_file(&dir, &s);
    run_monitor(
        "lockstep",
        &domain("ls"),
        &file,
        &dir,
        &["--record-streams"],
    );

    let r = report(&dir);
    let inproc = run(
        &s,
        RunOptions {
            keep_streams: true,
            ..RunOptions::default()
        },
    );
    let f = &r["faults"][0];
    assert_eq!(f["detected"], true);
    assert_eq!(f["isolated_motor"], 3);
    let det = f["detection_time_s"].as_f64().unwrap();
    assert_eq!(
        Some(det),
        inproc.report.faults[0].detection_time_s,
        "same detection tick as in-process"
    );
    assert!(det <= 0.05, "detected after {det} s");
    assert_eq!(r["false_alarms"], 0);
    assert_eq!(r["samples"]["lost"], 0);
    assert_eq!(r["complete"], true);

    // The streams, bit for bit (stamps aside, which only a clock can give).
    let health = std::fs::read(dir.join("health.bin")).unwrap();
    let commands = std::fs::read(dir.join("commands.bin")).unwrap();
    assert_eq!(
        decode_len::<shared_types::HealthSample>(&health),
        s.ticks() as usize
    );
    let want_health = unstamped::<shared_types::HealthSample>(encode_all(&inproc.healths));
    let got_health = unstamped::<shared_types::HealthSample>(health);
    if let Some(i) =
        (0..got_health.len().min(want_health.len())).find(|&i| got_health[i] != want_health[i])
    {
        let n = std::mem::size_of::<shared_types::HealthSample>();
        panic!(
            "HealthSample streams differ first at sample {} (tick {}), byte {} of the layout (docs/LAYOUT.md)",
            i / n,
            i / n,
            i % n
        );
    }
    assert_eq!(got_health.len(), want_health.len());
    let want_cmd = unstamped::<shared_types::CommandSample>(encode_all(&inproc.commands));
    let got_cmd = unstamped::<shared_types::CommandSample>(commands);
    assert_eq!(got_cmd.len(), want_cmd.len());
    assert!(got_cmd == want_cmd, "CommandSample streams differ");
}

/// A realtime run on a shared machine loses samples only when the platform takes a process off
/// the CPU for longer than the stall bound (`STALL_TICKS`): the process then drops the stale
/// backlog on purpose and says so. CI once saw an 18 ms descheduling of the controller. So the test
/// asserts the accounting, which no platform can excuse: every sample is received or reported
/// dropped by the process that stalled, and without a stall nothing is lost.
#[test]
fn a_short_realtime_run_accounts_for_every_sample_and_loses_none_without_a_stall() {
    let _turn = quadfdi_tests::machine::turn();
    let s = Scenario::from_toml_str("name = \"rt-short\"\nduration_s = 4.0\nseed = 3\n[mission]\nkind = \"hover\"\ntakeoff_at_s = 1.0\n", "test").unwrap();
    let dir = out_dir("realtime");
    let file = scenario_file(&dir, &s);
    run_monitor("realtime", &domain("rt"), &file, &dir, &[]);
    let r = report(&dir);
    let (fdi, controller) = (
        &process(&r, "fdi-proc")["stats"],
        &process(&r, "controller-proc")["stats"],
    );
    // Sensor samples a process did not answer: a dropped backlog, or an answer withheld because
    // the process was stopped between taking the sample and answering it.
    let dropped = |p: &serde_json::Value| {
        let lost = p["lost"]["sensor"].as_u64().unwrap();
        assert!(
            lost == 0 || p["stalls"].as_u64().unwrap() > 0,
            "{lost} sensor samples lost without a reported stall: {p}"
        );
        lost + p["withheld"].as_u64().unwrap()
    };
    let (fdi_dropped, controller_dropped) = (dropped(fdi), dropped(controller));
    assert_eq!(r["complete"], true);
    assert_eq!(r["samples"]["sensor_sent"], 4000, "{r}");
    assert_eq!(
        r["samples"]["health_received"].as_u64().unwrap(),
        4000 - fdi_dropped,
        "{r}"
    );
    // The monitor's gaps: ticks without a command, ticks without health.
    assert_eq!(
        r["samples"]["lost"].as_u64().unwrap(),
        controller_dropped + fdi_dropped,
        "{r}"
    );
    assert_eq!(
        r["latency_ns"]["detection_loop"]["count"],
        r["samples"]["health_received"]
    );
    for name in ["detection_loop", "control_loop", "end_to_end"] {
        let hgrm = std::fs::read_to_string(dir.join(format!("{name}.hgrm"))).unwrap();
        assert!(
            hgrm.contains("Percentile") && hgrm.contains("#[Max"),
            "{name}.hgrm"
        );
        assert!(dir.join(format!("{name}.hlog")).exists());
    }
    // The default wake-ups: the FDI polls inside its window (hybrid) and reports what that
    // costs; the controller blocks on the event and polls not at all.
    let wall = fdi["wall_s"].as_f64().unwrap();
    assert!(
        (3.5..6.0).contains(&wall),
        "fdi wall {wall} s for a 4 s run"
    );
    let polling = fdi["polling_s"].as_f64().unwrap();
    assert!(
        polling > 0.0 && polling < 0.5 * wall,
        "fdi polled {polling} s of {wall} s"
    );
    assert!(fdi["cpu_s"].as_f64().unwrap() > 0.0);
    assert_eq!(controller["polling_s"], 0.0, "{controller}");
}

#[test]
fn a_bad_scenario_is_refused_before_any_process_starts() {
    let _turn = quadfdi_tests::machine::turn();
    let dir = out_dir("bad");
    let file = dir.join("bad.toml");
    std::fs::write(
        &file,
        "name = \"bad\"\nduration_s = 5.0\n[[fault]]\nmotor = 5\nkind = \"total\"\nstart_s = 1.0\n",
    )
    .unwrap();
    let mut cmd = Command::new(bin("monitor-proc"));
    cmd.args(["run", "--mode", "realtime", "--quiet"])
        .arg("--scenario")
        .arg(&file)
        .arg("--out")
        .arg(&dir);
    let out = run_with_timeout(cmd, Duration::from_secs(20));
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.toml") && err.contains("fault[0].motor"),
        "{err}"
    );
    assert!(!dir.join("report.json").exists());
}
