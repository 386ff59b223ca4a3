//! The scenario's `[effects]` table: what fools model-based FDI on real vehicles, as plant
//! features the FDI is never told about (docs/ARCHITECTURE.md §4). Every key defaults to "off",
//! so a scenario without the table flies bit for bit as before.
//!
//! Realistic ranges (the validator's limits are wider, the Monte-Carlo draws from these):
//!
//! | effect | keys | realistic range | source of the model |
//! |---|---|---|---|
//! | battery sag | `battery_start_v`, `battery_end_v`, `battery_internal_ohm`, `battery_hover_a` | 4S: 16.8 → 14.0 V, 10–40 mΩ, 15–30 A at hover | an ESC's speed per throttle follows the pack voltage; loaded voltage = open-circuit − R·I |
//! | payload | `payload_step_at_s`, `payload_step_fraction`, `com_offset_m` | ±20 %, ≤ 5 mm | point mass at the centre of mass; the thrust then acts off the centre |
//! | sensor bias | `gyro_bias_dps`, `gyro_bias_walk_dps_per_sqrt_s`, `accel_bias_mps2`, `accel_vibration_mps2` | ≤ 1 °/s, ≤ 0.01 °/s/√s, ≤ 0.2 m/s², ≤ 1 m/s² | MEMS IMU datasheets (e.g. ICM-42688: ±0.5 °/s offset); vibration at the rotor frequency |
//! | ground effect | `ground_effect`, `rotor_radius_m` | within two rotor diameters | Cheeseman & Bennett (1955): T/T∞ = 1/(1 − (R/4z)²) |
//! | actuator model | `motor_tau_scale`, `throttle_map_error` | 0.6–1.5×, ±5 % | the plant's motor lag and throttle map against the ones the controller and FDI assume |
//! | rotor drag and blade flapping | `rotor_drag_per_s`, `rotor_hub_height_m` | 0.1–0.4 /s, 0–5 cm | the discs tilt back from the air-relative velocity by (d/g) rad per m/s: an in-plane force −T·(d/g)·v and a moment of that force at the hub height (Mahony, Kumar & Corke 2012; Faessler et al. 2018 measured d ≈ 0.3–0.5 /s) |
//! | continuous turbulence | `turbulence_w20_mps` | 0–7.7 m/s (calm to light: 15 kt at 20 ft) | Dryden, MIL-F-8785C low altitude: σ_w = 0.1·W20, σ_u = σ_v = σ_w/(0.177 + 0.000823 h)^0.4, L_w = h, L_u = L_v = h/(0.177 + 0.000823 h)^1.2 (h, L in ft), each axis a first-order Gauss–Markov process of time constant L/V |

use serde::{Deserialize, Serialize};

/// `[effects]`: plant features the FDI is not told about. All off by default.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Effects {
    /// Open-circuit pack voltage at take-off, V (0: no battery model; the throttle map was
    /// identified at this voltage).
    pub battery_start_v: f64,
    /// Open-circuit voltage at the end of the run, V (it falls linearly in between).
    pub battery_end_v: f64,
    /// Internal resistance, Ω (the loaded voltage is the open-circuit one minus R·I).
    pub battery_internal_ohm: f64,
    /// Current at hover thrust, A (it grows with thrust^1.5, as rotor power does).
    pub battery_hover_a: f64,
    /// When the payload changes, s (with a non-zero `payload_step_fraction`).
    pub payload_step_at_s: f64,
    /// Mass change as a fraction of the vehicle's mass (+0.2: picked up 20 %, −0.2: dropped).
    pub payload_step_fraction: f64,
    /// Centre of mass offset from the geometric centre, body FRD, m (the rotors' thrust acts
    /// there and makes a torque).
    pub com_offset_m: [f64; 3],
    /// Gyro bias, °/s per axis.
    pub gyro_bias_dps: [f64; 3],
    /// Gyro bias random walk, °/s/√s.
    pub gyro_bias_walk_dps_per_sqrt_s: f64,
    /// Accelerometer bias, m/s² per axis.
    pub accel_bias_mps2: [f64; 3],
    /// Accelerometer vibration amplitude at the rotor frequency, m/s² (each axis its own phase).
    pub accel_vibration_mps2: f64,
    /// Thrust grows near the ground (Cheeseman–Bennett).
    pub ground_effect: bool,
    /// Rotor radius for the ground effect, m.
    pub rotor_radius_m: f64,
    /// The plant's motor time constant as a multiple of the vehicle's (what the autopilot
    /// assumes).
    pub motor_tau_scale: f64,
    /// Shape error of the plant's throttle map: speed × (1 + e·4u(1 − u)), u = throttle/100
    /// (zero at both ends, largest mid-range).
    pub throttle_map_error: f64,
    /// Rotor drag: the deceleration per m/s of air-relative velocity in the rotor plane at hover
    /// thrust, 1/s (the discs tilt back by this over g, rad per m/s).
    pub rotor_drag_per_s: f64,
    /// Height of the rotor hubs above the centre of mass, m: the rotor-drag force acting there
    /// makes the blade-flapping moment.
    pub rotor_hub_height_m: f64,
    /// Dryden turbulence: the mean wind speed at 20 ft that sets its intensity, m/s (0: none).
    pub turbulence_w20_mps: f64,
}

impl Default for Effects {
    fn default() -> Self {
        Self {
            battery_start_v: 0.0,
            battery_end_v: 0.0,
            battery_internal_ohm: 0.0,
            battery_hover_a: 20.0,
            payload_step_at_s: 0.0,
            payload_step_fraction: 0.0,
            com_offset_m: [0.0; 3],
            gyro_bias_dps: [0.0; 3],
            gyro_bias_walk_dps_per_sqrt_s: 0.0,
            accel_bias_mps2: [0.0; 3],
            accel_vibration_mps2: 0.0,
            ground_effect: false,
            rotor_radius_m: 0.127,
            motor_tau_scale: 1.0,
            throttle_map_error: 0.0,
            rotor_drag_per_s: 0.0,
            rotor_hub_height_m: 0.0,
            turbulence_w20_mps: 0.0,
        }
    }
}

impl Effects {
    /// Rotor drag and blade flapping are modelled.
    pub fn rotor_aero(&self) -> bool {
        self.rotor_drag_per_s > 0.0
    }

    /// The battery is modelled.
    pub fn battery(&self) -> bool {
        self.battery_start_v > 0.0
    }

    /// Every `(key, value, lo, hi)` range of the table, for the scenario validator.
    pub fn ranges(&self) -> Vec<(String, f64, f64, f64)> {
        let mut v = vec![
            (
                "battery_start_v".to_string(),
                self.battery_start_v,
                0.0,
                60.0,
            ),
            ("battery_end_v".into(), self.battery_end_v, 0.0, 60.0),
            (
                "battery_internal_ohm".into(),
                self.battery_internal_ohm,
                0.0,
                0.5,
            ),
            ("battery_hover_a".into(), self.battery_hover_a, 0.0, 200.0),
            ("payload_step_at_s".into(), self.payload_step_at_s, 0.0, 1e6),
            (
                "payload_step_fraction".into(),
                self.payload_step_fraction,
                -0.5,
                0.5,
            ),
            (
                "gyro_bias_walk_dps_per_sqrt_s".into(),
                self.gyro_bias_walk_dps_per_sqrt_s,
                0.0,
                1.0,
            ),
            (
                "accel_vibration_mps2".into(),
                self.accel_vibration_mps2,
                0.0,
                10.0,
            ),
            ("rotor_radius_m".into(), self.rotor_radius_m, 0.01, 1.0),
            ("motor_tau_scale".into(), self.motor_tau_scale, 0.3, 3.0),
            (
                "throttle_map_error".into(),
                self.throttle_map_error,
                -0.2,
                0.2,
            ),
            ("rotor_drag_per_s".into(), self.rotor_drag_per_s, 0.0, 2.0),
            (
                "rotor_hub_height_m".into(),
                self.rotor_hub_height_m,
                -0.2,
                0.2,
            ),
            (
                "turbulence_w20_mps".into(),
                self.turbulence_w20_mps,
                0.0,
                30.0,
            ),
        ];
        for i in 0..3 {
            v.push((
                format!("com_offset_m[{i}]"),
                self.com_offset_m[i],
                -0.05,
                0.05,
            ));
            v.push((
                format!("gyro_bias_dps[{i}]"),
                self.gyro_bias_dps[i],
                -10.0,
                10.0,
            ));
            v.push((
                format!("accel_bias_mps2[{i}]"),
                self.accel_bias_mps2[i],
                -2.0,
                2.0,
            ));
        }
        v
    }

    /// A rule across keys that ranges cannot say, as (key, reason).
    pub fn inconsistency(&self) -> Option<(&'static str, String)> {
        if self.battery() && self.battery_end_v > self.battery_start_v {
            return Some((
                "battery_end_v",
                "must not exceed battery_start_v (a pack does not charge in flight)".into(),
            ));
        }
        if self.battery() && self.battery_end_v <= 0.0 {
            return Some((
                "battery_end_v",
                "must be greater than 0 with a battery".into(),
            ));
        }
        None
    }
}
