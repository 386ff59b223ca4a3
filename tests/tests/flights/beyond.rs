//! Beyond the thesis, in-process on the shipped `scenarios/beyond/*.toml`: two faults
//! at once, an intermittent fault, a stuck motor and a total rotor loss — what is detected,
//! when, on which motor, how large, and of which kind — and how the flight goes on.

use monitor_proc::inprocess::{RunOptions, run};
use monitor_proc::report::{FaultReport, Report};
use monitor_proc::score::TickRecord;
use shared_types::Scenario;

fn fly(file: &str) -> (Report, Vec<TickRecord>) {
    let path = format!("{}/../scenarios/beyond/{file}", env!("CARGO_MANIFEST_DIR"));
    let s = Scenario::from_file(std::path::Path::new(&path)).expect("shipped scenario parses");
    let out = run(&s, RunOptions::default());
    (out.report, out.scorer.records().to_vec())
}

fn detected_within(f: &FaultReport, s: f64) -> f64 {
    let t = f
        .detection_time_s
        .unwrap_or_else(|| panic!("motor {} not detected", f.motor));
    assert!(t <= s, "motor {} detected after {t} s (> {s} s)", f.motor);
    assert!(f.isolation_correct);
    t
}

#[test]
fn two_simultaneous_losses_are_both_isolated_estimated_and_flown_with() {
    for file in [
        "two-adjacent-m1m2-disturbed.toml",
        "two-diagonal-m1m3-disturbed.toml",
    ] {
        let (r, _) = fly(file);
        assert_eq!(r.faults.len(), 2);
        for f in &r.faults {
            detected_within(f, 0.05);
            let e = f.magnitude_error_pp.unwrap();
            assert!(e < 2.0, "{file}: motor {} magnitude error {e} pp", f.motor);
            assert_eq!(f.kind_classified.as_deref(), Some("loss"), "{file}");
        }
        assert_eq!(r.false_alarms, 0, "{file}");
        assert!(
            r.tracking.mission_completed && r.tracking.pos_max_err_m < 0.3,
            "{file}: the allocation uses both estimates ({:?})",
            r.tracking
        );
    }
}

#[test]
fn an_intermittent_fault_is_followed_classified_and_raises_no_false_alarm() {
    let (r, recs) = fly("intermittent-m4-disturbed.toml");
    let f = &r.faults[0];
    detected_within(f, 0.05);
    assert_eq!(f.kind_classified.as_deref(), Some("intermittent"));
    // It can only be told apart after the loss went away and came back (one 2 s period).
    let c = f.classification_time_s.unwrap();
    assert!((1.9..=3.0).contains(&c), "classified after {c} s");
    assert_eq!(r.false_alarms, 0);
    assert!(r.tracking.mission_completed, "{:?}", r.tracking);
    // γ̂ follows the fault coming and going: present half of each period, gone the other.
    let late: Vec<&TickRecord> = recs.iter().filter(|x| x.tick >= 30_000).collect();
    let follows = late
        .iter()
        .filter(|x| (f64::from(x.gamma_est[3]) - (1.0 - f64::from(x.w_true[3]))).abs() < 0.08)
        .count();
    assert!(
        follows as f64 > 0.9 * late.len() as f64,
        "γ̂ within 8 pp of the truth {follows} of {} ticks",
        late.len()
    );
}

#[test]
fn a_stuck_motor_is_isolated_classified_and_flown_around_in_reduced_attitude() {
    for file in ["stuck-m3-disturbed.toml", "stuck-m1-hover-disturbed.toml"] {
        let (r, recs) = fly(file);
        let f = &r.faults[0];
        detected_within(f, 0.05);
        assert_eq!(f.kind_expected, "stuck");
        let c = f.classification_time_s.expect("classified stuck");
        assert!(c <= 0.5, "{file}: classified stuck after {c} s");
        assert_eq!(f.kind_classified.as_deref(), Some("stuck"), "{file}");
        // After the classification the other three rotors fly on with the heading given up:
        // the position stays on the reference for the next 20 s (yaw is free to swing).
        let window = recs
            .iter()
            .filter(|x| (21_000..41_000).contains(&x.tick))
            .collect::<Vec<_>>();
        let worst = window
            .iter()
            .map(|x| {
                (0..3)
                    .map(|i| (f64::from(x.pos[i]) - f64::from(x.pos_ref[i])).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .fold(0.0, f64::max);
        assert!(
            worst < 0.3,
            "{file}: worst position error {worst} m in reduced attitude"
        );
        let yaw_swing = window
            .iter()
            .map(|x| f64::from(x.att[2]).abs())
            .fold(0.0, f64::max);
        assert!(
            yaw_swing > 0.3,
            "{file}: the heading is not held ({yaw_swing} rad)"
        );
        assert_eq!(r.false_alarms, 0, "{file}");
        assert!(r.tracking.mission_completed, "{file}: {:?}", r.tracking);
    }
}

#[test]
fn a_total_rotor_loss_is_classified_at_once_and_the_vehicle_lands_on_two_rotors() {
    use shared_types::FlightMode;
    for file in [
        "total-m1-hover-disturbed.toml",
        "total-m2-square-disturbed.toml",
    ] {
        let (r, recs) = fly(file);
        let f = &r.faults[0];
        detected_within(f, 0.05);
        assert_eq!(f.kind_classified.as_deref(), Some("total"), "{file}");
        // Classified within a few ticks of the declaration: the opposite rotor is stopped then,
        // and every millisecond later adds tumble the relaxed-hover law must survive.
        let c = f.classification_time_s.unwrap();
        assert!(c <= 0.03, "{file}: classified total after {c} s");
        assert_eq!(f.magnitude_est, Some(1.0), "{file}: a dead rotor's γ̂");
        assert_eq!(r.false_alarms, 0, "{file}");
        // Relaxed hover: it turns over neither in the tumble nor later, comes back over the
        // point where the rotor was lost, and lands there (disarmed on the ground at the end).
        assert!(!r.tracking.crashed, "{file}: {:?}", r.tracking);
        assert!(r.tracking.landed, "{file}: {:?}", r.tracking);
        let onset = (f.onset_s * 1000.0).round() as u64;
        let at = |tick: u64| recs.iter().find(|x| x.tick == tick).unwrap();
        let lost_at = at(onset).pos;
        let end = recs.last().unwrap();
        assert_eq!(end.mode, FlightMode::Disarmed as u8, "{file}: not disarmed");
        let miss = (f64::from(end.pos[0] - lost_at[0])).hypot(f64::from(end.pos[1] - lost_at[1]));
        assert!(
            miss < 1.0,
            "{file}: landed {miss} m from where the rotor was lost"
        );
        // What the FDI reports meanwhile: the dead rotor at W = 0 and the two that fly it
        // healthy (the rotor stopped with it is not judged: 1).
        let dead = f.motor as usize - 1;
        for x in recs
            .iter()
            .filter(|x| (onset + 2_000..onset + 12_000).contains(&x.tick))
        {
            for m in 0..4 {
                let w = f64::from(x.w_est[m]);
                let want = if m == dead { 0.0 } else { 1.0 };
                assert!(
                    (w - want).abs() < 0.05,
                    "{file}: W{} = {w} at tick {}",
                    m + 1,
                    x.tick
                );
            }
        }
        // Yaw given up: the vehicle spins (tens of turns) while it holds and descends.
        let mut turns = 0.0;
        for w in recs.windows(2).filter(|w| w[0].tick > onset) {
            let d = f64::from(w[1].att[2] - w[0].att[2]);
            let d = (d + core::f64::consts::PI).rem_euclid(2.0 * core::f64::consts::PI)
                - core::f64::consts::PI;
            turns += d / (2.0 * core::f64::consts::PI);
        }
        assert!(turns.abs() > 10.0, "{file}: {turns} turns after the loss");
    }
}

#[test]
fn the_thesis_losses_stay_classified_as_loss_of_effectiveness() {
    for m in [1, 3] {
        for kind in ["sudden", "ramp", "staged"] {
            let name = format!("{kind}-m{m}-disturbed.toml");
            let path = format!("{}/../scenarios/thesis/{name}", env!("CARGO_MANIFEST_DIR"));
            let s = Scenario::from_file(std::path::Path::new(&path)).unwrap();
            let r = run(&s, RunOptions::default()).report;
            assert_eq!(
                r.faults[0].kind_classified.as_deref(),
                Some("loss"),
                "{name}"
            );
        }
    }
}

#[test]
fn a_five_percent_step_loss_is_found_on_every_motor_and_seed_without_a_false_alarm() {
    // The smallest-loss study's 5 % row (`monitor-proc --example smallest_loss`): the loss sits
    // on the health threshold, so it is the slow path (CUSUM) that finds it.
    let mut times = Vec::new();
    for seed in 0..10 {
        for motor in 1..=4 {
            let text = format!(
                "name = \"loss5\"\nduration_s = 24.0\nseed = {}\n\n[mission]\nkind = \"square\"\n\n{}\n[[fault]]\nmotor = {motor}\nkind = \"step\"\nstart_s = 20.0\neffectiveness = 0.95\n",
                100 + seed,
                monitor_proc::campaign::DISTURBED
            );
            let s = Scenario::from_toml_str(&text, "loss5").unwrap();
            let r = run(&s, RunOptions::default()).report;
            let f = &r.faults[0];
            let t = detected_within(f, 1.0);
            assert_eq!(r.false_alarms, 0, "seed {seed} motor {motor}");
            let e = f.magnitude_error_pp.unwrap_or(f64::INFINITY);
            assert!(e < 2.0, "seed {seed} motor {motor}: magnitude error {e} pp");
            times.push(t);
        }
    }
    times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    assert!(median < 0.3, "median detection {median} s");
    // And the shipped scenario of it, flown to the end: found, estimated, flown with.
    let (r, _) = fly("small-loss-5pct-m2-disturbed.toml");
    let f = &r.faults[0];
    detected_within(f, 1.0);
    assert!(f.magnitude_error_pp.unwrap() < 1.0, "{:?}", f);
    assert_eq!(f.kind_classified.as_deref(), Some("loss"));
    assert_eq!(r.false_alarms, 0);
    assert!(r.tracking.mission_completed, "{:?}", r.tracking);
}
