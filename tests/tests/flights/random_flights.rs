//! Random flights: every key's range drawn, one fault of a random kind, size, motor and onset per
//! flight (long holds after it included), flown in-process on two threads and judged — no panic,
//! no false alarm, the fault detected and isolated by the FDI's own first declaration, the kind
//! right, the magnitude of a loss within 2 pp, the flight ending as it should. A failing flight
//! is written out as a scenario file that reproduces it (its path is in the message).
//!
//! The same draw at any size is `monitor-proc montecarlo --flights N --seed S`. This test's seed
//! is fixed so that a failure reproduces; the studies in the README use other seeds.

use monitor_proc::montecarlo::{self, DrawConfig, FaultClass, Verdict};
use quadfdi_tests::procs::{bin, domain, out_dir, report};
use std::process::Command;

const SEED: u64 = 14;

/// `monitor-proc run --mode lockstep` of `file` into `dir` on a fresh domain `tag`; it must
/// exit 0 (the flight as it should be, every process clean).
fn fly_lockstep(file: &std::path::Path, dir: &std::path::Path, tag: &str, name: &str) {
    let mut c = Command::new(bin("monitor-proc"));
    c.args(["run", "--mode", "lockstep", "--quiet", "--no-timeseries"])
        .args(["--domain", &domain(tag)])
        .arg("--scenario")
        .arg(file)
        .arg("--out")
        .arg(dir);
    let out = quadfdi_tests::procs::run_with_timeout(c, std::time::Duration::from_secs(180));
    assert!(
        out.status.success(),
        "{name}: lockstep run failed ({}):\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
}

fn failures(verdicts: &[Verdict], dir: &std::path::Path) -> String {
    verdicts
        .iter()
        .filter(|v| !v.passed())
        .map(|v| {
            format!(
                "{}: {} ({})",
                dir.join(format!("{}.toml", v.scenario)).display(),
                v.failures().join("; "),
                v.class.name()
            )
        })
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn two_hundred_and_forty_random_faulty_flights_end_as_they_should() {
    let dir = out_dir("random-faulty");
    let v = montecarlo::study(SEED, 240, &DrawConfig::default(), 2, Some(&dir), &|_| {})
        .expect("writing the reproducers");
    assert_eq!(v.len(), 240);
    for class in FaultClass::FAULTY {
        assert!(
            v.iter().filter(|x| x.class == class).count() >= 20,
            "every class is drawn: {class:?}"
        );
    }
    let bad = failures(&v, &dir);
    assert!(bad.is_empty(), "flights not as they should be:\n{bad}");
}

#[test]
fn sixty_random_nominal_flights_raise_no_alarm() {
    let dir = out_dir("random-nominal");
    let cfg = DrawConfig {
        classes: vec![FaultClass::None],
        ..DrawConfig::default()
    };
    let v = montecarlo::study(SEED + 1, 60, &cfg, 2, Some(&dir), &|_| {}).unwrap();
    let bad = failures(&v, &dir);
    assert!(
        bad.is_empty(),
        "nominal flights with an alarm or a bad end:\n{bad}"
    );
}

#[test]
fn random_flights_flown_through_the_four_processes_in_lockstep_end_the_same() {
    // One flight of each of four kinds from the study above, through the real binaries.
    let cfg = DrawConfig::default();
    let mut picked = Vec::new();
    for class in [
        FaultClass::Total,
        FaultClass::Stuck,
        FaultClass::Intermittent,
        FaultClass::Step,
    ] {
        let d = (0..240)
            .map(|i| montecarlo::draw(SEED, i, &cfg))
            .find(|d| d.class == class)
            .expect("the study draws every class");
        picked.push(d);
    }
    for d in picked {
        let (inproc, rep) = montecarlo::fly(&d);
        let rep = rep.expect("in-process run");
        let dir = out_dir(&format!("random-ls-{}", d.index));
        let file = dir.join("input.toml");
        std::fs::write(&file, d.scenario.to_toml()).unwrap();
        fly_lockstep(&file, &dir, &format!("rl{}", d.index), &d.scenario.name);
        let ls = report(&dir);
        for p in ls["processes"].as_array().unwrap() {
            assert_eq!(p["exit"], "exit code 0", "{}: {p}", d.scenario.name);
        }
        // The same flight, to the bit; only the multi-process run has a wall clock.
        let mut faults = ls["faults"].clone();
        for f in faults.as_array_mut().unwrap() {
            for k in ["detection_wall_s", "reaction_wall_s"] {
                f[k] = serde_json::Value::Null;
            }
        }
        assert_eq!(
            faults,
            serde_json::to_value(&rep.faults).unwrap(),
            "{}: faults differ from in-process",
            d.scenario.name
        );
        assert_eq!(ls["false_alarms"], rep.false_alarms);
        // The same flight: booleans equal, distances equal to the last digits (the sums of the
        // two scorers may round differently in the last place).
        let t = serde_json::to_value(&rep.tracking).unwrap();
        for (k, v) in t.as_object().unwrap() {
            match v.as_f64() {
                Some(x) => {
                    let y = ls["tracking"][k].as_f64().unwrap();
                    assert!((x - y).abs() <= 1e-9 * x.abs().max(1.0), "{k}: {x} vs {y}");
                }
                None => assert_eq!(&ls["tracking"][k], v, "{k}"),
            }
        }
        assert!(
            inproc.passed(),
            "{}: {:?}",
            d.scenario.name,
            inproc.failures()
        );
    }
}

#[test]
fn the_loss_that_once_cascaded_into_a_crash_stays_a_loss_through_the_four_processes() {
    // scenarios/regressions/kind-cascade-m3.toml: a 28 % loss, then a long hold. It was once
    // classified stuck in the hold, two healthy motors were declared, one classified total, and
    // the controller died in relaxed hover (signal 6).
    let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios/regressions/kind-cascade-m3.toml");
    let dir = out_dir("kind-cascade");
    fly_lockstep(&file, &dir, "cascade", "kind-cascade-m3");
    let r = report(&dir);
    for p in r["processes"].as_array().unwrap() {
        assert_eq!(p["exit"], "exit code 0", "{p}");
    }
    let declarations = r["declarations"].as_array().unwrap();
    assert_eq!(declarations.len(), 1, "{declarations:?}");
    assert_eq!(declarations[0]["motor"], 3);
    assert_eq!(declarations[0]["kind"], "loss");
    let f = &r["faults"][0];
    assert_eq!(f["kind_classified"], "loss");
    assert!(f["detection_time_s"].as_f64().unwrap() <= 0.05, "{f}");
    assert!(f["magnitude_error_pp"].as_f64().unwrap() <= 2.0, "{f}");
    assert_eq!(r["false_alarms"], 0);
    assert_eq!(r["tracking"]["mission_completed"], true);
}
