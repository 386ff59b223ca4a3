//! Vehicle parameters: thesis Table 2.1 (platform), Table 2.2 (motors), Table 3.1 (throttle map),
//! plus the few values the thesis leaves open (motor time constant, drag area), chosen as
//! docs/ARCHITECTURE.md §2 says.

use crate::GRAVITY_MPS2;

/// Physical parameters of the X quadrotor. One instance is the truth (the plant's); the
/// controller and the FDI each build their own *model* from it with the scenario's model errors
/// applied ([`VehicleParams::autopilot_model`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleParams {
    /// Total mass, kg (Table 2.1).
    pub mass_kg: f64,
    /// Principal moments of inertia `[Ixx, Iyy, Izz]`, kg·m² (Table 2.1; the tensor is diagonal, eq. 2.9).
    pub inertia_kgm2: [f64; 3],
    /// Moment arm of each rotor about roll and pitch, m (Table 2.2 `l`, used as printed in eq. 2.22).
    pub arm_m: f64,
    /// Thrust coefficient `k_t`, N/RPM² (Table 2.2).
    pub kt_n_per_rpm2: f64,
    /// Reaction-torque coefficient `d`, N·m/RPM² (Table 2.2).
    pub kd_nm_per_rpm2: f64,
    /// Throttle map `throttle = a1·RPM + a0` (eq. 3.9, Table 3.1).
    pub throttle_a0: f64,
    /// See [`VehicleParams::throttle_a0`].
    pub throttle_a1: f64,
    /// Motor first-order time constant τ_m, s (eq. 2.21; not in the thesis, docs/ARCHITECTURE.md §2 assumes 0.02 s).
    pub motor_tau_s: f64,
    /// Drag reference area times drag coefficient `A·C_D`, m² (eq. 2.32; not in the thesis:
    /// 0.05 m² is a 0.25 m × 0.2 m frame with C_D ≈ 1).
    pub drag_area_m2: f64,
    /// Air density ρ, kg/m³ (ISA sea level).
    pub air_density_kgpm3: f64,
    /// How a motor command becomes a speed (the thesis's throttle map by default).
    pub command_map: CommandMap,
    /// Per-motor thrust trim: each healthy rotor's delivered thrust over what the command map
    /// gives (identified from healthy flights; 1 for the simulated vehicle).
    pub thrust_trim: [f64; 4],
}

/// How the command a motor gets becomes its speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CommandMap {
    /// The thesis chain: integer throttle 0–100 → RPM by eq. 3.9 (`throttle_a0`, `throttle_a1`),
    /// thrust `k_t ω²`. The command sample's `throttle` is the command.
    Throttle,
    /// Thrust in newtons as a polynomial in the command `u ∈ [0, max]`
    /// (`c0 + c1·u + c2·u²`, e.g. a Crazyflie's 16-bit PWM). The speed is the one that gives
    /// that thrust through `k_t` (an equivalent RPM), and the command sample carries it in
    /// `rpm_cmd` (its `throttle` is unused).
    Polynomial {
        /// Coefficients `[c0, c1, c2]`, N, N per unit, N per unit².
        thrust_n: [f64; 3],
        /// Largest command.
        max: f64,
    },
}

impl CommandMap {
    /// Thrust of command `u` for a polynomial map (clamped to `[0, max]`, never negative);
    /// `None` for the throttle map.
    pub fn polynomial_thrust_n(&self, u: f64) -> Option<f64> {
        match *self {
            Self::Throttle => None,
            Self::Polynomial {
                thrust_n: [c0, c1, c2],
                max,
            } => {
                let u = u.clamp(0.0, max);
                Some((c0 + c1 * u + c2 * u * u).max(0.0))
            }
        }
    }
}

/// The largest R/(4z) the ground-effect law is used at (gain 4/3): below it the rotor wake is
/// blocked by the ground and the law, which diverges at z = R/4, no longer holds.
pub const GROUND_RATIO_MAX: f64 = 0.5;

/// Thrust gain of the ground effect for rotors of radius `rotor_radius_m` at `altitude_m`
/// (Cheeseman & Bennett 1955, T/T∞ = 1/(1 − (R/4z)²), bounded at R/4z = [`GROUND_RATIO_MAX`]):
/// 16/15 at half a rotor diameter, 256/255 at two.
pub fn ground_effect_gain(rotor_radius_m: f64, altitude_m: f64) -> f64 {
    let ratio = if altitude_m > 0.0 {
        (rotor_radius_m / (4.0 * altitude_m)).min(GROUND_RATIO_MAX)
    } else {
        GROUND_RATIO_MAX
    };
    if ratio.is_finite() && ratio >= 0.0 {
        1.0 / (1.0 - ratio * ratio)
    } else {
        1.0
    }
}

impl Default for VehicleParams {
    fn default() -> Self {
        Self {
            mass_kg: 2.3,
            inertia_kgm2: [0.0088, 0.0125, 0.0122],
            arm_m: 0.1475,
            kt_n_per_rpm2: 5.289e-8,
            kd_nm_per_rpm2: 9.413e-11,
            throttle_a0: -5.5,
            throttle_a1: 0.004571,
            motor_tau_s: 0.02,
            drag_area_m2: 0.05,
            air_density_kgpm3: 1.225,
            command_map: CommandMap::Throttle,
            thrust_trim: [1.0; 4],
        }
    }
}

/// Lowest and highest integer throttle (eq. 3.9 is defined on 0–100).
pub const THROTTLE_MIN: u8 = 0;
/// See [`THROTTLE_MIN`].
pub const THROTTLE_MAX: u8 = 100;

impl VehicleParams {
    /// The parameters an autopilot believes: inertia scaled by `1 + inertia_error` and the
    /// rotor coefficients `k_t`, `d` by `1 + motor_model_error` (docs/ARCHITECTURE.md §4). Mass, geometry,
    /// time constant and throttle map are taken as known.
    pub fn autopilot_model(&self, inertia_error: f64, motor_model_error: f64) -> Self {
        let mut m = *self;
        for i in &mut m.inertia_kgm2 {
            *i *= 1.0 + inertia_error;
        }
        m.kt_n_per_rpm2 *= 1.0 + motor_model_error;
        m.kd_nm_per_rpm2 *= 1.0 + motor_model_error;
        m
    }

    /// Speed motor `m` is commanded by `c`, RPM: the throttle through eq. 3.9, or (a polynomial
    /// map) the equivalent speed the command sample carries.
    pub fn commanded_rpm(&self, c: &crate::CommandSample, m: usize) -> f64 {
        match self.command_map {
            CommandMap::Throttle => self.rpm_from_throttle(c.throttle[m]),
            CommandMap::Polynomial { .. } => c.rpm_cmd[m],
        }
    }

    /// Equivalent speed of command `u` on a polynomial map, RPM (`√(T(u)/k_t)`); `None` for the
    /// throttle map.
    pub fn rpm_from_command(&self, u: f64) -> Option<f64> {
        self.command_map
            .polynomial_thrust_n(u)
            .map(|t| (t / self.kt_n_per_rpm2).sqrt())
    }

    /// The largest command of the map, in its units (100 for the thesis throttle).
    pub fn command_max(&self) -> f64 {
        match self.command_map {
            CommandMap::Throttle => f64::from(THROTTLE_MAX),
            CommandMap::Polynomial { max, .. } => max,
        }
    }

    /// Put motor `m`'s command `x` (the map's units) into `cmd` as the FDI reads it: the integer
    /// throttle for the thesis map, the equivalent speed for a polynomial map. The error says
    /// why `x` is not a command of this map.
    pub fn set_command(
        &self,
        cmd: &mut crate::CommandSample,
        m: usize,
        x: f64,
    ) -> Result<(), String> {
        match self.command_map {
            CommandMap::Throttle => {
                if !(0.0..=f64::from(THROTTLE_MAX)).contains(&x) || x.fract() != 0.0 {
                    return Err(format!(
                        "{x} is not an integer throttle 0–100 (the vehicle's command map)"
                    ));
                }
                cmd.throttle[m] = x as u8;
            }
            CommandMap::Polynomial { max, .. } => {
                if !(0.0..=max).contains(&x) {
                    return Err(format!(
                        "{x} is outside the vehicle's command range 0–{max}"
                    ));
                }
                cmd.rpm_cmd[m] = self.rpm_from_command(x).unwrap_or(0.0);
            }
        }
        Ok(())
    }

    /// Motor speed commanded by an integer throttle: the inverse of eq. 3.9, RPM.
    pub fn rpm_from_throttle(&self, throttle: u8) -> f64 {
        (f64::from(throttle.min(THROTTLE_MAX)) - self.throttle_a0) / self.throttle_a1
    }

    /// Integer throttle for a desired motor speed: eq. 3.9 rounded up (ceil, thesis §3.4) and
    /// saturated to 0–100. A non-finite request gives the lowest throttle.
    pub fn throttle_from_rpm(&self, rpm: f64) -> u8 {
        let t = (self.throttle_a1 * rpm + self.throttle_a0).ceil();
        if t.is_nan() || t <= f64::from(THROTTLE_MIN) {
            THROTTLE_MIN
        } else if t >= f64::from(THROTTLE_MAX) {
            THROTTLE_MAX
        } else {
            t as u8
        }
    }

    /// Motor speed at which four healthy rotors carry the weight, RPM (≈ 10,325 with Table 2.1/2.2).
    pub fn hover_rpm(&self) -> f64 {
        (self.mass_kg * GRAVITY_MPS2 / (4.0 * self.kt_n_per_rpm2)).sqrt()
    }

    /// Effectiveness matrix `A` of eq. 2.22: `[T, τφ, τθ, τψ]ᵀ = A · [W_i ω_i²]`.
    pub fn effectiveness(&self) -> [[f64; 4]; 4] {
        let (k, l, d) = (self.kt_n_per_rpm2, self.arm_m, self.kd_nm_per_rpm2);
        [
            [k, k, k, k],
            [l * k, -l * k, -l * k, l * k],
            [l * k, l * k, -l * k, -l * k],
            [-d, d, -d, d],
        ]
    }

    /// Inverse of [`VehicleParams::effectiveness`] in closed form. For the X layout `A` is square
    /// and invertible, so the pseudo-inverse of eq. 3.8 is the inverse.
    pub fn effectiveness_inverse(&self) -> [[f64; 4]; 4] {
        let (k, l, d) = (self.kt_n_per_rpm2, self.arm_m, self.kd_nm_per_rpm2);
        let (a, b, c) = (1.0 / (4.0 * k), 1.0 / (4.0 * l * k), 1.0 / (4.0 * d));
        [[a, b, b, -c], [a, -b, b, c], [a, -b, -b, -c], [a, b, -b, c]]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hover_rpm_matches_the_thesis_parameters() {
        let rpm = VehicleParams::default().hover_rpm();
        assert!((rpm - 10_325.0).abs() < 10.0, "hover rpm {rpm}");
    }

    #[test]
    fn effectiveness_inverse_is_the_inverse() {
        let p = VehicleParams::default();
        let (a, ai) = (p.effectiveness(), p.effectiveness_inverse());
        for i in 0..4 {
            for j in 0..4 {
                let s: f64 = (0..4).map(|k| a[i][k] * ai[k][j]).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((s - want).abs() < 1e-9, "A·A⁻¹[{i}][{j}] = {s}");
            }
        }
    }

    #[test]
    fn throttle_map_rounds_up_and_saturates() {
        let p = VehicleParams::default();
        let hover = p.hover_rpm();
        let t = p.throttle_from_rpm(hover);
        assert_eq!(t, 42);
        assert!(p.rpm_from_throttle(t) >= hover);
        assert!(p.rpm_from_throttle(t - 1) < hover);
        assert_eq!(p.throttle_from_rpm(1e9), THROTTLE_MAX);
        assert_eq!(p.throttle_from_rpm(-5.0), THROTTLE_MIN);
        assert_eq!(p.throttle_from_rpm(f64::NAN), THROTTLE_MIN);
    }
}
