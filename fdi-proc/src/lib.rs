//! # fdi-proc — actuator fault detection, isolation and magnitude estimation (thesis ch. 4)
//!
//! [`Fdi::step`] takes SensorSample k and the CommandSample that drove the vehicle over
//! [t_{k−1}, t_k] — what a real autopilot sees, never the truth — and returns HealthSample k.
//! It composes small parts, each with its own state (Figure 4.1):
//!
//! - [`motor_model`] (eq. 4.23): expected speeds from the commanded throttles;
//! - [`thau`]: nonlinear Thau observer → attitude and attitude-rate residuals;
//! - [`health`]: dynamic-inversion observer → thrust effectiveness W per motor;
//! - [`threshold`]: adaptive thresholds learned on the ground, updated in flight;
//! - [`decision`]: Table 4.1 sign isolation, both observers agreeing over a persistence window,
//!   and a sequential test for losses below the health threshold;
//! - [`tracking`]: the declared motors — [`magnitude`] (two-stage γ̂, §4.5) and the fault kind
//!   ([`kind`]: stuck or not, from whether the motor's thrust follows its command).
//!
//! Beyond the thesis: several declared motors get their magnitudes jointly
//! ([`health::HealthObserver::losses`]); each declared motor gets a kind in `HealthSample.kind`;
//! no new declaration is made while a declared motor delivers more than its estimate says, or
//! for a while after a kind changed; a motor classified stuck (or dead) is modelled at its own
//! speed and the decisions drop the yaw channel, which the reduced-attitude controller no longer
//! steers. After a declaration the observers' model includes the estimated loss, so the
//! residuals return to noise and a later fault on another motor can still be seen.
//!
//! ## Phases (thesis §5.1.1; docs/ARCHITECTURE.md §9)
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
//! (the only data there is). It decides again after [`FdiConfig::settle_s`]. A fault already
//! present while it rejoins is learned as normal; that is the price of having no history, and
//! the reason the controller keeps the last allocation only while health samples are fresh.

#![forbid(unsafe_code)]

pub mod com;
pub mod companion;
pub mod decision;
pub mod drag;
pub mod filters;
pub mod health;
pub mod kind;
pub mod magnitude;
pub mod motor_model;
pub mod rate;
pub mod relaunch;
pub mod thau;
pub mod threshold;
pub mod tracking;

use com::ComEstimate;
use decision::{Finding, IsolationInputs, Isolator};
use drag::RotorDrag;
use filters::Lpf1;
use health::{HealthEstimate, HealthObserver, Known};
use motor_model::{MotorDrive, MotorModel};
use rate::Rate;
use shared_types::samples::{FdiPhase, LAYOUT_VERSION, NO_TICK};
use shared_types::{
    CommandSample, GRAVITY_MPS2, HealthSample, MOTORS, MotorSet, Scenario, SensorSample,
    VehicleParams,
};
use thau::{Thau, ThauGains};
use threshold::Thresholds;
use tracking::{DeclaredMotors, KindConfig};

/// FDI tuning (the measured reasons for the values: docs/TUNING.md).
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
    /// Time after lift-off before decisions start, s: the health filters and the Thau
    /// observer pass the lift-off transient.
    pub liftoff_settle_s: f64,
    /// An FDI that rejoined a flying vehicle decides after learning its baseline for this long, s.
    pub settle_s: f64,
    /// Climb speed (m/s up) or height (m), both low-passed (20 ms, well above the position and
    /// velocity noise), that says the vehicle has lifted off.
    pub liftoff_climb_mps: f64,
    /// See [`FdiConfig::liftoff_climb_mps`].
    pub liftoff_alt_m: f64,

    /// Altitude above which the vehicle counts as clear of the ground, m.
    pub clear_alt_m: f64,
    /// Altitude below which a vehicle whose commands do not carry its weight rests on the
    /// ground (the observer then models the contact), m.
    pub ground_alt_m: f64,
    /// Online threshold time constant, s.
    pub learn_tau_s: f64,
    /// Thrust-trim time constant, s: it follows what all four motors share (the median of their
    /// W), which one motor's loss, sudden or slow, does not move; so it may be fast, and a heavier
    /// vehicle or a wrong k_t is learned within a second.
    pub trim_tau_s: f64,
    /// Thrust-trim time constant while climbing out of the ground effect (below
    /// [`FdiConfig::clear_alt_m`], nothing declared, once the yaw channel shows the lift-off
    /// state, [`com::YAW_CATCH_UP_S`]), s: the ground effect fades by a quarter of the thrust
    /// per throttle within the first rotor diameter, 0.25 % a tick in a brisk climb, and the
    /// trim follows the scale the four W share ([`com::shared_scale`]) instead of their median.
    pub trim_liftoff_tau_s: f64,
    /// Thrust-trim time constant with motors declared (from the joint fit's common scale), s.
    pub trim_declared_tau_s: f64,
    /// Fraction of the weight the commanded thrust must reach before the trim learns (below it
    /// the ground or the spin-up carries the rest).
    pub trim_min_thrust: f64,
    /// Ticks after a filter restart before its output is learned from (10 time constants of the
    /// 20 Hz health filters).
    pub filter_settle_ticks: u64,
    /// Fewer ground samples than this before arming means the FDI joined an armed vehicle.
    pub min_ground_ticks: u64,
    /// Slow-path CUSUM reference κ on a motor's loss (0 disables; [`decision`]): half the
    /// smallest loss to be found (5 %).
    pub cusum_ref_w: f64,
    /// Slow-path CUSUM decision limit h, loss·ticks: a steady 5 % loss seen by both observers
    /// every tick declares after 100 ticks.
    pub cusum_limit_w: f64,
    /// Rules of the fault kinds.
    pub kinds: KindConfig,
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
            liftoff_settle_s: 0.03,
            settle_s: 3.0,
            liftoff_climb_mps: 0.2,
            liftoff_alt_m: 0.1,

            clear_alt_m: 0.5,
            ground_alt_m: 0.1,
            learn_tau_s: 2.0,
            trim_tau_s: 0.3,
            trim_liftoff_tau_s: 0.01,
            trim_declared_tau_s: 5.0,
            trim_min_thrust: 0.5,
            filter_settle_ticks: 200,
            min_ground_ticks: 500,
            cusum_ref_w: 0.025,
            cusum_limit_w: 2.5,
            kinds: KindConfig::default(),
        }
    }
}

impl FdiConfig {
    /// This tuning with a vehicle file's `[fdi]` overrides.
    pub fn tuned(mut self, t: &shared_types::vehicle::FdiTuning) -> Self {
        if let Some(v) = t.liftoff_settle_s {
            self.liftoff_settle_s = v;
        }
        if let Some(v) = t.floor_w {
            self.floor_w = v;
        }
        if let Some(v) = t.floor_rate_radps {
            self.floor_rate_radps = v;
        }
        if let Some(v) = t.persist_s {
            // In ticks of 1 kHz, like the rest of this tuning ([`FdiConfig::at`] scales them).
            self.persist_ticks = (v * 1000.0).round().max(1.0) as u32;
        }
        if t.slow_path == Some(false) {
            self.cusum_ref_w = 0.0;
        }
        self
    }

    /// This tuning (its counts in ticks of 1 kHz) with every count in ticks of `rate`: the same
    /// durations. At 1 kHz, itself.
    pub fn at(mut self, rate: Rate) -> Self {
        self.persist_ticks = rate.ticks_u32(self.persist_ticks);
        self.filter_settle_ticks = rate.ticks(self.filter_settle_ticks);
        self.min_ground_ticks = rate.ticks(self.min_ground_ticks);
        // A limit in loss·ticks: the same loss held as long declares.
        if rate != Rate::THESIS {
            self.cusum_limit_w *= rate.hz() / Rate::THESIS.hz();
        }
        let k = &mut self.kinds;
        k.fast_total_ticks = rate.ticks_u32(k.fast_total_ticks);
        k.reclassify_quiet_ticks = rate.ticks(k.reclassify_quiet_ticks);
        k.level_change_quiet_ticks = rate.ticks(k.level_change_quiet_ticks);
        self
    }
}

/// What the two observers made of one sensor sample.
#[derive(Debug, Clone, Copy)]
struct Observation {
    /// Thau attitude residuals, rad.
    att: [f64; 3],
    /// Low-passed Thau rate residuals, rad/s.
    rate: [f64; 3],
    /// The yaw one in units of its threshold ([`Fdi::yaw_rate_share`]).
    yaw_share: f64,
    /// The health observer's estimate.
    est: HealthEstimate,
    /// Collective thrust the model gives, the declared losses included, N: the thrust the
    /// offset's torque was added at.
    thrust_n: f64,
    /// Clear of the ground ([`FdiConfig::clear_alt_m`]).
    clear: bool,
    /// The measured climb speed, unfiltered, above [`FdiConfig::liftoff_climb_mps`] (the
    /// Monte-Carlo draws velocity noise of at most 0.05 m/s, a quarter of that threshold).
    climbing: bool,
}

/// The thrust trim `s`: the common scale of all four rotors that cannot be told from a model
/// error (the autopilot's k_t, a heavier vehicle), learned in nominal flight as PX4's
/// hover-thrust estimator does, frozen once a fault is suspected.
///
/// It learns **only what is common to all four motors**. The collective thrust ratio would also
/// take in a quarter of one weak motor's loss (a motor weak from take-off, or one wearing slowly
/// before it is declared), which then hides that motor's W and biases its γ̂ for the rest of the
/// flight. So the trim follows the median of the four motors' effectiveness `W_new` (each from
/// the thrust, roll, pitch and yaw channels together): one motor that deviates moves the median
/// not at all, a scale common to all four moves it fully.
#[derive(Debug, Clone, Copy)]
struct Trim {
    value: f64,
    primed: bool,
}

impl Trim {
    /// Move towards the common scale (the median of the four W) with time constant `tau_s`,
    /// stepped every `h` s.
    fn learn(&mut self, est: &HealthEstimate, tau_s: f64, h: f64) {
        self.follow(median4(est.w_new), tau_s, h);
    }

    /// Move towards the scale all four motors share by the pattern of their W
    /// ([`com::shared_scale`]), which one motor's loss does not move once the yaw channel shows
    /// it, with time constant `tau_s`, stepped every `h` s.
    fn learn_common(&mut self, est: &HealthEstimate, tau_s: f64, h: f64) {
        self.follow(com::shared_scale(&est.w_new), tau_s, h);
    }

    /// Move towards `common` (relative to the trim held now) with time constant `tau_s`,
    /// stepped every `h` s; the first sample takes it at once. A non-finite or non-positive
    /// scale is ignored.
    fn follow(&mut self, common: f64, tau_s: f64, h: f64) {
        if !common.is_finite() || common <= 0.0 {
            return;
        }
        if self.primed {
            self.value *= 1.0 + (h / tau_s) * (common - 1.0);
        } else {
            self.value *= common;
            self.primed = true;
        }
    }
}

/// Median of four values (the mean of the middle two).
fn median4(mut v: [f64; 4]) -> f64 {
    v.sort_by(f64::total_cmp);
    0.5 * (v[1] + v[2])
}

/// How long after the lift-off a climb out of the ground effect may still be under way, s (the
/// missions climb the first 0.5 m in well under a second; a vehicle that hovers lower is then
/// in steady ground effect, which moves no W).
const CLIMB_OUT_S: f64 = 2.0;

/// Time constant of the climb-speed filter that sees the lift-off, s.
const LIFTOFF_CLIMB_TAU_S: f64 = 0.02;

/// Share of the weight below which the modelled collective counts the vehicle grounded for the
/// Thau observer (it holds the observer to the measurements there).
const GROUNDED_SHARE: f64 = 0.95;

/// Share of the weight the modelled collective reaches before the vehicle may have left its
/// feet: at rest the ground effect gives the rotors up to 4/3 of their free-air thrust (the
/// bound of the Cheeseman–Bennett law, [`shared_types::params::GROUND_RATIO_MAX`]), so it may
/// lift off at 3/4 of its weight by the model. The health observer's yaw channel is held below
/// it ([`health::Known::grounded`]); the Thau observer's test waits for [`GROUNDED_SHARE`], which in the
/// ground effect is already free flight, and a hold that long hid the first moments of it.
const HELD_SHARE: f64 =
    1.0 - shared_types::params::GROUND_RATIO_MAX * shared_types::params::GROUND_RATIO_MAX;

/// No excess (a motor stuck high) is declared in the first second of monitoring, ticks.
const EXCESS_AFTER_TICKS: u64 = 1000;

/// The fault detection and isolation system.
#[derive(Debug, Clone)]
pub struct Fdi {
    cfg: FdiConfig,
    rate: Rate,
    model: VehicleParams,
    a: [[f64; 4]; 4],
    motors: MotorModel,
    thau: Thau,
    rate_lpf: [Lpf1; 3],
    /// The yaw rate residual in units of its threshold, sustained
    /// ([`decision::YAW_SUSTAIN_TAU_S`]).
    yaw_sustained: Lpf1,
    /// The last loss declared, whose diagonal stands on trial for a while.
    recovery: decision::Recovery,
    /// Landed with motors declared: what was found is held until the next flight settles.
    relaunch: relaunch::Relaunch,
    health: HealthObserver,
    thresholds: Thresholds,
    trim: Trim,
    /// The centre-of-mass offset the torques show.
    com: ComEstimate,
    /// The rotor-drag moment the in-plane force makes.
    drag: RotorDrag,
    isolator: Isolator,
    declared: DeclaredMotors,
    /// W reported instead of the observer's per-motor estimate once a rotor is dead.
    reported_w: Option<[f64; 4]>,
    phase: FdiPhase,
    armed_tick: u64,
    /// Tick the vehicle lifted off (after the last arming).
    liftoff: Option<u64>,
    /// Climb speed and height, low-passed, m/s and m (up).
    climb: Lpf1,
    height: Lpf1,
    /// Tick decisions started.
    monitoring_since: u64,
    ground_ticks: u64,
    rejoined: bool,
    rejected: u32,
    guarded: u32,
    resyncs: u32,
    /// No decision and no learning before this tick (the observers were started over).
    resync_until: u64,
    /// Judges the offset's error beside one declared motor ([`com::BesideDeclared`]).
    beside: com::BesideDeclared,
    last: HealthSample,
    last_good: HealthSample,
}

impl Fdi {
    /// FDI for `scenario` with the autopilot's model (the scenario's model errors applied).
    pub fn new(scenario: &Scenario) -> Self {
        Self::with_config(scenario, FdiConfig::default())
    }

    /// FDI with explicit tuning.
    pub fn with_config(scenario: &Scenario, cfg: FdiConfig) -> Self {
        Self::for_model(scenario.autopilot_params(), cfg)
    }

    /// FDI for a vehicle the autopilot believes to be `model`, at 1 kHz.
    pub fn for_model(model: VehicleParams, cfg: FdiConfig) -> Self {
        Self::for_vehicle(model, Rate::THESIS, cfg)
    }

    /// FDI for a vehicle the autopilot believes to be `model`, stepped at `rate` (what a flight
    /// log's replay uses: no scenario, only the vehicle); `cfg` as tuned at 1 kHz.
    pub fn for_vehicle(model: VehicleParams, rate: Rate, cfg: FdiConfig) -> Self {
        let h = rate.h();
        let cfg = cfg.at(rate);
        Self {
            cfg,
            rate,
            model,
            a: model.effectiveness(),
            motors: MotorModel::new(&model, h),
            thau: Thau::new(&model, cfg.thau),
            rate_lpf: [Lpf1::new(cfg.residual_tau_s, h); 3],
            yaw_sustained: Lpf1::new(decision::YAW_SUSTAIN_TAU_S, h),
            recovery: decision::Recovery::default(),
            relaunch: relaunch::Relaunch::new((cfg.liftoff_settle_s * rate.hz()).ceil() as u64),
            health: HealthObserver::new(&model, h),
            thresholds: Thresholds::new(&cfg, rate),
            trim: Trim {
                value: 1.0,
                primed: false,
            },
            com: ComEstimate::new(model.arm_m),
            drag: RotorDrag::new(model.mass_kg, model.arm_m, h),
            isolator: Self::isolator(&cfg, rate),
            declared: DeclaredMotors::new(cfg.kinds, rate),
            reported_w: None,
            phase: FdiPhase::Learning,
            armed_tick: 0,
            liftoff: None,
            climb: Lpf1::new(LIFTOFF_CLIMB_TAU_S, h),
            height: Lpf1::new(LIFTOFF_CLIMB_TAU_S, h),
            monitoring_since: 0,
            ground_ticks: 0,
            rejoined: false,
            rejected: 0,
            guarded: 0,
            resyncs: 0,
            resync_until: 0,
            beside: com::BesideDeclared::new(rate.hz()),
            last: HealthSample::zeroed(),
            last_good: HealthSample::zeroed(),
        }
    }

    fn isolator(cfg: &FdiConfig, rate: Rate) -> Isolator {
        Isolator::new(cfg.persist_ticks)
            .with_cusum(cfg.cusum_ref_w, cfg.cusum_limit_w)
            .with_pointed_hold(rate.ticks_u32(decision::POINTED_HOLD_TICKS))
            .with_marginal_hold(rate.ticks_u32(decision::MARGINAL_HOLD_TICKS))
    }

    /// The rate the FDI is stepped at.
    pub fn rate(&self) -> Rate {
        self.rate
    }

    /// Current phase.
    pub fn phase(&self) -> FdiPhase {
        self.phase
    }

    /// Thrust trim `s` learned in flight.
    pub fn trim(&self) -> f64 {
        self.trim.value
    }

    /// True when this FDI joined an armed vehicle (no ground phase).
    pub fn rejoined(&self) -> bool {
        self.rejoined
    }

    /// Sensor samples rejected so far.
    pub fn rejected(&self) -> u32 {
        self.rejected
    }

    /// The declared motors and what is known of them (for logging and studies).
    pub fn declared(&self) -> &DeclaredMotors {
        &self.declared
    }

    /// One FDI step: SensorSample k and the command applied over [t_{k−1}, t_k] (`None` before
    /// the first command). A sample that fails validation is counted and ignored: the previous
    /// health is repeated for this tick and no state but the motor model moves.
    pub fn step(&mut self, s: &SensorSample, cmd: Option<&CommandSample>) -> HealthSample {
        let cmd = cmd.filter(|c| c.validate().is_ok());
        let drive = self.motors.advance(cmd);
        let omega_sq = self.declared.modelled(drive.omega_sq);
        if s.validate().is_err() {
            return self.repeat_last(s);
        }
        self.update_phase(s, drive.armed);
        self.follow_landing(s, drive.armed);
        let obs = self.observe(s, &omega_sq, &drive);
        self.yaw_sustained.update(obs.yaw_share);
        match self.phase {
            FdiPhase::Learning => self.learn_on_ground(&obs),
            FdiPhase::Settling => self.settle(s, &obs),
            _ => self.monitor(s, &obs, drive.stopped),
        }
        let h = self.publish(s, cmd, &obs);
        if h.validate().is_ok() {
            return h;
        }
        // A non-finite value in the observers: never published. Hold the last health for this
        // tick and start the observers over from the measurements (declared faults stay).
        self.guarded = self.guarded.saturating_add(1);
        self.resync(s);
        self.last = self.last_good;
        self.last.tick = s.tick;
        self.last.sensor_stamp_ns = s.stamp_ns;
        self.last
    }

    /// Start the observers over from the measurement `s`: the Thau state from this sample, the
    /// health filters and the rate low-pass from scratch, the persistence counts cleared; no
    /// decision and no learning until the health filters have settled again
    /// ([`FdiConfig::filter_settle_ticks`]). What was learned (thresholds, trim) and what was
    /// declared stays. Used after a non-finite result and after a stall longer than the
    /// persistence window (stale residuals must not be decided on, and the observers cannot
    /// integrate over the ticks they missed).
    pub fn resync(&mut self, s: &SensorSample) {
        self.thau
            .initialise(s.pos_ned_m, s.vel_ned_mps, s.euler_rad, s.gyro_radps);
        self.health.reset();
        self.rate_lpf = [Lpf1::new(self.cfg.residual_tau_s, self.rate.h()); 3];
        self.yaw_sustained = Lpf1::new(decision::YAW_SUSTAIN_TAU_S, self.rate.h());
        self.isolator = Self::isolator(&self.cfg, self.rate);
        match self.phase {
            FdiPhase::Learning => {}
            FdiPhase::Settling => self.armed_tick = s.tick,
            _ => self.resync_until = s.tick + self.cfg.filter_settle_ticks,
        }
        if self.phase != FdiPhase::Learning {
            self.resyncs = self.resyncs.saturating_add(1);
        }
    }

    /// Non-finite results caught so far.
    pub fn guarded(&self) -> u32 {
        self.guarded
    }

    /// Times the observers were started over in flight.
    pub fn resyncs(&self) -> u32 {
        self.resyncs
    }

    /// A rejected sensor sample: count it and repeat the last health for this tick.
    fn repeat_last(&mut self, s: &SensorSample) -> HealthSample {
        self.rejected = self.rejected.saturating_add(1);
        self.last.tick = s.tick;
        self.last.sensor_stamp_ns = s.stamp_ns;
        self.last.rejected = self.rejected;
        self.last
    }

    /// Disarmed: learning (unless a fault was declared, which stays on the record). Arming:
    /// initialise the observer from this one measurement (thesis §5.1.1) and start settling.
    fn update_phase(&mut self, s: &SensorSample, armed: bool) {
        if !armed {
            if self.declared.mask().is_empty() {
                self.phase = FdiPhase::Learning;
            }
        } else if self.phase == FdiPhase::Learning {
            self.thau
                .initialise(s.pos_ned_m, s.vel_ned_mps, s.euler_rad, s.gyro_radps);
            self.health.reset();
            self.phase = FdiPhase::Settling;
            self.armed_tick = s.tick;
            self.liftoff = None;
            self.com = ComEstimate::new(self.model.arm_m);
            self.beside.stop();
            self.drag = RotorDrag::new(self.model.mass_kg, self.model.arm_m, self.rate.h());
            self.climb = Lpf1::new(LIFTOFF_CLIMB_TAU_S, self.rate.h());
            self.height = Lpf1::new(LIFTOFF_CLIMB_TAU_S, self.rate.h());
            self.rejoined = self.ground_ticks < self.cfg.min_ground_ticks;
        }
    }

    /// Run both observers on the sample: the Thau observer driven by the wrench the commands
    /// produce (the declared losses included), the health observer while armed.
    fn observe(
        &mut self,
        s: &SensorSample,
        omega_sq: &[f64; 4],
        drive: &MotorDrive,
    ) -> Observation {
        let armed = drive.armed;
        let alt = -s.pos_ned_m[2];
        let trim = self.trim.value;
        let gamma = *self.declared.gamma();
        let v: [f64; 4] = core::array::from_fn(|m| trim * (1.0 - gamma[m]) * omega_sq[m]);
        let mut u: [f64; 4] = core::array::from_fn(|r| (0..4).map(|c| self.a[r][c] * v[c]).sum());
        self.drag.sense([s.accel_mps2[0], s.accel_mps2[1]]);
        let offset = self.com.torque(u[0]);
        let flapping = self.drag.torque();
        let torque_bias = [offset[0] + flapping[0], offset[1] + flapping[1]];
        u[1] += torque_bias[0];
        u[2] += torque_bias[1];
        let grounded = !armed || self.on_feet(alt, u[0], GROUNDED_SHARE);
        let r = self.thau.step(
            &u,
            &s.pos_ned_m,
            &s.euler_rad,
            &s.gyro_radps,
            self.rate.h(),
            grounded,
        );
        let rate = core::array::from_fn(|i| self.rate_lpf[i].update(r.rate_radps[i]));
        let est = if armed {
            self.health.update(
                &s.gyro_radps,
                s.accel_mps2[2],
                omega_sq,
                &drive.omega_sq,
                &Known {
                    gamma,
                    trim,
                    torque_bias,
                    grounded: self.on_feet(alt, u[0], HELD_SHARE),
                },
            )
        } else {
            HealthEstimate {
                w: [1.0; 4],
                w_new: [1.0; 4],
                ..HealthEstimate::default()
            }
        };
        Observation {
            att: r.att_rad,
            rate,
            yaw_share: self.yaw_rate_share(rate[2]),
            est,
            thrust_n: u[0],
            clear: alt > self.cfg.clear_alt_m,
            climbing: -s.vel_ned_mps[2] > self.cfg.liftoff_climb_mps,
        }
    }

    /// With motors declared, hold what was found from a landing until the next flight has
    /// settled, and follow that flight afresh ([`relaunch`]).
    fn follow_landing(&mut self, s: &SensorSample, armed: bool) {
        let resumed = self.relaunch.update(
            s.tick,
            armed,
            !self.declared.mask().is_empty(),
            self.motion(s),
        );
        if resumed {
            self.declared.resume();
        }
    }

    /// How the vehicle moves near the ground ([`relaunch::Motion`]): the lift-off's climb speed
    /// and height ([`FdiConfig::liftoff_climb_mps`], [`FdiConfig::liftoff_alt_m`]) and the clear
    /// altitude ([`FdiConfig::clear_alt_m`]).
    fn motion(&self, s: &SensorSample) -> relaunch::Motion {
        let (alt, climb) = (-s.pos_ned_m[2], -s.vel_ned_mps[2]);
        if alt < self.cfg.clear_alt_m && climb < -self.cfg.liftoff_climb_mps {
            relaunch::Motion::Landing
        } else if self.lifting(climb, alt) {
            relaunch::Motion::Lifting
        } else {
            relaunch::Motion::Resting
        }
    }

    /// The lift-off's test: climbing faster than [`FdiConfig::liftoff_climb_mps`] (m/s, up) or
    /// higher than [`FdiConfig::liftoff_alt_m`] (m). The first lift-off applies it to the
    /// climb and height low-passed, a relaunch ([`Self::motion`]) to the sample's own.
    fn lifting(&self, climb_mps: f64, height_m: f64) -> bool {
        climb_mps > self.cfg.liftoff_climb_mps || height_m > self.cfg.liftoff_alt_m
    }

    /// The model's weight, N.
    fn weight(&self) -> f64 {
        self.model.mass_kg * GRAVITY_MPS2
    }

    /// The Thau yaw rate residual `yaw_radps` in units of its threshold (0 while there is no
    /// threshold).
    fn yaw_rate_share(&self, yaw_radps: f64) -> f64 {
        let delta = self.thresholds.rate_delta()[2];
        let share = yaw_radps / delta;
        if delta > 0.0 && share.is_finite() {
            share
        } else {
            0.0
        }
    }

    /// True when the commands ask for enough thrust for the trim to be learned.
    fn carries_weight(&self, est: &HealthEstimate) -> bool {
        est.thrust_exp > self.cfg.trim_min_thrust * self.weight()
    }

    /// Below the ground altitude with the modelled collective `collective_n` under `share` of
    /// the weight.
    fn on_feet(&self, alt: f64, collective_n: f64, share: f64) -> bool {
        alt < self.cfg.ground_alt_m && collective_n < share * self.weight()
    }

    /// Learning phase: the ground is the healthy baseline of every residual.
    fn learn_on_ground(&mut self, obs: &Observation) {
        self.ground_ticks += 1;
        self.thresholds.learn_baseline(&obs.rate, &obs.att);
    }

    /// Settling after take-off: wait for the lift-off (the vehicle climbing, or up), prime the
    /// trim, and decide a moment later ([`FdiConfig::liftoff_settle_s`]) — no blind window
    /// through the climb and its first seconds, since the decisions do not depend on the trim
    /// having converged (they judge each motor against the others, `isolation_inputs`). An FDI
    /// that rejoined a flying vehicle learns its whole baseline from the flight first
    /// ([`FdiConfig::settle_s`]).
    fn settle(&mut self, s: &SensorSample, obs: &Observation) {
        let tick = s.tick;
        let since = tick.saturating_sub(self.armed_tick);
        let filters_settled = since >= self.cfg.filter_settle_ticks;
        let climb = self.climb.update(-s.vel_ned_mps[2]);
        let height = self.height.update(-s.pos_ned_m[2]);
        if self.liftoff.is_none() && self.lifting(climb, height) {
            self.liftoff = Some(tick);
        }
        let Some(liftoff) = self.liftoff else {
            return;
        };
        if filters_settled && self.carries_weight(&obs.est) {
            self.trim
                .learn(&obs.est, self.cfg.trim_tau_s, self.rate.h());
            self.learn_com(tick, obs);
            if self.rejoined {
                self.thresholds.learn_baseline(&obs.rate, &obs.att);
            }
            self.thresholds
                .learn_flight(&obs.rate, &obs.att, &obs.est.w_new, true);
        }
        let settled = if self.rejoined {
            since as f64 * self.rate.h() >= self.cfg.settle_s && obs.clear
        } else {
            (tick - liftoff) as f64 * self.rate.h() >= self.cfg.liftoff_settle_s && filters_settled
        };
        if settled && self.trim.primed {
            self.phase = FdiPhase::Monitoring;
            self.monitoring_since = tick;
        }
    }

    /// Monitoring: decide on new faults, keep learning while nothing is suspected, and follow
    /// the motors already declared.
    fn monitor(&mut self, s: &SensorSample, obs: &Observation, stopped: MotorSet) {
        let tick = s.tick;
        if self.relaunch.holds() {
            return;
        }
        self.decide(tick, obs, stopped);
        let quiet = !self.isolator.suspicious()
            && self.declared.mask().is_empty()
            && tick >= self.resync_until;
        self.learn_trim(obs, tick, quiet);
        if tick >= self.resync_until && self.carries_weight(&obs.est) {
            self.learn_com(tick, obs);
        }
        if self.offset_trusted(tick, &obs.est) {
            self.com.mark_trusted();
        }
        self.thresholds
            .learn_flight(&obs.rate, &obs.att, &obs.est.w_new, quiet);
        if tick >= self.resync_until {
            // (Right after the observers started over, their transient is not a new level.)
            self.follow_declared(tick, obs);
        }
        self.phase = self.declared.phase();
    }

    /// Judge this tick for a new fault, and declare it. A loss gives back what the offset
    /// learned while it was suspected, and puts its diagonal on trial through the recovery
    /// ([`decision::Recovery`]).
    fn decide(&mut self, tick: u64, obs: &Observation, stopped: MotorSet) {
        let delta_w = self.thresholds.w_delta();
        let (votes, w) = self.isolation_inputs(tick, obs, stopped, delta_w);
        if self.declared.any_unsettled() {
            // A declared estimate catching up with a change leaves part of itself on the others.
            self.isolator.restart_slow();
        }
        let known = self.declared.known_losses();
        let inputs = IsolationInputs {
            votes,
            w,
            thrust_loss: core::array::from_fn(|m| {
                self.health
                    .loss_beyond_known(&obs.est, m, self.trim.value, &known)
            }),
            torque_loss: core::array::from_fn(|m| {
                self.health
                    .torque_loss_beyond_known(&obs.est, m, self.trim.value, &known)
            }),
            delta_w,
            excluded: self.declared.mask(),
            held: self.declared.held(),
            yaw_required: !self.com.known(),
            yaw_rate: obs.yaw_share,
            yaw_rate_sustained: self.yaw_sustained.value(),
            spin_up_in_yaw: self
                .airborne_s(tick)
                .is_none_or(|t| t < decision::SPIN_UP_MEMORY_S),
            yaw_needed: self.declared.intermittent_diagonals(),
            excess_yaw_needed: self.declared.loss_diagonals(),
            on_trial: self.recovery.on_trial(tick, self.declared.mask()),
            excess_allowed: tick >= self.monitoring_since + self.rate.ticks(EXCESS_AFTER_TICKS),
        };
        if let Some(finding) = self.isolator.update(&inputs) {
            if !finding.excess {
                self.com.give_back();
                let trial = self.rate.ticks(decision::RECOVERY_TICKS);
                self.recovery.start(finding.motor, tick, trial);
            }
            self.declare(finding);
        }
    }

    /// Follow every declared motor one tick (magnitude, kind), and with motors declared learn
    /// the trim from what all four share while nothing changes. A stuck motor does not stop
    /// it: its level is held in the model's units and scaled by the trim with the others
    /// (`DeclaredMotors::modelled`), its own part tracked from the fit beyond the shared scale;
    /// with the trim held, a payload or a sag showed on the three others alone.
    fn follow_declared(&mut self, tick: u64, obs: &Observation) {
        let mask = self.declared.mask();
        let (sized, common) = self
            .health
            .losses_and_common(&obs.est, mask, self.trim.value);
        let losses = tracking::Losses {
            sized,
            instant: self.health.losses(&obs.est, mask, self.trim.value),
            torque: core::array::from_fn(|m| self.health.torque_loss(&obs.est, m, self.trim.value)),
        };
        self.declared
            .track(tick, &losses, &obs.est, self.trim.value);
        let settled = !self.declared.mask().is_empty()
            && !self.declared.any_unsettled()
            && !self.isolator.suspicious()
            && !self.declared.changing(tick)
            && self.declared.dead().is_none();
        if settled && common.is_finite() && self.carries_weight(&obs.est) {
            let tau = self.cfg.trim_declared_tau_s;
            self.trim.value *= 1.0 - (self.rate.h() / tau) * common.clamp(-0.5, 0.5);
        }
    }

    /// Learn the thrust trim while the commands carry the weight. With nothing declared: in the
    /// climb out of the ground effect fast, from the scale the four W share by their pattern
    /// ([`com::shared_scale`]); in quiet flight from their median. Otherwise — something
    /// suspected, or motors declared — only when the four W move together
    /// ([`com::uniform_scale`]): at the cruise time constant while suspected, at the climb's
    /// below [`FdiConfig::clear_alt_m`] (with motors declared, only in the first
    /// [`CLIMB_OUT_S`] after the lift-off), and at [`FdiConfig::trim_declared_tau_s`] with
    /// motors declared after that.
    ///
    /// Why not frozen then: a payload picked up, a battery sagging under load and the ground
    /// effect fading over the climb move all four W alike and turn nothing. A trim held through
    /// a gust's suspicion left them low for as long as the gusts went on, each gust's roll
    /// residual then one step from a false declaration; a trim held from a declaration in the
    /// first tenth of a second in the air left them 20 % low by the time the vehicle was clear
    /// of the ground, and two more motors were declared. One motor's change, which is what is
    /// suspected, and a declared motor's estimate catching up, never move them together.
    /// Why slowly with motors declared in cruise: at the cruise time constant the trim took the
    /// noisy W of a real flight's intermittent motor (CrazyPAD E8, propeller cut to 44 mm, a
    /// vehicle that hovers inside the ground-effect height) for a common scale and declared a
    /// healthy motor stuck; at 5 s it does not, and keeps most of the gain in simulation.
    fn learn_trim(&mut self, obs: &Observation, tick: u64, quiet: bool) {
        if !self.carries_weight(&obs.est) {
            return;
        }
        let h = self.rate.h();
        let climbing_out = self.climbing_out(obs, tick);
        if climbing_out && self.declared.mask().is_empty() {
            self.trim
                .learn_common(&obs.est, self.cfg.trim_liftoff_tau_s, h);
        } else if quiet {
            self.trim.learn(&obs.est, self.cfg.trim_tau_s, h);
        } else if tick >= self.resync_until
            && let Some(scale) = com::uniform_scale(&obs.est.w_new)
        {
            let tau = self.uniform_trim_tau(climbing_out, tick);
            self.trim.follow(scale, tau, h);
        }
    }

    /// Time constant with which the trim follows four W moving together ([`Self::learn_trim`]):
    /// the climb's below the clear altitude (with motors declared, only just after the
    /// lift-off), the declared one with motors declared, else the cruise one.
    fn uniform_trim_tau(&self, climbing_out: bool, tick: u64) -> f64 {
        let declared = !self.declared.mask().is_empty();
        if climbing_out && (!declared || self.just_lifted(tick)) {
            self.cfg.trim_liftoff_tau_s
        } else if declared {
            self.cfg.trim_declared_tau_s
        } else {
            self.cfg.trim_tau_s
        }
    }

    /// Time in the air at `tick`, s (`None` before the lift-off).
    fn airborne_s(&self, tick: u64) -> Option<f64> {
        self.liftoff
            .map(|l| (tick.saturating_sub(l) as f64) * self.rate.h())
    }

    /// Within [`CLIMB_OUT_S`] of the lift-off.
    fn just_lifted(&self, tick: u64) -> bool {
        self.airborne_s(tick).is_some_and(|t| t < CLIMB_OUT_S)
    }

    /// True while the vehicle climbs out of the ground effect (below [`FdiConfig::clear_alt_m`])
    /// once the yaw channel shows the lift-off state ([`com::YAW_CATCH_UP_S`]): the common scale
    /// then changes faster than the trim of cruise follows, while a centre-of-mass offset still
    /// being learned keeps something suspected.
    fn climbing_out(&self, obs: &Observation, tick: u64) -> bool {
        let yaw_caught_up = self
            .airborne_s(tick)
            .is_some_and(|t| t >= com::YAW_CATCH_UP_S);
        !obs.clear && yaw_caught_up
    }

    /// Learn the centre-of-mass offset from what the torques show and the thrust does not
    /// ([`com`]): quickly in the first second after the lift-off, slowly after; not while a
    /// declared motor's estimate or kind is changing, or with a motor stuck or dead (its torque
    /// is then what the model knows least). With one motor declared, beside it
    /// ([`Self::learn_com_beside`]).
    fn learn_com(&mut self, tick: u64, obs: &Observation) {
        let est = &obs.est;
        let Some(airborne_s) = self.airborne_s(tick) else {
            return;
        };
        self.com.watch(&est.w_new, self.rate.h());
        let thrust = self.trim.value * est.thrust_exp;
        let fast = airborne_s < com::FAST_WINDOW_S;
        match self.declared.alone() {
            Some(m) if self.learn_com_beside(m, tick, fast, est, obs.thrust_n) => return,
            Some(_) => {}
            None => self.beside.stop(),
        }
        if self.torques_unsure(tick) {
            return;
        }
        let no_yaw = ComEstimate::gate(&est.w_new);
        let nominal = !fast && self.declared.mask().is_empty();
        if nominal {
            // (Not through the lift-off's own transient, which is the offset's to learn, nor
            // against a declared motor's estimate catching up.)
            self.learn_drag(est, no_yaw, thrust);
        }
        // The collective's gate only while the offset learns fast or a motor is declared: at
        // the slow time constant a step's first 150 ms (until the yaw channel shows it) move the
        // offset by 1.5 % of the step's torque, while the collective's own swings in turbulence
        // (±3–10 % of a rotor: throttle-map shape, motor lag, sag under load) would keep the
        // gate shut for good. With a motor declared the collective is what tells its estimate
        // is behind (an intermittent motor back on), which the offset must not take.
        let collective_agrees = || {
            self.collective_shows_no_loss(est, self.judged_against_shared_scale(obs))
                .unwrap_or(false)
        };
        if !no_yaw || !(nominal || collective_agrees()) {
            return;
        }
        let tau = if fast {
            com::FAST_TAU_S
        } else {
            com::SLOW_TAU_S
        };
        self.com
            .learn(est.torque_residual, thrust, tau, self.rate.h());
    }

    /// Learn the offset beside the one declared motor `m` (a loss) from the roll and pitch
    /// residual its estimate's error cannot explain, by the yaw channel
    /// ([`HealthObserver::offset_residual_beyond`]), at thrust `thrust` N, while the offset error
    /// that residual implies is large ([`com::BesideDeclared`]); true while it does. No yaw
    /// or collective gate: that error, of either sign, is what shut them — γ̂ took part of an
    /// unlearned offset's torque and the rest read as a yaw pattern, so an offset wrong at the
    /// declaration stayed wrong for the flight (docs/TUNING.md, "The offset beside a declared
    /// motor"). Not while the motor's level changes (an intermittent motor switching) after the
    /// lift-off's first second ([`com::FAST_WINDOW_S`]; `in_liftoff_window` false); inside it, through
    /// the change too: the residual is the offset's whatever the estimate's error, and an offset
    /// given back at a declaration there (where it and a motor weak from before look alike) had
    /// a neighbour declared before the half second of the step's settling was over
    /// (docs/TUNING.md, "The hub height before it is learned"). Not while its kind changes, nor
    /// with it stuck or dead, nor while the thrust the residual is divided by is below what
    /// carries the weight (a CrazyPAD log's motors stopping at the landing left 3 % of it, and
    /// one tick moved the offset to its bound); after those, the filters start over on no error.
    fn learn_com_beside(
        &mut self,
        m: usize,
        tick: u64,
        in_liftoff_window: bool,
        est: &HealthEstimate,
        thrust: f64,
    ) -> bool {
        let d = &self.declared;
        let unsure = d.stuck().is_some()
            || d.dead().is_some()
            || (d.changing(tick) && !in_liftoff_window)
            || d.reclassifying(tick)
            || thrust <= self.cfg.trim_min_thrust * self.weight();
        if unsure {
            self.beside.stop();
            return false;
        }
        let residual = self.health.offset_residual_beyond(est, m);
        let believed = self.com.torque(thrust);
        if let Some(r) = self.beside.judge(residual, believed, thrust) {
            self.com.learn(r, thrust, com::BESIDE_TAU_S, self.rate.h());
        }
        self.beside.learning()
    }

    /// True while a declared motor's estimate or kind is changing, or a motor is stuck or dead:
    /// the torques are then what the model knows least, and teach no offset.
    fn torques_unsure(&self, tick: u64) -> bool {
        let d = &self.declared;
        d.any_unsettled()
            || d.changing(tick)
            || d.reclassifying(tick)
            || d.stuck().is_some()
            || d.dead().is_some()
    }

    /// True while the vehicle climbs through the ground effect (below
    /// [`FdiConfig::clear_alt_m`], climbing): the thrust per rotor speed of all four rotors
    /// falls together, by up to a quarter within the first rotor diameter.
    fn ground_effect_fading(obs: &Observation) -> bool {
        obs.climbing && !obs.clear
    }

    /// Whether the collective gate of the offset judges against the scale the four W share
    /// ([`Self::collective_shows_no_loss`]): while the ground effect fades with nothing declared
    /// (a declaration this tick included), and only while decisions run (monitoring), since
    /// what that gate lets through of a loss is given back only at its declaration
    /// ([`ComEstimate::give_back`]); before they run (the settling after the lift-off, a second
    /// on real logs: [`FdiConfig::liftoff_settle_s`]) nothing would give it back.
    fn judged_against_shared_scale(&self, obs: &Observation) -> bool {
        Self::ground_effect_fading(obs)
            && self.phase == FdiPhase::Monitoring
            && self.declared.mask().is_empty()
    }

    /// True when the offset learned so far is a load's, not a loss's: the W show no yaw pattern
    /// ([`ComEstimate::gate`]), nothing is declared or a candidate, and the lift-off is
    /// [`com::YAW_CATCH_UP_S`] past, so that the yaw channel could show a loss's reaction torque
    /// (a loss from before the lift-off, or one in its first tenths of a second, looks like an
    /// offset toward its motor until then). Within the fast window ([`com::FAST_WINDOW_S`]) the
    /// Thau votes alone pointing at one motor this tick ([`Isolator::pointing`]) also keep it
    /// untrusted: a motor weak from the lift-off is seen there before its W crosses the
    /// threshold, and what the offset learns of it must go back at its declaration. The votes,
    /// not the 0.5 s freeze they start ([`Isolator::suspicious`]): the lift-off's own residuals,
    /// before the offset is learned, start that freeze, and a step half a second later gave back
    /// an offset learned right (flight 250 of `montecarlo --effects --seed 20261224`: (3.9,
    /// −4.2) mm learned, reset to zero, γ̂ 31.5 % for a 23.5 % step, a payload step 63 s later
    /// declared a neighbour; docs/TUNING.md, "What a declaration gives back").
    ///
    /// Why not after the fast window: the votes can stay on one motor for seconds without a
    /// loss (the residual an offset or a rotor-drag moment leaves near its threshold), and the
    /// offset learned in the first second was then never marked. A real loss declared later gave
    /// the offset back to zero (traced: flight 222 of `montecarlo --effects --seed 20261223`, a
    /// −3.3 mm offset learned 5 s before a 10 % step; after the give-back its pitch moment sat in
    /// the W, γ̂ read 16.5 %, the Thau residual stood at 2–3× its threshold, and a payload step
    /// 11 s later declared a neighbour). A loss growing under the threshold after the fast
    /// window, a ramp, is held off by the yaw gate once it shows (docs/TUNING.md, "What a
    /// declaration gives back").
    fn offset_trusted(&self, tick: u64, est: &HealthEstimate) -> bool {
        let airborne = self.airborne_s(tick);
        let past_fast_window = airborne.is_some_and(|t| t >= com::FAST_WINDOW_S);
        ComEstimate::gate(&est.w_new)
            && self.declared.mask().is_empty()
            && self.isolator.candidate().is_none()
            && (!self.isolator.pointing() || past_fast_window)
            && airborne.is_some_and(|t| t >= com::YAW_CATCH_UP_S)
    }

    /// Whether the collective against the trim shows no loss beyond what is declared on the
    /// weakest undeclared motor, small beside the loss its W shows
    /// ([`ComEstimate::gate_on_trim`]); `None` with every motor declared (nothing to judge).
    /// With `against_shared` ([`Self::judged_against_shared_scale`]: the ground effect fading,
    /// nothing declared), both are taken relative to the median of the four W: the scale all four rotors
    /// lose together as the vehicle climbs out of it is no one motor's loss, and the trim, held
    /// or catching up, lags it by up to a quarter of the thrust (com's module doc for the
    /// ambiguity this opens, and how a loss takes back what it taught). Otherwise against the
    /// trim alone: in steady flight the trim keeps up with what is common, and with motors
    /// declared the collective is what shows that a declared estimate is behind, which the
    /// offset must not take.
    fn collective_shows_no_loss(&self, est: &HealthEstimate, against_shared: bool) -> Option<bool> {
        let mask = self.declared.mask();
        let weakest = (0..MOTORS)
            .filter(|&m| !mask.contains(m))
            .min_by(|&a, &b| est.w_new[a].total_cmp(&est.w_new[b]))?;
        let known = self.declared.known_losses();
        let shared = if against_shared {
            median4(est.w_new)
        } else {
            1.0
        };
        let thrust_loss =
            self.health
                .loss_beyond_known(est, weakest, self.trim.value * shared, &known);
        Some(ComEstimate::gate_on_trim(
            thrust_loss,
            1.0 - est.w_new[weakest] / shared,
        ))
    }

    /// Learn the hub height from the fluctuations of the torques and the in-plane force
    /// ([`drag`]) while the W show no yaw pattern (`no_yaw`), and give the moment it now adds at
    /// the mean force back to the offset (at thrust `thrust`, N): the two together explain the
    /// same mean moment as before, the height alone what changes with the air.
    fn learn_drag(&mut self, est: &HealthEstimate, no_yaw: bool, thrust: f64) {
        let dh = self.drag.learn(est.torque_residual, no_yaw);
        if dh != 0.0 && thrust > 1e-3 {
            // Offset torque (c_y·T, −c_x·T), drag moment (h·F_y, −h·F_x): hold their sum.
            let [fx, fy] = self.drag.mean_force_n();
            self.com.shift([-dh * fx / thrust, -dh * fy / thrust]);
        }
    }

    /// The centre-of-mass offset learned so far (x forward, y right), m.
    pub fn com_offset_m(&self) -> [f64; 2] {
        self.com.offset_m()
    }

    /// The rotor hubs' height above the centre of mass learned so far, m (up positive;
    /// [`drag`]).
    pub fn hub_height_m(&self) -> f64 {
        self.drag.hub_m()
    }

    /// Put a finding on the record.
    fn declare(&mut self, finding: Finding) {
        if finding.excess {
            self.declared.declare_stuck(finding.motor);
        } else {
            self.declared.declare(finding.motor);
        }
    }

    /// Residuals excused from voting: while a declared motor gives more than its estimate says
    /// (its loss shrank or went away; the allocation over-compensates and explains the residuals
    /// by itself), for a while after a kind changed (the allocation changes its law) or a
    /// declared motor's loss changed level (the slow yaw channel smears the change onto the
    /// other motors until its filters catch up), and for
    /// good once a rotor is dead (two rotors leave nothing to reconfigure, and the residual
    /// models do not hold through the tumble and spin of relaxed hover).
    fn excused(&self, tick: u64, est: &HealthEstimate, delta_w: f64) -> bool {
        tick < self.resync_until
            || self.declared.reclassifying(tick)
            || self.declared.changing(tick)
            || self.declared.dead().is_some()
            || self.declared.any_over_compensated(&est.w_new, delta_w)
    }

    /// The Thau votes and the W each motor is judged by, against what is already known (a
    /// declared loss leaves W_new ≈ 1). With a stuck or dead motor the heading is not
    /// controlled: the yaw vote is dropped and the other motors' W come from thrust, roll and
    /// pitch alone, that motor's thrust being known. A stopped motor gives no thrust by
    /// command: there is nothing to isolate on it.
    fn isolation_inputs(
        &mut self,
        tick: u64,
        obs: &Observation,
        stopped: MotorSet,
        delta_w: f64,
    ) -> ([i8; 3], [f64; 4]) {
        let mut votes = if self.excused(tick, &obs.est, delta_w) {
            [0; 3]
        } else {
            decision::votes(&obs.rate, &self.thresholds.rate_delta())
        };
        let mut w = obs.est.w_new;
        if let Some(j) = self.declared.held() {
            votes[2] = 0;
            let others = MotorSet::ALL.without(j).minus(stopped);
            let g = self.health.losses(&obs.est, others, self.trim.value);
            w = core::array::from_fn(|m| if m == j { 1.0 } else { 1.0 - g[m] });
            if obs.clear {
                self.report_dead_rotor(&w, stopped);
            }
        }
        for m in stopped.iter() {
            w[m] = 1.0;
        }
        (votes, w)
    }

    /// Once a rotor is dead, report W from the joint fit: the dead rotor gives nothing, a stopped
    /// one is not judged (1), the others are what the fit says (the per-motor observer assumes
    /// four rotors and a held heading). Not updated on the ground, which carries the weight.
    fn report_dead_rotor(&mut self, w_fit: &[f64; 4], stopped: MotorSet) {
        self.reported_w = self.declared.dead().map(|d| {
            core::array::from_fn(|m| match m {
                _ if m == d => 0.0,
                _ if stopped.contains(m) => 1.0,
                _ => w_fit[m],
            })
        });
    }

    /// The health sample of this tick.
    fn publish(
        &mut self,
        s: &SensorSample,
        cmd: Option<&CommandSample>,
        obs: &Observation,
    ) -> HealthSample {
        let h = HealthSample {
            tick: s.tick,
            stamp_ns: 0,
            sensor_stamp_ns: s.stamp_ns,
            cmd_tick: cmd.map_or(NO_TICK, |c| c.tick),
            layout_version: LAYOUT_VERSION,
            fault_mask: self.declared.mask().bits(),
            isolated_motor: self.declared.isolated().map_or(0, |m| m as u8 + 1),
            phase: self.phase as u8,
            kind: self.declared.kinds().bits(),
            residual_rad: obs.att,
            residual_radps: obs.rate,
            threshold_rad: self.thresholds.att_delta(),
            threshold_radps: self.thresholds.rate_delta(),
            health_w: self
                .reported_w
                .unwrap_or(obs.est.w)
                .map(|w| if w.is_finite() { w } else { 1.0 }),
            health_delta: self.thresholds.w_delta(),
            gamma: *self.declared.gamma(),
            rejected: self.rejected,
            stuck_rpm: self.declared.stuck_rpm(self.trim.value) as f32,
        };
        self.last = h;
        if h.validate().is_ok() {
            self.last_good = h;
        }
        h
    }
}

const _: () = assert!(MOTORS == 4);
