//! # controller-proc — cascaded dynamic-inversion flight control (thesis ch. 3, §4.6)
//!
//! [`Controller::step`] answers SensorSample k with CommandSample k, using the HealthSample of
//! tick k−1 or older (never the one being computed in parallel, so the in-process and
//! multi-process runs agree bit for bit). It knows nothing of clocks or ports.
//!
//! Structure (Figure 3.1):
//! - [`modes`]: disarmed → take-off → mission → hold, plus land and failsafe;
//! - [`mission::Mission`]: the reference trajectory;
//! - outer loop (eq. 3.1–3.3): position → velocity → acceleration, with feed-forward of the
//!   reference velocity and acceleration and integral action on the velocity error, then the
//!   desired thrust vector and from it roll and pitch (derived for NED in [`attitude_from_thrust`]);
//! - inner loop (eq. 3.4–3.6): attitude → body-rate command → angular acceleration with integral
//!   action, then the full dynamic inversion τ_d = I·ω̇_d + ω × (I·ω) with the *model* inertia;
//! - [`allocation`]: prioritised allocation with the fault-tolerant weights of eq. 4.26–4.27;
//! - RPM → throttle by eq. 3.9 with ceil.
//!
//! ## Gains (eq. 3.10–3.12)
//!
//! Each loop pair is a P loop (gain K_p, 1/s) around a first-order inner loop (gain K_v or K_d,
//! 1/s), so the closed loop is `ẍ + K_v·ẋ + K_v·K_p·x = K_v·K_p·x_d`: matching eq. 3.10 gives
//! `K_v = 2ζω_n` and `K_p = ω_n/(2ζ)` (eq. 3.11–3.12 written for the cascade). Chosen:
//!
//! | loop | ω_n rad/s | ζ | inner gain | outer gain | integral |
//! |---|---|---|---|---|---|
//! | roll, pitch | 12 | 0.8 | K_d = 19.2 | K_p = 7.5 | K_i = 8 |
//! | yaw | 4 | 0.9 | K_d = 7.2 | K_p = 2.22 | K_i = 2 |
//! | north, east | 1.2 | 0.9 | K_v = 2.16 | K_p = 0.667 | K_i = 0.4 |
//! | down | 2.0 | 0.9 | K_v = 3.6 | K_p = 1.11 | K_i = 1.0 |
//!
//! The attitude bandwidth (12 rad/s) sits well below the motor pole (1/τ_m = 50 rad/s), and the
//! position bandwidth a decade below the attitude's, so the cascade separates.

#![forbid(unsafe_code)]

pub mod allocation;
pub mod hover;
pub mod mission;
pub mod modes;
pub mod relaxed;

use allocation::{Allocation, Allocator};
use hover::ThrustScale;
use mission::{Mission, Reference};
use modes::ModeManager;
use nalgebra::{Matrix3, Vector3};
use relaxed::RelaxedHover;
use shared_types::samples::NO_TICK;
use shared_types::{
    AllocationMode, CommandSample, FaultKind, FlightMode, GRAVITY_MPS2, HealthSample, MotorSet,
    Scenario, SensorSample, TICK_S, VehicleParams, wrap_pi,
};

/// Loop gains and limits (see the module table for how they were chosen).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// Attitude P gains (roll, pitch, yaw), 1/s.
    pub att_kp: [f64; 3],
    /// Rate P gains, 1/s.
    pub rate_kd: [f64; 3],
    /// Rate integral gains, 1/s².
    pub rate_ki: [f64; 3],
    /// Position P gains (N, E, D), 1/s.
    pub pos_kp: [f64; 3],
    /// Velocity P gains, 1/s.
    pub vel_kv: [f64; 3],
    /// Velocity integral gains, 1/s².
    pub vel_ki: [f64; 3],
    /// Complementary attitude filter time constant, s (gyro above, attitude measurement below).
    pub att_filter_tau_s: f64,
    /// Gyro low-pass time constant for the rate loop, s.
    pub gyro_lpf_tau_s: f64,
    /// Limits of the loops.
    pub limits: Limits,
}

/// What the loops may ask for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Largest commanded tilt, rad.
    pub max_tilt_rad: f64,
    /// Largest horizontal velocity command, m/s.
    pub max_vel_xy: f64,
    /// Largest vertical velocity command, m/s.
    pub max_vel_z: f64,
    /// Largest horizontal acceleration command, m/s².
    pub max_acc_xy: f64,
    /// Largest vertical acceleration command, m/s².
    pub max_acc_z: f64,
    /// Largest roll/pitch rate command, rad/s.
    pub max_rate_rp: f64,
    /// Largest yaw rate command, rad/s.
    pub max_rate_yaw: f64,
    /// Velocity-integrator limit, m/s·s per axis.
    pub vel_int_limit: f64,
    /// Rate-integrator limit, rad/s·s: with K_i = 8 this is 40 rad/s² of authority, enough to
    /// make up a 40 % loss of one rotor (≈ 38 rad/s² of roll) without the fault-tolerant
    /// allocation.
    pub rate_int_limit: f64,
    /// The integrators run once this long after take-off or above [`Limits::airborne_alt_m`], s.
    pub airborne_after_s: f64,
    /// See [`Limits::airborne_after_s`], m above the ground.
    pub airborne_alt_m: f64,
}

impl Default for Gains {
    fn default() -> Self {
        let pair = |wn: f64, z: f64| (2.0 * z * wn, wn / (2.0 * z));
        let (rp_d, rp_p) = pair(12.0, 0.8);
        let (y_d, y_p) = pair(4.0, 0.9);
        let (h_v, h_p) = pair(1.2, 0.9);
        let (v_v, v_p) = pair(2.0, 0.9);
        Self {
            att_kp: [rp_p, rp_p, y_p],
            rate_kd: [rp_d, rp_d, y_d],
            rate_ki: [8.0, 8.0, 2.0],
            pos_kp: [h_p, h_p, v_p],
            vel_kv: [h_v, h_v, v_v],
            vel_ki: [0.4, 0.4, 1.0],
            att_filter_tau_s: 0.1,
            gyro_lpf_tau_s: 0.003,
            limits: Limits {
                max_tilt_rad: 35f64.to_radians(),
                max_vel_xy: 4.0,
                max_vel_z: 2.0,
                max_acc_xy: 4.0,
                max_acc_z: 4.0,
                max_rate_rp: 4.0,
                max_rate_yaw: 1.5,
                vel_int_limit: 2.0,
                rate_int_limit: 5.0,
                airborne_after_s: 1.0,
                airborne_alt_m: 0.3,
            },
        }
    }
}

/// How long the relaxed-hover law holds the point where the rotor was lost before it lands, s
/// (the spin settles in this time; then down at 0.5 m/s like any landing).
pub const RELAXED_HOLD_S: f64 = 3.0;

/// Descent speed of a landing or failsafe, m/s.
pub const LAND_SPEED_MPS: f64 = 0.5;

/// Half-period of the probe on a motor held as stuck, ticks: its command steps one throttle
/// count up and down at 4 Hz. A motor that is really stuck ignores it; one that is only weak (a
/// wrong verdict) passes it on as ±4 % of its thrust, which is what lets the FDI see its mistake
/// and revise it (fdi-proc's `kind`). Without it the command of a held motor never moves and a
/// wrong verdict could never be undone.
pub const STUCK_PROBE_TICKS: u64 = 125;

/// Health samples older than this many ticks are ignored (nominal allocation).
pub const HEALTH_STALE_TICKS: u64 = 10;

/// Desired roll and pitch for a desired thrust direction, NED (eq. 3.3 resolved for z down).
///
/// The thrust acts along body −z, so the body z axis in NED must be `b = m(g·e3 − a_d)/T`. With
/// ZYX angles, rotating `b` by −ψ gives `[cφ·sθ, −sφ, cφ·cθ]`, hence
/// `φ = asin(−b'_y)` and `θ = atan2(b'_x, b'_z)`. Returns `(roll, pitch, thrust_n)`.
pub fn attitude_from_thrust(acc_d: &Vector3<f64>, yaw: f64, mass: f64) -> (f64, f64, f64) {
    let f = mass * (Vector3::new(0.0, 0.0, GRAVITY_MPS2) - acc_d);
    let t = f.norm().max(1e-6);
    let b = f / t;
    let (sy, cy) = yaw.sin_cos();
    let bx = cy * b.x + sy * b.y;
    let by = -sy * b.x + cy * b.y;
    let roll = (-by).clamp(-1.0, 1.0).asin();
    let pitch = bx.atan2(b.z);
    (roll, pitch, t)
}

/// The health a control step may use: the newest fresh HealthSample, read through typed
/// accessors once.
#[derive(Debug, Clone, Copy)]
struct HealthView {
    /// Thrust effectiveness the allocation uses: 1 − γ̂ of declared motors, 1 otherwise.
    effectiveness: [f64; 4],
    /// Tick of the sample used ([`NO_TICK`]: none fresh).
    tick: u64,
    /// A fresh sample with the fault-tolerant law on: its declarations may be acted on.
    actionable: Option<HealthSample>,
}

/// The flight controller.
#[derive(Debug, Clone)]
pub struct Controller {
    model: VehicleParams,
    gains: Gains,
    allocator: Allocator,
    modes: ModeManager,
    mission: Option<Mission>,
    mission_cfg: shared_types::scenario::MissionConfig,
    fault_tolerant: bool,
    // Estimates.
    att: Vector3<f64>,
    att_init: bool,
    gyro_f: Vector3<f64>,
    ground_sum: Vector3<f64>,
    ground_n: u64,
    // Integrators.
    vel_int: Vector3<f64>,
    rate_int: Vector3<f64>,
    // Last health sample used.
    health: Option<HealthSample>,
    takeoff_tick: u64,
    hold_point: Vector3<f64>,
    last_saturated: bool,
    /// Relaxed-hover laws, one per rotor that could be lost (built with the controller so that
    /// switching to one costs nothing on the 1 kHz path).
    relaxed_laws: [RelaxedHover; 4],
    /// The law in use once a rotor was lost for good (latched: a dead rotor does not come back).
    relaxed: Option<usize>,
    /// The last command that passed validation.
    last_good: CommandSample,
    /// Non-finite results caught.
    guarded: u32,
    /// Thrust delivered per unit of modelled thrust ([`hover`]).
    thrust_scale: ThrustScale,
}

/// What the outer loop asks of the inner one.
#[derive(Debug, Clone, Copy)]
struct ThrustDemand {
    /// Desired force, N (NED): `m·(g·e3 − a_d)`.
    force_ned: Vector3<f64>,
    /// Roll and pitch that point the thrust there (tilt-limited), rad.
    roll_pitch: [f64; 2],
}

impl Controller {
    /// Controller for `scenario`, using the autopilot's model (inertia and rotor errors applied).
    pub fn new(scenario: &Scenario) -> Self {
        let model = scenario.autopilot_params();
        Self {
            model,
            gains: Gains::default(),
            allocator: Allocator::new(&model),
            modes: ModeManager::new(scenario),
            mission: None,
            mission_cfg: scenario.mission.clone(),
            fault_tolerant: true,
            att: Vector3::zeros(),
            att_init: false,
            gyro_f: Vector3::zeros(),
            ground_sum: Vector3::zeros(),
            ground_n: 0,
            vel_int: Vector3::zeros(),
            rate_int: Vector3::zeros(),
            health: None,
            takeoff_tick: 0,
            hold_point: Vector3::zeros(),
            last_saturated: false,
            relaxed_laws: core::array::from_fn(|m| RelaxedHover::new(&model, m)),
            relaxed: None,
            last_good: CommandSample::zeroed(),
            guarded: 0,
            thrust_scale: ThrustScale::default(),
        }
    }

    /// Thrust the rotors give per unit the model says, as learned in flight ([`hover`]).
    pub fn thrust_scale(&self) -> f64 {
        self.thrust_scale.scale()
    }

    /// Switch the fault-tolerant allocation of eq. 4.27 off (nominal allocation whatever the FDI says).
    pub fn with_fault_tolerance(mut self, on: bool) -> Self {
        self.fault_tolerant = on;
        self
    }

    /// Current flight mode.
    pub fn mode(&self) -> FlightMode {
        self.modes.mode()
    }

    /// The mission, once armed.
    pub fn mission(&self) -> Option<&Mission> {
        self.mission.as_ref()
    }

    /// The rotor lost for good whose relaxed-hover law is flying the vehicle (0-based).
    pub fn relaxed(&self) -> Option<usize> {
        self.relaxed
    }

    /// One control step: SensorSample k (validated by the caller) and the newest HealthSample
    /// received for a tick before k, if any. A command that would not pass validation (a
    /// non-finite value anywhere in the laws) is never sent: the last good command is held for
    /// this tick, the loops start over from the measurements, and [`Controller::guarded`] counts
    /// it.
    pub fn step(&mut self, s: &SensorSample, health: Option<&HealthSample>) -> CommandSample {
        if let Some(cmd) = self.control(s, health).filter(|c| c.validate().is_ok()) {
            self.last_good = cmd;
            return cmd;
        }
        self.guarded = self.guarded.saturating_add(1);
        self.restart_loops();
        CommandSample {
            tick: s.tick,
            sensor_stamp_ns: s.stamp_ns,
            ..self.last_good
        }
    }

    /// Non-finite results caught so far (each held the last good command for one tick).
    pub fn guarded(&self) -> u32 {
        self.guarded
    }

    /// After a non-finite result: integrators to rest, estimates from the next measurement.
    fn restart_loops(&mut self) {
        self.vel_int = Vector3::zeros();
        self.rate_int = Vector3::zeros();
        self.att_init = false;
        self.last_saturated = false;
    }

    /// The laws of one tick; `None` when a non-finite value arose in a demand (the allocators
    /// would bound it to a finite but meaningless command).
    fn control(
        &mut self,
        s: &SensorSample,
        health: Option<&HealthSample>,
    ) -> Option<CommandSample> {
        self.take_health(s.tick, health);
        let (pos, vel) = (Vector3::from(s.pos_ned_m), Vector3::from(s.vel_ned_mps));
        self.update_estimates(s, &Vector3::from(s.gyro_radps));
        let view = self.health_view(s.tick);
        self.learn_thrust_scale(s, &view);
        let mode = self.update_mode(s.tick, pos, vel, &view);
        let mut cmd = CommandSample {
            tick: s.tick,
            sensor_stamp_ns: s.stamp_ns,
            mode: mode as u8,
            ..CommandSample::zeroed()
        };
        if mode == FlightMode::Disarmed {
            self.wait_on_ground(pos, &mut cmd);
            return Some(cmd);
        }
        let r = self.reference(s.tick, mode, pos);
        cmd.pos_ref_ned_m = r.pos.into();
        let stuck = Self::stuck(&view);
        // Reduced attitude (a stuck or lost motor): the heading is not steered; roll and pitch
        // are computed for the heading the vehicle has, so the thrust points where the outer
        // loop wants it whatever the yaw does.
        let yaw_ref = if stuck.is_some() || self.relaxed.is_some() {
            self.att.z
        } else {
            0.0
        };
        let airborne = self.airborne(s.tick, &pos);
        let demand = self.position_loop(&r, pos, vel, yaw_ref, airborne);
        let [roll_d, pitch_d] = demand.roll_pitch;
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if !finite(demand.force_ned.as_slice()) || !finite(&demand.roll_pitch) {
            return None;
        }
        cmd.yaw_ref_rad = yaw_ref;
        cmd.att_ref_rad = [roll_d, pitch_d, yaw_ref];
        cmd.health_tick = view.tick;
        if let Some(j) = self.relaxed {
            self.fly_relaxed(j, &demand, &view, &mut cmd);
            return Some(cmd);
        }
        let u_d = self.attitude_loop(&demand, yaw_ref, airborne);
        if !finite(&u_d) {
            return None;
        }
        self.allocate(&u_d, &view, stuck, &mut cmd);
        Some(cmd)
    }

    /// Compare the thrust measured over the last tick with what the last command should have
    /// given ([`hover`]); learned in free flight clear of the ground, with no motor stuck and
    /// no rotor lost.
    fn learn_thrust_scale(&mut self, s: &SensorSample, view: &HealthView) {
        let last = &self.last_good;
        let modelled: f64 = (0..4)
            .map(|i| self.model.kt_n_per_rpm2 * view.effectiveness[i] * last.rpm_cmd[i].powi(2))
            .sum();
        let measured = -self.model.mass_kg * s.accel_mps2[2];
        let learn = last.mode != FlightMode::Disarmed as u8
            && self.airborne(s.tick, &Vector3::from(s.pos_ned_m))
            && -s.pos_ned_m[2] > hover::CLEAR_ALT_M
            && Self::stuck(view).is_none()
            && self.relaxed.is_none();
        let weight = self.model.mass_kg * GRAVITY_MPS2;
        self.thrust_scale.update(measured, modelled, weight, learn);
    }

    /// Keep the newest HealthSample of a tick before `tick` (never one computed in parallel, so
    /// in-process and multi-process runs agree bit for bit).
    fn take_health(&mut self, tick: u64, health: Option<&HealthSample>) {
        if let Some(h) = health
            && h.tick < tick
            && self.health.is_none_or(|old| h.tick > old.tick)
        {
            self.health = Some(*h);
        }
    }

    /// The health this tick may use (eq. 4.26; identity with no fault or no fresh sample).
    fn health_view(&self, tick: u64) -> HealthView {
        let fresh = self
            .health
            .filter(|h| tick.saturating_sub(h.tick) <= HEALTH_STALE_TICKS);
        let actionable = fresh.filter(|_| self.fault_tolerant);
        let effectiveness = match actionable {
            Some(h) => {
                let declared = h.declared();
                core::array::from_fn(|i| {
                    if declared.contains(i) {
                        1.0 - h.gamma[i]
                    } else {
                        1.0
                    }
                })
            }
            None => [1.0; 4],
        };
        HealthView {
            effectiveness,
            tick: fresh.map_or(NO_TICK, |h| h.tick),
            actionable,
        }
    }

    /// The motor a fresh HealthSample classifies stuck and its effective squared speed, RPM².
    /// (A dead rotor is not flown this way: holding it at 0 leaves roll/pitch authority
    /// one-sided about its diagonal; see [`relaxed`].)
    fn stuck(view: &HealthView) -> Option<(usize, f64)> {
        let h = view.actionable?;
        let rpm = f64::from(h.stuck_rpm);
        h.declared_of(FaultKind::Stuck)
            .first()
            .filter(|_| rpm > 0.0)
            .map(|m| (m, rpm * rpm))
    }

    /// Mode machine for this tick. A rotor lost for good switches to relaxed hover and lands
    /// after a short hold (latched — a thrown propeller does not come back, and a stale or dead
    /// FDI must not switch the vehicle back to a law that needs four rotors).
    fn update_mode(
        &mut self,
        tick: u64,
        pos: Vector3<f64>,
        vel: Vector3<f64>,
        view: &HealthView,
    ) -> FlightMode {
        let prev = self.modes.mode();
        if self.relaxed.is_none()
            && prev != FlightMode::Disarmed
            && let Some(j) = view
                .actionable
                .and_then(|h| h.declared_of(FaultKind::Total).first())
        {
            self.relaxed = Some(j);
            self.modes.emergency_land(tick);
            self.on_mode_change(FlightMode::Land, tick, pos);
        }
        let tilt = (self.att.x.cos() * self.att.y.cos()).acos();
        let ref_err = self.mission.as_ref().map_or(0.0, |m| {
            (m.reference((tick.saturating_sub(self.takeoff_tick)) as f64 * TICK_S)
                .pos
                - pos)
                .norm()
        });
        let prev = self.modes.mode();
        let mode = self.modes.update(
            tick as f64 * TICK_S,
            pos,
            vel,
            tilt,
            ref_err,
            self.mission.as_ref(),
            self.takeoff_tick,
        );
        if mode != prev {
            self.on_mode_change(mode, tick, pos);
        }
        mode
    }

    /// Disarmed on the ground: remember where (the mission's origin), integrators at rest.
    fn wait_on_ground(&mut self, pos: Vector3<f64>, cmd: &mut CommandSample) {
        self.ground_sum += pos;
        self.ground_n += 1;
        self.vel_int = Vector3::zeros();
        self.rate_int = Vector3::zeros();
        cmd.pos_ref_ned_m = pos.into();
    }

    /// The integrators run once the vehicle is clear of the ground.
    fn airborne(&self, tick: u64, pos: &Vector3<f64>) -> bool {
        let l = &self.gains.limits;
        tick.saturating_sub(self.takeoff_tick) as f64 * TICK_S > l.airborne_after_s
            || pos.z < -l.airborne_alt_m
    }

    /// Outer loop, eq. 3.1–3.3: position → velocity → acceleration (feed-forward of the
    /// reference's velocity and acceleration, integral action on the velocity error), then the
    /// desired force and the roll and pitch that point the thrust along it.
    fn position_loop(
        &mut self,
        r: &Reference,
        pos: Vector3<f64>,
        vel: Vector3<f64>,
        yaw_ref: f64,
        airborne: bool,
    ) -> ThrustDemand {
        let g = self.gains;
        let l = &g.limits;
        let e_p = r.pos - pos;
        let v_d = r.vel + Vector3::from_fn(|i, _| g.pos_kp[i] * e_p[i]);
        let v_d = Vector3::new(
            v_d.x.clamp(-l.max_vel_xy, l.max_vel_xy),
            v_d.y.clamp(-l.max_vel_xy, l.max_vel_xy),
            v_d.z.clamp(-l.max_vel_z, l.max_vel_z),
        );
        let e_v = v_d - vel;
        if airborne && !self.last_saturated {
            self.vel_int += e_v * TICK_S;
            self.vel_int = self
                .vel_int
                .map(|x| x.clamp(-l.vel_int_limit, l.vel_int_limit));
        }
        let mut a_d =
            r.acc + Vector3::from_fn(|i, _| g.vel_kv[i] * e_v[i] + g.vel_ki[i] * self.vel_int[i]);
        let axy = (a_d.x * a_d.x + a_d.y * a_d.y).sqrt();
        if axy > l.max_acc_xy {
            a_d.x *= l.max_acc_xy / axy;
            a_d.y *= l.max_acc_xy / axy;
        }
        a_d.z = a_d.z.clamp(-l.max_acc_z, l.max_acc_z);
        let (mut roll_d, mut pitch_d, _) = attitude_from_thrust(&a_d, yaw_ref, self.model.mass_kg);
        let tilt_d = (roll_d.cos() * pitch_d.cos()).acos();
        if tilt_d > l.max_tilt_rad {
            let k = l.max_tilt_rad / tilt_d;
            roll_d *= k;
            pitch_d *= k;
        }
        ThrustDemand {
            force_ned: self.model.mass_kg * (Vector3::new(0.0, 0.0, GRAVITY_MPS2) - a_d),
            roll_pitch: [roll_d, pitch_d],
        }
    }

    /// Inner loop, eq. 3.4–3.6: attitude → body-rate command → angular acceleration with
    /// integral action, then the full dynamic inversion τ_d = I·ω̇_d + ω × (I·ω) with the model
    /// inertia. Returns the demand `[T, τφ, τθ, τψ]`, T the desired force projected on the
    /// current body z axis.
    fn attitude_loop(&mut self, demand: &ThrustDemand, yaw_ref: f64, airborne: bool) -> [f64; 4] {
        let g = self.gains;
        let l = &g.limits;
        let [roll_d, pitch_d] = demand.roll_pitch;
        let thrust = demand.force_ned.dot(&self.body_z_ned()).max(0.0);
        let att = self.att;
        let e_att = Vector3::new(roll_d - att.x, pitch_d - att.y, wrap_pi(yaw_ref - att.z));
        let eta_dot = Vector3::from_fn(|i, _| g.att_kp[i] * e_att[i]);
        let (sr, cr) = att.x.sin_cos();
        let (sp, cp) = att.y.sin_cos();
        let mut w_d = Vector3::new(
            eta_dot.x - sp * eta_dot.z,
            cr * eta_dot.y + sr * cp * eta_dot.z,
            -sr * eta_dot.y + cr * cp * eta_dot.z,
        );
        w_d.x = w_d.x.clamp(-l.max_rate_rp, l.max_rate_rp);
        w_d.y = w_d.y.clamp(-l.max_rate_rp, l.max_rate_rp);
        w_d.z = w_d.z.clamp(-l.max_rate_yaw, l.max_rate_yaw);
        let w = self.gyro_f;
        let e_w = w_d - w;
        if airborne && !self.last_saturated {
            self.rate_int += e_w * TICK_S;
            self.rate_int = self
                .rate_int
                .map(|x| x.clamp(-l.rate_int_limit, l.rate_int_limit));
        }
        let wdot_d =
            Vector3::from_fn(|i, _| g.rate_kd[i] * e_w[i] + g.rate_ki[i] * self.rate_int[i]);
        let inertia = Matrix3::from_diagonal(&Vector3::from(self.model.inertia_kgm2));
        let tau = inertia * wdot_d + w.cross(&(inertia * w));
        [thrust, tau.x, tau.y, tau.z]
    }

    /// Allocate `u_d` (eq. 4.26–4.27; around a stuck motor when one is known) and fill the
    /// command.
    fn allocate(
        &mut self,
        u_d: &[f64; 4],
        view: &HealthView,
        stuck: Option<(usize, f64)>,
        cmd: &mut CommandSample,
    ) {
        let eff = &view.effectiveness;
        // The model's wrench is the vehicle's divided by the learned thrust scale.
        let scale = self.thrust_scale.scale();
        let u_model = u_d.map(|u| u / scale);
        let Allocation {
            omega_sq,
            achieved,
            saturated,
        } = match stuck {
            Some((j, v_j)) => self.allocator.allocate_stuck(&u_model, eff, j, v_j),
            None => self.allocator.allocate(&u_model, eff),
        };
        let achieved = achieved.map(|u| u * scale);
        self.last_saturated = saturated;
        self.command_speeds(cmd, &omega_sq);
        if let Some((j, _)) = stuck {
            self.probe(cmd, j);
        }
        cmd.u_cmd = achieved;
        cmd.saturated = u8::from(saturated);
        cmd.fault_tolerant = if eff.iter().any(|w| *w < 1.0) {
            AllocationMode::FaultTolerant
        } else {
            AllocationMode::Nominal
        } as u8;
    }

    /// Step motor `j`'s throttle one count up or down ([`STUCK_PROBE_TICKS`]).
    fn probe(&self, cmd: &mut CommandSample, j: usize) {
        let t = cmd.throttle[j];
        cmd.throttle[j] = if (cmd.tick / STUCK_PROBE_TICKS).is_multiple_of(2) {
            t.saturating_add(1).min(shared_types::params::THROTTLE_MAX)
        } else {
            t.saturating_sub(1)
        };
        cmd.rpm_cmd[j] = self.model.rpm_from_throttle(cmd.throttle[j]);
    }

    /// A rotor lost for good: the relaxed-hover law flies the two survivors and stops the dead
    /// rotor's opposite.
    fn fly_relaxed(
        &mut self,
        j: usize,
        demand: &ThrustDemand,
        view: &HealthView,
        cmd: &mut CommandSample,
    ) {
        let r_bn = self.body_to_ned();
        let law = &self.relaxed_laws[j];
        let (omega_sq, collective, saturated) =
            law.allocate(&demand.force_ned, &r_bn, &self.gyro_f, &view.effectiveness);
        let stopped = MotorSet::single(law.dead()).with(law.off());
        self.command_speeds(cmd, &omega_sq);
        for m in stopped.iter() {
            cmd.throttle[m] = 0;
            cmd.rpm_cmd[m] = 0.0;
        }
        cmd.motor_stop = stopped.bits();
        let spin = self.gyro_f.z;
        self.relaxed_laws[j].commanded(&cmd.rpm_cmd, spin);
        self.last_saturated = saturated;
        cmd.u_cmd = [collective, 0.0, 0.0, 0.0];
        cmd.saturated = u8::from(saturated);
        cmd.fault_tolerant = AllocationMode::RelaxedHover as u8;
    }

    /// Throttle (eq. 3.9, ceil) and the speed it commands for squared speeds `omega_sq`, RPM².
    fn command_speeds(&self, cmd: &mut CommandSample, omega_sq: &[f64; 4]) {
        for i in 0..4 {
            let rpm = omega_sq[i].max(0.0).sqrt();
            cmd.throttle[i] = self.model.throttle_from_rpm(rpm);
            cmd.rpm_cmd[i] = self.model.rpm_from_throttle(cmd.throttle[i]);
        }
    }

    /// Body → NED rotation of the attitude estimate (ZYX Euler angles).
    fn body_to_ned(&self) -> Matrix3<f64> {
        let (sr, cr) = self.att.x.sin_cos();
        let (sp, cp) = self.att.y.sin_cos();
        let (sy, cy) = self.att.z.sin_cos();
        Matrix3::new(
            cp * cy,
            sr * sp * cy - cr * sy,
            cr * sp * cy + sr * sy,
            cp * sy,
            sr * sp * sy + cr * cy,
            cr * sp * sy - sr * cy,
            -sp,
            sr * cp,
            cr * cp,
        )
    }

    fn body_z_ned(&self) -> Vector3<f64> {
        let (sr, cr) = self.att.x.sin_cos();
        let (sp, cp) = self.att.y.sin_cos();
        let (sy, cy) = self.att.z.sin_cos();
        Vector3::new(cr * sp * cy + sr * sy, cr * sp * sy - sr * cy, cr * cp)
    }

    /// Complementary attitude filter and gyro low-pass. The thesis feeds the loops raw
    /// measurements; with 2° attitude noise that puts ±0.3 rad/s of noise on the rate command, so
    /// the controller blends the integrated gyro (fast) with the attitude measurement (slow).
    fn update_estimates(&mut self, s: &SensorSample, gyro: &Vector3<f64>) {
        let meas = Vector3::from(s.euler_rad);
        let g = &self.gains;
        let a = TICK_S / (g.gyro_lpf_tau_s + TICK_S);
        self.gyro_f += (gyro - self.gyro_f) * a;
        if !self.att_init {
            self.att = meas;
            self.gyro_f = *gyro;
            self.att_init = true;
            return;
        }
        let (sr, cr) = self.att.x.sin_cos();
        let tp = self.att.y.tan();
        let cp = self.att.y.cos().max(1e-3);
        // Euler rates from body rates, eq. 4.12.
        let rates = Vector3::new(
            gyro.x + gyro.y * sr * tp + gyro.z * cr * tp,
            gyro.y * cr - gyro.z * sr,
            (gyro.y * sr + gyro.z * cr) / cp,
        );
        self.att += rates * TICK_S;
        let k = TICK_S / g.att_filter_tau_s;
        let d = Vector3::new(
            wrap_pi(meas.x - self.att.x),
            meas.y - self.att.y,
            wrap_pi(meas.z - self.att.z),
        );
        self.att += d * k;
        self.att.x = wrap_pi(self.att.x);
        self.att.z = wrap_pi(self.att.z);
    }

    fn on_mode_change(&mut self, to: FlightMode, tick: u64, pos: Vector3<f64>) {
        match to {
            FlightMode::Takeoff => {
                let origin = if self.ground_n > 0 {
                    self.ground_sum / self.ground_n as f64
                } else {
                    pos
                };
                let origin = Vector3::new(origin.x, origin.y, 0.0);
                self.mission = Some(Mission::new(&self.mission_cfg, origin));
                self.takeoff_tick = tick;
            }
            FlightMode::Failsafe | FlightMode::Land => {
                self.hold_point = pos;
            }
            _ => {}
        }
    }

    fn reference(&mut self, tick: u64, mode: FlightMode, pos: Vector3<f64>) -> Reference {
        let t = tick.saturating_sub(self.takeoff_tick) as f64 * TICK_S;
        match (mode, &self.mission) {
            (FlightMode::Failsafe | FlightMode::Land, _) => {
                // Descend at 0.5 m/s over the point where the descent began (after a hold,
                // in relaxed hover).
                let hold = if self.relaxed.is_some() {
                    RELAXED_HOLD_S
                } else {
                    0.0
                };
                let since = (tick.saturating_sub(self.modes.entered_tick()) as f64 * TICK_S - hold)
                    .max(0.0);
                let z = (self.hold_point.z + 0.5 * since).min(0.5);
                Reference {
                    pos: Vector3::new(self.hold_point.x, self.hold_point.y, z),
                    vel: Vector3::new(0.0, 0.0, if since > 0.0 && z < 0.5 { 0.5 } else { 0.0 }),
                    acc: Vector3::zeros(),
                }
            }
            (_, Some(m)) => m.reference(t),
            (_, None) => Reference {
                pos,
                vel: Vector3::zeros(),
                acc: Vector3::zeros(),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thrust_direction_gives_ned_roll_and_pitch() {
        let m = 2.3;
        let (r, p, t) = attitude_from_thrust(&Vector3::zeros(), 0.0, m);
        assert!(r.abs() < 1e-12 && p.abs() < 1e-12 && (t - m * GRAVITY_MPS2).abs() < 1e-9);
        // Accelerate north: nose down (negative pitch in FRD).
        let (r, p, _) = attitude_from_thrust(&Vector3::new(2.0, 0.0, 0.0), 0.0, m);
        assert!(r.abs() < 1e-12 && p < -0.1, "pitch {p}");
        assert!((p - (-2.0f64 / GRAVITY_MPS2).atan()).abs() < 1e-12);
        // Accelerate east: right side down (positive roll).
        let (r, p, _) = attitude_from_thrust(&Vector3::new(0.0, 2.0, 0.0), 0.0, m);
        assert!(r > 0.1 && p.abs() < 1e-12, "roll {r}");
        // Facing east (yaw 90°), accelerating east is nose down.
        let (r, p, _) = attitude_from_thrust(
            &Vector3::new(0.0, 2.0, 0.0),
            core::f64::consts::FRAC_PI_2,
            m,
        );
        assert!(r.abs() < 1e-9 && p < -0.1);
    }
}
