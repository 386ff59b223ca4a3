//! The scenario file (docs/ARCHITECTURE.md §4): one TOML file describes one run. Parsed with serde + toml;
//! unknown keys are refused; every value is range-checked in [`Scenario::validate`]; errors name
//! the file, the key and the reason, before anything starts.

use crate::bits::FaultKind;
use crate::params::VehicleParams;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A scenario file that could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{file}: cannot read: {reason}")]
    Io { file: String, reason: String },
    /// Malformed TOML, an unknown key or a value of the wrong type.
    #[error("{file}: {reason}")]
    Parse { file: String, reason: String },
    /// A value outside its range.
    #[error("{file}: key '{key}': {reason}")]
    Invalid {
        file: String,
        key: String,
        reason: String,
    },
}

/// One run: docs/ARCHITECTURE.md §4.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name used in reports and folder names.
    pub name: String,
    /// Simulated duration, s.
    pub duration_s: f64,
    /// Seed of the one random generator of the run (docs/ARCHITECTURE.md §2).
    #[serde(default)]
    pub seed: u64,
    /// Vehicle parameters; every key defaults to docs/ARCHITECTURE.md §2.
    #[serde(default)]
    pub vehicle: VehicleConfig,
    /// The mission flown.
    #[serde(default)]
    pub mission: MissionConfig,
    /// Wind, noise and model errors; all zero is the thesis's "normal" condition.
    #[serde(default)]
    pub disturbance: Disturbance,
    /// Plant effects the FDI is not told about (all off by default).
    #[serde(default)]
    pub effects: crate::effects::Effects,
    /// Injected motor faults, zero or more.
    #[serde(default, rename = "fault")]
    pub faults: Vec<FaultSpec>,
}

/// `[vehicle]`: overrides of the true vehicle's parameters.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleConfig {
    /// Mass, kg.
    pub mass_kg: f64,
    /// `[Ixx, Iyy, Izz]`, kg·m².
    pub inertia_kgm2: [f64; 3],
    /// Motor time constant τ_m, s.
    pub motor_tau_s: f64,
    /// Rotor moment arm, m.
    pub arm_m: f64,
    /// Thrust coefficient, N/RPM².
    pub kt_n_per_rpm2: f64,
    /// Reaction-torque coefficient, N·m/RPM².
    pub kd_nm_per_rpm2: f64,
    /// Drag area `A·C_D`, m².
    pub drag_area_m2: f64,
}

impl Default for VehicleConfig {
    fn default() -> Self {
        let p = VehicleParams::default();
        Self {
            mass_kg: p.mass_kg,
            inertia_kgm2: p.inertia_kgm2,
            motor_tau_s: p.motor_tau_s,
            arm_m: p.arm_m,
            kt_n_per_rpm2: p.kt_n_per_rpm2,
            kd_nm_per_rpm2: p.kd_nm_per_rpm2,
            drag_area_m2: p.drag_area_m2,
        }
    }
}

/// Mission shape.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum MissionKind {
    /// Take off, fly a square (north, east, south, west legs), return to the start point, hold.
    Square,
    /// Take off and hold above the take-off point.
    Hover,
}

/// `[mission]` (thesis §5.2).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct MissionConfig {
    /// Square or hover.
    pub kind: MissionKind,
    /// Mission altitude above the take-off point, m.
    pub altitude_m: f64,
    /// Side of the square, m (ignored for hover).
    pub side_m: f64,
    /// Cruise speed along the legs, m/s (ignored for hover).
    pub speed_mps: f64,
    /// Disarmed on the ground before this time, s; thresholds are learned there.
    pub takeoff_at_s: f64,
}

impl Default for MissionConfig {
    fn default() -> Self {
        Self {
            kind: MissionKind::Square,
            altitude_m: 5.0,
            side_m: 10.0,
            speed_mps: 1.0,
            takeoff_at_s: 2.0,
        }
    }
}

/// `[disturbance]` (thesis Table 5.1). Everything defaults to 0, the "normal" condition.
#[derive(Debug, Clone, PartialEq, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Disturbance {
    /// Steady wind, m/s (NED).
    pub wind_ned_mps: [f64; 3],
    /// Gust amplitudes `[A_x, A_y]`, m/s (eq. 2.29–2.30).
    pub gust_ned_mps: [f64; 2],
    /// Gust start t_0, s.
    pub gust_at_s: f64,
    /// Gust decay constant τ_g, s.
    pub gust_tau_s: f64,
    /// Attitude noise, deg (1σ).
    pub attitude_noise_deg: f64,
    /// Gyro noise, deg/s (1σ).
    pub gyro_noise_dps: f64,
    /// Accelerometer noise, m/s² (1σ).
    pub accel_noise_mps2: f64,
    /// Position noise, m (1σ).
    pub position_noise_m: f64,
    /// Velocity noise, m/s (1σ). Not in docs/ARCHITECTURE.md §4's example; an addition, default 0.
    pub velocity_noise_mps: f64,
    /// The autopilot's inertia = true inertia × (1 + error).
    pub inertia_error: f64,
    /// The autopilot's k_t and d = true × (1 + error).
    pub motor_model_error: f64,
}

/// How an injected fault develops over time, with the keys each kind takes (the `kind` key of a
/// `[[fault]]` table selects the variant; a key of another kind is refused at parse).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum FaultProfile {
    /// W drops to `effectiveness` at `start_s` (eq. 2.25).
    Step {
        /// W after the step.
        effectiveness: f64,
    },
    /// W steps to `effectiveness` at `start_s`, then falls linearly to `end_effectiveness` over
    /// `duration_s` (eq. 2.26; `effectiveness = 1` is slow wear from a healthy motor).
    Ramp {
        /// W at the start of the ramp.
        effectiveness: f64,
        /// W at its end.
        end_effectiveness: f64,
        /// Length of the ramp, s.
        duration_s: f64,
    },
    /// W takes `levels[i]` from `start_s + i·stage_s`.
    Staged {
        /// W of each stage (1 to 16).
        levels: Vec<f64>,
        /// Length of each stage, s.
        stage_s: f64,
    },
    /// The motor holds `rpm` whatever the command, from `start_s`.
    Stuck {
        /// The speed it holds, RPM.
        rpm: f64,
    },
    /// W = 0 from `start_s` (a thrown propeller).
    Total {},
    /// W = `effectiveness` for the first `duty` fraction of every `period_s`, from `start_s`.
    Intermittent {
        /// W while the fault is present.
        effectiveness: f64,
        /// Period, s.
        period_s: f64,
        /// Fraction of each period the fault is present, strictly between 0 and 1.
        duty: f64,
    },
}

impl FaultProfile {
    /// Name as written in scenario files.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Step { .. } => "step",
            Self::Ramp { .. } => "ramp",
            Self::Staged { .. } => "staged",
            Self::Stuck { .. } => "stuck",
            Self::Total {} => "total",
            Self::Intermittent { .. } => "intermittent",
        }
    }

    /// The kind the FDI should give a fault of this profile (a ramp or a stage is a loss of
    /// effectiveness that changes).
    pub fn expected_kind(&self) -> FaultKind {
        match self {
            Self::Step { .. } | Self::Ramp { .. } | Self::Staged { .. } => FaultKind::Loss,
            Self::Total {} => FaultKind::Total,
            Self::Stuck { .. } => FaultKind::Stuck,
            Self::Intermittent { .. } => FaultKind::Intermittent,
        }
    }
}

/// One `[[fault]]` entry: which motor, from when, and how it develops.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
pub struct FaultSpec {
    /// Motor 1–4 (1-based as in every user-facing file).
    pub motor: u8,
    /// Onset, s.
    pub start_s: f64,
    /// Kind and its keys.
    #[serde(flatten)]
    pub profile: FaultProfile,
}

impl FaultSpec {
    /// 0-based motor index.
    pub fn motor_index(&self) -> usize {
        usize::from(self.motor.clamp(1, 4) - 1)
    }

    /// Name of the profile as written in scenario files.
    pub fn kind_name(&self) -> &'static str {
        self.profile.name()
    }

    /// True for a stuck motor (which keeps W = 1 but is faulty).
    pub fn is_stuck(&self) -> bool {
        matches!(self.profile, FaultProfile::Stuck { .. })
    }

    /// Injected thrust effectiveness W at time `t_s` (1 before onset; stuck motors keep W = 1).
    pub fn effectiveness_at(&self, t_s: f64) -> f64 {
        if t_s < self.start_s {
            return 1.0;
        }
        let dt = t_s - self.start_s;
        match &self.profile {
            FaultProfile::Step { effectiveness } => *effectiveness,
            FaultProfile::Ramp {
                effectiveness: w0,
                end_effectiveness: w1,
                duration_s: d,
            } => {
                if *d <= 0.0 || dt >= *d {
                    *w1
                } else {
                    w0 + (w1 - w0) * dt / d
                }
            }
            FaultProfile::Staged { levels, stage_s } => {
                let i = ((dt / stage_s).floor() as usize).min(levels.len().saturating_sub(1));
                levels.get(i).copied().unwrap_or(1.0)
            }
            FaultProfile::Stuck { .. } => 1.0,
            FaultProfile::Total {} => 0.0,
            FaultProfile::Intermittent {
                effectiveness,
                period_s,
                duty,
            } => {
                if (dt / period_s).fract() < *duty {
                    *effectiveness
                } else {
                    1.0
                }
            }
        }
    }

    /// Speed a stuck motor holds at `t_s`, RPM, if the fault is active.
    pub fn stuck_rpm_at(&self, t_s: f64) -> Option<f64> {
        match self.profile {
            FaultProfile::Stuck { rpm } if t_s >= self.start_s => Some(rpm),
            _ => None,
        }
    }

    /// Times at which the injected W changes discontinuously or a ramp ends (for scoring).
    pub fn change_times(&self, duration_s: f64) -> Vec<f64> {
        let mut v = vec![self.start_s];
        match &self.profile {
            FaultProfile::Ramp { duration_s: d, .. } => v.push(self.start_s + d),
            FaultProfile::Staged { levels, stage_s } => {
                v.extend((1..levels.len()).map(|i| self.start_s + i as f64 * stage_s));
            }
            _ => {}
        }
        v.retain(|t| *t < duration_s);
        v
    }
}

/// A number as a person reads it in an error: plain for ordinary magnitudes, scientific
/// otherwise (`1e300`, not 301 digits).
pub fn fmt_num(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 || (1e-4..1e7).contains(&a) || !v.is_finite() {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// Rewrite a serde error about a `[[fault]]` table so that it names the key as validation does
/// (`fault[1].rpm`) and says why, instead of serde's wording.
fn fault_key_error(text: &str, file: &str, e: &toml::de::Error) -> Option<ScenarioError> {
    // The span is the offending table's `[[fault]]` header: count headers up to its end.
    let before = text.get(..e.span()?.end)?;
    let index = before
        .lines()
        .filter(|l| l.trim_start().starts_with("[[fault]]"))
        .count()
        .checked_sub(1)?;
    let kind = toml::from_str::<toml::Table>(text)
        .ok()
        .and_then(|t| {
            t.get("fault")?
                .as_array()?
                .get(index)?
                .get("kind")?
                .as_str()
                .map(String::from)
        })
        .unwrap_or_default();
    let msg = e.message();
    let field = msg.split('`').nth(1)?;
    let reason = if msg.starts_with("missing field") {
        if field == "kind" {
            "required: step, ramp, staged, stuck, total or intermittent".to_string()
        } else {
            format!("required for a '{kind}' fault")
        }
    } else if msg.starts_with("unknown field") {
        format!("does not apply to a '{kind}' fault")
    } else if msg.starts_with("unknown variant") {
        return Some(ScenarioError::Invalid {
            file: file.to_string(),
            key: format!("fault[{index}].kind"),
            reason: format!(
                "'{field}' is not a fault kind (step, ramp, staged, stuck, total, intermittent)"
            ),
        });
    } else {
        return None;
    };
    Some(ScenarioError::Invalid {
        file: file.to_string(),
        key: format!("fault[{index}].{field}"),
        reason,
    })
}

impl Scenario {
    /// Read, parse and validate a scenario file.
    pub fn from_file(path: &Path) -> Result<Self, ScenarioError> {
        let (text, file) = read_text(path)?;
        Self::from_toml_str(&text, &file)
    }

    /// Parse and validate scenario text; `file` names the source in errors.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Self, ScenarioError> {
        let s: Scenario = toml::from_str(text).map_err(|e| {
            fault_key_error(text, file, &e).unwrap_or_else(|| parse_error(file, &e))
        })?;
        s.validate(file)?;
        Ok(s)
    }

    /// The built-in default of docs/ARCHITECTURE.md §5: 60 s square, sudden 20 % LoE on motor 1 at 20 s,
    /// disturbed condition of thesis Table 5.1.
    pub fn builtin_default() -> Self {
        Self::from_toml_str(BUILTIN_DEFAULT, "<built-in default>")
            .expect("built-in scenario is valid")
    }

    /// The scenario as TOML text (round-trips through [`Scenario::from_toml_str`]).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a scenario always serialises")
    }

    /// The true vehicle parameters of this scenario.
    pub fn vehicle_params(&self) -> VehicleParams {
        let v = &self.vehicle;
        VehicleParams {
            mass_kg: v.mass_kg,
            inertia_kgm2: v.inertia_kgm2,
            motor_tau_s: v.motor_tau_s,
            arm_m: v.arm_m,
            kt_n_per_rpm2: v.kt_n_per_rpm2,
            kd_nm_per_rpm2: v.kd_nm_per_rpm2,
            drag_area_m2: v.drag_area_m2,
            ..VehicleParams::default()
        }
    }

    /// The parameters the controller and FDI believe (model errors applied).
    pub fn autopilot_params(&self) -> VehicleParams {
        self.vehicle_params().autopilot_model(
            self.disturbance.inertia_error,
            self.disturbance.motor_model_error,
        )
    }

    /// Number of 1 ms ticks in the run.
    pub fn ticks(&self) -> u64 {
        (self.duration_s / crate::TICK_S).round() as u64
    }

    /// Range-check every value. `file` names the source in errors.
    pub fn validate(&self, file: &str) -> Result<(), ScenarioError> {
        let bad = |key: &str, reason: String| ScenarioError::Invalid {
            file: file.to_string(),
            key: key.to_string(),
            reason,
        };
        let check = |key: &str, v: f64, lo: f64, hi: f64| range(file, key, v, lo, hi);
        let positive = |key: &str, v: f64, hi: f64| -> Result<(), ScenarioError> {
            check(key, v, 0.0, hi)?;
            if v <= 0.0 {
                Err(bad(key, format!("{} must be greater than 0", fmt_num(v))))
            } else {
                Ok(())
            }
        };
        if self.name.trim().is_empty()
            || self
                .name
                .chars()
                .any(|c| c == '/' || c == '\\' || c.is_control())
        {
            return Err(bad(
                "name",
                "must be a non-empty name without '/' or control characters".into(),
            ));
        }
        positive("duration_s", self.duration_s, 24.0 * 3600.0)?;

        let v = &self.vehicle;
        positive("vehicle.mass_kg", v.mass_kg, 100.0)?;
        for (i, x) in v.inertia_kgm2.iter().enumerate() {
            positive(&format!("vehicle.inertia_kgm2[{i}]"), *x, 10.0)?;
        }
        positive("vehicle.motor_tau_s", v.motor_tau_s, 1.0)?;
        positive("vehicle.arm_m", v.arm_m, 5.0)?;
        positive("vehicle.kt_n_per_rpm2", v.kt_n_per_rpm2, 1e-3)?;
        positive("vehicle.kd_nm_per_rpm2", v.kd_nm_per_rpm2, 1e-3)?;
        check("vehicle.drag_area_m2", v.drag_area_m2, 0.0, 10.0)?;
        let p = self.vehicle_params();
        let max_thrust = 4.0 * p.kt_n_per_rpm2 * p.rpm_from_throttle(100).powi(2);
        if max_thrust <= p.mass_kg * crate::GRAVITY_MPS2 * 1.2 {
            return Err(bad(
                "vehicle.mass_kg",
                format!(
                    "{} kg cannot be lifted with margin by 4 × {max_thrust:.1} N / 4 of thrust",
                    p.mass_kg
                ),
            ));
        }

        let m = &self.mission;
        positive("mission.altitude_m", m.altitude_m, 500.0)?;
        positive("mission.side_m", m.side_m, 10_000.0)?;
        positive("mission.speed_mps", m.speed_mps, 20.0)?;
        check("mission.takeoff_at_s", m.takeoff_at_s, 0.5, self.duration_s)?;

        let d = &self.disturbance;
        for (i, x) in d.wind_ned_mps.iter().enumerate() {
            check(&format!("disturbance.wind_ned_mps[{i}]"), *x, -30.0, 30.0)?;
        }
        for (i, x) in d.gust_ned_mps.iter().enumerate() {
            check(&format!("disturbance.gust_ned_mps[{i}]"), *x, -30.0, 30.0)?;
        }
        check("disturbance.gust_at_s", d.gust_at_s, 0.0, 1e6)?;
        check("disturbance.gust_tau_s", d.gust_tau_s, 0.0, 1e3)?;
        if d.gust_ned_mps != [0.0, 0.0] && d.gust_tau_s <= 0.0 {
            return Err(bad(
                "disturbance.gust_tau_s",
                "must be greater than 0 when a gust is given".into(),
            ));
        }
        check(
            "disturbance.attitude_noise_deg",
            d.attitude_noise_deg,
            0.0,
            10.0,
        )?;
        check("disturbance.gyro_noise_dps", d.gyro_noise_dps, 0.0, 20.0)?;
        check("disturbance.accel_noise_mps2", d.accel_noise_mps2, 0.0, 5.0)?;
        check("disturbance.position_noise_m", d.position_noise_m, 0.0, 5.0)?;
        check(
            "disturbance.velocity_noise_mps",
            d.velocity_noise_mps,
            0.0,
            5.0,
        )?;
        check("disturbance.inertia_error", d.inertia_error, -0.5, 0.5)?;
        check(
            "disturbance.motor_model_error",
            d.motor_model_error,
            -0.5,
            0.5,
        )?;

        self.validate_effects(file)?;
        for (i, f) in self.faults.iter().enumerate() {
            self.validate_fault(i, f, file, &p)?;
        }
        Ok(())
    }

    /// Range-check `[effects]` and its rules across keys.
    fn validate_effects(&self, file: &str) -> Result<(), ScenarioError> {
        for (key, v, lo, hi) in self.effects.ranges() {
            range(file, &format!("effects.{key}"), v, lo, hi)?;
        }
        match self.effects.inconsistency() {
            Some((key, reason)) => Err(ScenarioError::Invalid {
                file: file.to_string(),
                key: format!("effects.{key}"),
                reason,
            }),
            None => Ok(()),
        }
    }

    /// Range-check one `[[fault]]` (its shape was checked at parse).
    fn validate_fault(
        &self,
        i: usize,
        f: &FaultSpec,
        file: &str,
        p: &VehicleParams,
    ) -> Result<(), ScenarioError> {
        let key = |k: &str| format!("fault[{i}].{k}");
        let bad = |k: &str, reason: String| ScenarioError::Invalid {
            file: file.to_string(),
            key: key(k),
            reason,
        };
        let check = |k: &str, v: f64, lo: f64, hi: f64| range(file, &key(k), v, lo, hi);
        let positive = |k: &str, v: f64, hi: f64| {
            check(k, v, 0.0, hi)?;
            if v > 0.0 {
                Ok(())
            } else {
                Err(bad(k, format!("{} must be greater than 0", fmt_num(v))))
            }
        };
        if !(1..=4).contains(&f.motor) {
            return Err(bad("motor", format!("{} is not a motor (1 to 4)", f.motor)));
        }
        check("start_s", f.start_s, 0.0, self.duration_s)?;
        match &f.profile {
            FaultProfile::Step { effectiveness } => {
                check("effectiveness", *effectiveness, 0.0, 1.0)
            }
            FaultProfile::Ramp {
                effectiveness,
                end_effectiveness,
                duration_s,
            } => {
                check("effectiveness", *effectiveness, 0.0, 1.0)?;
                check("end_effectiveness", *end_effectiveness, 0.0, 1.0)?;
                positive("duration_s", *duration_s, 1e6)
            }
            FaultProfile::Staged { levels, stage_s } => {
                if levels.is_empty() || levels.len() > 16 {
                    return Err(bad(
                        "levels",
                        format!("needs 1 to 16 levels, got {}", levels.len()),
                    ));
                }
                for (j, l) in levels.iter().enumerate() {
                    check(&format!("levels[{j}]"), *l, 0.0, 1.0)?;
                }
                positive("stage_s", *stage_s, 1e6)
            }
            FaultProfile::Stuck { rpm } => check("rpm", *rpm, 0.0, p.rpm_from_throttle(100)),
            FaultProfile::Total {} => Ok(()),
            FaultProfile::Intermittent {
                effectiveness,
                period_s,
                duty,
            } => {
                check("effectiveness", *effectiveness, 0.0, 1.0)?;
                positive("period_s", *period_s, 1e6)?;
                check("duty", *duty, 0.0, 1.0)?;
                if *duty <= 0.0 || *duty >= 1.0 {
                    return Err(bad(
                        "duty",
                        format!("{} must be strictly between 0 and 1", fmt_num(*duty)),
                    ));
                }
                Ok(())
            }
        }
    }
}

/// `v` must be a finite number in `[lo, hi]`; the error names `file` and `key`.
/// The text of a TOML file and its name for errors (scenario and vehicle files alike).
pub(crate) fn read_text(path: &Path) -> Result<(String, String), ScenarioError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Io {
        file: file.clone(),
        reason: e.to_string(),
    })?;
    Ok((text, file))
}

/// A TOML error on one line, naming the file.
pub(crate) fn parse_error(file: &str, e: &toml::de::Error) -> ScenarioError {
    ScenarioError::Parse {
        file: file.to_string(),
        reason: e.to_string().trim_end().replace('\n', " | "),
    }
}

fn range(file: &str, key: &str, v: f64, lo: f64, hi: f64) -> Result<(), ScenarioError> {
    let reason = if !v.is_finite() {
        format!("{v} is not a finite number")
    } else if v < lo || v > hi {
        format!(
            "{} is outside [{}, {}]",
            fmt_num(v),
            fmt_num(lo),
            fmt_num(hi)
        )
    } else {
        return Ok(());
    };
    Err(ScenarioError::Invalid {
        file: file.to_string(),
        key: key.to_string(),
        reason,
    })
}

/// The built-in default scenario (docs/ARCHITECTURE.md §5): the file `scenarios/default.toml`, compiled in.
pub const BUILTIN_DEFAULT: &str = include_str!("../../scenarios/default.toml");

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> String {
        Scenario::from_toml_str(text, "t.toml")
            .unwrap_err()
            .to_string()
    }
    const BASE: &str = "name = \"x\"\nduration_s = 10.0\n";

    #[test]
    fn scenarios_round_trip_through_toml() {
        let s = Scenario::builtin_default();
        assert_eq!(Scenario::from_toml_str(&s.to_toml(), "rt").unwrap(), s);
    }

    #[test]
    fn builtin_default_parses() {
        let s = Scenario::builtin_default();
        assert_eq!(s.faults.len(), 1);
        assert_eq!(s.ticks(), 60_000);
    }

    #[test]
    fn unknown_key_is_refused_with_its_name() {
        let e = err(&format!("{BASE}[mission]\nspeed = 3.0\n"));
        assert!(e.contains("t.toml") && e.contains("speed"), "{e}");
        let e = err(&format!("{BASE}colour = 1\n"));
        assert!(e.contains("colour"), "{e}");
    }

    #[test]
    fn motor_5_is_refused() {
        let e = err(&format!(
            "{BASE}[[fault]]\nmotor = 5\nkind = \"total\"\nstart_s = 1.0\n"
        ));
        assert!(
            e.contains("fault[0].motor") && e.contains("not a motor"),
            "{e}"
        );
    }

    #[test]
    fn effectiveness_above_one_is_refused() {
        let e = err(&format!(
            "{BASE}[[fault]]\nmotor = 2\nkind = \"step\"\nstart_s = 1.0\neffectiveness = 1.3\n"
        ));
        assert!(
            e.contains("fault[0].effectiveness") && e.contains("outside"),
            "{e}"
        );
    }

    #[test]
    fn nan_is_refused_with_its_key() {
        let e = err(&format!("{BASE}[vehicle]\nmass_kg = nan\n"));
        assert!(e.contains("vehicle.mass_kg") && e.contains("finite"), "{e}");
        let e = err(&format!("{BASE}[disturbance]\ngyro_noise_dps = nan\n"));
        assert!(e.contains("disturbance.gyro_noise_dps"), "{e}");
    }

    #[test]
    fn non_positive_mass_and_malformed_toml_are_refused() {
        let e = err(&format!("{BASE}[vehicle]\nmass_kg = 0.0\n"));
        assert!(e.contains("vehicle.mass_kg"), "{e}");
        let e = err("name = \"x\"\nduration_s = ");
        assert!(e.starts_with("t.toml:"), "{e}");
    }

    #[test]
    fn huge_numbers_are_printed_in_scientific_notation() {
        let e = err(&format!("{BASE}[mission]\naltitude_m = 1e300\n"));
        assert!(e.contains("1e300 is outside [0, 500]"), "{e}");
        assert!(e.len() < 120, "{e}");
    }

    #[test]
    fn an_unknown_fault_kind_is_named() {
        let e = err(&format!(
            "{BASE}[[fault]]\nmotor = 2\nkind = \"wobble\"\nstart_s = 1.0\n"
        ));
        assert!(e.contains("fault[0].kind") && e.contains("wobble"), "{e}");
    }

    #[test]
    fn kind_specific_keys_are_required_and_checked() {
        let e = err(&format!(
            "{BASE}[[fault]]\nmotor = 2\nkind = \"ramp\"\nstart_s = 1.0\neffectiveness = 0.8\n"
        ));
        assert!(
            e.contains("fault[0].end_effectiveness") && e.contains("required"),
            "{e}"
        );
        let e = err(&format!(
            "{BASE}[[fault]]\nmotor = 2\nkind = \"total\"\nstart_s = 1.0\neffectiveness = 0.8\n"
        ));
        assert!(e.contains("does not apply"), "{e}");
        let e = err(&format!(
            "{BASE}[[fault]]\nmotor = 1\nkind = \"total\"\nstart_s = 1.0\n[[fault]]\nmotor = 2\nkind = \"stuck\"\nstart_s = 1.0\nduty = 0.5\n"
        ));
        assert!(
            e.contains("fault[1].duty") && e.contains("does not apply to a 'stuck' fault"),
            "{e}"
        );
    }

    #[test]
    fn fault_profiles_follow_their_definitions() {
        let f = |t: &str| {
            Scenario::from_toml_str(
                &format!("{BASE}[[fault]]\nmotor = 1\nstart_s = 2.0\n{t}"),
                "t",
            )
            .unwrap()
            .faults[0]
                .clone()
        };
        let step = f("kind = \"step\"\neffectiveness = 0.8\n");
        assert_eq!(
            (step.effectiveness_at(1.999), step.effectiveness_at(2.0)),
            (1.0, 0.8)
        );
        let ramp =
            f("kind = \"ramp\"\neffectiveness = 0.8\nend_effectiveness = 0.6\nduration_s = 4.0\n");
        assert!((ramp.effectiveness_at(4.0) - 0.7).abs() < 1e-12);
        assert_eq!(ramp.effectiveness_at(9.0), 0.6);
        let staged = f("kind = \"staged\"\nlevels = [0.9, 0.75, 0.6]\nstage_s = 2.0\n");
        assert_eq!(
            [
                staged.effectiveness_at(2.5),
                staged.effectiveness_at(4.5),
                staged.effectiveness_at(9.0)
            ],
            [0.9, 0.75, 0.6]
        );
        let inter =
            f("kind = \"intermittent\"\neffectiveness = 0.5\nperiod_s = 1.0\nduty = 0.25\n");
        assert_eq!(
            [
                inter.effectiveness_at(2.1),
                inter.effectiveness_at(2.5),
                inter.effectiveness_at(3.2)
            ],
            [0.5, 1.0, 0.5]
        );
        let stuck = f("kind = \"stuck\"\nrpm = 9000.0\n");
        assert_eq!(
            (stuck.stuck_rpm_at(1.0), stuck.stuck_rpm_at(2.0)),
            (None, Some(9000.0))
        );
        assert_eq!(f("kind = \"total\"\n").effectiveness_at(3.0), 0.0);
    }
}
