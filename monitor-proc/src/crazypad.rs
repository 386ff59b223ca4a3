//! CrazyPAD controller logs (Crazyflie 2.1, decoded to CSV, optionally gzip, or the raw uSD-card
//! logs as the dataset publishes them, [`crate::usdlog`]) → the project's flight-log layout
//! (docs/LOG.md), so that `replay` runs the FDI over them; a folder's logs are labelled from
//! their class folders' names ([`truth_of_class`], `truth.csv`).
//!
//! What the conversion does, and why (the dataset's README gives the source columns):
//! - **Motors**: each motor's command from the logged mixer inputs, as the firmware mixes them
//!   (`m1 = T − r/2 + p/2 + y`, `m2 = T − r/2 − p/2 − y`, `m3 = T + r/2 − p/2 + y`,
//!   `m4 = T + r/2 + p/2 − y`, clipped to 0–65535; all 0 while the thrust command is 0, the
//!   firmware's motors-off), renumbered to the project's order: 1 front-left ← M4,
//!   2 front-right ← M1, 3 rear-right ← M2, 4 rear-left ← M3 (the spins then match:
//!   1 and 3 clockwise).
//! - **Frames**: body FLU → FRD (`q = −gyro_y`, `r = −gyro_z`, `acc_z = −acc_body_z`), world
//!   (x, y, z up) → NED with north along x.
//! - **Not logged**, so derived: the attitude, integrated from the gyro (ZYX Euler rates) with
//!   the gyro bias of the motors-off samples before the first take-off removed, and held level
//!   while the motors are off; the velocity, from the position's differences low-passed over
//!   50 ms. The x/y accelerometer is not logged and left out (0).
//! - **Time**: each row goes to the nearest tick of the vehicle's rate; a second row on the same
//!   tick is dropped, a gap stays a gap (replay restarts the observers there). The log's median
//!   rate must be within 1 % of the vehicle's.

use crate::confusion::Label;
use crate::flightlog::{LogWriter, Row};
use anyhow::{Context, Result, bail, ensure};
use shared_types::samples::{LAYOUT_VERSION, NO_TICK};
use shared_types::{CommandSample, FlightMode, SensorSample, VehicleParams};
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

/// Source columns the conversion needs.
const NEEDED: [&str; 12] = [
    "t_s",
    "pos_x_m",
    "pos_y_m",
    "pos_z_m",
    "cmd_thrust",
    "cmd_roll",
    "cmd_pitch",
    "cmd_yaw",
    "gyro_x_radps",
    "gyro_y_radps",
    "gyro_z_radps",
    "acc_body_z_mps2",
];
/// Largest motor command.
pub const PWM_MAX: f64 = 65535.0;
/// Project motor i takes Crazyflie motor `FROM_CF[i]` (0-based).
const FROM_CF: [usize; 4] = [3, 0, 1, 2];
/// Time constant of the velocity low-pass, s.
const VELOCITY_TAU_S: f64 = 0.05;

/// One source row, in its own units and frames.
#[derive(Debug, Clone, Copy)]
struct Source {
    t: f64,
    pos: [f64; 3],
    mixer: [f64; 4],
    gyro: [f64; 3],
    acc_z: f64,
}

/// The Crazyflie firmware's mixer (QUAD_FORMATION_X), in Crazyflie motor order.
pub fn cf_motors(thrust: f64, roll: f64, pitch: f64, yaw: f64) -> [f64; 4] {
    if thrust <= 0.0 {
        return [0.0; 4];
    }
    let (r, p) = (roll / 2.0, pitch / 2.0);
    [
        thrust - r + p + yaw,
        thrust - r - p - yaw,
        thrust + r - p + yaw,
        thrust + r + p - yaw,
    ]
    .map(|m| m.clamp(0.0, PWM_MAX))
}

fn open(path: &Path) -> Result<Box<dyn BufRead>> {
    let f = std::fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
    let r: Box<dyn Read> = if path.extension().is_some_and(|e| e == "gz") {
        Box::new(flate2::read::GzDecoder::new(f))
    } else {
        Box::new(f)
    };
    Ok(Box::new(BufReader::new(r)))
}

/// The source rows of a log: a CSV (optionally gzip) with the [`NEEDED`] columns, or a raw uSD
/// log ([`crate::usdlog`]) converted to the same units.
fn read_source(path: &Path) -> Result<Vec<Source>> {
    if is_usd_log(path) {
        return read_usd(path);
    }
    let file = path.display().to_string();
    let mut lines = open(path)?.lines();
    let header = lines
        .next()
        .with_context(|| format!("{file}: empty"))?
        .with_context(|| format!("{file}: reading the header"))?;
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let mut at = [0usize; 12];
    for (i, n) in NEEDED.iter().enumerate() {
        at[i] = names
            .iter()
            .position(|h| h == n)
            .with_context(|| format!("{file}:1: no column '{n}' (a CrazyPAD ctrl log?)"))?;
    }
    let mut out = Vec::new();
    for (i, line) in lines.enumerate() {
        let n = i + 2;
        let line = line.with_context(|| format!("{file}:{n}: reading"))?;
        if line.trim().is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.split(',').collect();
        let mut v = [0.0; 12];
        for (k, x) in v.iter_mut().enumerate() {
            let cell = cells.get(at[k]).map_or("", |c| c.trim());
            *x = cell.parse().with_context(|| {
                format!(
                    "{file}:{n}: column '{}': '{cell}' is not a number",
                    NEEDED[k]
                )
            })?;
        }
        out.push(Source {
            t: v[0],
            pos: [v[1], v[2], v[3]],
            mixer: [v[4], v[5], v[6], v[7]],
            gyro: [v[8], v[9], v[10]],
            acc_z: v[11],
        });
    }
    ensure!(out.len() >= 10, "{file}: only {} rows", out.len());
    Ok(out)
}

/// The uSD variables of each [`Source`] field, in its order: position, mixer inputs, gyro
/// (`r_pitch` is minus the gyro's y: the firmware logs it so), body-z accelerometer (g).
const USD: [&str; 11] = [
    "stateEstimate.x",
    "stateEstimate.y",
    "stateEstimate.z",
    "controller.cmd_thrust",
    "controller.cmd_roll",
    "controller.cmd_pitch",
    "controller.cmd_yaw",
    "controller.r_roll",
    "controller.r_pitch",
    "controller.r_yaw",
    "controller.accelz",
];
/// Standard gravity the dataset's CSVs scale `controller.accelz` (g) by, m/s².
const G_CSV: f64 = 9.81;

/// True when the file is a raw uSD log.
fn is_usd_log(path: &Path) -> bool {
    let mut b = [0u8; 1];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut b))
        .is_ok_and(|()| b[0] == crate::usdlog::MAGIC)
}

/// The event of a decoded uSD log that carries the controller's variables, with each
/// [`USD`] variable's column.
fn controller_event(
    events: &[crate::usdlog::Event],
) -> Option<(&crate::usdlog::Event, [usize; 11])> {
    events.iter().find_map(|e| {
        let mut at = [0usize; 11];
        for (k, name) in USD.iter().enumerate() {
            at[k] = e.column(name)?;
        }
        Some((e, at))
    })
}

fn read_usd(path: &Path) -> Result<Vec<Source>> {
    let file = path.display().to_string();
    let data = std::fs::read(path).with_context(|| format!("reading {file}"))?;
    let log = crate::usdlog::decode(&data).with_context(|| file.clone())?;
    if !log.crc_ok {
        eprintln!("{file}: warning: the CRC does not match (records read anyway)");
    }
    let (e, at) = controller_event(&log.events)
        .with_context(|| format!("{file}: no event logs every controller variable {USD:?}"))?;
    let t0 = e.t_ms.first().copied().unwrap_or(0.0);
    let out: Vec<Source> = e
        .t_ms
        .iter()
        .zip(&e.values)
        .map(|(t, v)| Source {
            t: (t - t0) / 1000.0,
            pos: [v[at[0]], v[at[1]], v[at[2]]],
            mixer: [v[at[3]], v[at[4]], v[at[5]], v[at[6]]],
            gyro: [v[at[7]], -v[at[8]], v[at[9]]],
            acc_z: v[at[10]] * G_CSV,
        })
        .collect();
    ensure!(out.len() >= 10, "{file}: only {} rows", out.len());
    Ok(out)
}

/// Median sample rate of the source, Hz.
fn median_rate(src: &[Source]) -> f64 {
    let mut dt: Vec<f64> = src.windows(2).map(|w| w[1].t - w[0].t).collect();
    1.0 / shared_types::num::median(&mut dt).unwrap_or(f64::NAN)
}

/// Attitude from the gyro: ZYX Euler rates integrated over `h`.
fn integrate(euler: [f64; 3], pqr: [f64; 3], h: f64) -> [f64; 3] {
    let [phi, theta, psi] = euler;
    let [p, q, r] = pqr;
    let (s, c) = phi.sin_cos();
    let phi_dot = p + (q * s + r * c) * theta.tan();
    let theta_dot = q * c - r * s;
    let psi_dot = (q * s + r * c) / theta.cos();
    [
        phi + phi_dot * h,
        (theta + theta_dot * h).clamp(-1.5, 1.5),
        shared_types::wrap_pi(psi + psi_dot * h),
    ]
}

/// Convert one log for a vehicle sampled at `rate_hz`; returns the rows written.
pub fn convert(input: &Path, output: &Path, rate_hz: f64, model: &VehicleParams) -> Result<usize> {
    let src = read_source(input)?;
    let rate = median_rate(&src);
    if (rate / rate_hz - 1.0).abs() > 0.01 {
        bail!(
            "{}: the log runs at {rate:.2} Hz, the vehicle file says {rate_hz} Hz (more than 1 % apart)",
            input.display()
        );
    }
    let rows = to_rows(&src, rate_hz, model);
    if let Some(dir) = output.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let mut w =
        LogWriter::create(output).with_context(|| format!("creating {}", output.display()))?;
    for (r, raw) in &rows {
        w.row_with_commands(r, raw.as_ref(), 1.0 / rate_hz)
            .with_context(|| format!("writing {}", output.display()))?;
    }
    w.finish()
        .with_context(|| format!("writing {}", output.display()))?;
    Ok(rows.len())
}

/// The rows of the project's layout, each with the raw motor commands applied over the
/// interval ending at it (the previous source row's; none for the first).
fn to_rows(src: &[Source], rate_hz: f64, model: &VehicleParams) -> Vec<(Row, Option<[f64; 4]>)> {
    let h = 1.0 / rate_hz;
    let t0 = src[0].t;
    let first_on = src
        .iter()
        .position(|s| s.mixer[0] > 0.0)
        .unwrap_or(src.len());
    let bias = gyro_bias(&src[..first_on]);
    let mut euler = [0.0; 3];
    let mut vel = [0.0; 3];
    let mut prev: Option<(u64, [f64; 3])> = None;
    let mut out: Vec<(Row, Option<[f64; 4]>)> = Vec::with_capacity(src.len());
    let mut last_cmd: Option<[f64; 4]> = None;
    for s in src {
        let tick = ((s.t - t0) * rate_hz).round() as u64;
        if prev.is_some_and(|(p, _)| tick <= p) {
            continue;
        }
        let gyro = [
            s.gyro[0] - bias[0],
            -(s.gyro[1] - bias[1]),
            -(s.gyro[2] - bias[2]),
        ];
        let pos = [s.pos[0], -s.pos[1], -s.pos[2]];
        let [t, r, p, y] = s.mixer;
        let cf = cf_motors(t, r, p, y);
        let cmd: [f64; 4] = core::array::from_fn(|i| cf[FROM_CF[i]]);
        let on = cmd.iter().any(|&c| c > 0.0);
        if let Some((pt, ppos)) = prev {
            let dt = (tick - pt) as f64 * h;
            euler = if on {
                integrate(euler, gyro, dt)
            } else {
                [0.0, 0.0, euler[2]]
            };
            let a = (dt / VELOCITY_TAU_S).min(1.0);
            for k in 0..3 {
                vel[k] += a * ((pos[k] - ppos[k]) / dt - vel[k]);
            }
        }
        prev = Some((tick, pos));
        let applied = last_cmd.replace(cmd);
        let cmd_tick = out.last().map_or(NO_TICK, |(r, _)| r.sensor.tick);
        let command = applied.map(|c| command_sample(&c, cmd_tick, model));
        let sensor = SensorSample {
            tick,
            layout_version: LAYOUT_VERSION,
            cmd_tick: if command.is_some() { cmd_tick } else { NO_TICK },
            gyro_radps: gyro,
            accel_mps2: [0.0, 0.0, -s.acc_z],
            euler_rad: euler,
            pos_ned_m: pos,
            vel_ned_mps: vel,
            ..SensorSample::zeroed()
        };
        out.push((Row { sensor, command }, applied));
    }
    out
}

fn command_sample(raw: &[f64; 4], tick: u64, model: &VehicleParams) -> CommandSample {
    let armed = raw.iter().any(|&c| c > 0.0);
    CommandSample {
        tick,
        layout_version: LAYOUT_VERSION,
        health_tick: NO_TICK,
        mode: if armed {
            FlightMode::Mission
        } else {
            FlightMode::Disarmed
        } as u8,
        rpm_cmd: raw.map(|u| model.rpm_from_command(u).unwrap_or(0.0)),
        ..CommandSample::zeroed()
    }
}

/// Mean gyro of the motors-off samples before the first take-off (the rate sensor's bias).
fn gyro_bias(ground: &[Source]) -> [f64; 3] {
    if ground.is_empty() {
        return [0.0; 3];
    }
    let n = ground.len() as f64;
    core::array::from_fn(|k| ground.iter().map(|s| s.gyro[k]).sum::<f64>() / n)
}

/// What a CrazyPAD flight holds, from the name of its class folder (the dataset's naming), in
/// the project's motor numbers: `normal_flight` is healthy; `cut_…` (a propeller cut) and
/// `tape_on_propeller_…` are damage on the motors the name gives (`M1`…`M4`, either case);
/// `add_weight_…` and `weight_on_string_…` are a load near them. `None` for another name, or
/// one that names no motor where it must.
pub fn truth_of_class(class: &str) -> Option<Label> {
    if class.starts_with("normal_flight") {
        return Some(Label::Healthy);
    }
    let b = class.as_bytes();
    let mut motors: Vec<u8> = (1..b.len())
        .filter(|&i| matches!(b[i - 1], b'M' | b'm') && (b'1'..=b'4').contains(&b[i]))
        .filter(|&i| b.get(i + 1).is_none_or(|c| !c.is_ascii_digit()))
        .map(|i| project_motor(b[i] - b'0'))
        .collect();
    motors.sort_unstable();
    motors.dedup();
    if motors.is_empty() {
        return None;
    }
    if class.contains("weight") {
        Some(Label::Load(motors))
    } else if class.starts_with("cut") || class.starts_with("tape_on_propeller") {
        Some(Label::Damage(motors))
    } else {
        None
    }
}

/// The project's motor (1–4) of Crazyflie motor `cf` (1–4).
fn project_motor(cf: u8) -> u8 {
    FROM_CF
        .iter()
        .position(|&c| usize::from(cf - 1) == c)
        .map_or(0, |i| i as u8 + 1)
}

/// The labels of converted logs (`(source, converted)` pairs, as [`plan`] gives them) whose
/// source folder is a CrazyPAD class, each by its path below `out`.
pub fn labels(plan: &[(PathBuf, PathBuf)], out: &Path) -> Vec<(PathBuf, Label)> {
    plan.iter()
        .filter_map(|(from, to)| {
            let class = from.parent()?.file_name()?.to_str()?;
            let rel = to.strip_prefix(out).ok()?.to_path_buf();
            Some((rel, truth_of_class(class)?))
        })
        .collect()
}

/// Write `out/truth.csv` ([`crate::confusion`]) for the logs of a converted folder whose class
/// is known; returns its path and how many logs it labels (`None` for a single log, or when no
/// class is known).
pub fn write_labels(
    plan: &[(PathBuf, PathBuf)],
    input: &Path,
    out: &Path,
) -> Result<Option<(PathBuf, usize)>> {
    let labels = labels(plan, out);
    if !input.is_dir() || labels.is_empty() {
        return Ok(None);
    }
    let path = out.join(crate::confusion::TRUTH_FILE);
    std::fs::write(&path, crate::confusion::truth_csv(&labels))
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(Some((path, labels.len())))
}

/// True when the file is a raw uSD log whose header declares the controller's variables.
fn is_usd_ctrl_log(path: &Path) -> bool {
    is_usd_log(path)
        && std::fs::read(path)
            .ok()
            .and_then(|d| crate::usdlog::declared_events(&d).ok())
            .is_some_and(|events| controller_event(&events).is_some())
}

/// Where a log below the input goes below the output: the same path, a raw uSD log's
/// `E8_log00` named `ctrl_E8_log00.csv` as the dataset's CSVs are, and the raw dataset's
/// Cyrillic `мм` in class names spelled `mm` as in its CSV release.
fn converted_name(rel: &Path) -> PathBuf {
    let s = rel.to_string_lossy().replace("мм", "mm");
    let p = PathBuf::from(s);
    if p.extension().is_some_and(|e| e == "csv") {
        return p;
    }
    let name = p
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    p.with_file_name(format!("ctrl_{name}.csv"))
}

/// True when the file's header has every column the conversion needs (a folder of logs may
/// hold an index or notes beside them).
fn is_ctrl_log(path: &Path) -> bool {
    let Ok(mut r) = open(path) else {
        return false;
    };
    let mut header = String::new();
    if r.read_line(&mut header).is_err() {
        return false;
    }
    let names: Vec<&str> = header.trim().split(',').map(str::trim).collect();
    NEEDED.iter().all(|n| names.contains(n))
}

/// The CrazyPAD controller logs under `input` (one file, or every `*.csv` / `*.csv.gz` below a folder) and
/// where each converted log goes under `out` (the same relative path, `.csv`).
pub fn plan(input: &Path, out: &Path) -> Result<Vec<(PathBuf, PathBuf)>> {
    let strip = |p: &Path| -> PathBuf {
        let s = p.to_string_lossy();
        PathBuf::from(s.strip_suffix(".gz").unwrap_or(&s).to_string())
    };
    if input.is_file() {
        let name = converted_name(&strip(Path::new(input.file_name().unwrap_or_default())));
        let target = if out.extension().is_some_and(|e| e == "csv") {
            out.to_path_buf()
        } else {
            out.join(name)
        };
        return Ok(vec![(input.to_path_buf(), target)]);
    }
    let found: Vec<(PathBuf, PathBuf)> = crate::replay::files_under(input, |p| {
        let name = p.to_string_lossy();
        ((name.ends_with(".csv") || name.ends_with(".csv.gz")) && is_ctrl_log(p))
            || is_usd_ctrl_log(p)
    })?
    .into_iter()
    .map(|p| {
        let rel = p.strip_prefix(input).unwrap_or(&p).to_path_buf();
        let to = out.join(converted_name(&strip(&rel)));
        (p, to)
    })
    .collect();
    ensure!(
        !found.is_empty(),
        "{}: no CrazyPAD controller logs in it (.csv, .csv.gz or raw uSD logs)",
        input.display()
    );
    Ok(found)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mixer_is_the_firmwares_and_motors_off_is_all_zero() {
        let m = cf_motors(40_000.0, 2_000.0, -1_000.0, 300.0);
        assert_eq!(m, [38_800.0, 39_200.0, 41_800.0, 40_200.0]);
        assert_eq!(cf_motors(0.0, 5_000.0, 1.0, 1.0), [0.0; 4]);
        assert_eq!(cf_motors(65_000.0, 0.0, 0.0, 2_000.0)[0], PWM_MAX);
    }

    #[test]
    fn class_names_give_the_truth_in_the_projects_motors() {
        let t = |c: &str| truth_of_class(c).map(|l| l.text());
        assert_eq!(t("normal_flight").as_deref(), Some("healthy"));
        assert_eq!(
            t("cut_propeller_M3_2mm_2mm_43mm").as_deref(),
            Some("damage 4")
        );
        assert_eq!(t("cut_m3_2mm_2mm").as_deref(), Some("damage 4"));
        assert_eq!(
            t("cut_M2_3.5mm_3.5mm_40mm_M1_3.5mm_3.5mm_40mm").as_deref(),
            Some("damage 2+3")
        );
        assert_eq!(
            t("tape_on_propeller_M1_M3_M4").as_deref(),
            Some("damage 1+2+4")
        );
        assert_eq!(t("add_weight_W1_near_M4").as_deref(), Some("load 1"));
        assert_eq!(t("weight_on_string_W3_near_M3").as_deref(), Some("load 4"));
        assert_eq!(t("add_weight_W1_near_M3_M4").as_deref(), Some("load 1+4"));
        assert_eq!(t("cut_propeller"), None);
        assert_eq!(t("something_else_M2"), None);
    }

    #[test]
    fn a_level_yaw_rotation_integrates_to_heading_only() {
        let mut e = [0.0; 3];
        for _ in 0..100 {
            e = integrate(e, [0.0, 0.0, 0.5], 0.01);
        }
        assert!((e[2] - 0.5).abs() < 1e-12 && e[0].abs() < 1e-12 && e[1].abs() < 1e-12);
    }
}
