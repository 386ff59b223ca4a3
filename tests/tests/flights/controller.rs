//! The controller flies the square, nominal and disturbed, and with an ideal FDI the
//! fault-tolerant allocation keeps it on the mission after a motor loses thrust.

use monitor_proc::inprocess::{FdiMode, RunOptions, run};
use quadfdi_tests::{square, step_fault};

fn ideal(ft: bool) -> RunOptions {
    RunOptions {
        fdi: FdiMode::Ideal,
        fault_tolerant: ft,
        keep_streams: true,
        fdi_config: None,
        ..RunOptions::default()
    }
}

#[test]
fn nominal_normal_square_is_flown_and_returns_to_the_start() {
    let out = run(&square("nominal-normal", false, ""), ideal(true));
    let t = &out.report.tracking;
    assert!(t.mission_completed, "{t:?}");
    assert!(
        t.return_error_m <= 0.5 && t.pos_rms_m <= 0.2 && t.pos_max_err_m <= 0.5,
        "{t:?}"
    );
    assert!(!t.crashed);
    assert!(
        out.commands
            .iter()
            .all(|c| c.u_cmd.iter().all(|u| u.is_finite())),
        "no NaN in any command"
    );
    // The square was really flown: the reference visited the far corner.
    let far = out.commands.iter().any(|c| {
        (c.pos_ref_ned_m[0] - 10.0).abs() < 0.01 && (c.pos_ref_ned_m[1] - 10.0).abs() < 0.01
    });
    assert!(far, "the reference never reached (10, 10)");
}

#[test]
fn disturbed_square_meets_the_disturbed_bounds() {
    let out = run(&square("nominal-disturbed", true, ""), ideal(true));
    let t = &out.report.tracking;
    assert!(
        t.mission_completed && t.pos_rms_m <= 0.5 && t.pos_max_err_m <= 1.5,
        "{t:?}"
    );
}

#[test]
fn a_20_percent_loss_on_each_motor_is_flown_with_ideal_fault_tolerant_allocation() {
    for disturbed in [false, true] {
        for m in 1..=4 {
            let s = square("ft", disturbed, &step_fault(m, 0.2));
            let ft = run(&s, ideal(true)).report.tracking;
            let no = run(&s, ideal(false)).report.tracking;
            assert!(
                ft.mission_completed && ft.pos_max_err_m <= 0.5,
                "motor {m} disturbed {disturbed}: {ft:?}"
            );
            // Eq. 4.27 is what keeps the error down: without it the same loss costs several times more.
            assert!(
                no.pos_rms_m > 3.0 * ft.pos_rms_m,
                "motor {m}: FT {ft:?} vs nominal allocation {no:?}"
            );
        }
    }
}

#[test]
fn sixty_percent_loss_is_survived_only_with_the_fault_tolerant_allocation() {
    for m in 1..=4 {
        let s = square("ft60", true, &step_fault(m, 0.6));
        let ft = run(&s, ideal(true)).report.tracking;
        let no = run(&s, ideal(false)).report.tracking;
        assert!(
            ft.mission_completed && ft.pos_max_err_m < 0.5,
            "motor {m}: {ft:?}"
        );
        assert!(
            !no.mission_completed,
            "motor {m}: the nominal allocation should not complete: {no:?}"
        );
    }
}

#[test]
fn health_samples_that_stop_arriving_give_the_nominal_allocation() {
    use controller_proc::Controller;
    use shared_types::{HealthSample, SensorSample};
    let s = square("stale", false, "");
    let mut c = Controller::new(&s);
    let mut sensor = SensorSample::zeroed();
    let mut h = HealthSample::zeroed();
    h.fault_mask = 1;
    h.gamma[0] = 0.3;
    // Fly past take-off so the allocation runs.
    for k in 0..3000 {
        sensor.tick = k;
        sensor.accel_mps2 = [0.0, 0.0, -9.8];
        h.tick = k.saturating_sub(1);
        let cmd = c.step(&sensor, Some(&h));
        if k > 2100 {
            assert_eq!(
                cmd.fault_tolerant, 1,
                "fresh health with a fault: eq. 4.27 active at {k}"
            );
            assert_eq!(cmd.health_tick, k - 1);
        }
    }
    // Health stops: after HEALTH_STALE_TICKS the allocation returns to identity.
    for k in 3000..3100 {
        sensor.tick = k;
        let cmd = c.step(&sensor, None);
        let stale = k - 2998 > controller_proc::HEALTH_STALE_TICKS; // last health was tick 2998
        assert_eq!(cmd.fault_tolerant == 0, stale, "tick {k}");
    }
}
