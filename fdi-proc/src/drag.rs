//! The rotor-drag moment, learned from the in-plane specific force (beyond the thesis;
//! docs/ARCHITECTURE.md §9, docs/TUNING.md "Rotor drag in cruise").
//!
//! A rotor moving edgewise through the air flaps its blades back: the disc tilts against the
//! air-relative velocity and the rotors make an in-plane force `F` (rotor drag, about `T·d/g`
//! per m/s of airspeed). It acts at the hubs, a height `h` above the centre of mass, so it also
//! makes a roll and pitch moment `(0, 0, −h) × F = (h·F_y, −h·F_x)` that the thesis's model does
//! not have. In a 3 m/s wind on the 2.3 kg vehicle at 0.2 /s with the hubs 3 cm up that is
//! 0.04 N·m, a third of what a 5 mm centre-of-mass offset makes, and unlike the offset it
//! follows the wind: the turbulence moves it over seconds, faster than the offset's slow learning
//! ([`crate::com::SLOW_TAU_S`]) follows and while its gates are shut. Left alone it is the main
//! cause of false declarations in cruise with every plant effect on (session 13's ablation:
//! rotor drag off, 0 of 15 cruise false alarms left; any other effect off, 4 to 15).
//!
//! **What the FDI can measure.** The accelerometer's x and y read the in-plane force over the
//! mass: `m·f_xy = F + body drag` (the thrust is along z). The FDI knows neither the airspeed nor
//! the drag coefficient, but it does not need them: the moment is `h·m·(f_y, −f_x)`, so one
//! unknown, the hub height `ĥ`, explains it in every wind. The body drag acts at the centre of
//! mass and makes no moment, so `ĥ` comes out a little below the true hub height (by the body
//! drag's share of the in-plane force: by the plant's formulas 15–35 % on this vehicle at
//! 3–8 m/s and 0.2 /s); what is left is a fraction of
//! the moment and follows the same direction. A constant accelerometer bias makes a constant
//! moment `ĥ·m·b` that the centre-of-mass offset absorbs.
//!
//! **Learned from what changes.** The offset and the hub height share the same residual: in
//! steady air the in-plane force is constant and its moment looks exactly like an offset, which
//! the offset's learning takes (`Fdi::learn_com`). A gradient on the hub height against that
//! residual would then split it wrongly the moment the air changes (the offset still holding the
//! old moment, the height would go negative to undo it; seen in session 14's first try). So the
//! height is fitted to the *fluctuations* only: the residual and the force are both high-passed
//! ([`HP_TAU_S`]), which takes out the offset's part (the thrust barely moves) and leaves
//! `Δresidual ≈ (ĥ − h)·(ΔF_y, −ΔF_x)`, and the height moves by a normalised gradient on that
//! (normalised by the mean power of the force's fluctuation, at least [`FORCE_FLOOR_G`] of the
//! weight squared, so that still air with its sensor noise teaches nothing). It learns while the
//! four W show no yaw pattern ([`crate::com::ComEstimate::gate`]): a weak motor's onset is a step
//! in the residual that the fluctuation of the force does not follow, and [`TAU_S`]
//! keeps what one such step can move small. A log without x/y accelerometer (the CrazyPAD
//! flights) gives no in-plane force: the moment is then 0 and nothing is learned.

use crate::filters::{Butter2, Lpf1};
use crate::health::FAST_FC_HZ;

/// The hub height believed lies within this fraction of the arm length either side of the
/// centre of mass (hubs below it: a pusher or a low-slung battery).
pub const MAX_HUB_ARMS: f64 = 0.5;
/// The hub height believed before anything is learned, as a fraction of the arm length above
/// the centre of mass: 2.46 cm on the thesis vehicle's 14.75 cm arm, the middle of the 0–5 cm
/// that multirotors carrying their battery under the frame show (the range of the plant's
/// `rotor_hub_height_m`, shared-types/src/effects.rs). The height is learned only from the
/// in-plane force's fluctuations, which take seconds to come, and the lift-off and the climb
/// are where the force changes first: a start at the middle leaves at most half of the range
/// unexplained there, where a start at 0 left all of it at the top (docs/TUNING.md, "The hub
/// height before it is learned"). The FDI is still not told the vehicle's height: the prior is
/// the same for every flight, and the fit moves it from there.
pub const HUB_PRIOR_ARMS: f64 = 1.0 / 6.0;
/// An in-plane force below this fraction of the weight counts as this much when normalising a
/// learning step: in still air the force is sensor noise and bias, which say nothing of `h`.
pub const FORCE_FLOOR_G: f64 = 0.02;
/// Learning time constant of the hub height, s (the height is a property of the airframe: it
/// only has to be found, never followed).
pub const TAU_S: f64 = 2.0;
/// Time constant of the high-pass that keeps the fluctuations of the force and the residual, s
/// (the Dryden turbulence near the ground and the legs of a mission move the force over 1–10 s).
pub const HP_TAU_S: f64 = 3.0;
/// Time constant that smooths the fluctuations before they are compared, s: the attitude loop's
/// answer to a gust (an angular acceleration, which the inertia error turns into a torque
/// residual) is faster than this and is taken out; the air's changes pass.
pub const SMOOTH_TAU_S: f64 = 0.3;

/// The learned hub height and the in-plane force it acts with.
#[derive(Debug, Clone, Copy)]
pub struct RotorDrag {
    mass_kg: f64,
    floor_n: f64,
    limit_m: f64,
    /// Learning gain per step, `h/`[`TAU_S`].
    gain: f64,
    /// The accelerometer's x and y, through the health observer's 20 Hz filter (the vibration at
    /// the rotor frequency is far above it; the torques it is compared with pass the same one).
    accel_f: [Butter2; 2],
    /// In-plane force `m·f_xy`, N (body x forward, y right).
    force_n: [f64; 2],
    /// Slow means of the force and the residual: what is left of them is the fluctuation.
    force_mean: [Lpf1; 2],
    residual_mean: [Lpf1; 2],
    /// The fluctuations, smoothed ([`SMOOTH_TAU_S`]): force, N, and residual, N·m.
    force_band: [Lpf1; 2],
    residual_band: [Lpf1; 2],
    /// Mean power of the force's fluctuation, N².
    power: Lpf1,
    /// Hub height above the centre of mass, m (up positive).
    hub_m: f64,
}

impl RotorDrag {
    /// The hub height at its prior ([`HUB_PRIOR_ARMS`]) and no force yet, for a vehicle of
    /// `mass_kg` whose arm is `arm_m`, stepped every `h` s.
    pub fn new(mass_kg: f64, arm_m: f64, h: f64) -> Self {
        let fast = Butter2::new(FAST_FC_HZ, 1.0 / h);
        Self {
            mass_kg,
            floor_n: FORCE_FLOOR_G * mass_kg * shared_types::GRAVITY_MPS2,
            limit_m: MAX_HUB_ARMS * arm_m.abs(),
            gain: (h / TAU_S).min(1.0),
            accel_f: [fast; 2],
            force_n: [0.0; 2],
            force_mean: [Lpf1::new(HP_TAU_S, h); 2],
            residual_mean: [Lpf1::new(HP_TAU_S, h); 2],
            force_band: [Lpf1::new(SMOOTH_TAU_S, h); 2],
            residual_band: [Lpf1::new(SMOOTH_TAU_S, h); 2],
            power: Lpf1::new(HP_TAU_S, h),
            hub_m: HUB_PRIOR_ARMS * arm_m.abs(),
        }
    }

    /// Take this tick's accelerometer x and y (m/s², FRD). A non-finite reading leaves the force
    /// as it was (the sample's validation already rejected it; this is the guard behind it).
    pub fn sense(&mut self, accel_xy: [f64; 2]) {
        if !accel_xy.iter().all(|a| a.is_finite()) {
            return;
        }
        for ((f, filter), a) in self.force_n.iter_mut().zip(&mut self.accel_f).zip(accel_xy) {
            *f = self.mass_kg * filter.update(a);
        }
    }

    /// The hub height learned so far, m (up positive).
    pub fn hub_m(&self) -> f64 {
        self.hub_m
    }

    /// The in-plane force the rotors (and body) make now, N.
    pub fn force_n(&self) -> [f64; 2] {
        self.force_n
    }

    /// The roll and pitch moment of the in-plane force at the learned hub height, N·m.
    pub fn torque(&self) -> [f64; 2] {
        [self.hub_m * self.force_n[1], -self.hub_m * self.force_n[0]]
    }

    /// Move the hub height towards what explains the fluctuation of `residual` (roll and pitch
    /// torque the model, this moment included, gave beyond what was measured, N·m), one step;
    /// with the gates shut (`gates_open` false) only the means follow. Returns the change of the
    /// height, m (0 for a non-finite residual, which is ignored): the moment it adds at the mean
    /// force is the offset's to give back ([`RotorDrag::mean_force_n`]).
    pub fn learn(&mut self, residual: [f64; 2], gates_open: bool) -> f64 {
        if !residual.iter().all(|r| r.is_finite()) {
            return 0.0;
        }
        // (The mean starts at the first sample: no fluctuation before there is a history.)
        let band = |x: f64, mean: &mut Lpf1, smooth: &mut Lpf1| smooth.update(x - mean.update(x));
        let [fx, fy] = [0, 1].map(|i| {
            band(
                self.force_n[i],
                &mut self.force_mean[i],
                &mut self.force_band[i],
            )
        });
        let [rr, rp] = [0, 1].map(|i| {
            band(
                residual[i],
                &mut self.residual_mean[i],
                &mut self.residual_band[i],
            )
        });
        let power = self.power.update(fx * fx + fy * fy);
        if !gates_open {
            return 0.0;
        }
        // The model lacks −residual; its moment moves by Δh·(F_y, −F_x).
        let along = -rr * fy + rp * fx;
        let scale = power.max(self.floor_n * self.floor_n);
        let before = self.hub_m;
        self.hub_m = (before + self.gain * along / scale).clamp(-self.limit_m, self.limit_m);
        self.hub_m - before
    }

    /// The slow mean of the in-plane force, N: the part of it whose moment an offset cannot be
    /// told from.
    pub fn mean_force_n(&self) -> [f64; 2] {
        [self.force_mean[0].value(), self.force_mean[1].value()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MASS: f64 = 2.3;
    const ARM: f64 = 0.1475;
    const H: f64 = 1e-3;

    /// The moment a vehicle with its hubs `hub` m up shows under the in-plane force `force`.
    fn measured(hub: f64, force: [f64; 2]) -> [f64; 2] {
        [hub * force[1], -hub * force[0]]
    }

    /// Fly `secs` s of air that moves the in-plane force (periods of 6 and 11 s around a mean,
    /// as a square's legs and the turbulence do) against a vehicle with its hubs `hub` m up and
    /// a steady moment `steady` (an offset's, which the height must not take).
    fn fly(est: &mut RotorDrag, hub: f64, steady: [f64; 2], secs: f64) {
        for i in 0..(secs / H) as usize {
            let t = i as f64 * H;
            let w = core::f64::consts::TAU;
            est.sense([
                0.6 + 0.4 * (w * t / 6.0).cos(),
                0.4 + 0.3 * (w * t / 11.0).sin(),
            ]);
            let model = est.torque();
            let truth = measured(hub, est.force_n());
            let residual = [0, 1].map(|k| model[k] - truth[k] - steady[k]);
            est.learn(residual, true);
        }
    }

    #[test]
    fn a_moment_that_follows_the_in_plane_force_is_learned_as_the_hub_height() {
        for hub in [0.03, -0.01] {
            let mut est = RotorDrag::new(MASS, ARM, H);
            fly(&mut est, hub, [0.02, -0.01], 60.0);
            assert!((est.hub_m() - hub).abs() < 1e-3, "{hub}: {}", est.hub_m());
        }
    }

    #[test]
    fn before_anything_is_learned_the_moment_is_the_prior_heights() {
        let mut est = RotorDrag::new(MASS, ARM, H);
        let prior = HUB_PRIOR_ARMS * ARM;
        assert!(
            (prior - 0.0246).abs() < 1e-4,
            "2.46 cm on the thesis arm: {prior}"
        );
        // A steady in-plane specific force of (1, -0.5) m/s², through the 20 Hz filter.
        for _ in 0..1000 {
            est.sense([1.0, -0.5]);
        }
        let [fx, fy] = est.force_n();
        assert!((fx - MASS).abs() < 1e-3 && (fy + 0.5 * MASS).abs() < 1e-3);
        assert_eq!(est.torque(), [prior * fy, -prior * fx]);
    }

    #[test]
    fn a_steady_force_teaches_nothing_and_the_height_is_bounded() {
        let mut est = RotorDrag::new(MASS, ARM, H);
        // A steady wind: its moment is an offset's; and noise far below the 0.45 N floor.
        for i in 0..10_000 {
            let noise = if i % 2 == 0 { 0.01 } else { -0.01 };
            est.sense([0.8 + noise, -0.5]);
            est.learn([0.03, 0.01], true);
        }
        let prior = HUB_PRIOR_ARMS * ARM;
        assert!((est.hub_m() - prior).abs() < 1e-4, "{}", est.hub_m());
        // Gates shut: the means follow, the height does not move.
        let mut shut = RotorDrag::new(MASS, ARM, H);
        for i in 0..10_000 {
            shut.sense([(i as f64 * 1e-3).sin(), 0.0]);
            shut.learn([0.0, (i as f64 * 1e-3).sin()], false);
        }
        assert_eq!(shut.hub_m(), prior);
        let mut far = RotorDrag::new(MASS, ARM, H);
        fly(&mut far, 1.0, [0.0; 2], 60.0);
        assert_eq!(far.hub_m(), MAX_HUB_ARMS * ARM, "bounded");
    }

    #[test]
    fn bad_input_is_ignored() {
        let mut est = RotorDrag::new(MASS, ARM, H);
        est.sense([0.5, 0.5]);
        let force = est.force_n();
        est.sense([f64::NAN, 0.0]);
        assert_eq!(est.force_n(), force);
        est.learn([f64::INFINITY, 0.0], true);
        assert_eq!(est.hub_m(), HUB_PRIOR_ARMS * ARM);
        assert_eq!(
            RotorDrag::new(MASS, ARM, H).torque(),
            [0.0; 2],
            "no force, no moment"
        );
    }
}
