//! Every command line the README shows runs as it says: each is flown here with short durations,
//! must exit 0, and must write what the README says it writes. The README's command blocks are
//! read first, and a command they show that this file does not run fails the test, so the two
//! cannot drift apart. (The Python reader and `iox2` lines are run by tests/tests/processes/python.rs; the
//! by-hand process lines by tests/tests/processes/pipeline.rs.)

use quadfdi_tests::procs::{bin, domain, out_dir, run_with_timeout};
use std::collections::BTreeSet;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

/// The commands this file runs, as (binary, subcommand).
const RUN_HERE: &[(&str, &str)] = &[
    ("monitor-proc", "run"),
    ("monitor-proc", "campaign"),
    ("monitor-proc", "montecarlo"),
    ("monitor-proc", "merge"),
    ("monitor-proc", "bench"),
    ("monitor-proc", "bench-transport"),
    ("monitor-proc", "bench-payload"),
    ("monitor-proc", "bench-scaling"),
    ("monitor-proc", "bench-campaign"),
    ("plant-proc", "open-loop"),
    ("monitor-proc", "convert-crazypad"),
    ("monitor-proc", "identify"),
    ("monitor-proc", "replay"),
];

/// Run by other test files (see the module doc).
const RUN_ELSEWHERE: &[&str] = &["python3", ".venv/bin/python", "iox2", "cargo"];

fn readme() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../README.md"))
        .expect("README.md")
}

/// (binary, subcommand) of every command line in the README's `sh` blocks.
fn readme_commands() -> BTreeSet<(String, String)> {
    let mut out = BTreeSet::new();
    let mut in_sh = false;
    for line in readme().lines() {
        if line.starts_with("```") {
            in_sh = line.trim() == "```sh" && !in_sh;
            continue;
        }
        if !in_sh {
            continue;
        }
        for part in line.split("&&") {
            let words: Vec<&str> = part.split_whitespace().collect();
            let Some(first) = words.first() else {
                continue;
            };
            if first.starts_with('#') || RUN_ELSEWHERE.contains(first) {
                continue;
            }
            let binary = first.rsplit('/').next().unwrap_or(first);
            if !binary.ends_with("-proc") {
                continue;
            }
            // `plant-proc | controller-proc | fdi-proc --scenario …`: the by-hand line.
            match words.get(1) {
                Some(sub) if !sub.starts_with('-') && *sub != "|" => {
                    out.insert((binary.to_string(), sub.to_string()));
                }
                _ => {}
            }
        }
    }
    out
}

#[test]
fn every_command_the_readme_shows_is_run_by_this_file() {
    let shown = readme_commands();
    assert!(
        shown.len() >= 8,
        "the README's commands were found: {shown:?}"
    );
    let here: BTreeSet<(String, String)> = RUN_HERE
        .iter()
        .map(|(b, s)| (b.to_string(), s.to_string()))
        .collect();
    let missing: Vec<_> = shown.difference(&here).collect();
    assert!(
        missing.is_empty(),
        "README commands no test runs: {missing:?}"
    );
}

fn exits_0(mut c: Command, what: &str, limit_s: u64) -> String {
    let out = run_with_timeout(
        {
            c.stdin(std::process::Stdio::null());
            c
        },
        Duration::from_secs(limit_s),
    );
    assert!(
        out.status.success(),
        "{what}: {}\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn wrote(dir: &Path, files: &[&str]) {
    for f in files {
        let p = dir.join(f);
        let len = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
        assert!(len > 0, "{} was not written", p.display());
    }
}

/// The default scenario shortened: hover, the 20 % loss on motor 1 soon after take-off.
fn short_scenario(dir: &Path) -> std::path::PathBuf {
    let file = dir.join("short.toml");
    std::fs::write(
        &file,
        "name = \"readme-short\"\nduration_s = 8.0\nseed = 7\n[mission]\nkind = \"hover\"\n\
         [[fault]]\nmotor = 1\nkind = \"step\"\nstart_s = 5.0\neffectiveness = 0.8\n",
    )
    .unwrap();
    file
}

fn monitor(args: &[&str]) -> Command {
    let mut c = Command::new(bin("monitor-proc"));
    c.args(args);
    c
}

#[test]
fn run_flies_four_processes_and_writes_the_run_folder() {
    let _turn = quadfdi_tests::machine::turn();
    let dir = out_dir("readme-run");
    let file = short_scenario(&dir);
    let mut c = monitor(&["run", "--quiet", "--domain", &domain("readme-run")]);
    c.arg("--scenario").arg(&file).arg("--out").arg(&dir);
    exits_0(c, "monitor-proc run", 60);
    wrote(
        &dir,
        &[
            "report.json",
            "scenario.toml",
            "report.html",
            "timeseries.csv",
            "detection_loop.hgrm",
            "control_loop.hgrm",
            "end_to_end.hgrm",
        ],
    );
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(r["mode"], "realtime");
    assert_eq!(r["faults"][0]["isolated_motor"], 1);
}

#[test]
fn campaign_and_montecarlo_write_their_summaries() {
    let _turn = quadfdi_tests::machine::turn();
    let dir = out_dir("readme-campaign");
    let scen = dir.join("scenarios");
    std::fs::create_dir_all(&scen).unwrap();
    let short = std::fs::read_to_string(short_scenario(&dir)).unwrap();
    std::fs::write(scen.join("short.toml"), &short).unwrap();
    let other = short
        .replace("readme-short", "readme-short-m3")
        .replace("motor = 1", "motor = 3");
    std::fs::write(scen.join("short-m3.toml"), other).unwrap();
    let mut c = monitor(&["campaign", "--scenarios"]);
    c.arg(&scen).arg("--out").arg(dir.join("out"));
    exits_0(c, "monitor-proc campaign", 60);
    wrote(
        &dir.join("out"),
        &["summary.json", "summary.txt", "summary.html"],
    );
    // Two lockstep pipelines at once, each within its own share of the CPUs: the in-process
    // campaign's summary, motor for motor.
    let mut c = monitor(&[
        "campaign",
        "--mode",
        "lockstep",
        "--jobs",
        "2",
        "--scenarios",
    ]);
    c.arg(&scen).arg("--out").arg(dir.join("lockstep"));
    exits_0(c, "monitor-proc campaign --mode lockstep", 120);
    let summary = |d: &str| std::fs::read_to_string(dir.join(d).join("summary.txt")).unwrap();
    assert_eq!(summary("lockstep"), summary("out"));
    assert!(
        summary("out").contains("readme-short-m3"),
        "{}",
        summary("out")
    );
    let mc = out_dir("readme-montecarlo");
    let mut c = monitor(&["montecarlo", "--flights", "2", "--seed", "3", "--out"]);
    c.arg(&mc);
    let table = exits_0(c, "monitor-proc montecarlo", 120);
    assert!(table.contains("| **all** |"), "{table}");
    wrote(&mc, &["summary.txt", "flights.json", "study.json"]);
    // The same study in two shards, merged (tests/tests/processes/shards.rs compares the summaries).
    let mut shards = Vec::new();
    for i in 0..2 {
        let dir = mc.join(format!("shard{i}"));
        let mut c = monitor(&["montecarlo", "--flights", "2", "--seed", "3", "--shard"]);
        c.arg(format!("{i}/2")).arg("--out").arg(&dir);
        exits_0(c, "monitor-proc montecarlo --shard", 120);
        shards.push(dir);
    }
    let mut c = monitor(&["merge"]);
    c.args(&shards).arg("--out").arg(mc.join("merged"));
    let merged = exits_0(c, "monitor-proc merge", 60);
    assert!(merged.contains("| **all** |"), "{merged}");
    wrote(
        &mc.join("merged"),
        &["summary.txt", "summary.json", "flights.json"],
    );
}

#[test]
fn the_benches_print_their_tables() {
    let _turn = quadfdi_tests::machine::turn();
    let dir = out_dir("readme-bench");
    let mut c = monitor(&[
        "bench",
        "--duration-s",
        "2",
        "--wake",
        "event",
        "--rt",
        "off",
    ]);
    c.arg("--out").arg(dir.join("bench"));
    let t = exits_0(c, "monitor-proc bench", 120);
    assert!(t.contains("event"), "{t}");
    // The platform's floor, before and after, and the configuration set against it.
    for line in [
        "timer before",
        "timer after",
        "deadline misses",
        "lockstep, four processes",
        "lockstep floor, placed",
        "lockstep floor, unplaced",
    ] {
        assert!(t.contains(line), "{line}: {t}");
    }
    let mut c = monitor(&["bench-transport", "--round-trips", "200", "--out"]);
    c.arg(dir.join("transport"));
    let t = exits_0(c, "monitor-proc bench-transport", 120);
    for wake in ["block", "hybrid", "spin"] {
        for transport in [
            "iceoryx2 pub/sub",
            "iceoryx2, semaphore ev.",
            "Unix datagram socket",
        ] {
            assert!(
                t.lines()
                    .any(|l| l.starts_with(transport) && l.contains(wake)),
                "{transport} {wake}: {t}"
            );
        }
    }
    assert!(
        t.lines()
            .any(|l| l.starts_with("iceoryx2, semaphore ev.") && l.contains("futex")),
        "the futex row: {t}"
    );
    // Campaigns on every core: the same summary, whatever the number flown at once.
    let mut c = monitor(&[
        "bench-campaign",
        "--mode",
        "inprocess",
        "--jobs",
        "1,2",
        "--out",
    ]);
    c.arg(dir.join("campaign"));
    let t = exits_0(c, "monitor-proc bench-campaign", 300);
    assert!(t.contains("speed-up"), "{t}");
    let summary = |j: &str| {
        std::fs::read_to_string(
            dir.join("campaign")
                .join(format!("inprocess-jobs{j}/summary.txt")),
        )
        .unwrap()
    };
    assert_eq!(summary("1"), summary("2"));
    assert!(summary("1").contains("sudden-m1-disturbed"));
    let c = monitor(&["bench-payload", "--round-trips", "200"]);
    assert!(!exits_0(c, "monitor-proc bench-payload", 120).is_empty());
    let mut c = monitor(&[
        "bench-scaling",
        "--max-n",
        "1",
        "--duration-s",
        "2",
        "--out",
    ]);
    c.arg(dir.join("scaling"));
    assert!(!exits_0(c, "monitor-proc bench-scaling", 120).is_empty());
}

#[test]
fn plant_open_loop_runs_as_the_readme_writes_it() {
    let _turn = quadfdi_tests::machine::turn();
    // `plant-proc open-loop --rpm speeds.csv --out states.csv`, without --scenario.
    let dir = out_dir("readme-open-loop");
    let rpm = dir.join("speeds.csv");
    let mut csv = String::from("t_s,rpm1,rpm2,rpm3,rpm4\n");
    for k in 0..200 {
        let t = k as f64 * 0.005;
        csv.push_str(&format!("{t:.3},9000,9000,9000,9000\n"));
    }
    std::fs::write(&rpm, csv).unwrap();
    let mut c = Command::new(bin("plant-proc"));
    c.arg("open-loop")
        .arg("--rpm")
        .arg(&rpm)
        .arg("--out")
        .arg(dir.join("states.csv"));
    exits_0(c, "plant-proc open-loop", 60);
    let states = std::fs::read_to_string(dir.join("states.csv")).unwrap();
    assert!(states.lines().count() > 10, "{states}");
}

#[test]
fn the_real_flight_commands_run_as_the_readme_writes_them() {
    // convert-crazypad, identify on the healthy E8 flights, replay --only E8: as the README.
    let dir = out_dir("readme-crazypad");
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let data = repo.join("../shared/data/crazypad");
    assert!(
        data.is_dir(),
        "the CrazyPAD flights are expected at {}",
        data.display()
    );
    let conv = dir.join("crazypad");
    let mut c = monitor(&["convert-crazypad", "--input"]);
    c.arg(&data)
        .arg("--vehicle")
        .arg(repo.join("vehicles/crazyflie21.toml"))
        .arg("--out")
        .arg(&conv);
    let out = exits_0(c, "monitor-proc convert-crazypad", 120);
    assert!(out.contains("converted 65 logs"), "{out}");
    let mut c = monitor(&["identify", "--vehicle"]);
    c.arg(repo.join("vehicles/crazyflie21.toml"));
    for k in 0..3 {
        c.arg("--log")
            .arg(conv.join(format!("normal_flight/ctrl_E8_log0{k}.csv")));
    }
    let fitted = dir.join("e8.toml");
    c.args(["--name", "crazyflie21-e8", "--out"]).arg(&fitted);
    exits_0(c, "monitor-proc identify", 60);
    let mut c = monitor(&["replay", "--log"]);
    c.arg(&conv)
        .args(["--only", "E8", "--vehicle"])
        .arg(&fitted)
        .arg("--out")
        .arg(dir.join("replay-e8"));
    exits_0(c, "monitor-proc replay", 120);
    wrote(&dir.join("replay-e8"), &["summary.txt", "summary.json"]);
    let summary = std::fs::read_to_string(dir.join("replay-e8/summary.txt")).unwrap();
    assert_eq!(
        summary.lines().count(),
        1 + 51,
        "one line per E8 flight:\n{summary}"
    );
    wrote(
        &dir.join("replay-e8/normal_flight__ctrl_E8_log00"),
        &["report.json", "report.html", "replay.csv", "health.bin"],
    );
}
