//! The FDI's model of the four motors (thesis eq. 4.23): the speeds the commanded throttles should
//! give, through the first-order lag, as the plant's zero-order hold applies them.

use shared_types::{CommandSample, FlightMode, MOTORS, MotorSet, VehicleParams};

/// What the motors were driven with over the last tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorDrive {
    /// Interval-mean expected ω² per motor over [t_{k−1}, t_k], RPM².
    pub omega_sq: [f64; 4],
    /// The command held says the vehicle is armed.
    pub armed: bool,
    /// Motors the command stops (`CommandSample::motor_stop`).
    pub stopped: MotorSet,
}

/// Expected motor speeds from the commands.
#[derive(Debug, Clone)]
pub struct MotorModel {
    model: VehicleParams,
    /// exp(−h/τ_m): the lag's decay per tick.
    decay: f64,
    rpm: [f64; 4],
    held: Option<CommandSample>,
}

impl MotorModel {
    /// Model of the motors of `model`, stepped every `h_s` seconds.
    pub fn new(model: &VehicleParams, h_s: f64) -> Self {
        Self {
            model: *model,
            decay: (-h_s / model.motor_tau_s).exp(),
            rpm: [0.0; 4],
            held: None,
        }
    }

    /// Advance over the last tick with the command applied (`None`: none arrived for this tick;
    /// the plant holds the last one, zero-order hold, and so does the model — only a command that
    /// says so disarms).
    pub fn advance(&mut self, cmd: Option<&CommandSample>) -> MotorDrive {
        if let Some(c) = cmd {
            self.held = Some(*c);
        }
        let cmd = self.held.as_ref();
        let armed = cmd.is_some_and(|c| c.flight_mode().is_some_and(FlightMode::is_armed));
        let stopped = cmd.map_or(MotorSet::EMPTY, CommandSample::stopped);
        let mut omega_sq = [0.0; MOTORS];
        for m in 0..MOTORS {
            let target = match cmd {
                // A stopped motor (ESC disarmed output) spins down to 0, not to idle.
                Some(c) if armed && !stopped.contains(m) => self.model.commanded_rpm(c, m),
                _ => 0.0,
            };
            let before = self.rpm[m];
            self.rpm[m] = target + (before - target) * self.decay;
            // The rotor's own healthy thrust trim (1 unless identified from flights).
            omega_sq[m] =
                self.model.thrust_trim[m] * 0.5 * (before * before + self.rpm[m] * self.rpm[m]);
        }
        MotorDrive {
            omega_sq,
            armed,
            stopped,
        }
    }
}
