//! Nonlinear Thau observer on the full 12-state model (thesis §4.2, eq. 4.2–4.16).
//!
//! `x̂ = [p, v, η, ω]` (NED position and velocity, ZYX Euler angles, body rates) follows
//! `x̂̇ = f(x̂, u) + K·(y − ŷ)` (eq. 4.2) with `f` the Newton–Euler model of eq. 4.8 (rewritten for
//! NED: `v̇ = R(η)·[0, 0, −T]/m + g·e3`), eq. 4.11 and eq. 4.12, using the FDI's *own* model
//! (inertia and rotor coefficients with the scenario's errors). `u = [T, τ]` is what the commanded
//! throttles produce through the FDI's motor model (eq. 4.23) — the controller's intent as the
//! motors deliver it, which is also the `u_cmd` of the CommandSample when nothing saturates.
//!
//! **Measurements.** Eq. 4.6 measures position and Euler angles. An autopilot also has the gyro,
//! and a careful design uses it: `y = [p, η, ω_gyro]`. This is the one deliberate extension.
//!
//! **Residuals.** The angle residuals r4–r6 of eq. 4.16 are computed and reported. Detection uses
//! the *rate* residuals `ω_gyro − ω̂` of the same observer, low-pass filtered: a lost motor first
//! shows as an unexplained angular acceleration (≈ 19 rad/s² in roll for 20 % at hover), which the
//! rate residual sees within a few milliseconds while the angle residual needs ½·α·t² to rise
//! above 2° of attitude noise (≈ 0.1 s — the thesis's own detection times). Signs are those of
//! the angle residuals (Table 4.1): both integrate the same unexplained acceleration.
//!
//! **Gain matrix K and stability.** K is block-diagonal per axis:
//! position `[k_p1 on p, k_p2 on v]`, attitude `[k_a1 on η]`, rate `[k_g on ω]`. Linearised about
//! any trim, each attitude axis has error dynamics
//! `ė_η = e_ω − k_a1·e_η`, `ė_ω = Δ − k_g·e_ω`, a triangular system with eigenvalues `−k_a1`,
//! `−k_g`; each position axis `ë_p + k_p1·ė_p + k_p2·e_p = d`, Hurwitz for `k_p1, k_p2 > 0`.
//! So `A − K·C` is Hurwitz with margin `λ = min(k_a1, k_g, ...)`. Thau's theorem: with the
//! nonlinearity `φ(x)` (the Euler-rate map of eq. 4.12, the gyroscopic term `ω × Iω` and the
//! rotation of thrust) Lipschitz with constant `L` on the flight envelope (|θ| < 60°, |ω| < 5
//! rad/s gives L ≲ 8 1/s), the observer converges when `L < λ_min(Q)/(2·λ_max(P))` for the
//! Lyapunov pair of `A − KC`; with the decoupled blocks this is `L < λ/ (cond)` ≈ `k_a1/2`.
//! The chosen `k_a1 = 20`, `k_g = 40` 1/s keep that margin, and the steady rate residual for a
//! constant unexplained acceleration Δ is `Δ/k_g` (0.47 rad/s for a 20 % loss in roll).
//! Discretised with Heun's method at 1 kHz (`k·h ≤ 0.04`, far inside the stability region).

use nalgebra::{Matrix3, Vector3};
use shared_types::{GRAVITY_MPS2, VehicleParams, wrap_pi};

/// Observer gains (see the module doc for the design).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThauGains {
    /// Position residual → position, 1/s.
    pub k_p1: f64,
    /// Position residual → velocity, 1/s².
    pub k_p2: f64,
    /// Angle residual → angle, 1/s.
    pub k_a1: f64,
    /// Rate residual → rate, 1/s.
    pub k_g: f64,
}

impl Default for ThauGains {
    fn default() -> Self {
        Self {
            k_p1: 4.0,
            k_p2: 4.0,
            k_a1: 20.0,
            k_g: 40.0,
        }
    }
}

/// Observer state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThauState {
    /// Position, m (NED).
    pub p: Vector3<f64>,
    /// Velocity, m/s (NED).
    pub v: Vector3<f64>,
    /// Roll, pitch, yaw, rad.
    pub eta: Vector3<f64>,
    /// Body rates, rad/s.
    pub w: Vector3<f64>,
}

/// Residuals of one step (innovations: measured minus predicted).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Residuals {
    /// r1–r3, m.
    pub pos_m: [f64; 3],
    /// r4–r6, rad.
    pub att_rad: [f64; 3],
    /// Gyro minus predicted rate, rad/s.
    pub rate_radps: [f64; 3],
}

/// The Thau observer.
#[derive(Debug, Clone)]
pub struct Thau {
    gains: ThauGains,
    mass: f64,
    inertia: Vector3<f64>,
    /// Current estimate.
    pub x: ThauState,
}

impl Thau {
    /// Observer on the FDI's model `p`.
    pub fn new(p: &VehicleParams, gains: ThauGains) -> Self {
        Self {
            gains,
            mass: p.mass_kg,
            inertia: Vector3::from(p.inertia_kgm2),
            x: ThauState {
                p: Vector3::zeros(),
                v: Vector3::zeros(),
                eta: Vector3::zeros(),
                w: Vector3::zeros(),
            },
        }
    }

    /// Initialise from one measurement (thesis §5.1.1: at the start of take-off).
    pub fn initialise(&mut self, pos: [f64; 3], vel: [f64; 3], eta: [f64; 3], gyro: [f64; 3]) {
        self.x = ThauState {
            p: pos.into(),
            v: vel.into(),
            eta: eta.into(),
            w: gyro.into(),
        };
    }

    /// `f(x, u)`: eq. 4.8 (NED), 4.11, 4.12. `grounded` replaces the translational dynamics by
    /// "at rest" (the ground carries the weight), as on the ground before take-off.
    fn f(&self, x: &ThauState, u: &[f64; 4], grounded: bool) -> ThauState {
        let (sr, cr) = x.eta.x.sin_cos();
        let (sp, cp) = x.eta.y.sin_cos();
        let (sy, cy) = x.eta.z.sin_cos();
        let (vdot, pdot) = if grounded {
            (Vector3::zeros(), Vector3::zeros())
        } else {
            let b3 = Vector3::new(cr * sp * cy + sr * sy, cr * sp * sy - sr * cy, cr * cp);
            (
                -b3 * (u[0] / self.mass) + Vector3::new(0.0, 0.0, GRAVITY_MPS2),
                x.v,
            )
        };
        let w = x.w;
        let cp_safe = if cp.abs() < 1e-3 {
            1e-3f64.copysign(cp)
        } else {
            cp
        };
        let tp = sp / cp_safe;
        let eta_dot = Vector3::new(
            w.x + w.y * sr * tp + w.z * cr * tp,
            w.y * cr - w.z * sr,
            (w.y * sr + w.z * cr) / cp_safe,
        );
        let i = self.inertia;
        let wdot = if grounded {
            Vector3::zeros()
        } else {
            Vector3::new(
                (u[1] - (i.z - i.y) * w.y * w.z) / i.x,
                (u[2] - (i.x - i.z) * w.x * w.z) / i.y,
                (u[3] - (i.y - i.x) * w.x * w.y) / i.z,
            )
        };
        ThauState {
            p: pdot,
            v: vdot,
            eta: eta_dot,
            w: wdot,
        }
    }

    fn add(x: &ThauState, d: &ThauState, h: f64) -> ThauState {
        ThauState {
            p: x.p + d.p * h,
            v: x.v + d.v * h,
            eta: x.eta + d.eta * h,
            w: x.w + d.w * h,
        }
    }

    /// One step over `h` seconds with input `u` (held over the step), then the correction with
    /// the measurement at the end of the step. Returns the innovations (eq. 4.15–4.16).
    pub fn step(
        &mut self,
        u: &[f64; 4],
        pos: &[f64; 3],
        eta: &[f64; 3],
        gyro: &[f64; 3],
        h: f64,
        grounded: bool,
    ) -> Residuals {
        // Prediction (Heun).
        let k1 = self.f(&self.x, u, grounded);
        let x1 = Self::add(&self.x, &k1, h);
        let k2 = self.f(&x1, u, grounded);
        let mut x = ThauState {
            p: self.x.p + (k1.p + k2.p) * (h / 2.0),
            v: self.x.v + (k1.v + k2.v) * (h / 2.0),
            eta: self.x.eta + (k1.eta + k2.eta) * (h / 2.0),
            w: self.x.w + (k1.w + k2.w) * (h / 2.0),
        };
        x.eta.x = wrap_pi(x.eta.x);
        x.eta.z = wrap_pi(x.eta.z);
        // Innovations.
        let r = Residuals {
            pos_m: core::array::from_fn(|i| pos[i] - x.p[i]),
            att_rad: [
                wrap_pi(eta[0] - x.eta.x),
                eta[1] - x.eta.y,
                wrap_pi(eta[2] - x.eta.z),
            ],
            rate_radps: core::array::from_fn(|i| gyro[i] - x.w[i]),
        };
        // Correction K·r.
        let g = &self.gains;
        let rp = Vector3::from(r.pos_m);
        x.p += rp * (g.k_p1 * h);
        x.v += rp * (g.k_p2 * h);
        x.eta += Vector3::from(r.att_rad) * (g.k_a1 * h);
        x.w += Vector3::from(r.rate_radps) * (g.k_g * h);
        if grounded {
            x.v = Vector3::zeros();
        }
        self.x = x;
        r
    }

    /// Inertia the observer uses.
    pub fn inertia(&self) -> Matrix3<f64> {
        Matrix3::from_diagonal(&self.inertia)
    }
}
