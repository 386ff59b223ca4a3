//! The FDI on a companion computer: sensor and command samples assembled from an autopilot's
//! MAVLink stream instead of the iceoryx2 services (`fdi-proc --mavlink`, docs/COMPANION.md).
//!
//! Which message fills what:
//!
//! - `HIGHRES_IMU`: gyro (rad/s) and accelerometer (specific force, m/s²), body FRD — the same
//!   frames and units as [`SensorSample`]. Its `time_usec` is the sample's time, and it closes
//!   the sample: the FDI steps on every HIGHRES_IMU with the newest of everything else
//!   received before it (autopilots stream the other messages at their own rates).
//! - `ATTITUDE`: roll, pitch, yaw (rad); `LOCAL_POSITION_NED`: position (m) and velocity (m/s),
//!   NED. Absent ones stay 0, as in a flight log without those columns.
//! - `ACTUATOR_OUTPUT_STATUS` (outputs 1–32) or `SERVO_OUTPUT_RAW` (outputs 1–8): the motor
//!   outputs, mapped to the vehicle's commands by the vehicle file's `[mavlink]` table
//!   ([`MavlinkOutputs`]): the output that drives each motor, and the output range of the
//!   command range. The newest outputs before a sample are the command applied over the
//!   interval ending at it. An output below `output_min` is a stopped motor; all four stopped
//!   is a disarmed vehicle (the FDI learns its thresholds while disarmed).
//!
//! A sample is on a tick of the vehicle's rate: `tick = round(time_usec · rate)`. A sample whose
//! time does not come after the previous one, whose outputs do not map into the vehicle's
//! command range or which has a non-finite value is refused and counted; the FDI's own checks
//! refuse the rest. A gap in the ticks (lost datagrams) starts the observers over, as after a
//! stall in the iceoryx2 pipeline.

use mavlink::dialects::common::{
    ACTUATOR_OUTPUT_STATUS_DATA, ATTITUDE_DATA, HIGHRES_IMU_DATA, LOCAL_POSITION_NED_DATA,
    MavMessage, SERVO_OUTPUT_RAW_DATA,
};
use shared_types::samples::{LAYOUT_VERSION, NO_TICK};
use shared_types::vehicle::{MAVLINK_OUTPUTS, MavlinkOutputs};
use shared_types::{CommandMap, CommandSample, FlightMode, MOTORS, SensorSample, VehicleParams};

/// Why a MAVLink sample was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    /// Its time is not after the previous sample's.
    NotAfter,
    /// A motor output outside what the vehicle's `[mavlink]` range maps to a command.
    Output,
    /// A value is NaN or infinite.
    NonFinite,
}

/// Samples refused, by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Refusals {
    /// [`Refusal::NotAfter`].
    pub not_after: u64,
    /// [`Refusal::Output`].
    pub output: u64,
    /// [`Refusal::NonFinite`].
    pub non_finite: u64,
}

impl Refusals {
    fn count(&mut self, r: Refusal) {
        let c = match r {
            Refusal::NotAfter => &mut self.not_after,
            Refusal::Output => &mut self.output,
            Refusal::NonFinite => &mut self.non_finite,
        };
        *c += 1;
    }

    /// All of them.
    pub fn total(&self) -> u64 {
        self.not_after + self.output + self.non_finite
    }
}

/// One sample for the FDI: the sensor sample and the command applied over the interval ending
/// at it (none before the first outputs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Assembled {
    /// Sensor sample.
    pub sensor: SensorSample,
    /// Command.
    pub command: Option<CommandSample>,
    /// Ticks skipped since the previous sample (lost datagrams).
    pub gap: u64,
}

/// The newest motor outputs received, indexed by output number − 1.
type Outputs = [f64; MAVLINK_OUTPUTS as usize];

/// Turns an autopilot's MAVLink messages into [`Assembled`] samples.
#[derive(Debug, Clone)]
pub struct Assembler {
    model: VehicleParams,
    map: MavlinkOutputs,
    rate_hz: f64,
    euler: [f64; 3],
    pos: [f64; 3],
    vel: [f64; 3],
    outputs: Option<Outputs>,
    last_tick: Option<u64>,
    refused: Refusals,
}

impl Assembler {
    /// For a vehicle (its command map), its outputs and its sample rate.
    pub fn new(model: VehicleParams, map: MavlinkOutputs, rate_hz: f64) -> Self {
        Self {
            model,
            map,
            rate_hz,
            euler: [0.0; 3],
            pos: [0.0; 3],
            vel: [0.0; 3],
            outputs: None,
            last_tick: None,
            refused: Refusals::default(),
        }
    }

    /// Samples refused so far.
    pub fn refused(&self) -> Refusals {
        self.refused
    }

    /// Take one message; a HIGHRES_IMU gives a sample (or a refusal, counted).
    pub fn on_message(&mut self, msg: &MavMessage) -> Option<Result<Assembled, Refusal>> {
        match msg {
            MavMessage::HIGHRES_IMU(m) => {
                let r = self.sample(m);
                if let Err(e) = r {
                    self.refused.count(e);
                }
                return Some(r);
            }
            MavMessage::ATTITUDE(m) => self.attitude(m),
            MavMessage::LOCAL_POSITION_NED(m) => self.position(m),
            MavMessage::ACTUATOR_OUTPUT_STATUS(m) => self.actuator_outputs(m),
            MavMessage::SERVO_OUTPUT_RAW(m) => self.servo_outputs(m),
            _ => {}
        }
        None
    }

    fn attitude(&mut self, m: &ATTITUDE_DATA) {
        self.euler = [m.roll, m.pitch, m.yaw].map(f64::from);
    }

    fn position(&mut self, m: &LOCAL_POSITION_NED_DATA) {
        self.pos = [m.x, m.y, m.z].map(f64::from);
        self.vel = [m.vx, m.vy, m.vz].map(f64::from);
    }

    fn actuator_outputs(&mut self, m: &ACTUATOR_OUTPUT_STATUS_DATA) {
        self.outputs = Some(m.actuator.map(f64::from));
    }

    fn servo_outputs(&mut self, m: &SERVO_OUTPUT_RAW_DATA) {
        let mut o = [f64::NAN; MAVLINK_OUTPUTS as usize];
        let raw = [
            m.servo1_raw,
            m.servo2_raw,
            m.servo3_raw,
            m.servo4_raw,
            m.servo5_raw,
            m.servo6_raw,
            m.servo7_raw,
            m.servo8_raw,
        ];
        for (x, r) in o.iter_mut().zip(raw) {
            *x = f64::from(r);
        }
        self.outputs = Some(o);
    }

    fn sample(&mut self, m: &HIGHRES_IMU_DATA) -> Result<Assembled, Refusal> {
        let tick = (m.time_usec as f64 * 1e-6 * self.rate_hz).round() as u64;
        if self.last_tick.is_some_and(|l| tick <= l) {
            return Err(Refusal::NotAfter);
        }
        let mut s = SensorSample {
            tick,
            layout_version: LAYOUT_VERSION,
            cmd_tick: NO_TICK,
            ..SensorSample::zeroed()
        };
        s.gyro_radps = [m.xgyro, m.ygyro, m.zgyro].map(f64::from);
        s.accel_mps2 = [m.xacc, m.yacc, m.zacc].map(f64::from);
        s.euler_rad = self.euler;
        s.pos_ned_m = self.pos;
        s.vel_ned_mps = self.vel;
        let values = [
            s.gyro_radps,
            s.accel_mps2,
            s.euler_rad,
            s.pos_ned_m,
            s.vel_ned_mps,
        ];
        if !values.iter().flatten().all(|v| v.is_finite()) {
            return Err(Refusal::NonFinite);
        }
        let command = match &self.outputs {
            Some(o) => Some(self.command(o, tick)?),
            None => None,
        };
        if let Some(c) = &command {
            s.cmd_tick = c.tick;
        }
        let gap = self.last_tick.map_or(0, |l| tick - l - 1);
        self.last_tick = Some(tick);
        Ok(Assembled {
            sensor: s,
            command,
            gap,
        })
    }

    /// The command the outputs `o` stand for, applied over the interval ending at `tick`.
    fn command(&self, o: &Outputs, tick: u64) -> Result<CommandSample, Refusal> {
        let mut cmd = CommandSample::applied_before(tick);
        let mut stopped = 0u8;
        for m in 0..MOTORS {
            let out = o[usize::from(self.map.outputs[m]) - 1];
            if !out.is_finite() {
                return Err(Refusal::Output);
            }
            if out < self.map.output_min {
                stopped |= 1 << m;
                continue;
            }
            let x = self.command_of(out).ok_or(Refusal::Output)?;
            self.model
                .set_command(&mut cmd, m, x)
                .map_err(|_| Refusal::Output)?;
        }
        if stopped == 0b1111 {
            cmd.mode = FlightMode::Disarmed as u8;
        } else {
            cmd.motor_stop = stopped;
        }
        Ok(cmd)
    }

    /// Output `out` (at or above `output_min`) in the command map's units; None above the range.
    fn command_of(&self, out: f64) -> Option<f64> {
        let MavlinkOutputs {
            output_min: lo,
            output_max: hi,
            ..
        } = self.map;
        if out > hi {
            return None;
        }
        let x = (out - lo) / (hi - lo) * self.model.command_max();
        Some(match self.model.command_map {
            CommandMap::Throttle => x.round(),
            CommandMap::Polynomial { .. } => x,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn imu(t_us: u64, gyro_p: f32) -> MavMessage {
        MavMessage::HIGHRES_IMU(HIGHRES_IMU_DATA {
            time_usec: t_us,
            xgyro: gyro_p,
            zacc: -9.81,
            ..HIGHRES_IMU_DATA::DEFAULT
        })
    }

    fn outputs(us: [f32; 4]) -> MavMessage {
        let mut a = [0.0; 32];
        a[..4].copy_from_slice(&us);
        MavMessage::ACTUATOR_OUTPUT_STATUS(ACTUATOR_OUTPUT_STATUS_DATA {
            time_usec: 0,
            active: 0b1111,
            actuator: a,
        })
    }

    fn thesis() -> Assembler {
        Assembler::new(VehicleParams::default(), MavlinkOutputs::default(), 1000.0)
    }

    #[test]
    fn an_imu_message_closes_a_sample_with_the_newest_attitude_position_and_outputs() {
        let mut a = thesis();
        assert!(
            a.on_message(&outputs([1420.0, 1430.0, 1000.0, 900.0]))
                .is_none()
        );
        let att = ATTITUDE_DATA {
            roll: 0.1,
            pitch: -0.2,
            yaw: 1.5,
            ..ATTITUDE_DATA::DEFAULT
        };
        a.on_message(&MavMessage::ATTITUDE(att));
        let s = a.on_message(&imu(3_016_000, 0.25)).unwrap().unwrap();
        assert_eq!(s.sensor.tick, 3016);
        assert_eq!(s.sensor.gyro_radps[0], f64::from(0.25f32));
        assert_eq!(s.sensor.euler_rad[2], f64::from(1.5f32));
        let c = s.command.unwrap();
        assert_eq!((c.tick, s.sensor.cmd_tick), (3015, 3015));
        // 1420 µs of 1000–2000 is throttle 42; 1000 is throttle 0, armed; 900 is stopped.
        assert_eq!(c.throttle, [42, 43, 0, 0]);
        assert_eq!(c.motor_stop, 0b1000);
        assert_eq!(c.mode, FlightMode::Mission as u8);
    }

    #[test]
    fn all_outputs_below_the_range_are_a_disarmed_vehicle() {
        let mut a = thesis();
        a.on_message(&outputs([900.0; 4]));
        let s = a.on_message(&imu(1_000, 0.0)).unwrap().unwrap();
        assert_eq!(s.command.unwrap().mode, FlightMode::Disarmed as u8);
    }

    #[test]
    fn the_vehicle_file_names_which_output_drives_which_motor() {
        let map = MavlinkOutputs {
            outputs: [3, 1, 4, 2],
            ..MavlinkOutputs::default()
        };
        let mut a = Assembler::new(VehicleParams::default(), map, 1000.0);
        a.on_message(&outputs([1100.0, 1200.0, 1300.0, 1400.0]));
        let c = a.on_message(&imu(1_000, 0.0)).unwrap().unwrap().command;
        assert_eq!(c.unwrap().throttle, [30, 10, 40, 20]);
    }

    #[test]
    fn servo_output_raw_serves_as_well_for_outputs_1_to_8() {
        let map = MavlinkOutputs {
            outputs: [5, 6, 7, 8],
            ..MavlinkOutputs::default()
        };
        let mut a = Assembler::new(VehicleParams::default(), map, 1000.0);
        a.on_message(&MavMessage::SERVO_OUTPUT_RAW(SERVO_OUTPUT_RAW_DATA {
            servo5_raw: 1500,
            servo6_raw: 1510,
            servo7_raw: 1520,
            servo8_raw: 1530,
            ..SERVO_OUTPUT_RAW_DATA::DEFAULT
        }));
        let c = a.on_message(&imu(2_000, 0.0)).unwrap().unwrap().command;
        assert_eq!(c.unwrap().throttle, [50, 51, 52, 53]);
        // Outputs 9–32 do not exist in SERVO_OUTPUT_RAW: a map naming them refuses the sample.
        let far = MavlinkOutputs {
            outputs: [9, 6, 7, 8],
            ..MavlinkOutputs::default()
        };
        let mut b = Assembler::new(VehicleParams::default(), far, 1000.0);
        b.on_message(&MavMessage::SERVO_OUTPUT_RAW(
            SERVO_OUTPUT_RAW_DATA::DEFAULT,
        ));
        assert_eq!(b.on_message(&imu(2_000, 0.0)), Some(Err(Refusal::Output)));
    }

    #[test]
    fn late_out_of_range_and_non_finite_samples_are_refused_and_counted() {
        let mut a = thesis();
        assert!(a.on_message(&imu(5_000, 0.0)).unwrap().is_ok());
        assert_eq!(a.on_message(&imu(5_000, 0.0)), Some(Err(Refusal::NotAfter)));
        assert_eq!(
            a.on_message(&imu(6_000, f32::NAN)),
            Some(Err(Refusal::NonFinite))
        );
        a.on_message(&outputs([2100.0, 1500.0, 1500.0, 1500.0]));
        assert_eq!(a.on_message(&imu(7_000, 0.0)), Some(Err(Refusal::Output)));
        a.on_message(&outputs([1500.0; 4]));
        let s = a.on_message(&imu(9_000, 0.0)).unwrap().unwrap();
        assert_eq!(s.gap, 3, "ticks 6–8 never came as samples");
        let r = a.refused();
        assert_eq!(
            (r.not_after, r.non_finite, r.output, r.total()),
            (1, 1, 1, 3)
        );
    }
}
