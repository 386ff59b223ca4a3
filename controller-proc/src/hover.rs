//! Thrust scale: how much thrust the rotors give per unit the model says, learned in flight
//! (beyond the thesis; PX4's hover-thrust estimator does the same job).
//!
//! A sagging battery lowers every motor's speed per throttle together — a 4S pack from 16.8 V
//! to 14 V under a 40 mΩ, 30 A load takes a third of the thrust per throttle — and a picked-up
//! payload or a wrong k_t looks the same from the autopilot. The velocity loop's integral can
//! make up a shortfall only up to its limit (2 m/s² of 9.81), after which the vehicle sinks
//! with the throttles in mid-range. So the controller divides its whole demand (thrust and
//! torques: the speed per throttle scales both) by the scale `s` it measures:
//!
//! `s ← s + (h/τ)·(LPF(T̂)/LPF(T_model) − s)`, with `T̂ = −m·a_z` from the accelerometer and
//! `T_model = Σ k_t·(1 − γ̂_i)·ω²_cmd,i` what the last command should have given by the model
//! and the declared losses (so a declared motor's loss is not learned twice). Both sides pass
//! the same low-pass, which covers the motor lag.
//!
//! It learns only in free flight, clear of the ground (whose contact and ground effect carry
//! part of the weight), at a thrust that says something, and never with a motor stuck or a
//! rotor lost (their thrust is not what was commanded). A loss not yet declared moves it by a
//! quarter of the loss per `τ`; the FDI declares within tens of milliseconds.

use shared_types::TICK_S;
use shared_types::num::Lpf1;

/// Learning time constant, s.
pub const SCALE_TAU_S: f64 = 1.0;
/// Low-pass of the measured and modelled thrust, s.
pub const THRUST_LPF_S: f64 = 0.1;
/// Lowest and highest scale believed.
pub const SCALE_RANGE: (f64, f64) = (0.4, 1.6);
/// Altitude above which the vehicle is clear of the ground, m.
pub const CLEAR_ALT_M: f64 = 0.5;
/// The modelled thrust must reach this fraction of the weight for a ratio to be learned.
pub const MIN_THRUST_WEIGHTS: f64 = 0.3;

/// The learned thrust scale.
#[derive(Debug, Clone, Copy)]
pub struct ThrustScale {
    scale: f64,
    measured: Lpf1,
    modelled: Lpf1,
}

impl Default for ThrustScale {
    fn default() -> Self {
        Self {
            scale: 1.0,
            measured: Lpf1::new(THRUST_LPF_S, TICK_S),
            modelled: Lpf1::new(THRUST_LPF_S, TICK_S),
        }
    }
}

impl ThrustScale {
    /// Thrust delivered per unit of modelled thrust.
    pub fn scale(&self) -> f64 {
        self.scale
    }

    /// One tick: the measured thrust `measured_n` (N, from the accelerometer), what the last
    /// command should have given by the model `modelled_n` (N), the weight (N), and whether the
    /// ratio may be learned this tick.
    pub fn update(&mut self, measured_n: f64, modelled_n: f64, weight_n: f64, learn: bool) {
        if !measured_n.is_finite() || !modelled_n.is_finite() {
            return;
        }
        let measured = self.measured.update(measured_n);
        let modelled = self.modelled.update(modelled_n);
        let floor = MIN_THRUST_WEIGHTS * weight_n;
        if !learn || modelled < floor || modelled_n < floor {
            return;
        }
        let ratio = measured / modelled;
        let k = TICK_S / SCALE_TAU_S;
        self.scale = (self.scale + k * (ratio - self.scale)).clamp(SCALE_RANGE.0, SCALE_RANGE.1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_weaker_vehicle_is_learned_within_a_few_time_constants_and_only_when_allowed() {
        let (w, s_true) = (22.6, 0.7);
        let mut s = ThrustScale::default();
        for _ in 0..5000 {
            s.update(s_true * w / 0.7, w / 0.7, w, false);
        }
        assert_eq!(s.scale(), 1.0, "not learned when not allowed");
        for _ in 0..5000 {
            s.update(w, w / s_true, w, true);
        }
        assert!((s.scale() - s_true).abs() < 0.01, "{}", s.scale());
        // On the ground (no thrust) or with bad input nothing moves.
        let before = s.scale();
        s.update(0.0, 0.0, w, true);
        s.update(f64::NAN, w, w, true);
        assert_eq!(s.scale(), before);
    }
}
