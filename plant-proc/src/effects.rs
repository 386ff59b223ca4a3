//! The scenario's `[effects]` (shared_types::effects): battery sag, payload changes and a centre
//! of mass offset, IMU bias and vibration, ground effect, and actuator model errors — physics the
//! controller and the FDI are never told about. Each is skipped entirely when off, so a scenario
//! without effects flies bit for bit as before; the random parts draw from their own generator
//! stream, so the sensor noise sequence does not change either.

use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use shared_types::effects::Effects;
use shared_types::{GRAVITY_MPS2, SensorSample, TICK_S, VehicleParams};

/// Stream id of the effects' generator ("QUADEFFX").
const EFFECTS_STREAM: u64 = 0x5155_4144_4546_4658;
/// Stream id of the turbulence generator ("QUADTURB"), apart from the sensors' effects so that
/// switching one on does not change the other's sequence.
const TURBULENCE_STREAM: u64 = 0x5155_4144_5455_5242;
/// Feet per metre (the Dryden model is written in feet).
const FT_PER_M: f64 = 3.280_84;
/// The Dryden model is evaluated at no less than this altitude, m (its scales vanish at 0).
const TURBULENCE_MIN_ALT_M: f64 = 1.0;
/// Speed the frozen turbulence field is carried past the vehicle at, at least, m/s (a hover
/// in calm air still sees the field evolve).
const TURBULENCE_MIN_SPEED_MPS: f64 = 1.0;

/// The effects of one run and their state.
#[derive(Debug, Clone)]
pub struct PlantEffects {
    cfg: Effects,
    duration_s: f64,
    base_mass_kg: f64,
    hover_thrust_n: f64,
    last_thrust_n: f64,
    gyro_walk_radps: Vector3<f64>,
    rng: ChaCha8Rng,
    sensors_on: bool,
    /// Dryden turbulence along (mean wind, across it, down), m/s, and its generator.
    turbulence: Vector3<f64>,
    turbulence_ned: Vector3<f64>,
    turbulence_rng: ChaCha8Rng,
}

impl PlantEffects {
    /// The effects of a run of `duration_s` of a vehicle `params`, random parts seeded by `seed`.
    pub fn new(cfg: &Effects, duration_s: f64, params: &VehicleParams, seed: u64) -> Self {
        let sensors_on = cfg.gyro_bias_dps != [0.0; 3]
            || cfg.gyro_bias_walk_dps_per_sqrt_s > 0.0
            || cfg.accel_bias_mps2 != [0.0; 3]
            || cfg.accel_vibration_mps2 > 0.0;
        let hover = params.mass_kg * GRAVITY_MPS2;
        Self {
            cfg: cfg.clone(),
            duration_s,
            base_mass_kg: params.mass_kg,
            hover_thrust_n: hover,
            last_thrust_n: hover,
            gyro_walk_radps: Vector3::zeros(),
            rng: ChaCha8Rng::seed_from_u64(seed ^ EFFECTS_STREAM),
            sensors_on,
            turbulence: Vector3::zeros(),
            turbulence_ned: Vector3::zeros(),
            turbulence_rng: ChaCha8Rng::seed_from_u64(seed ^ TURBULENCE_STREAM),
        }
    }

    /// The plant's own parameters: the vehicle's with the actuator model errors.
    pub fn plant_params(cfg: &Effects, mut p: VehicleParams) -> VehicleParams {
        if cfg.motor_tau_scale != 1.0 {
            p.motor_tau_s *= cfg.motor_tau_scale;
        }
        p
    }

    /// Pack voltage under the load of the last tick over the voltage the throttle map was
    /// identified at: an ESC's speed per throttle follows it. 1 without a battery model.
    pub fn speed_scale(&self, t_s: f64) -> f64 {
        if !self.cfg.battery() {
            return 1.0;
        }
        let c = &self.cfg;
        let frac = (t_s / self.duration_s.max(TICK_S)).clamp(0.0, 1.0);
        let open = c.battery_start_v + (c.battery_end_v - c.battery_start_v) * frac;
        let load = (self.last_thrust_n.max(0.0) / self.hover_thrust_n).powf(1.5);
        let loaded = open - c.battery_internal_ohm * c.battery_hover_a * load;
        (loaded / c.battery_start_v).max(0.0)
    }

    /// The plant's throttle map against the autopilot's: speed × (1 + e·4u(1 − u)).
    pub fn throttle_shape(&self, throttle: u8) -> f64 {
        let e = self.cfg.throttle_map_error;
        if e == 0.0 {
            return 1.0;
        }
        let u = f64::from(throttle) / 100.0;
        1.0 + e * 4.0 * u * (1.0 - u)
    }

    /// The vehicle's mass at `t_s`, kg.
    pub fn mass_at(&self, t_s: f64) -> f64 {
        let c = &self.cfg;
        if c.payload_step_fraction != 0.0 && t_s >= c.payload_step_at_s {
            self.base_mass_kg * (1.0 + c.payload_step_fraction)
        } else {
            self.base_mass_kg
        }
    }

    /// Thrust gain of the ground effect at `altitude_m` (Cheeseman & Bennett, T/T∞ =
    /// 1/(1 − (R/4z)²)); 1 when off.
    pub fn ground_gain(&self, altitude_m: f64) -> f64 {
        if !self.cfg.ground_effect {
            return 1.0;
        }
        shared_types::params::ground_effect_gain(self.cfg.rotor_radius_m, altitude_m)
    }

    /// The centre of mass offset, body FRD, m (zero when off).
    pub fn com_offset(&self) -> Vector3<f64> {
        Vector3::from(self.cfg.com_offset_m)
    }

    /// Rotor drag and blade flapping at collective thrust `thrust_n` with the vehicle moving at
    /// `rel_body` through the air (body FRD, m/s): the discs tilt back by (d/g)·v, so the thrust
    /// gains an in-plane component `F = −T·(d/g)·(v_x, v_y, 0)`, acting at the hubs `h` above
    /// the centre of mass: moment `(0, 0, −h) × F` (nose up when flying forward). Returns the
    /// body force (N) and moment (N·m); zero when off.
    pub fn rotor_aero(
        &self,
        thrust_n: f64,
        rel_body: &Vector3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        if !self.cfg.rotor_aero() {
            return (Vector3::zeros(), Vector3::zeros());
        }
        let tilt_per_mps = self.cfg.rotor_drag_per_s / GRAVITY_MPS2;
        let f = -thrust_n * tilt_per_mps * Vector3::new(rel_body.x, rel_body.y, 0.0);
        let hub = Vector3::new(0.0, 0.0, -self.cfg.rotor_hub_height_m);
        (f, hub.cross(&f))
    }

    /// Advance the Dryden turbulence one tick at `altitude_m` in a mean wind `mean_wind_ned`:
    /// each axis a first-order Gauss–Markov process `x ← e^(−h/T)·x + σ·√(1 − e^(−2h/T))·n`,
    /// `T = L/V` (MIL-F-8785C low-altitude scales, [`shared_types::effects`]), along the mean
    /// wind, across it and vertically. Draws only when turbulence is on.
    pub fn advance_turbulence(&mut self, altitude_m: f64, mean_wind_ned: &Vector3<f64>) {
        let w20 = self.cfg.turbulence_w20_mps;
        if w20 <= 0.0 {
            return;
        }
        let h_ft = altitude_m.max(TURBULENCE_MIN_ALT_M) * FT_PER_M;
        let k = 0.177 + 0.000_823 * h_ft;
        let sigma_w = 0.1 * w20;
        let sigma_uv = sigma_w / k.powf(0.4);
        let l_w = h_ft / FT_PER_M;
        let l_uv = h_ft / k.powf(1.2) / FT_PER_M;
        let horizontal = Vector3::new(mean_wind_ned.x, mean_wind_ned.y, 0.0);
        let speed = horizontal.norm().max(TURBULENCE_MIN_SPEED_MPS);
        let (sigma, scale) = ([sigma_uv, sigma_uv, sigma_w], [l_uv, l_uv, l_w]);
        for i in 0..3 {
            let a = (-TICK_S * speed / scale[i]).exp();
            let n: f64 = StandardNormal.sample(&mut self.turbulence_rng);
            self.turbulence[i] = a * self.turbulence[i] + sigma[i] * (1.0 - a * a).sqrt() * n;
        }
        let along = if horizontal.norm() > 1e-6 {
            horizontal / horizontal.norm()
        } else {
            Vector3::x()
        };
        let across = Vector3::new(-along.y, along.x, 0.0);
        self.turbulence_ned = along * self.turbulence.x
            + across * self.turbulence.y
            + Vector3::z() * self.turbulence.z;
    }

    /// The turbulence's wind velocity now, m/s (NED; zero when off).
    pub fn turbulence_ned(&self) -> Vector3<f64> {
        self.turbulence_ned
    }

    /// Remember the collective thrust of the tick (the battery's load).
    pub fn record_thrust(&mut self, thrust_n: f64) {
        if thrust_n.is_finite() {
            self.last_thrust_n = thrust_n;
        }
    }

    /// Add the IMU's bias, bias walk and rotor vibration to a reading at `t_s` with the rotors
    /// at `mean_rpm`.
    pub fn corrupt(&mut self, s: &mut SensorSample, t_s: f64, mean_rpm: f64) {
        if !self.sensors_on {
            return;
        }
        let c = &self.cfg;
        let step = c.gyro_bias_walk_dps_per_sqrt_s.to_radians() * TICK_S.sqrt();
        for i in 0..3 {
            let n: f64 = StandardNormal.sample(&mut self.rng);
            self.gyro_walk_radps[i] += step * n;
            s.gyro_radps[i] += c.gyro_bias_dps[i].to_radians() + self.gyro_walk_radps[i];
            let phase = t_s * mean_rpm / 60.0 * core::f64::consts::TAU + i as f64 * 2.1;
            s.accel_mps2[i] += c.accel_bias_mps2[i] + c.accel_vibration_mps2 * phase.sin();
        }
    }
}
