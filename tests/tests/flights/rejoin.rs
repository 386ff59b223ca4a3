//! An FDI that (re)joins a vehicle already in flight learns from the flight, raises no
//! false alarm, and detects a fault injected after it joined — in-process, deterministic, over
//! several seeds and both conditions (the multi-process restart is in processes/reliability.rs).

use controller_proc::Controller;
use fdi_proc::Fdi;
use plant_proc::Plant;
use quadfdi_tests::square;
use shared_types::{CommandSample, HealthSample, TICK_S};

/// Fly the square; the FDI is replaced by a fresh one at `join_s`. Returns (first detection tick
/// of motor `m` after the fault, ticks with a flag on a healthy motor, the FDI's rejoined flag).
fn fly(disturbed: bool, seed: u64, m: u8, join_s: f64) -> (Option<u64>, u64, bool) {
    let mut s = square("rejoin", disturbed, &quadfdi_tests::step_fault(m, 0.2));
    s.seed = seed;
    let mut plant = Plant::new(&s);
    let mut ctrl = Controller::new(&s);
    let mut fdi = Fdi::new(&s);
    let (mut cmd, mut health): (Option<CommandSample>, Option<HealthSample>) = (None, None);
    let join = (join_s / TICK_S) as u64;
    let (mut det, mut false_flags) = (None, 0);
    for k in 0..s.ticks() {
        if k == join {
            fdi = Fdi::new(&s); // the restarted process: no history at all
        }
        let sensor = plant.sense();
        let truth = plant.truth();
        let c = ctrl.step(&sensor, health.as_ref());
        let h = fdi.step(&sensor, cmd.as_ref());
        for i in 0..4 {
            if h.declared().contains(i) && truth.health_w[i] >= 1.0 {
                false_flags += 1;
            }
        }
        if det.is_none() && h.declared().contains(usize::from(m - 1)) {
            det = Some(k);
        }
        plant.apply(&c);
        plant.step();
        cmd = Some(c);
        health = Some(h);
    }
    (det, false_flags, fdi.rejoined())
}

#[test]
fn an_fdi_restarted_in_flight_rejoins_without_false_alarm_and_detects_a_later_fault() {
    for disturbed in [false, true] {
        for seed in 1..=4 {
            for m in [1, 3] {
                let (det, false_flags, rejoined) = fly(disturbed, seed, m, 12.0);
                assert!(rejoined, "the new FDI knows it joined in flight");
                assert_eq!(
                    false_flags, 0,
                    "disturbed {disturbed} seed {seed}: false alarm after rejoining"
                );
                let det = det.expect("the fault at 20 s is detected after the rejoin");
                let after = (det as f64 * TICK_S) - 20.0;
                assert!(
                    (0.0..=0.15).contains(&after),
                    "disturbed {disturbed} seed {seed} motor {m}: detected {after} s after onset"
                );
            }
        }
    }
}

#[test]
fn a_missing_command_is_a_held_command_not_a_disarm() {
    use shared_types::samples::FdiPhase;
    let s = square("gap", true, &quadfdi_tests::step_fault(4, 0.2));
    let mut plant = Plant::new(&s);
    let mut ctrl = Controller::new(&s);
    let mut fdi = Fdi::new(&s);
    let (mut cmd, mut health): (Option<CommandSample>, Option<HealthSample>) = (None, None);
    let mut det = None;
    for k in 0..25_000u64 {
        let sensor = plant.sense();
        let c = ctrl.step(&sensor, health.as_ref());
        // The FDI lagged and found no command for these ticks (as in a loaded real-time run).
        let given = if (15_000..15_005).contains(&k) || (19_990..19_993).contains(&k) {
            None
        } else {
            cmd.as_ref()
        };
        let h = fdi.step(&sensor, given);
        if k > 12_000 {
            assert!(
                h.phase >= FdiPhase::Monitoring as u8,
                "tick {k}: phase fell back to {}",
                h.phase
            );
            assert!(h.fault_mask & 0b0111 == 0, "tick {k}: false alarm");
        }
        if det.is_none() && h.fault_mask & 0b1000 != 0 {
            det = Some(k);
        }
        plant.apply(&c);
        plant.step();
        cmd = Some(c);
        health = Some(h);
    }
    let det = det.expect("the loss on motor 4 is still detected");
    assert!((20_000..=20_050).contains(&det), "detected at tick {det}");
}
