//! The plant effects that fool model-based FDI on real vehicles (shared_types::effects), each
//! alone at the top of its realistic range, in the disturbed square (thesis Table 5.1) of two
//! seeds: no false alarm and no crash in nominal flight, and a 20 % step at 25 s
//! declared on its motor by the FDI's own first declaration within 50 ms and sized within 2.5 pp.
//! Every effect at once: 40 random flights with a step loss, for the detection aims (their false
//! alarms are the open part of issue 18: `montecarlo --nominal --effects`).

use monitor_proc::campaign::DISTURBED;
use monitor_proc::inprocess::{RunOptions, run};
use monitor_proc::montecarlo::{self, DrawConfig, FaultClass};
use monitor_proc::report::Report;
use shared_types::Scenario;

const EFFECTS: &[(&str, &str)] = &[
    (
        "battery sag",
        "battery_start_v = 16.8\nbattery_end_v = 14.0\nbattery_internal_ohm = 0.04\nbattery_hover_a = 30.0",
    ),
    (
        "payload +20 %",
        "payload_step_at_s = 15.0\npayload_step_fraction = 0.2",
    ),
    (
        "payload -20 %",
        "payload_step_at_s = 15.0\npayload_step_fraction = -0.2",
    ),
    (
        "centre of mass 5 mm",
        "com_offset_m = [0.005, -0.003, 0.002]",
    ),
    (
        "gyro bias and walk",
        "gyro_bias_dps = [1.0, -1.0, 0.5]\ngyro_bias_walk_dps_per_sqrt_s = 0.01",
    ),
    (
        "accel bias and vibration",
        "accel_bias_mps2 = [0.2, -0.2, 0.2]\naccel_vibration_mps2 = 1.0",
    ),
    ("ground effect", "ground_effect = true"),
    ("motor lag 1.5x", "motor_tau_scale = 1.5"),
    ("throttle map -5 %", "throttle_map_error = -0.05"),
    // Half the top of the range; the top is `the_rotor_drag_moment_is_learned_in_cruise`.
    (
        "rotor drag and flapping",
        "rotor_drag_per_s = 0.2\nrotor_hub_height_m = 0.025",
    ),
    ("Dryden turbulence, light", "turbulence_w20_mps = 7.7"),
];

fn scenario(effects: &str, seed: u64, fault: Option<u8>) -> Scenario {
    let fault = fault.map_or(String::new(), |m| {
        format!("[[fault]]\nmotor = {m}\nkind = \"step\"\nstart_s = 25.0\neffectiveness = 0.8\n")
    });
    let text = format!(
        "name = \"effect\"\nduration_s = 40.0\nseed = {seed}\n[mission]\nkind = \"square\"\n{DISTURBED}\n[effects]\n{effects}\n{fault}"
    );
    Scenario::from_toml_str(&text, "effects test").expect("valid scenario")
}

/// What is wrong with the 20 % step at 25 s on motor `seed % 4 + 1` under `effects`: not the
/// FDI's first declaration, later than 50 ms, sized off by more than 2.5 pp, or a false alarm.
fn step_failure(effects: &str, seed: u64) -> Option<String> {
    let m = (seed % 4) as u8 + 1;
    let r = run(&scenario(effects, seed, Some(m)), RunOptions::default()).report;
    let f = &r.faults[0];
    let ok = f.isolation_correct
        && f.detection_time_s.is_some_and(|t| t <= 0.05)
        && f.magnitude_error_pp.is_some_and(|e| e <= 2.5)
        && r.false_alarms == 0;
    (!ok).then(|| {
        format!(
            "seed {seed} 20 % step on motor {m}: isolated {}, detection {:?}, magnitude {:?} pp, {} false alarm(s)",
            f.isolation_correct, f.detection_time_s, f.magnitude_error_pp, r.false_alarms
        )
    })
}

#[test]
fn each_effect_alone_raises_no_false_alarm_and_hides_no_step() {
    let mut bad = Vec::new();
    for (i, (name, body)) in EFFECTS.iter().enumerate() {
        for seed in [900 + i as u64, 950 + i as u64] {
            let r = run(&scenario(body, seed, None), RunOptions::default()).report;
            if r.false_alarms > 0 || r.tracking.crashed {
                bad.push(format!(
                    "{name} seed {seed} nominal: {} false alarm(s), {:?}",
                    r.false_alarms, r.declarations
                ));
            }
            bad.extend(step_failure(body, seed).map(|e| format!("{name} {e}")));
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// Rotor drag and blade flapping at the top of their range (0.4 /s, hubs 5 cm above the centre of
/// mass) in the disturbed square (3 m/s wind, a 2 m/s gust at 10 s), the first twelve seeds of
/// docs/TUNING.md's 30: the in-plane force, and with it the moment, changes with every leg and
/// with the gust, and the FDI learns the hub height the moment acts at (fdi-proc/src/drag.rs).
/// No false declaration in cruise, and a 20 % step at 25 s declared on its motor within 50 ms,
/// sized within 2.5 pp. (Before the hub height was learned, 2 of these twelve declared in
/// cruise, at the gust and 34 s into the square.) A seed whose nominal flight declares within two
/// seconds of the lift-off, before the hub height is learned (it learns from 1 s after the
/// lift-off, τ = 2 s), is counted, not judged: what follows a false declaration is not cruise; at
/// most a quarter may be. That is issue 18's open part: the drag moment met at the lift-off in
/// the wind is taken for an offset load too slowly. Of the 30 seeds, 3 declared there 0.15–0.2
/// s after the lift-off; since a loss must also lean the yaw rate residual its way before the
/// offset is known (`IsolationInputs::shows_yaw`) one does, 1.5 s after it (seed 3008).
/// How long after the lift-off a false declaration counts as the lift-off's, s.
const LIFT_OFF_PHASE_S: f64 = 2.0;

#[test]
fn the_rotor_drag_moment_is_learned_in_cruise() {
    let body = "rotor_drag_per_s = 0.4\nrotor_hub_height_m = 0.05";
    let (mut bad, mut at_liftoff) = (Vec::new(), Vec::new());
    for seed in 3000..3012 {
        let r = run(&scenario(body, seed, None), RunOptions::default()).report;
        let lift = r.tracking.liftoff_s.expect("the vehicle lifts off");
        match r.declarations.iter().find(|d| !d.faulty) {
            Some(d) if d.t_s <= lift + LIFT_OFF_PHASE_S => {
                at_liftoff.push(seed);
                continue;
            }
            Some(d) => bad.push(format!("seed {seed} nominal: declared in cruise, {d:?}")),
            None if r.tracking.crashed => bad.push(format!("seed {seed} nominal: crashed")),
            None => {}
        }
        bad.extend(step_failure(body, seed));
    }
    assert!(
        at_liftoff.len() <= 3,
        "declared at the lift-off: {at_liftoff:?}"
    );
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// 40 flights of `montecarlo --effects` under `master_seed`, each with a fault of `class` (or
/// none), flown on two threads.
fn forty_random_flights(master_seed: u64, class: FaultClass) -> Vec<montecarlo::Verdict> {
    let cfg = DrawConfig {
        classes: vec![class],
        effects: true,
        ..DrawConfig::default()
    };
    let v = montecarlo::study(master_seed, 40, &cfg, 2, None, &|_| {}).expect("the study flies");
    assert_eq!(v.len(), 40);
    v
}

/// Issue 18's short Monte-Carlo: 40 random flights of `montecarlo --effects` with one step loss
/// each (5–60 %, any motor, any moment, every plant effect drawn within its realistic range).
/// Asserted, the detection aims: no panic; every step of 10 % or more declared with the FDI's
/// first declaration on its motor; steps of 20 % or more declared after at most 30 ms median
/// and 60 ms at the 95th percentile, 10–20 % after at most 100 ms median; magnitude error
/// median at most 2 pp; and no healthy motor declared in any flight.
///
/// Before the offset was learned beside a declared motor (session 27; docs/TUNING.md, "The
/// offset beside a declared motor") flights 7, 14 and 31 declared a neighbour after the step;
/// 14 and 31 were an offset unlearned at a declaration at the lift-off. Flight 7 declared the
/// diagonal of a 52 % step 114 ms after it, from what the recovery left of the step's model
/// error, until the diagonal was put on trial through the recovery (session 28;
/// docs/TUNING.md, "The diagonal through the recovery"). With faults of every kind
/// `montecarlo --effects` still declares a healthy motor in 17 of 2,400 flights; no false alarm
/// without faults is asserted by `forty_random_flights_without_faults_declare_nothing`.
#[test]
fn forty_random_steps_with_every_plant_effect_are_found_in_time() {
    let v = forty_random_flights(18_2212, FaultClass::Step);
    let median = |x: &mut Vec<f64>| {
        x.sort_by(f64::total_cmp);
        x[x.len() / 2]
    };
    let (mut large, mut medium, mut sized) = (Vec::new(), Vec::new(), Vec::new());
    for f in &v {
        assert!(f.panicked.is_none(), "{}: {:?}", f.scenario, f.panicked);
        if f.size < 0.10 {
            continue;
        }
        assert!(
            f.detected && f.isolated,
            "{} ({:.0} % step): detected {}, isolated {}",
            f.scenario,
            f.size * 100.0,
            f.detected,
            f.isolated
        );
        let t = f.detection_s.expect("declared");
        if f.size >= 0.20 {
            &mut large
        } else {
            &mut medium
        }
        .push(t);
        sized.extend(f.magnitude_pp);
    }
    assert!(
        large.len() >= 10 && medium.len() >= 5,
        "{} and {}",
        large.len(),
        medium.len()
    );
    let (m20, m10, mag) = (median(&mut large), median(&mut medium), median(&mut sized));
    // (`median` left them sorted.)
    let p95 = large[(large.len() * 95).div_ceil(100) - 1];
    let fa: u32 = v.iter().map(|f| f.false_alarms).sum();
    println!(
        "steps ≥ 20 %: median {m20:.3} s, p95 {p95:.3} s; 10–20 %: median {m10:.3} s; magnitude median {mag:.2} pp; false alarms {fa}"
    );
    assert!(
        m20 <= 0.030 && p95 <= 0.060,
        "≥ 20 %: median {m20} s, p95 {p95} s"
    );
    assert!(m10 <= 0.100, "10–20 %: median {m10} s");
    assert!(mag <= 2.0, "magnitude median {mag} pp");
    let declared_healthy: Vec<&str> = v
        .iter()
        .filter(|f| f.false_alarms > 0)
        .map(|f| f.scenario.as_str())
        .collect();
    assert!(
        declared_healthy.is_empty(),
        "a healthy motor declared: {declared_healthy:?}"
    );
}

/// Issue 18's short Monte-Carlo without faults: 40 random flights of `montecarlo --nominal
/// --effects` (about an hour in the air: missions, winds, turbulence and every plant effect
/// drawn within its realistic range). Asserted: no panic, no declaration at all, and no crash.
#[test]
fn forty_random_flights_without_faults_declare_nothing() {
    let v = forty_random_flights(19_2212, FaultClass::None);
    let bad: Vec<String> = v
        .iter()
        .filter(|f| f.panicked.is_some() || f.false_alarms > 0 || f.outcome == "crashed")
        .map(|f| {
            format!(
                "{}: panicked {:?}, {} false alarm(s), {}",
                f.scenario, f.panicked, f.false_alarms, f.outcome
            )
        })
        .collect();
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// Hover 30 s in the disturbed conditions with one motor's `fault` (a `[[fault]]` body, motor
/// and kind included) and the mass stepping by `fraction` at `at_s`: what is wrong, if the fault
/// is not isolated on its motor, classified `kind`, with nothing else declared.
fn payload_step_problem(
    seed: u64,
    at_s: f64,
    fraction: f64,
    fault: &str,
    kind: &str,
) -> Option<String> {
    let text = format!(
        "name = \"payload-step\"\nduration_s = 30.0\nseed = {seed}\n[mission]\nkind = \"hover\"\n{DISTURBED}\n[effects]\npayload_step_at_s = {at_s}\npayload_step_fraction = {fraction}\n[[fault]]\n{fault}"
    );
    let s = Scenario::from_toml_str(&text, "payload step").expect("valid scenario");
    let r = run(&s, RunOptions::default()).report;
    let f = &r.faults[0];
    let right =
        f.isolation_correct && f.kind_classified.as_deref() == Some(kind) && r.false_alarms == 0;
    (!right).then(|| {
        format!(
            "{}, payload {fraction:+} at {at_s} s: isolated {}, kind {:?}, {} false alarm(s) {:?}",
            fault.replace('\n', " "),
            f.isolation_correct,
            f.kind_classified,
            r.false_alarms,
            r.declarations
        )
    })
}

/// A payload picked up or dropped (±15 % of the mass at 16 s) while a motor is held stuck (from
/// 10 s, at 0.9, 0.97 and 1.02× the hover speed), each motor, hovering in the disturbed
/// conditions: the stuck motor is found, on its motor, classified stuck, and nothing else is
/// declared. The payload moves all four W together; with one motor held, the isolation's fit of
/// the other three and the stuck motor's own level must both take it as shared (docs/TUNING.md,
/// "A stuck motor is modelled from the joint fit, and held out of the median"). With session
/// 19's FDI, 6 of these 24 flights declared a loss on another motor.
#[test]
fn a_payload_with_a_motor_stuck_is_no_loss_of_another() {
    let hover = shared_types::VehicleParams::default().hover_rpm();
    let mut bad = Vec::new();
    for m in 1..=4u8 {
        for fraction in [0.15, -0.15] {
            for (k, scale) in [0.9, 0.97, 1.02].into_iter().enumerate() {
                let seed = 2000 + u64::from(m) * 10 + k as u64;
                let fault = format!(
                    "motor = {m}\nkind = \"stuck\"\nstart_s = 10.0\nrpm = {:.1}\n",
                    hover * scale
                );
                bad.extend(payload_step_problem(seed, 16.0, fraction, &fault, "stuck"));
            }
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// An intermittent motor's estimate follows it on and off with a lag, and what the lag leaves
/// turns roll and pitch the way its diagonal's excess (the motor off, modelled on) or loss (on,
/// modelled off) does; a payload dropped or picked up gives the thrust the sign either needs.
/// Four motors × payload ±15 % × two cycles (70 % for 40 % of 2.6 s, the payload at 16 s; 75 %
/// for half of 1.8 s, at 17.3 s), disturbed hover: the motor is isolated and classified
/// intermittent, and its diagonal is neither stuck nor weak. With the FDI before session 21,
/// 13 of these 16 flights declared the diagonal (docs/TUNING.md, "The diagonal of an
/// intermittent motor").
#[test]
fn a_payload_with_a_motor_intermittent_is_no_fault_of_its_diagonal() {
    let mut bad = Vec::new();
    for m in 1..=4u8 {
        for fraction in [0.15, -0.15] {
            for (k, (at, effectiveness, period, duty)) in
                [(16.0, 0.7, 2.6, 0.4), (17.3, 0.75, 1.8, 0.5)]
                    .into_iter()
                    .enumerate()
            {
                let seed = 3000 + u64::from(m) * 10 + k as u64 * 2 + u64::from(fraction < 0.0);
                let fault = format!(
                    "motor = {m}\nkind = \"intermittent\"\nstart_s = 10.0\neffectiveness = {effectiveness}\nperiod_s = {period}\nduty = {duty}\n"
                );
                bad.extend(payload_step_problem(
                    seed,
                    at,
                    fraction,
                    &fault,
                    "intermittent",
                ));
            }
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// Fly a shipped regression scenario (scenarios/regressions/) in-process.
fn fly_regression(file: &str) -> Report {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios/regressions")
        .join(file);
    let s = Scenario::from_file(&path).expect("shipped scenario parses");
    run(&s, RunOptions::default()).report
}

/// Fly a regression with one loss, on `motor` (1-based), and assert what every such regression
/// must show: that motor declared and no other, isolated, sized within 2 pp, no false alarm.
fn fly_one_loss_regression(file: &str, motor: u8) -> Report {
    let r = fly_regression(file);
    assert_eq!(r.declarations.len(), 1, "{file}: {:?}", r.declarations);
    assert_eq!(r.declarations[0].motor, motor, "{file}");
    let f = &r.faults[0];
    assert!(f.isolation_correct, "{file}: {f:?}");
    let e = f.magnitude_error_pp.expect("a loss is sized");
    assert!(e <= 2.0, "{file}: magnitude error {e} pp");
    assert_eq!(r.false_alarms, 0, "{file}");
    r
}

/// The regression's one fault was declared within `s` seconds of its onset.
fn declared_within(file: &str, r: &Report, s: f64) {
    let f = &r.faults[0];
    assert!(f.detection_time_s.is_some_and(|t| t <= s), "{file}: {f:?}");
}

#[test]
fn a_declaration_keeps_the_offset_learned_before_it() {
    // Two regressions (scenarios/regressions/), each a step after the offset was learned and a
    // payload picked up later. The declaration once gave the offset back to zero, the loss was
    // sized several points off, and the payload step declared a neighbour:
    // - offset-given-back-m3: a 10 % step on motor 3 seconds after the lift-off (sized 16.5 %);
    // - offset-given-back-at-liftoff-m1: a 23.5 % step on motor 1 half a second after it, while
    //   the lift-off's Thau votes still held their freeze (sized 31.5 %).
    for (file, motor) in [
        ("offset-given-back-m3.toml", 3),
        ("offset-given-back-at-liftoff-m1.toml", 1),
    ] {
        let r = fly_one_loss_regression(file, motor);
        declared_within(file, &r, 0.1);
    }
}

#[test]
fn the_offset_is_learned_beside_a_declared_motor() {
    // Two regressions (scenarios/regressions/), each a step from before the arming declared at
    // the lift-off, with a centre-of-mass offset of 4.4–4.8 mm not yet learned. Once nothing
    // learned the offset beside a declared motor (its estimate's error shut the gates), and a
    // neighbour was declared 1.6 s and 14.5 s later.
    for (file, motor) in [
        ("offset-beside-declared-m2.toml", 2),
        ("offset-beside-declared-at-liftoff-m1.toml", 1),
    ] {
        let r = fly_one_loss_regression(file, motor);
        assert!(!r.tracking.crashed, "{file}");
    }
}

#[test]
fn the_diagonal_is_not_declared_through_the_recovery_from_a_large_step() {
    // scenarios/regressions/diagonal-through-the-recovery-m3.toml: a 51.9 % step on motor 3 in
    // turbulence, with inertia and motor-lag errors. Motor 1, its diagonal, was once declared
    // 114 ms later from what the recovery left of motor 3's model error.
    let file = "diagonal-through-the-recovery-m3.toml";
    let r = fly_one_loss_regression(file, 3);
    declared_within(file, &r, 0.05);
    assert!(!r.tracking.crashed, "{file}");
}

#[test]
fn a_payload_picked_up_does_not_kill_a_declared_motor() {
    // scenarios/regressions/payload-is-not-a-dead-rotor-m3.toml: a 48.6 % step on motor 3, then
    // a payload picked up 29 s later. The motor was once classified dead at the payload step,
    // and relaxed hover on two rotors crashed a vehicle whose four rotors could still fly it.
    let r = fly_regression("payload-is-not-a-dead-rotor-m3.toml");
    assert_eq!(r.declarations.len(), 1, "{:?}", r.declarations);
    assert_eq!(r.declarations[0].motor, 3);
    let f = &r.faults[0];
    assert!(f.detection_time_s.is_some_and(|t| t <= 0.05), "{f:?}");
    assert_eq!(f.kind_classified.as_deref(), Some("loss"), "{f:?}");
    let e = f.magnitude_error_pp.expect("a loss is sized");
    assert!(e <= 2.0, "magnitude error {e} pp");
    assert_eq!(r.false_alarms, 0);
    assert!(!r.tracking.crashed, "{:?}", r.tracking);
    assert!(r.tracking.mission_completed, "{:?}", r.tracking);
}

/// Fly nominal regressions (scenarios/regressions/) and assert what each must show: no
/// declaration, no false alarm, no crash.
fn assert_nominal_regressions_declare_nothing(files: &[&str]) {
    for file in files {
        let r = fly_regression(file);
        assert!(r.declarations.is_empty(), "{file}: {:?}", r.declarations);
        assert_eq!(r.false_alarms, 0, "{file}");
        assert!(!r.tracking.crashed, "{file}: {:?}", r.tracking);
    }
}

#[test]
fn a_lift_off_before_the_offset_is_learned_declares_nothing() {
    // Two nominal regressions, each a centre-of-mass offset of about 4 mm that the FDI had not
    // learned yet when decisions started after the lift-off. A loss must then show its yaw
    // reaction torque, and a yaw rate residual that swung the weak-looking motor's way for a few
    // ticks was once taken for it. On the build before (846a53c) a healthy motor was declared
    // within 0.1 s of the report's lift-off (0.07 s after it, and 0.02 s before it), and a
    // second one 0.26 s and 11 s later.
    assert_nominal_regressions_declare_nothing(&[
        "liftoff-offset-turbulent-none.toml",
        "liftoff-offset-slow-climb-none.toml",
    ]);
}

#[test]
fn a_lift_off_whose_torques_are_quiet_awhile_still_needs_the_offset_learned() {
    // Two nominal regressions, centre-of-mass offsets of 5.2 and 6.7 mm in the plane. After the
    // lift-off the W's roll and pitch parts stayed under `com::QUIET_PART` for 50 ms, which then
    // counted the offset as known before it had been learned; the yaw requirement lapsed, and on
    // the build before (3bb2bcc) a healthy motor was declared 0.41 and 0.42 s after the lift-off
    // (and another later in each).
    assert_nominal_regressions_declare_nothing(&[
        "liftoff-offset-known-too-soon-none.toml",
        "liftoff-offset-known-too-soon-turbulent-none.toml",
    ]);
}

#[test]
fn a_lift_off_before_the_hub_height_is_learned_declares_nothing() {
    // Two nominal regressions, each with the rotor hubs 4.4–4.9 cm above the centre of mass and
    // turbulence near the top of its range. The hub height is learned from the in-plane force's
    // fluctuations, which take seconds to come; started at 0, it left the climb's drag moment
    // unexplained, and on the build before (ade6e21) a healthy motor was declared 1.5 and 2.0 s
    // after the lift-off (two more followed in the first).
    assert_nominal_regressions_declare_nothing(&[
        "hub-height-unlearned-turbulent-none.toml",
        "hub-height-unlearned-square-none.toml",
    ]);
}
