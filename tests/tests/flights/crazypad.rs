//! Real flights: CrazyPAD's Crazyflie 2.1 logs (../shared/data/crazypad beside the repository),
//! converted to the project's flight-log layout and replayed through the FDI with the shipped
//! vehicle files. What is asserted is what README "Real flights" reports.

use monitor_proc::crazypad;
use monitor_proc::flightlog::{self, LogVehicle};
use monitor_proc::identify;
use monitor_proc::replay::{self, ReplayReport, ReplayVehicle};
use quadfdi_tests::procs::out_dir;
use shared_types::vehicle::VehicleFile;
use std::path::{Path, PathBuf};

fn repo(p: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..").join(p)
}

fn dataset() -> PathBuf {
    quadfdi_tests::crazypad_dir()
}

fn vehicle(name: &str) -> VehicleFile {
    VehicleFile::load(&repo(&format!("vehicles/{name}.toml"))).unwrap()
}

/// Convert `class/ctrl_<log>.csv.gz` into `dir`; returns the converted log.
fn converted(dir: &Path, class: &str, log: &str, v: &VehicleFile) -> PathBuf {
    let from = dataset().join(class).join(format!("ctrl_{log}.csv.gz"));
    let to = dir.join(class).join(format!("ctrl_{log}.csv"));
    let n = crazypad::convert(&from, &to, v.rate_hz, &v.params()).unwrap();
    assert!(n > 2000, "{n} rows");
    to
}

fn replayed(dir: &Path, log: &Path, v: &VehicleFile, file: &str) -> ReplayReport {
    let out = dir.join("replay").join(log.file_stem().unwrap());
    let rv = ReplayVehicle::from_file(v, Path::new(file));
    replay::replay_file(log, &rv, &out, replay::Extras::default()).unwrap()
}

/// Seconds from lift-off (first sample above 0.1 m) to the first declaration.
fn after_liftoff(log: &Path, v: &VehicleFile, r: &ReplayReport) -> f64 {
    let lv = LogVehicle {
        model: v.params(),
        rate_hz: v.rate_hz,
    };
    let rows = flightlog::read(log, &lv).unwrap();
    let up = rows
        .iter()
        .find(|r| -r.sensor.pos_ned_m[2] > 0.1)
        .expect("a take-off");
    r.declarations[0].t_s - up.sensor.tick as f64 / v.rate_hz
}

#[test]
fn the_shipped_airframe_files_are_what_identify_fits_on_their_healthy_flights() {
    let dir = out_dir("crazypad-identify");
    let base = vehicle("crazyflie21");
    for (name, logs) in [
        ("crazyflie21-e8", vec!["E8_log00", "E8_log01", "E8_log02"]),
        ("crazyflie21-e9", vec!["E9_log00", "E9_log01"]),
    ] {
        let paths: Vec<PathBuf> = logs
            .iter()
            .map(|l| converted(&dir, "normal_flight", l, &base))
            .collect();
        let refs: Vec<&Path> = paths.iter().map(PathBuf::as_path).collect();
        let (fitted, _) = identify::identify(&base, &refs, name).unwrap();
        let shipped = vehicle(name);
        for m in 0..4 {
            let (a, b) = (fitted.thrust_trim[m], shipped.thrust_trim[m]);
            assert!(
                (a - b).abs() < 1e-9,
                "{name} trim {m}: fitted {a}, shipped {b}"
            );
        }
        assert_eq!(fitted.motor_tau_s, shipped.motor_tau_s, "{name}");
        assert_eq!(fitted.fdi, shipped.fdi, "{name}");
        assert_eq!(shipped.identified.from.len(), logs.len(), "{name}");
    }
}

#[test]
fn healthy_flights_declare_nothing() {
    let dir = out_dir("crazypad-healthy");
    for (log, name) in [
        ("E8_log00", "crazyflie21-e8"),
        ("E8_log01", "crazyflie21-e8"),
        ("E8_log02", "crazyflie21-e8"),
        ("E9_log00", "crazyflie21-e9"),
        ("E9_log01", "crazyflie21-e9"),
    ] {
        let v = vehicle(name);
        let path = converted(&dir, "normal_flight", log, &v);
        let r = replayed(&dir, &path, &v, name);
        assert!(r.declarations.is_empty(), "{log}: {}", r.summary);
        assert_eq!(r.verdict.class, "healthy", "{log}: {:?}", r.verdict);
        assert_eq!(r.rejected, 0, "{log}");
    }
}

#[test]
fn a_cut_propeller_is_declared_on_its_motor_and_its_loss_grows_with_the_cut() {
    let dir = out_dir("crazypad-cut");
    let v = vehicle("crazyflie21-e8");
    let mut mean_loss = Vec::new();
    let mut within_2_s = 0;
    let mut flights = 0;
    let mut one_kind = 0;
    for (class, logs) in [
        (
            "cut_propeller_M3_2.5mm_2.5mm_42mm",
            ["E8_log00", "E8_log01", "E8_log02"],
        ),
        (
            "cut_propeller_M3_3.5mm_3.5mm_40mm",
            ["E8_log00", "E8_log01", "E8_log02"],
        ),
        (
            "cut_propeller_M3_4mm_4mm_39mm",
            ["E8_log00", "E8_log01", "E8_log02"],
        ),
    ] {
        let mut losses = Vec::new();
        for log in logs {
            let path = converted(&dir, class, log, &v);
            let r = replayed(&dir, &path, &v, "crazyflie21-e8");
            // The Crazyflie's M3 (rear-left) is the project's motor 4; nothing else is declared.
            assert!(
                !r.declarations.is_empty(),
                "{class} {log}: nothing declared"
            );
            assert!(
                r.declarations.iter().all(|d| d.motor == 4),
                "{class} {log}: {}",
                r.summary
            );
            // Decisions start 1 s after the lift-off (the vehicle file's tuning); the issue's
            // aim is a declaration within 2 s of it.
            let dt = after_liftoff(&path, &v, &r);
            assert!(
                (1.0..=3.0).contains(&dt),
                "{class} {log}: declared {dt:.2} s after lift-off"
            );
            flights += 1;
            within_2_s += usize::from(dt <= 2.0);
            let g = r.end.gamma_flying[3];
            assert!((0.05..=0.6).contains(&g), "{class} {log}: γ̂ {g}");
            losses.push(g);
            // Each log lands, waits 5 s and flies again: the cut propeller is the same loss
            // through it (fdi_proc::relaunch), not one that went away and came back.
            one_kind += usize::from(r.declarations.iter().all(|d| d.kind == "loss"));
        }
        mean_loss.push(losses.iter().sum::<f64>() / losses.len() as f64);
    }
    // Two thirds at least (with δ_w's noise measured over 0.2 s at the log's 101 Hz, the
    // take-off's rocking held it high and 4 of these 9 were declared within 2 s).
    assert!(
        3 * within_2_s >= 2 * flights,
        "{within_2_s} of {flights} declared within 2 s of the lift-off"
    );
    assert!(
        one_kind + 1 >= flights,
        "{one_kind} of {flights} called a loss through the landing and the second flight"
    );
    assert!(
        mean_loss.windows(2).all(|w| w[0] < w[1]),
        "mean γ̂ per cut 42, 40, 39 mm: {mean_loss:?}"
    );
}

#[test]
fn the_converter_mixes_renumbers_and_turns_the_frames() {
    let dir = out_dir("crazypad-convert");
    let v = vehicle("crazyflie21");
    let path = converted(&dir, "normal_flight", "E8_log00", &v);
    let lv = LogVehicle {
        model: v.params(),
        rate_hz: v.rate_hz,
    };
    let rows = flightlog::read(&path, &lv).unwrap();
    // On the ground at the start: motors off, gravity along −z of FRD, level.
    let first = &rows[1];
    assert_eq!(
        first.command.unwrap().flight_mode(),
        Some(shared_types::FlightMode::Disarmed)
    );
    assert!((first.sensor.accel_mps2[2] + 9.8).abs() < 0.1);
    // In hover the vehicle is up (NED d < 0) and every motor spins.
    let hover = rows
        .iter()
        .find(|r| -r.sensor.pos_ned_m[2] > 0.45)
        .expect("hover");
    let c = hover.command.unwrap();
    assert!(c.rpm_cmd.iter().all(|&w| w > 0.0));
    // The mixer, renumbered: project motor 1 is the Crazyflie's M4.
    let m = crazypad::cf_motors(40_000.0, 1_000.0, 500.0, 100.0);
    assert_eq!(m[3], 40_000.0 + 500.0 + 250.0 - 100.0);
    let e = replay::logs_in(&dir).unwrap();
    assert_eq!(e.len(), 1);
}

#[test]
fn weights_taped_near_a_motor_read_as_a_load_towards_it_not_as_damage() {
    let dir = out_dir("crazypad-load");
    let v = vehicle("crazyflie21-e8");
    // The Crazyflie's M4 (front-left) is the project's motor 1, its M3 (rear-left) motor 4.
    for (class, towards) in [
        ("add_weight_W1_near_M4", vec![1u8]),
        ("add_weight_W1_near_M3_M4", vec![1, 4]),
    ] {
        for log in ["E8_log00", "E8_log01", "E8_log02"] {
            let path = converted(&dir, class, log, &v);
            let r = replayed(&dir, &path, &v, "crazyflie21-e8");
            assert_eq!(r.verdict.class, "load", "{class} {log}: {:?}", r.verdict);
            assert_eq!(r.verdict.motors, towards, "{class} {log}: {:?}", r.verdict);
        }
    }
}

#[test]
fn a_converted_folder_is_labelled_from_its_classes_and_replay_counts_its_verdicts() {
    use monitor_proc::confusion::Label;
    let dir = out_dir("crazypad-labelled");
    let input = dir.join("input");
    let copy = |class: &str, log: &str| {
        std::fs::create_dir_all(input.join(class)).unwrap();
        let name = format!("ctrl_{log}.csv.gz");
        std::fs::copy(
            dataset().join(class).join(&name),
            input.join(class).join(&name),
        )
        .unwrap();
    };
    for class in [
        "normal_flight",
        "cut_propeller_M3_3mm_3mm_41mm",
        "add_weight_W1_near_M4",
    ] {
        for log in ["E8_log00", "E8_log01", "E8_log02"] {
            copy(class, log);
        }
    }
    // The other airframe's healthy flight, replayed with its own vehicle file.
    copy("normal_flight", "E9_log00");
    let v = vehicle("crazyflie21-e8");
    let logs = dir.join("logs");
    let plan = crazypad::plan(&input, &logs).unwrap();
    for (from, to) in &plan {
        crazypad::convert(from, to, v.rate_hz, &v.params()).unwrap();
    }
    let (truth, n) = crazypad::write_labels(&plan, &input, &logs)
        .unwrap()
        .unwrap();
    assert_eq!(n, 10);
    let text = std::fs::read_to_string(&truth).unwrap();
    assert!(
        text.contains("cut_propeller_M3_3mm_3mm_41mm/ctrl_E8_log01.csv,damage 4")
            && text.contains("add_weight_W1_near_M4/ctrl_E8_log02.csv,load 1"),
        "{text}"
    );
    let vehicles = replay::Vehicles {
        default: ReplayVehicle::from_file(&v, Path::new("crazyflie21-e8")),
        by_pattern: vec![(
            "E9".into(),
            ReplayVehicle::from_file(&vehicle("crazyflie21-e9"), Path::new("crazyflie21-e9")),
        )],
    };
    let out = dir.join("replay");
    let r =
        replay::replay_all_with(&logs, None, &vehicles, &out, replay::Extras::default()).unwrap();
    assert_eq!(r.reports.len(), 10, "truth.csv is not replayed as a log");
    for rep in &r.reports {
        let e9 = rep.log.contains("E9");
        assert_eq!(
            rep.vehicle.contains("crazyflie21-e9"),
            e9,
            "{}: {}",
            rep.log,
            rep.vehicle
        );
    }
    let c = r.confusion.expect("a labelled folder gives a matrix");
    let l = |t: &str| Label::parse(t).unwrap();
    assert_eq!(c.count(&l("healthy"), &l("healthy")), 4);
    assert_eq!(c.count(&l("damage 4"), &l("damage 4")), 3);
    assert_eq!(c.count(&l("load 1"), &l("load")), 3);
    assert_eq!((c.flights(), c.agree(), c.unlabelled), (10, 10, 0));
    let table = std::fs::read_to_string(out.join("confusion.txt")).unwrap();
    assert!(table.contains("10 of 10 flights agree"), "{table}");
}

#[test]
fn a_raw_usd_log_converts_and_replays_as_the_datasets_csv_of_the_same_flight() {
    let dir = out_dir("crazypad-raw");
    let v = vehicle("crazyflie21-e8");
    let class = "cut_propeller_M3_3mm_3mm_41mm";
    let raw = repo("tests/data/crazypad-raw");
    let plan = crazypad::plan(&raw, &dir.join("raw")).unwrap();
    assert_eq!(
        plan.len(),
        1,
        "the LICENSE and README are not logs: {plan:?}"
    );
    let (from, to) = &plan[0];
    assert!(
        to.ends_with(format!("{class}/ctrl_E8_log00.csv")),
        "{}",
        to.display()
    );
    let n = crazypad::convert(from, to, v.rate_hz, &v.params()).unwrap();
    let csv = converted(&dir.join("csv"), class, "E8_log00", &v);
    let lv = LogVehicle {
        model: v.params(),
        rate_hz: v.rate_hz,
    };
    let (a, b) = (
        flightlog::read(to, &lv).unwrap(),
        flightlog::read(&csv, &lv).unwrap(),
    );
    assert_eq!((n, a.len()), (b.len(), b.len()));
    for (x, y) in a.iter().zip(&b) {
        // The CSV rounds the gyro to 1e-5 rad/s and the accelerometer to 1e-4 m/s².
        assert_eq!(x.sensor.tick, y.sensor.tick);
        for k in 0..3 {
            assert!((x.sensor.gyro_radps[k] - y.sensor.gyro_radps[k]).abs() < 2e-5);
        }
        assert!((x.sensor.accel_mps2[2] - y.sensor.accel_mps2[2]).abs() < 1e-4);
    }
    let (ra, rb) = (
        replayed(&dir.join("a"), to, &v, "crazyflie21-e8"),
        replayed(&dir.join("b"), &csv, &v, "crazyflie21-e8"),
    );
    assert_eq!(ra.verdict.class, "damage");
    assert_eq!(ra.verdict.motors, vec![4]);
    assert_eq!(ra.summary, rb.summary);
}
