//! Open-loop validation (docs/ARCHITECTURE.md §5): the plant alone, fed actual motor speeds, writing the
//! true state — so the model can be compared with logged flights or another simulator.
//!
//! Input rows `t_s,rpm1,rpm2,rpm3,rpm4` (times increasing, first at or after 0); between rows the
//! speeds are held (zero-order hold) and the body is integrated in 1 ms steps. The vehicle starts
//! in free flight at the origin, level and still, with the ground removed, so that an input log
//! starting from a hover or a drop is not disturbed by the contact model. One output row per input row, at its time.

use crate::Plant;
use crate::dynamics::BodyState;
use shared_types::{Scenario, TICK_S};

/// The scenario of an open-loop run without `--scenario`: the default vehicle in still air.
/// (Only its vehicle and wind are used; its duration and mission do not limit the input.)
pub fn default_scenario() -> Scenario {
    Scenario::from_toml_str("name = \"open-loop\"\nduration_s = 60.0\n", "<open-loop>")
        .expect("the built-in open-loop scenario is valid")
}

/// One input row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RpmRow {
    /// Time, s.
    pub t_s: f64,
    /// Actual motor speeds, RPM.
    pub rpm: [f64; 4],
}

/// Header of the output CSV.
pub const STATE_HEADER: &str =
    "t_s,x_m,y_m,z_m,vx_mps,vy_mps,vz_mps,qw,qx,qy,qz,p_radps,q_radps,r_radps";

/// Parse the input CSV; errors name the line and the reason.
pub fn parse_rpm_csv(text: &str, file: &str) -> Result<Vec<RpmRow>, String> {
    let mut rows = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        if n == 0 && line.starts_with('t') {
            if line.replace(' ', "") != "t_s,rpm1,rpm2,rpm3,rpm4" {
                return Err(format!(
                    "{file}:1: header must be t_s,rpm1,rpm2,rpm3,rpm4, got '{line}'"
                ));
            }
            continue;
        }
        let vals: Vec<&str> = line.split(',').map(str::trim).collect();
        if vals.len() != 5 {
            return Err(format!(
                "{file}:{}: expected 5 columns, found {}",
                n + 1,
                vals.len()
            ));
        }
        let mut v = [0.0; 5];
        for (i, s) in vals.iter().enumerate() {
            v[i] = s
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    format!(
                        "{file}:{}: column {} '{s}' is not a finite number",
                        n + 1,
                        i + 1
                    )
                })?;
        }
        if v[1..].iter().any(|r| *r < 0.0) {
            return Err(format!(
                "{file}:{}: motor speeds must not be negative",
                n + 1
            ));
        }
        if v[0] < 0.0 || rows.last().is_some_and(|r: &RpmRow| v[0] <= r.t_s) {
            return Err(format!(
                "{file}:{}: t_s {} must be >= 0 and increasing",
                n + 1,
                v[0]
            ));
        }
        rows.push(RpmRow {
            t_s: v[0],
            rpm: [v[1], v[2], v[3], v[4]],
        });
    }
    if rows.is_empty() {
        return Err(format!("{file}: no data rows"));
    }
    Ok(rows)
}

/// Run the plant through `rows`; returns one state row per input row.
pub fn run(scenario: &Scenario, rows: &[RpmRow]) -> Vec<(f64, BodyState)> {
    let mut plant = Plant::new(scenario);
    plant.disable_ground();
    plant.set_state(BodyState::at_rest(), rows[0].rpm);
    let mut out = Vec::with_capacity(rows.len());
    let mut current = rows[0].rpm;
    for row in rows {
        while plant.time_s() + TICK_S / 2.0 < row.t_s {
            plant.step_with_rpm(current);
        }
        current = row.rpm;
        out.push((plant.time_s(), *plant.state()));
    }
    out
}

/// Format one output row.
pub fn format_row(t: f64, s: &BodyState) -> String {
    format!(
        "{t:.6},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.12},{:.12},{:.12},{:.12},{:.9},{:.9},{:.9}",
        s.pos.x,
        s.pos.y,
        s.pos.z,
        s.vel.x,
        s.vel.y,
        s.vel.z,
        s.quat[0],
        s.quat[1],
        s.quat[2],
        s.quat[3],
        s.omega.x,
        s.omega.y,
        s.omega.z
    )
}
