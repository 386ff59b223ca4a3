//! Nothing on the 1 kHz path panics or lets a non-finite value out, for any input it can be
//! given: each allocator with arbitrary finite demands and effectiveness, the controller and the
//! FDI stepped with arbitrary valid samples in arbitrary order, the plant with arbitrary valid
//! commands.

use controller_proc::Controller;
use controller_proc::allocation::Allocator;
use controller_proc::relaxed::RelaxedHover;
use fdi_proc::Fdi;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use plant_proc::Plant;
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use shared_types::samples::{MAX_ACCEL_MPS2, MAX_GYRO_RADPS};
use shared_types::{
    CommandSample, FlightMode, HealthSample, Scenario, SensorSample, VehicleParams,
};

fn finite(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
    prop_oneof![lo..hi, Just(0.0), Just(lo), Just(hi), -1e-9..1e-9f64]
}

fn all_finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// A sensor sample that passes validation.
fn sensor() -> impl Strategy<Value = SensorSample> {
    let pi = core::f64::consts::PI;
    (
        prop::array::uniform3(finite(-MAX_GYRO_RADPS, MAX_GYRO_RADPS)),
        prop::array::uniform3(finite(-MAX_ACCEL_MPS2, MAX_ACCEL_MPS2)),
        (
            finite(-pi, pi),
            finite(-pi / 2.0, pi / 2.0),
            finite(-pi, pi),
        ),
        prop::array::uniform3(finite(-1e4, 1e4)),
        prop::array::uniform3(finite(-100.0, 100.0)),
    )
        .prop_map(|(g, a, (r, p, y), pos, v)| SensorSample {
            gyro_radps: g,
            accel_mps2: a,
            euler_rad: [r, p, y],
            pos_ned_m: pos,
            vel_ned_mps: v,
            ..SensorSample::zeroed()
        })
}

/// A command that passes validation.
fn command() -> impl Strategy<Value = CommandSample> {
    (prop::array::uniform4(0u8..=100), 0u8..=5, 0u8..=15, 0u8..=2).prop_map(
        |(throttle, mode, stop, ft)| CommandSample {
            throttle,
            mode,
            motor_stop: stop,
            fault_tolerant: ft,
            ..CommandSample::zeroed()
        },
    )
}

/// A health sample that passes validation.
fn health() -> impl Strategy<Value = HealthSample> {
    (
        0u8..=15,
        any::<u8>(),
        prop::array::uniform4(0.0..=1.0f64),
        prop::array::uniform4(finite(-2.0, 3.0)),
        0.0f32..30_000.0,
    )
        .prop_map(|(mask, kind, gamma, w, stuck)| HealthSample {
            fault_mask: mask,
            kind,
            gamma,
            health_w: w,
            stuck_rpm: stuck,
            ..HealthSample::zeroed()
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn the_allocators_give_finite_speeds_for_any_finite_demand(
        u in prop::array::uniform4(finite(-1e4, 1e4)),
        w in prop::array::uniform4(finite(-10.0, 10.0)),
        j in 0usize..4,
        v_j in finite(-1e9, 1e9),
    ) {
        let al = Allocator::new(&VehicleParams::default());
        let a = al.allocate(&u, &w);
        prop_assert!(all_finite(&a.omega_sq) && all_finite(&a.achieved), "{a:?}");
        prop_assert!(a.omega_sq.iter().all(|x| *x >= 0.0), "{a:?}");
        let a = al.allocate_stuck(&u, &w, j, v_j);
        prop_assert!(all_finite(&a.omega_sq) && all_finite(&a.achieved), "{a:?}");
    }

    #[test]
    fn relaxed_hover_gives_finite_speeds_for_any_finite_state(
        dead in 0usize..4,
        f in prop::array::uniform3(finite(-1e3, 1e3)),
        q in prop::array::uniform4(finite(-1.0, 1.0)),
        omega in prop::array::uniform3(finite(-40.0, 40.0)),
        w in prop::array::uniform4(finite(-10.0, 10.0)),
        spun in any::<bool>(),
    ) {
        let p = VehicleParams::default();
        let mut law = RelaxedHover::new(&p, dead);
        if spun {
            law.commanded(&[0.0; 4], 40.0);
            law.commanded(&[0.0; 4], -40.0);
        }
        let r = UnitQuaternion::try_new(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]), 1e-9)
            .map_or(Matrix3::identity(), |u| *u.to_rotation_matrix().matrix());
        let (v, t, _) = law.allocate(&Vector3::from(f), &r, &Vector3::from(omega), &w);
        prop_assert!(all_finite(&v) && t.is_finite(), "{v:?} {t}");
        // Exactly at the ends of the thrust range (where the bounds can cross by an ulp).
        let (v, _, _) = law.allocate(&Vector3::new(0.0, 0.0, 1e9), &r, &Vector3::from(omega), &w);
        prop_assert!(all_finite(&v));
    }

    #[test]
    fn the_controller_answers_any_valid_samples_with_a_valid_command(
        steps in prop::collection::vec((sensor(), prop::option::of(health()), 1u64..2000), 1..60),
    ) {
        let mut c = Controller::new(&Scenario::builtin_default());
        let mut tick = 0;
        for (mut s, h, dt) in steps {
            tick += dt;
            s.tick = tick;
            let h = h.map(|mut h| { h.tick = tick - 1; h });
            let cmd = c.step(&s, h.as_ref());
            prop_assert!(cmd.validate().is_ok(), "{cmd:?}");
        }
        prop_assert_eq!(c.guarded(), 0, "the laws themselves stayed finite");
    }

    #[test]
    fn the_fdi_answers_any_valid_samples_with_a_valid_health_sample(
        steps in prop::collection::vec((sensor(), prop::option::of(command()), 1u64..50), 1..80),
    ) {
        let mut f = Fdi::new(&Scenario::builtin_default());
        let mut tick = 0;
        for (mut s, c, dt) in steps {
            tick += dt;
            s.tick = tick;
            let h = f.step(&s, c.as_ref());
            prop_assert!(h.validate().is_ok(), "{h:?}");
        }
        prop_assert_eq!(f.guarded(), 0, "the observers themselves stayed finite");
    }

    #[test]
    fn the_plant_stays_finite_under_any_valid_commands(
        cmds in prop::collection::vec((command(), 1usize..300), 1..20),
    ) {
        let mut p = Plant::new(&Scenario::builtin_default());
        for (c, n) in cmds {
            p.apply(&c);
            for _ in 0..n {
                p.step();
                let s = p.sense();
                prop_assert!(
                    all_finite(&s.gyro_radps) && all_finite(&s.accel_mps2)
                        && all_finite(&s.pos_ned_m) && all_finite(&s.vel_ned_mps),
                    "{s:?}"
                );
            }
        }
    }
}

#[test]
fn a_flying_fdi_and_controller_answer_a_storm_of_random_samples() {
    // Fly to mid-mission first (declared fault, fault-tolerant allocation, learned thresholds),
    // then feed arbitrary valid samples: the state is far from anything the laws were tuned for.
    let s = Scenario::builtin_default();
    let (mut plant, mut ctrl, mut fdi) = (Plant::new(&s), Controller::new(&s), Fdi::new(&s));
    let (mut cmd, mut health) = (None, None);
    for _ in 0..25_000 {
        let sensor = plant.sense();
        let c = ctrl.step(&sensor, health.as_ref());
        health = Some(fdi.step(&sensor, cmd.as_ref()));
        cmd = Some(c);
        plant.apply(&c);
        plant.step();
    }
    assert!(
        health.is_some_and(|h| h.declared().contains(0)),
        "flown to the declared fault"
    );
    let mut runner = proptest::test_runner::TestRunner::deterministic();
    let mut tick = 25_000;
    for _ in 0..20_000 {
        let mut s = sensor().new_tree(&mut runner).unwrap().current();
        let c = command().new_tree(&mut runner).unwrap().current();
        tick += 1;
        s.tick = tick;
        let h = fdi.step(&s, Some(&c));
        assert!(h.validate().is_ok(), "{h:?}");
        let out = ctrl.step(&s, Some(&h));
        assert!(out.validate().is_ok(), "{out:?}");
        assert!(out.flight_mode() != Some(FlightMode::Disarmed) || out.throttle == [0; 4]);
    }
    assert_eq!(
        (fdi.guarded(), ctrl.guarded()),
        (0, 0),
        "no non-finite value arose"
    );
}

#[test]
fn a_non_finite_result_is_held_back_and_counted() {
    // The controller trusts its caller to validate; given a NaN it must still not pass one on.
    let mut c = Controller::new(&Scenario::builtin_default());
    let mut s = SensorSample {
        accel_mps2: [0.0, 0.0, -9.81],
        ..SensorSample::zeroed()
    };
    let mut good = c.step(&s, None);
    while good.flight_mode() == Some(FlightMode::Disarmed) {
        s.tick += 1;
        good = c.step(&s, None);
    }
    s.tick += 1;
    s.gyro_radps[0] = f64::NAN;
    let held = c.step(&s, None);
    assert!(held.validate().is_ok());
    assert_eq!((held.tick, held.throttle), (s.tick, good.throttle));
    assert_eq!(c.guarded(), 1);
    // And it flies on once the measurements are good again.
    s.tick += 1;
    s.gyro_radps[0] = 0.0;
    let next = c.step(&s, None);
    assert!(next.validate().is_ok());
    assert_eq!(c.guarded(), 1);
}
