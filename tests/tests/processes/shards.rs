//! A Monte-Carlo study split into shards and merged gives the summary one machine gives for the
//! same master seed — through the command line (`montecarlo --shard I/N`, `merge`), and fanned
//! out by the Ray driver (`examples/ray/montecarlo_ray.py`) on a local Ray instance with two
//! workers. A merge refuses shards it cannot trust.

use quadfdi_tests::procs::{bin, out_dir};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const SEED: &str = "41";

fn monitor(args: &[&str]) -> Command {
    let mut c = Command::new(bin("monitor-proc"));
    c.args(args);
    c
}

fn output(mut c: Command) -> Output {
    c.output().expect("starting monitor-proc")
}

/// `montecarlo --flights N --seed SEED` (exit 0 or 1: every flight as it should be or not,
/// the results complete either way), plus `extra`.
fn study(flights: u64, out: &Path, extra: &[&str]) {
    let mut c = monitor(&[
        "montecarlo",
        "--seed",
        SEED,
        "--flights",
        &flights.to_string(),
    ]);
    c.args(extra).arg("--out").arg(out);
    let o = output(c);
    assert!(
        matches!(o.status.code(), Some(0 | 1)),
        "montecarlo failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

fn merge(shards: &[PathBuf], out: &Path) -> Output {
    let mut c = monitor(&["merge"]);
    c.args(shards).arg("--out").arg(out);
    output(c)
}

/// summary.txt without its wall-time line, summary.json without wall time and threads,
/// flights.json, the failing flights' file names.
fn summary(dir: &Path) -> (String, Value, Value, Vec<String>) {
    let text = std::fs::read_to_string(dir.join("summary.txt")).expect("summary.txt");
    let text: String = text
        .lines()
        .filter(|l| !l.starts_with("wall time:"))
        .map(|l| format!("{l}\n"))
        .collect();
    let json = |name: &str| -> Value {
        serde_json::from_str(&std::fs::read_to_string(dir.join(name)).expect(name)).unwrap()
    };
    let mut s = json("summary.json");
    let o = s.as_object_mut().unwrap();
    o.remove("wall_s").expect("wall_s");
    o.remove("threads").expect("threads");
    let mut failures: Vec<String> = std::fs::read_dir(dir.join("failures"))
        .map(|d| {
            d.map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    failures.sort();
    (text, s, json("flights.json"), failures)
}

fn assert_same(whole: &Path, merged: &Path) {
    let (a, b) = (summary(whole), summary(merged));
    assert_eq!(a.0, b.0, "summary.txt");
    assert_eq!(a.1, b.1, "summary.json");
    assert_eq!(a.2, b.2, "flights.json");
    assert_eq!(a.3, b.3, "failing flights' scenario files");
    let flights = a.2.as_array().unwrap().len();
    assert!(flights > 0);
}

#[test]
fn shards_merge_into_the_summary_of_one_machine_and_bad_sets_are_refused() {
    let _turn = quadfdi_tests::machine::turn();
    let dir = out_dir("shards");
    let n = 9;
    study(n, &dir.join("whole"), &["--threads", "2"]);
    let shards: Vec<PathBuf> = (0..3).map(|i| dir.join(format!("s{i}"))).collect();
    for (i, s) in shards.iter().enumerate() {
        study(n, s, &["--threads", "1", "--shard", &format!("{i}/3")]);
        let info: Value =
            serde_json::from_str(&std::fs::read_to_string(s.join("study.json")).unwrap()).unwrap();
        assert_eq!(info["shard"]["index"], i as u64);
        assert_eq!(
            serde_json::from_str::<Value>(
                &std::fs::read_to_string(s.join("flights.json")).unwrap()
            )
            .unwrap()
            .as_array()
            .unwrap()
            .len(),
            3,
            "shard {i} flew 3 of 9"
        );
    }
    let merged = dir.join("merged");
    let o = merge(&shards, &merged);
    assert!(
        matches!(o.status.code(), Some(0 | 1)),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert_same(&dir.join("whole"), &merged);

    // A shard missing, one given twice, one of another study, one unfinished.
    let refused = |set: &[PathBuf], why: &str| {
        let o = merge(set, &dir.join("refused"));
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{why}: {err}");
        assert!(err.contains(why), "'{why}' not in: {err}");
    };
    refused(&shards[..2], "shard(s) 2/3 missing");
    refused(
        &[&shards[..], &shards[..1]].concat(),
        "shard 0/3 given twice",
    );
    let other = dir.join("other");
    study(
        n,
        &other,
        &["--threads", "1", "--shard", "2/3", "--nominal"],
    );
    refused(&[&shards[..2], &[other]].concat(), "shard of another study");
    let cut = dir.join("cut");
    study(n, &cut, &["--threads", "1", "--shard", "2/3"]);
    let flights = cut.join("flights.json");
    let mut v: Value = serde_json::from_str(&std::fs::read_to_string(&flights).unwrap()).unwrap();
    v.as_array_mut().unwrap().pop();
    std::fs::write(&flights, v.to_string()).unwrap();
    refused(
        &[&shards[..2], &[cut]].concat(),
        "an unfinished or edited shard",
    );
}

#[test]
fn the_ray_driver_on_two_local_workers_gives_the_one_machine_summary() {
    let _turn = quadfdi_tests::machine::turn();
    let py = quadfdi_tests::python::with(&[("ray", "ray==2.60.0")]);
    let dir = out_dir("ray");
    let n = 8;
    study(n, &dir.join("whole"), &["--threads", "2"]);
    let script =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/ray/montecarlo_ray.py");
    let o = Command::new(py)
        .arg(script)
        .args(["--workers", "2", "--shards", "4", "--monitor"])
        .arg(bin("monitor-proc"))
        .arg("--out")
        .arg(dir.join("ray"))
        .args(["--", "--seed", SEED, "--flights", &n.to_string()])
        .env("RAY_AUTH_MODE", "disabled")
        .output()
        .expect("running the Ray driver");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        matches!(o.status.code(), Some(0 | 1)),
        "the Ray driver failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    for i in 0..4 {
        assert!(stdout.contains(&format!("shard {i}/4: exit")), "{stdout}");
    }
    assert_same(&dir.join("whole"), &dir.join("ray"));
}
