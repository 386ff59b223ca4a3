//! Telling a stuck motor from a loss of effectiveness.
//!
//! Both look alike at the declaration: the motor gives less thrust than its command asks. They
//! differ in how the thrust answers the command. Slow changes do not tell them apart: in closed
//! loop the delivered thrust is whatever the vehicle needs, and a growing loss raises the command
//! just as a stuck motor's runaway does. The fast fluctuations do: the attitude loop moves every
//! command by a few percent from tick to tick; a motor that lost a fraction of its effectiveness
//! passes them on scaled by its W, a stuck motor passes on nothing. [`CommandFollow`] regresses
//! the delivered effective ω² `y = (1 − g)·x` on the commanded `x`, both about their running
//! means (τ 50 ms), over 100-tick windows: a slope below [`STUCK_SLOPE`] with enough excitation,
//! [`VOTES`] windows in a row, says stuck.
//!
//! Limits (said in the README too): a motor stuck *above* the speed it is asked for reads as an
//! excess, not a loss, and Table 4.1 then points at its diagonal neighbour; and a vehicle whose
//! commands do not fluctuate (no noise, no disturbance) gives the test nothing to work on.

/// Window length, ticks.
pub const WINDOW: u32 = 100;
/// Time constant of the running means the fluctuations are taken about, ticks.
pub const MEAN_TICKS: f64 = 50.0;
/// Smallest relative fluctuation of the command (RMS over the window) that makes the test
/// meaningful.
pub const MIN_EXCITATION: f64 = 0.003;
/// Slope of delivered against commanded fluctuations below which the motor is stuck; a motor
/// that lost a fraction of its effectiveness shows its W (≥ 0.15 for anything but a total loss).
pub const STUCK_SLOPE: f64 = 0.1;
/// Time constant with which a stuck motor's delivered speed keeps being tracked, ticks.
pub const STUCK_TRACK_TICKS: f64 = 500.0;
/// Consecutive windows that must agree.
pub const VOTES: u32 = 2;

/// Whether one motor's thrust follows its command.
#[derive(Debug, Clone, Copy, Default)]
pub struct CommandFollow {
    mx: f64,
    my: f64,
    primed: u32,
    sxy: f64,
    sxx: f64,
    n: u32,
    votes: u32,
    stuck: bool,
    delivered: f64,
    slope: f64,
}

impl CommandFollow {
    /// Start over (at a declaration).
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// Feed one tick: commanded ω² `x` and delivered effective ω² `y` (RPM²). Returns true once
    /// the motor is judged stuck (latched).
    pub fn update(&mut self, x: f64, y: f64) -> bool {
        if !x.is_finite() || !y.is_finite() {
            return self.stuck;
        }
        if self.stuck {
            // Once stuck, the FDI models the motor at `delivered` (not at its command), and
            // the estimate keeps correcting it slowly towards what the motor gives.
            self.my += (y - self.my) / STUCK_TRACK_TICKS;
            self.delivered = self.my;
            return true;
        }
        if self.primed == 0 {
            (self.mx, self.my) = (x, y);
        }
        let a = 1.0 / MEAN_TICKS;
        self.mx += a * (x - self.mx);
        self.my += a * (y - self.my);
        self.delivered = self.my;
        // Fluctuations only once the means have followed for a while.
        if self.primed < 2 * MEAN_TICKS as u32 {
            self.primed += 1;
            return false;
        }
        let (dx, dy) = (x - self.mx, y - self.my);
        self.sxy += dx * dy;
        self.sxx += dx * dx;
        self.n += 1;
        if self.n < WINDOW {
            return false;
        }
        let rms = (self.sxx / f64::from(self.n)).sqrt();
        self.slope = if self.sxx > 0.0 {
            self.sxy / self.sxx
        } else {
            1.0
        };
        if rms > MIN_EXCITATION * self.mx.abs() {
            if self.slope < STUCK_SLOPE {
                self.votes += 1;
            } else {
                self.votes = 0;
            }
        }
        (self.sxy, self.sxx, self.n) = (0.0, 0.0, 0);
        self.stuck = self.votes >= VOTES;
        self.stuck
    }

    /// Judged stuck.
    pub fn stuck(&self) -> bool {
        self.stuck
    }

    /// Slope of the last complete window.
    pub fn slope(&self) -> f64 {
        self.slope
    }

    /// Delivered effective ω², running mean, RPM².
    pub fn delivered(&self) -> f64 {
        self.delivered
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Command fluctuating ±2 % around `x0`, delivered `w` of it (weak) or constant (stuck).
    fn run(stuck: bool, ticks: u32) -> CommandFollow {
        let (x0, w) = (1.0e8, 0.75);
        let mut c = CommandFollow::default();
        for k in 0..ticks {
            let x = x0 * (1.0 + 0.02 * (f64::from(k) * 0.37).sin());
            let y = if stuck { w * x0 } else { w * x };
            c.update(x, y);
        }
        c
    }

    #[test]
    fn a_stuck_motor_does_not_follow_its_command_and_a_weak_one_does() {
        let stuck = run(true, 2000);
        assert!(stuck.stuck(), "slope {}", stuck.slope());
        assert!((stuck.delivered() - 0.75e8).abs() < 1.0);
        let weak = run(false, 2000);
        assert!(!weak.stuck());
        assert!((weak.slope() - 0.75).abs() < 0.05, "slope {}", weak.slope());
    }

    #[test]
    fn no_verdict_without_excitation() {
        let mut c = CommandFollow::default();
        for _ in 0..5000 {
            c.update(1.0e8, 0.7e8);
        }
        assert!(!c.stuck());
    }
}
