//! Issue 7: Ctrl-C and SIGTERM. In a test binary of its own, so that no other run creates
//! shared-memory segments while it counts them.

use nix::sys::signal::Signal;
use quadfdi_tests::procs::{bin, domain, out_dir, report};
use quadfdi_tests::signals::{gone_within, send, wait_for};
use shared_types::Scenario;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn write(dir: &std::path::Path, text: &str) -> std::path::PathBuf {
    let s = Scenario::from_toml_str(text, "test").unwrap();
    let p = dir.join("input.toml");
    std::fs::write(&p, s.to_toml()).unwrap();
    p
}

fn hover(duration_s: f64, fault: &str) -> String {
    format!(
        "name = \"hover\"\nduration_s = {duration_s:.1}\nseed = 5\n[mission]\nkind = \"hover\"\ntakeoff_at_s = 1.0\n{fault}"
    )
}

fn start(
    mode: &str,
    file: &std::path::Path,
    out: &std::path::Path,
    dom: &str,
    extra: &[&str],
) -> Child {
    Command::new(bin("monitor-proc"))
        .args(["run", "--mode", mode, "--quiet", "--domain", dom])
        .arg("--scenario")
        .arg(file)
        .arg("--out")
        .arg(out)
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("starting monitor-proc")
}

fn wait(child: &mut Child, limit: Duration) -> std::process::ExitStatus {
    let t0 = Instant::now();
    loop {
        if let Some(st) = child.try_wait().unwrap() {
            return st;
        }
        if t0.elapsed() > limit {
            child.kill().ok();
            panic!("monitor-proc did not finish within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn shm_files() -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with("iox2_"))
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

#[test]
fn sigint_or_sigterm_stops_all_four_within_a_second_and_leaves_nothing_behind() {
    for (i, sig) in [Signal::SIGINT, Signal::SIGTERM].into_iter().enumerate() {
        let before = shm_files();
        let dir = out_dir(&format!("sig{i}"));
        let file = write(&dir, &hover(30.0, ""));
        let dom = domain(&format!("sig{i}"));
        let mut ticks = quadfdi_tests::watch::Ticks::new(&dom);
        let mut run = start("realtime", &file, &dir, &dom, &[]);
        let mon = wait_for("monitor-proc", &dom, 5000);
        wait_for("plant-proc", &dom, 5000);
        ticks.wait_tick(1000 + 1000 * i as u64, 30.0);
        drop(ticks); // the test's own subscriber must not count as a leftover
        // While the run is live: every iceoryx2 file of it is the owner's alone.
        use std::os::unix::fs::PermissionsExt;
        for f in shm_files().iter().filter(|f| !before.contains(f)) {
            if let Ok(m) = std::fs::metadata(format!("/dev/shm/{f}")) {
                assert_eq!(
                    m.permissions().mode() & 0o077,
                    0,
                    "/dev/shm/{f} is readable by others: {:o}",
                    m.permissions().mode()
                );
            }
        }
        send(mon, sig);
        let sent = Instant::now();
        wait(&mut run, Duration::from_secs(10));
        let took = sent.elapsed();
        assert!(
            took < Duration::from_millis(1000),
            "{sig:?}: the run took {took:?} to stop"
        );
        for name in ["plant-proc", "controller-proc", "fdi-proc"] {
            assert!(
                gone_within(name, &dom, 200),
                "{name} still running after {sig:?}"
            );
        }
        let r = report(&dir);
        assert_eq!(
            r["complete"], false,
            "{sig:?}: an interrupted run is marked incomplete"
        );
        assert!(
            r["notes"].to_string().contains("interrupted"),
            "{}",
            r["notes"]
        );
        let after = shm_files();
        let left: Vec<&String> = after.iter().filter(|f| !before.contains(f)).collect();
        assert!(
            left.is_empty(),
            "{sig:?}: shared-memory files left in /dev/shm: {left:?}"
        );
    }
}
