//! Break something in a real multi-process run and check what the others did.

use nix::sys::signal::Signal;
use quadfdi_tests::procs::{bin, domain, out_dir, process, report};
use quadfdi_tests::runs::{hover, start, wait, write};
use quadfdi_tests::signals::{gone_within, pids, send, wait_for};
use quadfdi_tests::watch::Ticks;

use shared_types::Scenario;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[test]
fn when_the_fdi_dies_mid_flight_the_vehicle_flies_on_and_the_report_says_so() {
    let _turn = quadfdi_tests::machine::turn();
    let dir = out_dir("fdi-dies");
    let file = write(&dir, &hover(7.0, ""));
    let dom = domain("fdidies");
    let mut ticks = Ticks::new(&dom);
    let seed = Instant::now().elapsed().subsec_nanos() ^ std::process::id();
    let mut run = start("realtime", &file, &dir, &dom, &[]);
    let fdi = wait_for("fdi-proc", &dom, 5000);
    // A random tick after take-off (1 s): 3.0–4.0 s.
    ticks.wait_tick(3000 + u64::from(seed % 1000), 30.0);
    send(fdi, Signal::SIGKILL);
    let st = wait(&mut run, Duration::from_secs(30));
    assert!(
        !st.success(),
        "a dead process makes the launcher exit non-zero"
    );
    let r = report(&dir);
    assert_eq!(r["complete"], true, "the flight itself ran to its end: {r}");
    let fdi_rep = process(&r, "fdi-proc");
    assert_eq!(fdi_rep["exit"], "killed by signal 9");
    let died_at = fdi_rep["ended_at_s"].as_f64().unwrap();
    assert!(died_at > 2.0 && died_at < 6.0, "died at {died_at}");
    assert!(
        r["notes"].to_string().contains("fdi-proc"),
        "{}",
        r["notes"]
    );
    assert!(
        r["tracking"]["mission_completed"].as_bool().unwrap(),
        "the controller kept flying: {}",
        r["tracking"]
    );
    assert_eq!(r["tracking"]["crashed"], false);
    for p in ["plant-proc", "controller-proc"] {
        assert_eq!(process(&r, p)["exit"], "exit code 0", "{p} ended cleanly");
    }
}

#[test]
fn when_the_plant_dies_the_others_stop_within_a_second() {
    let _turn = quadfdi_tests::machine::turn();
    let dir = out_dir("plant-dies");
    let file = write(&dir, &hover(20.0, ""));
    let dom = domain("plantdies");
    let mut ticks = Ticks::new(&dom);
    let mut run = start("realtime", &file, &dir, &dom, &[]);
    let plant = wait_for("plant-proc", &dom, 5000);
    ticks.wait_tick(2500, 30.0);
    send(plant, Signal::SIGKILL);
    let killed = Instant::now();
    let st = wait(&mut run, Duration::from_secs(10));
    let took = killed.elapsed();
    assert!(!st.success());
    assert!(
        took < Duration::from_millis(1500),
        "the launcher took {took:?} to stop"
    );
    assert!(gone_within("controller-proc", &dom, 100) && gone_within("fdi-proc", &dom, 100));
    let r = report(&dir);
    assert_eq!(r["complete"], false);
    assert!(
        r["notes"].to_string().contains("plant-proc"),
        "{}",
        r["notes"]
    );
}

#[test]
fn after_every_process_is_killed_the_next_run_in_that_domain_needs_no_clean_up() {
    let _turn = quadfdi_tests::machine::turn();
    let dir = out_dir("stale");
    let file = write(&dir, &hover(30.0, ""));
    let dom = domain("stale");
    let mut ticks = Ticks::new(&dom);
    let mut run = start("realtime", &file, &dir, &dom, &[]);
    wait_for("plant-proc", &dom, 5000);
    ticks.wait_tick(1500, 30.0);
    drop(ticks);
    for name in ["monitor-proc", "plant-proc", "controller-proc", "fdi-proc"] {
        for p in pids(name, &dom) {
            send(p, Signal::SIGKILL);
        }
    }
    let _ = run.wait();
    for name in ["plant-proc", "controller-proc", "fdi-proc"] {
        assert!(gone_within(name, &dom, 2000), "{name} survived SIGKILL");
    }
    // Same domain, straight away, no manual clean-up.
    let dir2 = out_dir("stale2");
    let file2 = write(&dir2, &hover(3.0, ""));
    let mut again = start("lockstep", &file2, &dir2, &dom, &[]);
    let st = wait(&mut again, Duration::from_secs(60));
    assert!(
        st.success(),
        "the run after the crash failed: {:?}",
        std::fs::read_to_string(dir2.join("report.json"))
    );
    assert_eq!(report(&dir2)["complete"], true);
}

#[test]
fn two_runs_at_once_under_different_domains_do_not_see_each_other() {
    let _turn = quadfdi_tests::machine::turn();
    let fault = |m: u8| {
        format!("[[fault]]\nmotor = {m}\nkind = \"step\"\nstart_s = 6.0\neffectiveness = 0.75\n")
    };
    let (d2, d4) = (out_dir("par2"), out_dir("par4"));
    let (f2, f4) = (
        write(&d2, &hover(9.0, &fault(2))),
        write(&d4, &hover(9.0, &fault(4))),
    );
    let mut a = start("lockstep", &f2, &d2, &domain("par2"), &[]);
    let mut b = start("lockstep", &f4, &d4, &domain("par4"), &[]);
    assert!(wait(&mut a, Duration::from_secs(90)).success());
    assert!(wait(&mut b, Duration::from_secs(90)).success());
    for (d, m) in [(&d2, 2), (&d4, 4)] {
        let r = report(d);
        assert_eq!(r["faults"][0]["isolated_motor"], m, "{r}");
        assert_eq!(r["false_alarms"], 0);
        assert_eq!(r["samples"]["lost"], 0);
        assert_eq!(
            r["samples"]["sensor_sent"], 9000,
            "each monitor saw exactly its own run"
        );
    }
}

#[test]
fn glitched_sensor_samples_are_rejected_counted_and_change_nothing() {
    let _turn = quadfdi_tests::machine::turn();
    let text = format!(
        "{}[[fault]]\nmotor = 3\nkind = \"step\"\nstart_s = 5.0\neffectiveness = 0.8\n",
        hover(8.0, "")
    );
    let dir = out_dir("glitch");
    let file = write(&dir, &text);
    let mut run = start(
        "lockstep",
        &file,
        &dir,
        &domain("glitch"),
        &["--plant-arg=--glitch-ticks=3000,5010,6000"],
    );
    assert!(wait(&mut run, Duration::from_secs(60)).success());
    let r = report(&dir);
    assert_eq!(
        r["samples"]["rejected"], 6,
        "three glitches, rejected by the controller and by the FDI: {r}"
    );
    assert_eq!(r["faults"][0]["isolated_motor"], 3);
    assert_eq!(r["false_alarms"], 0);
    // A glitch 10 ms after onset does not delay the detection beyond what a clean run gives.
    let clean = monitor_proc::inprocess::run(
        &Scenario::from_toml_str(&text, "t").unwrap(),
        Default::default(),
    )
    .report;
    let (det, clean_det) = (
        r["faults"][0]["detection_time_s"].as_f64().unwrap(),
        clean.faults[0].detection_time_s.unwrap(),
    );
    assert!(
        det <= clean_det + 0.002,
        "detection {det} vs clean {clean_det}"
    );
}

#[test]
fn an_fdi_restarted_by_hand_rejoins_the_flight_and_detects_a_later_fault() {
    let _turn = quadfdi_tests::machine::turn();
    let fault = "[[fault]]\nmotor = 2\nkind = \"step\"\nstart_s = 10.0\neffectiveness = 0.8\n";
    let dir = out_dir("restart");
    let file = write(&dir, &hover(12.0, fault));
    let dom = domain("restart");
    let mut ticks = Ticks::new(&dom);
    let mut run = start("realtime", &file, &dir, &dom, &[]);
    let fdi = wait_for("fdi-proc", &dom, 5000);
    ticks.wait_tick(3000, 30.0);
    send(fdi, Signal::SIGKILL);
    ticks.wait_tick(3500, 30.0);
    let mut again = Command::new(bin("fdi-proc"))
        .args(["--domain", &dom, "--mode", "realtime"])
        .arg("--scenario")
        .arg(&file)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let _ = wait(&mut run, Duration::from_secs(40));
    assert!(
        again.wait().unwrap().success(),
        "the restarted FDI ends cleanly at the end of the run"
    );
    let r = report(&dir);
    assert_eq!(r["complete"], true, "{r}");
    assert_eq!(r["false_alarms"], 0, "no false alarm after rejoining: {r}");
    let f = &r["faults"][0];
    assert_eq!(
        f["isolated_motor"], 2,
        "the fault 6 s after the restart was found: {r}"
    );
    assert!(f["detection_time_s"].as_f64().unwrap() <= 0.15);
    let died = process(&r, "fdi-proc")["ended_at_s"].as_f64().unwrap();
    assert!(
        died > 2.5 && died < 4.0,
        "the first FDI died in flight, at {died} s"
    );
}

#[test]
fn when_the_monitor_dies_the_three_flight_processes_fly_on_to_the_end() {
    let _turn = quadfdi_tests::machine::turn();
    let dir = out_dir("monitor-dies");
    let file = write(&dir, &hover(6.0, ""));
    let dom = domain("mondies");
    let mut ticks = Ticks::new(&dom);
    let mut run = start("realtime", &file, &dir, &dom, &[]);
    let mon = wait_for("monitor-proc", &dom, 5000);
    ticks.wait_tick(2000, 30.0);
    send(mon, Signal::SIGKILL);
    let _ = run.wait();
    // Nobody depends on the monitor: the plant keeps its clock to the last tick...
    ticks.wait_tick(5999, 15.0);
    // ...and the three end by themselves at the end of the scenario.
    for name in ["plant-proc", "controller-proc", "fdi-proc"] {
        assert!(
            gone_within(name, &dom, 5000),
            "{name} did not finish after the monitor died"
        );
    }
}
