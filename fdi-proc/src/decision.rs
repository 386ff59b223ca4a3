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
//! - Slow path (beyond the thesis, for losses smaller than the health threshold): a one-sided
//!   CUSUM of each motor's loss `1 − W` while the Thau votes point at that motor,
//!   `c ← max(0, c + (1 − W) − κ)`, and `c ← max(0, c − κ)` on ticks they do not. A persistent
//!   loss above κ, seen by both observers, adds up until `c ≥ h` and declares; noise around
//!   W = 1, or votes that come and go, keep `c` near 0 (Page's test; κ half the smallest loss
//!   to be found).

use shared_types::MotorSet;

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

/// The motor across the vehicle from `m` (0-based): the one whose Table 4.1 roll and pitch signs
/// are both opposite to `m`'s. On an X quadrotor it spins the same way, so its yaw sign is
/// `m`'s: a loss of `m` turns roll and pitch as an excess of its diagonal does, and only yaw
/// (and thrust) tells the two apart.
pub fn diagonal(m: usize) -> usize {
    (0..4)
        .find(|&j| (0..2).all(|a| SIGN_TABLE[j][a] == -SIGN_TABLE[m][a]))
        .unwrap_or(m)
}

/// How long learning stays frozen after the Thau votes last pointed at one motor for the
/// persistence window, ticks (their votes come and go with a small loss; the slow path needs
/// ~0.2–0.4 s to add a 4–5 % loss up).
pub const POINTED_HOLD_TICKS: u32 = 500;

/// A motor's excess must persist this many persistence windows (an excess is rarer than a loss
/// and the transient of a loss elsewhere can mimic one for a few ticks).
pub const EXCESS_PERSIST_FACTOR: u32 = 2;

/// A loss candidate's thrust deficit must be at least this share of the loss its W shows. A weak
/// motor takes its thrust with it (deficit ≈ loss); a centre-of-mass offset, or anything else
/// that only turns the vehicle, makes the same roll and pitch pattern with no deficit at all.
pub const THRUST_SHARE: f64 = 0.5;

/// A loss candidate's roll and pitch torque deficit, as a loss of that motor, must be at least
/// this share of the loss its W shows. A weak motor takes its torques with it (torque loss ≈
/// loss, from its onset: the roll and pitch channels are not low-passed like yaw); a heavier
/// vehicle or a sagging battery weakens all four alike and makes the thrust deficit with no
/// torque at all, and its W all fall together.
pub const TORQUE_SHARE: f64 = 0.5;

/// How far the yaw rate residual must lean towards a motor, in units of its threshold, for a
/// loss to count as showing its reaction torque ([`IsolationInputs::shows_yaw`]). A tenth: a
/// 10 % loss from t = 0 drives the residual to only about a third of its threshold in the first
/// second, and at 0.3 it was declared up to 4.2 s after the lift-off; the false alarms it lets
/// through against 0.3 are few (19.8 against 17.6 per flight hour, master seed 5252).
pub const YAW_RATE_SHARE: f64 = 0.1;

/// Time constant of the sustained yaw rate residual ([`IsolationInputs::yaw_rate_sustained`]),
/// s. The turbulence and the lift-off swing the residual by ±0.4 of its threshold from one
/// 10 ms to the next (traced in nominal flights with every plant effect). Of the five nominal
/// flights it was chosen on, two still declared at 0.03 s and one at 0.05 s, none at 0.1 s
/// (docs/TUNING.md, "A yaw lean must last").
pub const YAW_SUSTAIN_TAU_S: f64 = 0.1;

/// How long after the lift-off the W's yaw part may still hold the spin-up, s: the 2 Hz yaw
/// filter's memory, within which the sustained yaw rate residual must show a loss's reaction
/// torque as well ([`IsolationInputs::spin_up_in_yaw`]). Half a second: more than six time
/// constants of a 2 Hz filter (0.08 s), and every false declaration it caught came 0.06–0.24 s
/// after the lift-off. For the rest of the flight the yaw rate residual is not held to it: in steady
/// flight the controller's yaw integral cancels a loss's reaction torque, and a 10 % loss from
/// before the lift-off held the sustained residual at 0.05 of its threshold for 9 s while its W
/// showed it plainly (docs/TUNING.md, "A yaw lean must last").
pub const SPIN_UP_MEMORY_S: f64 = 0.5;

/// How long after a loss is declared its diagonal stands on trial, ticks at 1 kHz
/// ([`IsolationInputs::on_trial`]). The recovery from a large step lasts 0.1–0.2 s; the false
/// declarations it left on the diagonal came 96–135 ms after the first (four of 2,400 faulty
/// flights with every plant effect over nine seeds, and flight 7 of issue 18's short test;
/// docs/TUNING.md, "The diagonal through the recovery"). Half a second covers them with margin,
/// and a real small loss of the diagonal inside it is only held back until it ends, or until
/// its yaw shows.
pub const RECOVERY_TICKS: u64 = 500;

/// On trial, a loss of the diagonal whose yaw does not show must stand this many health
/// thresholds δ_w below 1 on every tick of its run ([`IsolationInputs::clear_of_recovery`]).
/// The false losses the recovery left stood 1.1–1.7 δ_w deep (flight 7 of the short test: W
/// 0.917–0.946 at δ_w 0.05; Monte-Carlo 5858 #94: 0.895–0.917 at 0.078). A real second loss of
/// 30 % 80 ms after the first (`scenarios/beyond/two-diagonal-m1m3-disturbed`) stands five deep
/// within 10 ms of its onset and is declared in 13 ms, as before. At three thresholds it was
/// not deep enough before the first motor's W passed 1 + δ_w, its votes were excused as an
/// over-compensation, and it was declared after 546 ms.
pub const RECOVERY_CLEAR_DEPTH: f64 = 2.0;

/// The share of its loss by which a weak motor's W stands below the other three before the
/// 2 Hz yaw channel shows its reaction torque (all of it after): a loss of γ moves each of the
/// four parts of the W by γ/4, and without the yaw part the others' median sits γ/4 low and the
/// motor 3γ/4 (`IsolationInputs::stands_out`).
pub const BEFORE_YAW_SHARE: f64 = 0.5;

/// A loss is clear when its W stands, on average over the candidate's run of ticks, at least
/// this many health thresholds δ_w below 1; a marginal one must hold [`MARGINAL_HOLD_TICKS`]
/// (docs/TUNING.md, "A marginal loss must last").
pub const CLEAR_LOSS_RATIO: f64 = 1.5;

/// How long a marginal loss (one not clear by [`CLEAR_LOSS_RATIO`]) must hold before it is
/// declared, ticks at 1 kHz: three 8 ms persistence windows, longer than the 10–20 ms a
/// turbulent eddy's torque lasts on a rotor-sized vehicle. A persistence window already longer
/// (a 100 Hz log's 0.3 s) is not lengthened.
pub const MARGINAL_HOLD_TICKS: u32 = 24;

/// What the isolation looks at in one tick.
#[derive(Debug, Clone, Copy)]
pub struct IsolationInputs {
    /// Sign votes of the rate residuals.
    pub votes: [i8; 3],
    /// Each motor's effectiveness relative to what is known (W_new).
    pub w: [f64; 4],
    /// Each motor's loss as the thrust channel alone sees it (the collective deficit put on that
    /// motor): positive when the vehicle lifts less than the commands say.
    pub thrust_loss: [f64; 4],
    /// Each motor's loss as the roll and pitch torques alone see it (the torque deficit beyond
    /// what is known, projected on what that motor's loss takes): positive when the vehicle
    /// turns the way a loss of the motor turns it.
    pub torque_loss: [f64; 4],
    /// Health threshold δ_w.
    pub delta_w: f64,
    /// Motors already declared.
    pub excluded: MotorSet,
    /// A motor modelled stuck or dead, whose `w` is 1 by construction: the others' `w` come
    /// from a fit of the three over thrust, roll and pitch, and a loss must then stand below
    /// both other free motors.
    pub held: Option<usize>,
    /// A loss must show its reaction torque about yaw ([`IsolationInputs::shows_yaw`]):
    /// set while the centre-of-mass offset is not yet known, which makes the same roll and
    /// pitch pattern as a weak motor.
    pub yaw_required: bool,
    /// The Thau observer's yaw rate residual in units of its threshold (r_z/δ_z): with
    /// `yaw_required`, a loss on `m` must also lean this residual its way
    /// ([`IsolationInputs::shows_yaw`]).
    pub yaw_rate: f64,
    /// The same residual low-passed over [`YAW_SUSTAIN_TAU_S`]: with `yaw_required` it must
    /// lean `m`'s way too ([`IsolationInputs::shows_yaw`]).
    pub yaw_rate_sustained: f64,
    /// Within [`SPIN_UP_MEMORY_S`] of the lift-off: with `yaw_required`, the sustained yaw rate
    /// residual must lean `m`'s way as well as this tick's.
    pub spin_up_in_yaw: bool,
    /// Motors whose loss or excess must lean the yaw rate residual its way whatever
    /// `yaw_required` says: the diagonal of a motor declared intermittent. That motor's
    /// estimate follows it on and off with a lag, and what the lag leaves — the motor off while
    /// modelled on, or on while modelled off — turns roll and pitch as the diagonal's excess or
    /// loss does. A payload dropped or picked up in the same second gives the thrust the sign
    /// either needs. Yaw, which the two diagonal rotors share in sign, leans the other way
    /// (docs/TUNING.md, "The diagonal of an intermittent motor").
    pub yaw_needed: MotorSet,
    /// Motors whose excess (not loss) must lean the yaw rate residual its way: the diagonal of
    /// any motor declared as a loss. While that loss grows (a ramp, a stage, the first tenths
    /// of a second of a step) its estimate lags it, and the part left turns roll and pitch as
    /// the diagonal's excess does; a real stuck-high diagonal turns yaw its own way and is only
    /// delayed until it does. A loss of the diagonal is not held to it: two losses 80 ms apart
    /// on a diagonal pair (`scenarios/beyond`) were found 0.5 s late when it was; through the
    /// recovery only a shallow one is ([`Self::on_trial`]).
    pub excess_yaw_needed: MotorSet,
    /// The diagonal of a motor declared as a loss within [`RECOVERY_TICKS`], undeclared
    /// itself ([`Recovery`]): its loss must show its yaw or stand deep
    /// ([`IsolationInputs::clear_of_recovery`]).
    pub on_trial: MotorSet,
    /// An excess may be declared (not in the first second of monitoring: the lift-off
    /// transient of a weak motor makes its diagonal look like one, with the trim still
    /// converging).
    pub excess_allowed: bool,
}

impl IsolationInputs {
    /// A loss on `m`: its Table 4.1 row agrees with the votes, its W is below the threshold, and
    /// the thrust falls short (an excess elsewhere — a motor stuck high — makes the same roll and
    /// pitch pattern and can smear a low W onto `m` through the slow yaw channel, but it lifts
    /// more, not less).
    fn loss_candidate(&self, m: usize, consistent: &[bool; 4]) -> bool {
        !self.excluded.contains(m)
            && consistent[m]
            && self.w[m] < 1.0 - self.delta_w
            && self.deficits_show(m)
            && self.shows_yaw(m)
            && self.leans_yaw(m, false)
            && self.clear_of_recovery(m)
    }

    /// True unless `m` is in `yaw_needed` (or, for an `excess`, in `excess_yaw_needed`) and the
    /// yaw rate residual does not lean at least [`YAW_RATE_SHARE`] of its threshold the way a
    /// loss of `m` turns the vehicle (the other way for an `excess`).
    fn leans_yaw(&self, m: usize, excess: bool) -> bool {
        let needed = self.yaw_needed.contains(m) || (excess && self.excess_yaw_needed.contains(m));
        !needed || leans_toward(m, self.yaw_rate, excess)
    }

    /// True unless `m` is on trial ([`Self::on_trial`]) and its loss neither leans the yaw
    /// rate residual its way ([`leans_toward`]) nor stands [`RECOVERY_CLEAR_DEPTH`]
    /// thresholds deep.
    ///
    /// Why: through the recovery from a large step, the declared motor's model errs — the
    /// manoeuvre's angular accelerations meet the inertia error, the motor lag's mismatch and
    /// the gyro noise — and what it gets wrong lies along its own Table 4.1 column, whose roll
    /// and pitch are its diagonal's negated: its estimate a little too deep turns the vehicle
    /// as a loss of the diagonal does. Yaw, which the two share in sign, leans the other way
    /// then (the declared motor giving more than modelled turns yaw as the diagonal's excess).
    /// In flight 7 of the short faulty test (a 52 % step on motor 3), motor 1's torques showed
    /// a 6–8 % loss for 40 ms, 110 ms after the declaration, the yaw residual leaning 0 to
    /// −0.1 of its threshold; with the inertia error, the lag mismatch or the gyro noise taken
    /// out of that flight, nothing was declared (docs/TUNING.md, "The diagonal through the
    /// recovery").
    fn clear_of_recovery(&self, m: usize) -> bool {
        !self.on_trial.contains(m)
            || leans_toward(m, self.yaw_rate, false)
            || self.depth(m, false) >= RECOVERY_CLEAR_DEPTH
    }

    /// Both the thrust and the roll and pitch torques fall short by at least their share
    /// ([`THRUST_SHARE`], [`TORQUE_SHARE`]) of the loss `m`'s W shows (an offset load turns the
    /// vehicle without a thrust deficit, a heavier one lacks thrust without turning), and the
    /// loss is `m`'s own ([`Self::stands_out`]).
    fn deficits_show(&self, m: usize) -> bool {
        let loss = (1.0 - self.w[m]).max(self.delta_w);
        self.thrust_loss[m] > THRUST_SHARE * loss
            && self.torque_loss[m] > TORQUE_SHARE * loss
            && self.stands_out(m)
    }

    /// `m`'s W stands below the other three W's median by δ_w, or by half of it with the roll
    /// and pitch torques alone showing δ_w. A weak motor stands below the others by all of its
    /// loss once the 2 Hz yaw channel shows its reaction torque and by half of it before, and
    /// its torques show all of it at once (they are not low-passed like yaw).
    ///
    /// Why: a trim that lags a common change (the ground effect fading over the climb, a
    /// collective swing in turbulence, a payload) moves all four W together, and a gust's
    /// residual then points at whichever is lowest. In nominal flights with every plant effect,
    /// 15 of 19 false declarations traced outside the lift-off found the four W 1.2–4.1 % low
    /// together, the declared one 2.3–5.2 % below the others (median 3.7 %) and its torques
    /// showing 4.0 % median (docs/TUNING.md, "A loss is the motor's own"). Either test alone removed as many in
    /// simulation; the median alone delayed 5–10 % steps from 29 to 64 ms, and the torques
    /// alone lost three of CrazyPAD E8's cut propellers (42–45 mm), whose torques the model
    /// of a Crazyflie sees short.
    ///
    /// With a motor held (stuck or dead), `m` must stand below each of the other two free
    /// motors instead: the fit of three motors has no column for what all four share, so a
    /// payload picked up (a thrust deficit that turns nothing) comes out as an equal loss of
    /// the two neighbours of the held motor, each standing below the held motor's 1 and the
    /// diagonal's ≈ 1 by half the deficit — the median of the others then names either
    /// neighbour. A loss of one free motor stands below both others by all of itself.
    fn stands_out(&self, m: usize) -> bool {
        let below = self.below(m);
        below > self.delta_w
            || (below > BEFORE_YAW_SHARE * self.delta_w && self.torque_loss[m] > self.delta_w)
    }

    /// How far `m`'s W stands below the others: their median, or with a motor held the lowest
    /// of the other two free motors ([`Self::stands_out`]).
    fn below(&self, m: usize) -> f64 {
        match self.held {
            Some(j) => below_free(&self.w, m, j),
            None => below_others(&self.w, m),
        }
    }

    /// What `m`'s W lacks that the others do not: the smaller of its loss against the trim and
    /// how far it stands below the others ([`Self::below`]).
    fn own_loss(&self, m: usize) -> f64 {
        (1.0 - self.w[m]).min(self.below(m))
    }

    /// True unless `yaw_required` and motor `m`'s reaction torque about yaw is missing: both the
    /// yaw part of the four W ([`crate::com::ComEstimate::yaw_shows`]) and the Thau observer's
    /// yaw rate residual (at least [`YAW_RATE_SHARE`] of its threshold, with `m`'s sign of Table
    /// 4.1; this tick, and within [`SPIN_UP_MEMORY_S`] of the lift-off sustained over
    /// [`YAW_SUSTAIN_TAU_S`] too) must show it.
    ///
    /// Why both: the W's yaw part comes through the 2 Hz yaw filter, which in the first 0.1–0.2
    /// s in the air still holds the spin-up and the lift-off. In nominal flights with every
    /// plant effect it read 0.02–0.03 there (a 10 % loss's size), with the sign of the motor
    /// the false declaration then named, while the rate residual, which integrates the same
    /// torque without that memory, sat within a few thousandths of a rad/s of zero (measured
    /// in docs/TUNING.md, "The yaw channel's memory of the spin-up").
    ///
    /// Why the rate residual sustained as well as this tick near the lift-off: turbulence swings
    /// it past a tenth of its threshold either way within a few milliseconds, and with the
    /// offset still unlearned and the W's yaw part holding the spin-up, the ticks it happened to
    /// lean the weak-looking motor's way were enough. All five nominal flights with a false
    /// declaration in 60 flight hours of `montecarlo --nominal --effects` (six master seeds)
    /// were declared so, 0.06–0.24 s after the lift-off, the residual leaning that way on the
    /// declaring tick and its 0.1 s mean not. Sustained alone, it kept a declared motor's lean
    /// for its diagonal after the declaration, and declared the diagonal; held to it for the
    /// whole flight, a 10 % loss from the ground was not declared for 9 s ([`SPIN_UP_MEMORY_S`];
    /// docs/TUNING.md, "A yaw lean must last").
    pub fn shows_yaw(&self, m: usize) -> bool {
        if !self.yaw_required {
            return true;
        }
        crate::com::ComEstimate::yaw_shows(&self.w, m)
            && leans_toward(m, self.yaw_rate, false)
            && (!self.spin_up_in_yaw || leans_toward(m, self.yaw_rate_sustained, false))
    }

    /// How far `m`'s W stands from 1 in health thresholds, the way `excess` points: below for
    /// a loss, above for an excess.
    fn depth(&self, m: usize, excess: bool) -> f64 {
        let off = if excess {
            self.w[m] - 1.0
        } else {
            1.0 - self.w[m]
        };
        off / self.delta_w.max(f64::EPSILON)
    }

    /// An excess on `m` (a motor giving more than it is asked: stuck above its command): the
    /// votes agree with its row negated, its W is above 1 + δ_w and above the others' median by
    /// δ_w (a collective swing in turbulence lifts all four; before the yaw channel shows it, a
    /// stuck motor stands above them by half its excess, after by all of it: an excess under
    /// 10 % waits ~0.15 s for the yaw channel), the thrust is too high by at least
    /// [`THRUST_SHARE`] of the excess and the roll and pitch torques turn the vehicle the way
    /// `m`'s excess does, by at least [`TORQUE_SHARE`] of it (a lighter vehicle, a payload
    /// dropped, lifts more with all four W high together and turns nothing; an offset load, or
    /// a declared intermittent motor's estimate behind a payload step, turns the vehicle with
    /// next to no extra lift: docs/TUNING.md, "An excess lifts by half of itself").
    fn excess_candidate(&self, m: usize, opposed: &[bool; 4]) -> bool {
        let excess = (self.w[m] - 1.0).max(self.delta_w);
        self.excess_allowed
            && !self.excluded.contains(m)
            && opposed[m]
            && self.w[m] > 1.0 + self.delta_w
            && self.w[m] > median_of_others(&self.w, m) + self.delta_w
            && self.thrust_loss[m] < -THRUST_SHARE * excess
            && self.torque_loss[m] < -TORQUE_SHARE * excess
            && self.leans_yaw(m, true)
    }
}

/// The last loss declared, whose diagonal stands on trial for [`RECOVERY_TICKS`]
/// ([`IsolationInputs::on_trial`]).
#[derive(Debug, Clone, Copy, Default)]
pub struct Recovery {
    diagonal: Option<usize>,
    until: u64,
}

impl Recovery {
    /// A loss of motor `m` was declared at `tick`; its diagonal stands on trial for `ticks`.
    pub fn start(&mut self, m: usize, tick: u64, ticks: u64) {
        self.diagonal = Some(diagonal(m));
        self.until = tick.saturating_add(ticks);
    }

    /// The motor on trial at `tick`, if its trial lasts and it is not `declared` itself.
    pub fn on_trial(&self, tick: u64, declared: MotorSet) -> MotorSet {
        match self.diagonal {
            Some(d) if tick < self.until && !declared.contains(d) => MotorSet::EMPTY.with(d),
            _ => MotorSet::EMPTY,
        }
    }
}

/// A yaw rate residual of `share` of its threshold leans at least [`YAW_RATE_SHARE`] the way a
/// loss of `m` turns the vehicle (the other way for an `excess`).
fn leans_toward(m: usize, share: f64, excess: bool) -> bool {
    let sign = if excess { -1.0 } else { 1.0 };
    sign * f64::from(SIGN_TABLE[m][2]) * share >= YAW_RATE_SHARE
}

/// How far `m`'s W stands below the other three W's median (negative above it).
fn below_others(w: &[f64; 4], m: usize) -> f64 {
    median_of_others(w, m) - w[m]
}

/// How far `m`'s W stands below the lowest of the W other than `m`'s and the held motor
/// `held`'s.
fn below_free(w: &[f64; 4], m: usize, held: usize) -> f64 {
    (0..4)
        .filter(|&j| j != m && j != held)
        .map(|j| w[j])
        .fold(f64::INFINITY, f64::min)
        - w[m]
}

/// The median of the three W other than `m`'s.
fn median_of_others(w: &[f64; 4], m: usize) -> f64 {
    let mut o = [0.0; 3];
    for (slot, j) in o.iter_mut().zip((0..4).filter(|&j| j != m)) {
        *slot = w[j];
    }
    o.sort_by(f64::total_cmp);
    o[1]
}

/// The run of consecutive ticks one candidate has held, and how deep its W stood on them.
///
/// Why depth counts: in nominal flights with every plant effect, every false declaration left
/// (19 flights of 2,000 over five master seeds, session 19) had the declared W at 0.926–0.949,
/// a few thousandths under `1 − δ_w`, for just the persistence window: a gust or a turbulent
/// eddy's torque on the rate residuals meeting a W dipped by the same eddy. A real loss of
/// 10 % stands its W at 1.5–1.7 δ_w by the end of the window and deepens on (docs/TUNING.md,
/// "A marginal loss must last"). So a run whose W averaged
/// [`CLEAR_LOSS_RATIO`] δ_w or more is declared after the window; a shallower one must hold
/// [`MARGINAL_HOLD_TICKS`] (24 ms against the 8 ms window). An excess is judged the same way
/// by how far its W stands above 1: after its own window (twice the loss's) if clear, after the
/// marginal hold if not.
#[derive(Debug, Clone, Copy, Default)]
struct Evidence {
    ticks: u32,
    depth_sum: f64,
}

impl Evidence {
    /// A run's first tick, its W `depth` thresholds from 1.
    fn first(depth: f64) -> Self {
        Self {
            ticks: 1,
            depth_sum: depth,
        }
    }

    /// The run held one more tick.
    fn and(self, depth: f64) -> Self {
        Self {
            ticks: self.ticks.saturating_add(1),
            depth_sum: self.depth_sum + depth,
        }
    }

    /// The run is long enough to declare on: `window` ticks if it was clear, else
    /// `marginal` ticks.
    fn enough(&self, window: u32, marginal: u32) -> bool {
        let clear = self.depth_sum >= CLEAR_LOSS_RATIO * f64::from(self.ticks);
        self.ticks >= window && (clear || self.ticks >= marginal)
    }
}

/// A declaration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Finding {
    /// The motor, 0-based.
    pub motor: usize,
    /// It gives more than it is asked (stuck high), not less.
    pub excess: bool,
}

/// Persistence filter over the joint decision.
#[derive(Debug, Clone, Copy)]
pub struct Isolator {
    persist: u32,
    candidate: Option<(usize, bool)>,
    evidence: Evidence,
    /// CUSUM reference κ and decision limit h; κ = 0 disables the slow path.
    cusum_ref: f64,
    cusum_limit: f64,
    cusum: [f64; 4],
    /// The motor the Thau votes alone point at and for how many consecutive ticks.
    pointed: Option<usize>,
    pointed_count: u32,
    /// Ticks left of the learning freeze the pointing started.
    hold: u32,
    /// Length of that freeze, ticks.
    pointed_hold: u32,
    /// How long a marginal loss must hold, ticks ([`MARGINAL_HOLD_TICKS`] at 1 kHz).
    marginal_hold: u32,
}

impl Isolator {
    /// Declare after `persist` consecutive agreeing ticks.
    pub fn new(persist: u32) -> Self {
        Self {
            persist: persist.max(1),
            candidate: None,
            evidence: Evidence::default(),
            cusum_ref: 0.0,
            cusum_limit: f64::INFINITY,
            cusum: [0.0; 4],
            pointed: None,
            pointed_count: 0,
            hold: 0,
            pointed_hold: POINTED_HOLD_TICKS,
            marginal_hold: MARGINAL_HOLD_TICKS,
        }
    }

    /// A marginal loss must hold this many ticks ([`MARGINAL_HOLD_TICKS`] at 1 kHz).
    pub fn with_marginal_hold(mut self, ticks: u32) -> Self {
        self.marginal_hold = ticks;
        self
    }

    /// Hold the learning freeze this many ticks ([`POINTED_HOLD_TICKS`] at 1 kHz).
    pub fn with_pointed_hold(mut self, ticks: u32) -> Self {
        self.pointed_hold = ticks;
        self
    }

    /// With the slow path: CUSUM reference `kappa` (loss, 0–1) and limit `limit` (loss·ticks).
    pub fn with_cusum(mut self, kappa: f64, limit: f64) -> Self {
        self.cusum_ref = kappa.max(0.0);
        self.cusum_limit = if kappa > 0.0 { limit } else { f64::INFINITY };
        self
    }

    /// Restart the slow path (while what is already declared is changing, the loss it leaves
    /// unexplained for a few ticks must not add up on its neighbours).
    pub fn restart_slow(&mut self) {
        self.cusum = [0.0; 4];
    }

    /// Each motor's CUSUM statistic (exposed for logging and tests).
    pub fn cusum(&self) -> [f64; 4] {
        self.cusum
    }

    /// The candidate this tick, if any, and whether as an excess (exposed for logging).
    pub fn candidate(&self) -> Option<(usize, bool)> {
        self.candidate
    }

    /// Feed one tick; returns the finding on the tick a declaration is made. Motors in
    /// `i.excluded` (already declared) are not candidates.
    pub fn update(&mut self, i: &IsolationInputs) -> Option<Finding> {
        let consistent = consistent_motors(&i.votes);
        self.follow_pointing(&consistent, i.excluded);
        if let Some(m) = self.slow_path(&consistent, i) {
            return Some(Finding {
                motor: m,
                excess: false,
            });
        }
        let loss = (0..4)
            .filter(|&m| i.loss_candidate(m, &consistent))
            .min_by(|&a, &b| i.w[a].total_cmp(&i.w[b]));
        let opposed = consistent_motors(&i.votes.map(|v| -v));
        let excess = (0..4)
            .filter(|&m| i.excess_candidate(m, &opposed))
            .max_by(|&a, &b| i.w[a].total_cmp(&i.w[b]));
        // A loss is preferred when both are possible (its evidence comes first).
        let best = loss.map(|m| (m, false)).or(excess.map(|m| (m, true)));
        let depth = best.map_or(0.0, |(m, excess)| i.depth(m, excess));
        self.evidence = match (best, self.candidate) {
            (Some(b), Some(c)) if b == c => self.evidence.and(depth),
            (Some(_), _) => Evidence::first(depth),
            (None, _) => Evidence::default(),
        };
        self.candidate = best;
        let (motor, excess) = best?;
        let window = if excess {
            EXCESS_PERSIST_FACTOR * self.persist
        } else {
            self.persist
        };
        if !self.evidence.enough(window, self.marginal_hold.max(window)) {
            return None;
        }
        self.evidence = Evidence::default();
        self.candidate = None;
        Some(Finding { motor, excess })
    }

    /// Count how long the Thau votes alone have pointed at one undeclared motor, and hold the
    /// learning freeze that starts once they did for the persistence window.
    fn follow_pointing(&mut self, consistent: &[bool; 4], excluded: MotorSet) {
        let pointed = (0..4).find(|&m| consistent[m] && !excluded.contains(m));
        self.pointed_count = match (pointed, self.pointed) {
            (Some(a), Some(b)) if a == b => self.pointed_count.saturating_add(1),
            (Some(_), _) => 1,
            (None, _) => 0,
        };
        self.pointed = pointed;
        self.hold = if self.cusum_ref > 0.0 && self.pointed_count >= self.persist {
            self.pointed_hold
        } else {
            self.hold.saturating_sub(1)
        };
    }

    /// The CUSUM of each motor's loss on the ticks the votes point at it (and the thrust
    /// channel shows a deficit); the motor whose sum crosses the limit, if any. The loss added
    /// is the smaller of what its W lacks and how far it stands below the other three: four W
    /// low together behind a lagging trim (a payload picked up) add nothing, nor one W below
    /// the others while all four stand high (in the ground effect).
    fn slow_path(&mut self, consistent: &[bool; 4], i: &IsolationInputs) -> Option<usize> {
        if self.cusum_ref <= 0.0 {
            return None;
        }
        let mut slow = None;
        for m in 0..4 {
            let shows = i.shows_yaw(m) && i.clear_of_recovery(m);
            let step = if consistent[m] && shows && i.w[m].is_finite() && i.thrust_loss[m] > 0.0 {
                i.own_loss(m).clamp(-1.0, 1.0)
            } else {
                0.0
            };
            self.cusum[m] = if i.excluded.contains(m) {
                0.0
            } else {
                (self.cusum[m] + step - self.cusum_ref).max(0.0)
            };
            if self.cusum[m] >= self.cusum_limit && slow.is_none_or(|s: usize| i.w[m] < i.w[s]) {
                slow = Some(m);
            }
        }
        if slow.is_some() {
            self.cusum = [0.0; 4];
            self.candidate = None;
            self.evidence = Evidence::default();
        }
        slow
    }

    /// True while some motor is a candidate, or (slow path on) the Thau votes alone have
    /// pointed at one motor for the persistence window: this freezes threshold and trim
    /// learning, which would otherwise learn a small loss's persistent residual as noise before
    /// its W has fallen far enough for the slow path to add it up (docs/TUNING.md).
    pub fn suspicious(&self) -> bool {
        self.candidate.is_some() || self.hold > 0
    }

    /// True while the Thau votes alone point at one undeclared motor this tick (not the
    /// freeze that outlasts them, [`Self::suspicious`]).
    pub fn pointing(&self) -> bool {
        self.pointed.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Inputs with the thrust channel agreeing with W, δ_w = 0.05.
    fn inp(votes: &[i8; 3], w: &[f64; 4], excluded: MotorSet) -> IsolationInputs {
        IsolationInputs {
            votes: *votes,
            w: *w,
            thrust_loss: w.map(|w| 1.0 - w),
            torque_loss: w.map(|w| 1.0 - w),
            delta_w: 0.05,
            excluded,
            held: None,
            yaw_required: false,
            yaw_rate: 0.0,
            yaw_rate_sustained: 0.0,
            spin_up_in_yaw: true,
            yaw_needed: MotorSet::EMPTY,
            excess_yaw_needed: MotorSet::EMPTY,
            on_trial: MotorSet::EMPTY,
            excess_allowed: true,
        }
    }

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

    /// What an isolator with an 8-tick window declares first over 100 ticks of `i`.
    fn first_finding(i: &IsolationInputs) -> Option<Finding> {
        let mut iso = Isolator::new(8);
        (0..100).find_map(|_| iso.update(i))
    }

    #[test]
    fn the_diagonal_turns_roll_and_pitch_the_other_way_and_yaw_the_same_way() {
        assert_eq!((0..4).map(diagonal).collect::<Vec<_>>(), [2, 3, 0, 1]);
        for m in 0..4 {
            let d = diagonal(m);
            assert_eq!(
                SIGN_TABLE[d][2],
                SIGN_TABLE[m][2],
                "m{} and m{}",
                m + 1,
                d + 1
            );
        }
    }

    #[test]
    fn the_diagonal_of_a_declared_motor_must_show_its_own_yaw() {
        // Motor 2 declared intermittent and off while modelled on: what is left of its loss turns
        // roll and pitch as motor 4's excess does, and a payload just dropped lifts the vehicle.
        // The yaw rate residual leans motor 2's loss way (its sign, motor 4's too).
        let lag = IsolationInputs {
            votes: [1, -1, 0],
            w: [1.0, 1.0, 1.0, 1.4],
            thrust_loss: [-0.4; 4],
            torque_loss: [0.0, 0.4, 0.0, -0.4],
            delta_w: 0.05,
            excluded: MotorSet::EMPTY.with(1),
            held: None,
            yaw_required: false,
            yaw_rate: -0.5,
            yaw_rate_sustained: -0.5,
            spin_up_in_yaw: true,
            yaw_needed: MotorSet::EMPTY.with(3),
            excess_yaw_needed: MotorSet::EMPTY,
            on_trial: MotorSet::EMPTY,
            excess_allowed: true,
        };
        assert_eq!(first_finding(&lag), None);
        // Motor 4 stuck high turns yaw its own way (against its loss's sign): found.
        let stuck = IsolationInputs {
            yaw_rate: 0.5,
            ..lag
        };
        assert_eq!(
            first_finding(&stuck),
            Some(Finding {
                motor: 3,
                excess: true
            })
        );
        // The same for a loss: motor 2 back on while modelled off looks like motor 4 weak (with a
        // payload picked up the thrust falls short), its yaw the other way; a weak motor 4 leans
        // yaw its own way.
        let back_on = IsolationInputs {
            votes: [-1, 1, 0],
            w: [1.0, 1.0, 1.0, 0.6],
            thrust_loss: [0.4; 4],
            torque_loss: [0.0, -0.4, 0.0, 0.4],
            yaw_rate: 0.5,
            ..lag
        };
        assert_eq!(first_finding(&back_on), None);
        // Motor 2 declared as a plain loss whose estimate lags it (a ramp, a stage, a step's
        // first tenths of a second): the diagonal's excess must show its yaw too, its loss not
        // (a second loss on the diagonal is not held to it; through the recovery, see
        // `through_the_recovery_the_diagonal_loss_must_show_its_yaw_or_stand_deep`).
        let lagging_loss = IsolationInputs {
            yaw_needed: MotorSet::EMPTY,
            excess_yaw_needed: MotorSet::EMPTY.with(3),
            ..lag
        };
        assert_eq!(first_finding(&lagging_loss), None);
        let second_loss = IsolationInputs {
            yaw_needed: MotorSet::EMPTY,
            excess_yaw_needed: MotorSet::EMPTY.with(3),
            ..back_on
        };
        assert_eq!(
            first_finding(&second_loss),
            Some(Finding {
                motor: 3,
                excess: false
            })
        );
        let weak = IsolationInputs {
            yaw_rate: -0.5,
            ..back_on
        };
        assert_eq!(
            first_finding(&weak),
            Some(Finding {
                motor: 3,
                excess: false
            })
        );
    }

    #[test]
    fn through_the_recovery_the_diagonal_loss_must_show_its_yaw_or_stand_deep() {
        // Motor 3 declared as a loss a moment ago; motor 1, its diagonal, looks 8 % weak by its
        // torques and thrust (1.6 thresholds), the yaw rate residual leaning a little the
        // other way: what the recovery leaves of motor 3's model error. Not declared on trial.
        let votes = SIGN_TABLE[0];
        let recovery = IsolationInputs {
            yaw_rate: -0.05,
            on_trial: MotorSet::EMPTY.with(0),
            ..inp(&votes, &[0.92, 1.0, 1.0, 1.0], MotorSet::EMPTY.with(2))
        };
        assert_eq!(first_finding(&recovery), None);
        let found = Some(Finding {
            motor: 0,
            excess: false,
        });
        // The same off trial is declared.
        let off_trial = IsolationInputs {
            on_trial: MotorSet::EMPTY,
            ..recovery
        };
        assert_eq!(first_finding(&off_trial), found);
        // On trial, a loss whose yaw shows, or one standing two thresholds deep, is declared.
        let yaw_shows = IsolationInputs {
            yaw_rate: 0.2,
            ..recovery
        };
        assert_eq!(first_finding(&yaw_shows), found);
        let deep = IsolationInputs {
            w: [0.89, 1.0, 1.0, 1.0],
            thrust_loss: [0.11; 4],
            torque_loss: [0.11, 0.0, -0.11, 0.0],
            ..recovery
        };
        assert_eq!(first_finding(&deep), found);
        // The slow path is held to the trial too: a loss just under the threshold adds nothing.
        let mut iso = Isolator::new(8).with_cusum(0.025, 2.5);
        let shallow = IsolationInputs {
            w: [0.96, 1.0, 1.0, 1.0],
            ..recovery
        };
        assert!((0..2000).all(|_| iso.update(&shallow).is_none()));
        let after = IsolationInputs {
            on_trial: MotorSet::EMPTY,
            ..shallow
        };
        assert!((0..2000).any(|_| iso.update(&after).is_some()));
    }

    #[test]
    fn a_motor_stuck_high_is_found_as_an_excess_and_not_as_a_loss_of_its_diagonal() {
        // Motor 1 gives more than asked: roll and pitch look like a loss of motor 3, the slow
        // yaw channel smears a low W onto motor 3, but the vehicle lifts more than commanded.
        let inputs = IsolationInputs {
            votes: [1, 1, 0],
            w: [1.4, 1.0, 0.9, 1.0],
            thrust_loss: [-0.4, -0.4, -0.4, -0.4],
            torque_loss: [-0.4, 0.0, 0.4, 0.0],
            delta_w: 0.05,
            excluded: MotorSet::EMPTY,
            held: None,
            yaw_required: false,
            yaw_rate: 0.0,
            yaw_rate_sustained: 0.0,
            spin_up_in_yaw: true,
            yaw_needed: MotorSet::EMPTY,
            excess_yaw_needed: MotorSet::EMPTY,
            on_trial: MotorSet::EMPTY,
            excess_allowed: true,
        };
        assert_eq!(
            first_finding(&inputs),
            Some(Finding {
                motor: 0,
                excess: true
            })
        );
        // A lighter vehicle (a payload dropped) lifts more with all four W high together and
        // turns nothing: with the same roll and pitch votes it is no excess.
        let lighter = IsolationInputs {
            w: [1.1; 4],
            torque_loss: [0.01, -0.01, 0.01, -0.01],
            ..inputs
        };
        assert_eq!(first_finding(&lighter), None);
        // Nor is a W just over 1 + δ_w when the others rise with it (a collective swing in
        // turbulence): an excess stands above the others by δ_w.
        let swing = IsolationInputs {
            w: [1.06, 1.03, 1.01, 1.02],
            ..inputs
        };
        assert_eq!(first_finding(&swing), None);
        // Nor is a load near motor 3 that turns the vehicle like motor 1's excess while the
        // vehicle lifts only a little more than commanded (here a tenth of motor 1's 0.4: an
        // offset load lifts nothing, and the trim's lag or a gust lifts all four alike): an
        // excess lifts by half of itself at least, as a loss lacks half of itself.
        let load = IsolationInputs {
            thrust_loss: [-0.04; 4],
            ..inputs
        };
        assert_eq!(first_finding(&load), None);
        // A real loss of motor 3 (the thrust falls short) is a loss.
        let inputs = IsolationInputs {
            w: [1.0, 1.0, 0.75, 1.0],
            thrust_loss: [0.25; 4],
            torque_loss: [-0.25, 0.0, 0.25, 0.0],
            ..inputs
        };
        assert_eq!(
            first_finding(&inputs),
            Some(Finding {
                motor: 2,
                excess: false
            })
        );
    }

    #[test]
    fn with_a_motor_held_a_payload_is_no_loss_of_its_neighbours_but_one_free_motor_is() {
        // Motor 1 stuck: the others' W come from a fit of three, which puts a payload's thrust
        // deficit on motor 1's two neighbours alike (motors 2 and 4), the diagonal at 1.
        let votes = [SIGN_TABLE[1][0], SIGN_TABLE[1][1], 0];
        let payload = IsolationInputs {
            held: Some(0),
            ..inp(&votes, &[1.0, 0.86, 1.0, 0.86], MotorSet::single(0))
        };
        let declares = |i: &IsolationInputs| {
            let mut iso = Isolator::new(8).with_cusum(0.01, 0.5);
            (0..400).find_map(|_| iso.update(i))
        };
        assert_eq!(declares(&payload), None);
        assert!(payload.own_loss(1) <= 0.0, "the slow path adds nothing");
        // Judged against the other three's median (the held motor's 1 among them), motor 2
        // would stand out by the whole 14 %.
        let unheld = IsolationInputs {
            held: None,
            ..payload
        };
        assert_eq!(
            declares(&unheld).map(|f| f.motor),
            Some(1),
            "what held prevents"
        );
        // A loss of motor 2 alone stands below both other free motors: declared.
        let weak = IsolationInputs {
            held: Some(0),
            ..inp(&votes, &[1.0, 0.8, 1.0, 1.0], MotorSet::single(0))
        };
        assert_eq!(
            declares(&weak),
            Some(Finding {
                motor: 1,
                excess: false
            })
        );
    }

    #[test]
    fn a_loss_needs_its_thrust_and_torques_and_before_the_offset_is_known_its_yaw() {
        let declares = |i: &IsolationInputs| {
            let mut iso = Isolator::new(8);
            (0..100).find_map(|_| iso.update(i))
        };
        let loss = Some(Finding {
            motor: 2,
            excess: false,
        });
        // Motor 3 weak by 20 %, thrust short by as much, yaw caught up.
        let weak = inp(&[1, 1, 0], &[1.0, 1.0, 0.8, 1.0], MotorSet::EMPTY);
        assert_eq!(declares(&weak), loss);
        // Before the offset is known: the W's yaw part and the yaw rate residual both show
        // motor 3's reaction torque (its yaw sign is +).
        let yaw_seen = IsolationInputs {
            yaw_required: true,
            yaw_rate: 0.5,
            yaw_rate_sustained: 0.5,
            ..weak
        };
        assert_eq!(declares(&yaw_seen), loss);
        // The W's yaw part alone (what the 2 Hz yaw filter still holds from the spin-up) is
        // not enough, nor a rate residual leaning the other way, this tick or sustained: a
        // turbulent swing that leans this tick only, or the lean a motor declared a moment ago
        // left in the sustained residual.
        for (yaw_rate, yaw_rate_sustained) in [
            (0.0, 0.0),
            (YAW_RATE_SHARE * 0.9, 0.5),
            (-0.5, -0.5),
            (0.5, YAW_RATE_SHARE * 0.9),
            (0.5, -0.5),
            (-0.5, 0.5),
        ] {
            let i = IsolationInputs {
                yaw_rate,
                yaw_rate_sustained,
                ..yaw_seen
            };
            assert_eq!(
                declares(&i),
                None,
                "yaw rate {yaw_rate}, sustained {yaw_rate_sustained}"
            );
        }
        // Past the spin-up's memory in the W's yaw part, this tick's lean is enough: in steady
        // flight the controller cancels a loss's reaction torque and the sustained residual
        // stays small.
        let steady = IsolationInputs {
            yaw_rate_sustained: 0.0,
            spin_up_in_yaw: false,
            ..yaw_seen
        };
        assert_eq!(declares(&steady), loss);
        // An offset's roll and pitch pattern: W as low, the collective as commanded.
        let offset = IsolationInputs {
            w: [1.2, 1.0, 0.8, 1.0],
            thrust_loss: [0.04; 4],
            ..weak
        };
        assert_eq!(declares(&offset), None, "a deficit far short of the loss");
        // With a deficit from a trim that lags (the ground effect fading), only the yaw part
        // tells it from a weak motor.
        let lagging = IsolationInputs {
            thrust_loss: [0.2; 4],
            yaw_required: true,
            ..offset
        };
        assert_eq!(declares(&lagging), None, "no reaction torque");
        // A heavier vehicle: all four W low together, the thrust short, the torques as
        // commanded; a gust's roll and pitch residual pointing at motor 3 does not make it a
        // loss of motor 3.
        let heavier = IsolationInputs {
            w: [0.9; 4],
            thrust_loss: [0.4; 4],
            torque_loss: [0.01, -0.01, 0.01, -0.01],
            ..weak
        };
        assert_eq!(declares(&heavier), None, "a thrust deficit without torque");
        let turned = IsolationInputs {
            w: [0.9, 0.9, 0.8, 0.9],
            torque_loss: [-0.15, 0.0, 0.15, 0.0],
            ..heavier
        };
        assert_eq!(
            declares(&turned),
            loss,
            "with the torques short as well it is motor 3"
        );
    }

    #[test]
    fn declaration_needs_both_channels_for_the_whole_window() {
        let mut iso = Isolator::new(5);
        let w_bad = [0.8, 1.0, 1.0, 1.0];
        for _ in 0..4 {
            assert_eq!(
                iso.update(&inp(&[-1, -1, 0], &w_bad, MotorSet::EMPTY))
                    .map(|f| f.motor),
                None
            );
        }
        // Health disagrees for one tick: the count restarts.
        assert_eq!(
            iso.update(&inp(&[-1, -1, 0], &[1.0; 4], MotorSet::EMPTY))
                .map(|f| f.motor),
            None
        );
        for _ in 0..4 {
            assert_eq!(
                iso.update(&inp(&[-1, -1, 0], &w_bad, MotorSet::EMPTY))
                    .map(|f| f.motor),
                None
            );
        }
        assert_eq!(
            iso.update(&inp(&[-1, -1, 0], &w_bad, MotorSet::EMPTY))
                .map(|f| f.motor),
            Some(0)
        );
        // Thau alone, or health alone, never declares.
        let mut iso = Isolator::new(3);
        for _ in 0..10 {
            assert_eq!(
                iso.update(&inp(&[0, 0, 0], &w_bad, MotorSet::EMPTY))
                    .map(|f| f.motor),
                None
            );
            assert_eq!(
                iso.update(&inp(&[1, 1, 1], &[1.0; 4], MotorSet::EMPTY))
                    .map(|f| f.motor),
                None
            );
        }
    }

    #[test]
    fn a_loss_just_under_the_threshold_must_hold_the_marginal_hold() {
        // δ_w = 0.05: W at 0.935 stands 1.3 δ_w below 1 (a marginal run), at 0.90 2 δ_w (clear).
        let ticks_to_declare = |w1: f64| {
            let mut iso = Isolator::new(8);
            let w = [w1, 1.0, 1.0, 1.0];
            (1..=100).find(|_| {
                iso.update(&inp(&[-1, -1, 0], &w, MotorSet::EMPTY))
                    .is_some()
            })
        };
        assert_eq!(ticks_to_declare(0.90), Some(8));
        assert_eq!(ticks_to_declare(0.935), Some(MARGINAL_HOLD_TICKS));
        // The mean over the run decides: a run that starts shallow (1.14 δ_w) and deepens by
        // 0.04 δ_w a tick averages CLEAR_LOSS_RATIO on its 19th tick, before the marginal hold.
        let mut iso = Isolator::new(8);
        let deepening = (1..=100).find(|&k| {
            let w1 = 0.945 - 0.002 * f64::from(k);
            iso.update(&inp(&[-1, -1, 0], &[w1, 1.0, 1.0, 1.0], MotorSet::EMPTY))
                .is_some()
        });
        assert_eq!(deepening, Some(19));
    }

    #[test]
    fn a_loss_is_the_motors_own_and_not_what_all_four_share() {
        let declares = |i: &IsolationInputs| {
            let mut iso = Isolator::new(8).with_cusum(0.025, 2.5);
            (0..2000).find_map(|_| iso.update(i))
        };
        // Four W 4 % low together behind a lagging trim, motor 3 1.4 % below the others, the
        // thrust short by the common part, the torques 3 % of motor 3's loss from a gust
        // (traced in a nominal flight with every plant effect): neither path declares it.
        let common = IsolationInputs {
            thrust_loss: [0.17; 4],
            torque_loss: [-0.03, 0.0, 0.03, 0.0],
            ..inp(&[1, 1, 0], &[0.972, 0.958, 0.944, 0.955], MotorSet::EMPTY)
        };
        assert_eq!(declares(&common), None);
        // Standing 1.4 % below the others, not even torques showing 6 % make it a loss; 5 %
        // below them (a weak motor's half before the yaw channel shows it) they do.
        let turned = IsolationInputs {
            torque_loss: [-0.06, 0.0, 0.06, 0.0],
            ..common
        };
        assert_eq!(declares(&turned), None);
        let weak = IsolationInputs {
            w: [0.972, 0.958, 0.918, 0.955],
            ..turned
        };
        assert_eq!(
            declares(&weak),
            Some(Finding {
                motor: 2,
                excess: false
            })
        );
        // All four high in the ground effect, motor 3 4 % below the others but 2 % above 1:
        // the slow path adds nothing.
        let high = inp(&[1, 1, 0], &[1.06, 1.06, 1.02, 1.06], MotorSet::EMPTY);
        assert_eq!(declares(&high), None);
    }

    #[test]
    fn the_slow_path_adds_up_a_loss_below_the_threshold_and_ignores_noise() {
        // 5 % loss: W = 0.95 sits on the fast path's threshold (1 − δ_w = 0.95), never below.
        let mut iso = Isolator::new(8).with_cusum(0.025, 2.5);
        let w = [0.95, 1.0, 1.0, 1.0];
        let at = (1..=1000).find(|_| {
            iso.update(&inp(&[-1, -1, 0], &w, MotorSet::EMPTY))
                .map(|f| f.motor)
                .is_some()
        });
        assert_eq!(at, Some(100), "(0.05 − 0.025) per tick up to 2.5");
        // Without the slow path it is never declared.
        let mut fast_only = Isolator::new(8);
        assert!((0..10_000).all(|_| {
            fast_only
                .update(&inp(&[-1, -1, 0], &w, MotorSet::EMPTY))
                .is_none()
        }));
        // Health noise around W = 1 while the votes point at motor 1: nothing, ever.
        let mut iso = Isolator::new(8).with_cusum(0.025, 2.5);
        let mut x: u64 = 1;
        for _ in 0..100_000 {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let noise = ((x >> 33) as f64 / (1u64 << 31) as f64 - 0.5) * 0.04; // ±2 %
            let w = [1.0 + noise, 1.0, 1.0, 1.0];
            assert_eq!(
                iso.update(&inp(&[-1, -1, 0], &w, MotorSet::EMPTY))
                    .map(|f| f.motor),
                None
            );
        }
        // A loss the Thau votes do not point at does not add up either.
        let mut iso = Isolator::new(8).with_cusum(0.025, 2.5);
        assert!((0..10_000).all(|_| {
            iso.update(&inp(&[0, 0, 0], &w, MotorSet::EMPTY))
                .map(|f| f.motor)
                .is_none()
        }));
        // Already declared motors are not candidates of the slow path.
        let mut iso = Isolator::new(8).with_cusum(0.025, 2.5);
        assert!((0..10_000).all(|_| {
            iso.update(&inp(&[-1, -1, 0], &w, MotorSet::single(0)))
                .map(|f| f.motor)
                .is_none()
        }));
    }
}
