//! The project's flight-log layout (docs/LOG.md): one CSV row per sensor sample, with the motor
//! commands that were applied over the interval ending at that sample — exactly what
//! `fdi_proc::Fdi::step` takes, so that a log replays through the same FDI code as a live run.
//!
//! Rows are named by a header line; columns may come in any order and unknown columns are
//! ignored. Numbers are written with Rust's shortest round-trip formatting, so a log written
//! from a simulated run replays bit for bit.

use shared_types::samples::{LAYOUT_VERSION, NO_TICK};
use shared_types::{CommandSample, FlightMode, SensorSample, VehicleParams};
use std::io::{BufRead, Write};
use std::path::Path;

/// First line of every log this project writes (a reader accepts logs without it).
pub const MAGIC: &str = "# quadfdi flight log v1";

/// Sensor columns, in the order they are written, with the field each fills.
const SENSOR: [&str; 16] = [
    "t_s",
    "gyro_p_radps",
    "gyro_q_radps",
    "gyro_r_radps",
    "acc_x_mps2",
    "acc_y_mps2",
    "acc_z_mps2",
    "roll_rad",
    "pitch_rad",
    "yaw_rad",
    "pos_n_m",
    "pos_e_m",
    "pos_d_m",
    "vel_n_mps",
    "vel_e_mps",
    "vel_d_mps",
];
/// Command columns: the command's tick, flight mode name, stopped motors (bit i = motor i+1),
/// and each motor's command in the vehicle's command units (throttle 0–100 for the thesis map).
const COMMAND: [&str; 7] = [
    "cmd_tick",
    "mode",
    "motor_stop",
    "cmd_1",
    "cmd_2",
    "cmd_3",
    "cmd_4",
];
/// Columns a log must have (the rest default: attitude, position, velocity and the x/y
/// accelerometer to 0, the command's tick to the row before).
const REQUIRED: [&str; 9] = [
    "t_s",
    "gyro_p_radps",
    "gyro_q_radps",
    "gyro_r_radps",
    "acc_z_mps2",
    "cmd_1",
    "cmd_2",
    "cmd_3",
    "cmd_4",
];

/// One row: the sensor sample and the command applied over the interval ending at it (`None`
/// before the first command).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    /// Sensor sample k.
    pub sensor: SensorSample,
    /// Command applied over [t_{k−1}, t_k].
    pub command: Option<CommandSample>,
}

/// A bad log: file, line, column and reason.
#[derive(Debug)]
pub struct LogError(pub String);

impl std::fmt::Display for LogError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for LogError {}

/// Writes a log row by row.
pub struct LogWriter<W: Write> {
    out: W,
    line: String,
}

impl LogWriter<std::io::BufWriter<std::fs::File>> {
    /// Create `path` and write the header.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        Self::new(std::io::BufWriter::new(std::fs::File::create(path)?))
    }
}

impl<W: Write> LogWriter<W> {
    /// Write the header to `out`.
    pub fn new(mut out: W) -> std::io::Result<Self> {
        writeln!(out, "{MAGIC}")?;
        writeln!(out, "{},{}", SENSOR.join(","), COMMAND.join(","))?;
        Ok(Self {
            out,
            line: String::with_capacity(512),
        })
    }

    /// Append one row; `tick_s` is the vehicle's sample period. The motor commands written are
    /// the command's throttles (the thesis map).
    pub fn row(&mut self, r: &Row, tick_s: f64) -> std::io::Result<()> {
        let raw = r.command.map(|c| c.throttle.map(f64::from));
        self.row_with_commands(r, raw.as_ref(), tick_s)
    }

    /// Append one row with the motor commands `raw` in the vehicle's own units (a polynomial
    /// map's command, which the command sample carries only as a speed).
    pub fn row_with_commands(
        &mut self,
        r: &Row,
        raw: Option<&[f64; 4]>,
        tick_s: f64,
    ) -> std::io::Result<()> {
        use std::fmt::Write as _;
        let s = &r.sensor;
        self.line.clear();
        let _ = write!(self.line, "{}", s.tick as f64 * tick_s);
        for v in s
            .gyro_radps
            .iter()
            .chain(&s.accel_mps2)
            .chain(&s.euler_rad)
            .chain(&s.pos_ned_m)
            .chain(&s.vel_ned_mps)
        {
            let _ = write!(self.line, ",{v}");
        }
        match (&r.command, raw) {
            (Some(c), Some(raw)) => {
                let mode = c.flight_mode().map_or("?", FlightMode::name);
                let _ = write!(self.line, ",{},{mode},{}", c.tick, c.motor_stop);
                for u in raw {
                    let _ = write!(self.line, ",{u}");
                }
            }
            _ => self.line.push_str(",,,,,,,"),
        }
        writeln!(self.out, "{}", self.line)
    }

    /// Flush what is buffered.
    pub fn finish(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}

/// Where each known column sits in a row.
struct Columns {
    sensor: [Option<usize>; 16],
    command: [Option<usize>; 7],
}

impl Columns {
    fn from_header(header: &str, file: &str, line: usize) -> Result<Self, LogError> {
        let names: Vec<&str> = header.split(',').map(str::trim).collect();
        let find = |n: &str| names.iter().position(|h| *h == n);
        let cols = Self {
            sensor: SENSOR.map(find),
            command: COMMAND.map(find),
        };
        if let Some(missing) = REQUIRED.iter().find(|n| find(n).is_none()) {
            return Err(LogError(format!(
                "{file}:{line}: the header has no column '{missing}' (docs/LOG.md lists the columns)"
            )));
        }
        Ok(cols)
    }
}

/// The vehicle a log is read for: its rate and its command map.
#[derive(Debug, Clone, Copy)]
pub struct LogVehicle {
    /// The vehicle's parameters (the command map and k_t turn commands into speeds).
    pub model: VehicleParams,
    /// Sample rate, Hz.
    pub rate_hz: f64,
}

impl LogVehicle {
    /// The thesis vehicle at 1 kHz.
    pub fn thesis() -> Self {
        Self {
            model: VehicleParams::default(),
            rate_hz: 1.0 / shared_types::TICK_S,
        }
    }
}

/// Read a whole log for vehicle `v`: every row's time must fall on a tick of its rate
/// (`t_s · rate_hz` within 1 % of an integer), ticks must rise, commands must be within its map.
pub fn read(path: &Path, v: &LogVehicle) -> Result<Vec<Row>, LogError> {
    let file = path.display().to_string();
    let f = std::fs::File::open(path).map_err(|e| LogError(format!("{file}: {e}")))?;
    read_from(std::io::BufReader::new(f), &file, v)
}

/// [`read`] from any reader; `file` names it in errors.
pub fn read_from(r: impl BufRead, file: &str, v: &LogVehicle) -> Result<Vec<Row>, LogError> {
    let mut cols = None;
    let mut rows: Vec<Row> = Vec::new();
    for (i, line) in r.lines().enumerate() {
        let n = i + 1;
        let line = line.map_err(|e| LogError(format!("{file}:{n}: {e}")))?;
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let Some(c) = &cols else {
            cols = Some(Columns::from_header(line, file, n)?);
            continue;
        };
        let row =
            parse_row(line, c, v, rows.last()).map_err(|e| LogError(format!("{file}:{n}: {e}")))?;
        rows.push(row);
    }
    if cols.is_none() {
        return Err(LogError(format!("{file}: no header line")));
    }
    if rows.is_empty() {
        return Err(LogError(format!("{file}: no rows after the header")));
    }
    Ok(rows)
}

fn parse_row(line: &str, c: &Columns, veh: &LogVehicle, prev: Option<&Row>) -> Result<Row, String> {
    let rate_hz = veh.rate_hz;
    let cells: Vec<&str> = line.split(',').map(str::trim).collect();
    let cell = |at: Option<usize>| {
        at.and_then(|i| cells.get(i).copied())
            .filter(|v| !v.is_empty())
    };
    let num = |k: usize| -> Result<f64, String> {
        match cell(c.sensor[k]) {
            None => Ok(0.0),
            Some(v) => v
                .parse::<f64>()
                .map_err(|e| format!("column '{}': '{v}': {e}", SENSOR[k])),
        }
    };
    let t = num(0)?;
    let exact = t * rate_hz;
    let tick = exact.round();
    if !(tick >= 0.0 && (exact - tick).abs() <= 0.01) {
        return Err(format!(
            "t_s {t} is not on a tick of the vehicle's {rate_hz} Hz (resample the log to its rate)"
        ));
    }
    let tick = tick as u64;
    if let Some(p) = prev
        && tick <= p.sensor.tick
    {
        return Err(format!("t_s {t} does not come after the row before"));
    }
    let mut s = SensorSample {
        tick,
        layout_version: LAYOUT_VERSION,
        cmd_tick: NO_TICK,
        ..SensorSample::zeroed()
    };
    let mut v = [0.0; 15];
    for (k, x) in v.iter_mut().enumerate() {
        *x = num(k + 1)?;
    }
    s.gyro_radps.copy_from_slice(&v[0..3]);
    s.accel_mps2.copy_from_slice(&v[3..6]);
    s.euler_rad.copy_from_slice(&v[6..9]);
    s.pos_ned_m.copy_from_slice(&v[9..12]);
    s.vel_ned_mps.copy_from_slice(&v[12..15]);
    let command = parse_command(&cells, c, tick, &veh.model)?;
    if let Some(cmd) = &command {
        s.cmd_tick = cmd.tick;
    }
    Ok(Row { sensor: s, command })
}

/// The row's command, `None` when its motor commands are empty.
fn parse_command(
    cells: &[&str],
    c: &Columns,
    tick: u64,
    model: &VehicleParams,
) -> Result<Option<CommandSample>, String> {
    let cell = |k: usize| {
        c.command[k]
            .and_then(|i| cells.get(i).copied())
            .filter(|v| !v.is_empty())
    };
    let motors: Vec<Option<&str>> = (3..7).map(cell).collect();
    if motors.iter().all(Option::is_none) {
        return Ok(None);
    }
    let mut cmd = CommandSample::applied_before(tick);
    let mut all_zero = true;
    for (m, v) in motors.iter().enumerate() {
        let name = COMMAND[3 + m];
        let v = v.ok_or_else(|| format!("column '{name}' is empty while others are not"))?;
        let x: f64 = v
            .parse()
            .map_err(|e| format!("column '{name}': '{v}': {e}"))?;
        all_zero &= x == 0.0;
        model
            .set_command(&mut cmd, m, x)
            .map_err(|e| format!("column '{name}': {e}"))?;
    }
    if let Some(v) = cell(0) {
        cmd.tick = v
            .parse()
            .map_err(|e| format!("column 'cmd_tick': '{v}': {e}"))?;
    }
    if let Some(v) = cell(1) {
        cmd.mode =
            mode_by_name(v).ok_or_else(|| format!("column 'mode': unknown mode '{v}'"))? as u8;
    } else if all_zero {
        cmd.mode = FlightMode::Disarmed as u8;
    }
    if let Some(v) = cell(2) {
        cmd.motor_stop = v
            .parse::<u8>()
            .ok()
            .filter(|b| *b <= 0b1111)
            .ok_or_else(|| format!("column 'motor_stop': '{v}' is not a motor bit set 0–15"))?;
    }
    Ok(Some(cmd))
}

fn mode_by_name(name: &str) -> Option<FlightMode> {
    (0..=u8::MAX)
        .map_while(FlightMode::from_u8)
        .find(|m| m.name() == name)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows() -> Vec<Row> {
        let mut s = SensorSample {
            tick: 7,
            layout_version: LAYOUT_VERSION,
            cmd_tick: 6,
            gyro_radps: [0.1, -0.2, 1.0 / 3.0],
            accel_mps2: [0.0, 0.01, -9.80665],
            euler_rad: [0.01, 0.02, 3.0],
            pos_ned_m: [1.0, 2.0, -1.5],
            vel_ned_mps: [0.1, 0.2, 0.3],
            ..SensorSample::zeroed()
        };
        let first = Row {
            sensor: SensorSample {
                cmd_tick: NO_TICK,
                ..s
            },
            command: None,
        };
        s.tick = 8;
        s.cmd_tick = 7;
        let c = CommandSample {
            tick: 7,
            layout_version: LAYOUT_VERSION,
            health_tick: NO_TICK,
            mode: FlightMode::Hold as u8,
            motor_stop: 0b0100,
            throttle: [42, 43, 0, 100],
            ..CommandSample::zeroed()
        };
        vec![
            first,
            Row {
                sensor: s,
                command: Some(c),
            },
        ]
    }

    #[test]
    fn a_written_log_reads_back_exactly() {
        let mut buf = Vec::new();
        let mut w = LogWriter::new(&mut buf).unwrap();
        for r in rows() {
            w.row(&r, 1e-3).unwrap();
        }
        w.finish().unwrap();
        drop(w);
        let back = read_from(buf.as_slice(), "mem", &LogVehicle::thesis()).unwrap();
        assert_eq!(back, rows());
    }

    #[test]
    fn bad_logs_name_the_line_column_and_reason() {
        let header =
            "t_s,gyro_p_radps,gyro_q_radps,gyro_r_radps,acc_z_mps2,cmd_1,cmd_2,cmd_3,cmd_4\n";
        let cases = [
            ("t_s,gyro_p_radps\n0,0\n", "no column 'gyro_q_radps'"),
            ("0.0005,0,0,0,-9.8,1,1,1,1\n", "not on a tick"),
            ("0.001,0,x,0,-9.8,1,1,1,1\n", "column 'gyro_q_radps': 'x'"),
            (
                "0.001,0,0,0,-9.8,1,1,101,1\n",
                "'cmd_3': 101 is not an integer throttle",
            ),
            ("0.001,0,0,0,-9.8,1,,1,1\n", "'cmd_2' is empty"),
            (
                "0.002,0,0,0,-9.8,1,1,1,1\n0.001,0,0,0,-9.8,1,1,1,1\n",
                "does not come after",
            ),
        ];
        for (body, want) in cases {
            let text = if body.starts_with("t_s") {
                body.to_string()
            } else {
                format!("{header}{body}")
            };
            let e = read_from(text.as_bytes(), "f.csv", &LogVehicle::thesis())
                .unwrap_err()
                .0;
            assert!(
                e.starts_with("f.csv:") && e.contains(want),
                "{e} (want {want})"
            );
        }
    }

    #[test]
    fn optional_columns_default_and_all_zero_commands_disarm() {
        let text = "cmd_4,cmd_3,cmd_2,cmd_1,acc_z_mps2,gyro_r_radps,gyro_q_radps,gyro_p_radps,t_s,extra\n0,0,0,0,-9.8,0.3,0.2,0.1,0.002,x\n";
        let r = read_from(text.as_bytes(), "f.csv", &LogVehicle::thesis()).unwrap();
        let (s, c) = (r[0].sensor, r[0].command.unwrap());
        assert_eq!(
            (s.tick, s.gyro_radps, s.accel_mps2),
            (2, [0.1, 0.2, 0.3], [0.0, 0.0, -9.8])
        );
        assert_eq!((c.tick, c.mode), (1, FlightMode::Disarmed as u8));
        assert!(c.validate().is_ok() && s.validate().is_ok());
    }
}
