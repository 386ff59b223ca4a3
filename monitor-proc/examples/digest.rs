//! Fingerprint of the flight libraries' behaviour: every CommandSample and HealthSample of the
//! thesis matrix and of `scenarios/beyond`, flown in-process, hashed (FNV-1a over the bytes of
//! docs/LAYOUT.md). Two builds that print the same lines behave the same bit for bit — the check
//! a refactoring runs before and after.
//! `cargo run --release -p monitor-proc --example digest [-- EXTRA_SCENARIO_DIR...]`
use monitor_proc::campaign::thesis_scenarios;
use monitor_proc::inprocess::{RunOptions, run};
use shared_types::Scenario;
use shared_types::encode::encode_all;

fn fnv(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x0100_0000_01b3)
    })
}

fn main() {
    let mut list = thesis_scenarios();
    let mut dirs = vec![concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/beyond").to_string()];
    dirs.extend(std::env::args().skip(1));
    for dir in dirs {
        let mut files: Vec<_> = std::fs::read_dir(&dir)
            .unwrap_or_else(|e| panic!("{dir}: {e}"))
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .collect();
        files.sort();
        for f in files {
            list.push(Scenario::from_file(&f).unwrap_or_else(|e| panic!("{e}")));
        }
    }
    for s in &list {
        let o = run(
            s,
            RunOptions {
                keep_streams: true,
                ..RunOptions::default()
            },
        );
        println!(
            "{:<32} commands {:016x} health {:016x}",
            s.name,
            fnv(&encode_all(&o.commands)),
            fnv(&encode_all(&o.healths))
        );
    }
}
