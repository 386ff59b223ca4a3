//! Ctrl-C and SIGTERM. The test holds the machine's turn, as every test of this binary that
//! starts processes does, so no other run creates shared-memory segments while it counts them.

use nix::sys::signal::Signal;
use quadfdi_tests::machine;
use quadfdi_tests::procs::{domain, out_dir, report};
use quadfdi_tests::runs::{hover, start, wait, write};
use quadfdi_tests::signals::{gone_within, send, wait_for};
use std::time::{Duration, Instant};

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
    let _turn = machine::turn();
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
