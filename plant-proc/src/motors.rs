//! Motors (thesis §2.2): throttle → RPM command, first-order lag (eq. 2.21), thrust and torque
//! with health W_i (eq. 2.22–2.24).

use nalgebra::Vector4;
use shared_types::VehicleParams;

/// The four motors' actual speeds.
#[derive(Debug, Clone, Copy)]
pub struct Motors {
    /// Actual speed per motor, RPM.
    pub rpm: [f64; 4],
    params: VehicleParams,
}

impl Motors {
    /// Stopped motors.
    pub fn new(params: VehicleParams) -> Self {
        Self {
            rpm: [0.0; 4],
            params,
        }
    }

    /// `[T, τφ, τθ, τψ]` of eq. 2.22 for speeds `rpm` and health `w`.
    pub fn wrench(params: &VehicleParams, rpm: &[f64; 4], w: &[f64; 4]) -> Vector4<f64> {
        let a = params.effectiveness();
        let v: [f64; 4] = core::array::from_fn(|i| w[i] * rpm[i] * rpm[i]);
        Vector4::from_fn(|r, _| (0..4).map(|c| a[r][c] * v[c]).sum())
    }

    /// Collective thrust of the current speeds, N.
    pub fn thrust_n(&self, w: &[f64; 4]) -> f64 {
        Self::wrench(&self.params, &self.rpm, w)[0]
    }

    /// Speed derivative of eq. 2.21: ω̇ = (ω_cmd − ω)/τ_m, RPM/s.
    pub fn rate(params: &VehicleParams, rpm: f64, rpm_cmd: f64) -> f64 {
        (rpm_cmd - rpm) / params.motor_tau_s
    }
}
