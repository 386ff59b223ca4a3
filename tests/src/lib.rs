//! Helpers shared by the integration tests.

#![deny(unsafe_code)]

use monitor_proc::campaign::DISTURBED;
use shared_types::Scenario;

/// A 60 s square scenario with an optional disturbance block and fault text.
pub fn square(name: &str, disturbed: bool, fault: &str) -> Scenario {
    let text = format!(
        "name = \"{name}\"\nduration_s = 60.0\nseed = 7\n{}\n{fault}",
        if disturbed { DISTURBED } else { "" }
    );
    Scenario::from_toml_str(&text, name).expect("test scenario is valid")
}

/// `[[fault]]` text for a step loss.
pub fn step_fault(motor: u8, loss: f64) -> String {
    format!(
        "[[fault]]\nmotor = {motor}\nkind = \"step\"\nstart_s = 20.0\neffectiveness = {:.3}\n",
        1.0 - loss
    )
}

/// Multi-process helpers: build the real binaries once, run them with a hard timeout.
/// The CrazyPAD flights (the shared data beside the repository): `$QUADFDI_CRAZYPAD`, else the
/// first `shared/data/crazypad` found beside the repository or any folder above it. A missing
/// dataset fails the test that needs it, with where it was looked for.
pub fn crazypad_dir() -> std::path::PathBuf {
    if let Some(p) = std::env::var_os("QUADFDI_CRAZYPAD") {
        return std::path::PathBuf::from(p);
    }
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let repo = repo.canonicalize().unwrap_or(repo);
    repo.ancestors()
        .map(|a| a.join("shared/data/crazypad"))
        .find(|p| p.is_dir())
        .unwrap_or_else(|| {
            panic!(
                "the CrazyPAD flights were not found in shared/data/crazypad beside {} or above it; set QUADFDI_CRAZYPAD",
                repo.display()
            )
        })
}

/// One machine, two cores: tests that start real processes take turns.
pub mod machine {
    use std::sync::{Mutex, MutexGuard};

    static TURN: Mutex<()> = Mutex::new(());

    /// Hold while a test runs pipelines of real processes. The harness runs a file's tests on
    /// parallel threads; a lockstep run or a campaign beside a realtime run saturates both cores,
    /// and the realtime run then misses ticks for the test suite's reasons, not the pipeline's.
    pub fn turn() -> MutexGuard<'static, ()> {
        TURN.lock().unwrap_or_else(|e| e.into_inner())
    }
}

pub mod procs {
    use std::path::PathBuf;
    use std::process::{Command, Output, Stdio};
    use std::sync::OnceLock;
    use std::time::{Duration, Instant};

    /// The release binaries, built once per test process (a no-op when CI built them already).
    pub fn bin_dir() -> &'static PathBuf {
        static DIR: OnceLock<PathBuf> = OnceLock::new();
        DIR.get_or_init(|| {
            let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
            let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
            let st = Command::new(cargo)
                .current_dir(&root)
                .args([
                    "build",
                    "--release",
                    "--bins",
                    "-p",
                    "plant-proc",
                    "-p",
                    "controller-proc",
                    "-p",
                    "fdi-proc",
                    "-p",
                    "monitor-proc",
                ])
                .status()
                .expect("running cargo build");
            assert!(st.success(), "building the binaries failed");
            let target =
                std::env::var_os("CARGO_TARGET_DIR").map_or(root.join("target"), PathBuf::from);
            target.join("release")
        })
    }

    /// Path of one binary.
    pub fn bin(name: &str) -> PathBuf {
        bin_dir().join(name)
    }

    /// A UDP port free on 127.0.0.1 now.
    pub fn free_udp_port() -> u16 {
        std::net::UdpSocket::bind("127.0.0.1:0")
            .and_then(|s| s.local_addr())
            .expect("a free UDP port")
            .port()
    }

    /// A TCP port free on 127.0.0.1 now.
    pub fn free_tcp_port() -> u16 {
        std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|s| s.local_addr())
            .expect("a free TCP port")
            .port()
    }

    /// A domain name unique to this test.
    pub fn domain(tag: &str) -> String {
        format!("t{}{}", std::process::id(), tag)
    }

    /// A fresh output folder.
    pub fn out_dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("quadfdi-test-{}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// Run `cmd` to completion, killing it after `limit` (the test then fails).
    pub fn run_with_timeout(mut cmd: Command, limit: Duration) -> Output {
        let mut child = cmd
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawning");
        let start = Instant::now();
        loop {
            if child.try_wait().expect("waiting").is_some() {
                return child.wait_with_output().expect("collecting output");
            }
            if start.elapsed() > limit {
                child.kill().ok();
                let out = child.wait_with_output().expect("collecting output");
                panic!(
                    "{cmd:?} did not finish within {limit:?}\nstdout:\n{}\nstderr:\n{}",
                    String::from_utf8_lossy(&out.stdout),
                    String::from_utf8_lossy(&out.stderr)
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// `monitor-proc run --mode MODE --quiet --domain DOM --scenario FILE --out DIR EXTRA…`, to
    /// completion within 120 s; fails the test (with its output) unless it exits 0.
    pub fn run_monitor(
        mode: &str,
        dom: &str,
        file: &std::path::Path,
        dir: &std::path::Path,
        extra: &[&str],
    ) -> Output {
        let mut cmd = Command::new(bin("monitor-proc"));
        cmd.args(["run", "--mode", mode, "--quiet", "--domain", dom])
            .arg("--scenario")
            .arg(file)
            .arg("--out")
            .arg(dir)
            .args(extra);
        let out = run_with_timeout(cmd, Duration::from_secs(120));
        assert!(
            out.status.success(),
            "monitor-proc failed:\n{}\n{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        out
    }

    /// Read a report.json.
    pub fn report(dir: &std::path::Path) -> serde_json::Value {
        let text = std::fs::read_to_string(dir.join("report.json")).expect("report.json written");
        serde_json::from_str(&text).expect("report.json is JSON")
    }

    /// The entry of process `name` (e.g. `fdi-proc`) in a report.json's `processes`.
    pub fn process<'a>(report: &'a serde_json::Value, name: &str) -> &'a serde_json::Value {
        report["processes"]
            .as_array()
            .and_then(|ps| ps.iter().find(|p| p["name"] == name))
            .unwrap_or_else(|| panic!("{name} missing from the report: {report}"))
    }
}

/// Finding and signalling the processes of one run (by their `--domain`).
pub mod signals {
    /// PIDs of processes named `name` (a binary file name) running with `--domain <domain>`.
    pub fn pids(name: &str, domain: &str) -> Vec<i32> {
        let mut out = Vec::new();
        let Ok(dir) = std::fs::read_dir("/proc") else {
            return out;
        };
        for e in dir.flatten() {
            let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else {
                continue;
            };
            let Ok(cmd) = std::fs::read(format!("/proc/{pid}/cmdline")) else {
                continue;
            };
            let args: Vec<String> = cmd
                .split(|b| *b == 0)
                .map(|a| String::from_utf8_lossy(a).into_owned())
                .collect();
            let is_name = args
                .first()
                .is_some_and(|a| a.ends_with(&format!("/{name}")) || a == name);
            let in_domain = args
                .windows(2)
                .any(|w| w[0] == "--domain" && w[1] == domain);
            if is_name && in_domain {
                out.push(pid);
            }
        }
        out
    }

    /// Wait up to `ms` for a process of `name` in `domain` to appear; its PID.
    pub fn wait_for(name: &str, domain: &str, ms: u64) -> i32 {
        let until = std::time::Instant::now() + std::time::Duration::from_millis(ms);
        loop {
            if let Some(p) = pids(name, domain).first() {
                return *p;
            }
            assert!(
                std::time::Instant::now() < until,
                "{name} never started in domain {domain}"
            );
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
    }

    /// Send `sig` to `pid`.
    pub fn send(pid: i32, sig: nix::sys::signal::Signal) {
        let _ = nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid), sig);
    }

    /// True once no process of `name` in `domain` is left (within `ms`).
    pub fn gone_within(name: &str, domain: &str, ms: u64) -> bool {
        let until = std::time::Instant::now() + std::time::Duration::from_millis(ms);
        while std::time::Instant::now() < until {
            // A zombie (exited, not yet reaped by its parent) counts as gone.
            let alive = pids(name, domain).into_iter().any(|p| {
                std::fs::read_to_string(format!("/proc/{p}/stat"))
                    .is_ok_and(|s| !s.contains(") Z "))
            });
            if !alive {
                return true;
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        false
    }
}

/// Watching a live run from a test: its own subscriber on the run's sensor stream.
pub mod watch {
    use shared_types::rt::now_ns;
    use shared_types::services::Stream;
    use shared_types::transport::{Inbox, MONITOR_BUFFER, Transport, Wake};
    use shared_types::{HealthSample, SensorSample};

    /// A subscriber on `domain`'s sensor stream.
    pub struct Ticks {
        _t: Transport,
        inbox: Inbox<SensorSample>,
        last: u64,
    }

    impl Ticks {
        /// Subscribe (before the run starts, or while it runs).
        pub fn new(domain: &str) -> Self {
            let t = Transport::new("test-watch", domain).expect("test transport");
            let inbox = t
                .inbox(Stream::Sensor, MONITOR_BUFFER)
                .expect("test subscriber");
            Self {
                _t: t,
                inbox,
                last: 0,
            }
        }

        /// Block until the run reaches `tick` (panics after `timeout_s`).
        pub fn wait_tick(&mut self, tick: u64, timeout_s: f64) {
            let stop = std::sync::atomic::AtomicBool::new(false);
            let give_up = now_ns() + (timeout_s * 1e9) as u64;
            while self.last < tick {
                assert!(
                    now_ns() < give_up,
                    "the run never reached tick {tick} (at {})",
                    self.last
                );
                // Realtime notifies; lockstep sends no events, so look again every 10 ms.
                if let Ok(Some(s)) =
                    self.inbox
                        .recv_until(Wake::Event, 0, now_ns() + 10_000_000, &stop)
                {
                    self.last = self.last.max(s.tick);
                }
            }
        }
    }

    /// A subscriber on `domain`'s health stream that keeps the first sample declaring a motor.
    pub struct Declarations {
        _t: Transport,
        inbox: Inbox<HealthSample>,
        /// Health samples read so far.
        pub samples: u64,
        /// The first of them with a motor declared, as the FDI published it.
        pub first: Option<HealthSample>,
        /// The newest of them.
        pub last: Option<HealthSample>,
    }

    impl Declarations {
        /// Subscribe (before the run starts, or while it runs).
        pub fn new(domain: &str) -> Self {
            let t = Transport::new("test-health", domain).expect("test transport");
            let inbox = t
                .inbox(Stream::Health, MONITOR_BUFFER)
                .expect("test subscriber");
            Self {
                _t: t,
                inbox,
                samples: 0,
                first: None,
                last: None,
            }
        }

        /// Read every queued health sample (call at least every 100 ms: the queue holds 256).
        pub fn drain(&mut self) {
            while let Ok(Some(h)) = self.inbox.try_recv() {
                self.samples += 1;
                if self.first.is_none() && h.fault_mask != 0 {
                    self.first = Some(h);
                }
                self.last = Some(h);
            }
        }
    }
}

/// Launching monitor-proc runs from tests.
pub mod runs {
    use super::procs::bin;
    use shared_types::Scenario;
    use std::process::{Child, Command, Stdio};
    use std::time::{Duration, Instant};

    /// Write `text` (validated) as the run's scenario file.
    pub fn write(dir: &std::path::Path, text: &str) -> std::path::PathBuf {
        let s = Scenario::from_toml_str(text, "test").unwrap();
        let p = dir.join("input.toml");
        std::fs::write(&p, s.to_toml()).unwrap();
        p
    }

    /// A hover scenario of `duration_s` with `fault` text appended.
    pub fn hover(duration_s: f64, fault: &str) -> String {
        format!(
            "name = \"hover\"\nduration_s = {duration_s:.1}\nseed = 5\n[mission]\nkind = \"hover\"\ntakeoff_at_s = 1.0\n{fault}"
        )
    }

    /// Start `monitor-proc run` in `mode` under `dom`, output to `out`.
    pub fn start(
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

    /// Wait for `child`, killing it (and failing) after `limit`.
    pub fn wait(child: &mut Child, limit: Duration) -> std::process::ExitStatus {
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
}

/// A Python interpreter with the PyPI packages a test needs, so that `cargo test` runs the
/// tests that talk to other tools instead of skipping them: `$QUADFDI_PYTHON` if set, else a
/// virtual environment kept under `target/python-venv` and created (`python3 -m venv`, then
/// `pip install` of what is missing) on first use. A failure to install is a test failure with
/// pip's output, never a silent pass.
pub mod python {
    use std::path::PathBuf;
    use std::process::{Command, Stdio};
    use std::sync::Mutex;

    /// Serialises installs between tests of one binary.
    static INSTALL: Mutex<()> = Mutex::new(());

    fn target_dir() -> PathBuf {
        let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
        std::env::var_os("CARGO_TARGET_DIR").map_or(root.join("target"), PathBuf::from)
    }

    fn imports(py: &PathBuf, module: &str) -> bool {
        Command::new(py)
            .args(["-c", &format!("import {module}")])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    }

    /// An interpreter that imports every `(module, pip requirement)` of `packages`.
    pub fn with(packages: &[(&str, &str)]) -> PathBuf {
        if let Some(p) = std::env::var_os("QUADFDI_PYTHON") {
            let py = PathBuf::from(p);
            for (module, _) in packages {
                assert!(
                    imports(&py, module),
                    "$QUADFDI_PYTHON ({}) cannot import {module}",
                    py.display()
                );
            }
            return py;
        }
        let _guard = INSTALL.lock().unwrap_or_else(|e| e.into_inner());
        let venv = target_dir().join("python-venv");
        let py = venv.join("bin/python");
        if !py.exists() {
            let st = Command::new("python3")
                .args(["-m", "venv"])
                .arg(&venv)
                .status()
                .expect("running python3 -m venv");
            assert!(st.success(), "python3 -m venv {} failed", venv.display());
        }
        let missing: Vec<&str> = packages
            .iter()
            .filter(|(m, _)| !imports(&py, m))
            .map(|(_, req)| *req)
            .collect();
        if !missing.is_empty() {
            eprintln!("installing {} into {}", missing.join(" "), venv.display());
            let out = Command::new(&py)
                .args([
                    "-m",
                    "pip",
                    "install",
                    "--quiet",
                    "--disable-pip-version-check",
                ])
                .args(&missing)
                .output()
                .expect("running pip");
            assert!(
                out.status.success(),
                "pip install {} failed:\n{}",
                missing.join(" "),
                String::from_utf8_lossy(&out.stderr)
            );
        }
        py
    }
}
