//! # plant-proc — the simulated vehicle and its sensors (thesis ch. 2)
//!
//! Pure and deterministic: no clock, no I/O, no iceoryx2. [`Plant`] holds the true state, steps
//! it by one 1 ms tick with the latched command, and reports what the sensors see
//! ([`Plant::sense`]) and what is true ([`Plant::truth`]). The binary (`main.rs`) owns the clock
//! and the ports.
//!
//! - [`dynamics`]: rigid body, eq. 2.4–2.20, integrated with classical RK4 (the thesis used ode3;
//!   a fourth-order method costs four derivative evaluations, about 0.3 µs, and keeps the
//!   quaternion norm drift below 1e-12 per step before renormalisation).
//! - [`motors`]: throttle → RPM command (inverse eq. 3.9), first-order lag eq. 2.21 integrated
//!   inside the same RK4 state, thrust and torque eq. 2.22–2.24 with health W_i.
//! - [`wind`]: steady wind plus the decaying gust of eq. 2.28–2.31 as a quadratic drag force,
//!   eq. 2.32, on the velocity of the air relative to the vehicle.
//! - [`sensors`]: seeded Gaussian noise on gyro, accelerometer (specific force), attitude,
//!   position and velocity.

#![forbid(unsafe_code)]

pub mod dynamics;
pub mod effects;
pub mod motors;
pub mod open_loop;
pub mod sensors;
pub mod wind;

use dynamics::{BodyState, Inputs};
use effects::PlantEffects;
use motors::Motors;
use nalgebra::Vector3;
use sensors::SensorNoise;
use shared_types::samples::{LAYOUT_VERSION, NO_TICK};
use shared_types::{
    CommandSample, FaultSpec, FlightMode, MotorSet, Scenario, SensorSample, TICK_S, TruthSample,
    VehicleParams,
};
use wind::Wind;

/// Impact speed above which a touchdown counts as a crash, m/s.
pub const CRASH_SPEED_MPS: f64 = 2.0;

/// The vehicle and its world.
#[derive(Debug, Clone)]
pub struct Plant {
    params: VehicleParams,
    faults: Vec<FaultSpec>,
    wind: Wind,
    noise: SensorNoise,
    effects: PlantEffects,
    state: BodyState,
    motors: Motors,
    tick: u64,
    cmd_tick: u64,
    throttle: [u8; 4],
    motor_stop: MotorSet,
    armed: bool,
    on_ground: bool,
    crashed: bool,
    ground: bool,
}

impl Plant {
    /// The vehicle at rest on the ground at the origin, level, motors stopped (thesis §5.1.1).
    pub fn new(scenario: &Scenario) -> Self {
        let params = PlantEffects::plant_params(&scenario.effects, scenario.vehicle_params());
        Self {
            params,
            faults: scenario.faults.clone(),
            wind: Wind::from_scenario(&scenario.disturbance),
            noise: SensorNoise::new(&scenario.disturbance, scenario.seed),
            effects: PlantEffects::new(
                &scenario.effects,
                scenario.duration_s,
                &params,
                scenario.seed,
            ),
            state: BodyState::at_rest(),
            motors: Motors::new(params),
            tick: 0,
            cmd_tick: NO_TICK,
            throttle: [0; 4],
            motor_stop: MotorSet::EMPTY,
            armed: false,
            on_ground: true,
            crashed: false,
            ground: true,
        }
    }

    /// Current tick k (the state describes t_k).
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// Time of the current state, s.
    pub fn time_s(&self) -> f64 {
        self.tick as f64 * TICK_S
    }

    /// The true parameters.
    pub fn params(&self) -> &VehicleParams {
        &self.params
    }

    /// The true rigid-body state.
    pub fn state(&self) -> &BodyState {
        &self.state
    }

    /// Actual motor speeds, RPM.
    pub fn motor_rpm(&self) -> [f64; 4] {
        self.motors.rpm
    }

    /// Latch a command for the next step (zero-order hold until the next one). The command must
    /// already be validated by the caller; the plant clamps throttle regardless.
    pub fn apply(&mut self, cmd: &CommandSample) {
        self.throttle = cmd
            .throttle
            .map(|t| t.min(shared_types::params::THROTTLE_MAX));
        self.motor_stop = cmd.stopped();
        self.armed = cmd.flight_mode().is_some_and(FlightMode::is_armed);
        self.cmd_tick = cmd.tick;
    }

    /// Injected thrust effectiveness W_i at time `t_s` (product over every fault on that motor).
    pub fn health_at(&self, t_s: f64) -> [f64; 4] {
        let mut w = [1.0; 4];
        for f in &self.faults {
            w[f.motor_index()] *= f.effectiveness_at(t_s);
        }
        w
    }

    fn stuck_at(&self, t_s: f64) -> [Option<f64>; 4] {
        let mut s = [None; 4];
        for f in &self.faults {
            if let Some(rpm) = f.stuck_rpm_at(t_s) {
                s[f.motor_index()] = Some(rpm);
            }
        }
        s
    }

    /// Integrate [t_k, t_k+1] with the latched command and advance to tick k+1.
    pub fn step(&mut self) {
        let t = self.time_s();
        self.params.mass_kg = self.effects.mass_at(t);
        let mean_wind = self.wind.velocity_ned(t);
        self.effects
            .advance_turbulence(-self.state.pos.z, &mean_wind);
        let sag = self.effects.speed_scale(t);
        let rpm_cmd = if self.armed {
            // A stopped motor (the ESC's disarmed output) spins down to 0, not to idle.
            core::array::from_fn(|m| {
                if self.motor_stop.contains(m) {
                    0.0
                } else {
                    let u = self.throttle[m];
                    self.params.rpm_from_throttle(u) * self.effects.throttle_shape(u) * sag
                }
            })
        } else {
            [0.0; 4]
        };
        let inputs = Inputs {
            rpm_cmd,
            health_w: self.health_at(t),
            stuck_rpm: self.stuck_at(t),
        };
        self.advance(&inputs, t, true);
    }

    /// Integrate one tick with the motor speeds set directly (no lag, no throttle map): the
    /// open-loop validation mode of docs/ARCHITECTURE.md §5.
    pub fn step_with_rpm(&mut self, rpm: [f64; 4]) {
        let t = self.time_s();
        self.motors.rpm = rpm;
        let inputs = Inputs {
            rpm_cmd: rpm,
            health_w: self.health_at(t),
            stuck_rpm: rpm.map(Some),
        };
        self.advance(&inputs, t, false);
    }

    fn advance(&mut self, inputs: &Inputs, t: f64, lag: bool) {
        let model = dynamics::Model {
            params: &self.params,
            wind: &self.wind,
            motor_lag: lag,
            effects: &self.effects,
        };
        let mut next = model.rk4(&self.state, &mut self.motors, inputs, t, TICK_S);
        let thrust =
            self.motors.thrust_n(&inputs.health_w) * self.effects.ground_gain(-self.state.pos.z);
        self.effects.record_thrust(thrust);
        if self.on_ground {
            // Resting: the ground carries what thrust does not. Lift off only when the net
            // vertical force points up; until then only the motors evolve.
            let weight = self.params.mass_kg * shared_types::GRAVITY_MPS2;
            let up = thrust * self.state.body_to_ned().m33 - weight;
            if up <= 0.0 {
                let mut held = self.state;
                held.vel = Vector3::zeros();
                held.omega = Vector3::zeros();
                next = held;
            } else {
                self.on_ground = false;
            }
        }
        if self.ground && !self.on_ground && next.pos.z > 0.0 {
            // Touchdown: the vehicle cannot sink through the ground.
            if next.vel.z > CRASH_SPEED_MPS {
                self.crashed = true;
            }
            next.pos.z = 0.0;
            next.vel = Vector3::zeros();
            next.omega = Vector3::zeros();
            self.on_ground = true;
        }
        if next.body_to_ned().m33 < 0.0 {
            self.crashed = true;
        }
        next.normalise();
        self.state = next;
        self.tick += 1;
    }

    /// True specific force in body axes at the current state, m/s² (what an ideal IMU reads).
    pub fn specific_force(&self) -> Vector3<f64> {
        let r = self.state.body_to_ned();
        if self.on_ground {
            return r.transpose() * Vector3::new(0.0, 0.0, -shared_types::GRAVITY_MPS2);
        }
        let t = self.time_s();
        let thrust =
            self.motors.thrust_n(&self.health_at(t)) * self.effects.ground_gain(-self.state.pos.z);
        let air = self.wind.velocity_ned(t) + self.effects.turbulence_ned();
        let drag_ned = wind::drag(&self.params, &(air - self.state.vel));
        let (rotor_force, _) = self
            .effects
            .rotor_aero(thrust, &(r.transpose() * (self.state.vel - air)));
        (Vector3::new(0.0, 0.0, -thrust) + rotor_force + r.transpose() * drag_ned)
            / self.params.mass_kg
    }

    /// The sensor reading at t_k, with noise (draws from the run's generator: call once per tick).
    pub fn sense(&mut self) -> SensorSample {
        let f = self.specific_force();
        let s = &self.state;
        let mut out = SensorSample {
            tick: self.tick,
            stamp_ns: 0,
            cmd_tick: self.cmd_tick,
            layout_version: LAYOUT_VERSION,
            flags: 0,
            cmd_received_ns: 0,
            gyro_radps: s.omega.into(),
            accel_mps2: f.into(),
            euler_rad: s.euler(),
            pos_ned_m: s.pos.into(),
            vel_ned_mps: s.vel.into(),
        };
        self.noise.corrupt(&mut out);
        let mean_rpm = self.motors.rpm.iter().sum::<f64>() / 4.0;
        self.effects.corrupt(&mut out, self.time_s(), mean_rpm);
        out
    }

    /// The true state at t_k.
    pub fn truth(&self) -> TruthSample {
        let s = &self.state;
        TruthSample {
            tick: self.tick,
            stamp_ns: 0,
            layout_version: LAYOUT_VERSION,
            on_ground: u8::from(self.on_ground),
            crashed: u8::from(self.crashed),
            _pad: 0,
            pos_ned_m: s.pos.into(),
            vel_ned_mps: s.vel.into(),
            quat: s.quat,
            omega_radps: s.omega.into(),
            rpm: self.motors.rpm,
            health_w: self.health_at(self.time_s()),
            wind_ned_mps: (self.wind.velocity_ned(self.time_s()) + self.effects.turbulence_ned())
                .into(),
            cmd_deadline_misses: 0,
            cmd_rejected: 0,
        }
    }

    /// True while resting on the ground.
    pub fn on_ground(&self) -> bool {
        self.on_ground
    }

    /// Place the vehicle in free flight with a given state (tests and open-loop runs).
    pub fn set_state(&mut self, state: BodyState, rpm: [f64; 4]) {
        self.state = state;
        self.motors.rpm = rpm;
        self.on_ground = self.ground && state.pos.z >= 0.0 && state.vel.z >= 0.0;
    }

    /// Remove the ground: free flight everywhere (open-loop validation and physics tests).
    pub fn disable_ground(&mut self) {
        self.ground = false;
        self.on_ground = false;
    }
}

#[cfg(test)]
mod tests;
