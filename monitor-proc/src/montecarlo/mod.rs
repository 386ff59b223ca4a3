//! Random flights: scenarios drawn across every key's range, flown in-process on every core,
//! judged flight by flight and summed up in a table (docs/ARCHITECTURE.md §5).
//!
//! Each flight is drawn from its own generator, seeded by the master seed and the flight's index,
//! so one flight of a study is reproduced without the others, and its scenario file (written for
//! every failing flight) reproduces it exactly.
//!
//! What a flight is judged on ([`Verdict`]): no panic; no false alarm; the fault declared, and
//! the FDI's first declaration after the onset naming the faulty motor; the kind the FDI gives it
//! equal to the injected kind; the magnitude within [`MAGNITUDE_PP`] for a loss of effectiveness;
//! and the flight ending as it should (mission completed, or landed in one piece after a total
//! loss).

use crate::inprocess::{self, RunOptions};
use crate::report::Report;
use controller_proc::mission::Mission;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use shared_types::effects::Effects;
use shared_types::scenario::{Disturbance, MissionConfig, MissionKind};
use shared_types::{FaultProfile, FaultSpec, Scenario};
use std::path::Path;

pub mod shard;
pub mod summary;

pub use shard::{Shard, StudyInfo, merge};

/// The smallest step loss drawn in flight.
pub const SMALLEST_STEP: f64 = 0.05;
/// The smallest step loss drawn when it begins on the ground or during the take-off
/// (see [`draw_fault`]).
pub const SMALLEST_STEP_ON_GROUND: f64 = 0.10;

/// The largest magnitude error of a loss of effectiveness, percentage points.
pub const MAGNITUDE_PP: f64 = 2.0;

/// The fault classes a study draws from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FaultClass {
    /// No fault.
    None,
    /// A step loss of 5–60 % at any moment (10–40 % if it begins on the ground).
    Step,
    /// Wear: a ramp from a healthy motor to a 20–50 % loss over 10–40 s, at any moment.
    Ramp,
    /// Two or three stages of growing loss.
    Staged,
    /// Stuck at 0.8–1.05× the hover speed.
    Stuck,
    /// A 20–50 % loss that comes and goes.
    Intermittent,
    /// The rotor lost for good.
    Total,
}

impl FaultClass {
    /// Every class with a fault.
    pub const FAULTY: [FaultClass; 6] = [
        Self::Step,
        Self::Ramp,
        Self::Staged,
        Self::Stuck,
        Self::Intermittent,
        Self::Total,
    ];

    /// Name as in the table.
    pub fn name(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Step => "step",
            Self::Ramp => "ramp",
            Self::Staged => "staged",
            Self::Stuck => "stuck",
            Self::Intermittent => "intermittent",
            Self::Total => "total",
        }
    }
}

/// What a study draws.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DrawConfig {
    /// The fault classes drawn from, uniformly (`[None]`: nominal flights).
    pub classes: Vec<FaultClass>,
    /// Shortest flight, s (a flight is longer when its mission needs it).
    pub min_duration_s: f64,
    /// Draw every plant effect of `[effects]` within its realistic range as well (drawn after
    /// everything else, so the rest of a flight is the same with and without).
    pub effects: bool,
}

impl Default for DrawConfig {
    fn default() -> Self {
        Self {
            classes: FaultClass::FAULTY.to_vec(),
            min_duration_s: 90.0,
            effects: false,
        }
    }
}

/// One drawn flight: the scenario and what was drawn, for the table.
#[derive(Debug, Clone)]
pub struct Drawn {
    /// Index in the study.
    pub index: u64,
    /// The scenario to fly.
    pub scenario: Scenario,
    /// Fault class.
    pub class: FaultClass,
    /// The loss at its largest (γ), 0 without a fault; 1 for a total loss; for a stuck motor its
    /// speed as a fraction of hover.
    pub size: f64,
}

fn uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

fn round(v: f64, digits: i32) -> f64 {
    let k = 10f64.powi(digits);
    (v * k).round() / k
}

/// The mission: square (sides 4–12 m at 0.5–2 m/s) or hover, 3–10 m up.
fn draw_mission(rng: &mut ChaCha8Rng) -> MissionConfig {
    MissionConfig {
        kind: if rng.random_bool(0.5) {
            MissionKind::Square
        } else {
            MissionKind::Hover
        },
        altitude_m: round(uniform(rng, 3.0, 10.0), 2),
        side_m: round(uniform(rng, 4.0, 12.0), 2),
        speed_mps: round(uniform(rng, 0.5, 2.0), 2),
        takeoff_at_s: round(uniform(rng, 1.0, 3.0), 2),
    }
}

/// Wind up to 4 m/s from any direction, a gust of up to 2 m/s, noise and model errors within the
/// thesis's ranges (Table 5.1).
fn draw_disturbance(rng: &mut ChaCha8Rng, duration_s: f64) -> Disturbance {
    let speed = uniform(rng, 0.0, 4.0);
    let dir = uniform(rng, 0.0, core::f64::consts::TAU);
    Disturbance {
        wind_ned_mps: [
            round(speed * dir.cos(), 3),
            round(speed * dir.sin(), 3),
            0.0,
        ],
        gust_ned_mps: [
            round(uniform(rng, -2.0, 2.0), 3),
            round(uniform(rng, -2.0, 2.0), 3),
        ],
        gust_at_s: round(uniform(rng, 5.0, duration_s - 5.0), 2),
        gust_tau_s: round(uniform(rng, 0.3, 2.0), 3),
        attitude_noise_deg: round(uniform(rng, 0.0, 2.0), 3),
        gyro_noise_dps: round(uniform(rng, 0.0, 2.0), 3),
        accel_noise_mps2: round(uniform(rng, 0.0, 0.1), 4),
        position_noise_m: round(uniform(rng, 0.0, 0.05), 4),
        velocity_noise_mps: round(uniform(rng, 0.0, 0.05), 4),
        inertia_error: round(uniform(rng, -0.15, 0.15), 4),
        motor_model_error: round(uniform(rng, -0.05, 0.05), 4),
    }
}

/// Every plant effect within its realistic range (shared_types::effects): a 4S pack sagging
/// from 15.0–16.8 V toward as low as 14.0 V over the flight with 10–40 mΩ and 15–30 A at hover; half the
/// flights pick up or drop up to 20 % of the mass mid-flight; the centre of mass up to 5 mm off
/// on each axis; gyro bias up to 1 °/s with a walk up to 0.01 °/s/√s; accelerometer bias up to
/// 0.2 m/s² and vibration up to 1 m/s²; ground effect; the motor lag 0.6–1.5× and the throttle
/// map ±5 % off what the autopilot assumes; rotor drag 0.1–0.4 /s with the hubs 0–5 cm above
/// the centre of mass; Dryden turbulence from calm to light (W20 0–7.7 m/s).
fn draw_effects(rng: &mut ChaCha8Rng, s: &Scenario) -> Effects {
    let start = round(uniform(rng, 15.0, 16.8), 3);
    let payload = rng.random_bool(0.5);
    let t0 = s.mission.takeoff_at_s + 10.0;
    let sym = |r: &mut ChaCha8Rng, a: f64, digits: i32| round(uniform(r, -a, a), digits);
    Effects {
        battery_start_v: start,
        battery_end_v: round(uniform(rng, 14.0, start), 3),
        battery_internal_ohm: round(uniform(rng, 0.01, 0.04), 4),
        battery_hover_a: round(uniform(rng, 15.0, 30.0), 2),
        payload_step_at_s: if payload {
            round(uniform(rng, t0, (s.duration_s - 20.0).max(t0)), 2)
        } else {
            0.0
        },
        payload_step_fraction: if payload { sym(rng, 0.2, 3) } else { 0.0 },
        com_offset_m: [sym(rng, 0.005, 4), sym(rng, 0.005, 4), sym(rng, 0.005, 4)],
        gyro_bias_dps: [sym(rng, 1.0, 3), sym(rng, 1.0, 3), sym(rng, 1.0, 3)],
        gyro_bias_walk_dps_per_sqrt_s: round(uniform(rng, 0.0, 0.01), 5),
        accel_bias_mps2: [sym(rng, 0.2, 3), sym(rng, 0.2, 3), sym(rng, 0.2, 3)],
        accel_vibration_mps2: round(uniform(rng, 0.0, 1.0), 3),
        ground_effect: true,
        rotor_radius_m: 0.127,
        motor_tau_scale: round(uniform(rng, 0.6, 1.5), 3),
        throttle_map_error: sym(rng, 0.05, 4),
        rotor_drag_per_s: round(uniform(rng, 0.1, 0.4), 3),
        rotor_hub_height_m: round(uniform(rng, 0.0, 0.05), 4),
        turbulence_w20_mps: round(uniform(rng, 0.0, 7.7), 2),
    }
}

/// A fault profile of `class` and its size for the table; `None` for [`FaultClass::None`].
///
/// A step that begins `on_ground` (before or during the take-off) is a weak motor the vehicle
/// must still lift off with: 10–40 % (larger ones leave too little thrust to climb). In flight
/// the smallest is 5 %, the FDI's own floor on a motor's W (`FdiConfig::floor_w`). Below 10 %
/// during the take-off the FDI's centre-of-mass learner, which learns from the lift-off on,
/// takes the roll and pitch part of a small weak motor for an offset of the centre of mass and
/// the magnitude comes out low (docs/TUNING.md "Small losses at the lift-off": a 7 % step 0.6 s
/// after the take-off command read as 2.8 %); that is a limit of what the FDI can tell apart
/// there, stated rather than drawn.
fn draw_fault(
    rng: &mut ChaCha8Rng,
    class: FaultClass,
    hover_rpm: f64,
    on_ground: bool,
) -> Option<(FaultProfile, f64)> {
    Some(match class {
        FaultClass::None => return None,
        FaultClass::Step => {
            let (smallest, largest) = if on_ground {
                (SMALLEST_STEP_ON_GROUND, 0.40)
            } else {
                (SMALLEST_STEP, 0.60)
            };
            let loss = round(uniform(rng, smallest, largest), 3);
            (
                FaultProfile::Step {
                    effectiveness: round(1.0 - loss, 3),
                },
                loss,
            )
        }
        FaultClass::Ramp => {
            let loss = round(uniform(rng, 0.20, 0.50), 3);
            (
                FaultProfile::Ramp {
                    effectiveness: 1.0,
                    end_effectiveness: round(1.0 - loss, 3),
                    duration_s: round(uniform(rng, 10.0, 40.0), 2),
                },
                loss,
            )
        }
        FaultClass::Staged => {
            let n = if rng.random_bool(0.5) { 2 } else { 3 };
            let mut loss = uniform(rng, 0.10, 0.25);
            let mut levels = Vec::with_capacity(n);
            for _ in 0..n {
                levels.push(round(1.0 - loss, 3));
                loss = (loss + uniform(rng, 0.10, 0.20)).min(0.6);
            }
            let size = 1.0 - levels.last().copied().unwrap_or(1.0);
            (
                FaultProfile::Staged {
                    levels,
                    stage_s: round(uniform(rng, 5.0, 12.0), 2),
                },
                size,
            )
        }
        FaultClass::Stuck => {
            let k = uniform(rng, 0.8, 1.05);
            (
                FaultProfile::Stuck {
                    rpm: round(k * hover_rpm, 1),
                },
                k,
            )
        }
        FaultClass::Intermittent => {
            let loss = round(uniform(rng, 0.20, 0.50), 3);
            (
                FaultProfile::Intermittent {
                    effectiveness: round(1.0 - loss, 3),
                    period_s: round(uniform(rng, 1.5, 4.0), 2),
                    duty: round(uniform(rng, 0.3, 0.7), 3),
                },
                loss,
            )
        }
        FaultClass::Total => (FaultProfile::Total {}, 1.0),
    })
}

/// Flight `index` of the study `master_seed`.
pub fn draw(master_seed: u64, index: u64, cfg: &DrawConfig) -> Drawn {
    let mut rng = ChaCha8Rng::seed_from_u64(master_seed);
    rng.set_stream(index);
    let mission = draw_mission(&mut rng);
    // Long enough for the mission and 20 s of hold after it.
    let end = mission.takeoff_at_s + Mission::new(&mission, Vector3::zeros()).end_s();
    let duration_s = round(cfg.min_duration_s.max(end + 20.0), 1);
    let disturbance = draw_disturbance(&mut rng, duration_s);
    let class = cfg.classes[rng.random_range(0..cfg.classes.len())];
    let seed = rng.random::<u32>().into();
    let mut scenario = Scenario {
        name: format!("flight-{index:05}-{}", class.name()),
        duration_s,
        seed,
        vehicle: Default::default(),
        mission,
        disturbance,
        effects: Default::default(),
        faults: Vec::new(),
    };
    let mut size = 0.0;
    let hover = scenario.vehicle_params().hover_rpm();
    if class != FaultClass::None {
        // Onset at least 30 s before the end (long holds after it). Steps and wear from a
        // healthy motor may begin at any moment, on the ground before take-off included; the
        // other kinds at least 12 s after take-off (a stuck or dead motor on the ground is a
        // vehicle that must not take off, not a case for in-flight diagnosis).
        let motor = rng.random_range(1..=4u8);
        let t0 = match class {
            FaultClass::Step | FaultClass::Ramp => 0.0,
            _ => scenario.mission.takeoff_at_s + 12.0,
        };
        let start_s = round(uniform(&mut rng, t0, duration_s - 30.0), 3);
        let on_ground = start_s < scenario.mission.takeoff_at_s + 1.0;
        if let Some((profile, s)) = draw_fault(&mut rng, class, hover, on_ground) {
            size = s;
            scenario.faults.push(FaultSpec {
                motor,
                start_s,
                profile,
            });
        }
    }
    if cfg.effects {
        scenario.effects = draw_effects(&mut rng, &scenario);
    }
    Drawn {
        index,
        scenario,
        class,
        size,
    }
}

/// How one flight went.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Verdict {
    /// Index in the study.
    pub index: u64,
    /// Scenario name.
    pub scenario: String,
    /// Fault class.
    pub class: FaultClass,
    /// Mission kind.
    pub mission: String,
    /// Size of the fault (see [`Drawn::size`]).
    pub size: f64,
    /// A library panicked.
    pub panicked: Option<String>,
    /// The fault was declared on its motor.
    pub detected: bool,
    /// The FDI's first declaration after the onset named the faulty motor.
    pub isolated: bool,
    /// Detection time, s, from the later of the onset and the lift-off (`detection_airborne_s`).
    pub detection_s: Option<f64>,
    /// The kind the FDI gave the motor equals the injected kind.
    pub kind_right: bool,
    /// Kind the FDI gave, if declared.
    pub kind: Option<String>,
    /// Flag episodes on healthy motors.
    pub false_alarms: u32,
    /// Magnitude error, pp (losses of effectiveness only).
    pub magnitude_pp: Option<f64>,
    /// The flight ended as it should.
    pub flight_ok: bool,
    /// How it ended.
    pub outcome: String,
}

impl Verdict {
    /// Judge `report` of flight `d`.
    pub fn judge(d: &Drawn, report: &Report) -> Self {
        let f = report.faults.first();
        let loss = matches!(
            d.class,
            FaultClass::Step | FaultClass::Ramp | FaultClass::Staged
        );
        let total = d.class == FaultClass::Total;
        Self {
            index: d.index,
            scenario: d.scenario.name.clone(),
            class: d.class,
            mission: format!("{:?}", d.scenario.mission.kind).to_lowercase(),
            size: d.size,
            panicked: None,
            detected: f.is_some_and(|f| f.detected),
            isolated: f.is_some_and(|f| f.isolation_correct),
            detection_s: f.and_then(|f| f.detection_airborne_s),
            kind_right: f.is_some_and(|f| f.kind_classified.as_deref() == Some(&f.kind_expected)),
            kind: f.and_then(|f| f.kind_classified.clone()),
            false_alarms: report.false_alarms,
            magnitude_pp: f.filter(|_| loss).and_then(|f| f.magnitude_error_pp),
            flight_ok: report.tracking.mission_completed
                || (total && report.tracking.landed && !report.tracking.crashed),
            outcome: report.tracking.outcome().into(),
        }
    }

    /// A flight that panicked.
    pub fn panicked(d: &Drawn, message: String) -> Self {
        Self {
            index: d.index,
            scenario: d.scenario.name.clone(),
            class: d.class,
            mission: format!("{:?}", d.scenario.mission.kind).to_lowercase(),
            size: d.size,
            panicked: Some(message),
            detected: false,
            isolated: false,
            detection_s: None,
            kind_right: false,
            kind: None,
            false_alarms: 0,
            magnitude_pp: None,
            flight_ok: false,
            outcome: "panicked".into(),
        }
    }

    /// Everything as it should be.
    pub fn passed(&self) -> bool {
        let faulty = self.class != FaultClass::None;
        self.panicked.is_none()
            && self.false_alarms == 0
            && self.flight_ok
            && (!faulty || (self.detected && self.isolated && self.kind_right))
            && self.magnitude_pp.is_none_or(|e| e <= MAGNITUDE_PP)
    }

    /// What went wrong, in words.
    pub fn failures(&self) -> Vec<String> {
        let mut v = Vec::new();
        if let Some(p) = &self.panicked {
            v.push(format!("panicked: {p}"));
            return v;
        }
        let faulty = self.class != FaultClass::None;
        if faulty && !self.detected {
            v.push("fault not detected".into());
        } else if faulty && !self.isolated {
            v.push("first declaration named another motor".into());
        }
        if faulty && self.detected && !self.kind_right {
            v.push(format!(
                "kind {} (injected {})",
                self.kind.as_deref().unwrap_or("-"),
                self.class.name()
            ));
        }
        if self.false_alarms > 0 {
            v.push(format!("{} false alarm(s)", self.false_alarms));
        }
        if let Some(e) = self.magnitude_pp.filter(|e| *e > MAGNITUDE_PP) {
            v.push(format!("magnitude error {e:.2} pp"));
        }
        if !self.flight_ok {
            v.push(format!("flight {}", self.outcome));
        }
        v
    }
}

/// Fly one drawn flight in-process, catching a panic (the test profile unwinds; a release
/// build aborts, which is why [`study`] writes each flight's scenario before flying it).
pub fn fly(d: &Drawn) -> (Verdict, Option<Report>) {
    let result = std::panic::catch_unwind(|| inprocess::run(&d.scenario, RunOptions::default()));
    match result {
        Ok(out) => (Verdict::judge(d, &out.report), Some(out.report)),
        Err(e) => {
            let msg = e
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "panic".into());
            (Verdict::panicked(d, msg), None)
        }
    }
}

/// Fly flights `0..n` of study `master_seed` on `threads` threads; `on_done` sees each verdict
/// as it comes (for a progress bar). When `failures_dir` is given, every flight's scenario is
/// written to `failures_dir/running/` before it flies and moved to `failures_dir/` if it fails
/// (so a flight that aborts the process leaves its reproducer behind) or removed if it passes.
pub fn study(
    master_seed: u64,
    n: u64,
    cfg: &DrawConfig,
    threads: usize,
    failures_dir: Option<&Path>,
    on_done: &(dyn Fn(&Verdict) + Sync),
) -> std::io::Result<Vec<Verdict>> {
    study_shard(
        master_seed,
        n,
        Shard::WHOLE,
        cfg,
        threads,
        failures_dir,
        on_done,
    )
}

/// [`study`] of one shard's flights only.
pub fn study_shard(
    master_seed: u64,
    n: u64,
    shard: Shard,
    cfg: &DrawConfig,
    threads: usize,
    failures_dir: Option<&Path>,
    on_done: &(dyn Fn(&Verdict) + Sync),
) -> std::io::Result<Vec<Verdict>> {
    let next = std::sync::atomic::AtomicU64::new(0);
    let mine = shard.len(n);
    let verdicts = std::sync::Mutex::new(Vec::with_capacity(mine as usize));
    if let Some(dir) = failures_dir {
        std::fs::create_dir_all(dir.join("running"))?;
    }
    let errors = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..threads.max(1) {
            s.spawn(|| {
                loop {
                    let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    if k >= mine {
                        break;
                    }
                    let d = draw(master_seed, shard.index + k * shard.of, cfg);
                    let file = format!("{}.toml", d.scenario.name);
                    let running = failures_dir.map(|dir| dir.join("running").join(&file));
                    if let Some(p) = &running
                        && let Err(e) = std::fs::write(p, reproducer(&d, master_seed))
                    {
                        errors.lock().unwrap_or_else(|e| e.into_inner()).push(e);
                    }
                    let (v, _) = fly(&d);
                    if let (Some(p), Some(dir)) = (&running, failures_dir) {
                        let moved = if v.passed() {
                            std::fs::remove_file(p)
                        } else {
                            std::fs::rename(p, dir.join(&file))
                        };
                        if let Err(e) = moved {
                            errors.lock().unwrap_or_else(|e| e.into_inner()).push(e);
                        }
                    }
                    on_done(&v);
                    verdicts.lock().unwrap_or_else(|e| e.into_inner()).push(v);
                }
            });
        }
    });
    if let Some(e) = errors.into_inner().unwrap_or_default().into_iter().next() {
        return Err(e);
    }
    if let Some(dir) = failures_dir {
        let _ = std::fs::remove_dir(dir.join("running"));
    }
    let mut v = verdicts.into_inner().unwrap_or_default();
    v.sort_by_key(|x| x.index);
    Ok(v)
}

/// The scenario file that reproduces flight `d` (its header says where it came from).
pub fn reproducer(d: &Drawn, master_seed: u64) -> String {
    format!(
        "# flight {} of the random-flight study with master seed {master_seed} ({} {:.3})\n{}",
        d.index,
        d.class.name(),
        d.size,
        d.scenario.to_toml()
    )
}

/// A size band of the tables: ordered by its lower edge (so 5–10 % comes before 10–20 %),
/// shown by its name.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct Band {
    lower_pct: u32,
    name: String,
}

impl std::fmt::Display for Band {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.name)
    }
}

/// The size band of a fault of `class` and `size` (see [`Drawn::size`]).
fn band(class: FaultClass, size: f64) -> Band {
    let named = |lower_pct: u32, name: &str| Band {
        lower_pct,
        name: name.into(),
    };
    match class {
        FaultClass::None => named(0, "-"),
        FaultClass::Total => named(100, "100 %"),
        FaultClass::Stuck => {
            if size < 0.9 {
                named(80, "0.80–0.90× hover")
            } else if size < 1.0 {
                named(90, "0.90–1.00× hover")
            } else {
                named(100, "1.00–1.05× hover")
            }
        }
        _ => {
            let pct = size * 100.0;
            if pct < 10.0 {
                return named(5, "5–10 %");
            }
            let lo = ((pct / 10.0).floor() * 10.0).clamp(10.0, 50.0);
            named(lo as u32, &format!("{lo:.0}–{:.0} %", lo + 10.0))
        }
    }
}

/// The outcome table by fault class, size band and mission kind.
pub fn table(verdicts: &[Verdict]) -> String {
    use std::collections::BTreeMap;
    #[derive(Default)]
    struct Row {
        n: u32,
        panicked: u32,
        detected: u32,
        isolated: u32,
        kind: u32,
        fa_flights: u32,
        mag_ok: u32,
        mag_n: u32,
        flight_ok: u32,
        passed: u32,
        det: Vec<f64>,
    }
    let mut rows: BTreeMap<(FaultClass, Band, String), Row> = BTreeMap::new();
    for v in verdicts {
        let r = rows
            .entry((v.class, band(v.class, v.size), v.mission.clone()))
            .or_default();
        r.n += 1;
        r.panicked += u32::from(v.panicked.is_some());
        r.detected += u32::from(v.detected);
        r.isolated += u32::from(v.isolated);
        r.kind += u32::from(v.kind_right);
        r.fa_flights += u32::from(v.false_alarms > 0);
        if let Some(e) = v.magnitude_pp {
            r.mag_n += 1;
            r.mag_ok += u32::from(e <= MAGNITUDE_PP);
        }
        r.flight_ok += u32::from(v.flight_ok);
        r.passed += u32::from(v.passed());
        r.det.extend(v.detection_s);
    }
    let mut s = String::new();
    s.push_str(
        "| fault | size | mission | flights | panicked | detected | isolated | kind right | with false alarms | magnitude ≤ 2 pp | flight as it should | detection median / worst | all right |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut total = Row::default();
    for ((class, band, mission), mut r) in rows {
        r.det.sort_by(f64::total_cmp);
        let det = if r.det.is_empty() {
            "-".into()
        } else {
            format!(
                "{:.0} / {:.0} ms",
                r.det[r.det.len() / 2] * 1e3,
                r.det[r.det.len() - 1] * 1e3
            )
        };
        let mag = if r.mag_n > 0 {
            format!("{}/{}", r.mag_ok, r.mag_n)
        } else {
            "-".into()
        };
        s.push_str(&format!(
            "| {} | {band} | {mission} | {} | {} | {} | {} | {} | {} | {mag} | {} | {det} | {} |\n",
            class.name(),
            r.n,
            r.panicked,
            r.detected,
            r.isolated,
            r.kind,
            r.fa_flights,
            r.flight_ok,
            r.passed
        ));
        total.n += r.n;
        total.panicked += r.panicked;
        total.detected += r.detected;
        total.isolated += r.isolated;
        total.kind += r.kind;
        total.fa_flights += r.fa_flights;
        total.mag_ok += r.mag_ok;
        total.mag_n += r.mag_n;
        total.flight_ok += r.flight_ok;
        total.passed += r.passed;
    }
    s.push_str(&format!(
        "| **all** | | | {} | {} | {} | {} | {} | {} | {}/{} | {} | | {} |\n",
        total.n,
        total.panicked,
        total.detected,
        total.isolated,
        total.kind,
        total.fa_flights,
        total.mag_ok,
        total.mag_n,
        total.flight_ok,
        total.passed
    ));
    s
}

/// The fewest flights of study `master_seed` that add up to `hours` of flight.
pub fn flights_for_hours(master_seed: u64, hours: f64, cfg: &DrawConfig) -> u64 {
    let mut total = 0.0;
    let mut n = 0;
    while total < hours * 3600.0 {
        total += draw(master_seed, n, cfg).scenario.duration_s;
        n += 1;
    }
    n
}

/// The `montecarlo` command: fly a study (or one shard of it), show progress, and write its
/// results ([`write_results`]). Returns whether every flight passed.
pub fn run_study(
    master_seed: u64,
    n: u64,
    shard: Shard,
    cfg: &DrawConfig,
    out: &Path,
    threads: usize,
) -> anyhow::Result<bool> {
    use anyhow::Context;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let failures = out.join("failures");
    let bar = indicatif::ProgressBar::new(shard.len(n));
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} flights, {msg} (eta {eta})",
        )
        .map_err(|e| anyhow::anyhow!("progress bar template: {e}"))?,
    );
    let failed = std::sync::atomic::AtomicU64::new(0);
    let t0 = std::time::Instant::now();
    let on_done = |v: &Verdict| {
        if !v.passed() {
            let k = failed.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            bar.suspend(|| {
                eprintln!(
                    "flight {} {}: {}",
                    v.index,
                    v.scenario,
                    v.failures().join("; ")
                )
            });
            bar.set_message(format!("{k} failed"));
        }
        bar.inc(1);
    };
    let verdicts = study_shard(
        master_seed,
        n,
        shard,
        cfg,
        threads,
        Some(&failures),
        &on_done,
    )
    .with_context(|| format!("writing under {}", failures.display()))?;
    bar.finish_and_clear();
    let info = StudyInfo {
        master_seed,
        flights: n,
        shard,
        draw: cfg.clone(),
        wall_s: t0.elapsed().as_secs_f64(),
        threads,
    };
    write_results(out, &info, &verdicts)
}

/// Write a study's (or a shard's) results into `out`, print them, and say whether every flight
/// passed: `summary.txt` (false alarms per flight hour, the table by size, the outcome table),
/// `summary.json` and `summary.html` ([`summary::Summary`]), `flights.json` (every verdict),
/// `study.json` ([`StudyInfo`], what [`merge`] reads); the reproducing scenario file of each
/// failing flight is already under `out/failures/`.
pub fn write_results(out: &Path, info: &StudyInfo, verdicts: &[Verdict]) -> anyhow::Result<bool> {
    let table = table(verdicts);
    let hours = info.flight_hours();
    let summary = summary::Summary::of(
        verdicts,
        info.master_seed,
        hours,
        info.wall_s,
        info.threads,
        info.draw.effects,
    );
    let text = format!("{}\n{}\n{table}", summary.head(), summary.size_table());
    std::fs::write(out.join("summary.txt"), &text)?;
    crate::artifacts::write_json(&out.join("summary.json"), &summary)?;
    std::fs::write(out.join("summary.html"), summary.html())?;
    crate::artifacts::write_json(&out.join("flights.json"), &verdicts)?;
    crate::artifacts::write_json(&out.join(shard::STUDY_FILE), info)?;
    print!("{text}");
    println!("summary: {}", out.join("summary.html").display());
    let failures = out.join("failures");
    let bad = verdicts.iter().filter(|v| !v.passed()).count();
    if bad > 0 {
        println!(
            "{bad} flight(s) not as they should be; reproducers in {}",
            failures.display()
        );
    } else {
        let _ = std::fs::remove_dir(&failures);
    }
    Ok(bad == 0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_are_valid_reproducible_and_cover_every_class() {
        let cfg = DrawConfig::default();
        let mut seen = std::collections::BTreeSet::new();
        for i in 0..200 {
            let d = draw(11, i, &cfg);
            d.scenario
                .validate(&d.scenario.name)
                .unwrap_or_else(|e| panic!("{e}"));
            let again = draw(11, i, &cfg);
            assert_eq!(d.scenario, again.scenario, "flight {i} reproduces");
            let text = reproducer(&d, 11);
            let back = Scenario::from_toml_str(&text, "reproducer").unwrap();
            assert_eq!(back, d.scenario, "the written file is the flight");
            seen.insert(d.class);
        }
        assert_eq!(seen.len(), FaultClass::FAULTY.len());
    }

    #[test]
    fn steps_are_drawn_from_5_percent_in_flight_and_from_10_on_the_ground() {
        let cfg = DrawConfig {
            classes: vec![FaultClass::Step],
            ..DrawConfig::default()
        };
        let drawn: Vec<Drawn> = (0..400).map(|i| draw(12, i, &cfg)).collect();
        let takeoff = |d: &Drawn| d.scenario.mission.takeoff_at_s;
        let onset = |d: &Drawn| d.scenario.faults[0].start_s;
        assert!(drawn.iter().all(|d| (0.05..=0.60).contains(&d.size)));
        let small: Vec<&Drawn> = drawn.iter().filter(|d| d.size < 0.10).collect();
        assert!(small.len() >= 20, "{} steps under 10 %", small.len());
        // A step under 10 % begins in flight (well after the take-off command).
        assert!(
            small.iter().all(|d| onset(d) > takeoff(d)),
            "small steps on the ground"
        );
    }

    #[test]
    fn size_bands_sort_by_their_lower_edge() {
        let mut bands: Vec<Band> = [0.55, 0.07, 0.15]
            .map(|s| band(FaultClass::Step, s))
            .to_vec();
        bands.sort();
        let names: Vec<String> = bands.iter().map(Band::to_string).collect();
        assert_eq!(names, ["5–10 %", "10–20 %", "50–60 %"]);
    }
}
