//! A vehicle with motors declared that lands and flies again.
//!
//! Every recorded CrazyPAD flight lands, waits and takes off again, and a vehicle on board may
//! too. Near and on the ground the W say nothing of a rotor (the touchdown's command swings,
//! the motors off, the feet carrying what the rotors do not), so what was found about the
//! declared motors is held from the moment the vehicle comes down low to land, or is disarmed,
//! until it has flown again for as long as the first lift-off waits
//! ([`crate::FdiConfig::liftoff_settle_s`]), its lift-off seen as the first one is (climb speed
//! or height). Without the hold, the declared loss vanished on the ground and came back in the
//! air, and a damaged propeller landed and flown again was called *intermittent*. Nothing new
//! is declared in that time either, as nothing is before the first lift-off has settled.
//! A vehicle with nothing declared that lands starts over as from the ground
//! ([`crate::FdiPhase::Learning`]) and does not need this.

/// How the vehicle moves near the ground.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Motion {
    /// Coming down below the clear altitude faster than a lift-off climbs: landing.
    Landing,
    /// Climbing faster than a lift-off, or above the lift-off height.
    Lifting,
    /// On the ground, still.
    Resting,
}

/// Where a vehicle with motors declared is between a landing and the next settled flight.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Stage {
    /// In flight (or never landed with motors declared): nothing held.
    #[default]
    Flying,
    /// Disarmed with motors declared, or armed and not yet lifted off.
    Landed,
    /// Lifted off again at this tick, settling.
    LiftedAt(u64),
}

/// The hold of a vehicle with motors declared through a landing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Relaunch {
    stage: Stage,
    /// Ticks a lift-off settles for.
    settle_ticks: u64,
}

impl Relaunch {
    /// Flying, for an FDI whose lift-offs settle for `settle_ticks`.
    pub fn new(settle_ticks: u64) -> Self {
        Self {
            stage: Stage::Flying,
            settle_ticks,
        }
    }

    /// One tick: `armed`, motors `declared`, and how the vehicle moves near the ground.
    /// Returns true on the tick the hold ends.
    pub fn update(&mut self, tick: u64, armed: bool, declared: bool, motion: Motion) -> bool {
        let held = self.holds();
        self.stage = match self.stage {
            _ if declared && (!armed || motion == Motion::Landing) => Stage::Landed,
            Stage::Landed if armed && motion == Motion::Lifting => Stage::LiftedAt(tick),
            Stage::LiftedAt(t) if tick >= t + self.settle_ticks => Stage::Flying,
            other => other,
        };
        held && !self.holds()
    }

    /// Where it is.
    pub fn stage(&self) -> Stage {
        self.stage
    }

    /// True while the declared motors' estimates are held.
    pub fn holds(&self) -> bool {
        self.stage != Stage::Flying
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_landing_with_motors_declared_holds_until_the_next_lift_off_has_settled() {
        use Motion::*;
        let mut r = Relaunch::new(100);
        r.update(0, true, true, Lifting);
        assert!(!r.holds(), "flying with a motor declared");
        r.update(1, true, true, Landing);
        assert!(r.holds(), "coming down to land");
        r.update(2, false, true, Resting);
        assert!(r.holds(), "landed and disarmed");
        r.update(3, true, true, Resting);
        assert!(r.holds(), "armed on the ground, spinning up");
        r.update(10, true, true, Lifting);
        assert_eq!(r.stage(), Stage::LiftedAt(10));
        r.update(109, true, true, Lifting);
        assert!(r.holds());
        assert!(r.update(110, true, true, Lifting), "the hold ends");
        assert!(!r.holds(), "settled after the second lift-off");
        assert!(!r.update(111, true, true, Lifting));
    }

    #[test]
    fn nothing_declared_holds_nothing() {
        let mut r = Relaunch::new(100);
        for (tick, armed) in [(0, true), (1, false), (2, true)] {
            r.update(tick, armed, false, Motion::Landing);
            assert!(!r.holds());
        }
    }
}
