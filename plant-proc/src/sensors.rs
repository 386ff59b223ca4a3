//! Sensors as an autopilot sees them: additive zero-mean Gaussian noise at the scenario's 1σ
//! levels, from one seeded ChaCha8 generator per run (same seed, same noise).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use shared_types::scenario::Disturbance;
use shared_types::{SensorSample, wrap_pi};

/// Noise levels and the generator.
#[derive(Debug, Clone)]
pub struct SensorNoise {
    rng: ChaCha8Rng,
    gyro_radps: f64,
    accel_mps2: f64,
    attitude_rad: f64,
    position_m: f64,
    velocity_mps: f64,
}

/// Stream id that separates the plant's noise from any other use of the scenario seed.
const PLANT_STREAM: u64 = 0x5155_4144_5345_4E53; // "QUADSENS"

impl SensorNoise {
    /// Noise of `[disturbance]`, seeded by the scenario seed.
    pub fn new(d: &Disturbance, seed: u64) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed ^ PLANT_STREAM),
            gyro_radps: d.gyro_noise_dps.to_radians(),
            accel_mps2: d.accel_noise_mps2,
            attitude_rad: d.attitude_noise_deg.to_radians(),
            position_m: d.position_noise_m,
            velocity_mps: d.velocity_noise_mps,
        }
    }

    fn add(rng: &mut ChaCha8Rng, v: &mut [f64; 3], sigma: f64) {
        for x in v {
            let n: f64 = StandardNormal.sample(rng);
            *x += sigma * n;
        }
    }

    /// Add noise to an ideal reading. Always draws the same number of values per sample, so the
    /// sequence does not depend on which levels are zero.
    pub fn corrupt(&mut self, s: &mut SensorSample) {
        Self::add(&mut self.rng, &mut s.gyro_radps, self.gyro_radps);
        Self::add(&mut self.rng, &mut s.accel_mps2, self.accel_mps2);
        Self::add(&mut self.rng, &mut s.euler_rad, self.attitude_rad);
        Self::add(&mut self.rng, &mut s.pos_ned_m, self.position_m);
        Self::add(&mut self.rng, &mut s.vel_ned_mps, self.velocity_mps);
        let half_pi = core::f64::consts::FRAC_PI_2;
        s.euler_rad[0] = wrap_pi(s.euler_rad[0]);
        s.euler_rad[1] = s.euler_rad[1].clamp(-half_pi, half_pi);
        s.euler_rad[2] = wrap_pi(s.euler_rad[2]);
    }
}
