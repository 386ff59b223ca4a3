//! The systemd units of docs/DEPLOY.md (`deploy/systemd/`) run as they are written: each unit's
//! `ExecStart`, with the example environment file's values and the instance's specifiers filled
//! in, is started in the units' order — the FDI and the controller, then the plant, no monitor —
//! and flies a hover with a 20 % loss; the FDI's own health stream declares the motor within
//! 150 ms and all three end cleanly with the flight. Where `systemd-analyze` is installed, every
//! unit also passes `systemd-analyze verify` without a word.

use quadfdi_tests::machine;
use quadfdi_tests::procs::{bin_dir, domain, out_dir};
use quadfdi_tests::runs::{hover, write};
use quadfdi_tests::watch::Declarations;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The flight units in their start order (`Before=` / `After=` in the files).
const UNITS: [&str; 3] = [
    "quadfdi-fdi@.service",
    "quadfdi-controller@.service",
    "quadfdi-plant@.service",
];
/// Where the units expect the binaries.
const INSTALLED_BIN: &str = "/opt/quadfdi/bin/";

fn deploy_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../deploy/systemd")
}

/// `KEY=value` lines of the example environment file.
fn env_file() -> BTreeMap<String, String> {
    let text = std::fs::read_to_string(deploy_dir().join("quadfdi.env")).unwrap();
    text.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(|l| {
            let (k, v) = l.split_once('=').expect("KEY=value");
            (k.to_string(), v.to_string())
        })
        .collect()
}

/// The unit's `ExecStart` as argv: `${VAR}` from `env`, `%i` the instance, `%S` the state root.
/// Any other specifier or variable fails the test: this runner would not know what it means.
fn exec_start(
    unit: &str,
    env: &BTreeMap<String, String>,
    instance: &str,
    state: &Path,
) -> Vec<String> {
    let text = std::fs::read_to_string(deploy_dir().join(unit)).unwrap();
    let line = text
        .lines()
        .find_map(|l| l.strip_prefix("ExecStart="))
        .unwrap_or_else(|| panic!("{unit} has no ExecStart"));
    let mut cmd = line
        .replace("%i", instance)
        .replace("%S", &state.to_string_lossy());
    for (k, v) in env {
        cmd = cmd.replace(&format!("${{{k}}}"), v);
    }
    assert!(
        !cmd.contains('%') && !cmd.contains('$'),
        "{unit}: ExecStart uses a specifier or variable this test does not fill in: {cmd}"
    );
    let mut argv: Vec<String> = cmd.split_whitespace().map(str::to_string).collect();
    let program = argv[0]
        .strip_prefix(INSTALLED_BIN)
        .unwrap_or_else(|| panic!("{unit}: the binary is not under {INSTALLED_BIN}"));
    argv[0] = bin_dir().join(program).to_string_lossy().into_owned();
    argv
}

fn spawn(argv: &[String], log: &Path) -> Child {
    let out = std::fs::File::create(log).unwrap();
    Command::new(&argv[0])
        .args(&argv[1..])
        .stdout(Stdio::null())
        .stderr(out)
        .spawn()
        .unwrap_or_else(|e| panic!("starting {argv:?}: {e}"))
}

/// What the health stream said while the flight lasted, and the processes' exit codes.
fn listen(domain: &str, procs: &mut [Child], limit: Duration) -> (Declarations, Vec<i32>) {
    let mut heard = Declarations::new(domain);
    let mut codes = vec![None; procs.len()];
    let t0 = Instant::now();
    while codes.iter().any(Option::is_none) {
        heard.drain();
        for (p, code) in procs.iter_mut().zip(codes.iter_mut()) {
            if code.is_none() {
                *code = p.try_wait().unwrap().map(|s| s.code().unwrap_or(-1));
            }
        }
        if t0.elapsed() > limit {
            procs.iter_mut().for_each(|p| drop(p.kill()));
            panic!("the three units did not end within {limit:?} (exit codes so far {codes:?})");
        }
        std::thread::sleep(Duration::from_micros(500));
    }
    (heard, codes.into_iter().map(Option::unwrap).collect())
}

#[test]
fn the_systemd_units_fly_the_three_processes_and_the_fdi_declares_the_loss() {
    let _turn = machine::turn();
    let dir = out_dir("deploy");
    let onset_s = 5.0;
    let fault = format!(
        "[[fault]]\nmotor = 3\nkind = \"step\"\nstart_s = {onset_s}\neffectiveness = 0.8\n"
    );
    let scenario = write(&dir, &hover(8.0, &fault));
    let mut env = env_file();
    assert!(env.contains_key("QUADFDI_SCENARIO"), "{env:?}");
    env.insert(
        "QUADFDI_SCENARIO".into(),
        scenario.to_string_lossy().into_owned(),
    );
    let dom = domain("deploy");
    let state = dir.join("state");
    std::fs::create_dir_all(state.join("quadfdi").join(&dom)).unwrap(); // StateDirectory=

    let mut procs: Vec<Child> = UNITS
        .iter()
        .map(|unit| {
            let argv = exec_start(unit, &env, &dom, &state);
            spawn(&argv, &dir.join(format!("{unit}.log")))
        })
        .collect();
    let (heard, codes) = listen(&dom, &mut procs, Duration::from_secs(40));
    let logs: String = UNITS
        .iter()
        .map(|u| std::fs::read_to_string(dir.join(format!("{u}.log"))).unwrap_or_default())
        .collect();
    assert_eq!(
        codes,
        [0, 0, 0],
        "every unit ends cleanly with the flight:\n{logs}"
    );
    assert!(
        heard.samples > 7000,
        "the FDI answered the flight: {} health samples heard\n{logs}",
        heard.samples
    );
    let first = heard.first.expect("the FDI declared the loss");
    let (tick, motor) = (first.tick, first.isolated_motor);
    assert_eq!(motor, 3, "declared on the faulty motor, at tick {tick}");
    let after_ms = tick as f64 - onset_s * 1000.0;
    eprintln!(
        "the units' FDI declared motor {motor} {after_ms} ms after the onset ({} health samples heard)",
        heard.samples
    );
    assert!(
        (0.0..=150.0).contains(&after_ms),
        "declared {after_ms} ms after the onset"
    );
    let histograms = std::fs::read_dir(state.join("quadfdi").join(&dom))
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .is_ok_and(|e| e.path().extension().is_some_and(|x| x == "hgrm"))
        })
        .count();
    assert!(
        histograms >= 3,
        "each process wrote its stage histogram into its StateDirectory"
    );
}

#[test]
fn every_unit_passes_systemd_analyze_verify_where_it_is_installed() {
    let Ok(probe) = Command::new("systemd-analyze").arg("--version").output() else {
        eprintln!("systemd-analyze is not installed here: the units were not verified");
        return;
    };
    assert!(probe.status.success());
    // verify wants instances, executables that exist and an environment file it can read.
    let dir = out_dir("deploy-verify");
    let env_path = dir.join("v1.env");
    std::fs::copy(deploy_dir().join("quadfdi.env"), &env_path).unwrap();
    let mut instances = Vec::new();
    for entry in std::fs::read_dir(deploy_dir()).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let Some((stem, kind)) = name.split_once("@.") else {
            continue;
        };
        let text = std::fs::read_to_string(&path)
            .unwrap()
            .replace(INSTALLED_BIN, &format!("{}/", bin_dir().display()))
            .replace("/etc/quadfdi/%i.env", &env_path.to_string_lossy());
        std::fs::write(dir.join(&name), &text).unwrap();
        let instance = dir.join(format!("{stem}@v1.{kind}"));
        std::fs::write(&instance, &text).unwrap();
        instances.push(instance);
    }
    assert_eq!(
        instances.len(),
        4,
        "three services and the target: {instances:?}"
    );
    let out = Command::new("systemd-analyze")
        .args(["verify", "--man=no"])
        .args(&instances)
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success() && said.trim().is_empty(),
        "systemd-analyze verify:\n{said}"
    );
}
