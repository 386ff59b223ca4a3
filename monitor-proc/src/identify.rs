//! Identification from healthy flights: what the literature cannot know for one airframe, fitted
//! on flight logs (docs/LOG.md) of that airframe flying healthy, and written as a vehicle file.
//!
//! - **Per-motor thrust trim**: in steady hover the four rotors of an X quadrotor with its
//!   centre of mass at the centre carry a quarter of `m·a_z` each (the roll, pitch and yaw
//!   torques balance); the trim of rotor i is that quarter over the mean thrust its commands
//!   give by the map. It takes in the airframe's own spread — rotors, motors, its centre of mass
//!   as it flew those flights — and the map's common error against the mass.
//! - **Motor lag and inertia scale**: the roll and pitch accelerations the gyro shows against
//!   the torques the commands give through a first-order lag τ, for τ on a grid; the τ whose
//!   least-squares fit leaves the smallest residual, and that fit's inertia scale per axis.
//!
//! Never run it on a faulty flight: a damaged rotor would be learned as that airframe's trim.
//! The vehicle file records the flights it was fitted on.

use crate::flightlog::{self, LogVehicle, Row};
use anyhow::{Result, ensure};
use shared_types::vehicle::VehicleFile;
use shared_types::{GRAVITY_MPS2, MOTORS, VehicleParams};
use std::path::Path;

/// Samples count as steady hover above this height, m.
const HOVER_ALT_M: f64 = 0.3;
/// ... with body rates below this, rad/s.
const STEADY_RATE_RADPS: f64 = 0.5;
/// Motor time constants tried, s.
const LAG_GRID_S: [f64; 10] = [0.005, 0.01, 0.015, 0.02, 0.03, 0.04, 0.05, 0.06, 0.08, 0.1];

/// What one healthy flight says.
#[derive(Debug, Clone, Copy)]
struct Hover {
    /// Mean thrust by the map per motor, N.
    thrust: [f64; 4],
    /// Mean specific force magnitude along body z, m/s².
    accel: f64,
    samples: usize,
}

fn thrust_of(model: &VehicleParams, r: &Row, m: usize) -> Option<f64> {
    let c = r.command?;
    let rpm = model.commanded_rpm(&c, m);
    Some(model.kt_n_per_rpm2 * rpm * rpm)
}

fn hover(rows: &[Row], model: &VehicleParams) -> Option<Hover> {
    let mut sum = [0.0; 4];
    let (mut acc, mut n) = (0.0, 0usize);
    for r in rows {
        let s = &r.sensor;
        let steady = -s.pos_ned_m[2] > HOVER_ALT_M
            && s.gyro_radps.iter().all(|w| w.abs() < STEADY_RATE_RADPS);
        let armed = r
            .command
            .is_some_and(|c| c.flight_mode().is_some_and(|m| m.is_armed()));
        if !(armed && steady) {
            continue;
        }
        for (m, x) in sum.iter_mut().enumerate() {
            *x += thrust_of(model, r, m)?;
        }
        acc += -s.accel_mps2[2];
        n += 1;
    }
    (n > 100).then(|| Hover {
        thrust: sum.map(|x| x / n as f64),
        accel: acc / n as f64,
        samples: n,
    })
}

/// The lag fit: for motor time constant `tau`, the roll and pitch angular accelerations against
/// the lagged torques; returns the residual sum of squares and the inertia scale per axis.
fn lag_fit(flights: &[Vec<Row>], model: &VehicleParams, rate_hz: f64, tau: f64) -> (f64, [f64; 2]) {
    let h = 1.0 / rate_hz;
    let a = model.effectiveness();
    let decay = (-h / tau).exp();
    // Σ x·y and Σ x² per axis, where y = I·ω̇ and x = the modelled torque.
    let (mut sxy, mut sxx, mut syy) = ([0.0; 2], [0.0; 2], [0.0; 2]);
    for rows in flights {
        let mut lagged = [0.0f64; 4];
        for w in rows.windows(3) {
            let (r0, r1, r2) = (&w[0], &w[1], &w[2]);
            if r2.sensor.tick != r0.sensor.tick + 2 || -r1.sensor.pos_ned_m[2] < HOVER_ALT_M {
                continue;
            }
            for (m, l) in lagged.iter_mut().enumerate() {
                let t = thrust_of(model, r1, m).unwrap_or(0.0) * model.thrust_trim[m];
                *l = t + (*l - t) * decay;
            }
            let omega_sq: [f64; 4] = lagged.map(|t| t / model.kt_n_per_rpm2);
            for axis in 0..2 {
                let torque: f64 = (0..MOTORS).map(|m| a[axis + 1][m] * omega_sq[m]).sum();
                let wdot = (r2.sensor.gyro_radps[axis] - r0.sensor.gyro_radps[axis]) / (2.0 * h);
                let y = model.inertia_kgm2[axis] * wdot;
                // The torques as the trimmed map gives them: the trims balance them in steady
                // hover (the centre of mass the flights flew with), so what remains is dynamics.
                sxy[axis] += torque * y;
                sxx[axis] += torque * torque;
                syy[axis] += y * y;
            }
        }
    }
    let mut rss = 0.0;
    let mut scale = [1.0; 2];
    for axis in 0..2 {
        if sxx[axis] > 0.0 && sxy[axis] > 0.0 {
            let k = sxy[axis] / sxx[axis];
            rss += syy[axis] - k * sxy[axis];
            scale[axis] = 1.0 / k;
        }
    }
    (rss, scale)
}

/// Fit `base` on the healthy flights `logs`; returns the identified vehicle file and one line
/// per finding.
pub fn identify(
    base: &VehicleFile,
    logs: &[&Path],
    name: &str,
) -> Result<(VehicleFile, Vec<String>)> {
    ensure!(
        !logs.is_empty(),
        "identify needs at least one healthy flight log"
    );
    let model = VehicleParams {
        thrust_trim: [1.0; 4],
        ..base.params()
    };
    let mut notes = Vec::new();
    let (flights, hovers) = read_flights(logs, &model, base.rate_hz, &mut notes)?;
    let mut v = base.clone();
    v.name = name.to_string();
    v.thrust_trim = fit_trims(base.mass_kg, &hovers);
    notes.push(format!(
        "thrust trim {:.3} {:.3} {:.3} {:.3}; hover thrust {:.4} N per motor at {} kg",
        v.thrust_trim[0],
        v.thrust_trim[1],
        v.thrust_trim[2],
        v.thrust_trim[3],
        base.mass_kg * GRAVITY_MPS2 / 4.0,
        base.mass_kg
    ));
    let trimmed = VehicleParams {
        thrust_trim: v.thrust_trim,
        ..model
    };
    fit_lag(&mut v, &flights, &trimmed, &mut notes);
    v.identified.from = logs.iter().map(|p| p.display().to_string()).collect();
    v.identified.by = format!("monitor-proc identify {}", env!("CARGO_PKG_VERSION"));
    v.validate(name)?;
    Ok((v, notes))
}

/// Read every log and its steady hover; a log without enough hover is an error.
fn read_flights(
    logs: &[&Path],
    model: &VehicleParams,
    rate_hz: f64,
    notes: &mut Vec<String>,
) -> Result<(Vec<Vec<Row>>, Vec<Hover>)> {
    let lv = LogVehicle {
        model: *model,
        rate_hz,
    };
    let mut flights = Vec::new();
    let mut hovers = Vec::new();
    for log in logs {
        let rows = flightlog::read(log, &lv)?;
        let h = hover(&rows, model).ok_or_else(|| {
            anyhow::anyhow!(
                "{}: fewer than 100 samples of steady hover above {HOVER_ALT_M} m",
                log.display()
            )
        })?;
        notes.push(format!(
            "{}: {} hover samples, thrust by the map {:.4} {:.4} {:.4} {:.4} N, a_z {:.3} m/s²",
            log.display(),
            h.samples,
            h.thrust[0],
            h.thrust[1],
            h.thrust[2],
            h.thrust[3],
            h.accel
        ));
        hovers.push(h);
        flights.push(rows);
    }
    Ok((flights, hovers))
}

/// Each rotor's quarter of `m·a_z` over its mean thrust by the map, averaged over the flights.
fn fit_trims(mass_kg: f64, hovers: &[Hover]) -> [f64; 4] {
    let n = hovers.len() as f64;
    core::array::from_fn(|m| {
        hovers
            .iter()
            .map(|h| mass_kg * h.accel / 4.0 / h.thrust[m])
            .sum::<f64>()
            / n
    })
}

/// The motor lag with the smallest residual on the grid, and the inertia scale when roll and
/// pitch agree on it.
fn fit_lag(
    v: &mut VehicleFile,
    flights: &[Vec<Row>],
    model: &VehicleParams,
    notes: &mut Vec<String>,
) {
    let best = LAG_GRID_S
        .iter()
        .map(|&tau| {
            let (rss, scale) = lag_fit(flights, model, v.rate_hz, tau);
            (tau, rss, scale)
        })
        .filter(|f| f.1.is_finite())
        .min_by(|a, b| a.1.total_cmp(&b.1));
    let Some((tau, _, scale)) = best else {
        notes.push("motor lag: no fit (kept the base file's)".into());
        return;
    };
    v.motor_tau_s = tau;
    notes.push(format!(
        "motor lag {tau} s (grid {LAG_GRID_S:?} s); inertia scale roll {:.2}, pitch {:.2}",
        scale[0], scale[1]
    ));
    if (scale[0] / scale[1] - 1.0).abs() < 0.3 && scale.iter().all(|s| (0.3..3.0).contains(s)) {
        let s = 0.5 * (scale[0] + scale[1]);
        for i in &mut v.inertia_kgm2 {
            *i *= s;
        }
        notes.push(format!("inertia scaled by {s:.2}"));
    } else {
        notes.push("inertia kept: the axes disagree by more than 30 % or leave 0.3–3".into());
    }
}
