//! What the FDI keeps about each motor it has declared: the magnitude estimate γ̂ the allocation
//! uses (thesis §4.5, [`crate::magnitude`]), and the fault kind — loss of effectiveness, total
//! loss, stuck, intermittent — with the evidence each kind needs (docs/ARCHITECTURE.md §9).

use crate::health::HealthEstimate;
use crate::kind::{Follow, StuckTest};
use crate::magnitude::MagnitudeEstimator;
use crate::rate::Rate;
use shared_types::samples::FdiPhase;
use shared_types::{FaultKind, FaultKinds, MOTORS, MotorSet};

/// Rules that give a declared motor its kind.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KindConfig {
    /// Instantaneous loss that, held for [`KindConfig::fast_total_ticks`] by a declared motor
    /// that delivers at most [`KindConfig::fast_total_delivered`] of what it did when declared,
    /// counts as total before the estimate settles: a dead rotor must be flown differently at
    /// once (docs/TUNING.md, "Total loss").
    pub fast_total_loss: f64,
    /// See [`KindConfig::fast_total_loss`], ticks.
    pub fast_total_ticks: u32,
    /// See [`KindConfig::fast_total_loss`]: a stuck motor's apparent loss grows as large while
    /// its command rises, but it keeps its thrust; a dead rotor's falls to nothing. Judged both
    /// by the thrust channel and by the roll and pitch torques.
    pub fast_total_delivered: f64,
    /// No new declaration for this long after a motor's kind changed, ticks (the allocation
    /// changes its law and the vehicle settles into it).
    pub reclassify_quiet_ticks: u64,
    /// No new declaration for this long after a declared motor's loss changed level, ticks (the
    /// 2 Hz yaw filters of the health observer need about as long to catch up).
    pub level_change_quiet_ticks: u64,
}

impl Default for KindConfig {
    fn default() -> Self {
        Self {
            fast_total_loss: 0.7,
            fast_total_ticks: 3,
            fast_total_delivered: 0.5,
            reclassify_quiet_ticks: 300,
            level_change_quiet_ticks: 500,
        }
    }
}

/// Time constant of each healthy motor's level, ticks (a fault's first milliseconds, while the
/// controller already raises its command, barely move it).
const HEALTHY_LEVEL_TICKS: f64 = 200.0;

/// A dead rotor must also show in the torques: its roll and pitch loss
/// ([`crate::health::HealthObserver::torque_loss`]) at least this share of the fast total-loss
/// level. The thrust channel alone puts any collective shortfall on a declared motor — after a
/// false declaration at lift-off, the ground effect fading under a trim primed in it reads as
/// that motor losing everything, and relaxed hover on two rotors would follow; a stopped rotor
/// takes its torques with it at once.
///
/// Seven tenths, not half: a declared loss of 32–52 % and a payload picked up (+12–20 % in the
/// eight such flights looked at, the trim behind it) made the thrust channel read 0.7 and more
/// while the torques showed about the motor's own loss (0.36 in 2468 #138, a 32 % intermittent
/// motor). At half the fast level (0.35) that was a dead rotor and relaxed hover, in 2–5 of every
/// 200 faulty Monte-Carlo flights per seed with every effect on. A dead rotor's torques show
/// all of it. At the full level (1.0) the classification came later on a real total loss, and
/// one more such flight crashed (docs/TUNING.md, "The diagonal of an intermittent motor").
pub const TOTAL_TORQUE_SHARE: f64 = 0.7;

/// What the health observer makes of the declared motors' losses in one tick.
#[derive(Debug, Clone, Copy, Default)]
pub struct Losses {
    /// For the magnitude: the joint fit that also takes out what all four share.
    pub sized: [f64; 4],
    /// For the kinds: the thrust channel's, which sees a dead rotor within a tick.
    pub instant: [f64; 4],
    /// Each motor's loss by the roll and pitch torques alone.
    pub torque: [f64; 4],
}

/// The declared motors and what is known of each.
#[derive(Debug, Clone)]
pub struct DeclaredMotors {
    cfg: KindConfig,
    mask: MotorSet,
    /// Motor of the most recent declaration (0-based).
    isolated: Option<usize>,
    gamma: [f64; 4],
    kinds: FaultKinds,
    mag: [MagnitudeEstimator; 4],
    follow: [StuckTest; 4],
    /// Each motor's commanded effective ω² while healthy, a slow running mean (RPM²): what it
    /// delivered before a fault, for the total-loss rule.
    healthy_level: [f64; 4],
    /// Consecutive ticks each declared motor met the fast total-loss rule.
    total_ticks: [u32; 4],
    /// Each declared motor's expected effective ω² at its declaration, RPM².
    declared_level: [f64; 4],
    /// No new declaration before this tick (a kind changed).
    quiet_until: u64,
    /// No new declaration before this tick (a declared loss changed level).
    changing_until: u64,
    /// Each motor's magnitude-estimator restarts seen so far.
    restarts: [u32; 4],
    /// [`HEALTHY_LEVEL_TICKS`] at the FDI's rate.
    healthy_level_ticks: f64,
}

impl DeclaredMotors {
    /// Nothing declared, for an FDI stepped at `rate` (`cfg` in ticks of that rate).
    pub fn new(cfg: KindConfig, rate: Rate) -> Self {
        Self {
            cfg,
            mask: MotorSet::EMPTY,
            isolated: None,
            gamma: [0.0; 4],
            kinds: FaultKinds::default(),
            mag: core::array::from_fn(|_| MagnitudeEstimator::at(rate)),
            follow: [StuckTest::at(rate); 4],
            healthy_level: [0.0; 4],
            total_ticks: [0; 4],
            declared_level: [0.0; 4],
            quiet_until: 0,
            changing_until: 0,
            restarts: [0; 4],
            healthy_level_ticks: rate.ticks_f64(HEALTHY_LEVEL_TICKS),
        }
    }

    /// The declared motors.
    pub fn mask(&self) -> MotorSet {
        self.mask
    }

    /// Motor of the most recent declaration (0-based).
    pub fn isolated(&self) -> Option<usize> {
        self.isolated
    }

    /// γ̂ per motor (0 for motors not declared).
    pub fn gamma(&self) -> &[f64; 4] {
        &self.gamma
    }

    /// The losses the observers' model does not already take out, per motor: γ̂ of the motors
    /// declared as a loss (plain or intermittent); 0 for the others, a stuck or dead motor
    /// included (it is modelled at its own speed, [`Self::modelled`]).
    pub fn known_losses(&self) -> [f64; 4] {
        core::array::from_fn(|m| match self.kinds.get(m) {
            FaultKind::Loss | FaultKind::Intermittent if self.mask.contains(m) => self.gamma[m],
            _ => 0.0,
        })
    }

    /// The kinds, packed as on the wire.
    pub fn kinds(&self) -> FaultKinds {
        self.kinds
    }

    /// Declare motor `m` (0-based).
    pub fn declare(&mut self, m: usize) {
        let level = self.healthy_level[m];
        self.mask.insert(m);
        self.isolated = Some(m);
        self.mag[m].start();
        self.restarts[m] = self.mag[m].restarts();
        self.follow[m].reset();
        self.total_ticks[m] = 0;
        self.declared_level[m] = level;
    }

    /// Go on after a landing, as a new flight: each declared motor's kind test starts its
    /// windows over ([`StuckTest::resume`]), and a loss is estimated afresh, as at its
    /// declaration (the last flight's end, the touchdown, is no level to go on from); the
    /// declarations and their kinds stay.
    pub fn resume(&mut self) {
        for m in self.mask.iter() {
            self.follow[m].resume();
            if matches!(self.kinds.get(m), FaultKind::Loss | FaultKind::Intermittent) {
                self.mag[m].start();
            }
        }
    }

    /// Declare motor `m` stuck at once: it gives more than it is asked (an excess), which only
    /// a motor that does not follow its command does.
    pub fn declare_stuck(&mut self, m: usize) {
        self.declare(m);
        self.kinds.set(m, FaultKind::Stuck);
    }

    /// The first declared motor of kind `k` (0-based).
    fn first_of(&self, k: FaultKind) -> Option<usize> {
        self.kinds.motors_of(k, self.mask).first()
    }

    /// The diagonals of the motors declared intermittent, undeclared themselves
    /// ([`crate::decision::IsolationInputs::yaw_needed`]).
    pub fn intermittent_diagonals(&self) -> MotorSet {
        self.diagonals_of(|k| k == FaultKind::Intermittent)
    }

    /// The diagonals of the motors declared as a loss, plain or intermittent, undeclared
    /// themselves ([`crate::decision::IsolationInputs::excess_yaw_needed`]).
    pub fn loss_diagonals(&self) -> MotorSet {
        self.diagonals_of(|k| matches!(k, FaultKind::Loss | FaultKind::Intermittent))
    }

    /// The undeclared diagonals of the declared motors whose kind passes `kind`.
    fn diagonals_of(&self, kind: impl Fn(FaultKind) -> bool) -> MotorSet {
        self.mask
            .iter()
            .filter(|&m| kind(self.kinds.get(m)))
            .map(crate::decision::diagonal)
            .filter(|&d| !self.mask.contains(d))
            .fold(MotorSet::EMPTY, MotorSet::with)
    }

    /// The first motor classified stuck.
    pub fn stuck(&self) -> Option<usize> {
        self.first_of(FaultKind::Stuck)
    }

    /// The motor the observers hold at a speed of its own — the first stuck, else the first
    /// dead — whose W the isolation takes as 1 while it fits the other three.
    pub fn held(&self) -> Option<usize> {
        self.stuck().or_else(|| self.dead())
    }

    /// The first motor classified as a total loss.
    pub fn dead(&self) -> Option<usize> {
        self.first_of(FaultKind::Total)
    }

    /// The speeds the observers should assume: a stuck motor turns at its own speed, not its
    /// command's (its level in the model's units: the trim scales it as it scales the others,
    /// so a scale all four share — a payload, the model's k_t — moves them together); a dead
    /// rotor gives nothing.
    pub fn modelled(&self, mut omega_sq: [f64; 4]) -> [f64; 4] {
        if let Some(j) = self.stuck() {
            omega_sq[j] = self.follow[j].delivered();
        } else if let Some(j) = self.dead() {
            omega_sq[j] = 0.0;
        }
        omega_sq
    }

    /// Effective speed of the first motor classified stuck under thrust trim `trim`, RPM (0 if
    /// none).
    pub fn stuck_rpm(&self, trim: f64) -> f64 {
        self.stuck()
            .map_or(0.0, |m| (trim * self.follow[m].delivered()).max(0.0).sqrt())
    }

    /// The declared motor when exactly one is declared.
    pub fn alone(&self) -> Option<usize> {
        (self.mask.len() == 1).then(|| self.mask.first()).flatten()
    }

    /// True before `quiet_until` (a kind changed a moment ago).
    pub fn reclassifying(&self, tick: u64) -> bool {
        tick < self.quiet_until
    }

    /// True for a while after a declared motor's loss changed level.
    pub fn changing(&self, tick: u64) -> bool {
        tick < self.changing_until
    }

    /// A declared motor now gives more than its estimate says (its loss shrank or went away, and
    /// the allocation over-compensates), by more than `delta_w`.
    pub fn any_over_compensated(&self, w_new: &[f64; 4], delta_w: f64) -> bool {
        self.mask.iter().any(|j| w_new[j] > 1.0 + delta_w)
    }

    /// A declared motor's estimate is still catching up with a change.
    pub fn any_unsettled(&self) -> bool {
        self.mask.iter().any(|j| self.mag[j].unsettled())
    }

    /// Follow every declared motor one tick with this tick's [`Losses`], the observer's
    /// estimate and the trim.
    pub fn track(&mut self, tick: u64, losses: &Losses, est: &HealthEstimate, trim: f64) {
        let Losses {
            sized,
            instant,
            torque,
        } = losses;
        for m in self.mask.complement().iter() {
            let level = &mut self.healthy_level[m];
            let commanded = trim * est.omega_sq_cmd[m];
            *level = if *level > 0.0 {
                *level + (commanded - *level) / self.healthy_level_ticks
            } else {
                commanded
            };
        }
        for m in self.mask.iter() {
            self.gamma[m] = self.mag[m].update(sized[m]);
            let g = instant[m];
            if self.mag[m].restarts() != self.restarts[m] {
                self.restarts[m] = self.mag[m].restarts();
                self.changing_until = tick + self.cfg.level_change_quiet_ticks;
            }
            // What the motor gave, from the measurements (relative to how it is modelled), and
            // what its command asked of it.
            let modelled = trim * est.omega_sq_exp[m];
            let delivered = (1.0 - g) * modelled;
            let commanded = trim * est.omega_sq_cmd[m];
            // The same "delivers at most half" by the roll and pitch torques: the thrust
            // channel's `g` puts a payload picked up on this motor whole, and a ~50 % loss
            // then reads as dead while its torques still show it giving what it did when
            // declared (docs/TUNING.md, "A payload is not a dead rotor").
            let delivered_by_torques = (1.0 - torque[m]) * modelled;
            let at_most = self.cfg.fast_total_delivered * self.declared_level[m];
            self.total_ticks[m] = if g >= self.cfg.fast_total_loss
                && delivered <= at_most
                && delivered_by_torques <= at_most
                && torque[m] >= TOTAL_TORQUE_SHARE * self.cfg.fast_total_loss
            {
                self.total_ticks[m].saturating_add(1)
            } else {
                0
            };
            self.follow[m].update(commanded, delivered);
            // What the motor is modelled at once stuck, in the model's units (the trim scales
            // it with the others): its own loss from the joint fit, beyond the scale all four
            // share, which the trim takes (`sized`), not the thrust channel's `delivered`. That
            // one puts every collective error on this one motor four times over — a battery
            // sagging, a throttle map's shape, a payload — and a stuck motor modelled a few per
            // cent off turns the vehicle the way its diagonal's loss does (docs/TUNING.md, "A
            // stuck motor is modelled from the joint fit, and held out of the median").
            self.follow[m].track_delivered((1.0 - sized[m]) * est.omega_sq_exp[m]);
            let k = self.classify(m);
            if k != self.kinds.get(m) {
                self.quiet_until = tick + self.cfg.reclassify_quiet_ticks;
                if k == FaultKind::Loss {
                    // Revised: the γ̂ held while it was modelled stuck means nothing.
                    self.mag[m].start();
                    self.total_ticks[m] = 0;
                }
            }
            self.kinds.set(m, k);
            if k == FaultKind::Total {
                // A dead rotor's loss is all of it; once it is modelled as giving nothing, the
                // observer cannot see it any more.
                self.gamma[m] = 1.0;
            }
        }
    }

    /// Kind of declared motor `m`, each from positive evidence: *stuck* once the sequential
    /// test says its thrust does not follow its command ([`crate::kind`]), and back to *loss*
    /// once it says it does; *total* only by the fast rule ([`KindConfig::fast_total_loss`]),
    /// and for good (the controller flies two rotors from then on); *intermittent* once the loss
    /// went away and came back (a stuck motor's apparent loss also changes with its command, so
    /// stuck wins over it).
    fn classify(&self, m: usize) -> FaultKind {
        let now = self.kinds.get(m);
        let test = self.follow[m].verdict();
        let total = self.total_ticks[m] >= self.cfg.fast_total_ticks;
        match now {
            FaultKind::Total => FaultKind::Total,
            FaultKind::Stuck if test == Follow::Follows => FaultKind::Loss,
            FaultKind::Stuck => FaultKind::Stuck,
            _ if test == Follow::Stuck => FaultKind::Stuck,
            _ if total => FaultKind::Total,
            _ if now == FaultKind::Intermittent || self.mag[m].reappeared() > 0 => {
                FaultKind::Intermittent
            }
            _ => FaultKind::Loss,
        }
    }

    /// The stuck test of declared motor `m` (for logging and studies).
    pub fn stuck_test(&self, m: usize) -> &StuckTest {
        &self.follow[m]
    }

    /// The FDI phase the declarations put it in: the estimation phase of the most recent one.
    pub fn phase(&self) -> FdiPhase {
        self.isolated
            .map_or(FdiPhase::Monitoring, |j| self.mag[j].phase())
    }

    /// Number of motors declared.
    pub fn count(&self) -> usize {
        self.mask.len()
    }
}

const _: () = assert!(MOTORS == 4);

#[cfg(test)]
mod tests {
    use super::*;

    /// Hover: every motor asked and modelled at the same ω².
    fn hover() -> HealthEstimate {
        HealthEstimate {
            omega_sq_exp: [2.2e7; 4],
            omega_sq_cmd: [2.2e7; 4],
            ..HealthEstimate::default()
        }
    }

    /// Motor 1 declared after a healthy while, then `ticks` ticks of `losses`; its kind.
    fn kind_after(losses: &Losses, ticks: u64) -> FaultKind {
        let mut d = DeclaredMotors::new(KindConfig::default(), Rate::THESIS);
        let est = hover();
        for t in 0..2000 {
            d.track(t, &Losses::default(), &est, 1.0);
        }
        d.declare(0);
        // What a dead rotor delivers: nothing of what the model still expects of it.
        let est = HealthEstimate {
            omega_sq_exp: [2.2e7 * (1.0 - losses.instant[0]), 2.2e7, 2.2e7, 2.2e7],
            ..est
        };
        for t in 2000..2000 + ticks {
            d.track(t, losses, &est, 1.0);
        }
        d.kinds().get(0)
    }

    #[test]
    fn a_rotor_is_dead_only_when_the_torques_say_so_too() {
        let dead = Losses {
            sized: [1.0, 0.0, 0.0, 0.0],
            instant: [1.0, 0.0, 0.0, 0.0],
            torque: [1.0, 0.0, 0.0, 0.0],
        };
        assert_eq!(kind_after(&dead, 5), FaultKind::Total);
        // The same collective shortfall with balanced torques (the ground effect fading under a
        // trim primed in it, after a false declaration at lift-off): not a dead rotor.
        let collective = Losses {
            torque: [0.1, 0.0, 0.0, 0.0],
            ..dead
        };
        assert_eq!(kind_after(&collective, 5), FaultKind::Loss);
    }
}
