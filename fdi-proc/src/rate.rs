//! The FDI's sample rate: the vehicle's.
//!
//! Every duration of the FDI was tuned at the thesis's 1 kHz and is written there as a tick
//! count (docs/TUNING.md gives the reasons). [`Rate::ticks`] gives the same duration at the
//! vehicle's rate; at 1 kHz it returns the tuned count itself, so the thesis vehicle's FDI is
//! bit for bit the one tuned.

/// Samples per second the FDI is stepped at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rate {
    hz: f64,
}

impl Rate {
    /// The thesis vehicle's 1 kHz.
    pub const THESIS: Self = Self { hz: 1000.0 };
    /// Slowest rate the FDI accepts, Hz (a motor lag of 20–50 ms must span a few samples).
    pub const MIN_HZ: f64 = 50.0;
    /// Fastest rate the FDI accepts, Hz.
    pub const MAX_HZ: f64 = 10_000.0;

    /// `hz` if the FDI can run at it ([`Rate::MIN_HZ`] to [`Rate::MAX_HZ`]).
    pub fn new(hz: f64) -> Option<Self> {
        (Self::MIN_HZ..=Self::MAX_HZ)
            .contains(&hz)
            .then_some(Self { hz })
    }

    /// [`Rate::new`], or why not, in words for an error message.
    pub fn checked(hz: f64) -> Result<Self, String> {
        Self::new(hz).ok_or_else(|| {
            format!(
                "the FDI runs at {}–{} Hz, not {hz} Hz",
                Self::MIN_HZ,
                Self::MAX_HZ
            )
        })
    }

    /// Samples per second.
    pub fn hz(self) -> f64 {
        self.hz
    }

    /// Sample period, s.
    pub fn h(self) -> f64 {
        1.0 / self.hz
    }

    /// The count of ticks lasting as long as `at_1khz` ticks at 1 kHz (at least 1).
    pub fn ticks(self, at_1khz: u64) -> u64 {
        if self == Self::THESIS {
            at_1khz
        } else {
            ((at_1khz as f64) * self.hz / 1000.0).round().max(1.0) as u64
        }
    }

    /// [`Rate::ticks`] for a `u32` count.
    pub fn ticks_u32(self, at_1khz: u32) -> u32 {
        u32::try_from(self.ticks(u64::from(at_1khz))).unwrap_or(u32::MAX)
    }

    /// [`Rate::ticks`] for a window length.
    pub fn ticks_usize(self, at_1khz: usize) -> usize {
        usize::try_from(self.ticks(at_1khz as u64)).unwrap_or(usize::MAX)
    }

    /// A time constant of `at_1khz` ticks at 1 kHz, in ticks of this rate (at least 1).
    pub fn ticks_f64(self, at_1khz: f64) -> f64 {
        if self == Self::THESIS {
            at_1khz
        } else {
            (at_1khz * self.hz / 1000.0).max(1.0)
        }
    }
}

impl Default for Rate {
    fn default() -> Self {
        Self::THESIS
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_thesis_rate_keeps_every_count_and_others_keep_the_duration() {
        let r = Rate::THESIS;
        assert_eq!((r.ticks(8), r.ticks_f64(50.0), r.h()), (8, 50.0, 1e-3));
        let cf = Rate::new(100.0).unwrap();
        assert_eq!((cf.ticks(200), cf.ticks(8), cf.ticks(3)), (20, 1, 1));
        assert_eq!(cf.ticks_f64(500.0), 50.0);
        assert!(Rate::new(10.0).is_none() && Rate::new(f64::NAN).is_none());
    }
}
