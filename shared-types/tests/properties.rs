//! Property tests for the scenario parser and the sample validators — whatever comes
//! in, they answer with a value or an error, never a panic, and they accept only what is valid.

use proptest::prelude::*;
use shared_types::samples::{MAX_ACCEL_MPS2, MAX_GYRO_RADPS};
use shared_types::{CommandSample, FaultProfile, HealthSample, Scenario, SensorSample};

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        any::<f64>(),
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        -100.0..100.0f64,
        -1e7..1e7f64,
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn arbitrary_text_never_panics_the_parser(text in ".{0,400}") {
        let _ = Scenario::from_toml_str(&text, "fuzz.toml");
    }

    #[test]
    fn fault_values_are_accepted_only_inside_their_ranges(
        motor in 0u8..8, eff in any_f64(), start in any_f64(), kind in 0usize..6,
    ) {
        let kinds = ["step", "ramp", "staged", "stuck", "total", "intermittent"];
        let extra = match kinds[kind] {
            "step" => format!("effectiveness = {eff:?}\n"),
            "ramp" => format!("effectiveness = {eff:?}\nend_effectiveness = 0.5\nduration_s = 3.0\n"),
            "staged" => format!("levels = [{eff:?}, 0.5]\nstage_s = 2.0\n"),
            "stuck" => format!("rpm = {:?}\n", eff * 10_000.0),
            "total" => String::new(),
            _ => format!("effectiveness = {eff:?}\nperiod_s = 1.0\nduty = 0.5\n"),
        };
        // Rust prints NaN as `NaN`; TOML spells it `nan` (infinities agree: `inf`).
        let extra = extra.replace("NaN", "nan");
        let text = format!("name = \"p\"\nduration_s = 30.0\n[[fault]]\nmotor = {motor}\nkind = \"{}\"\nstart_s = {:?}\n{extra}", kinds[kind], start);
        let text = text.replace("NaN", "nan");
        match Scenario::from_toml_str(&text, "p.toml") {
            Ok(s) => {
                let f = &s.faults[0];
                prop_assert!((1..=4).contains(&f.motor));
                prop_assert!(f.start_s.is_finite() && (0.0..=30.0).contains(&f.start_s));
                let levels: Vec<f64> = match &f.profile {
                    FaultProfile::Step { effectiveness } => vec![*effectiveness],
                    FaultProfile::Ramp { effectiveness, end_effectiveness, .. } => {
                        vec![*effectiveness, *end_effectiveness]
                    }
                    FaultProfile::Staged { levels, .. } => levels.clone(),
                    FaultProfile::Intermittent { effectiveness, .. } => vec![*effectiveness],
                    FaultProfile::Stuck { .. } | FaultProfile::Total {} => vec![],
                };
                for w in levels {
                    prop_assert!(w.is_finite() && (0.0..=1.0).contains(&w));
                }
                // Every accepted fault gives a physical W at every time.
                for t in [0.0, f.start_s, 29.9] {
                    let w = f.effectiveness_at(t);
                    prop_assert!((0.0..=1.0).contains(&w));
                }
            }
            Err(e) => prop_assert!(e.to_string().starts_with("p.toml"), "{e}"),
        }
    }

    #[test]
    fn sensor_validation_accepts_exactly_finite_physical_samples(
        g in prop::array::uniform3(any_f64()), a in prop::array::uniform3(any_f64()),
        e in prop::array::uniform3(any_f64()), p in prop::array::uniform3(any_f64()),
    ) {
        let s = SensorSample { gyro_radps: g, accel_mps2: a, euler_rad: e, pos_ned_m: p, ..SensorSample::zeroed() };
        let pi = core::f64::consts::PI;
        let ok = g.iter().all(|v| v.is_finite() && v.abs() <= MAX_GYRO_RADPS)
            && a.iter().all(|v| v.is_finite() && v.abs() <= MAX_ACCEL_MPS2)
            && e.iter().all(|v| v.is_finite())
            && e[0].abs() <= pi + 1e-6 && e[1].abs() <= pi / 2.0 + 1e-6 && e[2].abs() <= pi + 1e-6
            && p.iter().all(|v| v.is_finite() && v.abs() <= 10_000.0);
        prop_assert_eq!(s.validate().is_ok(), ok);
    }

    #[test]
    fn command_and_health_validation_never_panic_and_refuse_bad_values(
        t in prop::array::uniform4(any::<u8>()), mode in any::<u8>(), gamma in prop::array::uniform4(any_f64()),
        mask in any::<u8>(), u in prop::array::uniform4(any_f64()),
    ) {
        let c = CommandSample { throttle: t, mode, u_cmd: u, ..CommandSample::zeroed() };
        let c_ok = t.iter().all(|x| *x <= 100) && mode <= 5 && u.iter().all(|x| x.is_finite());
        prop_assert_eq!(c.validate().is_ok(), c_ok);
        let h = HealthSample { gamma, fault_mask: mask, ..HealthSample::zeroed() };
        let h_ok = gamma.iter().all(|g| g.is_finite() && (0.0..=1.0).contains(g)) && mask <= 0b1111;
        prop_assert_eq!(h.validate().is_ok(), h_ok);
    }
}
