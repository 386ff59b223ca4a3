//! # fdi-proc — actuator fault detection, isolation and magnitude estimation (thesis ch. 4)
//!
//! [`Fdi::step`] takes SensorSample k and the CommandSample that drove the vehicle over
//! [t_{k−1}, t_k] — what a real autopilot sees, never the truth — and returns HealthSample k.
//! It composes small parts, each with its own state (Figure 4.1):
//!
//! - motor model (eq. 4.23): expected speeds from the commanded throttles;
//! - [`thau`]: nonlinear Thau observer → attitude and attitude-rate residuals;
//! - [`health`]: dynamic-inversion observer → thrust effectiveness W per motor;
//! - [`threshold`]: adaptive thresholds learned on the ground, updated in flight;
//! - [`decision`]: Table 4.1 sign isolation, both observers agreeing over a persistence window;
//! - [`magnitude`]: two-stage γ̂ for the allocation (§4.5), following a loss that changes;
//! - [`kind`]: stuck or not, from whether the motor's thrust follows its command (issue 9).
//!
//! **Beyond the thesis (issue 9).** Several declared motors get their magnitudes jointly
//! ([`health::HealthObserver::losses`]). Each declared motor gets a kind in
//! `HealthSample.kind` (loss, total, stuck, intermittent; [`Fdi::step`]'s `classify`). No new
//! declaration is made while a declared motor delivers more than its estimate says (the
//! allocation over-compensates a loss that shrank or vanished) or for 300 ms after a kind
//! changed. A motor classified stuck (or dead) is modelled at its own speed, and the decisions
//! drop the yaw channel, which the reduced-attitude controller no longer steers.
//!
//! After a declaration the observer's model includes the estimated loss (the motor's thrust is
//! scaled by 1 − γ̂): the residuals return to noise, so a later fault on another motor can still be
//! seen, and the thresholds are not taught the fault.
//!
//! ## Phases (thesis §5.1.1)
//! - *Learning* (disarmed, on the ground): the observer runs with the ground model; thresholds
//!   learn σ of every residual.
//! - *Settling* (from take-off): the observer is initialised from one measurement; decisions
//!   wait until the vehicle is airborne and the observer has converged ([`FdiConfig::settle_s`]);
//!   the thrust trim and the health σ are learned once clear of the ground.
//! - *Monitoring*, then *FastEstimate* / *SlowEstimate* after a declaration.
//!
//! **Rejoining.** An FDI started while the vehicle already flies (a restart after a crash of the
//! process) sees no ground phase: it initialises the observer from the first measurement as at
//! take-off, and during its settling window learns the threshold statistics from the flight data
//! (the only data there is) instead of the ground's. It decides again after
//! [`FdiConfig::settle_s`]. A fault already present while it rejoins would be learned as normal;
//! that is the price of having no history, and the reason the controller keeps the last
//! allocation only while health samples are fresh.

#![forbid(unsafe_code)]

pub mod decision;
pub mod filters;
pub mod health;
pub mod kind;
pub mod magnitude;
pub mod thau;
pub mod threshold;

use decision::Isolator;
use filters::Lpf1;
use health::{HealthEstimate, HealthObserver};
use magnitude::MagnitudeEstimator;
use shared_types::samples::{FdiPhase, LAYOUT_VERSION, NO_TICK, fault_kind};
use shared_types::{
    CommandSample, FlightMode, GRAVITY_MPS2, HealthSample, Scenario, SensorSample, TICK_S,
    VehicleParams,
};
use thau::{Thau, ThauGains};
use threshold::AdaptiveThreshold;

/// FDI tuning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FdiConfig {
    /// Thau observer gains.
    pub thau: ThauGains,
    /// k_σ of the rate residual thresholds.
    pub k_sigma_rate: f64,
    /// Smallest rate threshold, rad/s.
    pub floor_rate_radps: f64,
    /// k_σ of the angle residual thresholds (reported, not used to decide).
    pub k_sigma_att: f64,
    /// Smallest angle threshold, rad.
    pub floor_att_rad: f64,
    /// k_σ of the health threshold.
    pub k_sigma_w: f64,
    /// Smallest health threshold δ_w.
    pub floor_w: f64,
    /// Low-pass time constant of the rate residual, s.
    pub residual_tau_s: f64,
    /// Persistence window, ticks.
    pub persist_ticks: u32,
    /// Time after take-off before decisions start, s.
    pub settle_s: f64,
    /// Altitude above which the vehicle counts as clear of the ground, m.
    pub clear_alt_m: f64,
    /// Online threshold time constant, s.
    pub learn_tau_s: f64,
    /// Thrust-trim time constant in nominal flight, s.
    pub trim_tau_s: f64,
    /// Slow-path CUSUM reference κ on a motor's loss (0 disables; [`decision`]): half the 5 %
    /// loss issue 9 aims to find.
    pub cusum_ref_w: f64,
    /// Slow-path CUSUM decision limit h, loss·ticks: a steady 5 % loss seen by both observers
    /// every tick declares after 100 ticks; measured over 40 runs each (`smallest_loss`), 5 %
    /// in 0.15 s median, 0.24 s worst, and no false alarm there, in the thesis matrix, in
    /// 60 nominal flights or in the 11-seed sweep.
    pub cusum_limit_w: f64,
}

impl Default for FdiConfig {
    fn default() -> Self {
        Self {
            thau: ThauGains::default(),
            k_sigma_rate: 5.0,
            floor_rate_radps: 0.03,
            k_sigma_att: 5.0,
            floor_att_rad: 0.01,
            k_sigma_w: 5.0,
            floor_w: 0.05,
            residual_tau_s: 0.004,
            persist_ticks: 8,
            settle_s: 3.0,
            clear_alt_m: 0.5,
            learn_tau_s: 2.0,
            trim_tau_s: 5.0,
            cusum_ref_w: 0.025,
            cusum_limit_w: 2.5,
        }
    }
}

/// The fault detection and isolation system.
#[derive(Debug, Clone)]
pub struct Fdi {
    cfg: FdiConfig,
    model: VehicleParams,
    a: [[f64; 4]; 4],
    thau: Thau,
    health: HealthObserver,
    rate_lpf: [Lpf1; 3],
    thr_rate: [AdaptiveThreshold; 3],
    thr_att: [AdaptiveThreshold; 3],
    thr_w: AdaptiveThreshold,
    isolator: Isolator,
    mag: [MagnitudeEstimator; 4],
    follow: [kind::CommandFollow; 4],
    rpm_exp: [f64; 4],
    motor_decay: f64,
    trim: f64,
    trim_primed: bool,
    phase: FdiPhase,
    armed_tick: u64,
    fault_mask: u8,
    isolated: u8,
    gamma: [f64; 4],
    kind: u8,
    quiet_until: u64,
    /// Consecutive ticks each declared motor's loss has been at least [`FAST_TOTAL_LOSS`].
    total_ticks: [u32; 4],
    /// Motors the command stops (`CommandSample::motor_stop`): no thrust expected, nothing to
    /// isolate.
    stopped: u8,
    /// Each declared motor's expected effective ω² at its declaration, RPM².
    declared_level: [f64; 4],
    /// W reported instead of the observer's per-motor estimate once a rotor is dead.
    reported_w: Option<[f64; 4]>,
    rejected: u32,
    last: HealthSample,
    last_estimate: HealthEstimate,
    ground_ticks: u64,
    rejoined: bool,
    held_cmd: Option<CommandSample>,
}

/// Ticks after a filter restart before its output is learned from.
pub const FILTER_SETTLE_TICKS: u64 = 200;

/// No new declaration for this long after a motor's kind changed, ticks.
pub const RECLASSIFY_QUIET_TICKS: u64 = 300;

/// Estimated loss from which a fault counts as a total loss of the rotor.
pub const TOTAL_LOSS: f64 = 0.85;

/// Instantaneous loss that, held for [`TOTAL_FAST_TICKS`] by a declared motor, counts as total
/// before the estimate settles. A dead rotor must be flown differently at once: every
/// millisecond its opposite rotor keeps pushing adds ≈ 0.1 rad/s of tumble about the diagonal
/// that no rotor can brake until the vehicle spins (controller-proc's `relaxed`). Measured on
/// 40 total-loss runs (4 motors × 5 seeds × hover and square, disturbed): with 0.85 here the
/// classification comes 21 ms after the onset and 8 runs turn over; with 0.7, 17 ms and none.
/// The price is that a loss of 70 % or more is flown as a dead rotor (two-rotor relaxed hover
/// and a landing) though four could still carry it; the thesis's largest loss is 40 %.
pub const FAST_TOTAL_LOSS: f64 = 0.7;

/// See [`FAST_TOTAL_LOSS`].
pub const TOTAL_FAST_TICKS: u32 = 3;

/// The fast total-loss rule also needs the motor to deliver at most this fraction of what it
/// delivered when declared: a *stuck* motor's apparent loss grows as large while the controller
/// raises its command, but it keeps giving its thrust (the two stuck scenarios: 0.73–0.83 of it
/// whenever their apparent loss is ≥ 0.7); a dead rotor's falls to nothing (0.29, 0.25, 0.21 in
/// the rule's three ticks in total-m1-hover, then on to 0).
pub const FAST_TOTAL_DELIVERED: f64 = 0.5;

/// Fewer ground samples than this before arming means the FDI joined an armed vehicle.
pub const MIN_GROUND_TICKS: u64 = 500;

impl Fdi {
    /// FDI for `scenario` with the autopilot's model (the scenario's model errors applied).
    pub fn new(scenario: &Scenario) -> Self {
        Self::with_config(scenario, FdiConfig::default())
    }

    /// FDI with explicit tuning.
    pub fn with_config(scenario: &Scenario, cfg: FdiConfig) -> Self {
        let model = scenario.autopilot_params();
        let h = TICK_S;
        let rate =
            AdaptiveThreshold::new(cfg.k_sigma_rate, cfg.floor_rate_radps, cfg.learn_tau_s, h);
        let att = AdaptiveThreshold::new(cfg.k_sigma_att, cfg.floor_att_rad, cfg.learn_tau_s, h);
        Self {
            cfg,
            model,
            a: model.effectiveness(),
            thau: Thau::new(&model, cfg.thau),
            health: HealthObserver::new(&model, h),
            rate_lpf: [Lpf1::new(cfg.residual_tau_s, h); 3],
            thr_rate: [rate; 3],
            thr_att: [att; 3],
            thr_w: AdaptiveThreshold::new(cfg.k_sigma_w, cfg.floor_w, cfg.learn_tau_s, h),
            isolator: Isolator::new(cfg.persist_ticks)
                .with_cusum(cfg.cusum_ref_w, cfg.cusum_limit_w),
            mag: core::array::from_fn(|_| MagnitudeEstimator::new()),
            follow: [kind::CommandFollow::default(); 4],
            rpm_exp: [0.0; 4],
            motor_decay: (-h / model.motor_tau_s).exp(),
            trim: 1.0,
            trim_primed: false,
            phase: FdiPhase::Learning,
            armed_tick: 0,
            fault_mask: 0,
            isolated: 0,
            gamma: [0.0; 4],
            kind: 0,
            quiet_until: 0,
            total_ticks: [0; 4],
            stopped: 0,
            declared_level: [0.0; 4],
            reported_w: None,
            rejected: 0,
            last: HealthSample::zeroed(),
            last_estimate: HealthEstimate::default(),
            ground_ticks: 0,
            rejoined: false,
            held_cmd: None,
        }
    }

    /// Current phase.
    pub fn phase(&self) -> FdiPhase {
        self.phase
    }

    /// Thrust trim `s` learned in flight.
    pub fn trim(&self) -> f64 {
        self.trim
    }

    /// True when this FDI joined an armed vehicle (no ground phase).
    pub fn rejoined(&self) -> bool {
        self.rejoined
    }

    /// Sensor samples rejected so far.
    pub fn rejected(&self) -> u32 {
        self.rejected
    }

    /// Advance the motor model (eq. 4.23) with the command applied over the last tick; returns the
    /// interval-mean expected ω² per motor, RPM².
    fn advance_motors(&mut self, cmd: Option<&CommandSample>) -> ([f64; 4], bool) {
        // No command for this tick: the plant holds the last one (zero-order hold), so does the
        // model. Only a command that says so disarms.
        if let Some(c) = cmd {
            self.held_cmd = Some(*c);
        }
        let cmd = self.held_cmd.as_ref();
        let armed = cmd.is_some_and(|c| c.flight_mode().is_some_and(FlightMode::is_armed));
        self.stopped = cmd.map_or(0, |c| c.motor_stop);
        let mut mean_sq = [0.0; 4];
        for m in 0..4 {
            let target = match cmd {
                // A stopped motor (ESC disarmed output) spins down to 0, not to idle.
                Some(c) if armed && c.motor_stop & (1 << m) == 0 => {
                    self.model.rpm_from_throttle(c.throttle[m])
                }
                _ => 0.0,
            };
            let before = self.rpm_exp[m];
            self.rpm_exp[m] = target + (before - target) * self.motor_decay;
            mean_sq[m] = 0.5 * (before * before + self.rpm_exp[m] * self.rpm_exp[m]);
        }
        (mean_sq, armed)
    }

    /// One FDI step: SensorSample k and the command applied over [t_{k−1}, t_k] (`None` before
    /// the first command). A sample that fails validation is counted and ignored: the previous
    /// health is repeated for this tick and no state but the motor model moves.
    pub fn step(&mut self, s: &SensorSample, cmd: Option<&CommandSample>) -> HealthSample {
        let cmd = cmd.filter(|c| c.validate().is_ok());
        let (mut omega_sq, armed) = self.advance_motors(cmd);
        if let Some(j) = self.stuck_motor() {
            // A stuck motor turns at its own speed, not at its command's.
            omega_sq[j] = self.follow[j].delivered() / self.trim.max(0.1);
        } else if let Some(j) = self.dead_motor() {
            // A dead rotor gives nothing.
            omega_sq[j] = 0.0;
        }
        if s.validate().is_err() {
            self.rejected = self.rejected.saturating_add(1);
            let mut h = self.last;
            h.tick = s.tick;
            h.sensor_stamp_ns = s.stamp_ns;
            h.rejected = self.rejected;
            self.last = h;
            return h;
        }

        // Phase transitions.
        if !armed {
            self.phase = if self.fault_mask == 0 {
                FdiPhase::Learning
            } else {
                self.phase
            };
        } else if self.phase == FdiPhase::Learning {
            // Take-off: initialise the observer from this one measurement (thesis §5.1.1).
            self.thau
                .initialise(s.pos_ned_m, s.vel_ned_mps, s.euler_rad, s.gyro_radps);
            self.health.reset();
            self.phase = FdiPhase::Settling;
            self.armed_tick = s.tick;
            self.rejoined = self.ground_ticks < MIN_GROUND_TICKS;
        }
        let alt = -s.pos_ned_m[2];
        let clear = alt > self.cfg.clear_alt_m;

        // Thau observer, driven by the wrench the commands produce (with the declared losses).
        let v: [f64; 4] = core::array::from_fn(|m| self.trim * (1.0 - self.gamma[m]) * omega_sq[m]);
        let u: [f64; 4] = core::array::from_fn(|r| (0..4).map(|c| self.a[r][c] * v[c]).sum());
        let weight = self.model.mass_kg * GRAVITY_MPS2;
        let grounded = !armed || (alt < 0.1 && u[0] < 0.95 * weight);
        let r = self.thau.step(
            &u,
            &s.pos_ned_m,
            &s.euler_rad,
            &s.gyro_radps,
            TICK_S,
            grounded,
        );
        let rate: [f64; 3] = core::array::from_fn(|i| self.rate_lpf[i].update(r.rate_radps[i]));

        // Health observer.
        let est = if armed {
            self.health.update(
                &s.gyro_radps,
                s.accel_mps2[2],
                &omega_sq,
                &self.gamma,
                self.trim,
            )
        } else {
            HealthEstimate {
                w: [1.0; 4],
                w_new: [1.0; 4],
                ..HealthEstimate::default()
            }
        };
        self.last_estimate = est;

        match self.phase {
            FdiPhase::Learning => {
                self.ground_ticks += 1;
                for i in 0..3 {
                    self.thr_rate[i].learn_ground(rate[i]);
                    self.thr_att[i].learn_ground(r.att_rad[i]);
                }
            }
            FdiPhase::Settling => {
                // The health filters restart at take-off (or on rejoining): learn nothing from
                // them until they have settled (10 time constants of the 20 Hz filter).
                let filters_settled = s.tick.saturating_sub(self.armed_tick) >= FILTER_SETTLE_TICKS;
                if clear && filters_settled && est.thrust_exp > 0.5 * weight {
                    // Converge the trim quickly while clear of the ground and not yet deciding.
                    let ratio = est.thrust_est / est.thrust_exp;
                    if !self.trim_primed {
                        self.trim = ratio;
                        self.trim_primed = true;
                    } else {
                        self.trim += (TICK_S / 0.3) * (ratio - self.trim);
                    }
                    if self.rejoined {
                        // No ground phase to learn from: the flight is the baseline.
                        for i in 0..3 {
                            self.thr_rate[i].learn_ground(rate[i]);
                            self.thr_att[i].learn_ground(r.att_rad[i]);
                        }
                    }
                    self.learn(&rate, &r.att_rad, &est, true);
                }
                let settled = (s.tick - self.armed_tick) as f64 * TICK_S >= self.cfg.settle_s;
                if settled && clear && self.trim_primed {
                    self.phase = FdiPhase::Monitoring;
                }
            }
            _ => {
                let delta: [f64; 3] = core::array::from_fn(|i| self.thr_rate[i].delta());
                let delta_w = self.thr_w.delta();
                // A declared motor now giving *more* than its estimate says (its loss shrank or
                // went away, and the allocation over-compensates) explains the residuals by
                // itself until its estimate catches up: no new declaration meanwhile.
                // Likewise for a while after a motor was classified stuck or total: the
                // allocation changes its law and the vehicle settles into it.
                // And for good once a rotor is dead: the vehicle flies on two rotors in relaxed
                // hover, with no allocation left to reconfigure, and the residual models (four
                // rotors, small rates) do not hold through the tumble and spin of that mode.
                let excused = s.tick < self.quiet_until
                    || self.dead_motor().is_some()
                    || (0..4)
                        .any(|j| self.fault_mask & (1 << j) != 0 && est.w_new[j] > 1.0 + delta_w);
                let mut votes = if excused {
                    [0; 3]
                } else {
                    decision::votes(&rate, &delta)
                };
                // Judged against what is already known: a declared loss leaves W_new ≈ 1.
                let mut w_iso = est.w_new;
                if let Some(j) = self.stuck_motor().or_else(|| self.dead_motor()) {
                    // Reduced attitude: the heading is not controlled, so neither the yaw
                    // residual nor the yaw torque says anything about the rotors. The other
                    // three motors' W follow from thrust, roll and pitch alone, the stuck
                    // motor's thrust being known.
                    votes[2] = 0;
                    let g = self
                        .health
                        .losses(&est, 0b1111 & !(1 << j) & !self.stopped, self.trim);
                    w_iso = core::array::from_fn(|m| if m == j { 1.0 } else { 1.0 - g[m] });
                    // Reported W: the dead rotor gives nothing, a stopped one is not judged (1),
                    // the others are what the joint fit says (the per-motor observer assumes
                    // four rotors and a held heading). Not updated on the ground, where the
                    // ground carries the weight.
                    if clear {
                        self.reported_w = self.dead_motor().map(|d| {
                            core::array::from_fn(|m| match m {
                                _ if m == d => 0.0,
                                _ if self.stopped & (1 << m) != 0 => 1.0,
                                _ => w_iso[m],
                            })
                        });
                    }
                }
                // A stopped motor gives no thrust by command: there is nothing to isolate on it.
                for (m, w) in w_iso.iter_mut().enumerate() {
                    if self.stopped & (1 << m) != 0 {
                        *w = 1.0;
                    }
                }
                // The slow path waits while a declared motor's estimate is catching up with a
                // change (an intermittent loss coming back leaves part of itself on the others
                // until then).
                if (0..4).any(|j| self.fault_mask & (1 << j) != 0 && self.mag[j].unsettled()) {
                    self.isolator.restart_slow();
                }
                if let Some(m) = self
                    .isolator
                    .update(&votes, &w_iso, delta_w, self.fault_mask)
                {
                    self.fault_mask |= 1 << m;
                    self.isolated = m as u8 + 1;
                    self.mag[m].start();
                    self.follow[m].reset();
                    self.total_ticks[m] = 0;
                    self.declared_level[m] = self.trim * est.omega_sq_exp[m];
                }
                let quiet = !self.isolator.suspicious() && self.fault_mask == 0;
                if quiet && est.thrust_exp > 0.5 * weight {
                    let ratio = est.thrust_est / est.thrust_exp;
                    self.trim += (TICK_S / self.cfg.trim_tau_s) * (ratio - self.trim);
                }
                self.learn(&rate, &r.att_rad, &est, quiet);
                let g = self.health.losses(&est, self.fault_mask, self.trim);
                for m in 0..4 {
                    if self.fault_mask & (1 << m) != 0 {
                        self.gamma[m] = self.mag[m].update(g[m]);
                        let x = self.trim * est.omega_sq_exp[m];
                        let delivered = (1.0 - g[m]) * x;
                        self.total_ticks[m] = if g[m] >= FAST_TOTAL_LOSS
                            && delivered <= FAST_TOTAL_DELIVERED * self.declared_level[m]
                        {
                            self.total_ticks[m].saturating_add(1)
                        } else {
                            0
                        };
                        self.follow[m].update(x, (1.0 - g[m]) * x);
                        let k = self.classify(m);
                        if k != fault_kind::of(self.kind, m) {
                            self.quiet_until = s.tick + RECLASSIFY_QUIET_TICKS;
                        }
                        self.kind = fault_kind::with(self.kind, m, k);
                        if k == fault_kind::TOTAL {
                            // A dead rotor's loss is all of it; once it is modelled as giving
                            // nothing, the observer cannot see it any more.
                            self.gamma[m] = 1.0;
                        }
                    }
                }
                self.phase = match self.isolated {
                    0 => FdiPhase::Monitoring,
                    j => self.mag[usize::from(j - 1)].phase(),
                };
            }
        }

        let h = HealthSample {
            tick: s.tick,
            stamp_ns: 0,
            sensor_stamp_ns: s.stamp_ns,
            cmd_tick: cmd.map_or(NO_TICK, |c| c.tick),
            layout_version: LAYOUT_VERSION,
            fault_mask: self.fault_mask,
            isolated_motor: self.isolated,
            phase: self.phase as u8,
            kind: self.kind,
            residual_rad: r.att_rad,
            residual_radps: rate,
            threshold_rad: core::array::from_fn(|i| self.thr_att[i].delta()),
            threshold_radps: core::array::from_fn(|i| self.thr_rate[i].delta()),
            health_w: self
                .reported_w
                .unwrap_or(est.w)
                .map(|w| if w.is_finite() { w } else { 1.0 }),
            health_delta: self.thr_w.delta(),
            gamma: self.gamma,
            rejected: self.rejected,
            stuck_rpm: self.stuck_rpm() as f32,
        };
        self.last = h;
        h
    }

    /// Kind of declared motor `m` (0-based) from its loss estimate's history: stuck once its
    /// thrust stopped following its command ([`kind`]); intermittent once the loss went away and
    /// came back; total once the held or settled estimate reaches [`TOTAL_LOSS`] (or the
    /// instantaneous one stays above [`FAST_TOTAL_LOSS`] for [`TOTAL_FAST_TICKS`]); else loss of
    /// effectiveness. The first kind other than loss is kept (a stuck motor's apparent loss
    /// changes with its command and would otherwise read as intermittent).
    fn classify(&self, m: usize) -> u8 {
        let now = fault_kind::of(self.kind, m);
        let mag = &self.mag[m];
        if now != fault_kind::LOSS {
            now
        } else if self.follow[m].stuck() {
            fault_kind::STUCK
        } else if mag.reappeared() > 0 {
            fault_kind::INTERMITTENT
        } else if mag.peak() >= TOTAL_LOSS || self.total_ticks[m] >= TOTAL_FAST_TICKS {
            fault_kind::TOTAL
        } else {
            fault_kind::LOSS
        }
    }

    /// The first motor classified stuck (0-based).
    fn stuck_motor(&self) -> Option<usize> {
        (0..4).find(|&m| {
            self.fault_mask & (1 << m) != 0 && fault_kind::of(self.kind, m) == fault_kind::STUCK
        })
    }

    /// The first motor classified as a total loss (0-based).
    fn dead_motor(&self) -> Option<usize> {
        (0..4).find(|&m| {
            self.fault_mask & (1 << m) != 0 && fault_kind::of(self.kind, m) == fault_kind::TOTAL
        })
    }

    /// Effective speed of the first motor classified stuck, RPM (0 none).
    fn stuck_rpm(&self) -> f64 {
        self.stuck_motor()
            .map_or(0.0, |m| self.follow[m].delivered().max(0.0).sqrt())
    }

    fn learn(&mut self, rate: &[f64; 3], att: &[f64; 3], est: &HealthEstimate, allowed: bool) {
        for i in 0..3 {
            self.thr_rate[i].learn_flight(rate[i], allowed);
            self.thr_att[i].learn_flight(att[i], allowed);
        }
        for m in 0..4 {
            self.thr_w.learn_flight(1.0 - est.w_new[m], allowed);
        }
    }
}
