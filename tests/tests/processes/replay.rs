//! Replay runs the FDI library fdi-proc runs: a flight log recorded from a simulated run
//! (docs/LOG.md) replays into that run's own HealthSamples, bit for bit — in-process, and from
//! the four-process lockstep run's flight.csv against the health.bin fdi-proc published.

use monitor_proc::flightlog;
use monitor_proc::inprocess::{RunOptions, run};
use monitor_proc::replay::{self, ReplayVehicle};
use quadfdi_tests::procs::{bin, domain, out_dir, report, run_monitor};
use shared_types::{HealthSample, Scenario, TICK_S};
use std::process::Command;

fn loss_on(motor: u8, start_s: f64, duration_s: f64, seed: u64) -> Scenario {
    let text = format!(
        "name = \"replay-m{motor}\"\nduration_s = {duration_s:.1}\nseed = {seed}\n{}\n[[fault]]\nmotor = {motor}\nkind = \"step\"\nstart_s = {start_s:.1}\neffectiveness = 0.75\n",
        monitor_proc::campaign::DISTURBED
    );
    Scenario::from_toml_str(&text, "test").unwrap()
}

fn vehicle_of(s: &Scenario) -> ReplayVehicle {
    ReplayVehicle {
        model: s.autopilot_params(),
        rate_hz: 1.0 / TICK_S,
        source: "test".into(),
        cfg: Default::default(),
    }
}

/// HealthSample bytes with the clock stamps zeroed (a log carries no clock).
fn unstamped(mut bytes: Vec<u8>) -> Vec<u8> {
    for chunk in bytes.chunks_mut(std::mem::size_of::<HealthSample>()) {
        chunk[8..24].fill(0);
    }
    bytes
}

#[test]
fn an_in_process_run_replays_into_its_own_health_samples() {
    let s = loss_on(4, 9.0, 14.0, 77);
    let dir = out_dir("replay-inprocess");
    let log = dir.join("flight.csv");
    let flown = run(
        &s,
        RunOptions {
            keep_streams: true,
            flight_log: Some(log.clone()),
            ..RunOptions::default()
        },
    );
    let v = flightlog::LogVehicle {
        model: s.autopilot_params(),
        rate_hz: 1.0 / TICK_S,
    };
    let rows = flightlog::read(&log, &v).unwrap();
    assert_eq!(rows.len(), flown.healths.len());
    let replay::Replayed {
        healths: replayed,
        rejected,
        ..
    } = replay::fdi_over(
        &rows,
        s.autopilot_params(),
        fdi_proc::rate::Rate::THESIS,
        Default::default(),
    );
    assert_eq!(rejected, 0);
    if let Some(k) = (0..rows.len()).find(|&k| replayed[k] != flown.healths[k]) {
        panic!(
            "tick {k} differs:\nreplayed {:?}\nflown    {:?}",
            replayed[k], flown.healths[k]
        );
    }
    // And what replay reports is what the run scored.
    let out = dir.join("replay");
    let r = replay::replay_file(&log, &vehicle_of(&s), &out, replay::Extras::default()).unwrap();
    let fault = &flown.report.faults[0];
    let first = &r.declarations[0];
    assert_eq!(first.motor, 4, "{r:?}");
    let detected_at = fault.onset_s + fault.detection_time_s.unwrap();
    assert!(
        (first.t_s - detected_at).abs() < 1e-9,
        "{} vs {detected_at}",
        first.t_s
    );
    assert!(
        first.t_s - 9.0 <= 0.05,
        "declared {} s after onset",
        first.t_s - 9.0
    );
    assert!((r.end.gamma[3] - 0.25).abs() < 0.03, "γ̂ {}", r.end.gamma[3]);
    for f in ["report.json", "report.html", "replay.csv", "health.bin"] {
        assert!(out.join(f).exists(), "{f}");
    }
}

#[test]
fn a_lockstep_runs_flight_log_replays_into_what_fdi_proc_published() {
    let _turn = quadfdi_tests::machine::turn();
    let s = loss_on(1, 7.0, 10.0, 31);
    let dir = out_dir("replay-lockstep");
    let file = dir.join("input.toml");
    std::fs::write(&file, s.to_toml()).unwrap();
    run_monitor(
        "lockstep",
        &domain("rpl"),
        &file,
        &dir,
        &["--record-streams", "--flight-log"],
    );
    assert_eq!(report(&dir)["complete"], true);
    let published = std::fs::read(dir.join("health.bin")).unwrap();

    // The command line, as a user runs it.
    let out = dir.join("replay");
    let st = Command::new(bin("monitor-proc"))
        .arg("replay")
        .arg("--log")
        .arg(dir.join("flight.csv"))
        .arg("--scenario")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success());
    let replayed = std::fs::read(out.join("health.bin")).unwrap();
    assert_eq!(replayed.len(), published.len());
    assert!(
        unstamped(replayed) == unstamped(published),
        "replayed HealthSamples differ from fdi-proc's"
    );
    let r = report(&out);
    assert_eq!(r["declarations"][0]["motor"], 1, "{r}");
    // A folder of logs gives one summary line per log.
    let folder = dir.join("logs");
    std::fs::create_dir_all(folder.join("b")).unwrap();
    std::fs::copy(dir.join("flight.csv"), folder.join("a.csv")).unwrap();
    std::fs::copy(dir.join("flight.csv"), folder.join("b/c.csv")).unwrap();
    let many = replay::replay_all(
        &folder,
        None,
        &vehicle_of(&s),
        &dir.join("many"),
        replay::Extras::default(),
    )
    .unwrap();
    assert_eq!(many.reports.len(), 2);
    assert!(
        many.confusion.is_none(),
        "an unlabelled folder has no matrix"
    );
    let summary = std::fs::read_to_string(dir.join("many/summary.txt")).unwrap();
    assert_eq!(
        summary
            .lines()
            .filter(|l| l.contains("motor 1 loss"))
            .count(),
        2,
        "{summary}"
    );
}
