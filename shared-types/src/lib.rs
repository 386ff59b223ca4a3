//! # shared-types — the one crate that owns the wire
//!
//! Every sample that crosses a process boundary, every service name, the vehicle's default
//! parameters (thesis Tables 2.1, 2.2, 3.1) and the scenario file (docs/ARCHITECTURE.md §4) live here, so that
//! plant, controller, FDI and monitor agree by construction.
//!
//! ## Frames and signs (decided once, here)
//!
//! The thesis mixes a z-up inertial frame (§2, "z_I pointing upward") with a z-down body frame and
//! z-up gravity in eq. 4.8. quadfdi uses **inertial NED and body FRD everywhere**:
//! - position `z` is *down*; altitude is `-z`; the ground is `z = 0`;
//! - gravity is `+g` along NED z; the collective thrust acts along body `-z`;
//! - the accelerometer reports specific force in FRD, so a vehicle at rest reads `[0, 0, -g]`;
//! - roll > 0 is right side down, pitch > 0 nose up, yaw > 0 clockwise seen from above;
//! - attitude is the ZYX (yaw-pitch-roll) Euler set of eq. 2.18–2.20 from the scalar-first
//!   quaternion `[q0, q1, q2, q3]` that rotates body vectors into NED.
//!
//! With these conventions eq. 2.22 holds as printed (motor 1 front-left raises +roll, +pitch and
//! gives −yaw reaction torque), and the sign table 4.1 of the thesis follows from physics (a test
//! in plant-proc proves it for all four motors).

pub mod bits;
pub mod cli;
pub mod effects;
pub mod encode;
pub mod feed;
pub mod latency;
pub mod layout;
pub mod params;
pub mod rt;
pub mod samples;
pub mod scenario;
pub mod semaphore;
pub mod sequence;
pub mod services;
pub mod transport;
pub mod vehicle;

pub use bits::{AllocationMode, FaultKind, FaultKinds, MotorSet};
pub use params::{CommandMap, VehicleParams};
pub use samples::{CommandSample, FlightMode, HealthSample, SensorSample, TruthSample};
pub use scenario::{FaultProfile, FaultSpec, Scenario, ScenarioError};

/// Simulation and control period: 1 kHz (thesis §5.1).
pub const TICK_S: f64 = 1e-3;
/// [`TICK_S`] in nanoseconds.
pub const TICK_NS: u64 = 1_000_000;
/// Standard gravity, m/s².
pub const GRAVITY_MPS2: f64 = 9.80665;
/// Number of motors; indices are 0-based in code and 1-based in every user-facing file.
pub const MOTORS: usize = 4;

/// Roll, pitch, yaw (ZYX, rad) of the body → NED quaternion `[q0, q1, q2, q3]`, thesis eq.
/// 2.18–2.20 (the pitch argument clamped to ±1 against rounding).
pub fn euler_from_quat(q: [f64; 4]) -> [f64; 3] {
    let [q0, q1, q2, q3] = q;
    let roll = (2.0 * (q0 * q1 + q2 * q3)).atan2(1.0 - 2.0 * (q1 * q1 + q2 * q2));
    let pitch = (2.0 * (q0 * q2 - q3 * q1)).clamp(-1.0, 1.0).asin();
    let yaw = (2.0 * (q0 * q3 + q1 * q2)).atan2(1.0 - 2.0 * (q2 * q2 + q3 * q3));
    [roll, pitch, yaw]
}

/// An angle wrapped into [−π, π] (rad): the one wrap used for Euler angles and their
/// differences everywhere. Exact for |a| < 3π (`%` is exact, and so is the one subtraction).
pub fn wrap_pi(a: f64) -> f64 {
    let pi = core::f64::consts::PI;
    let mut a = a % (2.0 * pi);
    if a > pi {
        a -= 2.0 * pi;
    } else if a < -pi {
        a += 2.0 * pi;
    }
    a
}

/// Numerics that never panic on the 1 kHz path (docs/ARCHITECTURE.md §10).
pub mod num {
    /// `x` limited to `[lo, hi]`, for bounds computed at run time. Unlike `f64::clamp` it never
    /// panics: when rounding leaves `lo` above `hi` (by an ulp, as `a + (b − a)/2` and
    /// `b − (b − a)/2` can), the result is `hi`; a NaN bound is ignored; a NaN `x` gives `lo`
    /// (or `hi`), a finite number whenever the bounds are.
    pub fn clamp(x: f64, lo: f64, hi: f64) -> f64 {
        x.max(lo).min(hi)
    }

    /// Median of `v` (the upper middle for an even count), reordering it; `None` when empty.
    pub fn median(v: &mut [f64]) -> Option<f64> {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied()
    }

    /// `x` if finite, else `fallback`.
    pub fn finite_or(x: f64, fallback: f64) -> f64 {
        if x.is_finite() { x } else { fallback }
    }

    /// First-order low-pass `y += a·(x − y)`, `a = h/(τ + h)`.
    #[derive(Debug, Clone, Copy)]
    pub struct Lpf1 {
        a: f64,
        y: f64,
        init: bool,
    }

    impl Lpf1 {
        /// Time constant `tau_s`, step `h_s`.
        pub fn new(tau_s: f64, h_s: f64) -> Self {
            Self {
                a: h_s / (tau_s + h_s),
                y: 0.0,
                init: false,
            }
        }
        /// Filter one sample (the first sample initialises the output).
        pub fn update(&mut self, x: f64) -> f64 {
            if self.init {
                self.y += self.a * (x - self.y);
            } else {
                self.y = x;
                self.init = true;
            }
            self.y
        }
        /// Last output.
        pub fn value(&self) -> f64 {
            self.y
        }
        /// Set the output (and mark initialised).
        pub fn reset(&mut self, y: f64) {
            self.y = y;
            self.init = true;
        }
    }

    #[cfg(test)]
    mod tests {
        use super::*;

        #[test]
        fn clamp_is_total() {
            assert_eq!(clamp(5.0, 0.0, 1.0), 1.0);
            assert_eq!(clamp(-5.0, 0.0, 1.0), 0.0);
            assert_eq!(clamp(0.5, 0.0, 1.0), 0.5);
            // Bounds crossed by an ulp, as in the relaxed-hover law: no panic, the upper bound.
            let (lo, hi) = (13.376877795324512, 13.37687779532451);
            assert!(lo > hi);
            assert_eq!(clamp(20.0, lo, hi), hi);
            assert_eq!(clamp(f64::NAN, 0.0, 1.0), 0.0);
            assert_eq!(clamp(0.5, f64::NAN, 1.0), 0.5);
            assert_eq!(finite_or(f64::INFINITY, 2.0), 2.0);
        }
    }
}
