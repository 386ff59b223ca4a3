//! Vehicle files: any X quadrotor as a TOML file (docs/VEHICLE.md), validated like scenarios —
//! the file, the key and the reason in every error. What the FDI believes of a vehicle it has no
//! simulation of: mass, inertia, rotor positions and spins, the command → thrust map, yaw torque,
//! motor lag, each rotor's healthy thrust trim, and the rate its samples come at.
//!
//! The thesis vehicle is the built-in default ([`VehicleFile::thesis`], `vehicles/thesis.toml`):
//! its parameters are exactly [`VehicleParams::default`].

use crate::params::{CommandMap, VehicleParams};
use crate::scenario::ScenarioError;
use serde::{Deserialize, Serialize};

/// Spin direction of a rotor seen from above.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Spin {
    /// Clockwise.
    Cw,
    /// Counter-clockwise.
    Ccw,
}

/// One rotor: hub position in the body frame (FRD: x forward, y right), m, and spin.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Rotor {
    /// Forward of the centre of mass, m.
    pub x_m: f64,
    /// Right of the centre of mass, m.
    pub y_m: f64,
    /// Spin seen from above.
    pub spin: Spin,
}

/// `[command]`: how a motor command becomes thrust.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(tag = "map", rename_all = "lowercase", deny_unknown_fields)]
pub enum CommandFile {
    /// The thesis chain: integer throttle 0–100 → RPM (`throttle = a1·RPM + a0`, rounded up),
    /// thrust `k_t ω²`, yaw torque `d ω²`.
    Throttle {
        /// Throttle map offset a0.
        throttle_a0: f64,
        /// Throttle map slope a1, per RPM.
        throttle_a1: f64,
        /// Thrust coefficient, N/RPM².
        kt_n_per_rpm2: f64,
        /// Reaction-torque coefficient, N·m/RPM².
        kd_nm_per_rpm2: f64,
    },
    /// Thrust `c0 + c1·u + c2·u²` N for a command `u` in `[0, max]` (a Crazyflie's PWM), yaw
    /// torque `yaw_torque_per_thrust_m` × thrust.
    Polynomial {
        /// `[c0, c1, c2]`.
        thrust_n: [f64; 3],
        /// Largest command.
        max: f64,
        /// Yaw reaction torque per newton of thrust, m.
        yaw_torque_per_thrust_m: f64,
    },
}

impl CommandFile {
    /// The map's own checks: the key and the reason of the first that fails.
    fn check(&self) -> Result<(), (&'static str, String)> {
        let positive = |key: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err((key, format!("{v} must be greater than 0")))
            }
        };
        match self {
            Self::Throttle {
                throttle_a0,
                throttle_a1,
                kt_n_per_rpm2,
                kd_nm_per_rpm2,
            } => {
                positive("command.throttle_a1", *throttle_a1)?;
                positive("command.kt_n_per_rpm2", *kt_n_per_rpm2)?;
                positive("command.kd_nm_per_rpm2", *kd_nm_per_rpm2)?;
                if !throttle_a0.is_finite() {
                    return Err(("command.throttle_a0", "must be finite".into()));
                }
            }
            Self::Polynomial {
                thrust_n,
                max,
                yaw_torque_per_thrust_m,
            } => {
                positive("command.max", *max)?;
                positive("command.yaw_torque_per_thrust_m", *yaw_torque_per_thrust_m)?;
                if thrust_n.iter().any(|c| !c.is_finite()) {
                    return Err(("command.thrust_n", "must be finite".into()));
                }
                // Thrust must rise with the command over [0, max]: T'(u) = c1 + 2 c2 u.
                let [_, c1, c2] = *thrust_n;
                if c1 < 0.0 || c1 + 2.0 * c2 * max <= 0.0 {
                    return Err((
                        "command.thrust_n",
                        "thrust must rise with the command over 0..max".into(),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// Where a vehicle's identified values came from.
#[derive(Debug, Clone, PartialEq, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Identified {
    /// The healthy flights the trims and hover values were fitted on.
    #[serde(default)]
    pub from: Vec<String>,
    /// How (the command and version that wrote them).
    #[serde(default)]
    pub by: String,
}

/// `[fdi]`: the FDI tuning this vehicle needs where the thesis tuning (1 kHz simulated data) does
/// not fit it — real logs are noisier, slower and start with a take-off the simulation does not
/// have. Every key is optional; an absent key keeps the built-in value (docs/TUNING.md).
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FdiTuning {
    /// Time after lift-off before decisions start, s.
    pub liftoff_settle_s: Option<f64>,
    /// Smallest health threshold δ_w (a motor's W must fall below 1 − δ_w).
    pub floor_w: Option<f64>,
    /// Smallest rate-residual threshold, rad/s.
    pub floor_rate_radps: Option<f64>,
    /// Persistence window, s.
    pub persist_s: Option<f64>,
    /// The slow path (CUSUM of small losses) on or off.
    pub slow_path: Option<bool>,
}

/// A vehicle file.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleFile {
    /// Name used in reports.
    pub name: String,
    /// Rate of the vehicle's sensor samples (and of its FDI), Hz.
    pub rate_hz: f64,
    /// Mass, kg.
    pub mass_kg: f64,
    /// `[Ixx, Iyy, Izz]`, kg·m².
    pub inertia_kgm2: [f64; 3],
    /// Motor first-order time constant, s.
    pub motor_tau_s: f64,
    /// Drag area `A·C_D`, m².
    #[serde(default)]
    pub drag_area_m2: f64,
    /// The four rotors in the project's order: 1 front-left, 2 front-right, 3 rear-right,
    /// 4 rear-left.
    pub rotors: [Rotor; 4],
    /// Each rotor's healthy thrust over what the map gives.
    #[serde(default = "unit_trim")]
    pub thrust_trim: [f64; 4],
    /// The command map.
    pub command: CommandFile,
    /// FDI tuning for this vehicle.
    #[serde(default)]
    pub fdi: FdiTuning,
    /// Provenance of identified values.
    #[serde(default)]
    pub identified: Identified,
    /// The autopilot's motor outputs, for an FDI fed from MAVLink (`fdi-proc --mavlink`).
    #[serde(default)]
    pub mavlink: MavlinkOutputs,
}

/// `[mavlink]`: how an autopilot's motor outputs (ACTUATOR_OUTPUT_STATUS or SERVO_OUTPUT_RAW)
/// become this vehicle's commands. An output of `output_min` is command 0, `output_max` the
/// command map's largest command, linearly in between (rounded to the integer throttle for the
/// thesis map); an output below `output_min` is a stopped motor (an autopilot's disarmed
/// value). The defaults are PWM in µs on outputs 1–4 in the project's motor order.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct MavlinkOutputs {
    /// The output (1-based, 1–32) that drives motor 1, 2, 3 and 4 (1 front-left, 2 front-right,
    /// 3 rear-right, 4 rear-left). PX4's quad X, for one, is `[3, 1, 4, 2]`.
    pub outputs: [u8; 4],
    /// Output at command 0.
    pub output_min: f64,
    /// Output at the largest command.
    pub output_max: f64,
}

impl Default for MavlinkOutputs {
    fn default() -> Self {
        Self {
            outputs: [1, 2, 3, 4],
            output_min: 1000.0,
            output_max: 2000.0,
        }
    }
}

/// The largest output index of ACTUATOR_OUTPUT_STATUS.
pub const MAVLINK_OUTPUTS: u8 = 32;

fn unit_trim() -> [f64; 4] {
    [1.0; 4]
}

/// Equivalent-speed coefficient of a polynomial map, N/RPM²: it only names the FDI's internal
/// speed unit (`ω = √(T/k_t)`), so any positive value gives the same decisions.
pub const POLYNOMIAL_KT_N_PER_RPM2: f64 = 1e-8;

/// Spins of the X layout the FDI's sign tables assume, in motor order (thesis Table 4.1).
pub const SPINS: [Spin; 4] = [Spin::Cw, Spin::Ccw, Spin::Cw, Spin::Ccw];
/// Signs of (x, y) of each rotor in motor order.
const QUADRANTS: [(f64, f64); 4] = [(1.0, -1.0), (1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0)];

impl VehicleFile {
    /// The thesis vehicle (Tables 2.1, 2.2, 3.1) at 1 kHz.
    pub fn thesis() -> Self {
        let p = VehicleParams::default();
        let rotors = core::array::from_fn(|m| Rotor {
            x_m: QUADRANTS[m].0 * p.arm_m,
            y_m: QUADRANTS[m].1 * p.arm_m,
            spin: SPINS[m],
        });
        Self {
            name: "thesis".into(),
            rate_hz: 1.0 / crate::TICK_S,
            mass_kg: p.mass_kg,
            inertia_kgm2: p.inertia_kgm2,
            motor_tau_s: p.motor_tau_s,
            drag_area_m2: p.drag_area_m2,
            rotors,
            thrust_trim: p.thrust_trim,
            command: CommandFile::Throttle {
                throttle_a0: p.throttle_a0,
                throttle_a1: p.throttle_a1,
                kt_n_per_rpm2: p.kt_n_per_rpm2,
                kd_nm_per_rpm2: p.kd_nm_per_rpm2,
            },
            fdi: FdiTuning::default(),
            identified: Identified::default(),
            mavlink: MavlinkOutputs::default(),
        }
    }

    /// Read and validate `path`.
    pub fn load(path: &std::path::Path) -> Result<Self, ScenarioError> {
        let (text, file) = crate::scenario::read_text(path)?;
        Self::from_toml_str(&text, &file)
    }

    /// Parse and validate TOML text; `file` names it in errors.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Self, ScenarioError> {
        let v: Self = toml::from_str(text).map_err(|e| crate::scenario::parse_error(file, &e))?;
        v.validate(file)?;
        Ok(v)
    }

    /// The file as TOML (round-trips through [`VehicleFile::from_toml_str`]).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a vehicle always serialises")
    }

    /// Range-check every value and the layout.
    pub fn validate(&self, file: &str) -> Result<(), ScenarioError> {
        let bad = |key: &str, reason: String| ScenarioError::Invalid {
            file: file.to_string(),
            key: key.to_string(),
            reason,
        };
        let positive = |key: &str, v: f64, hi: f64| {
            if v.is_finite() && v > 0.0 && v <= hi {
                Ok(())
            } else {
                Err(bad(
                    key,
                    format!("{v} must be greater than 0 and at most {hi}"),
                ))
            }
        };
        if self.name.trim().is_empty() {
            return Err(bad("name", "must not be empty".into()));
        }
        positive("rate_hz", self.rate_hz, 10_000.0)?;
        if self.rate_hz < 50.0 {
            return Err(bad(
                "rate_hz",
                format!("{} Hz is below the FDI's 50 Hz", self.rate_hz),
            ));
        }
        positive("mass_kg", self.mass_kg, 100.0)?;
        for (i, x) in self.inertia_kgm2.iter().enumerate() {
            positive(&format!("inertia_kgm2[{i}]"), *x, 10.0)?;
        }
        positive("motor_tau_s", self.motor_tau_s, 1.0)?;
        if !(self.drag_area_m2.is_finite() && (0.0..=10.0).contains(&self.drag_area_m2)) {
            return Err(bad(
                "drag_area_m2",
                format!("{} is not in 0–10", self.drag_area_m2),
            ));
        }
        for (m, t) in self.thrust_trim.iter().enumerate() {
            if !(t.is_finite() && (0.5..=2.0).contains(t)) {
                return Err(bad(
                    &format!("thrust_trim[{m}]"),
                    format!("{t} is not a healthy rotor's trim (0.5–2)"),
                ));
            }
        }
        self.validate_rotors(file)?;
        self.validate_command(file)?;
        self.validate_fdi(file)?;
        self.validate_mavlink(file)
    }

    fn validate_mavlink(&self, file: &str) -> Result<(), ScenarioError> {
        let bad = |key: &str, reason: String| ScenarioError::Invalid {
            file: file.to_string(),
            key: key.to_string(),
            reason,
        };
        let m = &self.mavlink;
        for (i, o) in m.outputs.iter().enumerate() {
            if !(1..=MAVLINK_OUTPUTS).contains(o) {
                return Err(bad(
                    &format!("mavlink.outputs[{i}]"),
                    format!("{o} is not an output 1–{MAVLINK_OUTPUTS}"),
                ));
            }
            if m.outputs[..i].contains(o) {
                return Err(bad(
                    &format!("mavlink.outputs[{i}]"),
                    format!("output {o} already drives another motor"),
                ));
            }
        }
        if !(m.output_min.is_finite() && m.output_max.is_finite() && m.output_min < m.output_max) {
            return Err(bad(
                "mavlink.output_max",
                format!(
                    "{} must be finite and above output_min {}",
                    m.output_max, m.output_min
                ),
            ));
        }
        Ok(())
    }

    fn validate_fdi(&self, file: &str) -> Result<(), ScenarioError> {
        let f = &self.fdi;
        for (key, v, lo, hi) in [
            ("fdi.liftoff_settle_s", f.liftoff_settle_s, 0.0, 10.0),
            ("fdi.floor_w", f.floor_w, 0.0, 0.5),
            ("fdi.floor_rate_radps", f.floor_rate_radps, 0.0, 5.0),
            ("fdi.persist_s", f.persist_s, 0.0, 5.0),
        ] {
            if let Some(v) = v
                && !(v.is_finite() && (lo..=hi).contains(&v))
            {
                return Err(ScenarioError::Invalid {
                    file: file.to_string(),
                    key: key.to_string(),
                    reason: format!("{v} is not in {lo}–{hi}"),
                });
            }
        }
        Ok(())
    }

    /// The FDI's tables are for the X layout: four rotors at the same distance from the centre
    /// of mass along x and y, in the project's order and spins.
    fn validate_rotors(&self, file: &str) -> Result<(), ScenarioError> {
        let bad = |key: String, reason: String| ScenarioError::Invalid {
            file: file.to_string(),
            key,
            reason,
        };
        let arm = self.arm_m();
        if !(arm.is_finite() && arm > 0.0 && arm < 5.0) {
            return Err(bad(
                "rotors[0].x_m".into(),
                format!("arm {arm} m is not 0–5 m"),
            ));
        }
        for (m, r) in self.rotors.iter().enumerate() {
            let (sx, sy) = QUADRANTS[m];
            for (name, v, s) in [("x_m", r.x_m, sx), ("y_m", r.y_m, sy)] {
                if !v.is_finite() || (v * s - arm).abs() > 0.02 * arm {
                    return Err(bad(
                        format!("rotors[{m}].{name}"),
                        format!(
                            "{v} m: motor {} of an X quadrotor sits at x = {:+}, y = {:+} times the arm ({arm:.4} m) — 1 front-left, 2 front-right, 3 rear-right, 4 rear-left, within 2 %",
                            m + 1,
                            sx,
                            sy
                        ),
                    ));
                }
            }
            if r.spin != SPINS[m] {
                return Err(bad(
                    format!("rotors[{m}].spin"),
                    format!(
                        "motor {} must spin {:?} (1 and 3 clockwise, 2 and 4 counter-clockwise seen from above; a mirrored vehicle is renumbered by its converter)",
                        m + 1,
                        SPINS[m]
                    ),
                ));
            }
        }
        Ok(())
    }

    fn validate_command(&self, file: &str) -> Result<(), ScenarioError> {
        let bad = |key: &str, reason: String| ScenarioError::Invalid {
            file: file.to_string(),
            key: key.to_string(),
            reason,
        };
        self.command.check().map_err(|(k, r)| bad(k, r))?;
        let max_thrust = self.full_command_thrust_n();
        let weight = self.mass_kg * crate::GRAVITY_MPS2;
        if 4.0 * max_thrust <= 1.2 * weight {
            return Err(bad(
                "mass_kg",
                format!(
                    "{} kg cannot be lifted with margin by four rotors of {max_thrust:.3} N at full command",
                    self.mass_kg
                ),
            ));
        }
        Ok(())
    }

    /// One rotor's thrust at full command by the map, N.
    fn full_command_thrust_n(&self) -> f64 {
        let p = self.params();
        match &self.command {
            CommandFile::Throttle { .. } => p.kt_n_per_rpm2 * p.rpm_from_throttle(100).powi(2),
            CommandFile::Polynomial { max, .. } => {
                p.command_map.polynomial_thrust_n(*max).unwrap_or(0.0)
            }
        }
    }

    /// Moment arm of each rotor about roll and pitch, m (the mean |x|, |y| of the four).
    pub fn arm_m(&self) -> f64 {
        self.rotors
            .iter()
            .map(|r| 0.5 * (r.x_m.abs() + r.y_m.abs()))
            .sum::<f64>()
            / 4.0
    }

    /// What the FDI believes of the vehicle.
    pub fn params(&self) -> VehicleParams {
        let base = VehicleParams {
            mass_kg: self.mass_kg,
            inertia_kgm2: self.inertia_kgm2,
            arm_m: self.arm_m(),
            motor_tau_s: self.motor_tau_s,
            drag_area_m2: self.drag_area_m2,
            thrust_trim: self.thrust_trim,
            ..VehicleParams::default()
        };
        match &self.command {
            CommandFile::Throttle {
                throttle_a0,
                throttle_a1,
                kt_n_per_rpm2,
                kd_nm_per_rpm2,
            } => VehicleParams {
                throttle_a0: *throttle_a0,
                throttle_a1: *throttle_a1,
                kt_n_per_rpm2: *kt_n_per_rpm2,
                kd_nm_per_rpm2: *kd_nm_per_rpm2,
                command_map: CommandMap::Throttle,
                ..base
            },
            CommandFile::Polynomial {
                thrust_n,
                max,
                yaw_torque_per_thrust_m,
            } => VehicleParams {
                kt_n_per_rpm2: POLYNOMIAL_KT_N_PER_RPM2,
                kd_nm_per_rpm2: yaw_torque_per_thrust_m * POLYNOMIAL_KT_N_PER_RPM2,
                command_map: CommandMap::Polynomial {
                    thrust_n: *thrust_n,
                    max: *max,
                },
                ..base
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_thesis_vehicle_file_is_the_built_in_vehicle() {
        let v = VehicleFile::thesis();
        assert_eq!(v.params(), VehicleParams::default());
        let back = VehicleFile::from_toml_str(&v.to_toml(), "t").unwrap();
        assert_eq!(back, v);
        let shipped = include_str!("../../vehicles/thesis.toml");
        let shipped = VehicleFile::from_toml_str(shipped, "vehicles/thesis.toml").unwrap();
        assert_eq!(shipped.params(), VehicleParams::default());
        assert_eq!(shipped.rate_hz, 1000.0);
    }

    #[test]
    fn bad_vehicle_files_name_the_key() {
        let good = VehicleFile::thesis().to_toml();
        let cases = [
            ("rate_hz = 1000.0", "rate_hz = 20.0", "rate_hz"),
            ("mass_kg = 2.3", "mass_kg = 40.0", "mass_kg"),
            ("spin = \"ccw\"", "spin = \"cw\"", "rotors[1].spin"),
            ("x_m = 0.1475", "x_m = 0.2", "rotors[0].x_m"),
        ];
        for (from, to, key) in cases {
            assert!(good.contains(from), "{from} not in\n{good}");
            let text = good.replacen(from, to, 1);
            let e = VehicleFile::from_toml_str(&text, "v.toml")
                .unwrap_err()
                .to_string();
            assert!(e.contains("v.toml") && e.contains(key), "{e} (want {key})");
        }
        let e = VehicleFile::from_toml_str("name = 1", "v.toml")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("v.toml"), "{e}");
    }

    #[test]
    fn the_crazyflie_file_loads_and_its_polynomial_map_is_checked() {
        let text = include_str!("../../vehicles/crazyflie21.toml");
        let v = VehicleFile::from_toml_str(text, "cf.toml").unwrap();
        let p = v.params();
        // Förster's map at hover (≈ 40,000 PWM): ≈ 0.08 N per rotor.
        let t = p.command_map.polynomial_thrust_n(40_000.0).unwrap();
        assert!((0.07..0.09).contains(&t), "{t}");
        let rpm = p.rpm_from_command(40_000.0).unwrap();
        assert!((p.kt_n_per_rpm2 * rpm * rpm - t).abs() < 1e-12);
        for (from, to, key) in [
            ("max = 65535.0", "max = -1.0", "command.max"),
            (
                "thrust_n = [5.484560e-4, 1.032633e-6, 2.130295e-11]",
                "thrust_n = [5.484560e-4, -1.0e-6, 0.0]",
                "command.thrust_n",
            ),
            ("persist_s = 0.3", "persist_s = 9.0", "fdi.persist_s"),
        ] {
            assert!(text.contains(from), "{from}");
            let e = VehicleFile::from_toml_str(&text.replacen(from, to, 1), "cf.toml")
                .unwrap_err()
                .to_string();
            assert!(e.contains(key), "{e} (want {key})");
        }
    }
}
