//! Flight-mode manager (thesis §5.1.1): disarmed on the ground → take-off at `takeoff_at_s` →
//! mission → hold at the end; failsafe when the vehicle cannot follow the mission, which levels,
//! holds its horizontal position and descends, then disarms on the ground for good.

use crate::mission::{Mission, PAUSE_S};
use nalgebra::Vector3;
use shared_types::scenario::MissionKind;
use shared_types::{FlightMode, Scenario, TICK_S};

/// Reference error beyond which the mission is abandoned, m.
pub const FAILSAFE_REF_ERROR_M: f64 = 5.0;
/// Tilt beyond which the mission is abandoned, rad.
pub const FAILSAFE_TILT_RAD: f64 = 1.05; // 60°
/// How long a failsafe condition must hold before it trips, ticks.
pub const FAILSAFE_PERSIST_TICKS: u32 = 100;

/// Mode state machine.
#[derive(Debug, Clone)]
pub struct ModeManager {
    mode: FlightMode,
    entered_tick: u64,
    takeoff_at_s: f64,
    failsafe_count: u32,
    ground_count: u32,
    landed_for_good: bool,
}

impl ModeManager {
    /// Disarmed, waiting for `takeoff_at_s`.
    pub fn new(s: &Scenario) -> Self {
        Self {
            mode: FlightMode::Disarmed,
            entered_tick: 0,
            takeoff_at_s: s.mission.takeoff_at_s,
            failsafe_count: 0,
            ground_count: 0,
            landed_for_good: false,
        }
    }

    /// Current mode.
    pub fn mode(&self) -> FlightMode {
        self.mode
    }

    /// Tick at which the current mode was entered.
    pub fn entered_tick(&self) -> u64 {
        self.entered_tick
    }

    /// Land now, whatever the mode (a rotor was lost for good; from [`FlightMode::Land`] the
    /// machine disarms on the ground as usual).
    pub fn emergency_land(&mut self, tick: u64) {
        if self.mode != FlightMode::Disarmed && self.mode != FlightMode::Land {
            self.mode = FlightMode::Land;
            self.entered_tick = tick;
            self.ground_count = 0;
        }
    }

    /// Advance the machine for tick at time `t` (s); returns the mode for this tick.
    pub fn update(
        &mut self,
        t: f64,
        pos: Vector3<f64>,
        vel: Vector3<f64>,
        tilt: f64,
        ref_err: f64,
        mission: Option<&Mission>,
        takeoff_tick: u64,
    ) -> FlightMode {
        use FlightMode::*;
        let tick = (t / TICK_S).round() as u64;
        let since_takeoff = tick.saturating_sub(takeoff_tick) as f64 * TICK_S;
        let next = match self.mode {
            Disarmed if !self.landed_for_good && t >= self.takeoff_at_s => Takeoff,
            Disarmed => Disarmed,
            Takeoff | Mission | Hold => {
                let bad = since_takeoff > 2.0
                    && (ref_err > FAILSAFE_REF_ERROR_M || tilt > FAILSAFE_TILT_RAD);
                self.failsafe_count = if bad { self.failsafe_count + 1 } else { 0 };
                match (self.mode, mission) {
                    _ if self.failsafe_count >= FAILSAFE_PERSIST_TICKS => Failsafe,
                    (Takeoff, Some(m))
                        if m.kind() == MissionKind::Hover && since_takeoff >= m.climb_end_s() =>
                    {
                        Hold
                    }
                    (Takeoff, Some(m)) if since_takeoff >= m.climb_end_s() + PAUSE_S => Mission,
                    (Mission, Some(m)) if since_takeoff >= m.end_s() => Hold,
                    (m, _) => m,
                }
            }
            Land | Failsafe => {
                let down = pos.z > -0.05 && vel.norm() < 0.2;
                self.ground_count = if down { self.ground_count + 1 } else { 0 };
                if self.ground_count > 500 {
                    self.landed_for_good = true;
                    Disarmed
                } else {
                    self.mode
                }
            }
        };
        if next != self.mode {
            self.mode = next;
            self.entered_tick = tick;
        }
        self.mode
    }
}
