//! The FDI on a companion computer: a recorded simulated run played by pymavlink (PyPI), through
//! `examples/python/autopilot_player.py`, as an autopilot's MAVLink stream (HIGHRES_IMU,
//! ATTITUDE, LOCAL_POSITION_NED, ACTUATOR_OUTPUT_STATUS at the log's 1 kHz, on the real clock)
//! to `fdi-proc --mavlink`; the FDI declares the motor the run declared, within one sample of
//! the run's time, with the run's magnitude, and publishes every health sample on iceoryx2; a
//! stray sender's garbage on the same port changes nothing.

use quadfdi_tests::machine;
use quadfdi_tests::procs::{bin, domain, free_udp_port, out_dir, report};
use quadfdi_tests::runs::{hover, wait, write};
use quadfdi_tests::watch::Declarations;
use std::io::{BufRead, BufReader, Read};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::Duration;

#[test]
fn an_fdi_fed_by_an_autopilots_mavlink_stream_declares_what_the_run_declared() {
    let _turn = machine::turn();
    let py = quadfdi_tests::python::with(&[("pymavlink", "pymavlink==2.4.50")]);
    let dir = out_dir("companion");
    let fault = "[[fault]]\nmotor = 3\nkind = \"step\"\nstart_s = 3.0\neffectiveness = 0.75\n";
    let file = write(&dir, &hover(6.0, fault));

    // The recorded run: in-process, with its flight log.
    let recorded = Command::new(bin("monitor-proc"))
        .args(["run", "--mode", "inprocess", "--flight-log", "--quiet"])
        .arg("--scenario")
        .arg(&file)
        .arg("--out")
        .arg(&dir)
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(recorded.success(), "the recorded run failed");
    let r = report(&dir);
    let d = &r["declarations"][0];
    assert_eq!(d["motor"], 3, "{r}");
    let run_tick = (d["t_s"].as_f64().unwrap() * 1e3).round() as i64;
    let run_gamma = r["faults"][0]["magnitude_est"].as_f64().unwrap();

    // The companion FDI, listening; its health stream watched on iceoryx2.
    let dom = domain("companion");
    let mut health = Declarations::new(&dom);
    let addr = format!("127.0.0.1:{}", free_udp_port());
    let mut fdi = Command::new(bin("fdi-proc"))
        .args(["--mavlink", &format!("udpin:{addr}"), "--domain", &dom])
        .args(["--idle-s", "1"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut said = BufReader::new(fdi.stderr.take().unwrap());
    let mut line = String::new();
    while !line.contains("listening for MAVLink") {
        line.clear();
        assert!(said.read_line(&mut line).unwrap() > 0, "fdi-proc ended");
    }

    // A stray sender first: datagrams that are not MAVLink, and a MAVLink 2 frame with a bad
    // checksum. None of it may stop the FDI or become a sample.
    let stray = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    for _ in 0..50 {
        stray.send_to(b"not mavlink at all", &addr).unwrap();
    }
    let mut bad_crc = vec![0xFD, 9, 0, 0, 0, 1, 1, 0, 0, 0];
    bad_crc.extend([0u8; 9]);
    bad_crc.extend([0xAB, 0xCD]);
    stray.send_to(&bad_crc, &addr).unwrap();

    // The autopilot.
    let script =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/python/autopilot_player.py");
    let mut player = Command::new(&py)
        .arg(&script)
        .arg(dir.join("flight.csv"))
        .args(["--to", &format!("udpout:{addr}")])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    while player.try_wait().unwrap().is_none() || fdi.try_wait().unwrap().is_none() {
        health.drain();
        std::thread::sleep(Duration::from_micros(500));
    }
    health.drain();
    assert!(player.wait().unwrap().success(), "the player failed");
    let status = wait(&mut fdi, Duration::from_secs(5));
    let mut rest = String::new();
    said.read_to_string(&mut rest).unwrap();
    assert!(status.success(), "fdi-proc: {status:?}\n{rest}");
    eprintln!("{rest}");

    // Every row a sample, none refused, every health sample on the domain.
    assert!(
        rest.contains("6000 samples, 0 refused"),
        "fdi-proc said: {rest}"
    );
    assert_eq!(health.samples, 6000);

    // The declaration: the run's motor, within one sample of the run's time, the run's size.
    let first = health.first.expect("the MAVLink-fed FDI declared a motor");
    assert_eq!(first.fault_mask, 0b100, "motor 3 alone");
    let off = first.tick as i64 - run_tick;
    eprintln!(
        "run: motor 3 at tick {run_tick}, γ̂ {run_gamma:.3}; MAVLink-fed: tick {} ({off:+} ms), γ̂ at the end {:.3}",
        first.tick,
        health.last.unwrap().gamma[2]
    );
    assert!(off.abs() <= 1, "declared {off} ms from the run");
    let gamma = health.last.unwrap().gamma[2];
    assert!(
        (gamma - run_gamma).abs() < 0.01,
        "γ̂ {gamma:.4} against the run's {run_gamma:.4}"
    );
    assert!(rest.contains("motor 3 declared at t = "), "{rest}");
}
