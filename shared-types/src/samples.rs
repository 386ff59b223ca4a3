//! The four samples exchanged at 1 kHz (docs/ARCHITECTURE.md §1, §3).
//!
//! All are `#[repr(C)]`, `Copy`, flat (arrays, not nalgebra types), carry their tick and stamp
//! first, and carry [`LAYOUT_VERSION`] so a reader built against another layout can refuse them.
//! Field offsets, types and units are listed for other languages in [`crate::layout`] (and
//! `docs/LAYOUT.md`, which a test keeps equal to it).

use crate::bits::{AllocationMode, FaultKind, FaultKinds, MotorSet};
use iceoryx2::prelude::ZeroCopySend;

/// Bumped whenever any sample's layout changes.
pub const LAYOUT_VERSION: u32 = 3;

/// Marks "no sample" in tick fields that refer to another stream.
pub const NO_TICK: u64 = u64::MAX;

/// One IMU + attitude + position reading, published by the plant every tick. What an autopilot
/// sees: noisy, never the truth.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("quadfdi::SensorSample")]
#[repr(C)]
pub struct SensorSample {
    /// Tick k; the sample describes t_k = k·1 ms.
    pub tick: u64,
    /// CLOCK_MONOTONIC when published, ns (0 in-process).
    pub stamp_ns: u64,
    /// Tick of the CommandSample the plant applied over [t_{k−1}, t_k]; [`NO_TICK`] if none yet.
    pub cmd_tick: u64,
    /// [`LAYOUT_VERSION`].
    pub layout_version: u32,
    /// [`SENSOR_FLAG_GLITCH`], [`SENSOR_FLAG_END`].
    pub flags: u32,
    /// CLOCK_MONOTONIC when the plant received the command of `cmd_tick`, ns (0 in-process).
    pub cmd_received_ns: u64,
    /// Body rates p, q, r, rad/s (FRD).
    pub gyro_radps: [f64; 3],
    /// Specific force (gravity excluded), m/s² (FRD); `[0, 0, −g]` at rest.
    pub accel_mps2: [f64; 3],
    /// Roll, pitch, yaw, rad (ZYX, eq. 2.18–2.20).
    pub euler_rad: [f64; 3],
    /// Position, m (NED; z down).
    pub pos_ned_m: [f64; 3],
    /// Velocity, m/s (NED).
    pub vel_ned_mps: [f64; 3],
}
const _: () = assert!(core::mem::size_of::<SensorSample>() == 160);

/// SensorSample flag: a sensor glitch was injected (test aid; flight code never reads it).
pub const SENSOR_FLAG_GLITCH: u32 = 1;
/// SensorSample flag: the last sample of the run; receivers finish after it.
pub const SENSOR_FLAG_END: u32 = 2;

/// Flight mode, carried in every CommandSample (the FDI learns thresholds while `Disarmed` and
/// initialises its observer on the transition to `Takeoff`, thesis §5.1.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
#[repr(u8)]
pub enum FlightMode {
    /// On the ground, motors stopped.
    Disarmed = 0,
    /// Climbing to mission altitude.
    Takeoff = 1,
    /// Flying the mission legs.
    Mission = 2,
    /// Holding the final point of the mission.
    Hold = 3,
    /// Descending to the ground at the current horizontal position.
    Land = 4,
    /// Cannot follow the mission: level, hold horizontal position, descend slowly.
    Failsafe = 5,
}

impl FlightMode {
    /// Decode the wire byte; unknown values are `None` (and the sample is rejected).
    pub fn from_u8(v: u8) -> Option<Self> {
        Some(match v {
            0 => Self::Disarmed,
            1 => Self::Takeoff,
            2 => Self::Mission,
            3 => Self::Hold,
            4 => Self::Land,
            5 => Self::Failsafe,
            _ => return None,
        })
    }
    /// Lower-case name for logs and reports.
    pub fn name(self) -> &'static str {
        match self {
            Self::Disarmed => "disarmed",
            Self::Takeoff => "takeoff",
            Self::Mission => "mission",
            Self::Hold => "hold",
            Self::Land => "land",
            Self::Failsafe => "failsafe",
        }
    }
    /// True while the motors are allowed to spin.
    pub fn is_armed(self) -> bool {
        self != Self::Disarmed
    }
}

/// The controller's answer to SensorSample k.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("quadfdi::CommandSample")]
#[repr(C)]
pub struct CommandSample {
    /// Tick k of the sensor sample this answers.
    pub tick: u64,
    /// CLOCK_MONOTONIC when published, ns.
    pub stamp_ns: u64,
    /// `stamp_ns` of the SensorSample this answers.
    pub sensor_stamp_ns: u64,
    /// Tick of the HealthSample whose γ̂ the allocation used; [`NO_TICK`] if none (nominal).
    pub health_tick: u64,
    /// [`LAYOUT_VERSION`].
    pub layout_version: u32,
    /// [`FlightMode`] as a byte.
    pub mode: u8,
    /// [`AllocationMode`] as a byte: 0 nominal, 1 the fault-tolerant allocation of eq. 4.27,
    /// 2 the relaxed-hover law (a rotor lost for good, yaw given up).
    pub fault_tolerant: u8,
    /// 1 when the allocation had to saturate.
    pub saturated: u8,
    /// Motors the controller stops, bit i for motor i + 1: the ESC's disarmed output while the
    /// vehicle stays armed, so the motor spins down to 0 RPM instead of the idle speed of
    /// throttle 0 (1,203 RPM). The relaxed-hover law stops a dead rotor's opposite (layout 3;
    /// was a reserved byte). Bits above 3 are rejected.
    pub motor_stop: u8,
    /// Integer throttle per motor, 0–100 (eq. 3.9, ceil). What the ESCs get.
    pub throttle: [u8; 4],
    /// Sensor and health samples the controller rejected so far.
    pub rejected: u32,
    /// Motor speed the throttle commands, RPM (inverse of eq. 3.9).
    pub rpm_cmd: [f64; 4],
    /// Desired collective thrust N and torques N·m `[T, τφ, τθ, τψ]` after saturation.
    pub u_cmd: [f64; 4],
    /// Position reference, m (NED).
    pub pos_ref_ned_m: [f64; 3],
    /// Yaw reference, rad.
    pub yaw_ref_rad: f64,
    /// Attitude reference of the inner loop (roll, pitch after the tilt limit; yaw), rad.
    pub att_ref_rad: [f64; 3],
}
const _: () = assert!(core::mem::size_of::<CommandSample>() == 168);

impl CommandSample {
    /// A command known only from what the motors were given over the interval ending at
    /// `sensor_tick` (a flight log's row, an autopilot's outputs): its tick is the one before,
    /// it answers no health sample, the mode is `Mission` and every motor command is 0 until
    /// set.
    pub fn applied_before(sensor_tick: u64) -> Self {
        Self {
            tick: sensor_tick.saturating_sub(1),
            layout_version: LAYOUT_VERSION,
            health_tick: NO_TICK,
            mode: FlightMode::Mission as u8,
            ..Self::zeroed()
        }
    }

    /// Decoded flight mode, `None` for an unknown byte.
    pub fn flight_mode(&self) -> Option<FlightMode> {
        FlightMode::from_u8(self.mode)
    }

    /// Decoded allocation law, `None` for an unknown byte.
    pub fn allocation_mode(&self) -> Option<AllocationMode> {
        AllocationMode::from_u8(self.fault_tolerant)
    }

    /// Motors the controller stops (`motor_stop`).
    pub fn stopped(&self) -> MotorSet {
        MotorSet::from_bits_truncate(self.motor_stop)
    }
}

/// Phase of the FDI, carried in every HealthSample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum FdiPhase {
    /// On the ground, disarmed: observer synchronised to the measurements, thresholds learned.
    Learning = 0,
    /// Airborne transient after take-off: observer running, decisions inhibited.
    Settling = 1,
    /// Monitoring: residuals evaluated, no fault declared.
    Monitoring = 2,
    /// Fault declared; fast magnitude estimate (short window) in use.
    FastEstimate = 3,
    /// Fault declared; slow windowed magnitude estimate in use (§4.5).
    SlowEstimate = 4,
}

impl FdiPhase {
    /// Decode the wire byte.
    pub fn from_u8(v: u8) -> Option<Self> {
        Some(match v {
            0 => Self::Learning,
            1 => Self::Settling,
            2 => Self::Monitoring,
            3 => Self::FastEstimate,
            4 => Self::SlowEstimate,
            _ => return None,
        })
    }
    /// Lower-case name for logs and reports.
    pub fn name(self) -> &'static str {
        match self {
            Self::Learning => "learning",
            Self::Settling => "settling",
            Self::Monitoring => "monitoring",
            Self::FastEstimate => "fast-estimate",
            Self::SlowEstimate => "slow-estimate",
        }
    }
}

/// The FDI's answer to SensorSample k.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("quadfdi::HealthSample")]
#[repr(C)]
pub struct HealthSample {
    /// Tick k of the sensor sample this answers.
    pub tick: u64,
    /// CLOCK_MONOTONIC when published, ns.
    pub stamp_ns: u64,
    /// `stamp_ns` of the SensorSample this answers.
    pub sensor_stamp_ns: u64,
    /// Tick of the CommandSample that drove the observer over [t_{k−1}, t_k]; [`NO_TICK`] if none.
    pub cmd_tick: u64,
    /// [`LAYOUT_VERSION`].
    pub layout_version: u32,
    /// Bit i set: motor i+1 declared faulty.
    pub fault_mask: u8,
    /// Motor (1–4) of the most recent declaration, 0 if none.
    pub isolated_motor: u8,
    /// [`FdiPhase`] as a byte.
    pub phase: u8,
    /// Fault kind of each declared motor, two bits per motor (bits 2i, 2i+1 for motor i+1), see
    /// [`FaultKinds`]; meaningful only where `fault_mask` declares the motor.
    pub kind: u8,
    /// Thau attitude residuals r4–r6 (eq. 4.16): measured − estimated roll, pitch, yaw, rad.
    pub residual_rad: [f64; 3],
    /// Thau attitude-rate residuals: gyro − estimated p, q, r, low-pass filtered, rad/s
    /// (the detection statistic; see fdi-proc's `thau` module for why).
    pub residual_radps: [f64; 3],
    /// Adaptive thresholds δ = k_σ·σ for `residual_rad`, rad (eq. 4.24).
    pub threshold_rad: [f64; 3],
    /// Adaptive thresholds for `residual_radps`, rad/s.
    pub threshold_radps: [f64; 3],
    /// Motor thrust effectiveness W_i estimated by the dynamic-inversion observer (eq. 4.17–4.23,
    /// reported as W, not the ω-ratio √W).
    pub health_w: [f64; 4],
    /// Health threshold δ_w: a motor is suspect when `health_w < 1 − δ_w`.
    pub health_delta: f64,
    /// Estimated fault magnitude γ̂_i = 1 − Ŵ_i (eq. 4.25), 0 for motors not declared faulty.
    pub gamma: [f64; 4],
    /// Sensor samples rejected by the FDI so far (non-finite or impossible values).
    pub rejected: u32,
    /// Delivered speed of a motor classified stuck (effective RPM, the thrust trim applied), 0
    /// when none is; the allocation holds that motor at it.
    pub stuck_rpm: f32,
}
const _: () = assert!(core::mem::size_of::<HealthSample>() == 216);

impl HealthSample {
    /// Decoded phase, `None` for an unknown byte.
    pub fn fdi_phase(&self) -> Option<FdiPhase> {
        FdiPhase::from_u8(self.phase)
    }

    /// Motors declared faulty (`fault_mask`).
    pub fn declared(&self) -> MotorSet {
        MotorSet::from_bits_truncate(self.fault_mask)
    }

    /// The fault kind of every motor (meaningful for declared motors only).
    pub fn kinds(&self) -> FaultKinds {
        FaultKinds::from_bits(self.kind)
    }

    /// Declared motors of kind `k`.
    pub fn declared_of(&self, k: FaultKind) -> MotorSet {
        self.kinds().motors_of(k, self.declared())
    }

    /// The motor of the most recent declaration (0-based), if any.
    pub fn isolated(&self) -> Option<usize> {
        usize::from(self.isolated_motor).checked_sub(1)
    }
}

/// The true state at tick k, for scoring only. The FDI and controller never read it.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("quadfdi::TruthSample")]
#[repr(C)]
pub struct TruthSample {
    /// Tick k.
    pub tick: u64,
    /// CLOCK_MONOTONIC when published, ns.
    pub stamp_ns: u64,
    /// [`LAYOUT_VERSION`].
    pub layout_version: u32,
    /// 1 while resting on the ground.
    pub on_ground: u8,
    /// 1 once the vehicle hit the ground faster than 2 m/s or tilted past 90° (latched).
    pub crashed: u8,
    /// Reserved, 0.
    pub _pad: u16,
    /// Position, m (NED).
    pub pos_ned_m: [f64; 3],
    /// Velocity, m/s (NED).
    pub vel_ned_mps: [f64; 3],
    /// Attitude quaternion, scalar first, body → NED.
    pub quat: [f64; 4],
    /// Body rates, rad/s (FRD).
    pub omega_radps: [f64; 3],
    /// Actual motor speeds, RPM.
    pub rpm: [f64; 4],
    /// Injected thrust effectiveness W_i (1 healthy).
    pub health_w: [f64; 4],
    /// Wind velocity (steady + gust), m/s (NED).
    pub wind_ned_mps: [f64; 3],
    /// Ticks for which no fresh command had arrived by the time the plant stepped (realtime).
    pub cmd_deadline_misses: u32,
    /// Command samples the plant rejected.
    pub cmd_rejected: u32,
}
const _: () = assert!(core::mem::size_of::<TruthSample>() == 224);

macro_rules! zeroed {
    ($t:ty, $($f:ident: $v:expr),* $(,)?) => {
        impl $t {
            /// An all-zero sample of the current layout version.
            pub const fn zeroed() -> Self {
                Self { $($f: $v),* }
            }
        }
    };
}
zeroed!(SensorSample, tick: 0, stamp_ns: 0, cmd_tick: NO_TICK, layout_version: LAYOUT_VERSION,
    flags: 0, cmd_received_ns: 0, gyro_radps: [0.0; 3], accel_mps2: [0.0; 3], euler_rad: [0.0; 3],
    pos_ned_m: [0.0; 3], vel_ned_mps: [0.0; 3]);
zeroed!(CommandSample, tick: 0, stamp_ns: 0, sensor_stamp_ns: 0, health_tick: NO_TICK,
    layout_version: LAYOUT_VERSION, mode: 0, fault_tolerant: 0, saturated: 0, motor_stop: 0,
    throttle: [0; 4], rejected: 0, rpm_cmd: [0.0; 4], u_cmd: [0.0; 4], pos_ref_ned_m: [0.0; 3],
    yaw_ref_rad: 0.0, att_ref_rad: [0.0; 3]);
zeroed!(HealthSample, tick: 0, stamp_ns: 0, sensor_stamp_ns: 0, cmd_tick: NO_TICK,
    layout_version: LAYOUT_VERSION, fault_mask: 0, isolated_motor: 0, phase: 0, kind: 0,
    residual_rad: [0.0; 3], residual_radps: [0.0; 3], threshold_rad: [0.0; 3],
    threshold_radps: [0.0; 3], health_w: [1.0; 4], health_delta: 0.0, gamma: [0.0; 4],
    rejected: 0, stuck_rpm: 0.0);
zeroed!(TruthSample, tick: 0, stamp_ns: 0, layout_version: LAYOUT_VERSION, on_ground: 0,
    crashed: 0, _pad: 0, pos_ned_m: [0.0; 3], vel_ned_mps: [0.0; 3], quat: [1.0, 0.0, 0.0, 0.0],
    omega_radps: [0.0; 3], rpm: [0.0; 4], health_w: [1.0; 4], wind_ned_mps: [0.0; 3],
    cmd_deadline_misses: 0, cmd_rejected: 0);

/// Why a received sample was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SampleRejection {
    /// Written by a different layout.
    LayoutVersion,
    /// A field is NaN or infinite.
    NonFinite,
    /// A field is finite but physically impossible (named).
    Impossible(&'static str),
}

fn all_finite(groups: &[&[f64]]) -> bool {
    groups.iter().all(|g| g.iter().all(|v| v.is_finite()))
}

/// Largest body rate a sensor sample may report, rad/s (a 2000 °/s gyro saturates at 34.9).
pub const MAX_GYRO_RADPS: f64 = 35.0;
/// Largest specific force a sensor sample may report, m/s² (a 16 g accelerometer).
pub const MAX_ACCEL_MPS2: f64 = 16.0 * crate::GRAVITY_MPS2;
/// Largest distance from the origin a sensor sample may report, m.
pub const MAX_POSITION_M: f64 = 10_000.0;
/// Largest speed a sensor sample may report, m/s.
pub const MAX_SPEED_MPS: f64 = 100.0;

impl SensorSample {
    /// Accept only what a working IMU and position source can produce. Called by every receiver
    /// before the sample touches any state; a rejected sample is counted and dropped.
    pub fn validate(&self) -> Result<(), SampleRejection> {
        if self.layout_version != LAYOUT_VERSION {
            return Err(SampleRejection::LayoutVersion);
        }
        if !all_finite(&[
            &self.gyro_radps,
            &self.accel_mps2,
            &self.euler_rad,
            &self.pos_ned_m,
            &self.vel_ned_mps,
        ]) {
            return Err(SampleRejection::NonFinite);
        }
        if self.gyro_radps.iter().any(|v| v.abs() > MAX_GYRO_RADPS) {
            return Err(SampleRejection::Impossible("gyro_radps"));
        }
        if self.accel_mps2.iter().any(|v| v.abs() > MAX_ACCEL_MPS2) {
            return Err(SampleRejection::Impossible("accel_mps2"));
        }
        let [r, p, y] = self.euler_rad;
        let pi = core::f64::consts::PI;
        if r.abs() > pi + 1e-6 || p.abs() > pi / 2.0 + 1e-6 || y.abs() > pi + 1e-6 {
            return Err(SampleRejection::Impossible("euler_rad"));
        }
        if self.pos_ned_m.iter().any(|v| v.abs() > MAX_POSITION_M) {
            return Err(SampleRejection::Impossible("pos_ned_m"));
        }
        if self.vel_ned_mps.iter().any(|v| v.abs() > MAX_SPEED_MPS) {
            return Err(SampleRejection::Impossible("vel_ned_mps"));
        }
        Ok(())
    }
}

impl CommandSample {
    /// Accept only commands a controller can produce (throttle ≤ 100, known mode, finite values).
    pub fn validate(&self) -> Result<(), SampleRejection> {
        if self.layout_version != LAYOUT_VERSION {
            return Err(SampleRejection::LayoutVersion);
        }
        if !all_finite(&[
            &self.rpm_cmd,
            &self.u_cmd,
            &self.pos_ref_ned_m,
            &[self.yaw_ref_rad],
            &self.att_ref_rad,
        ]) {
            return Err(SampleRejection::NonFinite);
        }
        if self
            .throttle
            .iter()
            .any(|&t| t > crate::params::THROTTLE_MAX)
        {
            return Err(SampleRejection::Impossible("throttle"));
        }
        if self.flight_mode().is_none() {
            return Err(SampleRejection::Impossible("mode"));
        }
        if MotorSet::from_bits(self.motor_stop).is_none() {
            return Err(SampleRejection::Impossible("motor_stop"));
        }
        if self.allocation_mode().is_none() {
            return Err(SampleRejection::Impossible("fault_tolerant"));
        }
        Ok(())
    }
}

impl HealthSample {
    /// Accept only health samples whose γ̂ can be applied: finite, γ̂ ∈ [0, 1], mask ≤ 0b1111.
    pub fn validate(&self) -> Result<(), SampleRejection> {
        if self.layout_version != LAYOUT_VERSION {
            return Err(SampleRejection::LayoutVersion);
        }
        if !all_finite(&[
            &self.gamma,
            &self.health_w,
            &self.residual_rad,
            &self.residual_radps,
        ]) {
            return Err(SampleRejection::NonFinite);
        }
        if self.gamma.iter().any(|g| !(0.0..=1.0).contains(g)) {
            return Err(SampleRejection::Impossible("gamma"));
        }
        if MotorSet::from_bits(self.fault_mask).is_none() || self.isolated_motor > 4 {
            return Err(SampleRejection::Impossible("fault_mask"));
        }
        if !(self.stuck_rpm.is_finite() && self.stuck_rpm >= 0.0) {
            return Err(SampleRejection::Impossible("stuck_rpm"));
        }
        Ok(())
    }
}

impl TruthSample {
    /// Accept only truth of the current layout with finite values.
    pub fn validate(&self) -> Result<(), SampleRejection> {
        if self.layout_version != LAYOUT_VERSION {
            return Err(SampleRejection::LayoutVersion);
        }
        if !all_finite(&[
            &self.pos_ned_m,
            &self.vel_ned_mps,
            &self.quat,
            &self.omega_radps,
            &self.rpm,
            &self.health_w,
            &self.wind_ned_mps,
        ]) {
            return Err(SampleRejection::NonFinite);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zeroed_samples_validate() {
        assert_eq!(SensorSample::zeroed().validate(), Ok(()));
        assert_eq!(CommandSample::zeroed().validate(), Ok(()));
        assert_eq!(HealthSample::zeroed().validate(), Ok(()));
    }

    #[test]
    fn non_finite_and_impossible_sensor_values_are_rejected() {
        let mut s = SensorSample::zeroed();
        s.gyro_radps[1] = f64::NAN;
        assert_eq!(s.validate(), Err(SampleRejection::NonFinite));
        let mut s = SensorSample::zeroed();
        s.accel_mps2[2] = f64::INFINITY;
        assert_eq!(s.validate(), Err(SampleRejection::NonFinite));
        let mut s = SensorSample::zeroed();
        s.gyro_radps[0] = 100.0;
        assert_eq!(s.validate(), Err(SampleRejection::Impossible("gyro_radps")));
        let mut s = SensorSample::zeroed();
        s.euler_rad[1] = 2.0;
        assert_eq!(s.validate(), Err(SampleRejection::Impossible("euler_rad")));
        let mut s = SensorSample::zeroed();
        s.layout_version = 99;
        assert_eq!(s.validate(), Err(SampleRejection::LayoutVersion));
    }

    #[test]
    fn bad_commands_and_health_are_rejected() {
        let mut c = CommandSample::zeroed();
        c.throttle[2] = 101;
        assert_eq!(c.validate(), Err(SampleRejection::Impossible("throttle")));
        c.throttle[2] = 100;
        c.motor_stop = 0b1_0000;
        assert_eq!(c.validate(), Err(SampleRejection::Impossible("motor_stop")));
        let mut c = CommandSample::zeroed();
        c.mode = 17;
        assert_eq!(c.validate(), Err(SampleRejection::Impossible("mode")));
        let mut h = HealthSample::zeroed();
        h.gamma[0] = 1.5;
        assert_eq!(h.validate(), Err(SampleRejection::Impossible("gamma")));
        let mut h = HealthSample::zeroed();
        h.health_w[3] = f64::NAN;
        assert_eq!(h.validate(), Err(SampleRejection::NonFinite));
    }
}
