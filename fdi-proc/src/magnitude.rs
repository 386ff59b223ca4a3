//! Two-stage magnitude estimation (thesis §4.5, eq. 4.25).
//!
//! After a declaration on motor j the per-tick loss estimate g_j feeds two windows:
//! - **fast** (50 ms): its mean is γ̂ right after detection; when the window first fills the
//!   value is held — the "rapid one-time approximation" that lets the allocation act at once;
//! - **slow** (1 s): the windowed estimate. The thesis takes its mean μ once it has settled,
//!   `|dμ/dt| < th_γ` (eq. 4.25). A loss that keeps growing (wear, a loosening propeller) never
//!   settles, and a mean lags it by half its window: at 3 %/s, 1.5 pp. So the slow stage takes
//!   the value at the newest sample of the window's least-squares line instead — the mean for a
//!   constant loss, the loss itself (no lag) for one that changes linearly — from the moment the
//!   window holds [`TREND_MIN_TICKS`] samples; the phase is *slow* once the window is full.
//!
//! A change of the fault (a new stage, or an intermittent fault coming and going) shows as the
//! fast mean leaving the current estimate — the line at the fast window's centre, or the held
//! fast value before it — by more than `JUMP` for 20 ticks: the estimator returns to the fast
//! phase and starts again. The changes are counted ([`MagnitudeEstimator::vanished`],
//! [`MagnitudeEstimator::reappeared`]) for the fault-kind classification.

use crate::filters::Window;
use crate::rate::Rate;
use shared_types::samples::FdiPhase;

/// Fast window, ticks.
pub const FAST_TICKS: usize = 50;
/// Slow window, ticks.
pub const SLOW_TICKS: usize = 1000;
/// Fast/slow disagreement that signals a new fault level.
pub const JUMP: f64 = 0.04;
/// Samples the slow window must hold before its line is used, ticks (a line through fewer is
/// too noisy: its end moves by twice the spread of a mean over the same samples).
pub const TREND_MIN_TICKS: usize = 250;
/// Ticks the fast mean must stay [`JUMP`] away from the estimate to count as a new level.
pub const JUMP_TICKS: u32 = 20;

/// Estimator for one declared motor.
#[derive(Debug, Clone)]
pub struct MagnitudeEstimator {
    fast: Window,
    slow: Window,
    phase: FdiPhase,
    held_fast: Option<f64>,
    since_resum: u32,
    jump_count: u32,
    gamma: f64,
    active: bool,
    peak: f64,
    vanished: u32,
    reappeared: u32,
    level_before: Option<f64>,
    /// Restarts on a new level since the last start.
    restarts: u32,
    /// Window lengths and counts at the FDI's rate.
    fast_ticks: usize,
    trend_min: usize,
    jump_ticks: u32,
}

impl Default for MagnitudeEstimator {
    fn default() -> Self {
        Self::new()
    }
}

impl MagnitudeEstimator {
    /// Idle estimator at 1 kHz (windows allocated here, once).
    pub fn new() -> Self {
        Self::at(Rate::THESIS)
    }

    /// Idle estimator for an FDI stepped at `rate`: the windows last as long as at 1 kHz.
    pub fn at(rate: Rate) -> Self {
        let fast_ticks = rate.ticks_usize(FAST_TICKS);
        Self {
            fast: Window::new(fast_ticks),
            slow: Window::new(rate.ticks_usize(SLOW_TICKS)),
            fast_ticks,
            trend_min: rate.ticks_usize(TREND_MIN_TICKS),
            jump_ticks: rate.ticks_u32(JUMP_TICKS),
            phase: FdiPhase::Monitoring,
            held_fast: None,
            since_resum: 0,
            jump_count: 0,
            gamma: 0.0,
            active: false,
            peak: 0.0,
            vanished: 0,
            reappeared: 0,
            level_before: None,
            restarts: 0,
        }
    }

    /// Times the loss went (nearly) away after having been estimated.
    pub fn vanished(&self) -> u32 {
        self.vanished
    }

    /// Times it came back after vanishing.
    pub fn reappeared(&self) -> u32 {
        self.reappeared
    }

    /// Restarts on a new level since the last start.
    pub fn restarts(&self) -> u32 {
        self.restarts
    }

    /// Largest settled estimate so far.
    pub fn peak(&self) -> f64 {
        self.peak
    }

    /// True in the first fast window after a start or restart (the estimate is not yet held).
    pub fn unsettled(&self) -> bool {
        self.active && self.held_fast.is_none()
    }

    /// Start estimating (at the declaration).
    pub fn start(&mut self) {
        self.restarts = 0;
        self.peak = 0.0;
        self.vanished = 0;
        self.reappeared = 0;
        self.level_before = None;
        self.restart();
    }

    fn restart(&mut self) {
        self.fast.clear();
        self.slow.clear();
        self.held_fast = None;
        self.phase = FdiPhase::FastEstimate;
        self.since_resum = 0;
        self.jump_count = 0;
        self.active = true;
    }

    /// True once started.
    pub fn active(&self) -> bool {
        self.active
    }

    /// Current phase.
    pub fn phase(&self) -> FdiPhase {
        self.phase
    }

    /// Feed one loss sample; returns γ̂ ∈ [0, 1].
    pub fn update(&mut self, g: f64) -> f64 {
        if !self.active {
            return 0.0;
        }
        let g = if g.is_finite() {
            g.clamp(-0.5, 1.5)
        } else {
            self.gamma
        };
        self.fast.push(g);
        self.slow.push(g);
        self.since_resum += 1;
        if self.since_resum >= 100 {
            self.since_resum = 0;
            self.slow.resum();
        }
        let trend = (self.slow.len() >= self.trend_min)
            .then(|| self.slow.trend())
            .flatten();
        let reference = match self.phase {
            FdiPhase::FastEstimate if trend.is_none() => {
                if self.held_fast.is_none() && self.fast.full() {
                    let held = self.fast.mean();
                    self.held_fast = Some(held);
                    // A new level after a change: did the loss go away, or come back?
                    if let Some(before) = self.level_before.take() {
                        let small = 0.25 * self.peak;
                        if held < small && before >= small {
                            self.vanished += 1;
                        } else if before < small && held >= small && self.vanished > self.reappeared
                        {
                            self.reappeared += 1;
                        }
                    }
                }
                self.gamma = self.held_fast.unwrap_or(self.fast.mean());
                self.held_fast
            }
            _ => {
                let (now, slope) = trend.unwrap_or((self.slow.mean(), 0.0));
                self.gamma = now;
                if self.slow.full() {
                    self.phase = FdiPhase::SlowEstimate;
                }
                // The line at the fast window's centre, to compare the fast mean with.
                Some(now - slope * (self.fast_ticks as f64 - 1.0) / 2.0)
            }
        };
        if let Some(r) = reference {
            let fast = self.fast.mean();
            self.peak = self.peak.max(r);
            self.jump_count = if (fast - r).abs() > JUMP {
                self.jump_count + 1
            } else {
                0
            };
            if self.jump_count >= self.jump_ticks {
                // A new level: estimate afresh, and judge the change once the new level is held.
                self.restart();
                self.restarts += 1;
                self.level_before = Some(r);
                self.gamma = fast;
            }
        }
        self.gamma = self.gamma.clamp(0.0, 1.0);
        self.gamma
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_then_slow_with_a_restart_on_a_new_level() {
        let mut m = MagnitudeEstimator::new();
        m.start();
        for _ in 0..60 {
            m.update(0.2);
        }
        assert_eq!(m.phase(), FdiPhase::FastEstimate);
        assert!((m.update(0.2) - 0.2).abs() < 1e-12);
        for _ in 0..1200 {
            m.update(0.2);
        }
        assert_eq!(m.phase(), FdiPhase::SlowEstimate);
        for _ in 0..200 {
            m.update(0.35);
        }
        assert_eq!(
            m.phase(),
            FdiPhase::FastEstimate,
            "a new level restarts the estimate"
        );
        for _ in 0..1500 {
            m.update(0.35);
        }
        assert_eq!(m.phase(), FdiPhase::SlowEstimate);
        assert!((m.update(0.35) - 0.35).abs() < 1e-9);
        assert_eq!(
            (m.vanished(), m.reappeared()),
            (0, 0),
            "a stage is not intermittence"
        );
    }

    #[test]
    fn a_loss_that_comes_and_goes_is_followed_and_counted() {
        let mut m = MagnitudeEstimator::new();
        m.start();
        for cycle in 0..3 {
            for _ in 0..1000 {
                m.update(0.3);
            }
            assert!((m.update(0.3) - 0.3).abs() < 0.01, "present, cycle {cycle}");
            for _ in 0..1000 {
                m.update(0.0);
            }
            assert!(m.update(0.0) < 0.01, "gone, cycle {cycle}");
        }
        assert_eq!(m.vanished(), 3);
        assert_eq!(m.reappeared(), 2);
    }
}
