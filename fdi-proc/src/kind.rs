//! Telling a stuck motor from a loss of effectiveness, with evidence for each.
//!
//! Both look alike at the declaration: the motor gives less thrust than its command asks. They
//! differ in how the thrust answers the command. Slow changes do not tell them apart: in closed
//! loop the delivered thrust is whatever the vehicle needs. The fast fluctuations do: a motor that
//! lost a fraction of its effectiveness passes its command's fluctuations on scaled by its W, a
//! stuck motor passes on nothing.
//!
//! [`StuckTest`] is a sequential likelihood-ratio test between the two (Wald's SPRT, clamped so
//! that old evidence for one side cannot mask new evidence for the other): the delivered
//! effective ω² `y` against the commanded `x`, both about their running means ([`MEAN_TICKS`]),
//! sampled every [`DECIMATE`] ticks (the health filters make neighbouring ticks nearly the same
//! number: counting each would overstate the evidence), in windows of [`WINDOW`] samples. The
//! loss hypothesis is "y follows x with a slope W between [`W_FLOOR`] and 1" (a loss of up to
//! 70 %: larger ones are the total-loss rule's), taken at its best fit (a generalised likelihood
//! ratio, so a wrong γ̂ cannot bias it); the stuck hypothesis is slope 0. Per window, with the
//! noise variance σ² pooled over windows,
//!
//! `Λ = (RSS_loss − RSS_stuck) / 2σ²`, `RSS_loss = Σ(dy − W*·dx)²`, `RSS_stuck = Σ dy²`.
//!
//! The evidence a window can give is `W_FLOOR²·Σdx²/2σ²` — the **excitation**, measured: a
//! window below [`MIN_EXCITATION`] adds nothing, so a vehicle hovering in still air (commands
//! that barely move) gets no verdict, and the kind stays what it was. The test says *stuck*
//! once the sum reaches [`DECIDE`] and *follows* once it falls to −[`DECIDE`]; a verdict is
//! revised by later evidence the same way (the controller keeps a small probe on a motor it
//! holds as stuck, so that evidence keeps coming: controller-proc's `STUCK_PROBE_TICKS`).
//!
//! Limits (README too): a motor stuck *above* the speed it is asked for reads as an excess, which
//! the isolation handles as a stuck motor directly; a motor stuck at exactly the speed the
//! vehicle needs, with commands that do not move, is indistinguishable from a healthy one.

use crate::rate::Rate;

/// Ticks between the samples the test uses (the 20 Hz health filters' noise is correlated over
/// a few ticks; 10 ticks apart it is about half as correlated as neighbours).
pub const DECIMATE: u32 = 10;
/// Samples per window.
pub const WINDOW: u32 = 10;
/// Time constant of the running means the fluctuations are taken about, ticks.
pub const MEAN_TICKS: f64 = 50.0;
/// Smallest slope of the loss hypothesis.
pub const W_FLOOR: f64 = 0.3;
/// Smallest excitation `W_FLOOR²·Σdx²/2σ²` of a window that counts.
pub const MIN_EXCITATION: f64 = 0.5;
/// Log-likelihood ratio at which the test decides (e^12 ≈ 160,000 to 1, a margin for noise that
/// is not quite independent or Gaussian).
pub const DECIDE: f64 = 12.0;

/// Time constant with which a stuck motor's delivered speed keeps being tracked, ticks.
pub const STUCK_TRACK_TICKS: f64 = 500.0;
/// Weight of a new window in the pooled noise variance.
const POOL: f64 = 0.2;

/// What the test says.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Follow {
    /// Not enough evidence either way.
    #[default]
    Undecided,
    /// The delivered thrust does not follow the command: stuck.
    Stuck,
    /// It follows, scaled by its W: a loss of effectiveness.
    Follows,
}

/// The sequential test for one declared motor.
#[derive(Debug, Clone, Copy, Default)]
pub struct StuckTest {
    /// [`MEAN_TICKS`], [`STUCK_TRACK_TICKS`] and [`DECIMATE`] at the FDI's rate (0: 1 kHz).
    at: Scaled,
    mx: f64,
    my: f64,
    primed: u32,
    phase: u32,
    sxx: f64,
    sxy: f64,
    syy: f64,
    n: u32,
    sigma2: f64,
    windows: u32,
    llr: f64,
    verdict: Follow,
    delivered: f64,
    delivered_primed: bool,
    excitation: f64,
}

/// The test's durations at the FDI's rate.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Scaled {
    mean: f64,
    stuck_track: f64,
    decimate: u32,
}

impl Default for Scaled {
    fn default() -> Self {
        Self::at(Rate::THESIS)
    }
}

impl Scaled {
    fn at(rate: Rate) -> Self {
        Self {
            mean: rate.ticks_f64(MEAN_TICKS),
            stuck_track: rate.ticks_f64(STUCK_TRACK_TICKS),
            decimate: rate.ticks_u32(DECIMATE),
        }
    }
}

impl StuckTest {
    /// A test for an FDI stepped at `rate`.
    pub fn at(rate: Rate) -> Self {
        Self {
            at: Scaled::at(rate),
            ..Self::default()
        }
    }

    /// Start over (at a declaration).
    pub fn reset(&mut self) {
        *self = Self {
            at: self.at,
            ..Self::default()
        };
    }

    /// Go on after a pause in the samples (a landing): the running means start again from the
    /// next sample and the open window is dropped, so that the level of the new flight is not
    /// taken for a fluctuation about the old one's; the evidence, its verdict and the noise
    /// learned stay.
    pub fn resume(&mut self) {
        self.primed = 0;
        self.phase = 0;
        (self.sxx, self.sxy, self.syy, self.n) = (0.0, 0.0, 0.0, 0);
    }

    /// Feed one tick: commanded effective ω² `x` (what the command asks of the motor) and
    /// delivered `y` (what the measurements say it gave), RPM². Returns the verdict.
    pub fn update(&mut self, x: f64, y: f64) -> Follow {
        if !x.is_finite() || !y.is_finite() {
            return self.verdict;
        }
        if self.primed == 0 {
            (self.mx, self.my) = (x, y);
        }
        let a = 1.0 / self.at.mean;
        self.mx += a * (x - self.mx);
        self.my += a * (y - self.my);
        // Fluctuations only once the means have followed for a while.
        if self.primed < self.at.mean as u32 {
            self.primed += 1;
            return self.verdict;
        }
        self.phase += 1;
        if self.phase < self.at.decimate {
            return self.verdict;
        }
        self.phase = 0;
        let (dx, dy) = (x - self.mx, y - self.my);
        self.sxx += dx * dx;
        self.sxy += dx * dy;
        self.syy += dy * dy;
        self.n += 1;
        if self.n >= WINDOW {
            self.close_window();
        }
        self.verdict
    }

    /// Track the motor's delivered ω² `y` in the model's units (before the thrust trim), RPM²
    /// (what a stuck motor is modelled at): over [`MEAN_TICKS`] until the test says stuck, over
    /// [`STUCK_TRACK_TICKS`] after. The first finite sample takes it at once. Separate from [`Self::update`]'s `y`, which must
    /// carry the fast fluctuations the test weighs: the level is best taken from a fit that
    /// also knows what all four motors share ([`crate::tracking`]).
    pub fn track_delivered(&mut self, y: f64) {
        if !y.is_finite() {
            return;
        }
        if !self.delivered_primed {
            self.delivered = y;
            self.delivered_primed = true;
        }
        self.delivered += (y - self.delivered)
            / if self.verdict == Follow::Stuck {
                self.at.stuck_track
            } else {
                self.at.mean
            };
    }

    fn close_window(&mut self) {
        let n = f64::from(self.n);
        let rss = |w: f64| self.syy - 2.0 * w * self.sxy + w * w * self.sxx;
        let slope = if self.sxx > 0.0 {
            self.sxy / self.sxx
        } else {
            0.0
        };
        let rss_stuck = rss(0.0);
        let rss_loss = rss(slope.clamp(W_FLOOR, 1.0));
        // The noise: the residual about the best slope the two hypotheses allow together.
        let s2 = rss(slope.clamp(0.0, 1.0)).max(0.0) / (n - 1.0).max(1.0);
        self.sigma2 = if self.windows == 0 {
            s2
        } else {
            self.sigma2 + POOL * (s2 - self.sigma2)
        };
        self.windows += 1;
        let sigma2 = self.sigma2.max(1e-300);
        self.excitation = W_FLOOR * W_FLOOR * self.sxx / (2.0 * sigma2);
        if self.excitation >= MIN_EXCITATION {
            let lambda = (rss_loss - rss_stuck) / (2.0 * sigma2);
            if lambda.is_finite() {
                self.llr = (self.llr + lambda).clamp(-DECIDE, DECIDE);
            }
            if self.llr >= DECIDE {
                self.verdict = Follow::Stuck;
            } else if self.llr <= -DECIDE {
                self.verdict = Follow::Follows;
            }
        }
        (self.sxx, self.sxy, self.syy, self.n) = (0.0, 0.0, 0.0, 0);
    }

    /// The verdict so far.
    pub fn verdict(&self) -> Follow {
        self.verdict
    }

    /// True once judged stuck (and not revised since).
    pub fn stuck(&self) -> bool {
        self.verdict == Follow::Stuck
    }

    /// The log-likelihood ratio, stuck over loss (clamped to ±[`DECIDE`]).
    pub fn llr(&self) -> f64 {
        self.llr
    }

    /// Excitation of the last window.
    pub fn excitation(&self) -> f64 {
        self.excitation
    }

    /// Delivered ω² in the model's units, running mean, RPM² (slow once stuck: the model of its
    /// speed).
    pub fn delivered(&self) -> f64 {
        self.delivered
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic noise, ±`amp` uniform.
    struct Noise(u64);
    impl Noise {
        fn next(&mut self, amp: f64) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((self.0 >> 33) as f64 / (1u64 << 31) as f64 - 0.5) * 2.0 * amp
        }
    }

    /// Command fluctuating by `exc` (relative) around `x0`, delivered `w` of it (weak) or
    /// constant (stuck), with measurement noise of 1 % of `x0`.
    fn run(stuck: bool, exc: f64, ticks: u32) -> StuckTest {
        let (x0, w) = (1.0e8, 0.75);
        let mut c = StuckTest::default();
        let mut noise = Noise(7);
        for k in 0..ticks {
            let x = x0 * (1.0 + exc * (f64::from(k) * 0.05).sin());
            let y = if stuck { w * x0 } else { w * x } + noise.next(0.01 * x0);
            c.update(x, y);
        }
        c
    }

    #[test]
    fn a_stuck_motor_does_not_follow_its_command_and_a_weak_one_does() {
        let stuck = run(true, 0.03, 3000);
        assert_eq!(stuck.verdict(), Follow::Stuck, "llr {}", stuck.llr());
        let weak = run(false, 0.03, 3000);
        assert_eq!(weak.verdict(), Follow::Follows, "llr {}", weak.llr());
    }

    #[test]
    fn no_verdict_without_excitation() {
        // Commands that barely move under the noise: whatever the truth, nothing is decided.
        for stuck in [true, false] {
            let c = run(stuck, 0.0002, 60_000);
            assert_eq!(
                c.verdict(),
                Follow::Undecided,
                "stuck {stuck}: llr {}",
                c.llr()
            );
        }
    }

    #[test]
    fn a_verdict_is_revised_by_later_evidence() {
        let (x0, w) = (1.0e8, 0.75);
        let mut c = StuckTest::default();
        let mut noise = Noise(3);
        let mut first_stuck = None;
        for k in 0..8000u32 {
            let x = x0 * (1.0 + 0.03 * (f64::from(k) * 0.05).sin());
            // Stuck for 3 s, then it follows again.
            let y = if k < 3000 { w * x0 } else { w * x } + noise.next(0.01 * x0);
            if c.update(x, y) == Follow::Stuck && first_stuck.is_none() {
                first_stuck = Some(k);
            }
        }
        assert!(first_stuck.is_some_and(|k| k < 3000));
        assert_eq!(c.verdict(), Follow::Follows);
    }
}
