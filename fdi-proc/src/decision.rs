//! Decision and isolation (thesis §4.4.1, Table 4.1): a fault is declared only when both
//! observers agree, consistently, over a persistence window.
//!
//! - Thau channel: each attitude-rate residual above its threshold votes with its sign. A motor
//!   is consistent when every voting axis has the sign of its Table 4.1 row. Roll and pitch alone
//!   already tell the four motors apart; yaw (whose torque is 600× weaker) votes only when it
//!   exceeds, and at least one of roll/pitch must vote.
//! - Health channel: the motor's W is below `1 − δ_w`.
//! - The candidate is the consistent, suspect motor with the lowest W; it must stay the same for
//!   `persist` consecutive ticks.

/// Table 4.1: residual signs (roll, pitch, yaw) for a thrust loss on motors 1–4.
pub const SIGN_TABLE: [[i8; 3]; 4] = [[-1, -1, 1], [1, -1, -1], [1, 1, 1], [-1, 1, -1]];

/// Sign votes of the three rate residuals: −1, 0 (inside the threshold), +1.
pub fn votes(residual: &[f64; 3], delta: &[f64; 3]) -> [i8; 3] {
    core::array::from_fn(|i| {
        if residual[i] > delta[i] {
            1
        } else if residual[i] < -delta[i] {
            -1
        } else {
            0
        }
    })
}

/// Motors whose Table 4.1 row agrees with the votes.
pub fn consistent_motors(v: &[i8; 3]) -> [bool; 4] {
    core::array::from_fn(|m| {
        (v[0] != 0 || v[1] != 0) && (0..3).all(|a| v[a] == 0 || v[a] == SIGN_TABLE[m][a])
    })
}

/// Persistence filter over the joint decision.
#[derive(Debug, Clone, Copy)]
pub struct Isolator {
    persist: u32,
    candidate: Option<usize>,
    count: u32,
}

impl Isolator {
    /// Declare after `persist` consecutive agreeing ticks.
    pub fn new(persist: u32) -> Self {
        Self {
            persist: persist.max(1),
            candidate: None,
            count: 0,
        }
    }

    /// The candidate this tick, if any (exposed for logging).
    pub fn candidate(&self) -> Option<usize> {
        self.candidate
    }

    /// Feed one tick; returns `Some(motor)` (0-based) on the tick the declaration is made.
    /// `excluded` motors (already declared) are not candidates.
    pub fn update(
        &mut self,
        votes: &[i8; 3],
        w: &[f64; 4],
        delta_w: f64,
        excluded: u8,
    ) -> Option<usize> {
        let consistent = consistent_motors(votes);
        let mut best: Option<usize> = None;
        for m in 0..4 {
            if excluded & (1 << m) != 0 || !consistent[m] || w[m] >= 1.0 - delta_w {
                continue;
            }
            if best.is_none_or(|b| w[m] < w[b]) {
                best = Some(m);
            }
        }
        match (best, self.candidate) {
            (Some(b), Some(c)) if b == c => self.count += 1,
            (Some(_), _) => self.count = 1,
            (None, _) => self.count = 0,
        }
        self.candidate = best;
        if self.count == self.persist {
            best
        } else {
            None
        }
    }

    /// True while some motor is a candidate (freezes threshold and trim learning).
    pub fn suspicious(&self) -> bool {
        self.candidate.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sign_patterns_isolate_each_motor() {
        for m in 0..4 {
            let row = SIGN_TABLE[m];
            let c = consistent_motors(&row);
            assert_eq!(c.iter().filter(|x| **x).count(), 1);
            assert!(c[m]);
            // Roll and pitch alone suffice.
            let c = consistent_motors(&[row[0], row[1], 0]);
            assert_eq!(c.iter().filter(|x| **x).count(), 1, "motor {m}");
        }
        assert_eq!(
            consistent_motors(&[0, 0, 1]),
            [false; 4],
            "yaw alone never isolates"
        );
    }

    #[test]
    fn declaration_needs_both_channels_for_the_whole_window() {
        let mut iso = Isolator::new(5);
        let w_bad = [0.8, 1.0, 1.0, 1.0];
        for _ in 0..4 {
            assert_eq!(iso.update(&[-1, -1, 0], &w_bad, 0.05, 0), None);
        }
        // Health disagrees for one tick: the count restarts.
        assert_eq!(iso.update(&[-1, -1, 0], &[1.0; 4], 0.05, 0), None);
        for _ in 0..4 {
            assert_eq!(iso.update(&[-1, -1, 0], &w_bad, 0.05, 0), None);
        }
        assert_eq!(iso.update(&[-1, -1, 0], &w_bad, 0.05, 0), Some(0));
        // Thau alone, or health alone, never declares.
        let mut iso = Isolator::new(3);
        for _ in 0..10 {
            assert_eq!(iso.update(&[0, 0, 0], &w_bad, 0.05, 0), None);
            assert_eq!(iso.update(&[1, 1, 1], &[1.0; 4], 0.05, 0), None);
        }
    }
}
