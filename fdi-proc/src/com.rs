//! The centre-of-mass offset, learned from the torques (beyond the thesis; docs/ARCHITECTURE.md
//! §9).
//!
//! A load off the geometric centre by `c` (body FRD) makes the rotors' thrust `F = (0, 0, −T)`
//! act off the centre of mass, a torque `−c × F = (c_y·T, −c_x·T, 0)` the model does not have.
//! The controller cancels it by commanding an imbalance, which the health observer reads as two
//! adjacent motors weak and two strong (a 5 mm offset on the 2.3 kg vehicle: ±3 % of W), and the
//! Thau observer as a steady pitch or roll acceleration it cannot explain (0.2 rad/s of rate
//! residual, four times its threshold). Left alone that is a false declaration at lift-off.
//!
//! **What tells it from a weak motor.** A weak motor moves all four channels of the W: its
//! thrust, its roll and pitch torques, and its reaction torque about yaw (it turns the vehicle);
//! an offset load moves roll and pitch only. So the offset is learned only while
//! - the yaw part of the four W is small beside their torque part ([`ComEstimate::gate`]): a
//!   weak motor, a wearing one, or what is left of one once part of its torques were taken for
//!   an offset keep this gate shut, whatever the common scale;
//! - and the collective against the trim shows no deficit either ([`ComEstimate::gate_on_trim`]):
//!   a step's first milliseconds, before the 2 Hz yaw channel shows its reaction torque, are
//!   seen there at once. While the vehicle climbs through the ground effect with nothing
//!   declared and decisions running, the collective is judged against the trim times the
//!   median of the four W: the fading ground effect takes thrust from all four rotors and the
//!   collective alike, and against the trim alone (primed at the lift-off, then catching up)
//!   it shuts this gate through exactly the first tenths of a second in the air in which the
//!   offset must be learned. The price is an ambiguity the physics leaves: until the
//!   yaw channel shows it, a step on one motor reads as an offset toward that motor plus a
//!   common shortfall of a quarter of the loss, and the gate lets it through. So the offset
//!   learned while a loss is suspected is provisional: at the declaration it goes back to the
//!   value last trusted ([`ComEstimate::give_back`]; docs/TUNING.md, "The collective against
//!   the four W").
//!
//! **Known or not.** Until the offset has been learned for [`KNOWN_AFTER_S`], or the W have
//! shown no torque pattern for [`QUIET_S`], a loss must also show its yaw reaction torque to be
//! declared, in the W's yaw part ([`ComEstimate::yaw_shows`]) and in the Thau yaw rate residual
//! ([`crate::decision::IsolationInputs::shows_yaw`]): an unlearned offset makes a weak motor's roll and
//! pitch pattern but never its yaw. [`shared_scale`] is the same split used the other way: the
//! scale all four motors share, which one motor's loss does not move (the trim follows it while
//! the vehicle climbs out of the ground effect; docs/TUNING.md, "The lift-off with every plant
//! effect at once").
//!
//! The estimate is an offset, not a torque: the torque it makes is recomputed from the modelled
//! thrust every tick, so it follows a climb or a payload change at once. It is learned quickly
//! ([`FAST_TAU_S`]) for the first second after the lift-off (the offset shows from the moment the
//! vehicle leaves its feet, and decisions run 30 ms later) and slowly ([`SLOW_TAU_S`]) after that
//! (it only has to follow a drift; slowly enough that a motor wearing at 0.33 %/s is not taken
//! in), and held while a declared motor is changing, a motor is stuck or dead, or the observers
//! were just started over.
//!
//! **Beside a declared motor.** With one motor's loss declared, its estimate's error (of either
//! sign) moves all four channels by that motor's column, its reaction torque about yaw
//! included, and the gates above would take it for a loss and stay shut: an offset wrong at the
//! declaration stayed wrong for the flight, γ̂ took part of its torque, and a neighbour was
//! declared seconds later. So the offset is then learned from the roll and pitch residual the
//! yaw channel says that motor's error cannot explain
//! ([`crate::health::HealthObserver::offset_residual_beyond`]), without the gates, whenever
//! the offset error that residual implies, through a slow or a fast filter, is large
//! ([`BesideDeclared`]).

use crate::decision::SIGN_TABLE;
use crate::filters::{Butter2, Lpf1};

/// The evidence against an offset (the yaw part of the W, or the thrust deficit against the
/// trim) must stay below this fraction of what the torques show for the offset to learn.
pub const GATE_RATIO: f64 = 0.5;
/// Below this torque-implied loss the gates compare with this value instead (noise around
/// W = 1).
pub const GATE_FLOOR: f64 = 0.02;
/// Learning time constant for the first [`FAST_WINDOW_S`] after lift-off, s.
pub const FAST_TAU_S: f64 = 0.05;
/// See [`FAST_TAU_S`], s.
pub const FAST_WINDOW_S: f64 = 1.0;
/// Learning time constant after that, s.
pub const SLOW_TAU_S: f64 = 10.0;
/// Beside one declared motor the offset's error is judged through two filters of the residual
/// that motor's estimate cannot explain ([`crate::health::HealthObserver::offset_residual_beyond`]),
/// both of what that residual would be were no offset believed, so that learning does not move
/// their input and no filter delay sits in the learning loop:
/// - a slow one at [`BESIDE_SLOW_FC_HZ`], learning once the error exceeds [`BESIDE_SLOW_ABOVE_M`]
///   and until it is below [`BESIDE_SLOW_UNTIL_M`]. The residual carries the yaw channel's noise
///   times `A[roll][m]/A[yaw][m]` (83 per axis on the thesis vehicle), and the yaw channel
///   differentiates the gyro: with the thesis's 2 °/s of gyro noise the implied error is 1.5 mm
///   (median) tick by tick, 0.09 mm (median, 0.32 mm at most over 38 s of flight) through this
///   filter, 0.33 mm (2.0 mm at most) through a 1 Hz one;
/// - a fast one at [`BESIDE_FAST_FC_HZ`], learning once the error exceeds [`BESIDE_FAST_ABOVE_M`]
///   and until it is below [`BESIDE_FAST_UNTIL_M`]: a 4 mm offset left unlearned at a
///   declaration near the lift-off has a neighbour declared within 1.5 s, before the slow filter
///   has seen half of it.
///
/// Cut-off of the slow filter, Hz.
pub const BESIDE_SLOW_FC_HZ: f64 = 0.3;
/// See [`BESIDE_SLOW_FC_HZ`], m.
pub const BESIDE_SLOW_ABOVE_M: f64 = 0.001;
/// See [`BESIDE_SLOW_FC_HZ`], m.
pub const BESIDE_SLOW_UNTIL_M: f64 = 0.0003;
/// Cut-off of the fast filter ([`BESIDE_SLOW_FC_HZ`]), Hz.
pub const BESIDE_FAST_FC_HZ: f64 = 1.0;
/// See [`BESIDE_FAST_FC_HZ`], m.
pub const BESIDE_FAST_ABOVE_M: f64 = 0.0025;
/// See [`BESIDE_FAST_FC_HZ`], m.
pub const BESIDE_FAST_UNTIL_M: f64 = 0.0005;
/// Once the fast filter learns, it learns for at least this long, s: about its settling time,
/// so that the offset follows the filter to the end of its step instead of stopping while the
/// filter still rises.
pub const BESIDE_FAST_HOLD_S: f64 = 1.0;
/// The fast filter learns only while its error stands out this many times from the residual's
/// spread about it (rms over [`BESIDE_SPREAD_TAU_S`], starting at [`BESIDE_FAST_ABOVE_M`]): an
/// offset is a steady torque, while through the lift-off, with the rotors' speeds changing and
/// the estimate of the declared motor still converging, the residual swung by ±8 mm within
/// half a second, and the fast filter once followed it to an offset 6 mm wrong.
pub const BESIDE_FAST_SNR: f64 = 1.5;
/// See [`BESIDE_FAST_SNR`], s.
pub const BESIDE_SPREAD_TAU_S: f64 = 0.25;
/// Learning time constant beside a declared motor, s: the filters did the averaging.
pub const BESIDE_TAU_S: f64 = FAST_TAU_S;
/// Largest offset believed, as a fraction of the arm length (a 5 mm offset is 3.4 % of the
/// 0.1475 m arm; a tenth of the arm is a vehicle badly out of balance).
pub const MAX_OFFSET_ARMS: f64 = 0.1;

/// Time after the lift-off before the common scale is taken from the W's pattern, s: the 2 Hz
/// yaw channel needs it to show a weak motor's reaction torque (on the ground the feet hold the
/// heading), and until it does a weak motor's W and a common shortfall look alike.
pub const YAW_CATCH_UP_S: f64 = 0.15;
/// Learning time after which the offset counts as known, s: three fast time constants (95 %).
/// Until then a loss near the lift-off must show its reaction torque
/// ([`crate::decision::IsolationInputs::shows_yaw`]).
pub const KNOWN_AFTER_S: f64 = 3.0 * FAST_TAU_S;
/// The offset also counts as known once the roll and pitch parts of the W have stayed within
/// this for [`QUIET_S`]: an offset too small to learn is too small to be taken for a loss on
/// its own (a W pattern with both parts at this size puts no motor below 1 − 0.04), though not
/// beside the other effects of a lift-off (see [`QUIET_S`]).
pub const QUIET_PART: f64 = 0.01;
/// See [`QUIET_PART`], s. A fifth of a second: at 50 ms, offsets of 5–7 mm in the plane left
/// the torque parts under [`QUIET_PART`] that long right after the lift-off, the offset counted
/// as known before it had been learned, and the W it left (a motor at 0.95 with the other
/// effects) was declared without the yaw reaction torque: 4 of the 7 nominal flights with a
/// false alarm in 120 flight hours with every plant effect, none with 0.2 s (docs/TUNING.md,
/// "Quiet is not known").
pub const QUIET_S: f64 = 0.2;

/// The learned centre-of-mass offset in the body x-y plane, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ComEstimate {
    offset_m: [f64; 2],
    limit_m: f64,
    /// Time spent learning since the start, s.
    learned_s: f64,
    /// How long the W have shown no torque pattern, s.
    quiet_s: f64,
    /// The offset is known ([`ComEstimate::known`]); once set, for the rest of the flight.
    known: bool,
    /// The offset as it stood when last marked trusted ([`ComEstimate::mark_trusted`]).
    trusted_m: [f64; 2],
}

impl ComEstimate {
    /// No offset, for a vehicle whose arm is `arm_m`.
    pub fn new(arm_m: f64) -> Self {
        Self {
            offset_m: [0.0; 2],
            limit_m: MAX_OFFSET_ARMS * arm_m.abs(),
            learned_s: 0.0,
            quiet_s: 0.0,
            known: false,
            trusted_m: [0.0; 2],
        }
    }

    /// Remember the offset as it stands as one nothing suspect has taught: nothing suspected or
    /// declared, and the yaw channel able to show a loss's reaction torque.
    pub fn mark_trusted(&mut self) {
        self.trusted_m = self.offset_m;
    }

    /// Go back to the offset last marked trusted (zero if none was): a loss just declared was
    /// suspected since, and what the offset learned meanwhile was its torque, not a load's.
    pub fn give_back(&mut self) {
        self.offset_m = self.trusted_m;
    }

    /// The offset (x forward, y right), m.
    pub fn offset_m(&self) -> [f64; 2] {
        self.offset_m
    }

    /// The roll and pitch torque the offset makes at collective thrust `thrust_n`, N·m.
    pub fn torque(&self, thrust_n: f64) -> [f64; 2] {
        [self.offset_m[1] * thrust_n, -self.offset_m[0] * thrust_n]
    }

    /// Move towards the offset that explains `residual` (roll and pitch torque the model, this
    /// offset included, gave beyond what was measured, N·m) at thrust `thrust_n`, time constant
    /// `tau_s`, step `h` s. Ignored at a thrust too low to say anything or for a non-finite input.
    pub fn learn(&mut self, residual: [f64; 2], thrust_n: f64, tau_s: f64, h: f64) {
        let usable = thrust_n.is_finite() && thrust_n > 1e-3 && tau_s.is_finite() && tau_s > 0.0;
        if !usable || !residual.iter().all(|r| r.is_finite()) {
            return;
        }
        self.learned_s += h;
        self.known |= self.learned_s >= KNOWN_AFTER_S;
        let k = (h / tau_s).min(1.0);
        // The model lacks −residual: roll = Δc_y·T, pitch = −Δc_x·T.
        let step = [residual[1] / thrust_n, -residual[0] / thrust_n];
        for (c, d) in self.offset_m.iter_mut().zip(step) {
            *c = (*c + k * d).clamp(-self.limit_m, self.limit_m);
        }
    }

    /// Move the offset by `delta_m` (x, y; within its bounds): the moment another model term
    /// took over ([`crate::drag`]) is given back here, so that the total does not jump.
    pub fn shift(&mut self, delta_m: [f64; 2]) {
        if !delta_m.iter().all(|d| d.is_finite()) {
            return;
        }
        for (c, d) in self.offset_m.iter_mut().zip(delta_m) {
            *c = (*c + d).clamp(-self.limit_m, self.limit_m);
        }
    }

    /// True once the offset has been learned for [`KNOWN_AFTER_S`], or the W have shown no
    /// torque pattern for [`QUIET_S`] ([`ComEstimate::watch`]).
    pub fn known(&self) -> bool {
        self.known
    }

    /// Watch the four W of one tick of free flight (`h` s) for a torque pattern.
    pub fn watch(&mut self, w: &[f64; 4], h: f64) {
        let [roll, pitch, _] = pattern_parts(w);
        self.quiet_s = if roll.abs() <= QUIET_PART && pitch.abs() <= QUIET_PART {
            self.quiet_s + h
        } else {
            0.0
        };
        self.known |= self.quiet_s >= QUIET_S;
    }

    /// True when the four W show motor `m`'s reaction torque: the yaw part of their deviation
    /// has `m`'s sign and at least [`GATE_RATIO`] of the larger torque part — what a weak motor
    /// does and an offset load cannot (the converse of [`ComEstimate::gate`] for one motor).
    pub fn yaw_shows(w: &[f64; 4], m: usize) -> bool {
        let [roll, pitch, yaw] = pattern_parts(w);
        let torque = roll.abs().max(pitch.abs());
        // One motor's loss γ makes every part −S[m]·γ/4.
        let own = -f64::from(SIGN_TABLE[m][2]) * yaw;
        own.is_finite() && torque.is_finite() && own >= GATE_RATIO * torque.max(GATE_FLOOR / 4.0)
    }

    /// The same test on the collective against the trim: `thrust_loss` (one rotor = 1, beyond
    /// what is declared) small beside `implied_loss`, the weakest motor's loss by its W. It sees
    /// a step at once, where the four W need the 2 Hz yaw channel to show it as one motor's.
    pub fn gate_on_trim(thrust_loss: f64, implied_loss: f64) -> bool {
        thrust_loss.is_finite() && thrust_loss.abs() < GATE_RATIO * implied_loss.max(GATE_FLOOR)
    }

    /// True when the four W may be explained by an offset: their deviation from 1 split into
    /// the patterns of the four channels (common, roll, pitch, yaw: `Σ_m S[m]·(W_m − 1)/4` with
    /// `S` the signs of Table 4.1), the yaw part is small beside the larger torque part. One
    /// motor's loss γ moves all four parts by γ/4 — it turns the motor against its reaction
    /// torque — an offset moves roll and pitch only. This holds whatever the common scale (a
    /// trim behind a sagging battery or the climb), and it holds for what is left of a motor's
    /// loss after part of it was taken for an offset (common and yaw), so the offset cannot
    /// slowly swallow a wearing motor.
    pub fn gate(w: &[f64; 4]) -> bool {
        let [roll, pitch, yaw] = pattern_parts(w);
        let torque = roll.abs().max(pitch.abs());
        yaw.is_finite()
            && torque.is_finite()
            && yaw.abs() < GATE_RATIO * torque.max(GATE_FLOOR / 4.0)
    }
}

/// The scale all four motors share by the pattern of their W: 1 + the common part (their mean
/// deviation) + the size of the yaw part. One motor's loss γ makes the common part −γ/4 and the
/// yaw part ±γ/4 (it turns the vehicle against its reaction torque), so the two cancel once the
/// 2 Hz yaw channel shows it; an offset load moves neither; a scale common to all four (the
/// ground effect fading over the climb, a trim held while something is suspected) moves the
/// common part alone.
pub fn shared_scale(w: &[f64; 4]) -> f64 {
    1.0 + common_part(w) + pattern_parts(w)[2].abs()
}

/// The scale of the four W when they move together, `None` when they do not: their mean
/// (1 + the common part), if each of the roll, pitch and yaw parts is below [`GATE_RATIO`] of
/// the common part. A heavier vehicle or a battery sagging under load weakens all four alike and
/// turns nothing; any one motor's change, a loss or a motor stuck above its command, moves each
/// part by as much as the common part (ratio 1), and so does any pair.
pub fn uniform_scale(w: &[f64; 4]) -> Option<f64> {
    let common = common_part(w);
    let parts = pattern_parts(w);
    let turned = parts.iter().fold(0.0_f64, |a, p| a.max(p.abs()));
    (common.is_finite() && turned < GATE_RATIO * common.abs()).then_some(1.0 + common)
}

/// The common part of the four W's deviation from 1: their mean deviation.
fn common_part(w: &[f64; 4]) -> f64 {
    w.iter().map(|x| x - 1.0).sum::<f64>() / 4.0
}

/// The roll, pitch and yaw parts of the four W's deviation from 1: `Σ_m S[m][axis]·(W_m − 1)/4`
/// with `S` the signs of Table 4.1.
fn pattern_parts(w: &[f64; 4]) -> [f64; 3] {
    core::array::from_fn(|axis| {
        (0..4)
            .map(|m| f64::from(SIGN_TABLE[m][axis]) * (w[m] - 1.0))
            .sum::<f64>()
            / 4.0
    })
}

/// One filter of [`BesideDeclared`] with its thresholds and whether it is learning.
#[derive(Debug, Clone, Copy)]
struct Judge {
    filter: [Butter2; 2],
    above_m: f64,
    until_m: f64,
    /// Once on, on for at least this many ticks.
    hold_ticks: u32,
    on_ticks: Option<u32>,
    /// Turning on also needs the error above this many times the residual's spread about the
    /// filter's output ([`BESIDE_FAST_SNR`]; 0: no such test).
    snr: f64,
    /// Mean square of that spread, N²·m².
    spread: Lpf1,
}

impl Judge {
    fn new(fc_hz: f64, fs_hz: f64, above_m: f64, until_m: f64, hold_s: f64, snr: f64) -> Self {
        Self {
            filter: [Butter2::new(fc_hz, fs_hz); 2],
            above_m,
            until_m,
            hold_ticks: (hold_s * fs_hz).round() as u32,
            on_ticks: None,
            snr,
            spread: Lpf1::new(BESIDE_SPREAD_TAU_S, 1.0 / fs_hz),
        }
    }

    /// Start at steady state on the open residual `open` (N·m), not learning, with a spread of
    /// `spread` (N·m).
    fn settle(&mut self, open: [f64; 2], spread: f64) {
        for (f, o) in self.filter.iter_mut().zip(open) {
            f.settle(o);
        }
        self.spread.reset(spread * spread);
        self.on_ticks = None;
    }

    fn on(&self) -> bool {
        self.on_ticks.is_some()
    }

    /// Filter `open` and add `believed` back: the residual against the offset now believed,
    /// when this filter says the offset's error is large (hysteresis, and held on for
    /// `hold_ticks`), at thrust `thrust_n`.
    fn judge(&mut self, open: [f64; 2], believed: [f64; 2], thrust_n: f64) -> Option<[f64; 2]> {
        let mean: [f64; 2] = core::array::from_fn(|i| self.filter[i].update(open[i]));
        let spread_n2 = self
            .spread
            .update((open[0] - mean[0]).powi(2) + (open[1] - mean[1]).powi(2));
        let r: [f64; 2] = core::array::from_fn(|i| mean[i] + believed[i]);
        let error = r[0].hypot(r[1]);
        let error_m = error / thrust_n;
        let stands_out = error > self.snr * spread_n2.sqrt();
        self.on_ticks = match self.on_ticks {
            None => (error_m > self.above_m && stands_out).then_some(0),
            Some(n) if n < self.hold_ticks || error_m > self.until_m => Some(n.saturating_add(1)),
            Some(_) => None,
        };
        self.on().then_some(r)
    }
}

/// Judges the offset's error beside one declared motor, from the residual that motor's
/// estimate cannot explain, through a slow and a fast filter (see [`BESIDE_SLOW_FC_HZ`]).
#[derive(Debug, Clone, Copy)]
pub struct BesideDeclared {
    slow: Judge,
    fast: Judge,
    running: bool,
}

impl BesideDeclared {
    /// Both filters at sample rate `fs_hz`, stopped.
    pub fn new(fs_hz: f64) -> Self {
        Self {
            slow: Judge::new(
                BESIDE_SLOW_FC_HZ,
                fs_hz,
                BESIDE_SLOW_ABOVE_M,
                BESIDE_SLOW_UNTIL_M,
                0.0,
                0.0,
            ),
            fast: Judge::new(
                BESIDE_FAST_FC_HZ,
                fs_hz,
                BESIDE_FAST_ABOVE_M,
                BESIDE_FAST_UNTIL_M,
                BESIDE_FAST_HOLD_S,
                BESIDE_FAST_SNR,
            ),
            running: false,
        }
    }

    /// Forget: the next [`Self::judge`] starts both filters on no error (the residual right
    /// after a declaration, or after the motor's level changed, is the transient's).
    pub fn stop(&mut self) {
        self.running = false;
    }

    /// One tick: `residual` beyond the declared motor (N·m), the torque of the offset believed
    /// (N·m), thrust (N). The residual to learn from, when an offset error is large.
    pub fn judge(
        &mut self,
        residual: [f64; 2],
        believed: [f64; 2],
        thrust_n: f64,
    ) -> Option<[f64; 2]> {
        let open: [f64; 2] = core::array::from_fn(|i| residual[i] - believed[i]);
        if !self.running {
            let none = believed.map(|b| -b);
            self.slow.settle(none, 0.0);
            self.fast.settle(none, BESIDE_FAST_ABOVE_M * thrust_n);
            self.running = true;
        }
        if let Some(r) = self.fast.judge(open, believed, thrust_n) {
            // The slow filter goes on from the fast one's estimate, not from behind it.
            self.slow
                .settle(core::array::from_fn(|i| r[i] - believed[i]), 0.0);
            return Some(r);
        }
        self.slow.judge(open, believed, thrust_n)
    }

    /// True while either filter has the offset learned.
    pub fn learning(&self) -> bool {
        self.slow.on() || self.fast.on()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `n` samples of the yaw channel's noise as it reaches the residual beside a declared
    /// motor, scaled to unit rms: white Gaussian gyro noise (ChaCha8 from `seed`)
    /// differentiated and through the 2 Hz yaw filter at `fs` Hz.
    fn yaw_channel_noise(n: usize, fs: f64, seed: u64) -> Vec<f64> {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut yaw = Butter2::new(2.0, fs);
        yaw.settle(0.0);
        let mut last = 0.0;
        let x: Vec<f64> = (0..n)
            .map(|_| {
                let g: f64 = StandardNormal.sample(&mut rng);
                let y = yaw.update(g - last);
                last = g;
                y
            })
            .collect();
        let rms = (x.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
        x.into_iter().map(|v| v / rms).collect()
    }

    /// Flies [`BesideDeclared`] with the offset learned by it at 1 kHz for `seconds`: the true
    /// offset `true_m`, thrust 22.6 N, and the yaw channel's noise ([`yaw_channel_noise`] from
    /// `seed`) at `noise_m` of implied offset rms on each axis — the same on both, as one yaw
    /// residual feeds both (motor 1's column). The largest error of the offset after each of
    /// `settled_s`, m.
    fn fly_beside<const N: usize>(
        true_m: [f64; 2],
        noise_m: f64,
        seconds: f64,
        settled_s: [f64; N],
        seed: u64,
    ) -> [f64; N] {
        const THRUST: f64 = 22.6;
        let (fs, h) = (1000.0, 1e-3);
        let ticks = (seconds * fs) as usize;
        let mut com = ComEstimate::new(0.1475);
        let mut judge = BesideDeclared::new(fs);
        let truth = [true_m[1] * THRUST, -true_m[0] * THRUST];
        let noise = yaw_channel_noise(ticks, fs, seed);
        let mut worst = [0.0_f64; N];
        for k in 0..ticks {
            let believed = com.torque(THRUST);
            let residual =
                core::array::from_fn(|i| believed[i] - truth[i] + noise[k] * noise_m * THRUST);
            if let Some(r) = judge.judge(residual, believed, THRUST) {
                com.learn(r, THRUST, BESIDE_TAU_S, h);
            }
            let o = com.offset_m();
            let error = (o[0] - true_m[0]).hypot(o[1] - true_m[1]);
            for (w, settled) in worst.iter_mut().zip(settled_s) {
                if k as f64 * h >= settled {
                    *w = w.max(error);
                }
            }
        }
        worst
    }

    /// [`fly_beside`] over 64 draws of the noise (seeds 0–63): for each of `settled_s`, the
    /// errors of every draw, sorted, m.
    fn over_draws<const N: usize>(
        true_m: [f64; 2],
        noise_m: f64,
        seconds: f64,
        settled_s: [f64; N],
    ) -> [Vec<f64>; N] {
        const DRAWS: u64 = 64;
        let flights: Vec<[f64; N]> = (0..DRAWS)
            .map(|seed| fly_beside(true_m, noise_m, seconds, settled_s, seed))
            .collect();
        core::array::from_fn(|i| {
            let mut errors: Vec<f64> = flights.iter().map(|f| f[i]).collect();
            errors.sort_by(f64::total_cmp);
            errors
        })
    }

    /// The median and the largest of sorted `errors`.
    fn median_and_worst(errors: &[f64]) -> (f64, f64) {
        (errors[errors.len() / 2], errors[errors.len() - 1])
    }

    #[test]
    fn beside_a_declared_motor_a_large_offset_is_learned_in_a_second_and_yaw_noise_teaches_none() {
        // The thesis's 2 °/s of gyro noise gives 1.5 mm rms together through the yaw channel
        // (median), tick by tick: 1.06 mm on each axis.
        let noise = 0.0015 / core::f64::consts::SQRT_2;
        // A 4.4 mm offset unlearned at the declaration (issue 18's short test, flight 31), and
        // a 3.6 mm one. Over 64 draws of the noise: within 0.8 mm after 1 s in the median draw,
        // and within 1.2 mm (4.5 % of a motor's torque on its column, under δ_w) after 2 s in
        // every draw. (In about one draw in ten the spread test keeps the fast filter shut and
        // the slow one takes the second second: 1.8–2.4 mm off after 1 s, measured.)
        for offset in [[0.0, 0.0044], [-0.003, 0.002]] {
            let [after_1s, after_2s] = over_draws(offset, noise, 30.0, [1.0, 2.0]);
            let (median, _) = median_and_worst(&after_1s);
            assert!(
                median < 0.0008,
                "{offset:?}: median {:.2} mm off after 1 s",
                median * 1e3
            );
            let (_, worst) = median_and_worst(&after_2s);
            assert!(
                worst < 0.0012,
                "{offset:?}: {:.2} mm off after 2 s",
                worst * 1e3
            );
        }
        // No offset, under 1.4 times that noise (1.5 mm on each axis): the noise alone never
        // moves the believed one by as much as 0.3 mm, in any draw.
        let [taught] = over_draws([0.0, 0.0], 0.0015, 60.0, [0.0]);
        let (_, taught) = median_and_worst(&taught);
        assert!(taught < 0.0003, "noise taught {:.2} mm", taught * 1e3);
        // 1.5 mm, below the fast filter's threshold: learned by the slow one within 3 s.
        let [slow] = over_draws([0.0015, 0.0], noise, 30.0, [3.0]);
        let (_, slow) = median_and_worst(&slow);
        assert!(slow < 0.0008, "still {:.2} mm off after 3 s", slow * 1e3);
    }

    #[test]
    fn a_declared_loss_takes_back_what_it_taught_the_offset() {
        let mut c = ComEstimate::new(0.1475);
        c.learn([0.02, -0.01], 22.6, FAST_TAU_S, 1e-3);
        c.mark_trusted();
        let trusted = c.offset_m();
        for _ in 0..100 {
            c.learn([0.05, 0.05], 22.6, FAST_TAU_S, 1e-3);
        }
        assert!(
            (c.offset_m()[0] - trusted[0]).abs() > 1e-4,
            "{:?}",
            c.offset_m()
        );
        c.give_back();
        assert_eq!(c.offset_m(), trusted);
    }

    #[test]
    fn only_four_w_moving_together_have_a_uniform_scale() {
        assert_eq!(uniform_scale(&[0.9, 0.91, 0.89, 0.9]), Some(0.9));
        // One motor low or high, a diagonal pair, a side: each part as large as the common one.
        for w in [
            [0.8, 1.0, 1.0, 1.0],
            [1.0, 1.0, 1.0, 1.2],
            [0.9, 0.9, 1.0, 1.0],
            [0.9, 1.0, 0.9, 1.0],
        ] {
            assert_eq!(uniform_scale(&w), None, "{w:?}");
        }
        assert_eq!(uniform_scale(&[f64::NAN, 1.0, 1.0, 1.0]), None);
    }

    #[test]
    fn a_steady_torque_is_learned_as_the_offset_that_makes_it() {
        let (t, c) = (22.6, [0.005, -0.003]);
        let truth = ComEstimate {
            offset_m: c,
            limit_m: 1.0,
            learned_s: 0.0,
            quiet_s: 0.0,
            known: false,
            trusted_m: [0.0; 2],
        };
        let mut est = ComEstimate::new(0.225);
        for _ in 0..2000 {
            let model = est.torque(t);
            let measured = truth.torque(t);
            est.learn(
                [model[0] - measured[0], model[1] - measured[1]],
                t,
                0.05,
                1e-3,
            );
        }
        for i in 0..2 {
            assert!(
                (est.offset_m()[i] - c[i]).abs() < 1e-6,
                "{:?}",
                est.offset_m()
            );
        }
        // 5 mm forward: nose-down torque c·T.
        assert!((truth.torque(t)[1] + 0.005 * t).abs() < 1e-12);
    }

    #[test]
    fn a_thrust_deficit_like_a_weak_motors_closes_the_gate() {
        let c = 0.03; // any common part (a trim still learning, the ground effect)
        let gate = |w: [f64; 4]| ComEstimate::gate(&w.map(|x| x + c));
        // W = 1 + r·S_roll + p·S_pitch with Table 4.1's signs: an offset moves no yaw.
        assert!(gate([0.97, 0.97, 1.03, 1.03]), "offset, pitch");
        assert!(gate([0.94, 0.98, 1.06, 1.02]), "offset, roll and pitch");
        assert!(
            !gate([0.97, 1.03, 0.97, 1.03]),
            "a yaw pattern is no offset"
        );
        assert!(
            !gate([0.95, 1.0, 1.0, 1.0]),
            "weak motor: yaw part = torque part"
        );
        assert!(!gate([0.8, 1.0, 1.0, 1.0]), "step");
        assert!(!gate([1.0, 1.0, 1.3, 1.0]), "stuck high: excess");
        // What a wearing motor leaves once its torques were taken for an offset.
        assert!(!gate([0.95, 1.0, 0.95, 1.0]), "common and yaw parts only");
        assert!(gate([1.004, 0.998, 0.999, 1.001]), "noise");
        assert!(!ComEstimate::gate(&[f64::NAN, 1.0, 1.0, 1.0]));
        // Against the trim: a step shows at once in the collective.
        assert!(ComEstimate::gate_on_trim(0.0, 0.04), "offset");
        assert!(
            !ComEstimate::gate_on_trim(0.2, 0.15),
            "step, yaw not yet caught up"
        );
        assert!(!ComEstimate::gate_on_trim(-0.2, 0.2), "stuck high: excess");
    }

    #[test]
    fn a_weak_motor_shows_its_reaction_torque_and_an_offset_does_not() {
        // Motor 3 (0-based 2) 20 % weak, yaw channel caught up: every part −S·γ/4.
        let weak = [1.0, 1.0, 0.8, 1.0];
        assert!(ComEstimate::yaw_shows(&weak, 2));
        assert!(!ComEstimate::yaw_shows(&weak, 1), "the other yaw sign");
        // The same roll and pitch with no yaw part: an offset load (or a weak motor whose yaw
        // has not shown yet).
        let offset = [0.9, 1.0, 1.1, 1.0];
        assert!((0..4).all(|m| !ComEstimate::yaw_shows(&offset, m)));
        assert!(!ComEstimate::yaw_shows(&[f64::NAN, 1.0, 1.0, 1.0], 0));
    }

    #[test]
    fn the_shared_scale_ignores_one_motor_and_an_offset_but_not_a_common_change() {
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert!(
            close(shared_scale(&[1.0, 1.0, 0.8, 1.0]), 1.0),
            "weak motor"
        );
        assert!(close(shared_scale(&[0.9, 1.0, 1.1, 1.0]), 1.0), "offset");
        assert!(
            close(shared_scale(&[0.85; 4]), 0.85),
            "ground effect fading"
        );
        assert!(close(shared_scale(&[0.72, 0.9, 0.9, 0.9]), 0.9), "both");
    }

    #[test]
    fn the_offset_is_known_after_learning_or_a_quiet_while_and_stays_known() {
        let h = 1e-3;
        let ticks = |s: f64| (s / h).round() as usize;
        let mut quiet = ComEstimate::new(0.1475);
        for _ in 0..ticks(QUIET_S) - 1 {
            quiet.watch(&[1.004, 0.998, 0.999, 1.001], h);
        }
        assert!(!quiet.known());
        quiet.watch(&[1.0; 4], h);
        assert!(quiet.known(), "QUIET_S without a torque pattern");
        quiet.watch(&[0.9, 1.0, 1.1, 1.0], h);
        assert!(quiet.known(), "latched");
        let mut pattern = ComEstimate::new(0.1475);
        for _ in 0..1000 {
            pattern.watch(&[0.96, 1.0, 1.04, 1.0], h);
        }
        assert!(!pattern.known(), "a torque pattern never learned from");
        for _ in 0..ticks(KNOWN_AFTER_S) - 1 {
            pattern.learn([0.0, 0.0], 22.6, FAST_TAU_S, h);
        }
        assert!(!pattern.known(), "learned for less than KNOWN_AFTER_S");
        pattern.learn([0.0, 0.0], 22.6, FAST_TAU_S, h);
        assert!(pattern.known(), "learned for KNOWN_AFTER_S");
    }

    #[test]
    fn a_shift_moves_the_offset_within_its_bounds() {
        let mut est = ComEstimate::new(0.1475);
        est.shift([0.002, -0.001]);
        assert_eq!(est.offset_m(), [0.002, -0.001]);
        est.shift([1.0, f64::NAN]);
        assert_eq!(
            est.offset_m(),
            [0.002, -0.001],
            "a non-finite shift is ignored"
        );
        est.shift([1.0, -1.0]);
        let limit = MAX_OFFSET_ARMS * 0.1475;
        assert_eq!(est.offset_m(), [limit, -limit]);
    }

    #[test]
    fn the_offset_is_bounded_and_bad_input_ignored() {
        let mut est = ComEstimate::new(0.225);
        for _ in 0..10_000 {
            est.learn([0.0, -50.0], 22.6, 0.05, 1e-3);
        }
        assert!(
            (est.offset_m()[0] + 0.0225).abs() < 1e-12,
            "{:?}",
            est.offset_m()
        );
        let before = est;
        est.learn([f64::NAN, 0.0], 22.6, 0.05, 1e-3);
        est.learn([1.0, 0.0], 0.0, 0.05, 1e-3);
        assert_eq!(est, before);
    }
}
