//! The thesis matrix, in-process. Every fault detected and isolated to the right motor,
//! no false alarm anywhere, detection ≤ 0.15 s (median ≤ 0.10 s), magnitude error ≤ 2 pp for
//! sudden and ≤ 5 pp for gradual faults, mission completed — for the shipped seed and ten others.

use monitor_proc::campaign::thesis_scenarios;
use monitor_proc::inprocess::{RunOptions, run};
use monitor_proc::report::Report;
use shared_types::Scenario;

fn check(r: &Report, s: &Scenario) -> Vec<f64> {
    let who = format!("{} seed {}", r.scenario, s.seed);
    assert_eq!(r.false_alarms, 0, "{who}: false alarm");
    assert!(
        r.tracking.mission_completed,
        "{who}: mission not completed: {:?}",
        r.tracking
    );
    assert_eq!(r.faults.len(), s.faults.len());
    let mut det = Vec::new();
    for (f, spec) in r.faults.iter().zip(&s.faults) {
        assert!(f.detected, "{who}: fault on motor {} missed", spec.motor);
        assert_eq!(
            f.isolated_motor, spec.motor,
            "{who}: isolated to the wrong motor"
        );
        let t = f.detection_time_s.unwrap();
        assert!(t <= 0.15, "{who}: detection took {t} s");
        let limit = if spec.kind_name() == "step" { 2.0 } else { 5.0 };
        let e = f.magnitude_error_pp.unwrap();
        assert!(e <= limit, "{who}: magnitude error {e} pp > {limit}");
        det.push(t);
    }
    det
}

fn sweep(filter: &str, seeds: std::ops::Range<u64>) -> Vec<f64> {
    let mut det = Vec::new();
    for s in thesis_scenarios()
        .into_iter()
        .filter(|s| s.name.starts_with(filter))
    {
        for extra in seeds.clone() {
            let s = Scenario {
                seed: s.seed + extra,
                ..s.clone()
            };
            det.extend(check(&run(&s, RunOptions::default()).report, &s));
        }
    }
    det
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn the_thesis_matrix_meets_every_target_with_its_own_seed() {
    let det = sweep("", 0..1);
    assert_eq!(det.len(), 24, "24 faulty scenarios");
    assert!(median(det) <= 0.10);
}

#[test]
fn nominal_flights_raise_no_alarm_over_eleven_seeds() {
    assert!(sweep("nominal", 0..11).is_empty());
}

#[test]
fn sudden_losses_meet_the_targets_over_ten_other_seeds() {
    let det = sweep("sudden", 1..11);
    assert_eq!(det.len(), 80);
    assert!(median(det) <= 0.10);
}

#[test]
fn ramp_losses_meet_the_targets_over_ten_other_seeds() {
    let det = sweep("ramp", 1..11);
    assert_eq!(det.len(), 80);
    assert!(median(det) <= 0.10);
}

#[test]
fn staged_losses_meet_the_targets_over_ten_other_seeds() {
    let det = sweep("staged", 1..11);
    assert_eq!(det.len(), 80);
    assert!(median(det) <= 0.10);
}
