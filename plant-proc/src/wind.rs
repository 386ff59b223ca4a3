//! Wind and gust (thesis §2.3): V_wind = V_steady + V_gust (eq. 2.28), the gust a decaying pulse
//! from t_0 (eq. 2.29–2.31), turned into a drag force ½ρ|V_rel|²·A·C_D (eq. 2.32) along the
//! velocity of the air relative to the vehicle. The thesis writes the force from the wind speed
//! alone; using the relative speed is what physics asks (a vehicle flying at the wind's speed
//! feels no drag) and is the same for a hovering vehicle.

use nalgebra::Vector3;
use shared_types::VehicleParams;
use shared_types::scenario::Disturbance;

/// Steady wind plus one decaying gust.
#[derive(Debug, Clone, Copy)]
pub struct Wind {
    steady: Vector3<f64>,
    gust_amp: [f64; 2],
    gust_at_s: f64,
    gust_tau_s: f64,
}

impl Wind {
    /// From the scenario's `[disturbance]`.
    pub fn from_scenario(d: &Disturbance) -> Self {
        Self {
            steady: Vector3::from(d.wind_ned_mps),
            gust_amp: d.gust_ned_mps,
            gust_at_s: d.gust_at_s,
            gust_tau_s: d.gust_tau_s,
        }
    }

    /// Wind velocity at `t_s`, m/s (NED).
    pub fn velocity_ned(&self, t_s: f64) -> Vector3<f64> {
        let mut v = self.steady;
        if t_s >= self.gust_at_s && self.gust_tau_s > 0.0 {
            let e = (-(t_s - self.gust_at_s) / self.gust_tau_s).exp();
            v.x += self.gust_amp[0] * e;
            v.y += self.gust_amp[1] * e;
        }
        v
    }

    /// Drag force on a vehicle moving at `vel_ned`, N (NED), eq. 2.32.
    pub fn drag_force_ned(
        &self,
        p: &VehicleParams,
        vel_ned: &Vector3<f64>,
        t_s: f64,
    ) -> Vector3<f64> {
        drag(p, &(self.velocity_ned(t_s) - vel_ned))
    }
}

/// Drag force of air moving at `rel_ned` relative to the vehicle, N (NED), eq. 2.32.
pub fn drag(p: &VehicleParams, rel_ned: &Vector3<f64>) -> Vector3<f64> {
    0.5 * p.air_density_kgpm3 * p.drag_area_m2 * rel_ned.norm() * *rel_ned
}
