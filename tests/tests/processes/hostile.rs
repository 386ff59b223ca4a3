//! One writer per stream, and samples that must prove they belong: a stray publisher is refused
//! by the transport, a second run on a live domain is refused before it opens anything (and the
//! first flies on), hostile samples — NaN, infinite, far-future, past, duplicate, another layout —
//! published into a run are refused by every receiver and change nothing, the validators survive
//! any bytes, and a run's shared memory is its owner's.

use proptest::prelude::*;
use quadfdi_tests::procs::{bin, domain, out_dir, process, report, run_with_timeout};
use quadfdi_tests::runs::{hover, start, wait, write};
use quadfdi_tests::watch::Ticks;
use shared_types::sequence::{Reject, Sequence};
use shared_types::services::Stream;
use shared_types::transport::{Delivery, Transport};
use shared_types::{CommandSample, HealthSample, SensorSample, TruthSample};
use std::process::Command;
use std::time::Duration;

const FAULT: &str = "[[fault]]\nmotor = 2\nkind = \"step\"\nstart_s = 4.0\neffectiveness = 0.75\n";

fn assert_clean_flight(r: &serde_json::Value) {
    assert_eq!(r["complete"], true, "{r}");
    assert_eq!(r["false_alarms"], 0, "{r}");
    let f = &r["faults"][0];
    assert_eq!(f["detected"], true, "{f}");
    assert_eq!(f["isolated_motor"], 2, "{f}");
    let t = f["detection_time_s"].as_f64().unwrap();
    assert!(t < 0.05, "detected after {t} s");
}

#[test]
fn a_second_writer_on_any_flight_stream_is_refused_and_the_flight_goes_on() {
    let _turn = quadfdi_tests::machine::turn();
    let dir = out_dir("stray");
    let file = write(&dir, &hover(8.0, FAULT));
    let dom = domain("stray");
    let mut ticks = Ticks::new(&dom);
    let mut run = start("realtime", &file, &dir, &dom, &[]);
    ticks.wait_tick(2000, 30.0);
    let t = Transport::new("stray", &dom).expect("a tool may join the domain");
    let errors = [
        t.outbox::<SensorSample>(Stream::Sensor, Delivery::Drop)
            .err(),
        t.outbox::<CommandSample>(Stream::Command, Delivery::Drop)
            .err(),
        t.outbox::<HealthSample>(Stream::Health, Delivery::Drop)
            .err(),
        t.outbox::<TruthSample>(Stream::Truth, Delivery::Drop).err(),
    ];
    for (e, leaf) in errors.iter().zip(["sensor", "command", "health", "truth"]) {
        let e = e
            .as_ref()
            .unwrap_or_else(|| panic!("a second {leaf} writer was allowed"));
        let msg = e.to_string();
        assert!(
            msg.contains(&format!("quadfdi/{dom}/{leaf}")) && msg.contains("one writer"),
            "{msg}"
        );
    }
    // Readers are welcome.
    assert!(t.inbox::<HealthSample>(Stream::Health, 16).is_ok());
    drop(t);
    let st = wait(&mut run, Duration::from_secs(60));
    assert!(st.success(), "the run: {st}");
    assert_clean_flight(&report(&dir));
}

#[test]
fn a_second_run_on_a_live_domain_is_refused_and_the_first_flies_on() {
    let _turn = quadfdi_tests::machine::turn();
    let dir = out_dir("second-a");
    let file = write(&dir, &hover(8.0, FAULT));
    let dom = domain("second");
    let mut ticks = Ticks::new(&dom);
    let mut first = start("realtime", &file, &dir, &dom, &[]);
    ticks.wait_tick(1500, 30.0);
    let dir_b = out_dir("second-b");
    let mut cmd = Command::new(bin("monitor-proc"));
    cmd.args(["run", "--quiet", "--domain", &dom])
        .arg("--scenario")
        .arg(&file)
        .arg("--out")
        .arg(&dir_b);
    let out = run_with_timeout(cmd, Duration::from_secs(30));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "refused as bad input:\n{err}");
    assert!(
        err.contains(&format!("domain '{dom}' is in use")) && err.contains("pid"),
        "names the live run:\n{err}"
    );
    assert!(!dir_b.join("report.json").exists(), "nothing was flown");
    let st = wait(&mut first, Duration::from_secs(60));
    assert!(st.success(), "the first run: {st}");
    let r = report(&dir);
    assert_clean_flight(&r);
    assert_eq!(
        r["samples"]["rejected"], 0,
        "the first run saw nothing of the second"
    );
}

/// Every hostile kind, twice, around the fault's onset (tick 4000).
const INJECT: &str = "--plant-arg=--inject=future@3990,past@3991,duplicate@3992,nan@3993,inf@3994,layout@3995,future@4005,past@4006,duplicate@4007,nan@4008,inf@4009,layout@4010";

#[test]
fn hostile_samples_in_a_lockstep_run_are_refused_and_change_nothing() {
    let _turn = quadfdi_tests::machine::turn();
    let run_one = |tag: &str, extra: &[&str]| {
        let dir = out_dir(tag);
        let file = write(&dir, &hover(8.0, FAULT));
        let mut run = start("lockstep", &file, &dir, &domain(tag), extra);
        let st = wait(&mut run, Duration::from_secs(90));
        assert!(st.success(), "{tag}: {st}");
        report(&dir)
    };
    let clean = run_one("hostile-clean", &[]);
    let hostile = run_one("hostile", &[INJECT]);
    assert_clean_flight(&hostile);
    // Lockstep is deterministic: the same flight, to the bit (but for the wall clock).
    let ticks_only = |r: &serde_json::Value| {
        let mut f = r["faults"].clone();
        for x in f.as_array_mut().unwrap() {
            let x = x.as_object_mut().unwrap();
            x.retain(|k, _| !k.ends_with("_wall_s"));
        }
        f
    };
    assert_eq!(
        ticks_only(&hostile),
        ticks_only(&clean),
        "faults differ from the clean run"
    );
    for key in ["false_alarms", "tracking", "declarations"] {
        assert_eq!(hostile[key], clean[key], "{key} differs from the clean run");
    }
    assert_eq!(hostile["deadline_misses"], 0);
    assert_eq!(hostile["samples"]["lost"], 0);
    // Each reader of the sensor stream refused each hostile sample, for its reason.
    for p in hostile["processes"].as_array().unwrap() {
        if p["name"] == "plant-proc" {
            continue;
        }
        let r = &p["stats"]["rejected"]["sensor"];
        let want = [
            ("far_future", 2),
            ("past", 2),
            ("duplicate", 2),
            ("non_finite", 4),
            ("layout_version", 2),
        ];
        for (k, n) in want {
            assert_eq!(r[k], n, "{}: {k} in {r}", p["name"]);
        }
    }
    let by_monitor = &hostile["samples"]["refused_by_monitor"]["sensor"];
    assert_eq!(by_monitor["far_future"], 2, "{by_monitor}");
}

#[test]
fn a_stalled_fdi_drops_its_backlog_and_the_report_times_the_detection_on_the_wall_clock() {
    use nix::sys::signal::Signal;
    use quadfdi_tests::signals::{send, wait_for};
    let _turn = quadfdi_tests::machine::turn();
    let dir = out_dir("stall");
    let file = write(&dir, &hover(10.0, FAULT));
    let dom = domain("stall");
    let mut ticks = Ticks::new(&dom);
    let mut run = start("realtime", &file, &dir, &dom, &[]);
    let fdi = wait_for("fdi-proc", &dom, 5000);
    ticks.wait_tick(3500, 30.0);
    send(fdi, Signal::SIGSTOP);
    std::thread::sleep(Duration::from_secs(2));
    send(fdi, Signal::SIGCONT);
    let st = wait(&mut run, Duration::from_secs(60));
    assert!(st.success(), "{st}");
    let r = report(&dir);
    assert_eq!(r["false_alarms"], 0, "no decision on stale samples: {r}");
    let f = &r["faults"][0];
    assert_eq!(f["isolated_motor"], 2, "{f}");
    let ticks_s = f["detection_time_s"].as_f64().unwrap();
    let wall_s = f["detection_wall_s"].as_f64().unwrap();
    // Declared only after the stall (about 1.5 s after the onset, at 4 s), and the report says so
    // on both clocks.
    assert!(
        ticks_s > 1.0 && (wall_s - ticks_s).abs() < 0.1,
        "ticks {ticks_s} s, wall {wall_s} s"
    );
    assert!(f["reaction_wall_s"].as_f64().unwrap() >= wall_s);
    let fdi_rep = process(&r, "fdi-proc");
    // The 2 s stop is one stall whose backlog was dropped, not answered; a loaded machine may
    // add a short stall of its own (seen with three compilers beside the suite), so at least one.
    let stats = &fdi_rep["stats"];
    assert!(stats["stalls"].as_u64().unwrap() >= 1, "{fdi_rep}");
    assert!(
        stats["lost"]["sensor"].as_u64().unwrap() >= 1500,
        "the backlog dropped: {fdi_rep}"
    );
    let max_ms = r["latency_ns"]["detection_loop"]["max"].as_u64().unwrap() as f64 * 1e-6;
    assert!(
        max_ms < 1000.0,
        "stale samples were not answered late: max {max_ms} ms"
    );
}

#[test]
fn a_runs_shared_memory_is_its_owners_alone() {
    use std::os::unix::fs::PermissionsExt;
    let _turn = quadfdi_tests::machine::turn();
    let dir = out_dir("modes");
    let file = write(&dir, &hover(5.0, ""));
    let dom = domain("modes");
    let mut ticks = Ticks::new(&dom);
    let mut run = start("realtime", &file, &dir, &dom, &[]);
    ticks.wait_tick(1000, 30.0);
    let mut seen = 0;
    let mut open = Vec::new();
    for root in ["/dev/shm", "/tmp/iceoryx2"] {
        let mut stack = vec![std::path::PathBuf::from(root)];
        while let Some(p) = stack.pop() {
            let Ok(entries) = std::fs::read_dir(&p) else {
                continue;
            };
            for e in entries.flatten() {
                let path = e.path();
                let Ok(meta) = std::fs::symlink_metadata(&path) else {
                    continue;
                };
                let name = e.file_name().to_string_lossy().into_owned();
                if meta.is_dir() {
                    // Directories: the owner's, readable by the group at most.
                    if path.starts_with("/tmp/iceoryx2") {
                        assert_eq!(meta.permissions().mode() & 0o027, 0, "{}", path.display());
                        stack.push(path);
                    }
                    continue;
                }
                if !name.starts_with("iox2_") {
                    continue;
                }
                seen += 1;
                // iceoryx2's own 16-byte node counter is shared by design (global_mgmt).
                if meta.permissions().mode() & 0o077 != 0 && !name.ends_with(".global_mgmt") {
                    open.push(format!(
                        "{} {:o}",
                        path.display(),
                        meta.permissions().mode()
                    ));
                }
            }
        }
    }
    let st = wait(&mut run, Duration::from_secs(60));
    assert!(st.success());
    assert!(seen > 20, "the run's files were found ({seen})");
    assert!(
        open.is_empty(),
        "files open to group or others:\n{}",
        open.join("\n")
    );
}

fn decode<T: Copy>(bytes: &[u8], zero: T) -> T {
    // Any bytes, laid over the sample (the layout's fields are plain numbers: every bit pattern
    // is a value of its type).
    let mut v = zero;
    let n = core::mem::size_of::<T>().min(bytes.len());
    let p = core::ptr::addr_of_mut!(v).cast::<u8>();
    // SAFETY: `T` is one of the `#[repr(C)]` samples, made of integers and floats only, for which
    // every bit pattern is valid; at most `size_of::<T>()` bytes are written into `v`.
    #[allow(unsafe_code)]
    unsafe {
        core::ptr::copy_nonoverlapping(bytes.as_ptr(), p, n);
    }
    v
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(4000))]

    #[test]
    fn validators_answer_any_bytes_without_panicking(
        bytes in prop::collection::vec(any::<u8>(), 0..256),
    ) {
        let s = decode(&bytes, SensorSample::zeroed());
        let c = decode(&bytes, CommandSample::zeroed());
        let h = decode(&bytes, HealthSample::zeroed());
        let t = decode(&bytes, TruthSample::zeroed());
        if s.validate().is_ok() {
            prop_assert!(s.gyro_radps.iter().chain(&s.accel_mps2).all(|v| v.is_finite()));
        }
        if c.validate().is_ok() {
            prop_assert!(c.throttle.iter().all(|t| *t <= 100));
            prop_assert!(c.flight_mode().is_some() && c.allocation_mode().is_some());
        }
        if h.validate().is_ok() {
            prop_assert!(h.gamma.iter().all(|g| (0.0..=1.0).contains(g)));
        }
        let _ = t.validate();
    }

    #[test]
    fn a_sequence_never_takes_a_tick_twice_or_goes_back(
        samples in prop::collection::vec((any::<u64>(), any::<u64>(), any::<u64>()), 1..200),
    ) {
        let mut seq = Sequence::default();
        let mut taken: Vec<u64> = Vec::new();
        for (tick, stamp, tick_stamp) in samples {
            // Mostly near the last tick, sometimes anywhere.
            let tick = match (taken.last(), tick % 4) {
                (Some(l), 0..=2) => l.saturating_add(tick % 70).saturating_sub(3),
                _ => tick,
            };
            match seq.check_answer(tick, tick_stamp, stamp, None) {
                Ok(_) => {
                    if let Some(l) = taken.last() {
                        prop_assert!(tick > *l, "took {tick} after {l}");
                    }
                    taken.push(tick);
                }
                Err(Reject::Duplicate) => prop_assert_eq!(taken.last(), Some(&tick)),
                Err(Reject::Past) => prop_assert!(taken.last().is_some_and(|l| tick < *l)),
                Err(_) => {}
            }
        }
    }
}
